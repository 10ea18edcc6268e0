// hct_rov_sim._native: the simulated hardware's inner step, compiled (hardware.hpp).
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include "arrays.hpp"
#include "hardware.hpp"
#include "sensors.hpp"

// The Ref types the bindings take, mapped as hct_rov_control's are (arrays.hpp).
HCT_ROV_FAST_REF(Eigen::Ref<hct_rov::sim::Vector7d>);
HCT_ROV_FAST_REF(Eigen::Ref<hct_rov::Vector6d>);
HCT_ROV_FAST_REF(Eigen::Ref<Eigen::VectorXd>);
HCT_ROV_FAST_REF(Eigen::Ref<hct_rov::sim::Modes>);
HCT_ROV_FAST_REF(Eigen::Ref<const hct_rov::sim::Modes>);
HCT_ROV_FAST_REF(Eigen::Ref<const Eigen::VectorXd>);
HCT_ROV_FAST_REF(Eigen::Ref<const hct_rov::sim::Mask>);
HCT_ROV_FAST_REF(Eigen::Ref<const Eigen::Matrix3d>);
HCT_ROV_FAST_REF(Eigen::Ref<const Eigen::Vector3d>);

namespace py = pybind11;
using namespace hct_rov;
using namespace hct_rov::sim;

namespace {

using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>;

Hardware make_hardware(const RowMatrixX3d& anchors, const RowMatrixX3d& attachments,
                       const RowMatrix6Xd& thruster_body, const py::dict& water,
                       const py::dict& reels, double thruster_time_constant) {
  if (anchors.rows() != attachments.rows())
    throw std::invalid_argument("anchors and attachments: one row per cable");
  Water w;
  w.current = water["current"].cast<Vector3d>();
  w.disturbance = water["disturbance"].cast<Vector6d>();
  w.wave_amplitude = water["wave_amplitude"].cast<Vector6d>();
  w.wave_period = water["wave_period"].cast<double>();
  w.floor_z = water["floor_z"].cast<double>();
  w.floor_stiffness = water["floor_stiffness"].cast<double>();
  w.floor_damping = water["floor_damping"].cast<double>();
  w.walls = water["walls"].cast<Eigen::Vector4d>();
  w.hull_height = water["hull_height"].cast<double>();
  w.hull_center = water["hull_center"].cast<Vector3d>();
  w.surface_z = water["surface_z"].cast<double>();
  w.displaced_weight = water["displaced_weight"].cast<double>();
  w.cob = water["cob"].cast<Vector3d>();
  Reels r{reels["axial_stiffness"].cast<double>(), reels["damping_ratio"].cast<double>(),
          reels["bandwidth"].cast<double>(),       reels["max_speed"].cast<double>(),
          reels["max_acceleration"].cast<double>(), reels["slack_margin"].cast<double>(),
          reels["tension_max"].cast<VectorXd>(),   reels["overload"].cast<double>(),
          reels["vehicle_mass"].cast<double>()};
  if (r.tension_max.size() != anchors.rows())
    throw std::invalid_argument("tension_max: one rating per cable");
  return Hardware(Geometry{anchors.transpose(), attachments.transpose(), thruster_body}, w, r,
                  thruster_time_constant);
}

double step(Hardware& hw, int n, double dt, double t, Eigen::Ref<Vector7d> q,
            Eigen::Ref<Vector6d> nu, Eigen::Ref<Vector6d> nu_dot, Eigen::Ref<VectorXd> paid_out,
            Eigen::Ref<VectorXd> speed, Eigen::Ref<VectorXd> tension,
            Eigen::Ref<VectorXd> last_geometric, Eigen::Ref<VectorXd> geometric_rate,
            Eigen::Ref<const Modes> mode, Eigen::Ref<const VectorXd> length_cmd,
            Eigen::Ref<const VectorXd> tension_cmd, Eigen::Ref<const Mask> broken,
            Eigen::Ref<const Mask> slipped, Eigen::Ref<VectorXd> force,
            Eigen::Ref<const VectorXd> command, Eigen::Ref<const VectorXd> efficiency,
            Eigen::Ref<const Mask> failed) {
  const Eigen::Index m = hw.geometry().m(), p = hw.geometry().p();
  for (auto size : {paid_out.size(), speed.size(), tension.size(), last_geometric.size(),
                    geometric_rate.size(), mode.size(), length_cmd.size(), tension_cmd.size(),
                    broken.size(), slipped.size()})
    if (size != m) throw std::invalid_argument("winch state: expected " + std::to_string(m) + " entries");
  for (auto size : {force.size(), command.size(), efficiency.size(), failed.size()})
    if (size != p) throw std::invalid_argument("thruster state: expected " + std::to_string(p) + " entries");
  if (!(dt > 0.0) || n < 0) throw std::invalid_argument("step: expected dt > 0 and n >= 0");
  State s{q, nu, nu_dot, paid_out, speed, tension, last_geometric, geometric_rate, mode,
          length_cmd, tension_cmd, broken, slipped, force, command, efficiency, failed};
  py::gil_scoped_release release;  // a mock node's executor may serve callbacks meanwhile
  return hw.step(s, n, dt, t);
}

void thruster_command(const Eigen::Ref<const VectorXd>& forces, double deadband,
                      const Eigen::Ref<const VectorXd>& lo, const Eigen::Ref<const VectorXd>& hi,
                      Eigen::Ref<VectorXd> command) {
  const Eigen::Index p = command.size();
  expect_size("forces", forces.size(), p);
  expect_size("force_min", lo.size(), p);
  expect_size("force_max", hi.size(), p);
  command_thrusters(forces, deadband, lo, hi, command);
}

void winch_command(const Eigen::Ref<const Modes>& modes, const Eigen::Ref<const VectorXd>& lengths,
                   const Eigen::Ref<const VectorXd>& tensions,
                   const Eigen::Ref<const VectorXd>& paid_out,
                   const Eigen::Ref<const VectorXd>& tension_max, Eigen::Ref<Modes> mode,
                   Eigen::Ref<VectorXd> length_cmd, Eigen::Ref<VectorXd> tension_cmd) {
  const Eigen::Index m = mode.size();
  expect_size("modes", modes.size(), m);
  expect_size("lengths", lengths.size(), m);
  expect_size("tensions", tensions.size(), m);
  expect_size("paid_out", paid_out.size(), m);
  expect_size("tension_max", tension_max.size(), m);
  expect_size("length_cmd", length_cmd.size(), m);
  expect_size("tension_cmd", tension_cmd.size(), m);
  command_winches(modes, lengths, tensions, paid_out, tension_max, mode, length_cmd, tension_cmd);
}

}  // namespace

PYBIND11_MODULE(_native, mod) {
  mod.doc() = "The simulated hardware's inner step and its sensors' sample, compiled "
              "(hct_rov_sim/native/hardware.hpp, sensors.hpp).";
  py::module_::import("hct_rov_control._native");  // registers Body, which set_body takes
  py::class_<Hardware>(mod, "Hardware")
      .def(py::init(&make_hardware), py::arg("anchors"), py::arg("attachments"),
           py::arg("thruster_body"), py::arg("water"), py::arg("reels"),
           py::arg("thruster_time_constant"),
           "The world's geometry (anchors (m, 3) world, attachments (m, 3) body [m], "
           "thruster_body (6, p)), water and pool figures, winch figures, T200 lag [s].")
      .def("set_body", &Hardware::set_body, py::arg("body"),
           "The rigid body with its payload (hct_rov_control._native.Body, shared with the "
           "control core: one model of the forces).")
      .def("step", &step, py::arg("n"), py::arg("dt"), py::arg("t"), py::arg("q").noconvert(),
           py::arg("nu").noconvert(), py::arg("nu_dot").noconvert(),
           py::arg("paid_out").noconvert(), py::arg("speed").noconvert(),
           py::arg("tension").noconvert(), py::arg("last_geometric").noconvert(),
           py::arg("geometric_rate").noconvert(), py::arg("mode"), py::arg("length_cmd"),
           py::arg("tension_cmd"), py::arg("broken"), py::arg("slipped"),
           py::arg("force").noconvert(), py::arg("command"), py::arg("efficiency"),
           py::arg("failed"),
           "n steps of dt [s] from t [s], in place on the state arrays; returns the time after.");
  mod.def("command_thrusters", &thruster_command, py::arg("forces"), py::arg("deadband"),
          py::arg("force_min"), py::arg("force_max"), py::arg("command").noconvert(),
          "The thrust commands [N] as the ESCs take them, into `command` in place "
          "(Thrusters.set_command, to the bit).");
  mod.def("command_winches", &winch_command, py::arg("modes"), py::arg("lengths"),
          py::arg("tensions"), py::arg("paid_out"), py::arg("tension_max"),
          py::arg("mode").noconvert(), py::arg("length_cmd").noconvert(),
          py::arg("tension_cmd").noconvert(),
          "The winch commands as the drivers take them, into mode, length_cmd, tension_cmd in "
          "place (Winches.set_command, to the bit).");
  py::class_<SensorModel>(mod, "SensorModel")
      .def(py::init([](double encoder_resolution, double encoder_noise, double load_cell_noise,
                       double load_cell_bias, double imu_angle_noise, double imu_rate_noise,
                       double depth_noise, VectorXd encoder_offset, VectorXd cell_scale,
                       VectorXd cell_bias) {
             if (cell_scale.size() != encoder_offset.size() ||
                 cell_bias.size() != encoder_offset.size())
               throw std::invalid_argument("encoder_offset, cell_scale, cell_bias: one per cable");
             return SensorModel{encoder_resolution, encoder_noise, load_cell_noise,
                                load_cell_bias,     imu_angle_noise, imu_rate_noise,
                                depth_noise,        encoder_offset,  cell_scale, cell_bias};
           }),
           py::arg("encoder_resolution"), py::arg("encoder_noise"), py::arg("load_cell_noise"),
           py::arg("load_cell_bias"), py::arg("imu_angle_noise"), py::arg("imu_rate_noise"),
           py::arg("depth_noise"), py::arg("encoder_offset"), py::arg("cell_scale"),
           py::arg("cell_bias"),
           "sensors.NoiseSettings and the world's per-cable encoder offset [m], load-cell scale "
           "and bias [N].")
      .def_property_readonly("normals", &SensorModel::normals,
                             "How many standard normals one sample draws.");
  mod.def(
      "measure",
      [](const SensorModel& s, Eigen::Ref<const VectorXd> normals,
         Eigen::Ref<const Eigen::Matrix3d> R, Eigen::Ref<const Vector3d> omega_body,
         Eigen::Ref<const VectorXd> paid_out, Eigen::Ref<const VectorXd> tension, double height,
         Eigen::Ref<const Mask> dead_encoders, Eigen::Ref<const Mask> dead_load_cells,
         bool dead_imu) {  // mapped, not copied (hct_rov_control/native/bindings.hpp)
        SensorSample o = measure(s, normals, R, omega_body, paid_out, tension, height,
                                 dead_encoders, dead_load_cells, dead_imu);
        return py::make_tuple(as_array(o.encoders), as_array(o.load_cells), as_array(o.R),
                              as_array(o.rate), o.depth);
      },
      py::arg("model"), py::arg("normals"), py::arg("R"), py::arg("omega_body"),
      py::arg("paid_out"), py::arg("tension"), py::arg("height"), py::arg("dead_encoders"),
      py::arg("dead_load_cells"), py::arg("dead_imu"),
      "(encoders [m], load cells [N], IMU oRb, body rate [rad/s], depth [m]): one sample on "
      "`normals` standard normals (SensorModel.normals of them), as sensors.Sensors draws "
      "and computes it.");
}
