// The allocation QP of allocation.py (which documents it) on proxsuite's C++ API, with the
// kinematics and the checks of the result in the same call: from Python every step would
// otherwise pay ~30 us of numpy and binding overhead around proxsuite's ~20 us solve.
#pragma once

#include <chrono>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <pinocchio/math.hpp>
#include <proxsuite/proxqp/dense/dense.hpp>

#include "kinematics.hpp"

namespace hct_rov {

using BoolVector = Eigen::Matrix<bool, Eigen::Dynamic, 1>;

/// One proxsuite dense QP over z = [x_active; s]: min 1/2 z'Hz + g'z, A z = b, lb <= z <= ub,
/// kept alive, updated and warm-started; a step that does not converge leaves it to start
/// afresh.
class WrenchQp {
 public:
  WrenchQp(const Eigen::VectorXd& H_diag, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub,
           int max_iter, int max_iter_in, double eps_abs)
      : qp_(H_diag.size(), 6, 0, true, proxsuite::proxqp::HessianType::Diagonal),
        H_(H_diag.asDiagonal()), lb_(lb), ub_(ub) {
    auto& s = qp_.settings;
    s.eps_abs = eps_abs;
    s.eps_rel = 0.0;
    s.verbose = false;
    s.initial_guess = proxsuite::proxqp::InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT;
    s.max_iter = max_iter;
    s.max_iter_in = max_iter_in;
  }

  /// Solves at equality matrix A (6, k + 6) and right-hand side b; true when converged.
  bool solve(const Eigen::MatrixXd& A, const Vector6d& b, const Eigen::VectorXd& g) {
    if (ready_) {
      qp_.update(std::nullopt, g, A, b, std::nullopt, std::nullopt, std::nullopt, std::nullopt,
                 std::nullopt);
    } else {
      qp_.init(H_, g, A, b, std::nullopt, std::nullopt, std::nullopt, lb_, ub_);
      ready_ = true;
    }
    qp_.solve();
    const bool solved =
        qp_.results.info.status == proxsuite::proxqp::QPSolverOutput::PROXQP_SOLVED;
    if (!solved) ready_ = false;
    return solved;
  }

  const Eigen::VectorXd& z() const { return qp_.results.x; }
  int iterations() const { return static_cast<int>(qp_.results.info.iter); }

 private:
  proxsuite::proxqp::dense::QP<double> qp_;
  Eigen::MatrixXd H_;
  Eigen::VectorXd lb_, ub_;
  bool ready_ = false;
};

/// Bounds and capacity limits of [t; f] over every actuator (n = m + p); disabled ones have
/// x_min = x_max = 0 and no capacity.
struct ActuatorBox {
  Eigen::VectorXd x_min, x_max;
  Eigen::VectorXd near;        ///< how close to a capacity limit counts as at it [N]
  BoolVector low_is_capacity;  ///< f_min of an active thruster (t_min is no capacity)
  BoolVector high_is_capacity;
};

/// What a step's solution gives, over every actuator.
struct Settled {
  Eigen::VectorXd x;         ///< [t; f] inside the box [N] (n)
  Vector6d achieved;         ///< W x [N, N m]
  Vector6d error;            ///< wanted - achieved
  double violation = 0.0;    ///< largest excursion of the raw solution beyond a bound [N]
  BoolVector at_capacity;    ///< (n)
};

/// The allocator's per-configuration state: the kinematics at the pose, the primary QP, the
/// best-effort QP (the slack priced lower), and the box of the result. cols are the active
/// actuators' indices into [t; f]; H and the bounds lb, ub are over z = [x_active; s]; caps
/// are each QP's (max_iter, max_iter_in).
class AllocationCore {
 public:
  AllocationCore(Geometry geometry, std::vector<Eigen::Index> cols, ActuatorBox box,
                 const Eigen::VectorXd& H_diag, const Eigen::VectorXd& H_best_effort_diag,
                 const Eigen::VectorXd& lb, const Eigen::VectorXd& ub, Eigen::Vector2i caps,
                 Eigen::Vector2i best_effort_caps, double eps_abs)
      : g_(std::move(geometry)), cols_(std::move(cols)), box_(std::move(box)),
        primary_(H_diag, lb, ub, caps(0), caps(1), eps_abs),
        best_effort_(H_best_effort_diag, lb, ub, best_effort_caps(0), best_effort_caps(1), eps_abs),
        A_(Eigen::MatrixXd::Zero(6, static_cast<Eigen::Index>(cols_.size()) + 6)) {
    A_.rightCols<6>() = -Eigen::Matrix<double, 6, 6>::Identity();
  }

  Eigen::Index k() const { return static_cast<Eigen::Index>(cols_.size()); }
  const Matrix6Xd& W() const { return W_; }

  /// [W_c W_t] and the cable lengths at gamma = [X, Y, Z, roll, pitch, yaw].
  void set_pose(const Vector6d& pose) {
    set_pose(pose.head<3>(), pinocchio::rpy::rpyToMatrix(pose(3), pose(4), pose(5)));
  }

  /// ... at position p [m] and rotation R = oRb.
  void set_pose(const Eigen::Vector3d& p, const Eigen::Matrix3d& R) {
    lengths_ = wrench_matrix(g_, p, R, W_, lever_);
    for (Eigen::Index j = 0; j < k(); ++j) A_.col(j) = W_.col(cols_[j]);
  }

  /// The cable lengths at the last pose [m] (m).
  const Eigen::VectorXd& lengths() const { return lengths_; }

  /// The primary (or best-effort) QP at the current pose; z = [x_active; s] on return.
  bool solve(bool best_effort, const Vector6d& wanted, const Eigen::VectorXd& g, int& iterations,
             double& seconds) {
    if (g.size() != k() + 6)
      throw std::invalid_argument("g: expected k + 6 = " + std::to_string(k() + 6) + " entries");
    WrenchQp& qp = best_effort ? best_effort_ : primary_;
    const auto t0 = std::chrono::steady_clock::now();
    const bool solved = qp.solve(A_, wanted, g);
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    iterations = qp.iterations();
    z_ = qp.z();
    return solved;
  }

  const Eigen::VectorXd& z() const { return z_; }

  /// The active actuators' forces x_active (k) spread over [t; f], projected into the box and
  /// checked against it, with the wrench they make.
  Settled settle(const Eigen::VectorXd& x_active, const Vector6d& wanted) const {
    Settled out;
    const Eigen::Index n = W_.cols();
    Eigen::VectorXd raw = Eigen::VectorXd::Zero(n);
    for (Eigen::Index j = 0; j < k(); ++j) raw(cols_[j]) = x_active(j);
    out.violation = std::max({(box_.x_min - raw).maxCoeff(), (raw - box_.x_max).maxCoeff(), 0.0});
    out.x = raw.cwiseMax(box_.x_min).cwiseMin(box_.x_max);
    out.achieved = W_ * out.x;
    out.error = wanted - out.achieved;
    out.at_capacity = (box_.high_is_capacity.array() &&
                       (out.x - (box_.x_max - box_.near)).array() >= 0.0) ||
                      (box_.low_is_capacity.array() &&
                       (out.x - (box_.x_min + box_.near)).array() <= 0.0);
    return out;
  }

 private:
  Geometry g_;
  std::vector<Eigen::Index> cols_;
  ActuatorBox box_;
  WrenchQp primary_, best_effort_;
  Eigen::MatrixXd A_;  ///< [W_active -I]
  Matrix6Xd W_;
  Eigen::Matrix3Xd lever_;
  Eigen::VectorXd lengths_;
  Eigen::VectorXd z_;
};

}  // namespace hct_rov
