// The control law (hct_rov_control/control.py holds it in words), compiled: the one
// implementation of `ControlLaw.wrench` and of `pose_error`.
//
//   e     = [p_ref - p ; log3(R_ref R')]
//   v_cmd = v_ref + sat(Kp / Kd e)
//   a_cmd = a_ref + Kd (v_cmd - v)
//   tau_a = required_wrench(a_cmd, disturbance)
#pragma once

#include <cmath>

#include <Eigen/Dense>
#include <pinocchio/spatial.hpp>

#include "dynamics.hpp"

namespace hct_rov {

/// control.Gains: per world axis [1/s^2], [1/s], and the approach caps [m/s], [rad/s].
struct LawGains {
  Vector6d kp, kd;
  double max_approach_speed, max_approach_rate;
};

/// [p_ref - p ; log3(R_ref R')] (6,): world-axes translation and rotation vector.
inline Vector6d pose_error(const Eigen::Matrix3d& R_ref, const Eigen::Vector3d& p_ref,
                           const Eigen::Matrix3d& R, const Eigen::Vector3d& p) {
  Vector6d e;
  e << p_ref - p, pinocchio::log3(Eigen::Matrix3d(R_ref * R.transpose()));
  return e;
}

/// v scaled down to norm `limit` when longer (direction kept).
inline Eigen::Vector3d capped(const Eigen::Vector3d& v, double limit) {
  const double norm = std::sqrt(v.dot(v));
  return norm <= limit ? v : Eigen::Vector3d(v * (limit / norm));
}

/// What one evaluation of the law gives: the wrench tau_a [N, N m], the pose error [m, rad]
/// and the twist error v_ref - v [m/s, rad/s] (world axes).
struct LawOutput {
  Vector6d wrench, pose_error, twist_error;
};

/// The law at the estimate (R, p, twist) toward the reference (R_ref, p_ref, its twist and
/// acceleration), cancelling `disturbance` (world axes, about the body origin) [N, N m].
inline LawOutput law_wrench(const Body& body, const LawGains& g, const Eigen::Matrix3d& R,
                            const Eigen::Vector3d& p, const Vector6d& twist,
                            const Eigen::Matrix3d& R_ref, const Eigen::Vector3d& p_ref,
                            const Vector6d& ref_twist, const Vector6d& ref_accel,
                            const Vector6d& disturbance) {
  LawOutput out;
  out.pose_error = pose_error(R_ref, p_ref, R, p);
  out.twist_error = ref_twist - twist;
  const Vector6d approach = (g.kp.array() / g.kd.array() * out.pose_error.array()).matrix();
  Vector6d v_cmd;
  v_cmd << capped(approach.head<3>(), g.max_approach_speed),
      capped(approach.tail<3>(), g.max_approach_rate);
  v_cmd = ref_twist + v_cmd;
  const Vector6d a_cmd = ref_accel + (g.kd.array() * (v_cmd - twist).array()).matrix();
  out.wrench = body.required_wrench(R, twist, a_cmd, disturbance);
  return out;
}

}  // namespace hct_rov
