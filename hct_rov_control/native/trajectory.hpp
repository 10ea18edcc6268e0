// A quintic segment's sample (hct_rov_control/trajectory.py holds it in words), compiled: the
// one implementation of `Segment.sample`.
//
//   q(tau) = sum_k c_k tau^k, tau = (t - t0) / T in [0, 1]: [position; r], R = R0 exp3(r)
//   world rate      R Jr(r) r'                (R r' when r stays on one axis)
//   angular accel   d/dt of the rate          (R r'' on one axis; else a central difference)
#pragma once

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <pinocchio/math.hpp>
#include <pinocchio/spatial.hpp>

#include "dynamics.hpp"

namespace hct_rov {

using QuinticCoefficients = Eigen::Matrix<double, 6, 6, Eigen::RowMajor>;
using Vector18d = Eigen::Matrix<double, 18, 1>;

/// q, dq/dt, d2q/dt2 of one instant.
struct QuinticState {
  Vector6d q, dq, ddq;
};

class QuinticSegment {
 public:
  /// c: row k multiplies tau^k, one column per axis [m, rad]; T [s]; R0 the start rotation;
  /// one_axis: the segment leaves a rotation at rest (r stays on one axis).
  QuinticSegment(const QuinticCoefficients& c, double T, const Eigen::Matrix3d& R0,
                 bool one_axis)
      : c_(c), T_(T), R0_(R0), one_axis_(one_axis) {}

  QuinticState q(double tau) const {
    Eigen::Matrix<double, 6, 1> powers, d1, d2;
    powers << 1.0, tau, std::pow(tau, 2), std::pow(tau, 3), std::pow(tau, 4), std::pow(tau, 5);
    d1 << 0.0, 1.0, 2 * tau, 3 * std::pow(tau, 2), 4 * std::pow(tau, 3), 5 * std::pow(tau, 4);
    d2 << 0.0, 0.0, 2.0, 6 * tau, 12 * std::pow(tau, 2), 20 * std::pow(tau, 3);
    QuinticState s;
    s.q = c_.transpose() * powers;
    s.dq = c_.transpose() * d1 / T_;
    s.ddq = c_.transpose() * d2 / std::pow(T_, 2);
    return s;
  }

  /// The world angular rate R0 exp3(r) Jr(r) r' [rad/s].
  Eigen::Vector3d omega(const Eigen::Vector3d& r, const Eigen::Vector3d& dr) const {
    Eigen::Matrix3d J;
    pinocchio::Jexp3<pinocchio::SETTO>(r, J);
    return R0_ * pinocchio::exp3(r) * J * dr;
  }

  /// [pose (X, Y, Z, roll, pitch, yaw); twist; accel] (18,) at tau in [0, 1], world axes;
  /// at rest at tau = 1, and leaving with the start's rates at tau = 0.
  Vector18d sample(double tau) const {
    const QuinticState s = q(tau);
    const Eigen::Vector3d r = s.q.tail<3>();
    const Eigen::Matrix3d R = R0_ * pinocchio::exp3(r);
    Vector18d out = Vector18d::Zero();
    out.head<3>() = s.q.head<3>();
    out.segment<3>(3) = pinocchio::rpy::matrixToRpy(R);
    const bool inside = 0.0 < tau && tau < 1.0;
    if (inside || tau == 0.0) {
      out.segment<3>(6) = s.dq.head<3>();
      out.segment<3>(12) = s.ddq.head<3>();
    }
    if (inside && one_axis_) {
      out.segment<3>(9) = R * s.dq.tail<3>();
      out.segment<3>(15) = R * s.ddq.tail<3>();
    } else if (inside) {
      // The exact derivative of the rate needs d/dt Jr; a central difference on the
      // closed-form rate is accurate to about 1e-9 here.
      const double h = 1e-5 * T_;
      const QuinticState a = q(std::min(tau + h / T_, 1.0));
      const QuinticState b = q(std::max(tau - h / T_, 0.0));
      out.segment<3>(9) = omega(r, s.dq.tail<3>());
      out.segment<3>(15) = (omega(a.q.tail<3>(), a.dq.tail<3>()) -
                            omega(b.q.tail<3>(), b.dq.tail<3>())) / (2 * h);
    } else if (tau == 0.0) {
      out.segment<3>(9) = omega(r, s.dq.tail<3>());
      out.segment<3>(15) = R0_ * s.ddq.tail<3>();
    }
    return out;
  }

 private:
  QuinticCoefficients c_;
  double T_;
  Eigen::Matrix3d R0_;
  bool one_axis_;
};

}  // namespace hct_rov
