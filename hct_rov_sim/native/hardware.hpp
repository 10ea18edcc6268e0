// The simulated hardware's inner step, compiled: cable tensions, T200 lag, the rigid body on
// SE(3), then the reels, n times at a fixed dt. The readable specification is the Python one
// (hct_rov_sim/plant.py, actuators.py, hardware.py: `SimulatedHardware.step` with
// native=False); test_native_sim.py holds the two to 1e-9 in every mode and fault. The state
// stays in the Python objects' arrays, which this steps in place.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Eigen/Dense>
#include <pinocchio/multibody/liegroup.hpp>
#include <pinocchio/spatial.hpp>

#include "dynamics.hpp"
#include "kinematics.hpp"

namespace hct_rov::sim {

using hct_rov::Body;  // the control core's rigid body: one model of the forces
using hct_rov::Matrix6d;
using hct_rov::Vector6d;
using Vector7d = Eigen::Matrix<double, 7, 1>;
using Eigen::Vector3d;
using Eigen::VectorXd;
using Mask = Eigen::Matrix<bool, Eigen::Dynamic, 1>;
using Modes = Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>;

enum : std::int64_t { kTension = 0, kLength = 1, kHold = 2, kSlack = 3 };  // WinchCommand
/// The speed a loose drum may meet its taut cable at, at most [m/s] (actuators.TAKE_UP_SPEED).
constexpr double kTakeUpSpeed = 0.05;

/// Water and pool (hct_rov_sim.plant.Environment) and the hull's buoyancy.
struct Water {
  Vector3d current = Vector3d::Zero();        ///< world [m/s]
  Vector6d disturbance = Vector6d::Zero();    ///< world axes, about the body origin [N, N m]
  Vector6d wave_amplitude = Vector6d::Zero();
  double wave_period = 4.0;                   ///< [s]
  double floor_z = -0.5, floor_stiffness = 2e5, floor_damping = 5e3;
  Eigen::Vector4d walls;                      ///< x_min, x_max, y_min, y_max [m]
  double hull_height = 0.6;                   ///< [m]
  Vector3d hull_center = Vector3d::Zero();    ///< base_link [m]
  double surface_z = INFINITY;                ///< [m]
  double displaced_weight = 0.0;              ///< displaced mass g [N]
  Vector3d cob = Vector3d::Zero();            ///< base_link [m]
};

/// Winch and cable figures (hct_rov_sim.actuators.WinchSettings and the rating).
struct Reels {
  double axial_stiffness, damping_ratio, bandwidth, max_speed, max_acceleration, slack_margin;
  VectorXd tension_max;  ///< per cable [N]: where a holding brake slips
  double overload;       ///< a driven drum yields at tension_max (1 + overload)
  double vehicle_mass;  ///< [kg]: sets the cable damping's critical value
};

/// The state arrays, owned by the Python objects and stepped in place.
struct State {
  Eigen::Ref<Vector7d> q;              ///< XYZQUAT of oMb
  Eigen::Ref<Vector6d> nu, nu_dot;     ///< body twist and its rate
  Eigen::Ref<VectorXd> paid_out, speed, tension, last_geometric, geometric_rate;
  Eigen::Ref<const Modes> mode;
  Eigen::Ref<const VectorXd> length_cmd, tension_cmd;
  Eigen::Ref<const Mask> broken, slipped;
  Eigen::Ref<VectorXd> force;          ///< thrusters' actual force before efficiency [N]
  Eigen::Ref<const VectorXd> command, efficiency;
  Eigen::Ref<const Mask> failed;
};

/// What the ESCs make of thrust commands [N] (actuators.Thrusters.set_command, to the bit): a
/// NaN command or one inside the deadband is 0 N, the rest clipped to [lo, hi]; into `command`.
inline void command_thrusters(const Eigen::Ref<const VectorXd>& forces, double deadband,
                              const Eigen::Ref<const VectorXd>& lo,
                              const Eigen::Ref<const VectorXd>& hi, Eigen::Ref<VectorXd> command) {
  for (Eigen::Index j = 0; j < command.size(); ++j) {
    const double f = std::isfinite(forces(j)) && std::abs(forces(j)) >= deadband ? forces(j) : 0.0;
    command(j) = std::min(std::max(f, lo(j)), hi(j));
  }
}

/// What the winch drivers make of their commands (actuators.Winches.set_command, to the bit):
/// the tension clipped to [0, tension_max]; a malformed entry (a NaN length or tension, an
/// unknown mode) holds that drum where it is. Into mode, length_cmd, tension_cmd.
inline void command_winches(const Eigen::Ref<const Modes>& modes,
                            const Eigen::Ref<const VectorXd>& lengths,
                            const Eigen::Ref<const VectorXd>& tensions,
                            const Eigen::Ref<const VectorXd>& paid_out,
                            const Eigen::Ref<const VectorXd>& tension_max, Eigen::Ref<Modes> mode,
                            Eigen::Ref<VectorXd> length_cmd, Eigen::Ref<VectorXd> tension_cmd) {
  for (Eigen::Index i = 0; i < mode.size(); ++i) {
    const bool bad = !std::isfinite(lengths(i)) || !std::isfinite(tensions(i)) ||
                     modes(i) < kTension || modes(i) > kSlack;
    mode(i) = bad ? kHold : modes(i);
    length_cmd(i) = bad ? paid_out(i) : lengths(i);
    tension_cmd(i) = bad ? 0.0 : std::min(std::max(tensions(i), 0.0), tension_max(i));
  }
}

class Hardware {
 public:
  Hardware(Geometry geometry, Water water, Reels reels, double thruster_time_constant)
      : g_(std::move(geometry)), water_(std::move(water)), reels_(reels),
        time_constant_(thruster_time_constant) {}

  void set_body(const Body& body) { body_ = body; }
  const Geometry& geometry() const { return g_; }

  /// n steps of dt [s] from time t [s]; returns the time after them.
  double step(State& s, int n, double dt, double t) {
    const Eigen::Index m = g_.m();
    for (int k = 0; k < n; ++k) {
      const Eigen::Matrix3d R = Eigen::Quaterniond(s.q.tail<4>()).toRotationMatrix();
      const Vector3d p = s.q.head<3>();
      const VectorXd geometric = wrench_matrix(g_, p, R, W_, lever_);
      compute_tension(s, geometric, dt);
      const double alpha = 1.0 - std::exp(-dt / time_constant_);
      s.force += alpha * (s.command - s.force);
      for (Eigen::Index j = 0; j < s.force.size(); ++j)
        if (s.failed(j)) s.force(j) = 0.0;
      const Vector6d actuators = W_.leftCols(m) * s.tension +
                                 W_.rightCols(g_.p()) * s.force.cwiseProduct(s.efficiency);
      plant_step(s, R, p, dt, t, actuators);
      reel_step(s, dt);
      t += dt;
    }
    return t;
  }

 private:
  std::int64_t effective_mode(const State& s, Eigen::Index i) const {
    return s.slipped(i) ? kSlack : s.mode(i);
  }

  void compute_tension(State& s, const VectorXd& geometric, double dt) const {
    const Reels& r = reels_;
    for (Eigen::Index i = 0; i < geometric.size(); ++i) {
      const double stretch = geometric(i) - s.paid_out(i);
      s.geometric_rate(i) = (geometric(i) - s.last_geometric(i)) / dt;
      const double rate = s.geometric_rate(i) - s.speed(i);
      s.last_geometric(i) = geometric(i);
      const double k = r.axial_stiffness / std::max(s.paid_out(i), 1e-3);
      const double c = 2.0 * r.damping_ratio * std::sqrt(k * r.vehicle_mass);
      double tension = stretch > 0.0 ? std::max(k * stretch + c * rate, 0.0) : 0.0;
      // The holding brake slips at the rating; a driven drum yields at its peak torque.
      const double rating =
          r.tension_max(i) * (effective_mode(s, i) == kHold ? 1.0 : 1.0 + r.overload);
      if (tension > rating) {
        tension = rating;
        s.paid_out(i) = std::max(
            s.paid_out(i), geometric(i) * r.axial_stiffness / (r.axial_stiffness + rating));
      }
      s.tension(i) = s.broken(i) ? 0.0 : tension;
    }
  }

  void plant_step(State& s, const Eigen::Matrix3d& R, const Vector3d& p, double dt, double t,
                  const Vector6d& actuators) const {
    const Water& w = water_;
    Vector6d external = body_.static_wrench(R);
    const double bottom = (R * w.hull_center + p)(2) - 0.5 * w.hull_height;
    const double dry = 1.0 - std::min(1.0, std::max(0.0, (w.surface_z - bottom) / w.hull_height));
    if (dry > 0.0) {  // the breached share of the hull displaces nothing
      const double lost = dry * w.displaced_weight;
      const Vector3d rc = R * w.cob;
      external(2) -= lost;
      external(3) -= rc(1) * lost;
      external(4) += rc(0) * lost;
    }
    external += w.disturbance;
    if (w.wave_amplitude.any()) external += w.wave_amplitude * std::sin(2 * M_PI * t / w.wave_period);
    external += contacts(s, R, p) + actuators;
    Vector6d tau;
    tau << R.transpose() * external.head<3>(), R.transpose() * external.tail<3>();
    Vector6d nu_r = s.nu;
    nu_r.head<3>() -= R.transpose() * w.current;
    const pinocchio::Motion v(s.nu);
    s.nu_dot = body_.M_inv * (tau - body_.inertia.vxiv(v).toVector() - body_.hydrodynamics(nu_r));
    s.nu += dt * s.nu_dot;
    Vector7d q_next;
    pinocchio::SpecialEuclideanOperationTpl<3, double>().integrate(s.q, s.nu * dt, q_next);
    s.q = q_next;
  }

  /// Unilateral stiff contacts keeping the body origin above the floor and inside the walls.
  Vector6d contacts(const State& s, const Eigen::Matrix3d& R, const Vector3d& p) const {
    const Water& w = water_;
    const double depths[5] = {w.floor_z - p(2), w.walls(0) - p(0), p(0) - w.walls(1),
                              w.walls(2) - p(1), p(1) - w.walls(3)};
    const int axes[5] = {2, 0, 0, 1, 1};
    const double signs[5] = {1.0, 1.0, -1.0, 1.0, -1.0};
    Vector6d out = Vector6d::Zero();
    if (*std::max_element(depths, depths + 5) <= 0.0) return out;
    const Vector3d v = R * s.nu.head<3>();
    for (int c = 0; c < 5; ++c) {
      if (depths[c] <= 0.0) continue;
      const double push = w.floor_stiffness * depths[c] - w.floor_damping * signs[c] * v(axes[c]);
      out(axes[c]) += signs[c] * std::max(0.0, push);
    }
    return out;
  }

  void reel_step(State& s, double dt) const {
    const Reels& r = reels_;
    const double wc = 2.0 * M_PI * r.bandwidth;
    const double step = r.max_acceleration * dt;
    for (Eigen::Index i = 0; i < s.paid_out.size(); ++i) {
      const std::int64_t mode = effective_mode(s, i);
      const double k = r.axial_stiffness / std::max(s.paid_out(i), 1e-3);
      double wanted = 0.0;
      if (mode == kTension) {
        wanted = s.geometric_rate(i) + (s.tension(i) - s.tension_cmd(i)) * wc / k;
        const double slack = s.paid_out(i) - s.last_geometric(i);
        if (slack >= 0.0 && !s.broken(i)) {  // a loose drum spins up to take the slack in,
          // never faster than it can slow to kTakeUpSpeed within the slack left (actuators.py
          // says why)
          const double closing =
              std::max(std::sqrt(2.0 * r.max_acceleration * std::max(slack, 0.0)), 0.01);
          // (at half the drum's deceleration: the other half is the margin for the step)
          const double stoppable = std::sqrt(kTakeUpSpeed * kTakeUpSpeed +
                                            r.max_acceleration * std::max(slack, 0.0));
          wanted = std::max(s.geometric_rate(i) - closing, -stoppable);
        }
      } else if (mode == kLength) {
        wanted = wc * (s.length_cmd(i) - s.paid_out(i));
      }
      wanted = std::min(std::max(wanted, -r.max_speed), r.max_speed);
      double speed = s.speed(i) + std::min(std::max(wanted - s.speed(i), -step), step);
      if (mode == kHold || mode == kSlack) speed = 0.0;
      s.speed(i) = speed;
      s.paid_out(i) = std::max(s.paid_out(i) + speed * dt, 0.01);
      if (mode == kSlack)  // free-spooling: the cable never holds the vehicle back
        s.paid_out(i) = std::max(s.paid_out(i), s.last_geometric(i) + r.slack_margin);
    }
  }

  Geometry g_;
  Water water_;
  Reels reels_;
  double time_constant_;
  Body body_;
  Matrix6Xd W_;
  Eigen::Matrix3Xd lever_;
};

}  // namespace hct_rov::sim
