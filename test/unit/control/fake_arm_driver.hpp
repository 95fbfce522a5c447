#pragma once

// Test doubles of the arm process's core: an arm whose clock only moves when the skill waits,
// whose joints follow the trajectories it is sent, a camera that captures at 30 Hz of that
// clock, a vacuum cup that seals near a known apple, and a perception that "sees" the apples
// the test places.

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "coharvest/control/arm_driver.hpp"
#include "coharvest/control/frame_perception.hpp"

namespace coharvest::control::testing {

inline constexpr double kDeg = 3.14159265358979323846 / 180.0;

/// Joint vector from degrees (the configs' unit).
inline core::JointVector6 deg(double a, double b, double c, double d, double e, double f) {
  core::JointVector6 q;
  q << a, b, c, d, e, f;
  return q * kDeg;
}

class FakeArmDriver : public ArmDriver {
 public:
  explicit FakeArmDriver(const core::JointVector6& q0) : q_(q0) {}

  std::optional<JointReading> joints() const override {
    JointReading r;
    r.stamp_s = now_;
    r.position = q_;
    r.velocity = v_;
    r.velocity_known = true;
    return r;
  }
  std::shared_ptr<const CameraFrame> newestFrame() const override {
    std::lock_guard<std::mutex> lock(frame_mutex_);  // an inference thread may read it
    return frame_;
  }
  std::optional<GripperReading> gripper() const override { return GripperReading{now_, vacuum_, holding_}; }
  std::optional<OtherArmReading> otherArm() const override {
    const int read = ++other_reads;
    if (late_other && read >= late_other_from_read) return late_other;
    return other;
  }

  void executeTrajectory(const planning::JointTrajectory& trajectory, std::uint64_t) override {
    other_reads_at_send.push_back(other_reads.load());
    trajectories.push_back(trajectory);
    active_ = trajectory;
    start_ = now_;
  }
  void holdPosition(const core::JointVector6& q) override {
    ++holds;
    active_.reset();
    q_ = q;
    v_.setZero();
  }
  void setVacuum(bool on) override {
    vacuum_ = on;
    vacuum_commands.push_back(on);
    if (!on) {
      holding_ = false;
    } else if (seals && seals(q_)) {
      holding_ = true;
    }
  }
  double now() const override { return now_; }
  void waitFor(double seconds) override {
    now_ += seconds;
    if (active_) {
      const double t = now_ - start_;
      const planning::JointTrajectorySample s = active_->sample(t);
      if (blocks && blocks(s.position)) {
        v_.setZero();  // an unseen branch: the arm stays where it met it, the trajectory runs on
      } else {
        q_ = s.position;
        v_ = s.velocity;
      }
      if (t >= active_->duration()) {
        v_.setZero();
        active_.reset();
      }
    }
    if (now_ >= next_frame_) {
      auto frame = std::make_shared<CameraFrame>();
      frame->stamp_s = now_;
      frame->sequence = ++sequence_;
      frame->joints = q_;
      frame->intrinsics = core::CameraIntrinsics{640, 480, 615.0, 615.0, 320.0, 240.0};
      {
        std::lock_guard<std::mutex> lock(frame_mutex_);
        frame_ = frame;
      }
      next_frame_ = now_ + 1.0 / 30.0;
    }
    // A cup with the vacuum on seals when it comes to touch the skin, not only where it was switched on.
    if (vacuum_ && !holding_ && seals && seals(q_)) holding_ = true;
    if (holding_ && loses && loses(q_)) holding_ = false;
    if (on_wait) on_wait(now_);
  }

  std::vector<planning::JointTrajectory> trajectories;
  /// What otherArm() reports (the test poses the other arm).
  std::optional<OtherArmReading> other;
  /// From its late_other_from_read-th read (1-based) on, otherArm() reports this instead: an
  /// other arm that begins a move while this one plans.
  std::optional<OtherArmReading> late_other;
  int late_other_from_read = 0;
  /// How often otherArm() was read, in all and before each executeTrajectory.
  mutable std::atomic<int> other_reads{0};
  std::vector<int> other_reads_at_send;
  std::vector<bool> vacuum_commands;
  int holds = 0;
  /// Decides whether vacuum on at joints q seals an apple.
  std::function<bool(const core::JointVector6&)> seals;
  /// When set and true at the joints, a held apple comes off the cup (knocked off on the way).
  std::function<bool(const core::JointVector6&)> loses;
  /// Called after every wait with the new time (e.g. to request an abort mid-command).
  std::function<void(double)> on_wait;
  /// True where an obstacle the planner does not know stops the arm (nullptr: nothing does).
  std::function<bool(const core::JointVector6&)> blocks;

 private:
  double now_ = 0.0;
  core::JointVector6 q_;
  core::JointVector6 v_ = core::JointVector6::Zero();
  std::optional<planning::JointTrajectory> active_;
  double start_ = 0.0;
  bool vacuum_ = false;
  bool holding_ = false;
  mutable std::mutex frame_mutex_;
  std::shared_ptr<const CameraFrame> frame_;
  double next_frame_ = 0.0;
  std::uint64_t sequence_ = 0;
};

/// Sees exactly the apples the test lists, wherever the camera points.
class FakeFramePerception : public FramePerception {
 public:
  explicit FakeFramePerception(CameraPoseModel poses) : poses_(std::move(poses)) {}
  PerceivedFrame perceive(const CameraFrame& frame) override {
    ++calls;
    PerceivedFrame out;
    out.stamp_s = frame.stamp_s;
    out.sequence = frame.sequence;
    out.joints = frame.joints;
    out.world_T_camera = poses_.worldTCamera(frame.joints);
    if (hidden_at && hidden_at(frame.joints)) return out;
    for (const Eigen::Vector3d& p : apples) {
      LocatedApple a;
      a.position_world = p;
      a.diameter_m = diameter_m;
      a.confidence = 0.9;
      a.method = perception::LocalizationMethod::kDepth;
      if (pinhole_range_scale > 0.0) {
        // Placed by the pinhole model with a range off by this factor, along the camera ray.
        const Eigen::Vector3d camera = out.world_T_camera.translation();
        a.position_world = camera + pinhole_range_scale * (p - camera);
        a.method = perception::LocalizationMethod::kPinhole;
        a.pinhole_reason = perception::PinholeReason::kNoDepth;
      }
      if (clipped_at && clipped_at(frame.joints)) {
        // The box cut in this frame (the gripper's tube, leaves): smaller than the apple, its
        // middle off to one side, so the pinhole model places it too deep and aside.
        const Eigen::Vector3d camera = out.world_T_camera.translation();
        a.position_world = camera + clipped_range_scale * (p - camera) + clipped_offset;
        a.method = perception::LocalizationMethod::kPinhole;
        a.pinhole_reason = perception::PinholeReason::kNoDepth;
      }
      // The box the apple fills in the image (the driver's frames have these intrinsics).
      const Eigen::Vector3d in_camera = out.world_T_camera.inverse(Eigen::Isometry) * p;
      if (in_camera.z() > 0.0) {
        const double u = 320.0 + 615.0 * in_camera.x() / in_camera.z();
        const double v = 240.0 + 615.0 * in_camera.y() / in_camera.z();
        const double r = 615.0 * 0.5 * diameter_m / in_camera.z();
        a.detection.box = {u - r, v - r, u + r, v + r};
        a.detection.score = 0.9F;
      }
      if (occluded && occluded(p)) {
        // Partly behind a leaf: depth that fits no apple, a clipped box, a range far off.
        const Eigen::Vector3d camera = out.world_T_camera.translation();
        a.position_world = camera + occluded_range_scale * (p - camera);
        a.method = perception::LocalizationMethod::kPinhole;
        a.pinhole_reason = perception::PinholeReason::kInconsistentDepth;
      }
      out.apples.push_back(a);
    }
    return out;
  }
  std::vector<Eigen::Vector3d> apples;
  double diameter_m = 0.08;  ///< what depth measures across every listed apple
  /// > 0: no depth on the apples; each is placed by the pinhole model at this multiple of its
  /// true range (1.25: a quarter too deep).
  double pinhole_range_scale = 0.0;
  /// When set and true for a frame's joints, that frame shows no apple (an occluding leaf).
  std::function<bool(const core::JointVector6&)> hidden_at;
  /// When set and true for a listed apple, it is seen partly hidden: placed by the pinhole
  /// model for depth that fits no apple, occluded_range_scale times its range.
  std::function<bool(const Eigen::Vector3d&)> occluded;
  double occluded_range_scale = 1.3;  ///< how far off a partly hidden apple's pinhole range is
  /// When set and true for a frame's joints, every apple's box in that frame is cut: placed by
  /// the pinhole model clipped_range_scale times its range and clipped_offset aside.
  std::function<bool(const core::JointVector6&)> clipped_at;
  double clipped_range_scale = 1.35;
  Eigen::Vector3d clipped_offset = Eigen::Vector3d::Zero();
  int calls = 0;

 private:
  CameraPoseModel poses_;
};

}  // namespace coharvest::control::testing
