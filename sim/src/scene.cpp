#include "coharvest/sim/scene.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <initializer_list>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "coharvest/core/errors.hpp"

namespace coharvest::sim {
namespace {

constexpr double kDegree = 3.141592653589793 / 180.0;

std::string formatNumber(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

/// Reads fields with messages of the form "<file>:<line>: field 'a.b' ...".
class FieldReader {
 public:
  explicit FieldReader(std::string source) : source_(std::move(source)) {}

  [[nodiscard]] std::string at(const YAML::Node& node) const {
    return source_ + ":" + std::to_string(node.Mark().line + 1);
  }
  [[nodiscard]] core::InputError error(const YAML::Node& node, const std::string& text) const {
    return core::InputError(at(node) + ": " + text);
  }

  void requireMap(const YAML::Node& node, const std::string& field) const {
    if (!node.IsMap()) {
      throw error(node, "field '" + field + "' must be a mapping of names to values");
    }
  }

  /// Refuses keys outside `known` so that a misspelt field is not silently ignored.
  void checkKeys(const YAML::Node& map, const std::string& prefix, std::initializer_list<const char*> known) const {
    for (const auto& entry : map) {
      const std::string key = entry.first.as<std::string>();
      bool found = false;
      std::string list;
      for (const char* name : known) {
        found = found || key == name;
        list += (list.empty() ? "" : ", ") + std::string(name);
      }
      if (!found) {
        throw error(entry.first, "unknown field '" + prefix + key + "'; valid fields here: " + list);
      }
    }
  }

  [[nodiscard]] double number(const YAML::Node& map, const std::string& key, const std::string& prefix,
                              double fallback, double lo = -std::numeric_limits<double>::infinity(),
                              double hi = std::numeric_limits<double>::infinity()) const {
    const YAML::Node node = map[key];
    if (!node) {
      return fallback;
    }
    double value = 0.0;
    try {
      value = node.as<double>();
    } catch (const YAML::Exception&) {
      throw error(node, "field '" + prefix + key + "' has value '" + scalarText(node) + "', expected a number");
    }
    if (!std::isfinite(value) || value < lo || value > hi) {
      throw error(node, "field '" + prefix + key + "' is " + formatNumber(value) + "; it must lie in [" +
                            formatNumber(lo) + ", " + formatNumber(hi) + "]");
    }
    return value;
  }

  [[nodiscard]] long long integer(const YAML::Node& map, const std::string& key, const std::string& prefix,
                                  long long fallback, long long lo, long long hi) const {
    const YAML::Node node = map[key];
    if (!node) {
      return fallback;
    }
    long long value = 0;
    try {
      value = node.as<long long>();
    } catch (const YAML::Exception&) {
      throw error(node, "field '" + prefix + key + "' has value '" + scalarText(node) + "', expected a whole number");
    }
    if (value < lo || value > hi) {
      throw error(node, "field '" + prefix + key + "' is " + std::to_string(value) + "; it must lie in [" +
                            std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
    return value;
  }

  [[nodiscard]] std::uint64_t seed(const YAML::Node& map, const std::string& key, const std::string& prefix,
                                   std::uint64_t fallback) const {
    const YAML::Node node = map[key];
    if (!node) {
      return fallback;
    }
    try {
      return node.as<std::uint64_t>();
    } catch (const YAML::Exception&) {
      throw error(node, "field '" + prefix + key + "' has value '" + scalarText(node) +
                            "', expected a non-negative whole number");
    }
  }

  [[nodiscard]] bool boolean(const YAML::Node& map, const std::string& key, const std::string& prefix,
                             bool fallback) const {
    const YAML::Node node = map[key];
    if (!node) {
      return fallback;
    }
    try {
      return node.as<bool>();
    } catch (const YAML::Exception&) {
      throw error(node, "field '" + prefix + key + "' has value '" + scalarText(node) + "', expected true or false");
    }
  }

  [[nodiscard]] std::string text(const YAML::Node& map, const std::string& key, const std::string& prefix,
                                 const std::string& fallback) const {
    const YAML::Node node = map[key];
    if (!node) {
      return fallback;
    }
    if (!node.IsScalar()) {
      throw error(node, "field '" + prefix + key + "' must be a single word");
    }
    return node.Scalar();
  }

  template <int N>
  [[nodiscard]] Eigen::Matrix<double, N, 1> vector(const YAML::Node& map, const std::string& key,
                                                   const std::string& prefix,
                                                   const Eigen::Matrix<double, N, 1>& fallback) const {
    const YAML::Node node = map[key];
    if (!node) {
      return fallback;
    }
    const std::string field = prefix + key;
    if (!node.IsSequence() || node.size() != static_cast<std::size_t>(N)) {
      throw error(node, "field '" + field + "' must be a list of " + std::to_string(N) + " numbers, e.g. [" +
                            (N == 3 ? "0.0, 0.0, 1.0" : "0, -90, 90, -90, -90, 0") + "]");
    }
    Eigen::Matrix<double, N, 1> value;
    for (int i = 0; i < N; ++i) {
      try {
        value[i] = node[static_cast<std::size_t>(i)].as<double>();
      } catch (const YAML::Exception&) {
        throw error(node[static_cast<std::size_t>(i)], "field '" + field + "' entry " + std::to_string(i) +
                                                           " has value '" +
                                                           scalarText(node[static_cast<std::size_t>(i)]) +
                                                           "', expected a number");
      }
      if (!std::isfinite(value[i])) {
        throw error(node, "field '" + field + "' entry " + std::to_string(i) + " is not finite");
      }
    }
    return value;
  }

 private:
  static std::string scalarText(const YAML::Node& node) {
    return node.IsScalar() ? node.Scalar() : std::string("<not a scalar>");
  }
  std::string source_;
};

AppleVariety parseVariety(const FieldReader& reader, const YAML::Node& node, const std::string& field) {
  const std::string name = node.IsScalar() ? node.Scalar() : "";
  for (const AppleVariety variety : {AppleVariety::kRed, AppleVariety::kRedYellow, AppleVariety::kYellowGreen}) {
    if (name == appleVarietyName(variety)) {
      return variety;
    }
  }
  throw reader.error(node, "field '" + field + "' is '" + name + "'; valid varieties: red, red_yellow, yellow_green");
}

Eigen::Isometry3d poseFrom(const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy_deg) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = xyz;
  // URDF convention: fixed-axis roll, pitch, yaw = Rz(yaw) Ry(pitch) Rx(roll).
  pose.linear() = (Eigen::AngleAxisd(rpy_deg.z() * kDegree, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(rpy_deg.y() * kDegree, Eigen::Vector3d::UnitY()) *
                   Eigen::AngleAxisd(rpy_deg.x() * kDegree, Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  return pose;
}

ArmPlacement readArm(const FieldReader& reader, const YAML::Node& node, const std::string& prefix,
                     const ArmPlacement& fallback) {
  reader.requireMap(node, prefix.substr(0, prefix.size() - 1));
  reader.checkKeys(node, prefix, {"base_xyz", "base_rpy_deg", "pedestal_height_m", "initial_q_deg"});
  ArmPlacement arm = fallback;
  const Eigen::Vector3d xyz = reader.vector<3>(node, "base_xyz", prefix, fallback.world_T_base.translation());
  const Eigen::Vector3d rpy = reader.vector<3>(node, "base_rpy_deg", prefix, Eigen::Vector3d::Zero());
  arm.world_T_base = poseFrom(xyz, rpy);
  arm.pedestal_height_m = reader.number(node, "pedestal_height_m", prefix, xyz.z(), 0.0, 5.0);
  Eigen::Matrix<double, 6, 1> q_deg;
  for (int i = 0; i < 6; ++i) {
    q_deg[i] = fallback.initial_q[static_cast<std::size_t>(i)] / kDegree;
  }
  q_deg = reader.vector<6>(node, "initial_q_deg", prefix, q_deg);
  for (int i = 0; i < 6; ++i) {
    arm.initial_q[static_cast<std::size_t>(i)] = q_deg[i] * kDegree;
  }
  return arm;
}

SceneDescription parseScene(const YAML::Node& root, const std::string& source,
                            std::optional<std::uint64_t> seed_override) {
  const FieldReader reader(source);
  if (!root.IsMap()) {
    throw core::InputError(source + ": a scene must be a mapping with at least 'name' and 'arms' (see sim/scenes/)");
  }
  reader.checkKeys(root, "", {"name", "lighting", "sun_azimuth_deg", "stem_break_force_n", "arms", "tree", "apples",
                              "leaf_clusters", "backdrop", "bin"});
  SceneDescription scene;
  scene.source = source;
  scene.name = reader.text(root, "name", "", "unnamed");
  if (const YAML::Node lighting = root["lighting"]) {
    try {
      scene.lighting = parseLightingPreset(lighting.IsScalar() ? lighting.Scalar() : "");
    } catch (const std::invalid_argument& e) {
      throw reader.error(lighting, std::string("field 'lighting': ") + e.what());
    }
  }
  scene.sun_azimuth_rad = reader.number(root, "sun_azimuth_deg", "", 0.0, -360.0, 360.0) * kDegree;
  scene.stem_break_force_n = reader.number(root, "stem_break_force_n", "", 20.0, 0.5, 500.0);

  // Seed paper's placement: bases 1.2 m apart, the Grasp arm near the tree, the Search arm
  // further back (here also to the side, so that it sees round the Grasp arm).
  scene.grasp_arm.world_T_base = poseFrom({-0.60, -0.36, 1.0}, Eigen::Vector3d::Zero());
  scene.grasp_arm.pedestal_height_m = 1.0;
  scene.search_arm.world_T_base = poseFrom({-1.56, 0.36, 1.0}, Eigen::Vector3d::Zero());
  scene.search_arm.pedestal_height_m = 1.0;
  const YAML::Node arms = root["arms"];
  if (!arms) {
    throw reader.error(root, "required field 'arms' is missing (give arms.grasp and arms.search base poses)");
  }
  reader.requireMap(arms, "arms");
  reader.checkKeys(arms, "arms.", {"grasp", "search"});
  if (arms["grasp"]) {
    scene.grasp_arm = readArm(reader, arms["grasp"], "arms.grasp.", scene.grasp_arm);
  }
  if (arms["search"]) {
    scene.search_arm = readArm(reader, arms["search"], "arms.search.", scene.search_arm);
  }

  TreeParameters& tree = scene.tree;
  if (const YAML::Node node = root["tree"]) {
    reader.requireMap(node, "tree");
    reader.checkKeys(node, "tree.", {"generate", "seed", "trunk_base", "height_m", "trunk_radius_m", "branch_count",
                                     "branch_length_m", "lowest_branch_m", "wall_flatness",
                                     "leaf_clusters_per_branch", "leaves_per_cluster", "leaf_length_m", "apple_count",
                                     "apple_diameter_m", "variety_weights"});
    const std::string p = "tree.";
    scene.generate_tree = reader.boolean(node, "generate", p, true);
    tree.seed = reader.seed(node, "seed", p, tree.seed);
    tree.trunk_base = reader.vector<3>(node, "trunk_base", p, tree.trunk_base);
    tree.height_m = reader.number(node, "height_m", p, tree.height_m, 0.5, 8.0);
    tree.trunk_radius_m = reader.number(node, "trunk_radius_m", p, tree.trunk_radius_m, 0.01, 0.3);
    tree.branch_count = static_cast<int>(reader.integer(node, "branch_count", p, tree.branch_count, 0, 200));
    const Eigen::Vector2d lengths = reader.vector<2>(
        node, "branch_length_m", p, Eigen::Vector2d(tree.branch_length_min_m, tree.branch_length_max_m));
    if (lengths.x() <= 0.0 || lengths.y() < lengths.x()) {
      throw reader.error(node["branch_length_m"],
                         "field 'tree.branch_length_m' must be [min, max] with 0 < min <= max (metres)");
    }
    tree.branch_length_min_m = lengths.x();
    tree.branch_length_max_m = lengths.y();
    tree.lowest_branch_m = reader.number(node, "lowest_branch_m", p, tree.lowest_branch_m, 0.0, tree.height_m);
    tree.wall_flatness = reader.number(node, "wall_flatness", p, tree.wall_flatness, 0.0, 1.0);
    tree.leaf_clusters_per_branch = static_cast<int>(
        reader.integer(node, "leaf_clusters_per_branch", p, tree.leaf_clusters_per_branch, 0, 100));
    tree.leaves_per_cluster =
        static_cast<int>(reader.integer(node, "leaves_per_cluster", p, tree.leaves_per_cluster, 0, 100));
    tree.leaf_length_m = reader.number(node, "leaf_length_m", p, tree.leaf_length_m, 0.01, 0.3);
    tree.apple_count = static_cast<int>(reader.integer(node, "apple_count", p, tree.apple_count, 0, 2000));
    const Eigen::Vector2d diameters = reader.vector<2>(
        node, "apple_diameter_m", p, Eigen::Vector2d(tree.apple_diameter_min_m, tree.apple_diameter_max_m));
    if (diameters.x() < 0.02 || diameters.y() > 0.2 || diameters.y() < diameters.x()) {
      throw reader.error(node["apple_diameter_m"],
                         "field 'tree.apple_diameter_m' must be [min, max] with 0.02 <= min <= max <= 0.2 (metres)");
    }
    tree.apple_diameter_min_m = diameters.x();
    tree.apple_diameter_max_m = diameters.y();
    const Eigen::Vector3d weights = reader.vector<3>(
        node, "variety_weights", p,
        Eigen::Vector3d(tree.variety_weights[0], tree.variety_weights[1], tree.variety_weights[2]));
    if (weights.minCoeff() < 0.0 || weights.sum() <= 0.0) {
      throw reader.error(node["variety_weights"],
                         "field 'tree.variety_weights' must be three non-negative shares "
                         "[red, red_yellow, yellow_green] with a positive sum");
    }
    tree.variety_weights = {weights.x(), weights.y(), weights.z()};
  }
  if (seed_override) {
    tree.seed = *seed_override;
  }

  if (const YAML::Node list = root["apples"]) {
    if (!list.IsSequence()) {
      throw reader.error(list, "field 'apples' must be a list of {position, diameter_m, variety}");
    }
    for (std::size_t i = 0; i < list.size(); ++i) {
      const YAML::Node item = list[i];
      const std::string p = "apples[" + std::to_string(i) + "].";
      reader.requireMap(item, p.substr(0, p.size() - 1));
      reader.checkKeys(item, p, {"position", "diameter_m", "variety"});
      if (!item["position"]) {
        throw reader.error(item, "required field '" + p + "position' is missing");
      }
      ExplicitApple apple;
      apple.position = reader.vector<3>(item, "position", p, Eigen::Vector3d::Zero());
      apple.diameter_m = reader.number(item, "diameter_m", p, apple.diameter_m, 0.02, 0.2);
      if (item["variety"]) {
        apple.variety = parseVariety(reader, item["variety"], p + "variety");
      }
      scene.apples.push_back(apple);
    }
  }
  if (const YAML::Node list = root["leaf_clusters"]) {
    if (!list.IsSequence()) {
      throw reader.error(list, "field 'leaf_clusters' must be a list of {centre, radius_m, leaves}");
    }
    for (std::size_t i = 0; i < list.size(); ++i) {
      const YAML::Node item = list[i];
      const std::string p = "leaf_clusters[" + std::to_string(i) + "].";
      reader.requireMap(item, p.substr(0, p.size() - 1));
      reader.checkKeys(item, p, {"centre", "radius_m", "leaves"});
      if (!item["centre"]) {
        throw reader.error(item, "required field '" + p + "centre' is missing");
      }
      ExplicitLeafCluster cluster;
      cluster.centre = reader.vector<3>(item, "centre", p, Eigen::Vector3d::Zero());
      cluster.radius_m = reader.number(item, "radius_m", p, cluster.radius_m, 0.01, 1.0);
      cluster.leaves = static_cast<int>(reader.integer(item, "leaves", p, cluster.leaves, 1, 500));
      scene.leaf_clusters.push_back(cluster);
    }
  }
  scene.bin = defaultBin(scene.grasp_arm.world_T_base);
  if (const YAML::Node node = root["bin"]) {
    reader.requireMap(node, "bin");
    reader.checkKeys(node, "bin.", {"centre", "size_m"});
    scene.bin.centre = reader.vector<3>(node, "centre", "bin.", scene.bin.centre);
    scene.bin.size = reader.vector<3>(node, "size_m", "bin.", scene.bin.size);
    for (int i = 0; i < 3; ++i) {
      if (scene.bin.size[i] < 0.05 || scene.bin.size[i] > 3.0) {
        throw reader.error(node["size_m"], "field 'bin.size_m' entry " + std::to_string(i) + " is " +
                                               formatNumber(scene.bin.size[i]) +
                                               " m; each extent must lie in [0.05, 3] m (e.g. [0.4, 0.4, 0.3])");
      }
    }
    const double floor_z = scene.bin.centre.z() - 0.5 * scene.bin.size.z();
    if (floor_z < -1e-6) {
      throw reader.error(node["centre"] ? node["centre"] : node,
                         "field 'bin.centre' puts the bin's floor at z = " + formatNumber(floor_z) +
                             " m, below the ground; give centre z >= size_m z / 2 (" +
                             formatNumber(0.5 * scene.bin.size.z()) + " m to stand on the ground)");
    }
  }
  if (const YAML::Node node = root["backdrop"]) {
    reader.requireMap(node, "backdrop");
    reader.checkKeys(node, "backdrop.", {"enabled", "row_spacing_m", "rows_each_side"});
    scene.backdrop.enabled = reader.boolean(node, "enabled", "backdrop.", scene.backdrop.enabled);
    scene.backdrop.row_spacing_m =
        reader.number(node, "row_spacing_m", "backdrop.", scene.backdrop.row_spacing_m, 1.5, 20.0);
    scene.backdrop.rows_each_side =
        static_cast<int>(reader.integer(node, "rows_each_side", "backdrop.", scene.backdrop.rows_each_side, 0, 6));
  }
  return scene;
}

}  // namespace

BinDescription defaultBin(const Eigen::Isometry3d& world_T_grasp_base) {
  BinDescription bin;
  const Eigen::Vector3d base = world_T_grasp_base.translation();
  // 0.15 m back from the tree and 0.49 m along -y from the Grasp arm's base: 0.2 m clear of its
  // pedestal and about 0.7 m from its shoulder for a cup 0.25 m above the rim.
  bin.centre = Eigen::Vector3d(base.x() - 0.15, base.y() - 0.49, 0.5 * bin.size.z());
  return bin;
}

std::string_view armRoleName(ArmRole role) { return role == ArmRole::kGrasp ? "grasp" : "search"; }

std::string_view appleVarietyName(AppleVariety variety) {
  switch (variety) {
    case AppleVariety::kRed:
      return "red";
    case AppleVariety::kRedYellow:
      return "red_yellow";
    case AppleVariety::kYellowGreen:
      return "yellow_green";
  }
  return "red";
}

SceneDescription loadSceneString(const std::string& yaml, const std::string& source_name,
                                 std::optional<std::uint64_t> seed_override) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::ParserException& e) {
    throw core::InputError(source_name + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  return parseScene(root, source_name, seed_override);
}

SceneDescription loadSceneFile(const std::filesystem::path& path, std::optional<std::uint64_t> seed_override) {
  const std::string name = path.string();
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) {
    throw core::InputError("scene file '" + name + "' does not exist; shipped scenes are in sim/scenes/");
  }
  YAML::Node root;
  try {
    root = YAML::LoadFile(name);
  } catch (const YAML::ParserException& e) {
    throw core::InputError(name + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  } catch (const YAML::Exception& e) {
    throw core::InputError("scene file '" + name + "' cannot be read: " + e.what());
  }
  return parseScene(root, name, seed_override);
}

}  // namespace coharvest::sim
