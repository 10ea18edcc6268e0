// Python bindings: the wrench matrix.
#include "bindings.hpp"
#include "kinematics.hpp"

namespace py = pybind11;

namespace hct_rov {
namespace {

Geometry make_geometry(const RowMatrixX3d& anchors, const RowMatrixX3d& attachments,
                       const RowMatrix6Xd& thruster_body) {
  if (anchors.rows() != attachments.rows())
    throw std::invalid_argument("anchors and attachments: one row per cable");
  return Geometry{anchors.transpose(), attachments.transpose(), thruster_body};
}

/// [W_c W_t] written into W (6, m + p), C-contiguous float64; returns the lengths.
py::object fill_wrench_matrix(const Geometry& g, InVector3 p, InMatrix3 R,
                              Eigen::Ref<RowMatrix6Xd> W) {
  if (W.cols() != g.m() + g.p())
    throw std::invalid_argument("W: expected 6 x (m + p) = 6 x " + std::to_string(g.m() + g.p()));
  thread_local Matrix6Xd W_col;
  thread_local Eigen::Matrix3Xd lever;
  Eigen::VectorXd lengths = wrench_matrix(g, p, R, W_col, lever);
  W = W_col;
  return as_array(lengths);
}

}  // namespace

void bind_kinematics(py::module_& mod) {
  py::class_<Geometry>(mod, "Geometry")
      .def(py::init(&make_geometry), py::arg("anchors"), py::arg("attachments"),
           py::arg("thruster_body"),
           "anchors (m, 3) world [m], attachments (m, 3) body [m], thruster_body (6, p).")
      .def_property_readonly("m", &Geometry::m)
      .def_property_readonly("p", &Geometry::p);

  mod.def("fill_wrench_matrix", &fill_wrench_matrix, py::arg("geometry"), py::arg("p"),
          py::arg("R"), py::arg("W").noconvert(),
          "Write [W_c W_t] at position p [m], rotation R into W (6, m + p); return the cable "
          "lengths [m] (m,).");

  mod.def("actuator_wrench",
          [](const Geometry& g, InVector3 p, InMatrix3 R, InVector tensions, InVector thrusts) {
            return as_array(actuator_wrench(g, p, R, tensions, thrusts));
          },
          py::arg("geometry"), py::arg("p"), py::arg("R"),
          py::arg("tensions"), py::arg("thrusts"),
          "W_c t + W_t f (6,) [N, N m], world axes about the body origin, at position p [m] "
          "and rotation R.");
}

}  // namespace hct_rov
