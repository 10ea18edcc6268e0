// Python bindings: the allocation QP step.
#include "bindings.hpp"
#include "allocation.hpp"

namespace py = pybind11;

namespace hct_rov {
namespace {

/// (packed, max |error|, violation, indices at capacity) with packed = [x; achieved; error;
/// cable lengths] (m + p + 12 + m): one array for Allocator.solve to slice, and the reductions
/// done here, since every array or numpy call costs about a microsecond from Python.
py::tuple settled_tuple(const AllocationCore& core, const Settled& s) {
  const Eigen::Index n = s.x.size(), m = core.lengths().size();
  Eigen::VectorXd packed(n + 12 + m);
  packed << s.x, s.achieved, s.error, core.lengths();
  py::list at_capacity;
  for (Eigen::Index i = 0; i < s.at_capacity.size(); ++i)
    if (s.at_capacity(i)) at_capacity.append(i);
  return py::make_tuple(as_array(packed), s.error.cwiseAbs().maxCoeff(), s.violation,
                        at_capacity);
}

/// The primary QP at the pose just set: (solved, iterations, seconds, settled or None).
py::tuple primary_step(AllocationCore& self, const Vector6d& wanted, const Eigen::VectorXd& g) {
  int iterations = 0;
  double seconds = 0.0;
  if (self.k() == 0 || !self.solve(false, wanted, g, iterations, seconds))
    return py::make_tuple(false, iterations, seconds, py::none());
  return py::make_tuple(true, iterations, seconds,
                        settled_tuple(self, self.settle(self.z().head(self.k()), wanted)));
}

}  // namespace

void bind_allocation(py::module_& mod) {
  py::class_<AllocationCore>(mod, "AllocationCore")
      .def(py::init([](Geometry geometry, std::vector<Eigen::Index> cols, Eigen::VectorXd x_min,
                       Eigen::VectorXd x_max, Eigen::VectorXd near, BoolVector low_is_capacity,
                       BoolVector high_is_capacity, Eigen::VectorXd H_diag,
                       Eigen::VectorXd H_best_effort_diag, Eigen::VectorXd lb, Eigen::VectorXd ub,
                       Eigen::Vector2i caps, Eigen::Vector2i best_effort_caps, double eps_abs) {
             const auto n = geometry.m() + geometry.p();
             for (auto v : {x_min.size(), x_max.size(), near.size(), low_is_capacity.size(),
                            high_is_capacity.size()})
               if (v != n) throw std::invalid_argument("box vectors: expected m + p entries");
             for (auto c : cols)
               if (c < 0 || c >= n) throw std::invalid_argument("cols: an index outside 0..m + p - 1");
             const auto k = static_cast<Eigen::Index>(cols.size()) + 6;
             for (auto v : {H_diag.size(), H_best_effort_diag.size(), lb.size(), ub.size()})
               if (v != k) throw std::invalid_argument("QP vectors: expected k + 6 entries");
             return AllocationCore(std::move(geometry), std::move(cols),
                                   ActuatorBox{x_min, x_max, near, low_is_capacity,
                                               high_is_capacity},
                                   H_diag, H_best_effort_diag, lb, ub, caps, best_effort_caps,
                                   eps_abs);
           }),
           py::arg("geometry"), py::arg("cols"), py::arg("x_min"), py::arg("x_max"),
           py::arg("near"), py::arg("low_is_capacity"), py::arg("high_is_capacity"),
           py::arg("H_diag"), py::arg("H_best_effort_diag"), py::arg("lb"), py::arg("ub"),
           py::arg("caps"), py::arg("best_effort_caps"), py::arg("eps_abs"))
      .def_property_readonly("W", &AllocationCore::W, "[W_c W_t] (6, m + p) at the last pose.")
      .def(
          "step",
          [](AllocationCore& self, InVector6 pose, InVector6 wanted, InVector g) {
            self.set_pose(pose);
            return primary_step(self, wanted, g);
          },
          py::arg("pose"), py::arg("wanted"), py::arg("g"),
          "Kinematics at the pose and the primary QP: (solved, iterations, seconds, settled or "
          "None), settled as from settle().")
      .def(
          "step_at",
          [](AllocationCore& self, InVector3 p, InMatrix3 R, InVector6 wanted, InVector g) {
            self.set_pose(p, R);
            return primary_step(self, wanted, g);
          },
          py::arg("p"), py::arg("R"), py::arg("wanted"), py::arg("g"),
          "step() at position p [m] and rotation R (a placement oMb, without the roll, pitch "
          "and yaw).")
      .def(
          "best_effort",
          [](AllocationCore& self, InVector6 wanted, InVector g) {
            int iterations = 0;
            double seconds = 0.0;
            const bool solved = self.solve(true, wanted, g, iterations, seconds);
            return py::make_tuple(solved, as_array(Eigen::VectorXd(self.z())), iterations,
                                  seconds);
          },
          py::arg("wanted"), py::arg("g"),
          "The best-effort QP at the last pose: (solved, z, iterations, seconds).")
      .def(
          "settle",
          [](const AllocationCore& self, InVector x_active, InVector6 wanted) {
            if (x_active.size() != self.k())
              throw std::invalid_argument("x_active: expected one force per active actuator");
            return settled_tuple(self, self.settle(x_active, wanted));
          },
          py::arg("x_active"), py::arg("wanted"),
          "(packed, max |error|, violation, indices at capacity), packed = [x; achieved; "
          "error; cable lengths].");
}

}  // namespace hct_rov
