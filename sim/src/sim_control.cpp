#include "coharvest/sim/sim_control.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace coharvest::sim {
namespace {

std::string format(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace

// ---------------------------------------------------------------- TrajectoryFollower

void TrajectoryFollower::start(double start_time_s, const core::JointVector6& current,
                               std::vector<TrajectoryKnot> knots) {
  if (knots.empty()) {
    throw std::invalid_argument("a joint trajectory needs at least one point");
  }
  double previous = -1.0;
  for (std::size_t i = 0; i < knots.size(); ++i) {
    const double t = knots[i].time_from_start_s;
    if (!std::isfinite(t) || t < 0.0 || !(t > previous)) {
      throw std::invalid_argument("points[" + std::to_string(i) + "].time_from_start is " + format(t) +
                                  " s; times must increase from >= 0");
    }
    previous = t;
  }
  start_time_s_ = start_time_s;
  from_ = current;
  knots_ = std::move(knots);
}

void TrajectoryFollower::cancel() { knots_.clear(); }

double TrajectoryFollower::endTime() const {
  return knots_.empty() ? start_time_s_ : start_time_s_ + knots_.back().time_from_start_s;
}

bool TrajectoryFollower::finishedAt(double t_s) const { return knots_.empty() || t_s >= endTime(); }

std::optional<core::JointVector6> TrajectoryFollower::targetAt(double t_s) const {
  if (knots_.empty()) {
    return std::nullopt;
  }
  const double tau = t_s - start_time_s_;
  if (tau >= knots_.back().time_from_start_s) {
    return knots_.back().positions;
  }
  const auto next = std::upper_bound(knots_.begin(), knots_.end(), tau, [](double value, const TrajectoryKnot& k) {
    return value < k.time_from_start_s;
  });
  if (next == knots_.begin()) {
    // Before the first knot: from the position the arm had when the trajectory started.
    // tau < t1 here, so t1 > 0 whenever tau > 0.
    const double t1 = knots_.front().time_from_start_s;
    if (tau <= 0.0) {
      return from_;
    }
    const double s = tau / t1;
    return ((1.0 - s) * from_ + s * knots_.front().positions).eval();
  }
  const TrajectoryKnot& a = *(next - 1);
  const TrajectoryKnot& b = *next;
  const double h = b.time_from_start_s - a.time_from_start_s;
  const double s = (tau - a.time_from_start_s) / h;
  if (a.velocities && b.velocities) {
    const double s2 = s * s;
    const double s3 = s2 * s;
    const double h00 = 2 * s3 - 3 * s2 + 1;
    const double h10 = s3 - 2 * s2 + s;
    const double h01 = -2 * s3 + 3 * s2;
    const double h11 = s3 - s2;
    return (h00 * a.positions + h10 * h * *a.velocities + h01 * b.positions + h11 * h * *b.velocities).eval();
  }
  return ((1.0 - s) * a.positions + s * b.positions).eval();
}

std::optional<core::JointVector6> TrajectoryFollower::velocityAt(double t_s) const {
  if (knots_.empty()) {
    return std::nullopt;
  }
  const double tau = t_s - start_time_s_;
  if (tau <= 0.0 || tau >= knots_.back().time_from_start_s) {
    return core::JointVector6::Zero().eval();
  }
  const auto next = std::upper_bound(knots_.begin(), knots_.end(), tau, [](double value, const TrajectoryKnot& k) {
    return value < k.time_from_start_s;
  });
  if (next == knots_.begin()) {
    return ((knots_.front().positions - from_) / knots_.front().time_from_start_s).eval();
  }
  const TrajectoryKnot& a = *(next - 1);
  const TrajectoryKnot& b = *next;
  const double h = b.time_from_start_s - a.time_from_start_s;
  if (a.velocities && b.velocities) {
    // d/dt of targetAt's Hermite basis: (d/ds) / h.
    const double s = (tau - a.time_from_start_s) / h;
    const double s2 = s * s;
    const double d00 = 6 * s2 - 6 * s;
    const double d10 = 3 * s2 - 4 * s + 1;
    const double d01 = -6 * s2 + 6 * s;
    const double d11 = 3 * s2 - 2 * s;
    return ((d00 * a.positions + d01 * b.positions) / h + d10 * *a.velocities + d11 * *b.velocities).eval();
  }
  return ((b.positions - a.positions) / h).eval();
}

// ---------------------------------------------------------------- FixedRateSchedule

FixedRateSchedule::FixedRateSchedule(double rate_hz) : rate_hz_(rate_hz) {
  if (!std::isfinite(rate_hz) || rate_hz <= 0.0) {
    throw std::invalid_argument("a publication rate must be a finite number > 0 Hz, not " + format(rate_hz));
  }
}

double FixedRateSchedule::nextDue() const { return static_cast<double>(next_index_) / rate_hz_; }

bool FixedRateSchedule::due(double t_s) {
  // A nanosecond of slack: t accumulates physics steps in floating point.
  constexpr double kSlack = 1e-9;
  if (t_s + kSlack < nextDue()) {
    return false;
  }
  const auto passed = static_cast<std::uint64_t>(std::floor((t_s + kSlack) * rate_hz_)) + 1;
  missed_ += passed - next_index_ - 1;
  next_index_ = passed;
  ++fired_;
  return true;
}

// ---------------------------------------------------------------- RealTimePacer

RealTimePacer::RealTimePacer(double real_time_factor, double max_lag_s)
    : factor_(real_time_factor), max_lag_s_(max_lag_s) {
  if (!std::isfinite(real_time_factor) || real_time_factor < 0.0) {
    throw std::invalid_argument("the real-time factor must be >= 0 (0: as fast as possible), not " +
                                format(real_time_factor));
  }
  if (!std::isfinite(max_lag_s) || max_lag_s < 0.0) {
    throw std::invalid_argument("the pacer's lag allowance must be >= 0 s, not " + format(max_lag_s));
  }
}

void RealTimePacer::anchor(double sim_s, double wall_s) {
  anchor_sim_s_ = sim_s;
  anchor_wall_s_ = wall_s;
}

double RealTimePacer::waitBefore(double sim_s, double wall_s) {
  if (factor_ == 0.0) {
    return 0.0;
  }
  const double target_wall = anchor_wall_s_ + (sim_s - anchor_sim_s_) / factor_;
  const double wait = target_wall - wall_s;
  if (wait < -max_lag_s_) {
    // Behind: carry on from here at the asked pace rather than racing to catch up.
    ++reanchors_;
    anchor(sim_s, wall_s);
    return 0.0;
  }
  return std::max(0.0, wait);
}

// ---------------------------------------------------------------- RealTimeFactorMeter

void RealTimeFactorMeter::sample(double sim_s, double wall_s) {
  samples_.push_back({sim_s, wall_s});
  // Keep one sample at or before the window's start so that the span covers the window.
  std::size_t drop = 0;
  while (drop + 1 < samples_.size() && samples_[drop + 1].wall_s <= wall_s - window_s_) {
    ++drop;
  }
  samples_.erase(samples_.begin(), samples_.begin() + static_cast<std::ptrdiff_t>(drop));
}

double RealTimeFactorMeter::factor() const {
  if (samples_.size() < 2) {
    return 0.0;
  }
  const double wall = samples_.back().wall_s - samples_.front().wall_s;
  if (wall <= 0.0) {
    return 0.0;
  }
  return (samples_.back().sim_s - samples_.front().sim_s) / wall;
}

// ---------------------------------------------------------------- limits

std::string jointLimitViolation(const core::RobotModel& model, const core::JointVector6& q, const std::string& what) {
  const auto& joints = model.joints();
  for (std::size_t j = 0; j < joints.size() && j < 6; ++j) {
    const core::JointLimits& limits = joints[j].limits;
    const double value = q[static_cast<Eigen::Index>(j)];
    if (!std::isfinite(value) || value < limits.lower || value > limits.upper) {
      return what + ": joint '" + joints[j].name + "' is " + format(value) + " rad; its limits are [" +
             format(limits.lower) + ", " + format(limits.upper) + "] rad";
    }
  }
  return {};
}

}  // namespace coharvest::sim
