// Python bindings: the rigid body's wrenches, the control law, and the disturbance observer
// and the state filter's step on them.
#include "bindings.hpp"
#include "control_law.hpp"
#include "disturbance.hpp"
#include "dynamics.hpp"
#include "state_filter.hpp"

namespace py = pybind11;

namespace hct_rov {
namespace {

Body make_body(const Matrix6d& mass_matrix, double mass, const Eigen::Vector3d& com,
               const Eigen::Matrix3d& rotational_inertia, const Matrix6d& added_mass,
               const Vector6d& damping_linear, const Vector6d& damping_quadratic,
               double vertical_force, const Eigen::Vector3d& lever_sum) {
  Body b;
  b.M = mass_matrix;
  b.M_inv = mass_matrix.inverse();
  // pinocchio's (mass, com, inertia about the com), as pin.Inertia in dynamics.free_flyer.
  b.inertia = pinocchio::Inertia(mass, com, pinocchio::Symmetric3(rotational_inertia));
  b.added_mass = added_mass;
  b.damping_linear = damping_linear;
  b.damping_quadratic = damping_quadratic;
  b.vertical_force = vertical_force;
  b.lever_sum = lever_sum;
  return b;
}

}  // namespace

void bind_dynamics(py::module_& mod) {
  py::class_<Body>(mod, "Body")
      .def(py::init(&make_body), py::arg("mass_matrix"), py::arg("mass"), py::arg("com"),
           py::arg("rotational_inertia"), py::arg("added_mass"), py::arg("damping_linear"),
           py::arg("damping_quadratic"), py::arg("vertical_force"), py::arg("lever_sum"),
           "mass_matrix (6, 6) body axes (rigid body + added mass) [kg, kg m^2]; the rigid "
           "body's mass [kg], com [m] and inertia about it [kg m^2]; added mass (6, 6); linear "
           "and quadratic damping (6,); the static load along world z [N] and its lever sum "
           "[N m] (hct_rov_control.dynamics.static_load).")
      .def("with_static", [](const Body& b, double vertical_force, InVector3 lever_sum) {
             Body out = b;
             out.vertical_force = vertical_force;
             out.lever_sum = lever_sum;
             return out;
           }, py::arg("vertical_force"), py::arg("lever_sum"),
           "A copy under another static load (a payload's mass in water).")
      .def("inertial_wrench",
           [](const Body& b, InMatrix3 R, InVector6 twist, InVector6 accel) -> Vector6d {
             return b.inertial_wrench(R, twist, accel);
           }, py::arg("R"), py::arg("twist"),
           py::arg("accel"),
           "M a + C v + D v (6,) in world axes about the body origin [N, N m].")
      .def("acceleration",
           [](const Body& b, InMatrix3 R, InVector6 twist, InVector6 wrench) -> Vector6d {
             return b.acceleration(R, twist, wrench);
           }, py::arg("R"), py::arg("twist"),
           py::arg("wrench"),
           "The world-axes acceleration (6,) [m/s^2, rad/s^2] the actuators' wrench gives.")
      .def("required_wrench",
           [](const Body& b, InMatrix3 R, InVector6 twist, InVector6 accel,
              InVector6 disturbance) -> Vector6d {
             return b.required_wrench(R, twist, accel, disturbance);
           }, py::arg("R"), py::arg("twist"),
           py::arg("accel"), py::arg("disturbance"),
           "tau_a (6,) [N, N m] (hct_rov_control.dynamics.required_wrench).");

  py::class_<LawGains>(mod, "LawGains")
      .def(py::init([](const Vector6d& kp, const Vector6d& kd, double max_approach_speed,
                       double max_approach_rate) {
             return LawGains{kp, kd, max_approach_speed, max_approach_rate};
           }),
           py::arg("kp"), py::arg("kd"), py::arg("max_approach_speed"),
           py::arg("max_approach_rate"), "control.Gains, validated there.");

  mod.def("pose_error",
          [](InMatrix3 R_ref, InVector3 p_ref, InMatrix3 R, InVector3 p) -> Vector6d {
            return pose_error(R_ref, p_ref, R, p);
          }, py::arg("R_ref"), py::arg("p_ref"), py::arg("R"),
          py::arg("p"), "[p_ref - p ; log3(R_ref R')] (6,) (control.pose_error).");

  mod.def("law_wrench",
          [](const Body& body, const LawGains& gains, InMatrix3 R, InVector3 p,
             InVector6 twist, InMatrix3 R_ref, InVector3 p_ref, InVector6 ref_twist,
             InVector6 ref_accel, InVector6 disturbance) {
            const LawOutput out = law_wrench(body, gains, R, p, twist, R_ref, p_ref, ref_twist,
                                             ref_accel, disturbance);
            return py::make_tuple(as_array(out.wrench), as_array(out.pose_error),
                                  as_array(out.twist_error));
          },
          py::arg("body"), py::arg("gains"), py::arg("R"), py::arg("p"), py::arg("twist"),
          py::arg("R_ref"), py::arg("p_ref"), py::arg("ref_twist"), py::arg("ref_accel"),
          py::arg("disturbance"),
          "(tau_a, pose error, twist error), each (6,) (control.ControlLaw.wrench).");

  py::class_<DisturbanceObserverCore>(mod, "DisturbanceObserverCore")
      .def(py::init<double, const Vector6d&, double, std::size_t>(), py::arg("bandwidth"),
           py::arg("limit"), py::arg("max_step"), py::arg("max_drives"))
      .def_property("bandwidth", &DisturbanceObserverCore::bandwidth,
                    &DisturbanceObserverCore::set_bandwidth)
      .def_property(
          "estimate",
          [](const DisturbanceObserverCore& o) {
            return as_array(o.estimate());  // a copy: the caller keeps it past the next update
          },
          [](DisturbanceObserverCore& o, InVector6 d) { o.set_estimate(d); })
      .def("reset", &DisturbanceObserverCore::reset)
      .def("update", [](DisturbanceObserverCore& o, double t, InVector6 twist, bool learn)
               { return as_array(o.update(t, twist, learn)); },
           py::arg("t"), py::arg("twist"), py::arg("learn"))
      .def("start",
           [](DisturbanceObserverCore& o, double t, const Body& body, InMatrix3 R,
              InVector6 twist) { o.start(t, body, R, twist); },
           py::arg("t"), py::arg("body"), py::arg("R"), py::arg("twist"))
      .def("record",
           [](DisturbanceObserverCore& o, double t, const Body& body, InMatrix3 R,
              InVector6 twist, InVector6 commanded) { o.record(t, body, R, twist, commanded); },
           py::arg("t"), py::arg("body"), py::arg("R"), py::arg("twist"), py::arg("commanded"));

  py::class_<StaticLoad>(mod, "StaticLoad")
      .def(py::init([](double displaced_minus_mass, double gravity, InVector3 lever_empty,
                       InVector3 gripper) {
             return StaticLoad{displaced_minus_mass, gravity, lever_empty, gripper};
           }),
           py::arg("displaced_minus_mass"), py::arg("gravity"), py::arg("lever_empty"),
           py::arg("gripper"),
           "The static load of a body that only weighs its payload: V - m [kg], g [m/s^2], "
           "-m g com + V g cob [N m] and the gripper (body) [m] (dynamics.static_load).")
      .def("holding", &StaticLoad::holding, py::arg("body"), py::arg("kg"),
           "A copy of body under kg [kg] in water at the gripper (Body.with_static of "
           "dynamics.static_load, the same bits).");

  py::class_<FilterNoise>(mod, "FilterNoise")
      .def(py::init<double, double, double, double>(), py::arg("accel_noise"),
           py::arg("bias_noise"), py::arg("min_sigma"), py::arg("rate_sigma"));

  mod.def("filter_step",
          [](const FilterNoise& noise, double dt, InMatrix3 R_in, InVector3 p_in,
             Eigen::Ref<Vector6d> twist, Eigen::Ref<Vector6d> bias, Eigen::Ref<Covariance> P,
             InMatrix3 R_meas, InVector3 p_meas, InVector6 sigma, InVector6 accel,
             const std::optional<Eigen::Vector3d>& rate) {
            if (!(dt > 0.0)) throw std::invalid_argument("filter_step: expected dt > 0");
            Eigen::Matrix3d R = R_in;  // stepped here, returned
            Eigen::Vector3d p = p_in;
            filter_step(noise, dt, R, p, twist, bias, P, R_meas, p_meas, sigma, accel,
                        rate.has_value(), rate.value_or(Eigen::Vector3d::Zero()));
            return py::make_tuple(as_array(R), as_array(p));
          },
          py::arg("noise"), py::arg("dt"), py::arg("R"), py::arg("p"),
          py::arg("twist").noconvert(), py::arg("bias").noconvert(), py::arg("P").noconvert(),
          py::arg("R_meas"), py::arg("p_meas"), py::arg("sigma"), py::arg("accel"),
          py::arg("rate"),
          "One predict-and-correct step over dt [s] (state_filter.StateFilter.step): twist, "
          "bias (6,) and P (18, 3) in place; returns the pose (R, p).");

  mod.def("filter_step_on_estimate",
          [](const FilterNoise& noise, const Body& body, const Geometry& geometry, double dt,
             InMatrix3 R, InVector3 p, Eigen::Ref<Vector6d> twist, Eigen::Ref<Vector6d> bias,
             Eigen::Ref<Covariance> P, InVector6 pose, Eigen::Ref<const Matrix6d> covariance,
             InVector tensions, InVector thrusts, InVector6 model_twist,
             const std::optional<Eigen::Vector3d>& rate) {
            if (!(dt > 0.0))
              throw std::invalid_argument("filter_step_on_estimate: expected dt > 0");
            const EstimateFilterStep out = filter_step_on_estimate(
                noise, body, geometry, dt, R, p, twist, bias, P, pose, covariance, tensions,
                thrusts, model_twist, rate.has_value(), rate.value_or(Eigen::Vector3d::Zero()));
            const Eigen::Vector4d& q = out.quaternion;
            return py::make_tuple(as_array(out.R_meas), as_array(out.p),
                                  py::make_tuple(q(0), q(1), q(2), q(3)), as_array(out.R));
          },
          py::arg("noise"), py::arg("body"), py::arg("geometry"), py::arg("dt"), py::arg("R"),
          py::arg("p"), py::arg("twist").noconvert(), py::arg("bias").noconvert(),
          py::arg("P").noconvert(), py::arg("pose"), py::arg("covariance"),
          py::arg("tensions"), py::arg("thrusts"), py::arg("model_twist"), py::arg("rate"),
          "The estimator's filter step on a kinetostatic estimate "
          "(state_filter.StateFilter.step_on_estimate): twist, bias (6,) and P (18, 3) in "
          "place; returns (the estimate's rotation, the filtered position, its quaternion "
          "(x, y, z, w), the rotation that quaternion gives).");
}

}  // namespace hct_rov
