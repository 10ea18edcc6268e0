// Forward kinetostatics: Levenberg-Marquardt on the weighted residuals of estimation.py (which
// documents the model). Compiled because each estimate evaluates the residuals and their
// Jacobian 4-5 times, about 90 us each in numpy against a few here.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>
#include <pinocchio/math.hpp>
#include <pinocchio/spatial.hpp>

#include "dynamics.hpp"
#include "kinematics.hpp"

namespace hct_rov {

/// One standard deviation of each residual.
struct Noise {
  double encoder;    ///< [m]
  double load_cell;  ///< [N]
  double thrust;     ///< [N]
  double force;      ///< [N] unmodelled force in the equilibrium
  double moment;     ///< [N m]
  double imu;        ///< [rad]
  double depth;      ///< [m]
};

/// One measurement, prepared by Estimator.prepare (masks are 0 or 1).
struct KinetostaticProblem {
  Eigen::VectorXd L;           ///< paid-out lengths [m] (m)
  Eigen::VectorXd t_meas;      ///< load cells, 0 where unusable or released [N] (m)
  Eigen::VectorXd f_cmd;       ///< commanded thrusts [N] (p)
  Eigen::VectorXd taut;        ///< the load cell says taut (m)
  Eigen::VectorXd length_ok;   ///< the encoder reads a usable length of a cable not released (m)
  Eigen::VectorXd tension_w;   ///< 1 where the tension prior counts (m)
  std::optional<Eigen::Matrix3d> R_imu;  ///< IMU orientation oRb
  std::optional<double> depth;           ///< height of the body origin [m]
  double stretch = 0.0;        ///< 1 / EA [1/N]
  /// sum of F_k r_k over the static vertical forces F_k [N] at body points r_k [N m]: their
  /// moment is z x (R lever_sum)
  Eigen::Vector3d lever_sum = Eigen::Vector3d::Zero();
  double vertical = 0.0;       ///< net static vertical force [N]
  Vector6d inertial = Vector6d::Zero();  ///< inertial part of tau, fixed at the first guess
  Eigen::VectorXd lo, hi;      ///< bounds on [t; f] (m + p)
};

/// How a measurement's readings are screened (estimation.Estimator's settings).
struct Screening {
  double load_cell_floor;          ///< a load cell below it reads wrong [N] (-5 sigma)
  Eigen::VectorXd tension_ceiling; ///< ... above it [N] (m)
  double slack_tension;            ///< a cable reading less is slack [N]
  double stretch;                  ///< 1 / EA [1/N]
  Eigen::VectorXd lo, hi;          ///< bounds on [t; f] (m + p)
};

/// One measurement, screened into a problem: x0 = [t_meas; f_cmd] starts the solve, and bit
/// k of each mask is cable k's encoder unreadable, its load cell unreadable, its cable left
/// out as slack (or released).
struct ScreenedMeasurement {
  KinetostaticProblem problem;
  Eigen::VectorXd x0;
  std::uint64_t bad_encoders = 0, bad_load_cells = 0, excluded = 0;
};

/// estimation.Estimator.prepare's rules. NaN fails every comparison, so a NaN reading is an
/// unreadable one. A released cable reads load-cell noise around 0 N, often above the slack
/// tension: taken as taut, its paid-out drum would drag the estimate by decimetres, so its
/// tension is held at 0. Without its load cell a cable counts as taut when its length is
/// read: the equilibrium and the bounds then decide its tension. The inertial part of tau is
/// taken at the starting guess R (it hardly changes over the millimetres an estimate moves;
/// zero at rest), the static one from `body`.
inline ScreenedMeasurement screen_measurement(
    const Screening& s, const Eigen::VectorXd& L_raw, const Eigen::VectorXd& t_raw,
    const std::optional<Eigen::VectorXd>& released, const Eigen::VectorXd& f_cmd,
    const std::optional<Eigen::Matrix3d>& R_imu, const std::optional<double>& depth,
    const Body& body, const Eigen::Matrix3d& R, const std::optional<Vector6d>& twist,
    const std::optional<Vector6d>& accel) {
  const Eigen::Index m = s.tension_ceiling.size(), n = s.lo.size();
  expect_size("lengths", L_raw.size(), m);
  expect_size("tensions", t_raw.size(), m);
  expect_size("thrusts", f_cmd.size(), n - m);
  if (released) expect_size("released", released->size(), m);
  if (!f_cmd.allFinite()) throw std::invalid_argument("thrusts: must be finite");
  if (m > 64) throw std::invalid_argument("cables: at most 64");
  ScreenedMeasurement out;
  KinetostaticProblem& q = out.problem;
  q.L.resize(m);
  q.t_meas.resize(m);
  q.taut.resize(m);
  q.length_ok.resize(m);
  q.tension_w.resize(m);
  q.hi = s.hi;
  for (Eigen::Index k = 0; k < m; ++k) {
    const bool length_ok = L_raw(k) > 0.0 && L_raw(k) < std::numeric_limits<double>::infinity();
    const bool tension_ok = t_raw(k) >= s.load_cell_floor && t_raw(k) <= s.tension_ceiling(k);
    const bool freed = released && (*released)(k) != 0.0;
    q.L(k) = length_ok ? L_raw(k) : 1.0;
    q.t_meas(k) = tension_ok && !freed ? t_raw(k) : 0.0;
    const bool taut = (tension_ok ? q.t_meas(k) >= s.slack_tension : true) && !freed;
    q.taut(k) = taut;
    q.length_ok(k) = length_ok && !freed;
    q.tension_w(k) = tension_ok || freed;
    if (freed) q.hi(k) = 0.0;
    const std::uint64_t bit = std::uint64_t{1} << k;
    if (!length_ok) out.bad_encoders |= bit;
    if (!tension_ok) out.bad_load_cells |= bit;
    if (!taut) out.excluded |= bit;
  }
  q.f_cmd = f_cmd;
  q.R_imu = R_imu;
  q.depth = depth;
  q.stretch = s.stretch;
  q.lever_sum = body.lever_sum;
  q.vertical = -body.vertical_force;
  const Vector6d v = twist ? *twist : Vector6d::Zero();
  const Vector6d a = accel ? *accel : Vector6d::Zero();
  const bool moving = (v.array() != 0.0).any() || (a.array() != 0.0).any();
  q.inertial = moving ? body.inertial_wrench(R, v, a) : Vector6d::Zero();
  q.lo = s.lo;
  out.x0.resize(n);
  out.x0 << q.t_meas, f_cmd;
  return out;
}

/// The state of the unknowns: the pose oMb and x = [t; f].
struct KinetostaticState {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::VectorXd x;
};

struct KinetostaticSolution {
  KinetostaticState state;
  Eigen::VectorXd r;  ///< weighted residuals at the solution
  Eigen::MatrixXd J;  ///< their Jacobian w.r.t. [dp; dtheta; dt; df]
  double cost = 0.0;  ///< r'r
  int iterations = 0;
  bool converged = false;
  /// The pose block of (J'J)^-1: world-axes position and rotation vector; inf when J'J is
  /// not positive definite. J counts the slack cables' bounds within kBoundMargin of binding.
  Eigen::Matrix<double, 6, 6> covariance;
  /// Of the weighted pose Jacobian J[:, :6]; inf when it is rank deficient.
  double condition_number = 0.0;
};

/// A slack cable's bound within this of binding [m] counts in the covariance.
constexpr double kBoundMargin = 0.01;

class KinetostaticSolver {
 public:
  KinetostaticSolver(Geometry geometry, Noise noise, int max_iterations, double tolerance)
      : g_(std::move(geometry)), noise_(noise), max_iterations_(max_iterations),
        tolerance_(tolerance) {
    w_eq_ << Eigen::Vector3d::Constant(1.0 / noise.force), Eigen::Vector3d::Constant(1.0 / noise.moment);
  }

  const Geometry& geometry() const { return g_; }

  /// Throws std::invalid_argument unless the problem and x fit this geometry (Eigen does not
  /// check sizes in a release build).
  void check(const KinetostaticProblem& q, const Eigen::VectorXd& x) const {
    const Eigen::Index m = g_.m(), n = m + g_.p();
    expect_size("L", q.L.size(), m);
    expect_size("t_meas", q.t_meas.size(), m);
    expect_size("taut", q.taut.size(), m);
    expect_size("length_ok", q.length_ok.size(), m);
    expect_size("tension_w", q.tension_w.size(), m);
    expect_size("f_cmd", q.f_cmd.size(), g_.p());
    expect_size("lo", q.lo.size(), n);
    expect_size("hi", q.hi.size(), n);
    expect_size("x", x.size(), n);
  }

  /// Weighted residuals r and Jacobian J w.r.t. [dp; dtheta; dt; df] (world axes; the pose
  /// moves as p + dp, exp(dtheta) R). `bound_margin` [m]: a slack cable's bound gets a row
  /// of J once its gap is within this of the paid-out length, not only once it exceeds it,
  /// with the slack added to the encoder's sigma (the covariance's J; r is the same).
  void residuals(const KinetostaticProblem& q, const KinetostaticState& s, Eigen::VectorXd& r,
                 Eigen::MatrixXd& J, double bound_margin = 0.0) {
    const Eigen::Index m = g_.m(), pn = g_.p(), n = m + pn, cols = 6 + n;
    const Eigen::Index rows = m + 6 + n + (q.R_imu ? 3 : 0) + (q.depth ? 1 : 0);
    r.resize(rows);
    J.setZero(rows, cols);
    const Eigen::VectorXd l = wrench_matrix(g_, s.p, s.R, W_, lever_);
    const auto t = s.x.head(m);
    const auto f = s.x.tail(pn);

    // Lengths: a taut cable's is a measurement; a slack one's bounds the gap from above only.
    for (Eigen::Index i = 0; i < m; ++i) {
      const double gap = l(i) - q.L(i) * (1.0 + t(i) * q.stretch);
      const bool read = q.length_ok(i) > 0.5, taut = q.taut(i) > 0.5;
      r(i) = read && (taut || gap > 0.0) ? gap / noise_.encoder : 0.0;
      if (read && (taut || gap > -bound_margin)) {
        const double sigma = noise_.encoder + (taut ? 0.0 : std::max(-gap, 0.0));
        J.row(i).head<6>() = -W_.col(i).transpose() / sigma;  // virtual work
        J(i, 6 + i) = -q.L(i) * q.stretch / sigma;
      }
    }
    // Equilibrium: W x - tau, tau = the static wrench (exact in R) + the inertial part.
    const Eigen::Vector3d rz = s.R * q.lever_sum;
    Vector6d tau = q.inertial;
    tau(2) += q.vertical;
    tau(3) -= rz(1);
    tau(4) += rz(0);
    r.segment<6>(m) = (W_ * s.x - tau).cwiseProduct(w_eq_);
    J.block(m, 0, 6, cols) = w_eq_.asDiagonal() * equilibrium_rows(s, l, q.lever_sum);
    // Priors on the tensions (load cells) and thrusts (commands).
    const Eigen::Index k = m + 6;
    for (Eigen::Index i = 0; i < m; ++i) {
      r(k + i) = (t(i) - q.t_meas(i)) * q.tension_w(i) / noise_.load_cell;
      J(k + i, 6 + i) = q.tension_w(i) / noise_.load_cell;
    }
    for (Eigen::Index j = 0; j < pn; ++j) {
      r(k + m + j) = (f(j) - q.f_cmd(j)) / noise_.thrust;
      J(k + m + j, 6 + m + j) = 1.0 / noise_.thrust;
    }
    Eigen::Index row = k + n;
    if (q.R_imu) {
      const Eigen::Matrix3d E = q.R_imu->transpose() * s.R;
      r.segment<3>(row) = pinocchio::log3(E) / noise_.imu;
      Eigen::Matrix3d Jlog;
      pinocchio::Jlog3(E, Jlog);
      J.block<3, 3>(row, 3) = Jlog * s.R.transpose() / noise_.imu;
      row += 3;
    }
    if (q.depth) {
      r(row) = (s.p(2) - *q.depth) / noise_.depth;
      J(row, 2) = 1.0 / noise_.depth;
    }
  }

  /// Levenberg-Marquardt from `start` (x is clipped into the bounds first).
  KinetostaticSolution solve(const KinetostaticProblem& q, KinetostaticState start) {
    check(q, start.x);
    KinetostaticSolution out;
    KinetostaticState& s = out.state;
    s = std::move(start);
    s.x = s.x.cwiseMax(q.lo).cwiseMin(q.hi);
    residuals(q, s, out.r, out.J);
    out.cost = out.r.squaredNorm();
    double mu = 1e-3;
    KinetostaticState cand;
    Eigen::VectorXd r_new;
    Eigen::MatrixXd J_new;
    // The normal equations go in buffers kept from call to call (the same products, the same
    // bits, without their allocations); H_ of out.J as it stands is the covariance's J'J too.
    Eigen::MatrixXd& H = H_;
    Eigen::MatrixXd& A = A_;
    Eigen::VectorXd& rhs = rhs_;
    Eigen::VectorXd& step = step_;
    bool H_of_J = false;
    for (out.iterations = 1; out.iterations <= max_iterations_; ++out.iterations) {
      H.noalias() = out.J.transpose() * out.J;
      H_of_J = true;
      A = H;
      A.diagonal() += mu * (H.diagonal().array() + 1e-12).matrix();
      rhs.noalias() = out.J.transpose() * out.r;
      rhs = -rhs;
      llt_.compute(A);
      if (llt_.info() == Eigen::Success)
        step = llt_.solve(rhs);
      else
        step = A.lu().solve(rhs);
      const bool small = step.norm() < tolerance_ * (1.0 + s.x.norm());
      if (small && mu <= 1e-3) {
        // A nearly Gauss-Newton step this short: the solution to tolerance; evaluating the
        // residuals once more to take it would only confirm it.
        out.converged = true;
        break;
      }
      cand.R = pinocchio::exp3(Eigen::Vector3d(step.segment<3>(3))) * s.R;
      cand.p = s.p + step.head<3>();
      cand.x = (s.x + step.tail(step.size() - 6)).cwiseMax(q.lo).cwiseMin(q.hi);
      residuals(q, cand, r_new, J_new);
      const double new_cost = r_new.squaredNorm();
      if (new_cost <= out.cost) {
        const bool small_gain = out.cost - new_cost <= 1e-10 * out.cost;
        std::swap(s, cand);
        std::swap(out.r, r_new);
        std::swap(out.J, J_new);
        H_of_J = false;
        out.cost = new_cost;
        mu = std::max(mu / 3.0, 1e-9);
        if (small || small_gain || out.cost < 1e-24) {
          out.converged = true;
          break;
        }
      } else {
        mu *= 4.0;
        if (mu > 1e8) break;
      }
    }
    out.iterations = std::min(out.iterations, max_iterations_);
    // A slack cable whose gap is within s of the paid-out length bounds the pose to about
    // s: the vehicle cannot move away from its anchor by more, and the other anchors' bounds
    // keep it from moving toward it. Counted so in the covariance, a neutral vehicle resting
    // on just-taut cables (the start, a safe hold) has the pose its bounds, the IMU and the
    // depth give; without, its x and y would seem free, and no estimate would go out until
    // the allocator tensioned cables it cannot tension without one.
    const Eigen::MatrixXd* Jc = &out.J;
    Eigen::MatrixXd J_bounds;
    if (((q.length_ok.array() > 0.5) && (q.taut.array() <= 0.5)).any()) {
      residuals(q, s, r_new, J_bounds, kBoundMargin);
      Jc = &J_bounds;
    }
    // The first 6 columns of (J'J)^-1 are all the covariance needs.
    if (Jc != &out.J || !H_of_J) H.noalias() = Jc->transpose() * *Jc;
    const Eigen::LLT<Eigen::MatrixXd>& llt = llt_.compute(H);
    if (llt.info() == Eigen::Success)
      out.covariance = llt.solve(Eigen::MatrixXd::Identity(out.J.cols(), 6)).topRows<6>();
    else
      out.covariance.setConstant(std::numeric_limits<double>::infinity());
    const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(Jc->leftCols<6>()).singularValues();
    out.condition_number = sv(5) > 0.0 ? sv(0) / sv(5) : std::numeric_limits<double>::infinity();
    return out;
  }

 private:
  /// d(W x - tau)/d[dp; dtheta; t; f] (6, 6 + m + p), the static part of tau exact.
  ///
  /// Cable i pulls t_i u_i at r_i = R b_i: du/dp = -P_i, du/dtheta = P_i [r_i]x with
  /// P_i = (I - u_i u_i') / l_i; its moment r_i x t_i u_i also turns with r_i. A thruster's
  /// world column only rotates: d(R w)/dtheta = -[R w]x.
  Eigen::MatrixXd equilibrium_rows(const KinetostaticState& s, const Eigen::VectorXd& l,
                                   const Eigen::Vector3d& lever_sum) const {
    const Eigen::Index m = g_.m(), n = W_.cols();
    Eigen::MatrixXd J(6, 6 + n);
    J.rightCols(n) = W_;
    const auto t = s.x.head(m);
    const Eigen::VectorXd c = t.cwiseQuotient(l);
    // Every sum of c_i g g' over g in {u, r x u, r} is a block of one 9x9 product.
    Eigen::Matrix<double, 9, Eigen::Dynamic> G(9, m);
    G << W_.leftCols(m), lever_;
    const Eigen::Matrix<double, 9, 9> P = (G * c.asDiagonal()) * G.transpose();
    const Eigen::Matrix3d Q = (lever_ * t.asDiagonal()) * W_.topLeftCorner(3, m).transpose();
    const Vector6d thrust = W_.rightCols(n - m) * s.x.tail(n - m);
    const Eigen::Vector3d rc = lever_ * c;
    const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
    J.block<3, 3>(0, 0) = P.block<3, 3>(0, 0) - c.sum() * I;
    J.block<3, 3>(0, 3) = P.block<3, 3>(0, 3) + pinocchio::skew(Eigen::Vector3d(rc - thrust.head<3>()));
    J.block<3, 3>(3, 0) = P.block<3, 3>(3, 0) - pinocchio::skew(rc);
    Eigen::Matrix3d B = P.block<3, 3>(6, 6) + P.block<3, 3>(3, 3) + Q -
                        pinocchio::skew(Eigen::Vector3d(thrust.tail<3>()));
    // The static moment of tau is z x (R v), v = lever_sum; d/dtheta of -tau is
    // [z]x [R v]x = (R v) z' - (z . R v) I.
    const Eigen::Vector3d a = s.R * lever_sum;
    B -= (P.block<3, 3>(6, 6).trace() + Q.trace() + a(2)) * I;
    B.col(2) += a;
    J.block<3, 3>(3, 3) = B;
    return J;
  }

  Geometry g_;
  Noise noise_;
  int max_iterations_;
  double tolerance_;
  Vector6d w_eq_;
  Matrix6Xd W_;
  Eigen::Matrix3Xd lever_;
  // solve()'s workspace: the normal equations J'J, J'J + mu diag, -J'r, the step, the LLT.
  Eigen::MatrixXd H_, A_;
  Eigen::VectorXd rhs_, step_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

/// One estimate (estimation.Estimator.estimate): the measurement screened, then solved from
/// the pose (R, p) and the screened x0; `pose` is [p; roll, pitch, yaw] of the solution
/// (pinocchio's matrixToRpy, as se3_to_pose).
struct KinetostaticEstimate {
  ScreenedMeasurement screened;
  KinetostaticSolution solution;
  Vector6d pose;
};

inline KinetostaticEstimate estimate_pose(
    KinetostaticSolver& solver, const Screening& s, const Eigen::VectorXd& lengths,
    const Eigen::VectorXd& tensions, const std::optional<Eigen::VectorXd>& released,
    const Eigen::VectorXd& thrusts, const std::optional<Eigen::Matrix3d>& R_imu,
    const std::optional<double>& depth, const Body& body, const Eigen::Matrix3d& R,
    const Eigen::Vector3d& p, const std::optional<Vector6d>& twist,
    const std::optional<Vector6d>& accel) {
  KinetostaticEstimate out;
  out.screened = screen_measurement(s, lengths, tensions, released, thrusts, R_imu, depth, body,
                                    R, twist, accel);
  out.solution = solver.solve(out.screened.problem, KinetostaticState{R, p, out.screened.x0});
  out.pose << out.solution.state.p, pinocchio::rpy::matrixToRpy(out.solution.state.R);
  return out;
}

}  // namespace hct_rov
