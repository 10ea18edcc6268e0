// Shared by the binding translation units of hct_rov_control._native (split so that the
// proxsuite and pinocchio halves compile in parallel).
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>

#include "arrays.hpp"

namespace hct_rov {

// Array arguments mapped, not copied. pybind11 fills a `const Eigen::VectorXd&` (or
// `Matrix3d`) parameter through numpy's CopyInto: about a microsecond an argument, three for
// the F-order rotation that eigenpy gives, and a control step passes some forty. A Ref to const
// maps a float64 array of its layout where it lies, and copies only what does not fit (a list,
// another dtype, a C-order matrix). Two vectors and a rotation: 5.0 us a call -> 1.1 us.
// arrays.hpp then maps each (the HCT_ROV_FAST_REF list below) at a fifth of that.
using InVector = Eigen::Ref<const Eigen::VectorXd>;
using InVector3 = Eigen::Ref<const Eigen::Vector3d>;
using InVector6 = Eigen::Ref<const Eigen::Matrix<double, 6, 1>>;
using InMatrix3 = Eigen::Ref<const Eigen::Matrix3d>;
using InModes = Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>;

using RowMatrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

using Covariance = Eigen::Matrix<double, 18, 3, Eigen::RowMajor>;  // (state_filter.hpp's)

void bind_kinematics(pybind11::module_& mod);
void bind_allocation(pybind11::module_& mod);
void bind_kinetostatics(pybind11::module_& mod);
void bind_dynamics(pybind11::module_& mod);
void bind_health(pybind11::module_& mod);
void bind_trajectory(pybind11::module_& mod);
void bind_capacity(pybind11::module_& mod);

}  // namespace hct_rov

// Every Ref type a binding takes (a type left out keeps pybind11's caster: slower, not wrong).
HCT_ROV_FAST_REF(hct_rov::InVector);
HCT_ROV_FAST_REF(hct_rov::InVector3);
HCT_ROV_FAST_REF(hct_rov::InVector6);
HCT_ROV_FAST_REF(hct_rov::InMatrix3);
HCT_ROV_FAST_REF(hct_rov::InModes);
HCT_ROV_FAST_REF(Eigen::Ref<const Eigen::Matrix<double, 6, 6>>);
HCT_ROV_FAST_REF(Eigen::Ref<Eigen::VectorXd>);
HCT_ROV_FAST_REF(Eigen::Ref<Eigen::Matrix<double, 6, 1>>);
HCT_ROV_FAST_REF(Eigen::Ref<hct_rov::Covariance>);
HCT_ROV_FAST_REF(Eigen::Ref<hct_rov::RowMatrix6Xd>);
HCT_ROV_FAST_OPTIONAL(Eigen::VectorXd);
HCT_ROV_FAST_OPTIONAL(Eigen::Vector3d);
HCT_ROV_FAST_OPTIONAL(Eigen::Matrix3d);
HCT_ROV_FAST_OPTIONAL(Eigen::Matrix<double, 6, 1>);
