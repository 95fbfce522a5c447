#include "coharvest/sim/orchard_geometry.hpp"

#include <gtest/gtest.h>

#include "coharvest/sim/dataset.hpp"
#include "coharvest/sim/rgbd_renderer.hpp"

namespace coharvest::sim {
namespace {

const std::string kScenes = std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/";

const core::RobotModel& ur5() {
  static const core::RobotModel model =
      core::RobotModel::fromUrdfFile(std::string(COHARVEST_SOURCE_DIR) + "/models/ur5/ur5.urdf");
  return model;
}

Eigen::VectorXd initialQ(const ArmPlacement& arm) { return Eigen::Map<const Eigen::VectorXd>(arm.initial_q.data(), 6); }

TEST(AppendArm, OneShapePerCollisionShapePlacedByForwardKinematics) {
  std::vector<RenderPrimitive> out;
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() = Eigen::Vector3d(1.0, 2.0, 0.5);
  Eigen::VectorXd q(6);
  q << 0.3, -1.2, 1.0, -0.5, 0.7, 0.1;
  appendArm(out, ur5(), base, q, 1);
  std::size_t shapes = 0;
  for (const core::Link& link : ur5().links()) {
    shapes += link.collisions.size();
  }
  ASSERT_EQ(out.size(), shapes);
  // The gripper tube ends 0.15 m along tool0's z: its far end is 1 cm short of the TCP.
  const int gripper = ur5().linkIndex("gripper_link");
  const Eigen::Isometry3d tcp = base * ur5().pose(q, "tcp", "base");
  bool found = false;
  for (const RenderPrimitive& p : out) {
    if (objectIndex(p.object_id) == 256U + static_cast<std::uint32_t>(gripper)) {
      found = true;
      EXPECT_EQ(objectCategory(p.object_id), ObjectCategory::kArm);
      EXPECT_NEAR((p.b - tcp.translation()).norm(), 0.01, 1e-9);
    }
  }
  EXPECT_TRUE(found);
}

TEST(ArmCameraPose, IsTheOpticalFrameLookingAlongTheTool) {
  const SceneDescription scene = loadSceneFile(kScenes + "orchard_row.yaml");
  const Eigen::Isometry3d camera = armCameraPose(ur5(), scene.grasp_arm.world_T_base, initialQ(scene.grasp_arm));
  const Eigen::Isometry3d tool = scene.grasp_arm.world_T_base * ur5().pose(initialQ(scene.grasp_arm), "tool0", "base");
  EXPECT_NEAR(camera.linear().col(2).dot(tool.linear().col(2)), 1.0, 1e-9);
  // The scene's initial pose aims both cameras at the tree (+x).
  EXPECT_GT(camera.linear().col(2).x(), 0.95);
  const Eigen::Isometry3d search = armCameraPose(ur5(), scene.search_arm.world_T_base, initialQ(scene.search_arm));
  EXPECT_GT(search.linear().col(2).x(), 0.95);
}

TEST(AppleMaterial, VarietiesHaveTheirColours) {
  Apple red;
  red.variety = AppleVariety::kRed;
  Apple yellow_green;
  yellow_green.variety = AppleVariety::kYellowGreen;
  const Material r = appleMaterial(red);
  const Material y = appleMaterial(yellow_green);
  EXPECT_GT(r.secondary.x(), 5.0F * r.secondary.y());  // red blush
  EXPECT_GT(y.albedo.y(), y.albedo.x());              // green ground colour
  EXPECT_GT(r.pattern, y.pattern);                    // red apples are mostly blush
  Apple brighter = red;
  brighter.brightness = 1.0F;
  EXPECT_GT(appleMaterial(brighter).albedo.sum(), r.albedo.sum());
}

TEST(MakeStaticScene, HoldsTreeBackdropPedestalsAndTheBin) {
  SceneDescription scene = loadSceneFile(kScenes + "orchard_row.yaml");
  const Tree tree = buildTree(scene);
  const RenderScene with = makeStaticScene(scene, tree);
  scene.backdrop.enabled = false;
  const RenderScene without = makeStaticScene(scene, tree);
  // Two pedestals and the bin's floor and four walls.
  EXPECT_EQ(without.primitives.size(), tree.wood.size() + tree.leaves.size() + 2 + 5);
  EXPECT_GT(with.primitives.size(), without.primitives.size() + 50);
}

/// The seed paper's Fig. 10 case as shipped: A shows to the Grasp arm, B does not, the Search
/// arm sees B.
TEST(PaperTwoApples, AppleBIsHiddenFromTheGraspArmAndSeenByTheSearchArm) {
  const SceneDescription scene = loadSceneFile(kScenes + "paper_two_apples.yaml");
  const Tree tree = buildTree(scene);
  const RenderScene static_scene = makeStaticScene(scene, tree);
  std::vector<RenderPrimitive> moving;
  for (const Apple& apple : tree.apples) {
    appendApple(moving, apple, apple.centre, true);
  }
  appendArm(moving, ur5(), scene.grasp_arm.world_T_base, initialQ(scene.grasp_arm), 0);
  appendArm(moving, ur5(), scene.search_arm.world_T_base, initialQ(scene.search_arm), 1);
  RgbdRenderer renderer;
  const auto visibility = [&](const ArmPlacement& arm) {
    const Eigen::Isometry3d pose = armCameraPose(ur5(), arm.world_T_base, initialQ(arm));
    const RenderedFrame frame = renderer.render(static_scene, moving, pose, SensorEffects{}, 1);
    std::array<double, 2> fraction{0.0, 0.0};
    for (const AppleVisibility& v : measureAppleVisibility(frame, renderer.camera(), pose, tree)) {
      fraction[static_cast<std::size_t>(v.apple_id)] = v.visible_fraction;
    }
    return fraction;
  };
  const auto grasp = visibility(scene.grasp_arm);
  const auto search = visibility(scene.search_arm);
  EXPECT_GT(grasp[0], 0.5);   // A
  EXPECT_LT(grasp[1], 0.25);  // B: not a detection for the Grasp arm
  EXPECT_GT(search[1], 0.5);  // B seen by the Search arm
}

}  // namespace
}  // namespace coharvest::sim
