#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "coharvest/sim/lighting.hpp"

namespace coharvest::sim {

/// The two arms of the seed paper's system.
enum class ArmRole { kGrasp, kSearch };
inline constexpr std::array<ArmRole, 2> kArmRoles{ArmRole::kGrasp, ArmRole::kSearch};
[[nodiscard]] std::string_view armRoleName(ArmRole role);  ///< "grasp", "search"

/// Apple cultivars by colour, the classes the detector must cover.
enum class AppleVariety { kRed, kRedYellow, kYellowGreen };
[[nodiscard]] std::string_view appleVarietyName(AppleVariety variety);  ///< "red", "red_yellow", "yellow_green"

struct ArmPlacement {
  /// World pose of the arm's controller Base frame (URDF link `base`, the IK reference).
  Eigen::Isometry3d world_T_base = Eigen::Isometry3d::Identity();
  /// Joint positions at start, rad, in the URDF's joint order.
  std::array<double, 6> initial_q{0.0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966,
                                  -1.5707963267948966, 0.0};
  /// Height of the pedestal under the base (a post from the ground to the base), m; 0 = none.
  double pedestal_height_m = 0.0;
};

/// Parameters of the procedural tree: a tall-spindle apple tree trained to a narrow fruit wall
/// along the row (world y), the form of modern high-density orchards where two-arm harvesters work.
struct TreeParameters {
  Eigen::Vector3d trunk_base{0.0, 0.0, 0.0};  ///< world position of the trunk foot, m
  double height_m = 3.0;                      ///< trunk height
  double trunk_radius_m = 0.055;              ///< at the foot; tapers to a third at the top
  int branch_count = 14;                      ///< scaffold branches along the trunk
  double branch_length_min_m = 0.45;
  double branch_length_max_m = 0.95;
  double lowest_branch_m = 0.6;               ///< height of the lowest scaffold branch
  /// 0 = branches in every direction (round tree), 1 = all along the row (flat fruit wall).
  double wall_flatness = 0.7;
  int leaf_clusters_per_branch = 9;
  int leaves_per_cluster = 7;
  double leaf_length_m = 0.085;  ///< apple leaves: blades 5-10 cm long, about half as wide
  int apple_count = 36;
  double apple_diameter_min_m = 0.065;
  double apple_diameter_max_m = 0.090;
  /// Relative shares of the varieties (red, red-yellow, yellow-green); need not sum to 1.
  std::array<double, 3> variety_weights{0.5, 0.3, 0.2};
  std::uint64_t seed = 1;
};

struct ExplicitApple {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< centre, world, m
  double diameter_m = 0.075;
  AppleVariety variety = AppleVariety::kRed;
};

/// A hand-placed leaf cluster (a group of leaves around `centre`), for scenes that need an
/// occluder exactly where it is (e.g. the paper's apple B hidden from the Grasp arm).
struct ExplicitLeafCluster {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius_m = 0.08;
  int leaves = 12;
};

/// Distant orchard rows and trees drawn for backgrounds (not simulated).
struct BackdropParameters {
  bool enabled = true;
  double row_spacing_m = 3.5;  ///< distance between orchard rows (tall spindle: 3-4 m)
  int rows_each_side = 2;
};

/// An open-topped box on the ground that released apples fall into (the harvest bin).
struct BinDescription {
  Eigen::Vector3d centre{-0.75, -0.85, 0.15};  ///< centre of the box, world, m
  Eigen::Vector3d size{0.4, 0.4, 0.3};         ///< outer extents along world x, y, z, m

  /// True when `point` lies inside the box (its footprint, from the floor to the rim).
  [[nodiscard]] bool contains(const Eigen::Vector3d& point) const {
    const Eigen::Vector3d d = (point - centre).cwiseAbs();
    return d.x() <= 0.5 * size.x() && d.y() <= 0.5 * size.y() && d.z() <= 0.5 * size.z();
  }
};

/// Where the bin goes when a scene gives none: on the ground beside the Grasp arm, on the side
/// away from the Search arm and back from the tree, where the Grasp arm reaches above it.
[[nodiscard]] BinDescription defaultBin(const Eigen::Isometry3d& world_T_grasp_base);

struct SceneDescription {
  std::string name;
  std::string source;  ///< file the scene came from (for messages)
  ArmPlacement grasp_arm;
  ArmPlacement search_arm;
  bool generate_tree = true;
  TreeParameters tree;
  std::vector<ExplicitApple> apples;
  std::vector<ExplicitLeafCluster> leaf_clusters;
  BackdropParameters backdrop;
  LightingPreset lighting = LightingPreset::kOvercast;
  double sun_azimuth_rad = 0.0;
  double stem_break_force_n = 20.0;  ///< pull force that breaks an apple's stem
  BinDescription bin;                ///< `bin:` block, else defaultBin(grasp_arm.world_T_base)

  [[nodiscard]] const ArmPlacement& arm(ArmRole role) const {
    return role == ArmRole::kGrasp ? grasp_arm : search_arm;
  }
};

/// Loads a scene YAML (see sim/scenes/). `seed_override` replaces the file's tree seed (the
/// `--seed N` of coharvest_sim). Throws core::InputError naming the file, the line and the field.
[[nodiscard]] SceneDescription loadSceneFile(const std::filesystem::path& path,
                                             std::optional<std::uint64_t> seed_override = std::nullopt);
/// The same from text; `source_name` stands in for the file name in messages.
[[nodiscard]] SceneDescription loadSceneString(const std::string& yaml, const std::string& source_name,
                                               std::optional<std::uint64_t> seed_override = std::nullopt);

}  // namespace coharvest::sim
