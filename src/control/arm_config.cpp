#include "coharvest/control/arm_config.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "coharvest/core/errors.hpp"

namespace coharvest::control {
namespace {

constexpr double kDegree = 3.14159265358979323846 / 180.0;

/// Reads fields of one YAML document and turns every problem into an InputError that names
/// the file, the field and the fix.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[nodiscard]] core::InputError error(const std::string& field, const std::string& problem) const {
    return core::InputError(source_ + ": field '" + field + "' " + problem);
  }

  void checkKeys(const YAML::Node& node, const std::string& prefix, const std::set<std::string>& known) const {
    for (const auto& entry : node) {
      const std::string key = entry.first.as<std::string>();
      if (known.count(key) == 0) {
        std::string list;
        for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
        throw error(prefix + key, "is not a known field; known fields here: " + list);
      }
    }
  }

  [[nodiscard]] YAML::Node map(const YAML::Node& parent, const std::string& key, const std::string& field) const {
    const YAML::Node node = parent[key];
    if (node && !node.IsMap()) throw error(field, "must be a mapping of fields");
    return node;
  }

  [[nodiscard]] double number(const YAML::Node& parent, const std::string& key, const std::string& field,
                              double fallback, double low, double high, bool low_open = false) const {
    const YAML::Node node = parent[key];
    if (!node) return fallback;
    double value = 0.0;
    try {
      value = node.as<double>();
    } catch (const YAML::Exception&) {
      throw error(field, "must be a number (got '" + scalar(node) + "')");
    }
    if (!std::isfinite(value) || value > high || (low_open ? value <= low : value < low)) {
      std::ostringstream range;
      range << (low_open ? "(" : "[") << low << ", " << high << "]";
      throw error(field, "is " + scalar(node) + "; it must lie in " + range.str());
    }
    return value;
  }

  [[nodiscard]] std::string text(const YAML::Node& parent, const std::string& key, const std::string& field,
                                 const std::string& fallback, bool required = false) const {
    const YAML::Node node = parent[key];
    if (!node) {
      if (required) throw error(field, "is missing");
      return fallback;
    }
    if (!node.IsScalar()) throw error(field, "must be a string");
    return node.as<std::string>();
  }

  template <int N>
  [[nodiscard]] Eigen::Matrix<double, N, 1> vector(const YAML::Node& node, const std::string& field) const {
    if (!node.IsSequence() || node.size() != static_cast<std::size_t>(N)) {
      throw error(field, "must be a list of " + std::to_string(N) + " numbers, e.g. [" +
                             std::string(N == 3 ? "0, 0, 0" : "0, -90, 90, -90, -90, 0") + "]");
    }
    Eigen::Matrix<double, N, 1> v;
    for (int i = 0; i < N; ++i) {
      try {
        v[i] = node[static_cast<std::size_t>(i)].as<double>();
      } catch (const YAML::Exception&) {
        throw error(field, "entry " + std::to_string(i) + " must be a number");
      }
      if (!std::isfinite(v[i])) throw error(field, "entry " + std::to_string(i) + " must be finite");
    }
    return v;
  }

  [[nodiscard]] core::JointVector6 jointsDeg(const YAML::Node& node, const std::string& field) const {
    const Eigen::Matrix<double, 6, 1> deg = vector<6>(node, field);
    for (int i = 0; i < 6; ++i) {
      if (std::abs(deg[i]) > 360.0) {
        throw error(field, "entry " + std::to_string(i) + " is " + std::to_string(deg[i]) +
                               " deg; UR5 joints lie in [-360, 360] deg (the file gives degrees, not radians)");
      }
    }
    return deg * kDegree;
  }

 private:
  static std::string scalar(const YAML::Node& node) { return node.IsScalar() ? node.Scalar() : "a non-scalar"; }
  std::string source_;
};

/// One axis of a `scan_views.targets` grid: a number (one value) or [from, to, count].
std::vector<double> gridAxis(const Reader& r, const YAML::Node& node, const std::string& field) {
  if (!node) throw r.error(field, "is missing; give a number (m) or [from, to, count]");
  if (node.IsScalar()) {
    double value = 0.0;
    try {
      value = node.as<double>();
    } catch (const YAML::Exception&) {
      throw r.error(field, "must be a number (m) or [from, to, count] (got '" + node.Scalar() + "')");
    }
    if (!std::isfinite(value)) throw r.error(field, "must be finite");
    return {value};
  }
  const Eigen::Vector3d range = [&] {
    if (!node.IsSequence() || node.size() != 3) {
      throw r.error(field, "must be a number (m) or [from, to, count], e.g. [-0.9, 0.1, 3]");
    }
    return r.vector<3>(node, field);
  }();
  const double count = range.z();
  if (count != std::floor(count) || count < 2 || count > 50) {
    throw r.error(field, "count (its third entry) must be a whole number in [2, 50]; for one value give a number");
  }
  if (range.x() == range.y()) throw r.error(field, "from and to are equal; give a single number instead");
  std::vector<double> values;
  const int n = static_cast<int>(count);
  for (int i = 0; i < n; ++i) values.push_back(range.x() + (range.y() - range.x()) * i / (n - 1));
  return values;
}

ScanViewSettings parseScanViews(const Reader& r, const YAML::Node& node) {
  if (!node.IsMap()) throw r.error("scan_views", "must be a mapping of fields (standoff_m, look_from, targets)");
  r.checkKeys(node, "scan_views.", {"standoff_m", "look_from", "targets"});
  ScanViewSettings v;
  // Nearer than ~0.2 m the D435 measures no depth; beyond 2 m the UR5 is no help.
  v.standoff_m = r.number(node, "standoff_m", "scan_views.standoff_m", v.standoff_m, 0.2, 2.0);
  if (node["look_from"]) {
    const Eigen::Vector3d d = r.vector<3>(node["look_from"], "scan_views.look_from");
    if (d.norm() < 1e-6) throw r.error("scan_views.look_from", "is a zero vector; give the direction from the targets towards the camera, e.g. [-1, 0, 0]");
    v.look_from = d.normalized();
    // Image up is world +z projected off the optical axis: looking straight up or down leaves
    // it undefined (and the image would spin with rounding).
    if (std::abs(v.look_from.z()) > std::cos(10.0 * kDegree)) {
      throw r.error("scan_views.look_from", "points within 10 deg of vertical; the camera's image up (world +z) is "
                                            "then undefined: tilt it towards the horizontal");
    }
  }
  const YAML::Node targets = node["targets"];
  if (!targets) throw r.error("scan_views.targets", "is missing; give a list of [x, y, z] (world, m) or a grid {x, y, z}");
  if (targets.IsSequence()) {
    if (targets.size() == 0) throw r.error("scan_views.targets", "is empty; give at least one [x, y, z] (world, m)");
    for (std::size_t i = 0; i < targets.size(); ++i) {
      v.targets.push_back(r.vector<3>(targets[i], "scan_views.targets[" + std::to_string(i) + "]"));
    }
  } else if (targets.IsMap()) {
    r.checkKeys(targets, "scan_views.targets.", {"x", "y", "z"});
    const std::vector<double> xs = gridAxis(r, targets["x"], "scan_views.targets.x");
    const std::vector<double> ys = gridAxis(r, targets["y"], "scan_views.targets.y");
    const std::vector<double> zs = gridAxis(r, targets["z"], "scan_views.targets.z");
    if (xs.size() * ys.size() * zs.size() > 200) {
      throw r.error("scan_views.targets", "makes " + std::to_string(xs.size() * ys.size() * zs.size()) +
                                              " views; at most 200 (each costs ~1.5 s of motion): use fewer per axis");
    }
    for (const double x : xs) {
      for (const double y : ys) {
        for (const double z : zs) v.targets.emplace_back(x, y, z);
      }
    }
    v.grid_counts = {static_cast<int>(xs.size()), static_cast<int>(ys.size()), static_cast<int>(zs.size())};
  } else {
    throw r.error("scan_views.targets", "must be a list of [x, y, z] (world, m) or a grid {x: .., y: [from, to, count], z: ..}");
  }
  return v;
}

Eigen::Isometry3d poseFromXyzRpy(const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy_deg) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = xyz;
  // URDF convention, as the simulator's scenes: Rz(yaw) Ry(pitch) Rx(roll).
  pose.linear() = (Eigen::AngleAxisd(rpy_deg.z() * kDegree, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(rpy_deg.y() * kDegree, Eigen::Vector3d::UnitY()) *
                   Eigen::AngleAxisd(rpy_deg.x() * kDegree, Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  return pose;
}

YAML::Node loadYaml(const std::string& text, const std::string& source) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw core::InputError(source + ": not valid YAML (line " + std::to_string(e.mark.line + 1) + "): " + e.msg);
  }
}

std::string readFile(const std::filesystem::path& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw core::InputError(what + " '" + path.string() + "' cannot be read (missing or not a file)");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

const char* toString(ArmRole role) { return role == ArmRole::kGrasp ? "grasp" : "search"; }

ArmConfig parseArmConfig(const std::string& yaml_text, const std::string& source) {
  const Reader r(source);
  const YAML::Node root = loadYaml(yaml_text, source);
  if (!root.IsMap()) throw core::InputError(source + ": must be a YAML mapping of fields (role, base_xyz, ...)");
  r.checkKeys(root, "", {"role", "driver", "urdf", "camera_intrinsics", "base_xyz", "base_rpy_deg", "initial_q_deg",
                         "detector", "scan_viewpoints_deg", "scan_views", "bin_q_deg", "bin_drop_xyz",
                         "place_fold_q_deg", "place_fold_lean_deg", "place_way_back", "place_turn", "home_q_deg", "motion", "grasp", "connect", "wood_map", "heartbeat_hz",
                         "status_hz"});
  ArmConfig c;
  c.source = source;
  const std::string role = r.text(root, "role", "role", "", true);
  if (role == "grasp") {
    c.role = ArmRole::kGrasp;
  } else if (role == "search") {
    c.role = ArmRole::kSearch;
  } else {
    throw r.error("role", "is '" + role + "'; it must be 'grasp' or 'search'");
  }
  c.driver = r.text(root, "driver", "driver", "sim");
  if (c.driver != "sim") {
    throw r.error("driver", "is '" + c.driver + "'; the only driver so far is 'sim' (the simulator over DDS)");
  }
  c.urdf = r.text(root, "urdf", "urdf", c.urdf.string());
  c.camera_intrinsics = r.text(root, "camera_intrinsics", "camera_intrinsics", c.camera_intrinsics.string());
  if (!root["base_xyz"]) throw r.error("base_xyz", "is missing; give the arm's Base frame position in the world, m");
  const Eigen::Vector3d xyz = r.vector<3>(root["base_xyz"], "base_xyz");
  const Eigen::Vector3d rpy =
      root["base_rpy_deg"] ? r.vector<3>(root["base_rpy_deg"], "base_rpy_deg") : Eigen::Vector3d::Zero();
  c.world_T_base = poseFromXyzRpy(xyz, rpy);
  if (root["initial_q_deg"]) c.initial_q = r.jointsDeg(root["initial_q_deg"], "initial_q_deg");

  if (const YAML::Node d = r.map(root, "detector", "detector")) {
    r.checkKeys(d, "detector.",
                {"model", "weights", "confidence", "nms", "threads", "max_range_m", "min_observation_score",
                 "scan_min_views", "confirm_distance_m", "confirm_diameter_m", "input_size",
                 "publish_occluded_pinhole"});
    c.detector.model = r.text(d, "model", "detector.model", "models/yolo/apple.cfg");
    c.detector.weights = r.text(d, "weights", "detector.weights", "");
    c.detector.confidence = r.number(d, "confidence", "detector.confidence", 0.25, 0.0, 1.0, true);
    c.detector.nms = r.number(d, "nms", "detector.nms", 0.45, 0.0, 1.0, true);
    c.detector.threads = static_cast<int>(r.number(d, "threads", "detector.threads", 1, 0, 64));
    c.detector.input_size = static_cast<int>(r.number(d, "input_size", "detector.input_size", 0, 0, 1280));
    if (c.detector.input_size % 32 != 0 || (c.detector.input_size > 0 && c.detector.input_size < 96)) {
      throw r.error("detector.input_size", "= " + std::to_string(c.detector.input_size) +
                                               " must be 0 (the cfg's size) or a multiple of 32 from 96 to 1280 "
                                               "(the YOLO strides)");
    }
    c.detector.max_range_m = r.number(d, "max_range_m", "detector.max_range_m", 0.0, 0.0, 20.0);
    c.detector.min_observation_score =
        r.number(d, "min_observation_score", "detector.min_observation_score", 0.0, 0.0, 1.0);
    c.detector.scan_min_views =
        static_cast<int>(r.number(d, "scan_min_views", "detector.scan_min_views", 1, 1, 20));
    c.detector.confirm_distance_m =
        r.number(d, "confirm_distance_m", "detector.confirm_distance_m", 0.04, 0.0, 0.5, true);
    c.detector.confirm_diameter_m =
        r.number(d, "confirm_diameter_m", "detector.confirm_diameter_m", 0.015, 0.0, 0.2, true);
    if (const YAML::Node e = d["publish_occluded_pinhole"]) {
      try {
        c.detector.publish_occluded_pinhole = e.as<bool>();
      } catch (const YAML::Exception&) {
        throw r.error("detector.publish_occluded_pinhole",
                      "must be true or false (got '" + (e.IsScalar() ? e.Scalar() : std::string("a non-scalar")) + "')");
      }
    }
  } else {
    c.detector.model = "models/yolo/apple.cfg";
  }

  const YAML::Node views = root["scan_viewpoints_deg"];
  if (root["scan_views"]) c.scan_views = parseScanViews(r, root["scan_views"]);
  if (!views && !c.scan_views) {
    throw r.error("scan_viewpoints_deg", "is missing (and so is scan_views); give at least one joint vector in degrees, "
                                         "or places to look at in scan_views");
  }
  if (views) {
    if (!views.IsSequence() || views.size() == 0) {
      throw r.error("scan_viewpoints_deg", "must be a non-empty list of 6-joint vectors in degrees");
    }
    for (std::size_t i = 0; i < views.size(); ++i) {
      c.scan_viewpoints.push_back(r.jointsDeg(views[i], "scan_viewpoints_deg[" + std::to_string(i) + "]"));
    }
  }
  if (!root["bin_q_deg"]) {
    if (c.role == ArmRole::kGrasp) throw r.error("bin_q_deg", "is missing; the Grasp arm needs its bin pose (degrees)");
    c.bin_q = c.scan_viewpoints.empty() ? c.initial_q : c.scan_viewpoints.front();
  } else {
    c.bin_q = r.jointsDeg(root["bin_q_deg"], "bin_q_deg");
  }
  if (root["bin_drop_xyz"]) c.bin_drop_xyz = r.vector<3>(root["bin_drop_xyz"], "bin_drop_xyz");
  if (root["place_fold_q_deg"]) c.place_fold_q = r.jointsDeg(root["place_fold_q_deg"], "place_fold_q_deg");
  if (const YAML::Node leans = root["place_fold_lean_deg"]) {
    if (!leans.IsSequence()) throw r.error("place_fold_lean_deg", "must be a list of angles in degrees, e.g. [15, 30, -15] ([] for none)");
    c.place_fold_leans.clear();
    for (std::size_t i = 0; i < leans.size(); ++i) {
      double lean = 0.0;
      try {
        lean = leans[i].as<double>();
      } catch (const YAML::Exception&) {
        throw r.error("place_fold_lean_deg", "entry " + std::to_string(i) + " must be a number (degrees)");
      }
      if (!std::isfinite(lean) || std::abs(lean) > 90.0 || lean == 0.0) {
        throw r.error("place_fold_lean_deg", "entry " + std::to_string(i) + " is " + std::to_string(lean) +
                                                 " deg; each lean must be non-zero and within [-90, 90] deg (the fold as "
                                                 "configured is always tried first)");
      }
      c.place_fold_leans.push_back(lean * kDegree);
    }
  }
  if (const std::string way = r.text(root, "place_way_back", "place_way_back", "at_once", false); way == "with_next_move") {
    c.place_way_back = ArmConfig::PlaceWayBack::kWithNextMove;
  } else if (way == "from_the_bin") {
    c.place_way_back = ArmConfig::PlaceWayBack::kFromTheBin;
  } else if (way != "at_once") {
    throw r.error("place_way_back", "must be at_once, with_next_move or from_the_bin (got '" + way + "')");
  }
  if (const std::string turn = r.text(root, "place_turn", "place_turn", "folded", false); turn == "from_the_node") {
    c.place_turn_from_node = true;
  } else if (turn != "folded") {
    throw r.error("place_turn", "must be folded or from_the_node (got '" + turn + "')");
  }
  if (root["home_q_deg"]) c.home_q = r.jointsDeg(root["home_q_deg"], "home_q_deg");

  if (const YAML::Node m = r.map(root, "motion", "motion")) {
    r.checkKeys(m, "motion.", {"velocity_scale", "acceleration_rad_s2", "rest_velocity_rad_s", "arrival_tolerance_rad",
                               "settle_timeout_s", "frame_timeout_s", "planner_iterations", "link_padding_m",
                               "recovery_relax_deg", "recovery_retreat_m"});
    MotionSettings& s = c.motion;
    s.velocity_scale = r.number(m, "velocity_scale", "motion.velocity_scale", s.velocity_scale, 0.0, 1.0, true);
    s.acceleration_rad_s2 =
        r.number(m, "acceleration_rad_s2", "motion.acceleration_rad_s2", s.acceleration_rad_s2, 0.0, 10.0, true);
    s.rest_velocity_rad_s =
        r.number(m, "rest_velocity_rad_s", "motion.rest_velocity_rad_s", s.rest_velocity_rad_s, 0.0, 1.0, true);
    s.arrival_tolerance_rad =
        r.number(m, "arrival_tolerance_rad", "motion.arrival_tolerance_rad", s.arrival_tolerance_rad, 0.0, 0.5, true);
    s.settle_timeout_s = r.number(m, "settle_timeout_s", "motion.settle_timeout_s", s.settle_timeout_s, 0.0, 120.0, true);
    s.frame_timeout_s = r.number(m, "frame_timeout_s", "motion.frame_timeout_s", s.frame_timeout_s, 0.0, 120.0, true);
    s.planner_iterations = static_cast<std::uint32_t>(
        r.number(m, "planner_iterations", "motion.planner_iterations", s.planner_iterations, 1, 1e6));
    s.link_padding_m = r.number(m, "link_padding_m", "motion.link_padding_m", s.link_padding_m, 0.001, 0.05);
    s.recovery_relax_deg =
        r.number(m, "recovery_relax_deg", "motion.recovery_relax_deg", s.recovery_relax_deg, 0.0, 20.0);
    s.recovery_retreat_m =
        r.number(m, "recovery_retreat_m", "motion.recovery_retreat_m", s.recovery_retreat_m, 0.0, 0.3);
  }
  if (const YAML::Node g = r.map(root, "grasp", "grasp")) {
    r.checkKeys(g, "grasp.", {"target_gate_m", "standoff_m", "contact_offset_m", "pull_back_m", "retreat_m",
                              "servo_iterations", "servo_converged_m", "grip_timeout_s", "seal_search_m",
                              "feel_speed_m_s", "min_apple_diameter_m", "neighbour_core_share",
                              "pre_grasp_neighbour_share", "known_apple_share", "known_apple_clearance_m"});
    GraspSettings& s = c.grasp;
    s.target_gate_m = r.number(g, "target_gate_m", "grasp.target_gate_m", s.target_gate_m, 0.0, 0.5, true);
    s.standoff_m = r.number(g, "standoff_m", "grasp.standoff_m", s.standoff_m, 0.03, 0.5);
    s.contact_offset_m = r.number(g, "contact_offset_m", "grasp.contact_offset_m", s.contact_offset_m, -0.01, 0.012);
    s.pull_back_m = r.number(g, "pull_back_m", "grasp.pull_back_m", s.pull_back_m, 0.0, 0.5, true);
    s.retreat_m = r.number(g, "retreat_m", "grasp.retreat_m", s.retreat_m, 0.0, 0.5, true);
    s.servo_iterations = static_cast<int>(r.number(g, "servo_iterations", "grasp.servo_iterations", s.servo_iterations, 0, 20));
    s.servo_converged_m =
        r.number(g, "servo_converged_m", "grasp.servo_converged_m", s.servo_converged_m, 0.0, 0.1, true);
    s.grip_timeout_s = r.number(g, "grip_timeout_s", "grasp.grip_timeout_s", s.grip_timeout_s, 0.0, 30.0, true);
    s.seal_search_m = r.number(g, "seal_search_m", "grasp.seal_search_m", s.seal_search_m, 0.0, 0.05);
    s.feel_speed_m_s = r.number(g, "feel_speed_m_s", "grasp.feel_speed_m_s", s.feel_speed_m_s, 0.005, 0.25);
    s.min_apple_diameter_m =
        r.number(g, "min_apple_diameter_m", "grasp.min_apple_diameter_m", s.min_apple_diameter_m, 0.0, 0.1);
    s.neighbour_core_share =
        r.number(g, "neighbour_core_share", "grasp.neighbour_core_share", s.neighbour_core_share, 0.0, 1.0);
    s.pre_grasp_neighbour_share = r.number(g, "pre_grasp_neighbour_share", "grasp.pre_grasp_neighbour_share",
                                           s.pre_grasp_neighbour_share, 0.0, 1.5);
    s.known_apple_share = r.number(g, "known_apple_share", "grasp.known_apple_share", s.known_apple_share, 0.0, 1.5);
    s.known_apple_clearance_m = r.number(g, "known_apple_clearance_m", "grasp.known_apple_clearance_m",
                                         s.known_apple_clearance_m, 0.0, 1.0);
  }
  if (const YAML::Node k = r.map(root, "connect", "connect")) {
    r.checkKeys(k, "connect.", {"max_candidates", "start_search_m", "foliage_give_m", "sky_depth_m",
                                  "goal_skin_margin_m", "remeasure_gate_m"});
    c.connect.max_candidates =
        static_cast<int>(r.number(k, "max_candidates", "connect.max_candidates", c.connect.max_candidates, 1, 100));
    c.connect.start_search_m =
        r.number(k, "start_search_m", "connect.start_search_m", c.connect.start_search_m, 0.0, 1.0);
    c.connect.foliage_give_m =
        r.number(k, "foliage_give_m", "connect.foliage_give_m", c.connect.foliage_give_m, 0.0, 0.5);
    c.connect.sky_depth_m = r.number(k, "sky_depth_m", "connect.sky_depth_m", c.connect.sky_depth_m, 0.0, 65.0);
    c.connect.goal_skin_margin_m = r.number(k, "goal_skin_margin_m", "connect.goal_skin_margin_m",
                                            c.connect.goal_skin_margin_m, 0.0, 0.2);
    c.connect.remeasure_gate_m =
        r.number(k, "remeasure_gate_m", "connect.remeasure_gate_m", c.connect.remeasure_gate_m, 0.0, 0.2);
  }
  c.wood_map.enabled = c.role == ArmRole::kGrasp;
  if (const YAML::Node w = r.map(root, "wood_map", "wood_map")) {
    r.checkKeys(w, "wood_map.", {"enabled", "voxel_m", "max_range_m", "target_clearance_m", "twig_max_width_m", "twig_clearance_m"});
    if (const YAML::Node e = w["enabled"]) {
      try {
        c.wood_map.enabled = e.as<bool>();
      } catch (const YAML::Exception&) {
        throw r.error("wood_map.enabled", "must be true or false (got '" + (e.IsScalar() ? e.Scalar() : std::string("a non-scalar")) + "')");
      }
    }
    c.wood_map.voxel_m = r.number(w, "voxel_m", "wood_map.voxel_m", c.wood_map.voxel_m, 0.01, 0.05);
    c.wood_map.max_range_m =
        r.number(w, "max_range_m", "wood_map.max_range_m", c.wood_map.max_range_m, 0.2, 3.0, true);
    c.wood_map.target_clearance_m =
        r.number(w, "target_clearance_m", "wood_map.target_clearance_m", c.wood_map.target_clearance_m, 0.0, 0.2);
    c.wood_map.twig_max_width_m =
        r.number(w, "twig_max_width_m", "wood_map.twig_max_width_m", c.wood_map.twig_max_width_m, 0.0, 0.05);
    c.wood_map.twig_clearance_m =
        r.number(w, "twig_clearance_m", "wood_map.twig_clearance_m", c.wood_map.twig_clearance_m, 0.0, 0.5);
  }
  c.heartbeat_hz = r.number(root, "heartbeat_hz", "heartbeat_hz", c.heartbeat_hz, 0.5, 100.0);
  c.status_hz = r.number(root, "status_hz", "status_hz", c.status_hz, 2.0, 100.0);
  return c;
}

ArmConfig loadArmConfig(const std::filesystem::path& path) {
  return parseArmConfig(readFile(path, "arm config"), path.string());
}

void applyScene(ArmConfig& config, const std::filesystem::path& scene_file) {
  const std::string source = scene_file.string();
  const YAML::Node root = loadYaml(readFile(scene_file, "scene file"), source);
  const std::string role = toString(config.role);
  const YAML::Node arm = root.IsMap() && root["arms"] && root["arms"].IsMap() ? root["arms"][role] : YAML::Node();
  if (!arm || !arm.IsMap()) {
    throw core::InputError(source + ": field 'arms." + role + "' is missing; the scene must place the " + role +
                           " arm (base_xyz, initial_q_deg)");
  }
  const Reader r(source);
  if (!arm["base_xyz"]) throw r.error("arms." + role + ".base_xyz", "is missing");
  const Eigen::Vector3d xyz = r.vector<3>(arm["base_xyz"], "arms." + role + ".base_xyz");
  const Eigen::Vector3d rpy =
      arm["base_rpy_deg"] ? r.vector<3>(arm["base_rpy_deg"], "arms." + role + ".base_rpy_deg") : Eigen::Vector3d::Zero();
  config.world_T_base = poseFromXyzRpy(xyz, rpy);
  if (arm["initial_q_deg"]) config.initial_q = r.jointsDeg(arm["initial_q_deg"], "arms." + role + ".initial_q_deg");
  const std::string other = config.role == ArmRole::kGrasp ? toString(ArmRole::kSearch) : toString(ArmRole::kGrasp);
  const YAML::Node o = root["arms"][other];
  if (o && o.IsMap() && o["base_xyz"]) {
    const Eigen::Vector3d oxyz = r.vector<3>(o["base_xyz"], "arms." + other + ".base_xyz");
    const Eigen::Vector3d orpy =
        o["base_rpy_deg"] ? r.vector<3>(o["base_rpy_deg"], "arms." + other + ".base_rpy_deg") : Eigen::Vector3d::Zero();
    config.other_world_T_base = poseFromXyzRpy(oxyz, orpy);
  }
  // The bin stands beside the arm; a swing to it low enough must not be planned through it.
  // A scene without `bin:` gets the simulator's default bin, which the arm does not know.
  if (const YAML::Node bin = root["bin"]; bin && bin.IsMap() && bin["centre"] && bin["size_m"]) {
    ArmConfig::FixedBox box;
    box.name = "the harvest bin";
    box.centre = r.vector<3>(bin["centre"], "bin.centre");
    box.size = r.vector<3>(bin["size_m"], "bin.size_m");
    if (!(box.size.minCoeff() > 0.0)) throw r.error("bin.size_m", "must be positive extents in m");
    std::erase_if(config.fixed_boxes, [](const ArmConfig::FixedBox& b) { return b.name == "the harvest bin"; });
    config.fixed_boxes.push_back(box);
  }
}

}  // namespace coharvest::control
