#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"
#include "coharvest/planning/joint_space_planner.hpp"

namespace coharvest::control {

/// The two arms of the seed paper's system, as the arm process knows itself.
enum class ArmRole : std::uint8_t { kGrasp, kSearch };
[[nodiscard]] const char* toString(ArmRole role);  ///< "grasp", "search"

/// Measured joint state, stamped with the driver's clock (sim time in simulation).
struct JointReading {
  double stamp_s = 0.0;
  core::JointVector6 position = core::JointVector6::Zero();
  core::JointVector6 velocity = core::JointVector6::Zero();
  bool velocity_known = false;
};

/// One aligned RGB-D capture with the joints at the instant of capture, so that localization
/// uses the camera pose of that instant, not of "now".
struct CameraFrame {
  double stamp_s = 0.0;
  std::uint64_t sequence = 0;
  std::string camera_name;
  core::CameraIntrinsics intrinsics;
  cv::Mat bgr;       ///< CV_8UC3
  cv::Mat depth_mm;  ///< CV_16UC1, mm along the optical axis, 0 = no return; may be empty
  core::JointVector6 joints = core::JointVector6::Zero();
};

struct GripperReading {
  double stamp_s = 0.0;
  bool vacuum_on = false;
  bool holding = false;
};

/// What the arm process needs from an arm, its wrist camera and its vacuum cup. `sim` (the
/// simulator over DDS) implements it now; a UR5 RTDE + RealSense driver must fit the same calls.
/// Every method may be called from any thread.
/// The other arm, as far as this arm's driver has heard: its newest joints and what is left
/// of its newest trajectory, so that this arm's motions can keep clear of both.
struct OtherArmReading {
  double stamp_s = 0.0;  ///< of `current`
  core::JointVector6 current = core::JointVector6::Zero();
  /// Positions of its newest trajectory not yet passed (driver clock), in time order; empty
  /// when it has none running.
  std::vector<core::JointVector6> remaining;
  /// Driver-clock time its newest trajectory began at; < 0 when none was heard. A new value
  /// is a new move: the arm that yields checks its own path against it (ArmSkills::execute).
  double trajectory_start_s = -1.0;
};

class ArmDriver {
 public:
  virtual ~ArmDriver() = default;
  /// The other arm; nullopt when this driver does not follow it (or has heard nothing yet).
  [[nodiscard]] virtual std::optional<OtherArmReading> otherArm() const { return std::nullopt; }

  /// Newest joint state; nullopt until the first one arrived.
  [[nodiscard]] virtual std::optional<JointReading> joints() const = 0;
  /// Newest camera frame only (older ones are dropped by the driver); null until one arrived.
  [[nodiscard]] virtual std::shared_ptr<const CameraFrame> newestFrame() const = 0;
  [[nodiscard]] virtual std::optional<GripperReading> gripper() const = 0;

  /// Starts `trajectory` now (time 0 = now); replaces any trajectory still running.
  virtual void executeTrajectory(const planning::JointTrajectory& trajectory, std::uint64_t command_id) = 0;
  /// Holds `q` (stop: the current joints), abandoning any running trajectory.
  virtual void holdPosition(const core::JointVector6& q) = 0;
  virtual void setVacuum(bool on) = 0;

  /// The driver's clock (sim time in simulation, the robot's clock in the field), seconds.
  [[nodiscard]] virtual double now() const = 0;
  /// Blocks for `seconds` of the driver's clock (a fake advances its clock instead).
  virtual void waitFor(double seconds) = 0;
};

}  // namespace coharvest::control
