#pragma once

// coharvest_sim's streaming mode: the SimWorld stepped in sim time and moved over Fast DDS as
// the two UR5s and their wrist D435s would be (see sim/README.md for the topics and rates).
// The loop lives here, not in main(), so that it can be driven by a test or a benchmark.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <memory>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/sim/fault_injection.hpp"
#include "coharvest/sim/scene.hpp"
#include "coharvest/sim/sim_world.hpp"

namespace coharvest::sim {

struct SimNodeOptions {
  double real_time_factor = 1.0;  ///< sim s per wall s; 0 = as fast as possible
  double camera_hz = 15.0;        ///< both wrist cameras, sim time; 0 = no frames
  double joint_state_hz = 125.0;  ///< rt/<arm>/joint_states, sim time
  double gripper_state_hz = 20.0; ///< rt/<arm>/gripper_state, sim time
  double clock_hz = 50.0;         ///< rt/sim/clock, sim time (wall time while paused)
  double ground_truth_hz = 5.0;   ///< rt/sim/ground_truth, sim time, and on every apple change
  /// rt/sim/heartbeat, WALL time: liveliness is a wall-clock lease. 4 Hz, as the coordinator's:
  /// qos.xml's heartbeat deadline is 0.5 s, which a 2 Hz beat would miss on any jitter.
  double heartbeat_hz = 4.0;
  double duration_s = 0.0;        ///< stop after this much sim time; 0 = until asked to stop
  bool start_paused = false;
  double log_interval_s = 5.0;    ///< wall seconds between progress lines
  int domain_id = 0;
  std::filesystem::path profile_file;  ///< Fast DDS profile (resolved by the caller)
  SimWorldConfig world;
  CameraFaults faults;  ///< injected camera faults (none by default)
};

/// What a run did, for the final log line and for benchmarks.
struct SimNodeSummary {
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
  std::uint64_t frames_scheduled = 0;  ///< camera ticks x cameras
  std::uint64_t frames_published = 0;
  std::uint64_t frames_dropped = 0;    ///< by --drop-frames: scheduled, not rendered nor published
  std::uint64_t apples_holed = 0;      ///< apple-frames whose depth --depth-holes-on-apples punched
  std::uint64_t joint_states_published = 0;
  double render_wait_s = 0.0;  ///< wall time the loop waited for the renderer
  [[nodiscard]] double realTimeFactor() const { return wall_time_s > 0.0 ? sim_time_s / wall_time_s : 0.0; }
};

/// Hooks the process gives the loop (signal flags); both are polled on the loop's thread.
struct SimNodeControls {
  std::function<bool()> stop_requested;    ///< true: finish the run
  std::function<bool()> toggle_requested;  ///< true once per pause/resume request
};

/// Owns the SimWorld and one DDS participant; run() streams until stopped or the duration passes.
class SimNode {
 public:
  /// Throws std::invalid_argument for unusable options (the message names the option),
  /// core::InputError / std::runtime_error when the DDS participant cannot be created.
  SimNode(const SceneDescription& scene, const core::RobotModel& model, core::D435CameraModel camera,
          SimNodeOptions options, std::ostream& log);
  ~SimNode();
  SimNode(const SimNode&) = delete;
  SimNode& operator=(const SimNode&) = delete;

  SimNodeSummary run(const SimNodeControls& controls);

  [[nodiscard]] const SimWorld& world() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace coharvest::sim
