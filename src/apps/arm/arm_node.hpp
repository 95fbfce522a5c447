#pragma once

// The arm process: one ArmDriver, the inference thread, the control thread that runs one
// command at a time, and the DDS endpoints the coordinator talks to. main() only parses options.
//
// Threads: DDS listeners only post to the node's queue; the main thread drains it (commands,
// e-stop, path requests), publishes the heartbeat (4 Hz) and the periodic status (2 Hz); the
// control thread runs one command at a time through control::ArmSkills; the inference thread
// (control::InferenceWorker) runs YOLO + localization on the newest frame only; the driver
// (drivers::SimArmDriver) has its own thread that takes the simulator's topics.
//
// Writes: rt/<arm>/detections (every inferred frame), rt/<arm>/observations (frames at rest at a
//   viewpoint or waypoint, at_viewpoint = true), rt/<arm>/state (ArmStatus at every command start
//   and end, and at status_hz), rt/grasp_arm|search_arm/heartbeat, rt/search/path_proposal
//   (Search arm); through the driver rt/<arm>/joint_trajectory, joint_command (holds),
//   gripper_command.
// Reads: rt/<arm>/command, rt/estop, rt/search/path_request (Search arm),
//   rt/coordinator/graph_snapshot (grasp.known_apple_share > 0); through the driver
//   rt/<arm>/joint_states, camera/rgbd, gripper_state, rt/sim/clock.

#include <atomic>
#include <filesystem>
#include <memory>
#include <string>

#include "coharvest/control/arm_config.hpp"

namespace coharvest::apps {

struct ArmNodeOptions {
  control::ArmConfig config;
  int domain_id = 0;
  std::string dds_profile;         ///< empty: $COHARVEST_DDS_PROFILE or the shipped localhost profile
  double connect_timeout_s = 30.0; ///< wall seconds to wait for the simulator's first joint state
  /// Search arm: write a picture of each In-Image RRT-Connect attempt here; empty: none.
  std::filesystem::path connect_picture_dir;
};

class ArmNode {
 public:
  /// Loads the model, detector and camera, creates the participant and endpoints. Throws
  /// core::InputError for a bad file named by the config, std::runtime_error for DDS failures.
  explicit ArmNode(ArmNodeOptions options);
  ~ArmNode();
  ArmNode(const ArmNode&) = delete;
  ArmNode& operator=(const ArmNode&) = delete;

  /// Runs until `stop` is set; returns the exit code.
  int run(const std::atomic<bool>& stop);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace coharvest::apps
