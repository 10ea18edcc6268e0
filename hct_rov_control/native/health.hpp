// The actuator monitor's judging of one sample, compiled (hct_rov_control/health.py holds the
// rules in words, the failures, the trials and the messages; this is the arithmetic it runs
// twice a control step): the commands in force around a sample's stamp, the evidence it
// gives per actuator, and the disagreement and agreement clocks.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>

#include <Eigen/Dense>

namespace hct_rov {

/// health.HealthSettings: the thresholds [N], fractions and times [s] the judging uses.
struct MonitorSettings {
  double detection_time, cable_min_command, cable_loss_fraction, thrust_tolerance,
      thrust_tolerance_fraction, thrust_settle_time, thruster_time_constant, arming_time,
      telemetry_latency, max_gap, sample_timeout, take_up_time, thruster_probe_force;
};

constexpr std::int64_t kModeHold = 2;   // hct_rov_msgs/WinchCommand.MODE_HOLD
/// How long drums ring after they lock [s]: a lock stops a moving vehicle as a spring, and
/// the barely damped cables ring for a few tenths of a second (slack throughout 70-90 ms of
/// it, on a starved machine). A slack reading in that time waits `detection_time`.
constexpr double kLockRinging = 0.3;
constexpr std::int64_t kModeSlack = 3;  // hct_rov_msgs/WinchCommand.MODE_SLACK

/// What one sample asks of the caller.
enum class Verdict : int {
  kNothing = 0,   ///< no event can be due
  kLoadLost = 1,  ///< every judged cable slack at once (`lost()` says which)
  kDue = 2,       ///< a clock may have run out, or an actuator is on trial: check each one
};

/// The commands sent, by stamp, and what a healthy thruster reports between them: entry k is
/// stamp c_k [s], tensions (m), thrusts (p) and e_k, the force a healthy thruster reports at
/// c_k (the earlier commands through the spin-up lag).
class CommandHistory {
 public:
  CommandHistory(Eigen::Index m, Eigen::Index p, double time_constant)
      : m_(m), p_(p), T_(time_constant) {}

  bool empty() const { return entries_.empty(); }
  double last_stamp() const { return entries_.back().stamp; }

  void add(double stamp, const Eigen::VectorXd& tensions, const Eigen::VectorXd& thrusts) {
    Entry e{stamp, tensions, thrusts, Eigen::VectorXd::Zero(p_)};
    if (!entries_.empty()) e.lagged = expected(entries_.back(), stamp);
    entries_.push_back(std::move(e));
  }

  /// Drops what no sample stamped after t [s] can need (the entry in force at t stays).
  void forget_before(double t) {
    const std::ptrdiff_t k = in_force(t);
    if (k > 0) entries_.erase(entries_.begin(), entries_.begin() + k);
  }

  /// Over [start, end] [s]: the lowest and highest commanded tension (m) and the lowest and
  /// highest force a healthy thruster reports (p); false when no command was in force at
  /// `start`. Between two commands the lagged force is monotone, so its extremes are at the
  /// window's ends and at the commands' stamps.
  bool window(double start, double end, Eigen::VectorXd& t_low, Eigen::VectorXd& t_high,
              Eigen::VectorXd& f_low, Eigen::VectorXd& f_high) const {
    const std::ptrdiff_t k0 = in_force(start + 1e-9);
    if (k0 < 0) return false;
    const std::ptrdiff_t k1 = in_force(end + 1e-9);
    const Eigen::VectorXd e0 = expected(entries_[k0], start), e1 = expected(entries_[k1], end);
    f_low = e0.cwiseMin(e1);
    f_high = e0.cwiseMax(e1);
    t_low = t_high = entries_[k0].tensions;
    for (std::ptrdiff_t k = k0 + 1; k <= k1; ++k) {
      f_low = f_low.cwiseMin(entries_[k].lagged);
      f_high = f_high.cwiseMax(entries_[k].lagged);
      t_low = t_low.cwiseMin(entries_[k].tensions);
      t_high = t_high.cwiseMax(entries_[k].tensions);
    }
    return true;
  }

 private:
  struct Entry {
    double stamp;
    Eigen::VectorXd tensions, thrusts, lagged;
  };

  Eigen::VectorXd expected(const Entry& e, double tau) const {
    return e.thrusts + (e.lagged - e.thrusts) * std::exp(-std::max(tau - e.stamp, 0.0) / T_);
  }

  /// The index of the last entry stamped at or before t, -1 before the first.
  std::ptrdiff_t in_force(double t) const {
    const auto it = std::upper_bound(entries_.begin(), entries_.end(), t,
                                     [](double v, const Entry& e) { return v < e.stamp; });
    return (it - entries_.begin()) - 1;
  }

  Eigen::Index m_, p_;
  double T_;
  std::deque<Entry> entries_;
};

/// The evidence each sample gives, and the clocks it runs: per actuator (cables, then
/// thrusters) the first stamp of the current disagreement (`since`) and of consistent
/// evidence (`agree`), NaN when none.
class MonitorCore {
 public:
  MonitorCore(Eigen::Index m, Eigen::Index p, const MonitorSettings& s)
      : m_(m), p_(p), s_(s), history_(m, p, s.thruster_time_constant),
        since_(Eigen::VectorXd::Constant(m + p, kNaN)), agree_(since_),
        taking_up_(Eigen::Array<bool, Eigen::Dynamic, 1>::Zero(m)),
        take_up_until_(Eigen::VectorXd::Zero(m)),
        locked_at_(Eigen::VectorXd::Constant(m, -std::numeric_limits<double>::infinity())),
        lost_(taking_up_),
        modes_(Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>::Zero(m)) {}

  Eigen::VectorXd& since() { return since_; }
  Eigen::VectorXd& agree() { return agree_; }
  const Eigen::VectorXd& t_low() const { return t_low_; }
  const Eigen::VectorXd& f_low() const { return f_low_; }
  const Eigen::VectorXd& f_high() const { return f_high_; }
  const Eigen::Array<bool, Eigen::Dynamic, 1>& lost() const { return lost_; }

  /// Judge nothing until `arming_time` after t [s], and restart every clock.
  void hold(double t) {
    judge_from_ = t + s_.arming_time;
    forget_evidence();
  }
  bool armed(double t) const { return t >= judge_from_ - 1e-9; }
  /// Whether the cables are still being taken up at t [s] after a load was let go.
  bool in_take_up(double t) const { return t < cables_from_ - 1e-9; }
  /// A load let go of at t [s]: no cable is judged for `take_up_time` (the vehicle bounces on
  /// them, and a taut reading in a bounce says nothing of the next slack one).
  void take_up(double t) {
    cables_from_ = t + s_.take_up_time;
    slack_since_ = kNaN;
    since_.head(m_).setConstant(kNaN);
    agree_.head(m_).setConstant(kNaN);
  }
  void forget_evidence() {
    since_.setConstant(kNaN);
    agree_.setConstant(kNaN);
    slack_since_ = kNaN;
  }
  void forget_commands_before(double t) { history_.forget_before(t); }

  /// The commands sent at `stamp` [s]; false when already known (a replay sends them again).
  bool command(double stamp, const Eigen::VectorXd& tensions, const Eigen::VectorXd& thrusts,
               const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>& modes) {
    if (!history_.empty()) {
      const double last = history_.last_stamp();
      if (stamp <= last) return false;
      if (stamp - last > s_.max_gap + 1e-9) {  // a gap: late commands may still be executing
        commands_from_ = stamp + s_.telemetry_latency;
        since_.setConstant(kNaN);
      }
      for (Eigen::Index i = 0; i < m_; ++i) {
        if (modes_(i) == kModeSlack && modes(i) != kModeSlack) {  // out of slack: taken up
          taking_up_(i) = true;
          take_up_until_(i) = stamp + s_.take_up_time;
        }
        if (modes_(i) != kModeHold && modes(i) == kModeHold) locked_at_(i) = stamp;
      }
    } else {
      for (Eigen::Index i = 0; i < m_; ++i)
        if (modes(i) == kModeHold) locked_at_(i) = stamp;
    }
    history_.add(stamp, tensions, thrusts);
    modes_ = modes;
    return true;
  }

  /// One sample of stream 0 (load cells, m) or 1 (ESC telemetry, p) stamped `stamp`, judged
  /// at `now` [s]; `probing`: an actuator is on trial.
  Verdict judge(double now, double stamp, int stream, const Eigen::VectorXd& values,
                bool probing) {
    const Eigen::Index first = stream == 0 ? 0 : m_, n = stream == 0 ? m_ : p_;
    const double last = last_stamp_[stream];
    if (!(stamp > last)) return Verdict::kNothing;  // a repeat, or stamped in the past
    last_stamp_[stream] = stamp;
    if (std::isfinite(last) && stamp - last > s_.max_gap + 1e-9)
      // A gap: the hardware may be working through late commands (after an outage longer
      // than a timeout, a restarted driver, from rest).
      stream_from_[stream] = stamp + (stamp - last > s_.sample_timeout ? s_.arming_time
                                                                       : s_.telemetry_latency);
    auto since = since_.segment(first, n), agree = agree_.segment(first, n);
    if (!history_.window(stamp - s_.telemetry_latency, stamp, t_low_, t_high_, f_low_, f_high_) ||
        now - stamp > s_.sample_timeout + 1e-9 ||
        stamp < std::max({stream_from_[stream], commands_from_, judge_from_}) - 1e-9) {
      since.setConstant(kNaN);
      agree.setConstant(kNaN);
      return Verdict::kNothing;
    }
    // A NaN reading fails every comparison: never bad, never good.
    const auto finite = values.array().isFinite();
    Eigen::Array<bool, Eigen::Dynamic, 1> bad(n), judged(n);
    if (stream == 0) {
      for (Eigen::Index i = 0; i < n; ++i) {
        judged(i) = t_low_(i) >= s_.cable_min_command;
        bad(i) = judged(i) && values(i) < s_.cable_loss_fraction * t_low_(i);
        // Out of slack: judged from the first taut reading, or after the take-up time.
        if ((judged(i) && !bad(i) && finite(i)) || stamp >= take_up_until_(i))
          taking_up_(i) = false;
        judged(i) = judged(i) && !taking_up_(i) && stamp >= cables_from_ - 1e-9;
        bad(i) = bad(i) && judged(i) && finite(i);
      }
    } else {
      const auto tolerance = [this](double f) {
        return s_.thrust_tolerance + s_.thrust_tolerance_fraction * std::abs(f);
      };
      const auto sign = [](double v) { return static_cast<double>((v > 0.0) - (v < 0.0)); };
      for (Eigen::Index j = 0; j < n; ++j) {
        const double lo = f_low_(j), hi = f_high_(j), v = values(j);
        bad(j) = v < lo - tolerance(lo) || v > hi + tolerance(hi);
        // Evidence of health needs a force a dead thruster could not fake.
        judged(j) = bad(j) || std::min(std::abs(lo), std::abs(hi)) *
                                      static_cast<double>(sign(lo) == sign(hi)) >=
                                  0.5 * s_.thruster_probe_force;
        bad(j) = bad(j) && finite(j);
      }
    }
    if (stream == 0 && common_cause_ && bad.count() >= 2 && (bad == (judged && finite)).all()) {
      // Slack on tension-controlled drums is a load let go of: they reel in at once. Drums
      // that have just locked (a weigh) throw every cable slack for tens of milliseconds when
      // the vehicle bounces on them (a 250 kg grasp that sagged before the lock: 70-90 ms),
      // so there it is a load lost only once it has lasted `detection_time`; until then, no
      // evidence. Once the ringing is over, slack on locked drums is as sudden as any: an
      // object dropped in the weigh frees the vehicle, and each tenth of a second costs speed.
      bool ringing = true;
      for (Eigen::Index i = 0; i < n; ++i)
        ringing = ringing && (!bad(i) || (modes_(i) == kModeHold &&
                                          stamp - locked_at_(i) < kLockRinging));
      if (!ringing) return load_lost(stamp, bad);
      if (std::isnan(slack_since_)) slack_since_ = stamp;
      if (stamp - slack_since_ >= s_.detection_time - 1e-9) return load_lost(stamp, bad);
      return Verdict::kNothing;
    }
    if (stream == 0) slack_since_ = kNaN;
    const Eigen::Array<bool, Eigen::Dynamic, 1> good = finite && !bad && judged;
    if (stream == 0 && good.any()) common_cause_ = true;  // taut again: the next is a new event
    bool due = probing;
    const double wait = s_.detection_time + (stream == 1 ? s_.thrust_settle_time : 0.0);
    for (Eigen::Index i = 0; i < n; ++i) {
      since(i) = bad(i) ? (std::isnan(since(i)) ? stamp : since(i)) : kNaN;
      agree(i) = good(i) ? (std::isnan(agree(i)) ? stamp : agree(i)) : kNaN;
      due = due || stamp - since(i) >= wait - 1e-9;  // false for NaN: no disagreement
    }
    return due ? Verdict::kDue : Verdict::kNothing;
  }

 private:
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  /// Every judged cable slack at once: a load let go of (`take_up`), said once until a cable
  /// reads taut again.
  Verdict load_lost(double stamp, const Eigen::Array<bool, Eigen::Dynamic, 1>& lost) {
    common_cause_ = false;
    slack_since_ = kNaN;
    lost_ = lost;
    take_up(stamp);
    return Verdict::kLoadLost;
  }

  Eigen::Index m_, p_;
  MonitorSettings s_;
  CommandHistory history_;
  Eigen::VectorXd since_, agree_;
  Eigen::Array<bool, Eigen::Dynamic, 1> taking_up_;  ///< cables out of slack, not yet taut
  Eigen::VectorXd take_up_until_;
  Eigen::VectorXd locked_at_;  ///< per cable: the stamp of the command that locked its drum
  Eigen::Array<bool, Eigen::Dynamic, 1> lost_;
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> modes_;  ///< the last winch modes
  Eigen::VectorXd t_low_, t_high_, f_low_, f_high_;       ///< the last sample's window
  double cables_from_ = -std::numeric_limits<double>::infinity();  ///< see take_up
  bool common_cause_ = true;  ///< every judged cable slack at once may be a load lost
  double slack_since_ = kNaN;  ///< every judged cable slack on ringing drums since this stamp
  double last_stamp_[2] = {-INFINITY, -INFINITY};   ///< per stream: cells 0, ESC 1
  double stream_from_[2] = {-INFINITY, -INFINITY};  ///< per stream: judge from this stamp
  double commands_from_ = -INFINITY;                ///< after a gap in the commands
  double judge_from_ = -INFINITY;                   ///< after a safe hold
};

}  // namespace hct_rov
