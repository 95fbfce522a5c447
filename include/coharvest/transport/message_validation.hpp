#pragma once

// Checks every received message before any node uses it: sizes consistent with width and
// height, finite numbers, known enum values, six joints. Pure functions of the message, so
// each rule is unit-tested without DDS. The Subscriber drops, counts and logs what fails.

#include <string>

#include "coharvest/transport/message_traits.hpp"

namespace coharvest::transport {

/// The first rule a message breaks: `field` is the path of the offending field
/// ("apples[2].diameter"), `problem` says what was wrong and what is valid.
struct ValidationResult {
  std::string field;
  std::string problem;

  [[nodiscard]] bool ok() const { return field.empty(); }
  /// "apples[2].diameter: 0 is not in (0, 0.5] m" or "ok".
  [[nodiscard]] std::string describe() const;
};

/// The joint count of a UR5 (shoulder_pan .. wrist_3).
inline constexpr std::size_t kUr5JointCount = 6;
/// Largest image side accepted (the D435 colour stream tops out at 1920).
inline constexpr unsigned kMaxImageSide = 4096;
/// Largest plausible apple diameter, m (the largest cultivars stay below 0.12 m).
inline constexpr double kMaxAppleDiameter = 0.5;

[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::RgbdFrame& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::Detections& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::AppleObservations& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::JointState& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::JointCommand& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::JointTrajectory& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::ArmCommand& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::ArmStatus& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::PathRequest& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::PathProposal& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::GraphDelta& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::GraphSnapshot& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::FsmState& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::Heartbeat& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::SimClock& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::SimGroundTruth& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::GripperCommand& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::GripperState& message);
[[nodiscard]] ValidationResult validate(const coharvest_msgs::msg::EmergencyStop& message);

}  // namespace coharvest::transport
