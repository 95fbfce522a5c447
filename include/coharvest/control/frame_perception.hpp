#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <Eigen/Geometry>

#include "coharvest/control/arm_driver.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/perception/detection.hpp"
#include "coharvest/perception/masked_depth_localizer.hpp"

namespace coharvest::perception {
class YoloDetector;
}

namespace coharvest::control {

/// One detected apple, localized in the world.
struct LocatedApple {
  perception::Detection detection;
  Eigen::Vector3d position_world = Eigen::Vector3d::Zero();
  double diameter_m = 0.0;
  double confidence = 0.0;
  perception::LocalizationMethod method = perception::LocalizationMethod::kPinhole;
  perception::PinholeReason pinhole_reason = perception::PinholeReason::kNone;
};

/// What perception made of one camera frame.
struct PerceivedFrame {
  double stamp_s = 0.0;
  std::uint64_t sequence = 0;
  std::string camera_name;
  int image_width = 0;
  int image_height = 0;
  core::JointVector6 joints = core::JointVector6::Zero();  ///< at capture
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  std::vector<LocatedApple> apples;
};

/// Detect + localize on one frame. Implementations: YoloFramePerception (the shipped detector
/// and the masked-depth localizer); tests use fakes.
class FramePerception {
 public:
  virtual ~FramePerception() = default;
  [[nodiscard]] virtual PerceivedFrame perceive(const CameraFrame& frame) = 0;
};

/// The camera pose of a frame: world_T_base x FK(frame joints) of camera_color_optical_frame.
class CameraPoseModel {
 public:
  CameraPoseModel(const core::RobotModel& model, const Eigen::Isometry3d& world_T_base);
  [[nodiscard]] Eigen::Isometry3d worldTCamera(const core::JointVector6& q) const;
  [[nodiscard]] Eigen::Isometry3d worldTTcp(const core::JointVector6& q) const;

 private:
  core::RobotModel model_;
  Eigen::Isometry3d world_T_base_;
  int camera_ = -1;
  int tcp_ = -1;
  int base_ = -1;
};

class YoloFramePerception : public FramePerception {
 public:
  YoloFramePerception(std::unique_ptr<perception::YoloDetector> detector,
                      perception::MaskedDepthLocalizerConfig localizer, CameraPoseModel poses,
                      core::D435Parameters camera);
  ~YoloFramePerception() override;
  [[nodiscard]] PerceivedFrame perceive(const CameraFrame& frame) override;

 private:
  std::unique_ptr<perception::YoloDetector> detector_;
  perception::MaskedDepthLocalizer localizer_;
  CameraPoseModel poses_;
  core::D435Parameters camera_;
};

/// Where skills get perceived frames from: the newest one captured at or after a time.
class PerceptionSource {
 public:
  virtual ~PerceptionSource() = default;
  /// Waits (at most `timeout_s` of the driver's clock, giving up early when `cancel` is set)
  /// for a frame captured at or after `stamp_s` and returns what perception made of it.
  [[nodiscard]] virtual std::optional<PerceivedFrame> perceivedAfter(double stamp_s, double timeout_s,
                                                                     const std::atomic<bool>& cancel) = 0;
};

/// Runs perception on the control thread, on the driver's newest frame: for tests and tools.
class SynchronousPerception : public PerceptionSource {
 public:
  SynchronousPerception(ArmDriver& driver, FramePerception& perception) : driver_(driver), perception_(perception) {}
  [[nodiscard]] std::optional<PerceivedFrame> perceivedAfter(double stamp_s, double timeout_s,
                                                             const std::atomic<bool>& cancel) override;

 private:
  ArmDriver& driver_;
  FramePerception& perception_;
};

/// The arm process's inference thread: YOLO + localization on the newest frame only, never on a
/// backlog. Frames that arrived while it was busy are dropped and counted. Every result goes to
/// `on_result` (on the worker thread) and is kept for perceivedAfter().
class InferenceWorker : public PerceptionSource {
 public:
  using ResultCallback = std::function<void(const PerceivedFrame&)>;
  InferenceWorker(ArmDriver& driver, FramePerception& perception, ResultCallback on_result);
  ~InferenceWorker() override;
  InferenceWorker(const InferenceWorker&) = delete;
  InferenceWorker& operator=(const InferenceWorker&) = delete;

  void start();
  void stop();

  [[nodiscard]] std::optional<PerceivedFrame> perceivedAfter(double stamp_s, double timeout_s,
                                                             const std::atomic<bool>& cancel) override;
  [[nodiscard]] std::uint64_t processedFrames() const { return processed_.load(); }
  /// Frames that were superseded before inference reached them.
  [[nodiscard]] std::uint64_t droppedFrames() const { return dropped_.load(); }
  [[nodiscard]] std::uint64_t failedFrames() const { return failed_.load(); }

 private:
  void run();

  ArmDriver& driver_;
  FramePerception& perception_;
  ResultCallback on_result_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  mutable std::mutex mutex_;
  std::condition_variable updated_;
  std::optional<PerceivedFrame> latest_;
  std::atomic<std::uint64_t> processed_{0};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> failed_{0};
};

}  // namespace coharvest::control
