#pragma once

// The pure parts of the simulator's streaming loop: following a time-parameterized joint
// trajectory, deciding which fixed-rate publications are due at a sim time, pacing sim time
// against the wall clock and measuring the real-time factor reached. No clock is read here
// and no middleware is touched, so each part is unit-tested with plain numbers.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "coharvest/core/robot_model.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"

namespace coharvest::sim {

/// One knot of a joint trajectory.
struct TrajectoryKnot {
  core::JointVector6 positions = core::JointVector6::Zero();   ///< rad
  std::optional<core::JointVector6> velocities;                ///< rad/s, if the sender gave them
  double time_from_start_s = 0.0;                              ///< strictly increasing, >= 0
};

/// Turns a trajectory into joint targets at sim time t. Between two knots that both carry
/// velocities the target follows the cubic Hermite curve through them; otherwise it moves
/// linearly. Before the first knot it moves linearly from where the arm was when the
/// trajectory started (at the start time) to the first knot; after the last knot it holds it.
class TrajectoryFollower {
 public:
  /// Replaces any trajectory being followed. Throws std::invalid_argument when `knots` is
  /// empty or its times do not increase from >= 0 (the message names the knot).
  void start(double start_time_s, const core::JointVector6& current, std::vector<TrajectoryKnot> knots);
  void cancel();
  [[nodiscard]] bool active() const { return !knots_.empty(); }
  /// The target at `t_s`; nullopt when no trajectory is being followed.
  [[nodiscard]] std::optional<core::JointVector6> targetAt(double t_s) const;
  /// The rate of change of targetAt at `t_s` (rad/s): zero before the start and after the last
  /// knot, the curve's derivative between knots; nullopt when no trajectory is being followed.
  [[nodiscard]] std::optional<core::JointVector6> velocityAt(double t_s) const;
  /// True once `t_s` is at or past the last knot's time (the target then stays at the last knot).
  [[nodiscard]] bool finishedAt(double t_s) const;
  [[nodiscard]] double endTime() const;

 private:
  double start_time_s_ = 0.0;
  core::JointVector6 from_ = core::JointVector6::Zero();
  std::vector<TrajectoryKnot> knots_;
};

/// Ticks at exactly k / rate_hz (k = 0, 1, 2, ...) of sim time, so that rates do not drift
/// however the physics step divides the period.
class FixedRateSchedule {
 public:
  /// Throws std::invalid_argument unless rate_hz is finite and > 0.
  explicit FixedRateSchedule(double rate_hz);
  /// True when a tick fell due at or before `t_s` (within a nanosecond) since the last call
  /// that returned true; ticks passed over in one call count once (see missed()).
  [[nodiscard]] bool due(double t_s);
  [[nodiscard]] double nextDue() const;
  [[nodiscard]] double rate() const { return rate_hz_; }
  [[nodiscard]] std::uint64_t fired() const { return fired_; }
  /// Ticks that fell due within a call that already fired one (the caller stepped too far).
  [[nodiscard]] std::uint64_t missed() const { return missed_; }

 private:
  double rate_hz_;
  std::uint64_t next_index_ = 0;
  std::uint64_t fired_ = 0;
  std::uint64_t missed_ = 0;
};

/// Paces sim time against the wall clock at a real-time factor R (sim s per wall s). R = 0
/// runs as fast as possible. When the loop falls behind by more than `max_lag_s` of wall time
/// (rendering took longer than the sim time it covers), the pace is re-anchored at the present
/// instead of rushing to catch up: sim time then simply runs slower than asked.
class RealTimePacer {
 public:
  /// Throws std::invalid_argument for a negative or non-finite factor or lag.
  explicit RealTimePacer(double real_time_factor, double max_lag_s = 0.05);
  void anchor(double sim_s, double wall_s);
  /// Wall seconds to wait before sim time may reach `sim_s`, seen at wall time `wall_s`
  /// (0 when it may go now; may re-anchor).
  [[nodiscard]] double waitBefore(double sim_s, double wall_s);
  [[nodiscard]] double factor() const { return factor_; }
  [[nodiscard]] std::uint64_t reanchors() const { return reanchors_; }

 private:
  double factor_;
  double max_lag_s_;
  double anchor_sim_s_ = 0.0;
  double anchor_wall_s_ = 0.0;
  std::uint64_t reanchors_ = 0;
};

/// The real-time factor reached over a sliding window of (sim, wall) samples.
class RealTimeFactorMeter {
 public:
  explicit RealTimeFactorMeter(double window_s = 2.0) : window_s_(window_s) {}
  void sample(double sim_s, double wall_s);
  /// Sim seconds per wall second over the window; 0 before two samples a wall interval apart.
  [[nodiscard]] double factor() const;

 private:
  struct Sample {
    double sim_s;
    double wall_s;
  };
  double window_s_;
  std::vector<Sample> samples_;
};

/// Empty when every joint of `q` lies inside the model's limits, else a sentence naming the
/// first joint outside, its value and its limits ("<what>: joint 'elbow_joint' is 3.5 rad;
/// its limits are [-3.14159, 3.14159] rad").
[[nodiscard]] std::string jointLimitViolation(const core::RobotModel& model, const core::JointVector6& q,
                                              const std::string& what);

}  // namespace coharvest::sim
