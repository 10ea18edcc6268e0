// The static capacity of a hybrid cable-thruster vehicle at a pose (capacity.py documents it):
// the available wrench set of a set of healthy actuators in hyperplane form, by hyperplane
// shifting (Gouttefarde & Krut 2010), and from it the largest payload the set holds.
//
// The set {W x : x_min <= x <= x_max} is a zonotope in R^6. Each facet is parallel to five
// independent columns of W, so its normal is orthogonal to them; every 5-column subset gives
// one candidate normal n (a unit vector, from a QR of the 6 x 5 block), and the set is
//     h-(n) <= n.w <= h+(n),   h+-(n) = sum_j max/min(n.w_j x_max_j, n.w_j x_min_j).
// A subset that is not independent still gives a supporting direction (a valid but loose
// constraint), so no subset needs to be told apart. A lost actuator leaves the set: the
// subsets that hold it are skipped and its terms subtracted from the row sums, so one QR per
// subset and pose serves every fault case.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "kinematics.hpp"

namespace hct_rov {

/// The payload interval of one fault case at one pose: w0 + m d lies in the (shrunk) set for
/// every m in [lo, hi]; lo > hi when no payload does. `full_rank` is false when the healthy
/// columns do not span R^6 (the hyperplane form is then incomplete: the caller asks an LP).
struct CaseCapacity {
  double hi = 0.0, lo = 0.0;
  int hi_facet = -1, lo_facet = -1;  ///< 2 * subset + (0: the h+ side, 1: the h- side)
  bool full_rank = true;
};

/// Per-pose work arrays, one per thread.
struct CapacityScratch {
  Matrix6Xd W;
  Eigen::Matrix3Xd lever;
  Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> N;  ///< unit normals (S, 6)
  Eigen::MatrixXd P;       ///< n_s . w_j (S, n)
  Eigen::MatrixXd hp, hm;  ///< per-column terms of h+ and h- (S, n)
  Eigen::VectorXd hp_sum, hm_sum, shift, a, b;  ///< (S)
};

class CapacityCore {
 public:
  /// x_min, x_max (n): every actuator's bounds [N]; removed[k]: the columns lost in case k.
  CapacityCore(Eigen::VectorXd x_min, Eigen::VectorXd x_max,
               std::vector<std::vector<int>> removed)
      : x_min_(std::move(x_min)), x_max_(std::move(x_max)), removed_(std::move(removed)) {
    const int n = static_cast<int>(x_min_.size());
    expect_size("x_max", x_max_.size(), n);
    if (n < 5) throw std::invalid_argument("capacity: at least 5 actuators, got " + std::to_string(n));
    for (int j = 0; j < n; ++j)
      if (!(x_min_(j) <= x_max_(j)))
        throw std::invalid_argument("capacity: x_min > x_max at actuator " + std::to_string(j));
    std::vector<int> c(5);
    for (int i = 0; i < 5; ++i) c[i] = i;
    for (;;) {  // every 5-subset of 0..n-1, lexicographic
      subsets_.push_back({c[0], c[1], c[2], c[3], c[4]});
      int i = 4;
      while (i >= 0 && c[i] == n - 5 + i) --i;
      if (i < 0) break;
      ++c[i];
      for (int k = i + 1; k < 5; ++k) c[k] = c[k - 1] + 1;
    }
    for (const auto& lost : removed_) {
      std::vector<char> gone(n, 0);
      for (int j : lost) {
        if (j < 0 || j >= n) throw std::invalid_argument("capacity: removed column outside 0..n-1");
        gone[j] = 1;
      }
      std::vector<int> keep;
      for (int s = 0; s < static_cast<int>(subsets_.size()); ++s) {
        bool ok = true;
        for (int j : subsets_[s]) ok = ok && !gone[j];
        if (ok) keep.push_back(s);
      }
      valid_.push_back(std::move(keep));
    }
  }

  int n() const { return static_cast<int>(x_min_.size()); }
  int cases() const { return static_cast<int>(removed_.size()); }
  int subsets() const { return static_cast<int>(subsets_.size()); }

  /// The normals and support values of every subset at position p, rotation R, with the
  /// margin box's half widths r [N, N m] (a symmetric box: its support is sum |n_i| r_i).
  void prepare(const Geometry& g, const Eigen::Vector3d& p, const Eigen::Matrix3d& R,
               const Vector6d& w0, const Vector6d& d, const Vector6d& r,
               CapacityScratch& s) const {
    const int n = this->n(), S = subsets();
    if (g.m() + g.p() != n) throw std::invalid_argument("capacity: geometry has another actuator count");
    wrench_matrix(g, p, R, s.W, s.lever);
    s.N.resize(S, 6);
    Eigen::Matrix<double, 6, 5> A;
    for (int k = 0; k < S; ++k) {
      for (int c = 0; c < 5; ++c) A.col(c) = s.W.col(subsets_[k][c]);
      Eigen::HouseholderQR<Eigen::Matrix<double, 6, 5>> qr(A);
      Vector6d e = Vector6d::Zero();
      e(5) = 1.0;
      s.N.row(k) = (qr.householderQ() * e).transpose();
    }
    s.P.noalias() = s.N * s.W;
    s.hp.resize(S, n);
    s.hm.resize(S, n);
    for (int j = 0; j < n; ++j) {
      const auto hi = s.P.col(j) * x_max_(j), lo = s.P.col(j) * x_min_(j);
      s.hp.col(j) = hi.cwiseMax(lo);
      s.hm.col(j) = hi.cwiseMin(lo);
    }
    s.hp_sum = s.hp.rowwise().sum();
    s.hm_sum = s.hm.rowwise().sum();
    s.shift = s.N.cwiseAbs() * r;
    s.a.noalias() = s.N * d;
    s.b.noalias() = s.N * w0;
  }

  /// The payload interval of case k at the prepared pose.
  CaseCapacity payload(int k, const CapacityScratch& s) const {
    CaseCapacity out;
    out.hi = std::numeric_limits<double>::infinity();
    out.lo = -std::numeric_limits<double>::infinity();
    const auto& lost = removed_.at(k);
    const double tiny = 1e-12;
    double widest = 0.0, narrowest = std::numeric_limits<double>::infinity();
    for (int sidx : valid_[k]) {
      double hp = s.hp_sum(sidx), hm = s.hm_sum(sidx);
      for (int j : lost) {
        hp -= s.hp(sidx, j);
        hm -= s.hm(sidx, j);
      }
      const double width = hp - hm;
      widest = std::max(widest, width);
      narrowest = std::min(narrowest, width);
      const double upper = hp - s.shift(sidx) - s.b(sidx);  // n.(m d) <= upper
      const double lower = hm + s.shift(sidx) - s.b(sidx);  // n.(m d) >= lower
      const double a = s.a(sidx);
      if (a > tiny) {
        consider_hi(out, upper / a, 2 * sidx);
        consider_lo(out, lower / a, 2 * sidx + 1);
      } else if (a < -tiny) {
        consider_hi(out, lower / a, 2 * sidx + 1);
        consider_lo(out, upper / a, 2 * sidx);
      } else if (upper < 0.0 || lower > 0.0) {  // no payload moves this facet: w0 is out
        consider_hi(out, -std::numeric_limits<double>::infinity(), upper < 0.0 ? 2 * sidx : 2 * sidx + 1);
      }
    }
    out.full_rank = !valid_[k].empty() && narrowest > 1e-9 * std::max(widest, 1.0);
    return out;
  }

  /// The capacity margin of case k at wrench w (CASPR's CapacityMarginMetric): the signed
  /// distance from w to the nearest facet of the set [N, N m taken alike], and that facet.
  std::pair<double, int> margin(int k, const Vector6d& w, const CapacityScratch& s) const {
    double best = std::numeric_limits<double>::infinity();
    int facet = -1;
    const auto& lost = removed_.at(k);
    for (int sidx : valid_[k]) {
      double hp = s.hp_sum(sidx), hm = s.hm_sum(sidx);
      for (int j : lost) {
        hp -= s.hp(sidx, j);
        hm -= s.hm(sidx, j);
      }
      const double nw = s.N.row(sidx).dot(w);
      if (hp - nw < best) best = hp - nw, facet = 2 * sidx;
      if (nw - hm < best) best = nw - hm, facet = 2 * sidx + 1;
    }
    return {best, facet};
  }

  /// Which bound each actuator sits at on a facet: +1 x_max, -1 x_min, 0 free (in the facet's
  /// plane, or lost in case k).
  Eigen::VectorXi limits(int k, int facet, const CapacityScratch& s) const {
    const int n = this->n();
    Eigen::VectorXi out = Eigen::VectorXi::Zero(n);
    if (facet < 0) return out;
    const int sidx = facet / 2;
    const double side = facet % 2 == 0 ? 1.0 : -1.0;
    const double tol = 1e-9 * s.P.row(sidx).cwiseAbs().maxCoeff();
    std::vector<char> gone(n, 0);
    for (int j : removed_.at(k)) gone[j] = 1;
    for (int j = 0; j < n; ++j) {
      const double v = side * s.P(sidx, j);
      if (gone[j] || std::abs(v) <= tol || x_max_(j) == x_min_(j)) continue;
      out(j) = v > 0.0 ? 1 : -1;
    }
    return out;
  }

 private:
  static void consider_hi(CaseCapacity& out, double value, int facet) {
    if (value < out.hi) out.hi = value, out.hi_facet = facet;
  }
  static void consider_lo(CaseCapacity& out, double value, int facet) {
    if (value > out.lo) out.lo = value, out.lo_facet = facet;
  }

  Eigen::VectorXd x_min_, x_max_;
  std::vector<std::vector<int>> removed_;
  std::vector<std::array<int, 5>> subsets_;
  std::vector<std::vector<int>> valid_;
};

}  // namespace hct_rov
