#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"
#include "coharvest/planning/joint_space_planner.hpp"

namespace coharvest::planning {

struct HeuristicPositioningConfig {
  /// Preferred camera-to-node distances (m): inside, the distance term is full; it falls to
  /// zero `distance_falloff_m` outside. 0.4-0.9 m keeps apples large in the image while the
  /// D435's depth error (which grows with z^2) stays at a few mm.
  double preferred_min_distance_m = 0.4;
  double preferred_max_distance_m = 0.9;
  double distance_falloff_m = 0.3;
  /// Hard depth range: D435 MinZ (specs.md) and the depth beyond which planning is not trusted.
  double min_depth_m = 0.175;
  double max_depth_m = 2.0;
  /// Both nodes must project at least this far inside the image border (px).
  double image_margin_px = 20.0;
  /// A sight line is blocked when a known obstacle (or the other node, taken as a sphere of
  /// `node_radius_m`) comes nearer to it than this (m).
  double ray_clearance_m = 0.02;
  double node_radius_m = 0.04;  ///< an apple's radius, roughly (m)
  /// Candidate camera positions: stand-off distances (m) from the midpoint of the two nodes,
  /// viewing directions around the segment between them, and tilts off the perpendicular.
  /// The Search arm stands back from the tree (orchard_row: 1.56 m from the trunk), so views
  /// from 0.75 m or nearer put its camera at the edge of its reach: with the final graph of an
  /// orchard_row seed-12 run, 5 of its 11 apples had no reachable view of them and a green node
  /// with {0.45, 0.6, 0.75} (high apples above all), none without one with 0.9 and 1.05 added.
  std::vector<double> standoffs_m = {0.45, 0.6, 0.75, 0.9, 1.05};
  int roll_steps = 16;                       ///< directions around the segment (full turn)
  std::vector<double> tilts_rad = {0.0, 0.35, -0.35};
  /// Weights of the ranking terms (centring, distance, perpendicular view, joint motion).
  double weight_centre = 0.3;
  double weight_distance = 0.3;
  double weight_perpendicular = 0.3;
  double weight_motion = 0.1;
  std::size_t max_candidates = 10;

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
};

/// One Search-arm camera pose from which a blue node and a green node are both seen.
struct PositioningCandidate {
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();  ///< camera_color_optical_frame
  core::JointVector6 search_arm_joints = core::JointVector6::Zero();
  std::size_t green_index = 0;  ///< into the green nodes passed in
  double score = 0.0;           ///< in [0, 1], higher first among those alike in preferred_distance
  /// Both nodes within preferred_max_distance_m of the camera: ranked before every view that is not.
  bool preferred_distance = false;
  Eigen::Vector2d blue_pixel = Eigen::Vector2d::Zero();
  Eigen::Vector2d green_pixel = Eigen::Vector2d::Zero();
  double blue_depth_m = 0.0;
  double green_depth_m = 0.0;
};

struct PositioningResult {
  /// Best first; the caller falls back to the next when the planner fails from one.
  std::vector<PositioningCandidate> candidates;
  std::string reason;  ///< why there is none; empty otherwise
  std::size_t considered = 0;
  std::size_t not_visible = 0;
  std::size_t occluded = 0;
  std::size_t unreachable = 0;
};

/// Heuristic Positioning (H. Sarabu, K. Ahlin and A.-P. Hu, 2019): where to put the Search
/// arm's camera so that a lone blue node and a green node of the Grasp arm's subgraph appear
/// in the same depth image, which In-Image RRT-Connect can then connect. Candidates look at
/// the midpoint of the two nodes from around the segment between them (so the nodes appear
/// side by side rather than one behind the other), with the image x axis along the segment;
/// each must see both nodes inside the image and the depth range, with clear sight lines past
/// the known obstacles, and be reachable (IK within the joint limits for the camera frame,
/// collision-free when a checker is given). They are ranked by nodes near the image centre,
/// distances in the preferred range, a perpendicular view and little joint motion; views with
/// a node beyond preferred_max_distance_m come after all the others.
class HeuristicPositioning {
 public:
  /// `world_T_root`: where the Search arm's root link stands. Throws InputError when the
  /// model has no camera_color_optical_frame or is not a UR arm, std::invalid_argument for an
  /// invalid config or intrinsics.
  HeuristicPositioning(const core::RobotModel& search_arm, const Eigen::Isometry3d& world_T_root,
                       const core::CameraIntrinsics& intrinsics, HeuristicPositioningConfig config = {});

  [[nodiscard]] const HeuristicPositioningConfig& config() const { return config_; }

  /// `obstacles`' boxes, spheres and occupied points block sight lines (the ground plane
  /// does not: it is never between a camera above it and a node above it). `checker`, when
  /// given, must be the Search arm's, and every candidate's joints must pass it.
  [[nodiscard]] PositioningResult rank(const Eigen::Vector3d& blue_world, const std::vector<Eigen::Vector3d>& green_world,
                                       const core::JointVector6& search_arm_current, const WorldObstacles& obstacles = {},
                                       const ArmCollisionChecker* checker = nullptr) const;

 private:
  core::RobotModel model_;
  Eigen::Isometry3d world_T_ik_base_;
  core::CameraIntrinsics intrinsics_;
  HeuristicPositioningConfig config_;
  core::UrInverseKinematics ik_;
};

/// Distance (m) from `point` to the segment a-b.
[[nodiscard]] double distanceToSegment(const Eigen::Vector3d& point, const Eigen::Vector3d& a, const Eigen::Vector3d& b);

}  // namespace coharvest::planning
