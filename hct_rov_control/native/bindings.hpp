// Shared by the binding translation units of hct_rov_control._native (split so that the
// proxsuite and pinocchio halves compile in parallel).
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

namespace hct_rov {

using RowMatrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

void bind_kinematics(pybind11::module_& mod);
void bind_allocation(pybind11::module_& mod);
void bind_kinetostatics(pybind11::module_& mod);
void bind_dynamics(pybind11::module_& mod);
void bind_health(pybind11::module_& mod);
void bind_trajectory(pybind11::module_& mod);

}  // namespace hct_rov
