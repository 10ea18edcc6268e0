// Python bindings: the quintic segment's sample.
#include "bindings.hpp"
#include "trajectory.hpp"

namespace py = pybind11;

namespace hct_rov {

void bind_trajectory(py::module_& mod) {
  py::class_<QuinticSegment>(mod, "QuinticSegment")
      .def(py::init<const QuinticCoefficients&, double, const Eigen::Matrix3d&, bool>(),
           py::arg("c"), py::arg("T"), py::arg("R0"), py::arg("one_axis"),
           "c (6, 6): row k multiplies tau^k, a column per axis [X, Y, Z, r] [m, rad]; T the "
           "duration [s]; R0 the start rotation; one_axis: r stays on one axis.")
      .def("sample", [](const QuinticSegment& q, double tau) { return as_array(q.sample(tau)); },
           py::arg("tau"),
           "[pose (X, Y, Z, roll, pitch, yaw); twist; accel] (18,) at tau in [0, 1], world "
           "axes [m, rad, m/s, rad/s, m/s^2, rad/s^2].");
}

}  // namespace hct_rov
