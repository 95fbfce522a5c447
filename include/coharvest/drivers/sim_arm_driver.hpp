#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

#include "coharvest/control/arm_driver.hpp"
#include "coharvest/transport/message_queue.hpp"
#include "coharvest/transport/participant.hpp"
#include "coharvest/transport/publisher.hpp"
#include "coharvest/transport/subscriber.hpp"

namespace coharvest::drivers {

/// control::ArmDriver over the simulator's topics (coharvest_sim streaming mode): joint states,
/// the wrist camera (newest frame only), the vacuum cup and the sim clock in; time-parameterized
/// joint trajectories, position holds and vacuum commands out. Its clock is sim time.
class SimArmDriver : public control::ArmDriver {
 public:
  /// Creates the readers and writers on `participant`; throws what the transport throws.
  SimArmDriver(transport::Participant& participant, control::ArmRole role);
  ~SimArmDriver() override;
  SimArmDriver(const SimArmDriver&) = delete;
  SimArmDriver& operator=(const SimArmDriver&) = delete;

  [[nodiscard]] std::optional<control::JointReading> joints() const override;
  [[nodiscard]] std::shared_ptr<const control::CameraFrame> newestFrame() const override;
  [[nodiscard]] std::optional<control::GripperReading> gripper() const override;
  /// From the other arm's rt/<other>/joint_states and rt/<other>/joint_trajectory.
  [[nodiscard]] std::optional<control::OtherArmReading> otherArm() const override;
  void executeTrajectory(const planning::JointTrajectory& trajectory, std::uint64_t command_id) override;
  void holdPosition(const core::JointVector6& q) override;
  void setVacuum(bool on) override;
  [[nodiscard]] double now() const override;
  void waitFor(double seconds) override;

  /// Waits (wall clock) until the simulator's joint states and clock arrive; false on timeout.
  bool waitUntilConnected(std::chrono::milliseconds timeout) const;
  /// Frames the camera reader took, and those superseded before anyone asked for them.
  [[nodiscard]] std::uint64_t framesReceived() const { return frames_received_.load(); }

 private:
  struct Io;
  control::ArmRole role_;
  mutable std::mutex mutex_;
  std::optional<control::JointReading> joints_;
  std::shared_ptr<const control::CameraFrame> frame_;
  std::optional<control::GripperReading> gripper_;
  std::optional<control::JointReading> other_joints_;
  double other_trajectory_start_s_ = 0.0;
  std::vector<std::pair<double, core::JointVector6>> other_trajectory_;  ///< (time from start, position)
  double clock_s_ = 0.0;
  bool clock_seen_ = false;
  std::atomic<std::uint64_t> frames_received_{0};
  transport::MessageQueue queue_;
  std::unique_ptr<Io> io_;
  std::atomic<bool> running_{true};
  std::thread pump_;  // last: drains the queue into the members above
};

}  // namespace coharvest::drivers
