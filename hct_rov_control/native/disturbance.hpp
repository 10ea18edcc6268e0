// The disturbance observer's arithmetic (hct_rov_control/disturbance.py holds its model in
// words): the drive integrated between two state samples, the residual, the low-pass and the
// clip, once per new estimate; the drives recorded once per control step.
#pragma once

#include <algorithm>
#include <cmath>
#include <deque>
#include <utility>

#include <Eigen/Dense>

#include "dynamics.hpp"

namespace hct_rov {

class DisturbanceObserverCore {
 public:
  /// bandwidth [rad/s] (0: off), limit (6) [N, N m]: |d_hat| per axis, max_step [s]: a longer
  /// gap between samples teaches nothing, max_drives: how many commands are kept.
  DisturbanceObserverCore(double bandwidth, const Vector6d& limit, double max_step,
                          std::size_t max_drives)
      : bandwidth_(bandwidth), limit_(limit), max_step_(max_step), max_drives_(max_drives) {}

  const Vector6d& estimate() const { return estimate_; }
  /// Start from a known d_hat (6) [N, N m], inside the actuators' limit.
  void set_estimate(const Vector6d& d) { estimate_ = d.cwiseMax(-limit_).cwiseMin(limit_); }
  double bandwidth() const { return bandwidth_; }
  void set_bandwidth(double b) { bandwidth_ = b; }

  /// Forget the last sample (after a gap or a hold): the next one only starts over.
  void reset() {
    has_state_ = false;
    drives_.clear();
  }

  /// d_hat with the state sample of t [s] (world-axes twist), new since the last call;
  /// `learn`: the commands since the last sample were executed as allocated.
  const Vector6d& update(double t, const Vector6d& twist, bool learn) {
    if (!has_state_ || !learn || !(bandwidth_ > 0.0) || drives_.empty()) return estimate_;
    const double dt = t - t0_;
    if (!(0.0 < dt && dt <= max_step_)) return estimate_;
    Vector6d impulse = Vector6d::Zero();  // the drive integrated over [t0, t], piecewise constant
    for (std::size_t k = 0; k < drives_.size(); ++k) {
      const double until = k + 1 < drives_.size() ? drives_[k + 1].first : t;
      impulse += drives_[k].second *
                 std::max(0.0, std::min(until, t) - std::max(drives_[k].first, t0_));
    }
    const Vector6d residual = (M_w_ * (twist - v0_) - impulse) / dt;
    const double alpha = 1.0 - std::exp(-bandwidth_ * dt);
    estimate_ = (estimate_ + alpha * (residual - estimate_)).cwiseMax(-limit_).cwiseMin(limit_);
    return estimate_;
  }

  /// The state sample of t [s] the next update differences against: the body's mass matrix
  /// at R, and the command in force carries over.
  void start(double t, const Body& body, const Eigen::Matrix3d& R, const Vector6d& twist) {
    has_state_ = true;
    t0_ = t;
    v0_ = twist;
    M_w_ = body.world_mass_matrix(R);
    while (drives_.size() > 1) drives_.pop_front();
  }

  /// The wrench commanded at t [s] (world axes), which acts until the next command: stored as
  /// its excess over the model's wrench at zero acceleration.
  void record(double t, const Body& body, const Eigen::Matrix3d& R, const Vector6d& twist,
              const Vector6d& commanded) {
    const Vector6d bias = body.required_wrench(R, twist, Vector6d::Zero(), Vector6d::Zero());
    drives_.emplace_back(t, commanded - bias);
    while (drives_.size() > max_drives_) drives_.pop_front();  // a stalled estimator
  }

 private:
  double bandwidth_;
  Vector6d limit_;
  double max_step_;
  std::size_t max_drives_;
  Vector6d estimate_ = Vector6d::Zero();
  bool has_state_ = false;
  double t0_ = 0.0;
  Vector6d v0_ = Vector6d::Zero();
  Matrix6d M_w_ = Matrix6d::Zero();
  std::deque<std::pair<double, Vector6d>> drives_;
};

}  // namespace hct_rov
