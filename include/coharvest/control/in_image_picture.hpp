#pragma once

#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "coharvest/core/d435_camera_model.hpp"

namespace coharvest::control {

/// One In-Image RRT-Connect attempt of the Search arm, in its camera's optical frame (m), as
/// the planner saw it: what drawInImageAttempt() puts on the frame.
struct InImageAttempt {
  Eigen::Vector3d green_camera = Eigen::Vector3d::Zero();  ///< the green node the path should leave from
  Eigen::Vector3d start_camera = Eigen::Vector3d::Zero();  ///< the free point the planner started at
  Eigen::Vector3d goal_camera = Eigen::Vector3d::Zero();   ///< in front of the apple
  Eigen::Vector3d apple_camera = Eigen::Vector3d::Zero();  ///< the lone blue node's centre
  double apple_radius_m = 0.04;
  double gripper_radius_m = 0.04;  ///< InImagePlannerConfig::gripper_radius_m
  double clearance_m = 0.05;       ///< InImagePlannerConfig::clearance_m
  std::vector<Eigen::Vector3d> path_camera;  ///< the path found; empty when none was
  std::string caption;                       ///< the outcome, in words (wrapped onto the picture)
};

/// The colour frame `bgr` (CV_8UC3) with the planner's view of it drawn on: pixels without
/// depth in the planning depth image `depth_mm` (CV_16UC1, mm, after hole filling and the
/// foliage push) tinted magenta (unknown space is never free); pixels nearer than the goal's
/// depth plus the clearance tinted red (what blocks a gripper at the goal's depth); the apple's
/// disc in blue; the gripper's square at the start (white) and the goal (cyan), sized as the
/// planner sizes them; the green node; the path in yellow; the caption at the top. Throws
/// std::invalid_argument when the images differ in size or type.
[[nodiscard]] cv::Mat drawInImageAttempt(const cv::Mat& bgr, const cv::Mat& depth_mm,
                                         const core::CameraIntrinsics& intrinsics, const InImageAttempt& attempt);

}  // namespace coharvest::control
