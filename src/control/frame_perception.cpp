#include "coharvest/control/frame_perception.hpp"

#include <chrono>

#include "coharvest/perception/yolo_detector.hpp"

namespace coharvest::control {

CameraPoseModel::CameraPoseModel(const core::RobotModel& model, const Eigen::Isometry3d& world_T_base)
    : model_(model),
      world_T_base_(world_T_base),
      camera_(model.linkIndex("camera_color_optical_frame")),
      tcp_(model.linkIndex("tcp")),
      base_(model.linkIndex("base")) {}

Eigen::Isometry3d CameraPoseModel::worldTCamera(const core::JointVector6& q) const {
  return world_T_base_ * model_.pose(q, camera_, base_);
}

Eigen::Isometry3d CameraPoseModel::worldTTcp(const core::JointVector6& q) const {
  return world_T_base_ * model_.pose(q, tcp_, base_);
}

YoloFramePerception::YoloFramePerception(std::unique_ptr<perception::YoloDetector> detector,
                                         perception::MaskedDepthLocalizerConfig localizer, CameraPoseModel poses,
                                         core::D435Parameters camera)
    : detector_(std::move(detector)), localizer_(localizer), poses_(std::move(poses)), camera_(camera) {}

YoloFramePerception::~YoloFramePerception() = default;

PerceivedFrame YoloFramePerception::perceive(const CameraFrame& frame) {
  PerceivedFrame out;
  out.stamp_s = frame.stamp_s;
  out.sequence = frame.sequence;
  out.camera_name = frame.camera_name;
  out.image_width = frame.bgr.cols;
  out.image_height = frame.bgr.rows;
  out.joints = frame.joints;
  out.world_T_camera = poses_.worldTCamera(frame.joints);
  const perception::DetectionResult result = detector_->detect(frame.bgr);
  // The frame's own intrinsics win over the configured ones: the driver knows the stream.
  core::D435Parameters camera = camera_;
  camera.color = frame.intrinsics;
  perception::RgbdFrame rgbd{frame.bgr, frame.depth_mm, core::D435CameraModel(camera), out.world_T_camera};
  for (const perception::Detection& d : result.detections) {
    const perception::AppleLocalization loc = localizer_.localize(rgbd, d.box);
    LocatedApple apple;
    apple.detection = d;
    apple.position_world = loc.position_world;
    apple.diameter_m = loc.diameter_m;
    apple.confidence = loc.confidence;
    apple.method = loc.method;
    apple.pinhole_reason = loc.pinhole_reason;
    out.apples.push_back(apple);
  }
  return out;
}

std::optional<PerceivedFrame> SynchronousPerception::perceivedAfter(double stamp_s, double timeout_s,
                                                                    const std::atomic<bool>& cancel) {
  const double deadline = driver_.now() + timeout_s;
  while (!cancel.load()) {
    const std::shared_ptr<const CameraFrame> frame = driver_.newestFrame();
    if (frame && frame->stamp_s >= stamp_s) return perception_.perceive(*frame);
    if (driver_.now() >= deadline) return std::nullopt;
    driver_.waitFor(0.01);
  }
  return std::nullopt;
}

InferenceWorker::InferenceWorker(ArmDriver& driver, FramePerception& perception, ResultCallback on_result)
    : driver_(driver), perception_(perception), on_result_(std::move(on_result)) {}

InferenceWorker::~InferenceWorker() { stop(); }

void InferenceWorker::start() {
  if (running_.exchange(true)) return;
  thread_ = std::thread([this] { run(); });
}

void InferenceWorker::stop() {
  running_.store(false);
  updated_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void InferenceWorker::run() {
  std::uint64_t last_sequence = 0;
  while (running_.load()) {
    const std::shared_ptr<const CameraFrame> frame = driver_.newestFrame();
    if (!frame || frame->sequence == last_sequence) {
      // Polling the driver's newest-frame slot keeps the driver free of callbacks into here;
      // 5 ms is far below a 30 Hz camera's period.
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      continue;
    }
    if (last_sequence != 0 && frame->sequence > last_sequence + 1) {
      dropped_ += frame->sequence - last_sequence - 1;
    }
    last_sequence = frame->sequence;
    try {
      PerceivedFrame result = perception_.perceive(*frame);
      ++processed_;
      if (on_result_) on_result_(result);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        latest_ = std::move(result);
      }
      updated_.notify_all();
    } catch (const std::exception&) {
      // A frame the localizer refuses (sizes that do not match the camera) is skipped, counted.
      ++failed_;
    }
  }
}

std::optional<PerceivedFrame> InferenceWorker::perceivedAfter(double stamp_s, double timeout_s,
                                                              const std::atomic<bool>& cancel) {
  const double deadline = driver_.now() + timeout_s;
  // The driver's clock may stop (a paused simulator): a wall-clock bound keeps this from hanging.
  const auto wall_deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(10.0 * timeout_s + 30.0);
  std::unique_lock<std::mutex> lock(mutex_);
  while (!cancel.load() && running_.load()) {
    if (latest_ && latest_->stamp_s >= stamp_s) return latest_;
    if (driver_.now() >= deadline || std::chrono::steady_clock::now() >= wall_deadline) return std::nullopt;
    updated_.wait_for(lock, std::chrono::milliseconds(20));
  }
  return std::nullopt;
}

}  // namespace coharvest::control
