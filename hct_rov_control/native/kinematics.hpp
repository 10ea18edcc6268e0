// Cable and thruster wrench matrix of a hybrid cable-thruster vehicle (paper eq. 2, 5, 6, 7,
// typos fixed). The one implementation: kinematics.py, the estimator and the allocator call it.
#pragma once

#include <stdexcept>
#include <string>

#include <Eigen/Dense>

namespace hct_rov {

/// Eigen does not check sizes in a release build: every compiled entry point checks its
/// inputs with this, naming the vector, rather than read past its end.
inline void expect_size(const char* name, Eigen::Index size, Eigen::Index want) {
  if (size != want)
    throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(want) +
                                " entries, got " + std::to_string(size));
}

using Matrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// The constant geometry of one model.
struct Geometry {
  Eigen::Matrix3Xd anchors;      ///< a_i, world [m] (3, m)
  Eigen::Matrix3Xd attachments;  ///< b_i, body [m] (3, m)
  Matrix6Xd thruster_body;       ///< [v_j; c_j x v_j], body axes (6, p)

  Eigen::Index m() const { return anchors.cols(); }
  Eigen::Index p() const { return thruster_body.cols(); }
};

/// Writes [W_c W_t] (6, m + p) at position p [m] and rotation R = oRb into W, and the levers
/// R b_i (3, m) into lever; returns the cable lengths l_i = |a_i - (p + R b_i)| [m] (m).
///
/// Column i < m is [u_i; (R b_i) x u_i], u_i the unit pull from the vehicle to the anchor;
/// column m + j is the body column rotated, since (R c) x (R v) = R (c x v).
inline Eigen::VectorXd wrench_matrix(const Geometry& g, const Eigen::Vector3d& p,
                                     const Eigen::Matrix3d& R, Matrix6Xd& W,
                                     Eigen::Matrix3Xd& lever) {
  const Eigen::Index m = g.m(), n = m + g.p();
  if (W.cols() != n) W.resize(6, n);
  lever.noalias() = R * g.attachments;
  Eigen::VectorXd lengths(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const Eigen::Vector3d d = g.anchors.col(i) - p - lever.col(i);
    lengths(i) = d.norm();
    const Eigen::Vector3d u = d / lengths(i);
    W.col(i).head<3>() = u;
    W.col(i).tail<3>() = lever.col(i).cross(u);
  }
  W.block(0, m, 3, g.p()).noalias() = R * g.thruster_body.topRows<3>();
  W.block(3, m, 3, g.p()).noalias() = R * g.thruster_body.bottomRows<3>();
  return lengths;
}

/// [W_c W_t] [t; f] (6,): the wrench cable tensions t (m) and thrusts f (p) [N] give at
/// position p [m] and rotation R, world axes about the body origin.
inline Vector6d actuator_wrench(const Geometry& g, const Eigen::Vector3d& p,
                                const Eigen::Matrix3d& R,
                                const Eigen::Ref<const Eigen::VectorXd>& tensions,
                                const Eigen::Ref<const Eigen::VectorXd>& thrusts) {
  if (tensions.size() != g.m())
    throw std::invalid_argument("tensions: expected " + std::to_string(g.m()) + " values");
  if (thrusts.size() != g.p())
    throw std::invalid_argument("thrusts: expected " + std::to_string(g.p()) + " values");
  thread_local Matrix6Xd W;
  thread_local Eigen::Matrix3Xd lever;
  wrench_matrix(g, p, R, W, lever);
  return W.leftCols(g.m()) * tensions + W.rightCols(g.p()) * thrusts;
}

}  // namespace hct_rov
