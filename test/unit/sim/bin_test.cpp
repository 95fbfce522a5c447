// The harvest bin: where the shipped scenes put it, that the Grasp arm reaches above it, and
// that a released apple over it lands in it (GroundTruth in_bin) while one beside it does not.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sstream>

#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"
#include "coharvest/sim/sim_world.hpp"

namespace coharvest::sim {
namespace {

const core::RobotModel& ur5() {
  static const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  return model;
}

const std::string kScenes = std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/";

core::D435CameraModel camera160() {
  core::D435Parameters p;
  p.color = core::CameraIntrinsics{160, 120, 153.75, 153.75, 80.0, 60.0};
  return core::D435CameraModel(p);
}

SceneDescription sceneWith(const std::vector<Eigen::Vector3d>& apples) {
  std::ostringstream yaml;
  yaml << "name: bin_test\n"
          "arms:\n"
          "  grasp: {base_xyz: [-0.60, -0.36, 1.0], initial_q_deg: [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]}\n"
          "  search: {base_xyz: [-1.56, 0.36, 1.0], initial_q_deg: [101.2, -87.0, 88.2, -181.2, -11.2, 90.0]}\n"
          "tree: {generate: false}\n"
          "backdrop: {enabled: false}\n"
          "bin: {centre: [-0.75, -0.85, 0.15], size_m: [0.4, 0.4, 0.3]}\n";
  if (!apples.empty()) {
    yaml << "apples:\n";
    for (const Eigen::Vector3d& p : apples) {
      yaml << "  - {position: [" << p.x() << ", " << p.y() << ", " << p.z() << "], diameter_m: 0.08}\n";
    }
  }
  return loadSceneString(yaml.str(), "bin_test.yaml");
}

/// The cup pointing straight down `height_m` above the bin's rim, centred over it.
Eigen::Isometry3d cupAboveBin(const BinDescription& bin, double height_m) {
  Eigen::Isometry3d tcp = Eigen::Isometry3d::Identity();
  tcp.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // z down
  tcp.translation() = bin.centre + Eigen::Vector3d(0, 0, 0.5 * bin.size.z() + height_m);
  return tcp;
}

std::optional<core::JointVector6> graspArmAboveBin(const SceneDescription& scene, double height_m) {
  const core::UrInverseKinematics ik(ur5(), "base", "tcp");
  core::JointVector6 near;
  for (int j = 0; j < 6; ++j) near[j] = scene.grasp_arm.initial_q[static_cast<std::size_t>(j)];
  return ik.nearest(scene.grasp_arm.world_T_base.inverse(Eigen::Isometry) * cupAboveBin(scene.bin, height_m), near);
}

TEST(Bin, TheGraspArmReachesAboveTheBinInBothShippedScenes) {
  for (const char* file : {"orchard_row.yaml", "paper_two_apples.yaml"}) {
    const SceneDescription scene = loadSceneFile(kScenes + file);
    EXPECT_TRUE(graspArmAboveBin(scene, 0.25).has_value()) << file;
    // ... and the bin stands clear of the Grasp arm's pedestal (radius 0.09 m).
    const Eigen::Vector2d base = scene.grasp_arm.world_T_base.translation().head<2>();
    const Eigen::Vector2d d = (base - scene.bin.centre.head<2>()).cwiseAbs() - 0.5 * scene.bin.size.head<2>();
    EXPECT_GT(d.maxCoeff(), 0.09 + 0.05) << file;
  }
}

TEST(Bin, AnAppleFallingOverTheBinLandsInItOneBesideItDoesNot) {
  const SceneDescription scene = sceneWith({Eigen::Vector3d(-0.75, -0.85, 1.2), Eigen::Vector3d(-0.20, -0.85, 1.2)});
  SimWorld world(scene, ur5(), SimWorldConfig{}, camera160());
  const std::uint64_t changes_before = world.appleChangeCount();
  world.setAppleExternalForce(0, Eigen::Vector3d(0, 0, -40.0));
  world.setAppleExternalForce(1, Eigen::Vector3d(0, 0, -40.0));
  world.step(0.05);
  world.setAppleExternalForce(0, Eigen::Vector3d::Zero());
  world.setAppleExternalForce(1, Eigen::Vector3d::Zero());
  world.step(2.0);
  const GroundTruth truth = world.groundTruth();
  ASSERT_EQ(truth.apples.size(), 2U);
  EXPECT_EQ(truth.apples[0].state, AppleState::kDropped);
  EXPECT_TRUE(truth.apples[0].in_bin);
  // On the bin's floor (2 cm), not the ground.
  EXPECT_NEAR(truth.apples[0].position.z(), 0.02 + 0.04, 0.01);
  EXPECT_EQ(truth.apples[1].state, AppleState::kDropped);
  EXPECT_FALSE(truth.apples[1].in_bin);
  EXPECT_NEAR(truth.apples[1].position.z(), 0.04, 0.01);
  // Two stems broke and one apple landed in the bin.
  EXPECT_GE(world.appleChangeCount(), changes_before + 3);
}

TEST(Bin, TheGraspArmCarriesAnAppleOverTheBinAndReleasesItIntoIt) {
  const SceneDescription probe = sceneWith({});
  core::JointVector6 q0;
  for (int j = 0; j < 6; ++j) q0[j] = probe.grasp_arm.initial_q[static_cast<std::size_t>(j)];
  const Eigen::Isometry3d tcp = probe.grasp_arm.world_T_base * ur5().pose(Eigen::VectorXd(q0), "tcp", "base");
  const Eigen::Vector3d centre = tcp.translation() + 0.042 * tcp.linear().col(2);
  SimWorld world(sceneWith({centre}), ur5(), SimWorldConfig{}, camera160());
  world.step(0.02);
  ASSERT_EQ(world.grasp(ArmRole::kGrasp).status, GraspStatus::kGrasped);
  // Pick by pulling back along the cup axis (elbow), as a harvester does.
  core::JointVector6 pulled = q0;
  pulled[2] += 0.5;
  world.setJointTargets(ArmRole::kGrasp, pulled);
  world.step(1.5);
  ASSERT_EQ(world.groundTruth().apples[0].state, AppleState::kPicked);
  const std::optional<core::JointVector6> above = graspArmAboveBin(world.scene(), 0.25);
  ASSERT_TRUE(above.has_value());
  world.setJointTargets(ArmRole::kGrasp, *above);
  world.step(6.0);
  ASSERT_EQ(world.groundTruth().apples[0].state, AppleState::kPicked) << "the cup lost the apple on the way";
  EXPECT_LT((world.jointState(ArmRole::kGrasp).position - *above).cwiseAbs().maxCoeff(), 0.01);
  EXPECT_FALSE(world.groundTruth().apples[0].in_bin);  // carried, not yet in it
  world.release(ArmRole::kGrasp);
  world.step(2.0);
  const GroundTruth truth = world.groundTruth();
  EXPECT_EQ(truth.apples[0].state, AppleState::kDropped);
  EXPECT_TRUE(truth.apples[0].in_bin) << "apple at " << truth.apples[0].position.transpose();
  EXPECT_EQ(truth.collision_count[0], 0);  // the arm never touched the bin
}

}  // namespace
}  // namespace coharvest::sim
