// Python bindings: forward kinetostatics.
#include "bindings.hpp"
#include "dynamics.hpp"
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
           py::arg("lo"), py::arg("hi"))
      .def_readonly("L", &KinetostaticProblem::L)
      .def_readonly("t_meas", &KinetostaticProblem::t_meas)
      .def_readonly("f_cmd", &KinetostaticProblem::f_cmd)
      .def_readonly("taut", &KinetostaticProblem::taut)
      .def_readonly("length_ok", &KinetostaticProblem::length_ok)
      .def_readonly("tension_w", &KinetostaticProblem::tension_w)
      .def_readonly("R_imu", &KinetostaticProblem::R_imu)
      .def_readonly("depth", &KinetostaticProblem::depth)
      .def_readonly("stretch", &KinetostaticProblem::stretch)
      .def_readonly("lever_sum", &KinetostaticProblem::lever_sum)
      .def_readonly("vertical", &KinetostaticProblem::vertical)
      .def_readonly("inertial", &KinetostaticProblem::inertial)
      .def_readonly("lo", &KinetostaticProblem::lo)
      .def_readonly("hi", &KinetostaticProblem::hi);

  py::class_<Screening>(mod, "Screening")
      .def(py::init<double, Eigen::VectorXd, double, double, Eigen::VectorXd,
                    Eigen::VectorXd>(),
           py::arg("load_cell_floor"), py::arg("tension_ceiling"), py::arg("slack_tension"),
           py::arg("stretch"), py::arg("lo"), py::arg("hi"),
           "How a measurement is screened: a load cell reads wrong below load_cell_floor or "
           "above tension_ceiling (m,) [N], a cable under slack_tension [N] is slack, stretch "
           "1 / EA [1/N], bounds lo, hi on [t; f] (m + p).");

  mod.def(
      "screen_measurement",
      [](const Screening& s, InVector lengths, InVector tensions,
         const std::optional<Eigen::VectorXd>& released, InVector thrusts,
         const std::optional<Eigen::Matrix3d>& R_imu, const std::optional<double>& depth,
         const Body& body, InMatrix3 R, const std::optional<Vector6d>& twist,
         const std::optional<Vector6d>& accel) {
        ScreenedMeasurement out = screen_measurement(s, lengths, tensions, released, thrusts,
                                                     R_imu, depth, body, R, twist, accel);
        return py::make_tuple(std::move(out.problem), as_array(out.x0), out.bad_encoders,
                              out.bad_load_cells, out.excluded);
      },
      py::arg("screening"), py::arg("lengths"), py::arg("tensions"), py::arg("released"),
      py::arg("thrusts"), py::arg("R_imu"), py::arg("depth"), py::arg("body"), py::arg("R"),
      py::arg("twist"), py::arg("accel"),
      "(problem, x0, bad encoders, bad load cells, excluded cables): one measurement "
      "screened (bit k of each mask: cable k), its inertial wrench taken at R; a wrongly "
      "sized input or a non-finite thrust raises ValueError.");

  py::class_<KinetostaticSolver>(mod, "KinetostaticSolver")
      .def(py::init<Geometry, Noise, int, double>(), py::arg("geometry"), py::arg("noise"),
           py::arg("max_iterations"), py::arg("tolerance"))
      .def(
          "residuals",
          [](KinetostaticSolver& self, const KinetostaticProblem& q, InMatrix3 R, InVector3 p,
             InVector x) {
            self.check(q, x);
            Eigen::VectorXd r;
            Eigen::MatrixXd J;
            self.residuals(q, KinetostaticState{R, p, x}, r, J);
            return py::make_tuple(as_array(r), as_array(J));
          },
          py::arg("problem"), py::arg("R"), py::arg("p"), py::arg("x"),
          "(r, J): weighted residuals and their Jacobian w.r.t. [dp; dtheta; dt; df].")
      .def(
          "solve",
          [](KinetostaticSolver& self, const KinetostaticProblem& q, InMatrix3 R, InVector3 p,
             InVector x) {
            KinetostaticSolution s = self.solve(q, KinetostaticState{R, p, x});
            return py::make_tuple(as_array(s.state.R), as_array(s.state.p),
                                  as_array(s.state.x), s.cost, s.r.size(), s.iterations,
                                  s.converged, as_array(s.covariance), s.condition_number);
          },
          py::arg("problem"), py::arg("R"), py::arg("p"), py::arg("x"),
          "Levenberg-Marquardt from (R, p, x): (R, p, x, cost, residual count, iterations, "
          "converged, covariance, condition number).")
      .def(
          "estimate",
          [](KinetostaticSolver& self, const Screening& s, InVector lengths, InVector tensions,
             const std::optional<Eigen::VectorXd>& released, InVector thrusts,
             const std::optional<Eigen::Matrix3d>& R_imu, const std::optional<double>& depth,
             const Body& body, InMatrix3 R, InVector3 p, const std::optional<Vector6d>& twist,
             const std::optional<Vector6d>& accel) {
            KinetostaticEstimate e = estimate_pose(self, s, lengths, tensions, released,
                                                   thrusts, R_imu, depth, body, R, p, twist,
                                                   accel);
            const KinetostaticSolution& sol = e.solution;
            return py::make_tuple(as_array(sol.state.R), as_array(sol.state.p),
                                  as_array(e.pose), as_array(sol.state.x), sol.cost,
                                  sol.r.size(), sol.iterations, sol.converged,
                                  as_array(sol.covariance), sol.condition_number,
                                  e.screened.bad_encoders,
                                  e.screened.bad_load_cells, e.screened.excluded);
          },
          py::arg("screening"), py::arg("lengths"), py::arg("tensions"), py::arg("released"),
          py::arg("thrusts"), py::arg("R_imu"), py::arg("depth"), py::arg("body"),
          py::arg("R"), py::arg("p"), py::arg("twist"), py::arg("accel"),
          "screen_measurement, then solve from (R, p) and the screened x0, in one call: (R, "
          "p, pose [p; rpy], x, cost, residual count, iterations, converged, covariance, "
          "condition number, bad encoders, bad load cells, excluded cables).");

}

}  // namespace hct_rov
