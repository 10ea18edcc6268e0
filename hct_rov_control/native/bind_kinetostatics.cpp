// Python bindings: forward kinetostatics.
#include "bindings.hpp"
#include "kinetostatics.hpp"

namespace py = pybind11;

namespace hct_rov {

void bind_kinetostatics(py::module_& mod) {
  py::class_<Noise>(mod, "Noise")
      .def(py::init<double, double, double, double, double, double, double>(),
           py::arg("encoder"), py::arg("load_cell"), py::arg("thrust"), py::arg("force"),
           py::arg("moment"), py::arg("imu"), py::arg("depth"));

  py::class_<KinetostaticProblem>(mod, "KinetostaticProblem")
      .def(py::init([](Eigen::VectorXd L, Eigen::VectorXd t_meas, Eigen::VectorXd f_cmd,
                       Eigen::VectorXd taut, Eigen::VectorXd length_ok, Eigen::VectorXd tension_w,
                       std::optional<Eigen::Matrix3d> R_imu, std::optional<double> depth,
                       double stretch, Eigen::Vector3d lever_sum, double vertical,
                       Vector6d inertial, Eigen::VectorXd lo, Eigen::VectorXd hi) {
             return KinetostaticProblem{L, t_meas, f_cmd, taut, length_ok, tension_w, R_imu,
                                        depth, stretch, lever_sum, vertical, inertial, lo, hi};
           }),
           py::arg("L"), py::arg("t_meas"), py::arg("f_cmd"), py::arg("taut"),
           py::arg("length_ok"), py::arg("tension_w"), py::arg("R_imu"), py::arg("depth"),
           py::arg("stretch"), py::arg("lever_sum"), py::arg("vertical"), py::arg("inertial"),
           py::arg("lo"), py::arg("hi"));

  py::class_<KinetostaticSolver>(mod, "KinetostaticSolver")
      .def(py::init<Geometry, Noise, int, double>(), py::arg("geometry"), py::arg("noise"),
           py::arg("max_iterations"), py::arg("tolerance"))
      .def(
          "residuals",
          [](KinetostaticSolver& self, const KinetostaticProblem& q, const Eigen::Matrix3d& R,
             const Eigen::Vector3d& p, const Eigen::VectorXd& x) {
            self.check(q, x);
            Eigen::VectorXd r;
            Eigen::MatrixXd J;
            self.residuals(q, KinetostaticState{R, p, x}, r, J);
            return py::make_tuple(r, J);
          },
          py::arg("problem"), py::arg("R"), py::arg("p"), py::arg("x"),
          "(r, J): weighted residuals and their Jacobian w.r.t. [dp; dtheta; dt; df].")
      .def(
          "solve",
          [](KinetostaticSolver& self, const KinetostaticProblem& q, const Eigen::Matrix3d& R,
             const Eigen::Vector3d& p, const Eigen::VectorXd& x) {
            KinetostaticSolution s = self.solve(q, KinetostaticState{R, p, x});
            return py::make_tuple(s.state.R, s.state.p, s.state.x, s.cost, s.r.size(),
                                  s.iterations, s.converged, s.covariance, s.condition_number);
          },
          py::arg("problem"), py::arg("R"), py::arg("p"), py::arg("x"),
          "Levenberg-Marquardt from (R, p, x): (R, p, x, cost, residual count, iterations, "
          "converged, covariance, condition number).");

}

}  // namespace hct_rov
