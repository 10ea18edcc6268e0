"""The docs against the code: pages reachable, commands and flags that parse, interfaces
listed, results with their provenance, no history in the pages."""

from __future__ import annotations

import re

import pytest

from hct_rov_control.cli import COMMANDS, build_parser

from conftest import REPO

DOCS = REPO / 'docs'
PAGES = sorted(DOCS.rglob('*.md'))
TEXTS = {p: p.read_text() for p in [REPO / 'README.md', *PAGES]}


def test_the_readme_is_a_landing_page_that_reaches_every_page():
    readme = (REPO / 'README.md').read_text()
    assert len(readme.splitlines()) <= 250
    linked = set(re.findall(r'\]\((docs/[^)#]+)\)', readme))
    for page in PAGES:
        rel = page.relative_to(REPO).as_posix()
        if page.parent == DOCS:
            assert rel in linked, f'{rel} is not linked from the README'
    assert 'docs/results/' in linked
    for page in PAGES:  # every relative link of every page leads somewhere
        for target in re.findall(r'\]\(([^)#:]+)\)', TEXTS[page]):
            assert (page.parent / target).exists(), (page, target)


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == 'command')
    return action.choices


def test_every_command_and_flag_the_docs_name_parses():
    sub = _subparsers()
    named = 0
    for path, text in TEXTS.items():
        for command, rest in re.findall(r'hct-rov ([a-z][a-z-]*)([^`\n]*)', text):
            if command in ('test',):
                continue
            assert command in COMMANDS, f'{path.name}: `hct-rov {command}` is no command'
            options = {o for a in sub[command]._actions for o in a.option_strings}
            for flag in re.findall(r'(?<![\w-])(--[a-z][a-z-]*)', rest):
                assert flag in options, f'{path.name}: `hct-rov {command} {flag}` does not parse'
                named += 1
    assert named > 50


def test_every_interface_is_listed():
    nodes = (DOCS / 'nodes.md').read_text()
    for kind in ('msg', 'action'):
        for path in sorted((REPO / 'msg_defs' / kind).glob(f'*.{kind}')):
            assert f'`{kind}/{path.stem}`' in nodes, f'{kind}/{path.stem} is not in docs/nodes.md'


#: The provenance header's fields (hct_rov_control.provenance.header).
PROVENANCE_FIELDS = ('- command: `hct-rov ', '- commit: ', '- date: ', '- CPU: ', '- Python: ',
                     '- load average (1, 5, 15 min) before: ')


@pytest.mark.parametrize('path', sorted((DOCS / 'results').glob('*.md')), ids=lambda p: p.name)
def test_every_results_file_carries_its_provenance(path):
    text = path.read_text()
    for field in PROVENANCE_FIELDS:
        assert field in text, (path.name, field)


def test_no_page_keeps_history():
    """History is git's and the changelog's: no page names a session, an issue number or a
    commit (the results' provenance lines aside)."""
    for path, text in TEXTS.items():
        for k, line in enumerate(text.splitlines()):
            if line.startswith('- commit: ') and 'results' in path.parts:
                continue
            assert not re.search(r'(?i)\bsessions? [0-9]|\bissues? [0-9]', line), (path.name, k, line)
            assert not re.search(r'\b[0-9a-f]{7,40}\b', line) or not re.search(
                r'\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b', line), \
                (path.name, k, line)


#: The parameter prefixes of the suite (parameter_schema); a dotted name under one of them,
#: in backticks, names a parameter.
_PREFIXES = ('allocation', 'control', 'health', 'safety', 'estimator', 'state_filter',
             'trajectory', 'workspace', 'mission', 'sim', 'vehicle', 'cables', 'thrusters',
             'environment', 'capacity', 'frames', 'esc')
#: Dotted names under those prefixes that are not parameters: message fields, functions, a
#: prefix alone, the misspelling the docs show being refused.
_NOT_PARAMETERS = {'allocation.disabled', 'allocation.status_text', 'capacity.lp_payload',
                   'control.kpp', 'sim.truth', 'esc.force_'}


def test_every_parameter_the_docs_name_exists():
    """A parameter renamed in the code and not in the docs (or named wrong in them) fails
    here: each `prefix.name` of the pages is a parameter some node declares, a driver key or a
    world key (`sim.truth.*`)."""
    from hct_rov_control import parameter_schema

    pattern = re.compile(r'`((?:%s)\.[a-z0-9_.]+\*?)' % '|'.join(_PREFIXES))
    named, unknown = 0, []
    for path, text in TEXTS.items():
        for name in pattern.findall(text):
            name = name.rstrip('.')
            if name.endswith('*') or name in _NOT_PARAMETERS or name.endswith(('.py', '.hpp', '.cpp')):
                continue
            named += 1
            if not parameter_schema.is_known(name):
                unknown.append(f'{path.name}: {name}')
    assert unknown == []
    assert named > 100
