"""Benchmarks behind `hct-rov bench`; each prints its figures and ratios measured in one run."""
