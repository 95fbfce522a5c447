#include "coharvest/sim/scene.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "coharvest/core/errors.hpp"

namespace coharvest::sim {
namespace {

using ::testing::HasSubstr;

const std::string kScenes = std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/";

std::string loadError(const std::string& yaml) {
  try {
    (void)loadSceneString(yaml, "bad.yaml");
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(LoadScene, OrchardRowHasTheSeedPapersPlacement) {
  const SceneDescription scene = loadSceneFile(kScenes + "orchard_row.yaml");
  EXPECT_EQ(scene.name, "orchard_row");
  EXPECT_TRUE(scene.generate_tree);
  EXPECT_GE(scene.tree.apple_count, 30);
  EXPECT_EQ(scene.tree.seed, 11U);
  const Eigen::Vector3d grasp = scene.grasp_arm.world_T_base.translation();
  const Eigen::Vector3d search = scene.search_arm.world_T_base.translation();
  EXPECT_NEAR((grasp - search).norm(), 1.2, 0.01);
  // The Grasp arm stands closer to the tree (at the origin) than the Search arm.
  EXPECT_LT(grasp.head<2>().norm(), search.head<2>().norm());
  EXPECT_NEAR(scene.stem_break_force_n, 20.0, 1e-12);
  EXPECT_NEAR(scene.grasp_arm.initial_q[0], -89.2 * 3.141592653589793 / 180.0, 1e-9);
}

TEST(LoadScene, PaperTwoApplesListsApplesAAndB) {
  const SceneDescription scene = loadSceneFile(kScenes + "paper_two_apples.yaml");
  ASSERT_EQ(scene.apples.size(), 2U);
  EXPECT_EQ(scene.tree.apple_count, 0);
  EXPECT_EQ(scene.apples[1].variety, AppleVariety::kRedYellow);
  EXPECT_NEAR(scene.apples[0].diameter_m, 0.080, 1e-12);
  ASSERT_EQ(scene.leaf_clusters.size(), 1U);
}

TEST(LoadScene, SeedOverrideReplacesTheTreeSeed) {
  const SceneDescription scene = loadSceneFile(kScenes + "orchard_row.yaml", 1234U);
  EXPECT_EQ(scene.tree.seed, 1234U);
}

TEST(LoadScene, MissingFileNamesWhereScenesAre) {
  try {
    (void)loadSceneFile("/nonexistent/scene.yaml");
    FAIL() << "expected InputError";
  } catch (const core::InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/scene.yaml"));
    EXPECT_THAT(e.what(), HasSubstr("sim/scenes/"));
  }
}

TEST(LoadScene, ErrorsNameFileLineAndField) {
  EXPECT_THAT(loadError("name: x\narms:\n  grasp:\n    base_xyz: [0, 0]\n"),
              HasSubstr("bad.yaml:4: field 'arms.grasp.base_xyz' must be a list of 3 numbers"));
  EXPECT_THAT(loadError("name: x\narms: {}\ntree:\n  height_m: tall\n"),
              HasSubstr("bad.yaml:4: field 'tree.height_m' has value 'tall', expected a number"));
  EXPECT_THAT(loadError("name: x\narms: {}\ntree:\n  apple_count: 5000\n"),
              HasSubstr("bad.yaml:4: field 'tree.apple_count' is 5000; it must lie in [0, 2000]"));
  EXPECT_THAT(loadError("name: x\narms: {}\nlighting: sunny\n"),
              HasSubstr("bad.yaml:3: field 'lighting': lighting preset 'sunny' is unknown"));
  EXPECT_THAT(loadError("name: x\narms: {}\napples:\n  - {position: [0, 0, 1], variety: blue}\n"),
              HasSubstr("field 'apples[0].variety' is 'blue'; valid varieties: red, red_yellow, yellow_green"));
  EXPECT_THAT(loadError("name: x\narms: {}\napples:\n  - {diameter_m: 0.07}\n"),
              HasSubstr("required field 'apples[0].position' is missing"));
  EXPECT_THAT(loadError("name: x\n"), HasSubstr("bad.yaml:1: required field 'arms' is missing"));
  EXPECT_THAT(loadError("name: x\narms: {}\ntree:\n  branch_length_m: [0.9, 0.4]\n"),
              HasSubstr("field 'tree.branch_length_m' must be [min, max]"));
}

TEST(LoadScene, MisspeltFieldIsRefusedWithTheValidOnes) {
  const std::string message = loadError("name: x\narms: {}\ntree:\n  apple_cout: 3\n");
  EXPECT_THAT(message, HasSubstr("bad.yaml:4: unknown field 'tree.apple_cout'"));
  EXPECT_THAT(message, HasSubstr("apple_count"));
}

TEST(LoadScene, InvalidYamlGivesTheLine) {
  EXPECT_THAT(loadError("name: x\narms: [\n"), HasSubstr("bad.yaml:"));
  EXPECT_THAT(loadError("name: x\narms: [\n"), HasSubstr("not valid YAML"));
}

TEST(LoadScene, ExplicitPoseAndJointsAreRead) {
  const SceneDescription scene = loadSceneString(
      "name: t\narms:\n  search:\n    base_xyz: [1, 2, 0.5]\n    base_rpy_deg: [0, 0, 90]\n"
      "    initial_q_deg: [10, 20, 30, 40, 50, 60]\n",
      "t.yaml");
  const Eigen::Isometry3d& pose = scene.search_arm.world_T_base;
  EXPECT_TRUE(pose.translation().isApprox(Eigen::Vector3d(1, 2, 0.5)));
  EXPECT_TRUE((pose.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_NEAR(scene.search_arm.initial_q[5], 60.0 * 3.141592653589793 / 180.0, 1e-12);
  EXPECT_NEAR(scene.search_arm.pedestal_height_m, 0.5, 1e-12);  // defaults to the base height
}

TEST(LoadScene, ShippedScenesPlaceTheBinExplicitlyBesideTheGraspArm) {
  for (const char* file : {"orchard_row.yaml", "paper_two_apples.yaml"}) {
    const SceneDescription scene = loadSceneFile(kScenes + file);
    EXPECT_TRUE(scene.bin.centre.isApprox(Eigen::Vector3d(-0.34, -0.72, 0.15), 1e-12)) << file;
    EXPECT_TRUE(scene.bin.size.isApprox(Eigen::Vector3d(0.4, 0.4, 0.3), 1e-12)) << file;
    // On the ground, and away from the tree (trunk at the origin) further than the Grasp arm.
    EXPECT_NEAR(scene.bin.centre.z() - 0.5 * scene.bin.size.z(), 0.0, 1e-12) << file;
    EXPECT_GT(scene.bin.centre.head<2>().norm(), scene.grasp_arm.world_T_base.translation().head<2>().norm()) << file;
  }
}

TEST(LoadScene, BinDefaultsBesideTheGraspArmAndContainsItsInside) {
  const SceneDescription scene = loadSceneString("arms:\n  grasp: {base_xyz: [-1.0, 0.0, 1.0]}\n", "s.yaml");
  EXPECT_TRUE(scene.bin.centre.isApprox(Eigen::Vector3d(-1.15, -0.49, 0.15), 1e-12));
  EXPECT_TRUE(scene.bin.contains(Eigen::Vector3d(-1.15, -0.49, 0.05)));
  EXPECT_TRUE(scene.bin.contains(Eigen::Vector3d(-0.96, -0.30, 0.29)));
  EXPECT_FALSE(scene.bin.contains(Eigen::Vector3d(-1.15, -0.49, 0.31)));  // above the rim
  EXPECT_FALSE(scene.bin.contains(Eigen::Vector3d(-0.94, -0.49, 0.05)));  // beside it
}

TEST(LoadScene, ExplicitBinIsRead) {
  const SceneDescription scene =
      loadSceneString("arms: {}\nbin:\n  centre: [1, 2, 0.25]\n  size_m: [0.6, 0.5, 0.5]\n", "s.yaml");
  EXPECT_TRUE(scene.bin.centre.isApprox(Eigen::Vector3d(1, 2, 0.25), 1e-12));
  EXPECT_TRUE(scene.bin.size.isApprox(Eigen::Vector3d(0.6, 0.5, 0.5), 1e-12));
}

TEST(LoadScene, MalformedBinNamesFileLineAndField) {
  EXPECT_THAT(loadError("arms: {}\nbin: [1, 2, 3]\n"), HasSubstr("bad.yaml:2: field 'bin' must be a mapping"));
  EXPECT_THAT(loadError("arms: {}\nbin:\n  center: [0, 0, 0.15]\n"),
              HasSubstr("bad.yaml:3: unknown field 'bin.center'; valid fields here: centre, size_m"));
  EXPECT_THAT(loadError("arms: {}\nbin:\n  centre: [0, 0]\n"),
              HasSubstr("bad.yaml:3: field 'bin.centre' must be a list of 3 numbers"));
  EXPECT_THAT(loadError("arms: {}\nbin:\n  size_m: [0.4, wide, 0.3]\n"),
              HasSubstr("bad.yaml:3: field 'bin.size_m' entry 1 has value 'wide', expected a number"));
  EXPECT_THAT(loadError("arms: {}\nbin:\n  size_m: [0.4, 0.01, 0.3]\n"),
              HasSubstr("bad.yaml:3: field 'bin.size_m' entry 1 is 0.01 m; each extent must lie in [0.05, 3] m"));
  EXPECT_THAT(loadError("arms: {}\nbin:\n  centre: [0, 0, 0.05]\n"),
              HasSubstr("bad.yaml:3: field 'bin.centre' puts the bin's floor at z = -0.1 m, below the ground"));
}

}  // namespace
}  // namespace coharvest::sim
