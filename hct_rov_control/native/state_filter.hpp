// One step of the state filter (hct_rov_control/state_filter.py holds its model in words):
// predict over dt under the model's acceleration plus the bias, then correct with the
// kinetostatic pose and, when given, the IMU's angular rate. Per world axis a 3-state block
// [position, velocity, acceleration bias]; the axes are uncoupled.
#pragma once

#include <cmath>

#include <limits>
#include <stdexcept>

#include <Eigen/Dense>
#include <pinocchio/math.hpp>
#include <pinocchio/spatial.hpp>

#include "dynamics.hpp"
#include "kinematics.hpp"

namespace hct_rov {

/// state_filter.FilterSettings.
struct FilterNoise {
  double accel_noise, bias_noise, min_sigma, rate_sigma;
};

/// The covariance: one 3x3 block per axis, rows [axis 0 state 0..2; axis 1 ...] (18 x 3),
/// row-major as numpy's (6, 3, 3).
using Covariance = Eigen::Matrix<double, 18, 3, Eigen::RowMajor>;

/// One scalar measurement of state `row` on each axis in [first, first + n): innovation y and
/// noise variance r per axis; adds the correction to dx (6 x 3: per axis, per state).
inline void filter_update(Eigen::Ref<Covariance> P, int row, const Vector6d& y,
                          const Vector6d& r, int first, int n,
                          Eigen::Matrix<double, 6, 3>& dx) {
  for (int i = first; i < first + n; ++i) {
    auto Pi = P.block<3, 3>(3 * i, 0);
    const double S = Pi(row, row) + r(i);
    const Eigen::Vector3d K = Pi.col(row) / S;
    dx.row(i) += (K * y(i)).transpose();
    const Eigen::RowVector3d prow = Pi.row(row);
    Pi -= K * prow;
  }
}

/// Predict by dt [s] under `accel` (6, world axes) + bias, then correct with the measured pose
/// (R_meas, p_meas; noise sigma (6) [m, rad]) and, when `has_rate`, the world-axes angular
/// rate [rad/s]. The pose R, p [m] and twist, bias and P are updated in place.
inline void filter_step(const FilterNoise& s, double dt, Eigen::Matrix3d& R,
                        Eigen::Vector3d& p, Eigen::Ref<Vector6d> twist,
                        Eigen::Ref<Vector6d> bias, Eigen::Ref<Covariance> P,
                        const Eigen::Matrix3d& R_meas, const Eigen::Vector3d& p_meas,
                        const Vector6d& sigma, const Vector6d& accel, bool has_rate,
                        const Eigen::Vector3d& rate) {
  const Vector6d a = accel + bias;
  const Vector6d v = twist;
  const Vector6d step = v * dt + 0.5 * a * dt * dt;
  const Eigen::Matrix3d R_pred = pinocchio::exp3(Eigen::Vector3d(step.tail<3>())) * R;
  const Eigen::Vector3d p_pred = p + step.head<3>();
  twist = v + a * dt;
  Eigen::Matrix3d F;
  F << 1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0;
  const double qa = s.accel_noise * s.accel_noise, qb = s.bias_noise * s.bias_noise;
  Eigen::Matrix3d Q;
  Q << qa * dt * dt * dt / 3, qa * dt * dt / 2, 0.0, qa * dt * dt / 2, qa * dt, 0.0, 0.0, 0.0,
      qb * dt;
  for (int i = 0; i < 6; ++i) {
    auto Pi = P.block<3, 3>(3 * i, 0);
    const Eigen::Matrix3d next = F * Pi * F.transpose() + Q;
    Pi = next;
  }
  // The pose innovation, all six axes at once (rotation on the manifold).
  Vector6d y;
  y << p_meas - p_pred, pinocchio::log3(Eigen::Matrix3d(R_meas * R_pred.transpose()));
  const Vector6d r = sigma.cwiseMax(s.min_sigma).cwiseAbs2();
  Eigen::Matrix<double, 6, 3> dx = Eigen::Matrix<double, 6, 3>::Zero();
  filter_update(P, 0, y, r, 0, 6, dx);
  if (has_rate) {
    Vector6d y_w = Vector6d::Zero();
    y_w.tail<3>() = rate - (twist.tail<3>() + dx.block<3, 1>(3, 1));
    filter_update(P, 1, y_w, Vector6d::Constant(s.rate_sigma * s.rate_sigma), 3, 3, dx);
  }
  R = pinocchio::exp3(Eigen::Vector3d(dx.block<3, 1>(3, 0))) * R_pred;
  p = p_pred + dx.block<3, 1>(0, 0);
  twist += dx.col(1);
  bias += dx.col(2);
}

/// What `filter_step_on_estimate` gives back.
struct EstimateFilterStep {
  Eigen::Matrix3d R_meas;      ///< the estimate's rotation, from its roll, pitch and yaw
  Eigen::Vector3d p;           ///< the filtered position [m]
  Eigen::Vector4d quaternion;  ///< the filtered rotation (x, y, z, w), as messages carry it
  Eigen::Matrix3d R;           ///< the rotation that quaternion gives a reader, normalised
};

/// The estimator's filter step on a kinetostatic estimate (state.StateEstimator), with the
/// conversions around it: the measured pose from the estimate's pose (6: position [m], roll,
/// pitch, yaw [rad]); the acceleration the model gives there (body at model_twist, world axes)
/// under the measured tensions and thrusts [N]; the pose noise, the square root of the
/// estimate's covariance diagonal; `filter_step` (R, p, twist, bias, P updated in place, R and
/// p returned through the result); the filtered rotation as a quaternion, and the rotation a
/// reader of that quaternion gets, which the filter goes on from. Each step is the one the
/// Python spelled out (pin.rpy.rpyToMatrix, pin.Quaternion), to the bit.
inline EstimateFilterStep filter_step_on_estimate(
    const FilterNoise& s, const Body& body, const Geometry& g, double dt,
    const Eigen::Matrix3d& R, const Eigen::Vector3d& p, Eigen::Ref<Vector6d> twist,
    Eigen::Ref<Vector6d> bias, Eigen::Ref<Covariance> P, const Vector6d& pose,
    const Matrix6d& covariance, const Eigen::Ref<const Eigen::VectorXd>& tensions,
    const Eigen::Ref<const Eigen::VectorXd>& thrusts, const Vector6d& model_twist,
    bool has_rate, const Eigen::Vector3d& rate) {
  EstimateFilterStep out;
  out.R_meas = pinocchio::rpy::rpyToMatrix(Eigen::Vector3d(pose.tail<3>()));
  const Eigen::Vector3d p_meas = pose.head<3>();
  const Vector6d accel = body.acceleration(
      out.R_meas, model_twist, actuator_wrench(g, p_meas, out.R_meas, tensions, thrusts));
  Vector6d sigma;
  for (int i = 0; i < 6; ++i)  // numpy's sqrt(maximum(d, 0)): NaN stays NaN
    sigma(i) = std::sqrt(std::max(covariance(i, i), 0.0));
  Eigen::Matrix3d R_f = R;
  out.p = p;
  filter_step(s, dt, R_f, out.p, twist, bias, P, out.R_meas, p_meas, sigma, accel, has_rate,
              rate);
  const Eigen::Quaterniond q(R_f);
  out.quaternion << q.x(), q.y(), q.z(), q.w();
  Eigen::Quaterniond read(q.w(), q.x(), q.y(), q.z());
  const double norm = read.norm();
  if (!std::isfinite(norm) || norm < 1e-6)
    throw std::invalid_argument("filter_step_on_estimate: the filtered rotation is no rotation");
  read.normalize();
  out.R = read.toRotationMatrix();
  return out;
}

}  // namespace hct_rov
