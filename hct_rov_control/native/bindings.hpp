// Shared by the binding translation units of hct_rov_control._native (split so that the
// proxsuite and pinocchio halves compile in parallel).
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>

namespace hct_rov {

// Array arguments mapped, not copied. pybind11 fills a `const Eigen::VectorXd&` (or
// `Matrix3d`) parameter through numpy's CopyInto: about a microsecond an argument, three for
// the F-order rotation that eigenpy gives, and a control step passes some forty. A Ref to const
// maps a float64 array of its layout where it lies, and copies only what does not fit (a list,
// another dtype, a C-order matrix). Two vectors and a rotation: 5.0 us a call -> 1.1 us.
using InVector = Eigen::Ref<const Eigen::VectorXd>;
using InVector3 = Eigen::Ref<const Eigen::Vector3d>;
using InVector6 = Eigen::Ref<const Eigen::Matrix<double, 6, 1>>;
using InMatrix3 = Eigen::Ref<const Eigen::Matrix3d>;
using InModes = Eigen::Ref<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>;

using RowMatrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

void bind_kinematics(pybind11::module_& mod);
void bind_allocation(pybind11::module_& mod);
void bind_kinetostatics(pybind11::module_& mod);
void bind_dynamics(pybind11::module_& mod);
void bind_health(pybind11::module_& mod);
void bind_trajectory(pybind11::module_& mod);

}  // namespace hct_rov
