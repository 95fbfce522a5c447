#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Geometry>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/planning/depth_image.hpp"

namespace coharvest::planning {

struct InImagePlannerConfig {
  /// A point is free only this far in front of the measured surface (m), along the ray. It
  /// must cover the gripper's own depth extent plus the depth noise (D435 at 1 m: ~8 mm RMS).
  double clearance_m = 0.05;
  /// The gripper's radius (m): the square of pixels it covers at its depth (fx * r / z pixels
  /// each side, a conservative bound of the disc) must all be known and behind it.
  double gripper_radius_m = 0.04;
  double min_depth_m = 0.175;  ///< D435 MinZ (specs.md): nothing is planned nearer the camera
  double max_depth_m = 2.0;    ///< states deeper than this are not considered
  double range_m = 0.10;       ///< RRT-Connect's extension step (m, Euclidean in the camera frame)
  /// A straight move is checked in pieces this long (m), each as a whole (see motionFree);
  /// shorter pieces are less conservative and cost more checks.
  double motion_step_m = 0.01;
  /// RRT-Connect iterations before giving up: a count, not a time, so that an answer does not
  /// depend on how loaded the machine is.
  std::uint32_t max_iterations = 5000;

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
};

/// Why a camera-frame point is or is not a free state.
enum class StateCheck : std::uint8_t {
  kFree,
  kOutsideImage,       ///< projects outside the image, or the gripper's square leaves it
  kOutsideDepthRange,  ///< nearer than min_depth_m or deeper than max_depth_m
  kUnknown,            ///< no depth at its pixel, or at some pixel the gripper covers
  kOccupied,           ///< at or behind the measured surface (within the clearance) at its pixel
  kGripperBlocked,     ///< a surface the gripper covers lies within the clearance behind it
  kUnreachable,        ///< the caller's reachability predicate refused it
};
[[nodiscard]] std::string_view toString(StateCheck check);

struct InImagePlanResult {
  bool found = false;
  /// Simplified path from start to goal, camera optical frame (m), start and goal included.
  std::vector<Eigen::Vector3d> waypoints_camera;
  std::string reason;  ///< why nothing was found; empty when found
  std::uint32_t iterations = 0;
};

/// Is a camera-frame point reachable by the arm that will travel the path (e.g. an IK
/// solution within limits exists)? Checked last, after every image test.
using ReachabilityPredicate = std::function<bool(const Eigen::Vector3d& point_camera)>;

/// In-Image RRT-Connect (H. Sarabu, K. Ahlin and A.-P. Hu, 2019, the seed paper's Search-arm
/// planner): plans directly on one depth image, with no
/// map. A state is a pixel plus a depth (u, v, z); it is free when its 3-D point lies in
/// front of the measured surface by the clearance and the gripper's square of pixels is known
/// and behind it; pixels with no depth are unknown and never free. Built on OMPL's
/// RRTConnect with a custom state space whose distance and interpolation are those of the
/// back-projected 3-D points, so an edge of the tree is the straight move the arm will make.
///
/// Construction precomputes a 2-D sparse table of minimum depth, so every state check is
/// O(1) whatever the gripper's size in pixels. plan() is const and may run concurrently.
class InImageRrtConnect {
 public:
  /// Throws std::invalid_argument when the image and the intrinsics disagree in size or the
  /// config is invalid.
  InImageRrtConnect(const core::CameraIntrinsics& intrinsics, DepthImage depth, InImagePlannerConfig config = {});

  [[nodiscard]] const InImagePlannerConfig& config() const { return config_; }
  [[nodiscard]] const core::CameraIntrinsics& intrinsics() const { return intrinsics_; }

  /// Plans from `start_camera` to `goal_camera` (optical frame, m). An invalid start or goal
  /// is "not found" with the reason. Deterministic for a given seed.
  [[nodiscard]] InImagePlanResult plan(const Eigen::Vector3d& start_camera, const Eigen::Vector3d& goal_camera,
                                       std::uint32_t seed = 1, const ReachabilityPredicate& reachable = {}) const;

  [[nodiscard]] StateCheck check(const Eigen::Vector3d& point_camera,
                                 const ReachabilityPredicate& reachable = {}) const;
  /// Every state along the straight segment is free: each motion_step_m piece is checked as a
  /// whole (one pixel box around both ends' gripper squares against the deeper end), so no
  /// state between the samples can be missed; the reachability predicate is sampled at the
  /// piece ends.
  [[nodiscard]] bool motionFree(const Eigen::Vector3d& a_camera, const Eigen::Vector3d& b_camera,
                                const ReachabilityPredicate& reachable = {}) const;
  /// A sentence on why `point_camera` is not free (names the pixel, depths and sizes).
  [[nodiscard]] std::string explain(const Eigen::Vector3d& point_camera,
                                    const ReachabilityPredicate& reachable = {}) const;

 private:
  [[nodiscard]] int gripperHalfWidthPx(double z) const;
  /// Minimum raw depth over [u0, u0 + width) x [v0, v0 + height), inside the image.
  [[nodiscard]] std::uint16_t minimumDepth(int u0, int v0, int width, int height) const;
  /// Conservative check of every state on the straight move a -> b (no reachability).
  [[nodiscard]] bool sweptFree(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;

  core::CameraIntrinsics intrinsics_;
  DepthImage depth_;
  InImagePlannerConfig config_;
  /// levels_[k][v * width + u]: minimum raw depth over the 2^k square whose corner is (u, v).
  std::vector<std::vector<std::uint16_t>> levels_;
};

/// Camera-frame waypoints to the world frame.
[[nodiscard]] std::vector<Eigen::Vector3d> toWorld(const std::vector<Eigen::Vector3d>& points_camera,
                                                   const Eigen::Isometry3d& world_T_camera);

}  // namespace coharvest::planning
