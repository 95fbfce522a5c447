#include "coharvest/control/arm_config.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "coharvest/core/errors.hpp"

namespace coharvest::control {
namespace {

const std::string kValid = R"(
role: grasp
driver: sim
base_xyz: [-0.60, -0.36, 1.0]
scan_viewpoints_deg:
  - [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]
bin_q_deg: [-150, -100, 100, -90, -90, 0]
detector: {model: models/yolo/apple.cfg, confidence: 0.3}
motion: {velocity_scale: 0.4}
grasp: {standoff_m: 0.1}
)";

std::string errorOf(const std::string& text) {
  try {
    (void)parseArmConfig(text, "arm.yaml");
  } catch (const core::InputError& error) {
    return error.what();
  }
  return "";
}

std::string replaced(const std::string& from, const std::string& to) {
  std::string text = kValid;
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

TEST(ArmConfigTest, ParsesEveryFieldOfAValidFile) {
  const ArmConfig c = parseArmConfig(kValid, "arm.yaml");
  EXPECT_EQ(c.role, ArmRole::kGrasp);
  EXPECT_NEAR(c.world_T_base.translation().x(), -0.60, 1e-12);
  ASSERT_EQ(c.scan_viewpoints.size(), 1U);
  EXPECT_NEAR(c.scan_viewpoints[0][1], -113.6 * 3.14159265358979323846 / 180.0, 1e-12);  // degrees in the file
  EXPECT_NEAR(c.detector.confidence, 0.3, 1e-12);
  EXPECT_NEAR(c.motion.velocity_scale, 0.4, 1e-12);
  EXPECT_NEAR(c.grasp.standoff_m, 0.1, 1e-12);
  EXPECT_NEAR(c.grasp.target_gate_m, 0.08, 1e-12);  // default
}

TEST(ArmConfigTest, EveryErrorNamesTheFileAndTheField) {
  struct Case {
    std::string text;
    std::string field;
  };
  const std::vector<Case> cases = {
      {replaced("role: grasp", "role: picker"), "'role'"},
      {replaced("role: grasp\n", ""), "'role'"},
      {replaced("driver: sim", "driver: ur_rtde"), "'driver'"},
      {replaced("base_xyz: [-0.60, -0.36, 1.0]", "base_xyz: [-0.60, -0.36]"), "'base_xyz'"},
      {replaced("base_xyz: [-0.60, -0.36, 1.0]\n", ""), "'base_xyz'"},
      {replaced("  - [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]", "  - [-89.2, -113.6, 103.9]"),
       "'scan_viewpoints_deg[0]'"},
      {replaced("bin_q_deg: [-150, -100, 100, -90, -90, 0]", "bin_q_deg: [-150, -100, 100, -90, -90, 900]"),
       "'bin_q_deg'"},
      {replaced("confidence: 0.3", "confidence: 1.5"), "'detector.confidence'"},
      {replaced("confidence: 0.3", "confidence: 0.3, max_range_m: -1"), "'detector.max_range_m'"},
      {replaced("confidence: 0.3", "confidence: 0.3, min_observation_score: 2"), "'detector.min_observation_score'"},
      {replaced("confidence: 0.3", "confidence: 0.3, input_size: 300"), "'detector.input_size'"},
      {replaced("confidence: 0.3", "confidence: 0.3, input_size: 64"), "'detector.input_size'"},
      {replaced("confidence: 0.3", "confidence: 0.3, publish_occluded_pinhole: maybe"),
       "'detector.publish_occluded_pinhole'"},
      {kValid + "bin_drop_xyz: [-0.4, -0.7]\n", "'bin_drop_xyz'"},
      {replaced("velocity_scale: 0.4", "velocity_scale: fast"), "'motion.velocity_scale'"},
      {replaced("standoff_m: 0.1", "standof_m: 0.1"), "'grasp.standof_m'"},
      {kValid + "colour: red\n", "'colour'"},
      {kValid + "home_q_deg: [0, -90, 90]\n", "'home_q_deg'"},
      {kValid + "place_fold_q_deg: [0, -113, 104, 10, -179]\n", "'place_fold_q_deg'"},
      {kValid + "place_way_back: later\n", "'place_way_back'"},
      {kValid + "place_turn: stretched\n", "'place_turn'"},
      {kValid + "place_fold_lean_deg: 15\n", "'place_fold_lean_deg'"},
      {kValid + "place_fold_lean_deg: [15, 0]\n", "'place_fold_lean_deg'"},
      {kValid + "place_fold_lean_deg: [15, far]\n", "'place_fold_lean_deg'"},
      {kValid + "place_fold_lean_deg: [120]\n", "'place_fold_lean_deg'"},
      {replaced("velocity_scale: 0.4", "velocity_scale: 0.4, recovery_relax_deg: 45"), "'motion.recovery_relax_deg'"},
      {replaced("velocity_scale: 0.4", "velocity_scale: 0.4, recovery_retreat_m: -0.1"), "'motion.recovery_retreat_m'"},
  };
  for (const Case& c : cases) {
    const std::string message = errorOf(c.text);
    EXPECT_NE(message.find("arm.yaml"), std::string::npos) << message;
    EXPECT_NE(message.find(c.field), std::string::npos) << "expected " << c.field << " in: " << message;
  }
}

TEST(ArmConfigTest, ShippedConfigsLoad) {
  const std::filesystem::path dir = std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy" / "config";
  const ArmConfig grasp = loadArmConfig(dir / "grasp_arm.yaml");
  EXPECT_EQ(grasp.role, ArmRole::kGrasp);
  const ArmConfig search = loadArmConfig(dir / "search_arm.yaml");
  EXPECT_EQ(search.role, ArmRole::kSearch);
  EXPECT_GE(grasp.scan_viewpoints.size(), 2U);
  EXPECT_GE(search.scan_viewpoints.size(), 2U);
}

TEST(ArmConfigTest, ShippedGraspConfigDropsOverTheScenesBin) {
  const std::filesystem::path root(COHARVEST_SOURCE_DIR);
  const ArmConfig grasp = loadArmConfig(root / "deploy" / "config" / "grasp_arm.yaml");
  ASSERT_TRUE(grasp.bin_drop_xyz.has_value());
  // The held apple hangs ~4.5 cm ahead of the TCP; the 0.4 m bin leaves 0.2 m either way.
  for (const char* scene : {"paper_two_apples.yaml", "orchard_row.yaml"}) {
    std::ifstream in(root / "sim" / "scenes" / scene);
    std::string line;
    bool found = false;
    while (std::getline(in, line)) {
      if (line.find("centre: [-0.34, -0.72, 0.15]") != std::string::npos) found = true;
    }
    EXPECT_TRUE(found) << scene << ": the bin moved; update bin_drop_xyz in deploy/config/grasp_arm.yaml";
  }
  EXPECT_NEAR(grasp.bin_drop_xyz->x() + 0.045, -0.34, 0.1);
  EXPECT_NEAR(grasp.bin_drop_xyz->y(), -0.72, 0.1);
  EXPECT_GT(grasp.bin_drop_xyz->z(), 0.3 + 0.1);
}

TEST(ArmConfigTest, DetectorFiltersDefaultOffAndParse) {
  EXPECT_EQ(parseArmConfig(kValid, "arm.yaml").detector.max_range_m, 0.0);
  const ArmConfig c = parseArmConfig(
      replaced("confidence: 0.3", "confidence: 0.3, max_range_m: 1.6, min_observation_score: 0.35"), "arm.yaml");
  EXPECT_DOUBLE_EQ(c.detector.max_range_m, 1.6);
  EXPECT_DOUBLE_EQ(c.detector.min_observation_score, 0.35);
  EXPECT_EQ(parseArmConfig(kValid, "arm.yaml").detector.input_size, 0);  // the cfg's own size
  EXPECT_FALSE(parseArmConfig(kValid, "arm.yaml").detector.publish_occluded_pinhole);
  EXPECT_TRUE(parseArmConfig(replaced("confidence: 0.3", "confidence: 0.3, publish_occluded_pinhole: true"), "arm.yaml")
                  .detector.publish_occluded_pinhole);
  EXPECT_EQ(parseArmConfig(replaced("confidence: 0.3", "confidence: 0.3, input_size: 320"), "arm.yaml").detector.input_size,
            320);
}

TEST(ArmConfigTest, RecoverySettingsDefaultAndParse) {
  const ArmConfig d = parseArmConfig(kValid, "arm.yaml");
  EXPECT_FALSE(d.home_q.has_value());
  EXPECT_DOUBLE_EQ(d.motion.recovery_relax_deg, 5.0);
  const ArmConfig c = parseArmConfig(
      replaced("velocity_scale: 0.4", "velocity_scale: 0.4, recovery_relax_deg: 3, recovery_retreat_m: 0.04") +
          "home_q_deg: [-90, -110, 100, 10, -180, -90]\n",
      "arm.yaml");
  EXPECT_DOUBLE_EQ(c.motion.recovery_relax_deg, 3.0);
  EXPECT_DOUBLE_EQ(c.motion.recovery_retreat_m, 0.04);
  ASSERT_TRUE(c.home_q.has_value());
  EXPECT_NEAR((*c.home_q)[1], -110.0 * 3.14159265358979323846 / 180.0, 1e-9);
}

TEST(ArmConfigTest, PlaceFoldIsOptionalAndShippedForTheGraspArm) {
  EXPECT_FALSE(parseArmConfig(kValid, "arm.yaml").place_fold_q.has_value());
  const ArmConfig c = parseArmConfig(kValid + "place_fold_q_deg: [0, -113.6, 103.9, 9.7, -179.2, -90]\n", "arm.yaml");
  ASSERT_TRUE(c.place_fold_q.has_value());
  EXPECT_NEAR((*c.place_fold_q)[2], 103.9 * 3.14159265358979323846 / 180.0, 1e-9);
  const std::filesystem::path dir = std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy" / "config";
  for (const char* file : {"grasp_arm.yaml", "grasp_arm_orchard_row.yaml"}) {
    EXPECT_TRUE(loadArmConfig(dir / file).place_fold_q.has_value()) << file;
  }
}

TEST(ArmConfigTest, PlaceWalksItsWayBackAtOnceUnlessTold) {
  using Way = ArmConfig::PlaceWayBack;
  EXPECT_EQ(parseArmConfig(kValid, "arm.yaml").place_way_back, Way::kAtOnce);
  EXPECT_EQ(parseArmConfig(kValid + "place_way_back: at_once\n", "arm.yaml").place_way_back, Way::kAtOnce);
  EXPECT_EQ(parseArmConfig(kValid + "place_way_back: with_next_move\n", "arm.yaml").place_way_back, Way::kWithNextMove);
  EXPECT_EQ(parseArmConfig(kValid + "place_way_back: from_the_bin\n", "arm.yaml").place_way_back, Way::kFromTheBin);
  EXPECT_FALSE(parseArmConfig(kValid, "arm.yaml").place_turn_from_node);
  EXPECT_FALSE(parseArmConfig(kValid + "place_turn: folded\n", "arm.yaml").place_turn_from_node);
  EXPECT_TRUE(parseArmConfig(kValid + "place_turn: from_the_node\n", "arm.yaml").place_turn_from_node);
}

TEST(ArmConfigTest, TheFoldLeansBackThenFurtherThenOverUnlessTold) {
  constexpr double kToRad = 3.14159265358979323846 / 180.0;
  const std::vector<double> by_default = parseArmConfig(kValid, "arm.yaml").place_fold_leans;
  ASSERT_EQ(by_default.size(), 3U);
  EXPECT_NEAR(by_default[0], 15.0 * kToRad, 1e-12);
  EXPECT_NEAR(by_default[1], 30.0 * kToRad, 1e-12);
  EXPECT_NEAR(by_default[2], -15.0 * kToRad, 1e-12);
  const std::vector<double> given = parseArmConfig(kValid + "place_fold_lean_deg: [-20, 10.5]\n", "arm.yaml").place_fold_leans;
  ASSERT_EQ(given.size(), 2U);
  EXPECT_NEAR(given[0], -20.0 * kToRad, 1e-12);
  EXPECT_NEAR(given[1], 10.5 * kToRad, 1e-12);
  EXPECT_TRUE(parseArmConfig(kValid + "place_fold_lean_deg: []\n", "arm.yaml").place_fold_leans.empty());
}

TEST(ArmConfigTest, SceneFileGivesTheBasePoseOfItsRole) {
  ArmConfig c = parseArmConfig(replaced("role: grasp", "role: search"), "arm.yaml");
  applyScene(c, std::filesystem::path(COHARVEST_SOURCE_DIR) / "sim" / "scenes" / "paper_two_apples.yaml");
  EXPECT_NEAR(c.world_T_base.translation().x(), -1.56, 1e-12);
  EXPECT_NEAR(c.world_T_base.translation().y(), 0.36, 1e-12);
  EXPECT_NEAR(c.initial_q[0], 101.2 * 3.14159265358979323846 / 180.0, 1e-12);
  // The scene's bin (centre [-0.34, -0.72, 0.15], 0.4 x 0.4 x 0.3 m) becomes a fixed obstacle,
  // once, however often the scene is applied.
  applyScene(c, std::filesystem::path(COHARVEST_SOURCE_DIR) / "sim" / "scenes" / "paper_two_apples.yaml");
  ASSERT_EQ(c.fixed_boxes.size(), 1U);
  EXPECT_EQ(c.fixed_boxes[0].name, "the harvest bin");
  EXPECT_NEAR((c.fixed_boxes[0].centre - Eigen::Vector3d(-0.34, -0.72, 0.15)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((c.fixed_boxes[0].size - Eigen::Vector3d(0.4, 0.4, 0.3)).norm(), 0.0, 1e-12);
}

TEST(ArmConfigTest, ABinWithoutPositiveSizeIsRefusedNamingTheField) {
  const std::filesystem::path scene = std::filesystem::temp_directory_path() /
                                      ("coharvest_bad_bin_scene_" + std::to_string(::getpid()) + ".yaml");
  std::ofstream(scene) << "arms:\n  grasp: {base_xyz: [-0.6, -0.36, 1.0]}\nbin: {centre: [0, 0, 0.1], size_m: [0.4, 0, 0.3]}\n";
  ArmConfig c = parseArmConfig(kValid, "arm.yaml");
  try {
    applyScene(c, scene);
    ADD_FAILURE() << "a bin of zero width was accepted";
  } catch (const core::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bin.size_m"), std::string::npos) << e.what();
  }
  std::filesystem::remove(scene);
}

const std::string kViews = R"(
scan_views:
  standoff_m: 0.5
  look_from: [-2.0, 0.0, 0.0]
  targets: {x: -0.1, y: [-0.8, 0.0, 3], z: [0.8, 1.4, 2]}
)";

TEST(ArmConfigTest, ScanViewsGridExpandsXThenYThenZ) {
  const ArmConfig c = parseArmConfig(kValid + kViews, "arm.yaml");
  ASSERT_TRUE(c.scan_views.has_value());
  const ScanViewSettings& v = *c.scan_views;
  EXPECT_DOUBLE_EQ(v.standoff_m, 0.5);
  EXPECT_NEAR((v.look_from - Eigen::Vector3d(-1.0, 0.0, 0.0)).norm(), 0.0, 1e-12);  // unit-ised
  ASSERT_EQ(v.targets.size(), 6U);
  EXPECT_EQ(v.grid_counts, (std::vector<int>{1, 3, 2}));
  EXPECT_NEAR((v.targets[0] - Eigen::Vector3d(-0.1, -0.8, 0.8)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((v.targets[1] - Eigen::Vector3d(-0.1, -0.8, 1.4)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((v.targets[2] - Eigen::Vector3d(-0.1, -0.4, 0.8)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((v.targets[5] - Eigen::Vector3d(-0.1, 0.0, 1.4)).norm(), 0.0, 1e-12);
  EXPECT_EQ(c.scan_viewpoints.size(), 1U);  // the joint viewpoints stay
}

TEST(ArmConfigTest, ScanViewsListDefaultsAndViewsAlone) {
  std::string text = kValid;
  text.replace(text.find("scan_viewpoints_deg:\n  - [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]\n"),
               std::string("scan_viewpoints_deg:\n  - [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]\n").size(), "");
  const ArmConfig c = parseArmConfig(text + "scan_views: {targets: [[-0.1, -0.3, 1.2], [-0.1, 0.0, 1.2]]}\n", "arm.yaml");
  EXPECT_TRUE(c.scan_viewpoints.empty());
  ASSERT_TRUE(c.scan_views.has_value());
  EXPECT_DOUBLE_EQ(c.scan_views->standoff_m, 0.55);
  EXPECT_NEAR((c.scan_views->look_from - Eigen::Vector3d(-1.0, 0.0, 0.0)).norm(), 0.0, 1e-12);
  EXPECT_EQ(c.scan_views->targets.size(), 2U);
  EXPECT_TRUE(c.scan_views->grid_counts.empty());
  // Neither joint viewpoints nor views: the scan would see nothing.
  const std::string message = errorOf(text);
  EXPECT_NE(message.find("'scan_viewpoints_deg'"), std::string::npos) << message;
  EXPECT_NE(message.find("scan_views"), std::string::npos) << message;
}

TEST(ArmConfigTest, EveryScanViewsErrorNamesItsField) {
  const auto views = [](const std::string& from, const std::string& to) {
    std::string text = kViews;
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return kValid + text.replace(at, from.size(), to);
  };
  struct Case {
    std::string text;
    std::string field;
    std::string fix;  ///< a word of the fix the message must give
  };
  const std::vector<Case> cases = {
      {kValid + "scan_views: [1, 2]\n", "'scan_views'", "mapping"},
      {views("standoff_m: 0.5", "standoff: 0.5"), "'scan_views.standoff'", "known fields"},
      {views("standoff_m: 0.5", "standoff_m: 0.05"), "'scan_views.standoff_m'", "[0.2, 2]"},
      {views("standoff_m: 0.5", "standoff_m: far"), "'scan_views.standoff_m'", "number"},
      {views("[-2.0, 0.0, 0.0]", "[0.0, 0.0, 0.0]"), "'scan_views.look_from'", "zero"},
      {views("[-2.0, 0.0, 0.0]", "[0.1, 0.0, -1.0]"), "'scan_views.look_from'", "vertical"},
      {views("[-2.0, 0.0, 0.0]", "[-1.0, 0.0]"), "'scan_views.look_from'", "3 numbers"},
      {views("  targets: {x: -0.1, y: [-0.8, 0.0, 3], z: [0.8, 1.4, 2]}\n", ""), "'scan_views.targets'", "missing"},
      {views("{x: -0.1, y: [-0.8, 0.0, 3], z: [0.8, 1.4, 2]}", "[]"), "'scan_views.targets'", "empty"},
      {views("{x: -0.1, y: [-0.8, 0.0, 3], z: [0.8, 1.4, 2]}", "[[-0.1, 0.0]]"), "'scan_views.targets[0]'",
       "3 numbers"},
      {views("{x: -0.1, y: [-0.8, 0.0, 3], z: [0.8, 1.4, 2]}", "here"), "'scan_views.targets'", "grid"},
      {views("x: -0.1, ", ""), "'scan_views.targets.x'", "missing"},
      {views("x: -0.1", "x: front"), "'scan_views.targets.x'", "number"},
      {views("[-0.8, 0.0, 3]", "[-0.8, 0.0, 2.5]"), "'scan_views.targets.y'", "whole number"},
      {views("[-0.8, 0.0, 3]", "[-0.8, 0.0, 1]"), "'scan_views.targets.y'", "[2, 50]"},
      {views("[-0.8, 0.0, 3]", "[-0.8, -0.8, 3]"), "'scan_views.targets.y'", "single number"},
      {views("[-0.8, 0.0, 3]", "[-0.8, 0.0]"), "'scan_views.targets.y'", "[from, to, count]"},
      {views("[0.8, 1.4, 2]", "[0.8, 1.4, 2], w: 1"), "'scan_views.targets.w'", "known fields"},
      {views("x: -0.1, y: [-0.8, 0.0, 3], z: [0.8, 1.4, 2]", "x: [-0.2, 0, 10], y: [-0.8, 0.0, 10], z: [0.8, 1.4, 3]"),
       "'scan_views.targets'", "at most 200"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const std::string message = errorOf(c.text);
    EXPECT_NE(message.find("arm.yaml"), std::string::npos) << i << ": " << message;
    EXPECT_NE(message.find(c.field), std::string::npos) << i << ": expected " << c.field << " in: " << message;
    EXPECT_NE(message.find(c.fix), std::string::npos) << i << ": expected '" << c.fix << "' in: " << message;
  }
  // A larger grid within the bound is fine.
  EXPECT_EQ(parseArmConfig(views("[-0.8, 0.0, 3]", "[-0.8, 0.0, 20]"), "arm.yaml").scan_views->targets.size(), 40U);
}

TEST(ArmConfigTest, ShippedOrchardGraspConfigLoadsWithAViewGrid) {
  const std::filesystem::path dir = std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy" / "config";
  const ArmConfig grasp = loadArmConfig(dir / "grasp_arm_orchard_row.yaml");
  EXPECT_EQ(grasp.role, ArmRole::kGrasp);
  ASSERT_TRUE(grasp.scan_views.has_value());
  EXPECT_GE(grasp.scan_views->targets.size(), 6U);
}

TEST(ArmConfigTest, MissingFilesAreNamed) {
  try {
    (void)loadArmConfig("/nonexistent/arm.yaml");
    FAIL();
  } catch (const core::InputError& error) {
    EXPECT_NE(std::string(error.what()).find("/nonexistent/arm.yaml"), std::string::npos);
  }
}

TEST(ArmConfigTest, WoodMapIsOnForTheGraspArmAndValidated) {
  const ArmConfig grasp = parseArmConfig(kValid, "arm.yaml");
  EXPECT_TRUE(grasp.wood_map.enabled);
  EXPECT_DOUBLE_EQ(grasp.wood_map.voxel_m, 0.02);
  EXPECT_DOUBLE_EQ(grasp.wood_map.max_range_m, 1.2);
  EXPECT_DOUBLE_EQ(grasp.wood_map.target_clearance_m, 0.10);
  EXPECT_FALSE(parseArmConfig(replaced("role: grasp", "role: search"), "arm.yaml").wood_map.enabled);
  const ArmConfig c = parseArmConfig(
      kValid + "wood_map: {enabled: false, voxel_m: 0.025, max_range_m: 1.0, target_clearance_m: 0.05}\n", "arm.yaml");
  EXPECT_FALSE(c.wood_map.enabled);
  EXPECT_DOUBLE_EQ(c.wood_map.voxel_m, 0.025);
  EXPECT_DOUBLE_EQ(c.wood_map.max_range_m, 1.0);
  EXPECT_DOUBLE_EQ(c.wood_map.target_clearance_m, 0.05);
  EXPECT_NE(errorOf(kValid + "wood_map: {voxel_m: 0.2}\n").find("arm.yaml: field 'wood_map.voxel_m' is 0.2; it must lie in"),
            std::string::npos);
  EXPECT_NE(errorOf(kValid + "wood_map: {enabled: maybe}\n").find("field 'wood_map.enabled' must be true or false"),
            std::string::npos);
  EXPECT_NE(errorOf(kValid + "wood_map: {voxels: 1}\n").find("field 'wood_map.voxels' is not a known field"),
            std::string::npos);
  const std::filesystem::path dir = std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy" / "config";
  EXPECT_TRUE(loadArmConfig(dir / "grasp_arm.yaml").wood_map.enabled);
}

TEST(ArmConfigTest, TwigsAreToldOnlyWhereConfiguredAndBounded) {
  const ArmConfig plain = parseArmConfig(kValid, "arm.yaml");
  EXPECT_DOUBLE_EQ(plain.wood_map.twig_max_width_m, 0.0);
  EXPECT_DOUBLE_EQ(plain.wood_map.twig_clearance_m, 0.0);
  const ArmConfig c = parseArmConfig(kValid + "wood_map: {twig_max_width_m: 0.016, twig_clearance_m: 0.25}\n", "arm.yaml");
  EXPECT_DOUBLE_EQ(c.wood_map.twig_max_width_m, 0.016);
  EXPECT_DOUBLE_EQ(c.wood_map.twig_clearance_m, 0.25);
  EXPECT_NE(errorOf(kValid + "wood_map: {twig_max_width_m: 0.2}\n").find("field 'wood_map.twig_max_width_m' is 0.2; it must lie in"),
            std::string::npos);
  EXPECT_NE(errorOf(kValid + "wood_map: {twig_clearance_m: -1}\n").find("field 'wood_map.twig_clearance_m' is -1; it must lie in"),
            std::string::npos);
  const std::filesystem::path dir = std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy" / "config";
  EXPECT_NO_THROW((void)loadArmConfig(dir / "grasp_arm_orchard_row.yaml"));
}


TEST(ArmConfigTest, NeighbourCoresAreOffByDefaultBoundedAndShippedForTheGraspArm) {
  EXPECT_DOUBLE_EQ(parseArmConfig(kValid, "arm.yaml").grasp.neighbour_core_share, 0.0);
  EXPECT_DOUBLE_EQ(
      parseArmConfig(replaced("grasp: {", "grasp: {neighbour_core_share: 0.4, "), "arm.yaml").grasp.neighbour_core_share, 0.4);
  const std::string over = errorOf(replaced("grasp: {", "grasp: {neighbour_core_share: 1.5, "));
  EXPECT_NE(over.find("grasp.neighbour_core_share"), std::string::npos) << over;
  const std::filesystem::path dir = std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy" / "config";
  for (const char* file : {"grasp_arm.yaml", "grasp_arm_orchard_row.yaml"}) {
    EXPECT_DOUBLE_EQ(loadArmConfig(dir / file).grasp.neighbour_core_share, 0.5) << file;
  }
}

TEST(ArmConfigTest, PreGraspMovesKeepOutOfTheNeighboursWholeOnlyWhereShipped) {
  EXPECT_DOUBLE_EQ(parseArmConfig(kValid, "arm.yaml").grasp.pre_grasp_neighbour_share, 0.0);
  EXPECT_DOUBLE_EQ(parseArmConfig(replaced("grasp: {", "grasp: {pre_grasp_neighbour_share: 1.2, "), "arm.yaml")
                       .grasp.pre_grasp_neighbour_share,
                   1.2);
  for (const char* bad : {"-0.1", "2", "whole"}) {
    const std::string e = errorOf(replaced("grasp: {", std::string("grasp: {pre_grasp_neighbour_share: ") + bad + ", "));
    EXPECT_NE(e.find("grasp.pre_grasp_neighbour_share"), std::string::npos) << bad << ": " << e;
  }
  const std::filesystem::path dir = std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy" / "config";
  for (const char* file : {"grasp_arm.yaml", "grasp_arm_orchard_row.yaml"}) {
    EXPECT_DOUBLE_EQ(loadArmConfig(dir / file).grasp.pre_grasp_neighbour_share, 1.0) << file;
  }
}

TEST(ArmConfigTest, TheGraphsApplesAreObstaclesOnlyWhereShippedAndRoundTheTargetLeftOut) {
  const ArmConfig d = parseArmConfig(kValid, "arm.yaml");
  EXPECT_DOUBLE_EQ(d.grasp.known_apple_share, 0.0);
  EXPECT_DOUBLE_EQ(d.grasp.known_apple_clearance_m, 0.15);
  const ArmConfig set = parseArmConfig(
      replaced("grasp: {", "grasp: {known_apple_share: 0.8, known_apple_clearance_m: 0.2, "), "arm.yaml");
  EXPECT_DOUBLE_EQ(set.grasp.known_apple_share, 0.8);
  EXPECT_DOUBLE_EQ(set.grasp.known_apple_clearance_m, 0.2);
  EXPECT_NE(errorOf(replaced("grasp: {", "grasp: {known_apple_share: -1, ")).find("grasp.known_apple_share"), std::string::npos);
  EXPECT_NE(errorOf(replaced("grasp: {", "grasp: {known_apple_clearance_m: near, ")).find("grasp.known_apple_clearance_m"),
            std::string::npos);
  const std::filesystem::path dir = std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy" / "config";
  for (const char* file : {"grasp_arm.yaml", "grasp_arm_orchard_row.yaml"}) {
    EXPECT_DOUBLE_EQ(loadArmConfig(dir / file).grasp.known_apple_share, 1.0) << file;
  }
  EXPECT_DOUBLE_EQ(loadArmConfig(dir / "search_arm.yaml").grasp.known_apple_share, 0.0);
}

TEST(ArmConfigTest, ConnectSettingsDefaultParseAndAreBounded) {
  const ArmConfig d = parseArmConfig(kValid, "arm.yaml");
  EXPECT_DOUBLE_EQ(d.connect.sky_depth_m, 10.0);
  EXPECT_DOUBLE_EQ(d.connect.foliage_give_m, 0.15);
  EXPECT_DOUBLE_EQ(d.connect.goal_skin_margin_m, 0.01);
  EXPECT_DOUBLE_EQ(d.connect.remeasure_gate_m, 0.07);
  const ArmConfig c = parseArmConfig(
      kValid + "connect: {sky_depth_m: 0, foliage_give_m: 0.1, goal_skin_margin_m: 0.03}\n", "arm.yaml");
  EXPECT_DOUBLE_EQ(c.connect.sky_depth_m, 0.0);  // 0: the sky stays unknown
  EXPECT_DOUBLE_EQ(c.connect.foliage_give_m, 0.1);
  EXPECT_DOUBLE_EQ(c.connect.goal_skin_margin_m, 0.03);
  EXPECT_NE(errorOf(kValid + "connect: {goal_skin_margin_m: 0.5}\n").find("connect.goal_skin_margin_m"),
            std::string::npos);
  const std::string error = errorOf(kValid + "connect: {sky_depth_m: -1}\n");
  EXPECT_NE(error.find("arm.yaml"), std::string::npos) << error;
  EXPECT_NE(error.find("connect.sky_depth_m"), std::string::npos) << error;
  EXPECT_NE(errorOf(kValid + "connect: {sky_m: 10}\n").find("sky_m"), std::string::npos);
  EXPECT_DOUBLE_EQ(loadArmConfig(std::filesystem::path(COHARVEST_SOURCE_DIR) / "deploy/config/search_arm.yaml")
                       .connect.sky_depth_m,
                   10.0);
}

}  // namespace
}  // namespace coharvest::control
