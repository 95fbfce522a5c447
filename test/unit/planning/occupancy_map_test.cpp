#include "coharvest/planning/occupancy_map.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "coharvest/core/resource_paths.hpp"

namespace coharvest::planning {
namespace {

using ::testing::HasSubstr;

const core::CameraIntrinsics kD435{640, 480, 615.0, 615.0, 320.0, 240.0};

DepthImage flatDepth(double depth_m) {
  DepthImage image;
  image.width = kD435.width;
  image.height = kD435.height;
  image.data.assign(static_cast<std::size_t>(image.width * image.height),
                    static_cast<std::uint16_t>(std::lround(depth_m / image.depth_scale_m)));
  return image;
}

/// A camera at `position` looking along world +y, image right = +x, image down = -z.
Eigen::Isometry3d lookingAlongY(const Eigen::Vector3d& position) {
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  world_T_camera.linear().col(0) = Eigen::Vector3d::UnitX();
  world_T_camera.linear().col(1) = -Eigen::Vector3d::UnitZ();
  world_T_camera.linear().col(2) = Eigen::Vector3d::UnitY();
  world_T_camera.translation() = position;
  return world_T_camera;
}

TEST(OccupancyMapTest, AWallAtAKnownDepthBecomesVoxelsAtThatDepth) {
  OccupancyMap map;
  const Eigen::Isometry3d camera = lookingAlongY({0.1, -0.5, 1.2});
  const std::size_t added = map.insertDepth(flatDepth(0.8), kD435, camera);
  EXPECT_EQ(added, map.size());
  // The wall spans 0.8 * 640 / 615 = 0.83 m by 0.62 m: about 42 x 31 voxels of 2 cm.
  EXPECT_GT(map.size(), 1200U);
  EXPECT_LT(map.size(), 1500U);
  for (const Eigen::Vector3d& centre : map.voxelCentres()) {
    ASSERT_NEAR(centre.y(), 0.3, 0.01 + 1e-9);  // world y of the wall: -0.5 + 0.8
  }
  EXPECT_TRUE(map.occupied({0.1, 0.3, 1.2}));
  EXPECT_FALSE(map.occupied({0.1, 0.25, 1.2}));  // 5 cm in front of the wall
  EXPECT_FALSE(map.occupied({0.1, 0.35, 1.2}));  // behind it: never seen
  EXPECT_FALSE(map.saturated());
  // The same frame again adds nothing.
  EXPECT_EQ(map.insertDepth(flatDepth(0.8), kD435, camera), 0U);
}

TEST(OccupancyMapTest, NoDepthAndOutOfRangeReadingsAreNotOccupied) {
  OccupancyMap map;
  DepthImage depth = flatDepth(0.8);
  // The upper half has no depth (0): it is unknown, and stays out of the map.
  std::fill(depth.data.begin(), depth.data.begin() + 240 * 640, std::uint16_t{0});
  const Eigen::Isometry3d camera = lookingAlongY({0.0, 0.0, 1.0});
  map.insertDepth(depth, kD435, camera);
  ASSERT_FALSE(map.empty());
  for (const Eigen::Vector3d& centre : map.voxelCentres()) {
    ASSERT_LT(centre.z(), 1.0 + 0.02);  // image rows below the centre are world z below the camera
  }
  OccupancyMap near;
  near.insertDepth(flatDepth(0.1), kD435, camera);  // nearer than the D435's MinZ
  EXPECT_TRUE(near.empty());
  OccupancyMap far;
  far.insertDepth(flatDepth(5.0), kD435, camera);
  EXPECT_TRUE(far.empty());
}

TEST(OccupancyMapTest, TheCapIsCountedNotSilent) {
  OccupancyMapConfig config;
  config.max_voxels = 100;
  OccupancyMap map(config);
  map.insertDepth(flatDepth(0.8), kD435, lookingAlongY({0.0, 0.0, 1.0}));
  EXPECT_EQ(map.size(), 100U);
  EXPECT_TRUE(map.saturated());
  EXPECT_GT(map.droppedReadings(), 0U);
  map.clear();
  EXPECT_TRUE(map.empty());
  EXPECT_FALSE(map.saturated());
}

TEST(OccupancyMapTest, BadInputThrowsNamingTheField) {
  OccupancyMapConfig config;
  config.voxel_size_m = 0.0;
  EXPECT_THAT([&] { (void)OccupancyMap(config); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("OccupancyMapConfig.voxel_size_m = 0")));
  OccupancyMap map;
  DepthImage small = flatDepth(0.8);
  small.width = 320;
  small.height = 960;
  EXPECT_THAT(
      [&] { (void)map.insertDepth(small, kD435, Eigen::Isometry3d::Identity()); },
      ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("is 320x960 but the intrinsics are for 640x480")));
  WorldObstacles other;
  other.occupied_points.emplace_back(0.0, 0.0, 0.0);
  other.octree_resolution_m = 0.05;
  map.insertPoint({0.0, 0.0, 0.0});
  EXPECT_THAT([&] { map.addTo(other); }, ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("0.05 m")));
}

TEST(OccupancyMapTest, TheArmMovingIntoTheFusedWallIsRefused) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  core::JointVector6 reach;
  reach << 1.2, -1.2, 1.5, -1.8, -1.5708, 0.0;
  core::JointVector6 upright;
  upright << 0.0, -1.5708, 0.0, -1.5708, 0.0, 0.0;
  const Eigen::Vector3d tcp = model.pose(reach, "tcp").translation();
  // A wall through the reaching tcp, seen from 0.8 m in front of it.
  OccupancyMap map;
  map.insertDepth(flatDepth(0.8), kD435, lookingAlongY(tcp - Eigen::Vector3d(0.0, 0.8, 0.0)));
  WorldObstacles obstacles;
  map.addTo(obstacles);
  EXPECT_EQ(obstacles.occupied_points.size(), map.size());
  EXPECT_DOUBLE_EQ(obstacles.octree_resolution_m, 0.02);

  const ArmCollisionChecker free_space(model, Eigen::Isometry3d::Identity(), {});
  ASSERT_EQ(free_space.check(reach), StateValidity::kValid);
  ASSERT_TRUE(free_space.checkMotion(upright, reach).valid);

  const ArmCollisionChecker checker(model, Eigen::Isometry3d::Identity(), obstacles);
  EXPECT_EQ(checker.check(upright), StateValidity::kValid);
  EXPECT_EQ(checker.check(reach), StateValidity::kObstacleCollision);
  EXPECT_EQ(checker.explain(reach).other, "an occupied octree leaf");
  const MoveResult move = JointSpacePlanner(model).planToJoints(checker, upright, reach);
  EXPECT_EQ(move.status, MoveStatus::kGoalInvalid);
  EXPECT_THAT(move.reason, HasSubstr("touches an occupied octree leaf"));
}

}  // namespace
}  // namespace coharvest::planning
