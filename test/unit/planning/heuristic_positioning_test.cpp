#include "coharvest/planning/heuristic_positioning.hpp"

#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/resource_paths.hpp"

namespace coharvest::planning {
namespace {

using ::testing::HasSubstr;

class HeuristicPositioningTest : public ::testing::Test {
 protected:
  HeuristicPositioningTest()
      : model_(core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"))),
        intrinsics_(core::D435CameraModel().intrinsics()) {
    current_ << 1.57, -1.2, 1.5, -1.8, -1.5708, 0.0;
  }

  /// Independent of the implementation: does the camera see `p` inside the image, in front?
  [[nodiscard]] bool inImage(const Eigen::Isometry3d& world_T_camera, const Eigen::Vector3d& p) const {
    const Eigen::Vector3d c = world_T_camera.inverse() * p;
    if (c.z() < 0.175) return false;
    const double u = intrinsics_.fx * c.x() / c.z() + intrinsics_.cx;
    const double v = intrinsics_.fy * c.y() / c.z() + intrinsics_.cy;
    return u >= 0 && v >= 0 && u < intrinsics_.width && v < intrinsics_.height;
  }

  core::RobotModel model_;
  core::CameraIntrinsics intrinsics_;
  core::JointVector6 current_;
  // Two nodes 0.25 m apart, about 0.9 m in front of the Search arm (its root at the origin).
  Eigen::Vector3d blue_{0.0, 0.9, 0.5};
  Eigen::Vector3d green_{0.25, 0.9, 0.5};
};

TEST_F(HeuristicPositioningTest, CandidatesSeeBothNodesAndAreReachable) {
  const HeuristicPositioning positioning(model_, Eigen::Isometry3d::Identity(), intrinsics_);
  const PositioningResult result = positioning.rank(blue_, {green_}, current_);
  ASSERT_FALSE(result.candidates.empty()) << result.reason;
  EXPECT_TRUE(result.reason.empty());
  EXPECT_LE(result.candidates.size(), positioning.config().max_candidates);
  EXPECT_GT(result.considered, result.candidates.size());
  for (std::size_t i = 0; i < result.candidates.size(); ++i) {
    const PositioningCandidate& c = result.candidates[i];
    if (i > 0) {
      const PositioningCandidate& before = result.candidates[i - 1];
      EXPECT_GE(before.preferred_distance, c.preferred_distance) << i;
      if (before.preferred_distance == c.preferred_distance) {
        EXPECT_GE(before.score, c.score) << i;
      }
    }
    const double farther = std::max((c.world_T_camera.translation() - blue_).norm(),
                                    (c.world_T_camera.translation() - green_).norm());
    EXPECT_EQ(c.preferred_distance, farther <= positioning.config().preferred_max_distance_m) << i;
    EXPECT_TRUE(inImage(c.world_T_camera, blue_)) << i;
    EXPECT_TRUE(inImage(c.world_T_camera, green_)) << i;
    EXPECT_TRUE(model_.withinLimits(c.search_arm_joints));
    // The joints put the camera where the candidate says.
    const Eigen::Isometry3d fk = model_.pose(c.search_arm_joints, "camera_color_optical_frame");
    EXPECT_LT((fk.translation() - c.world_T_camera.translation()).norm(), 1e-6) << i;
    EXPECT_LT((fk.linear() - c.world_T_camera.linear()).norm(), 1e-6) << i;
  }
  // The best one looks across the segment from the preferred distance.
  const PositioningCandidate& best = result.candidates.front();
  const Eigen::Vector3d view = best.world_T_camera.linear().col(2);
  EXPECT_LT(std::abs(view.dot((green_ - blue_).normalized())), 0.4);
  const double distance = (best.world_T_camera.translation() - 0.5 * (blue_ + green_)).norm();
  EXPECT_GE(distance, 0.4);
  EXPECT_LE(distance, 0.9);
  // Side by side in the image: separated horizontally.
  EXPECT_GT(std::abs(best.blue_pixel.x() - best.green_pixel.x()), 100.0);
}

TEST_F(HeuristicPositioningTest, BlockedSightLinesAreSkipped) {
  const HeuristicPositioning positioning(model_, Eigen::Isometry3d::Identity(), intrinsics_);
  const PositioningResult free = positioning.rank(blue_, {green_}, current_);
  ASSERT_FALSE(free.candidates.empty());
  const Eigen::Vector3d best_camera = free.candidates.front().world_T_camera.translation();
  // A leaf cluster on the best candidate's line of sight to the blue node.
  WorldObstacles obstacles;
  obstacles.spheres.push_back({0.5 * (best_camera + blue_), 0.05});
  const PositioningResult blocked = positioning.rank(blue_, {green_}, current_, obstacles);
  ASSERT_FALSE(blocked.candidates.empty()) << blocked.reason;
  EXPECT_GT(blocked.occluded, free.occluded);
  for (const PositioningCandidate& c : blocked.candidates) {
    const Eigen::Vector3d camera = c.world_T_camera.translation();
    EXPECT_GT(distanceToSegment(obstacles.spheres[0].centre, camera, blue_), 0.05);
    EXPECT_GT((camera - best_camera).norm(), 1e-6);
  }
  // The same as measured points.
  WorldObstacles cloud;
  for (double d = -0.04; d <= 0.04; d += 0.01) {
    for (double e = -0.04; e <= 0.04; e += 0.01) {
      cloud.occupied_points.push_back(obstacles.spheres[0].centre + Eigen::Vector3d(d, 0.0, e));
      cloud.occupied_points.push_back(obstacles.spheres[0].centre + Eigen::Vector3d(d, e, 0.0));
    }
  }
  const PositioningResult points = positioning.rank(blue_, {green_}, current_, cloud);
  EXPECT_GT(points.occluded, free.occluded);
  for (const PositioningCandidate& c : points.candidates) {
    EXPECT_GT((c.world_T_camera.translation() - best_camera).norm(), 1e-6);
  }
}

TEST_F(HeuristicPositioningTest, OneNodeHidingTheOtherIsNotAView) {
  // Node radius so large that only views with the two far apart in the image remain.
  HeuristicPositioningConfig config;
  config.node_radius_m = 0.1;
  const HeuristicPositioning positioning(model_, Eigen::Isometry3d::Identity(), intrinsics_, config);
  const PositioningResult result = positioning.rank(blue_, {green_}, current_);
  ASSERT_FALSE(result.candidates.empty()) << result.reason;
  for (const PositioningCandidate& c : result.candidates) {
    const Eigen::Vector3d camera = c.world_T_camera.translation();
    EXPECT_GE(distanceToSegment(green_, camera, blue_), 0.1);
    EXPECT_GE(distanceToSegment(blue_, camera, green_), 0.1);
  }
}

TEST_F(HeuristicPositioningTest, ArmCheckerAndReachFilterCandidates) {
  const HeuristicPositioning positioning(model_, Eigen::Isometry3d::Identity(), intrinsics_);
  // A wall the Search arm's links would pass through for views from below.
  WorldObstacles wall;
  wall.boxes.push_back({Eigen::Isometry3d(Eigen::Translation3d(0.0, 0.55, 0.1)), Eigen::Vector3d(2.0, 0.1, 0.2)});
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), wall);
  const PositioningResult result = positioning.rank(blue_, {green_}, current_, {}, &checker);
  ASSERT_FALSE(result.candidates.empty()) << result.reason;
  EXPECT_GT(result.unreachable, positioning.rank(blue_, {green_}, current_).unreachable);
  for (const PositioningCandidate& c : result.candidates) {
    EXPECT_EQ(checker.check(c.search_arm_joints), StateValidity::kValid);
  }
  // Far beyond the UR5's 0.85 m reach.
  const PositioningResult far =
      positioning.rank(Eigen::Vector3d(0.0, 4.0, 0.5), {Eigen::Vector3d(0.25, 4.0, 0.5)}, current_);
  EXPECT_TRUE(far.candidates.empty());
  EXPECT_THAT(far.reason, HasSubstr("no camera pose sees both nodes and is reachable"));
  EXPECT_THAT(far.reason, HasSubstr("(the nearest of the 1 green nodes is 0.25 m from the blue one)"));
  EXPECT_GT(far.unreachable + far.not_visible, 0U);

  const PositioningResult none = positioning.rank(blue_, {}, current_);
  EXPECT_THAT(none.reason, HasSubstr("no green node"));
}

TEST_F(HeuristicPositioningTest, AnAppleHighInTheTreeIsSeenFromFurtherBack) {
  // orchard_row's Search arm (its controller Base frame 1.56 m in front of the trunk, 1 m up)
  // and an apple 1.84 m high with the green node nearest it 0.28 m away (a seed-12 run).
  Eigen::Isometry3d world_T_base = Eigen::Isometry3d::Identity();
  world_T_base.translation() = Eigen::Vector3d(-1.56, 0.36, 1.0);
  const Eigen::Isometry3d world_T_root =
      world_T_base * model_.pose(Eigen::VectorXd::Zero(model_.dof()), 0, model_.linkIndex("base"));
  core::JointVector6 home;
  home << 1.766, -1.518, 1.539, -3.163, -0.195, 1.571;
  const ArmCollisionChecker checker(model_, world_T_root, {});
  const Eigen::Vector3d blue(0.11, -0.33, 1.84);
  const Eigen::Vector3d green(0.165, -0.07, 1.74);
  HeuristicPositioningConfig near_only;
  near_only.standoffs_m = {0.45, 0.6, 0.75};
  const PositioningResult near =
      HeuristicPositioning(model_, world_T_root, intrinsics_, near_only).rank(blue, {green}, home, {}, &checker);
  EXPECT_TRUE(near.candidates.empty()) << "the camera cannot get that near the apple";
  EXPECT_EQ(near.unreachable, near.considered);
  const PositioningResult result =
      HeuristicPositioning(model_, world_T_root, intrinsics_).rank(blue, {green}, home, {}, &checker);
  ASSERT_FALSE(result.candidates.empty()) << result.reason;
  for (const PositioningCandidate& c : result.candidates) {
    EXPECT_GT((c.world_T_camera.translation() - 0.5 * (blue + green)).norm(), 0.8);
    EXPECT_FALSE(c.preferred_distance);
    EXPECT_EQ(checker.check(c.search_arm_joints), StateValidity::kValid);
    EXPECT_TRUE(inImage(c.world_T_camera, blue));
    EXPECT_TRUE(inImage(c.world_T_camera, green));
  }
}

TEST_F(HeuristicPositioningTest, PicksAGreenNodeItCanSeeWithTheBlueOne) {
  const HeuristicPositioning positioning(model_, Eigen::Isometry3d::Identity(), intrinsics_);
  // The second green node is out of any image that also holds the blue node and is reachable.
  const PositioningResult result = positioning.rank(blue_, {Eigen::Vector3d(0.0, 4.0, 3.0), green_}, current_);
  ASSERT_FALSE(result.candidates.empty());
  for (const PositioningCandidate& c : result.candidates) EXPECT_EQ(c.green_index, 1U);
}

TEST_F(HeuristicPositioningTest, BadConfigThrowsNamingTheField) {
  HeuristicPositioningConfig config;
  config.ray_clearance_m = 0.0;
  EXPECT_THAT([&] { (void)HeuristicPositioning(model_, Eigen::Isometry3d::Identity(), intrinsics_, config); },
              ::testing::ThrowsMessage<std::invalid_argument>(
                  HasSubstr("HeuristicPositioningConfig.ray_clearance_m = 0 is invalid: it must be in (0, 0.5] m")));
}

}  // namespace
}  // namespace coharvest::planning
