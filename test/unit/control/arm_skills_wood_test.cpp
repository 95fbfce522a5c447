// The Grasp arm's skills with the wood map on: what its still frames show of the tree's wood
// becomes an obstacle of its next motions.
#include <gtest/gtest.h>

#include "coharvest/control/arm_skills.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "fake_arm_driver.hpp"

namespace coharvest::control {
namespace {

using testing::FakeArmDriver;
using testing::FakeFramePerception;

using testing::deg;
using testing::kDeg;

/// Every frame shows bark filling the view `wall_mm` in front of the camera (a trunk right
/// before the cup).
class FakeWoodWallDriver : public FakeArmDriver {
 public:
  FakeWoodWallDriver(const core::JointVector6& q0, std::uint16_t wall_mm) : FakeArmDriver(q0), wall_mm_(wall_mm) {}
  std::shared_ptr<const CameraFrame> newestFrame() const override {
    const std::shared_ptr<const CameraFrame> plain = FakeArmDriver::newestFrame();
    if (!plain) return plain;
    auto frame = std::make_shared<CameraFrame>(*plain);
    frame->bgr = cv::Mat(frame->intrinsics.height, frame->intrinsics.width, CV_8UC3, cv::Scalar(66, 77, 89));
    frame->depth_mm = cv::Mat(frame->intrinsics.height, frame->intrinsics.width, CV_16UC1, cv::Scalar(wall_mm_));
    return frame;
  }

 private:
  std::uint16_t wall_mm_;
};

ArmConfig graspConfig(bool wood_map) {
  ArmConfig c;
  c.source = "test";
  c.role = ArmRole::kGrasp;
  c.world_T_base = Eigen::Isometry3d::Identity();
  c.world_T_base.translation() = Eigen::Vector3d(-0.60, -0.36, 1.0);
  c.initial_q = deg(-89.2, -113.6, 103.9, 9.7, -179.2, -90.0);
  c.scan_viewpoints = {c.initial_q};
  c.bin_q = deg(65.0, -50.0, 115.0, -155.0, -90.0, 0.0);
  c.wood_map.enabled = wood_map;
  return c;
}

struct WoodRig {
  explicit WoodRig(bool wood_map)
      : config(graspConfig(wood_map)),
        model(core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"))),
        driver(config.initial_q, 300),
        perception(CameraPoseModel(model, config.world_T_base)),
        source(driver, perception),
        skills(driver, source, model, config, core::CameraIntrinsics{640, 480, 615.0, 615.0, 320.0, 240.0}, {}) {}

  ArmConfig config;
  core::RobotModel model;
  FakeWoodWallDriver driver;
  FakeFramePerception perception;
  SynchronousPerception source;
  ArmSkills skills;
};

/// A waypoint 0.3 m ahead of the TCP along the tool axis: through the wall 0.3 m before the camera.
ArmTask intoTheWall(const ArmSkills& skills, const core::JointVector6& q) {
  const Eigen::Isometry3d tcp = skills.poses().worldTTcp(q);
  return ArmTask{2, SkillKind::kMoveAlong, {tcp.translation() + 0.3 * tcp.linear().col(2)}, std::nullopt, 0.0};
}

TEST(ArmSkillsWoodTest, WoodSeenAtAViewpointBlocksTheMoveThroughIt) {
  WoodRig rig(true);
  const SkillOutcome scan = rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_TRUE(scan.succeeded()) << scan.reason;
  ASSERT_NE(rig.skills.woodMap(), nullptr);
  EXPECT_GT(rig.skills.woodMap()->size(), 20U);
  const std::size_t sent = rig.driver.trajectories.size();
  const SkillOutcome through = rig.skills.run(intoTheWall(rig.skills, rig.config.initial_q));
  EXPECT_FALSE(through.succeeded());
  EXPECT_NE(through.reason.find("touches the tree (wood map, "), std::string::npos) << through.reason;
  EXPECT_EQ(rig.driver.trajectories.size(), sent);  // nothing was sent
}

TEST(ArmSkillsWoodTest, WithoutTheMapTheSameMoveIsPlanned) {
  WoodRig rig(false);
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  EXPECT_EQ(rig.skills.woodMap(), nullptr);
  const SkillOutcome through = rig.skills.run(intoTheWall(rig.skills, rig.config.initial_q));
  EXPECT_TRUE(through.succeeded()) << through.reason;
}

}  // namespace
}  // namespace coharvest::control
