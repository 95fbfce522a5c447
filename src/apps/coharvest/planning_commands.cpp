#include "planning_commands.hpp"

#include <chrono>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <numbers>
#include <sstream>

#include <Eigen/SVD>
#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "coharvest/core/errors.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/planning/apple_graph_io.hpp"
#include "coharvest/planning/in_image_rrt_connect.hpp"
#include "coharvest/planning/joint_space_planner.hpp"
#include "coharvest/reporting/depth_png.hpp"
#include "coharvest/reporting/graph_export.hpp"
#include "coharvest/reporting/graph_rendering.hpp"

#include "cli_values.hpp"

namespace coharvest::apps {
namespace {

struct GraphOptions {
  std::string in;
  std::string png;
  std::string dot;
  std::string title;
  bool json = false;
};

int runGraph(const GraphOptions& options) {
  // Reading only: the workspace matters for new observations, never for a stored graph.
  const planning::AppleGraph graph = planning::loadAppleGraph(options.in, [](const Eigen::Vector3d&) { return true; });
  std::ostream& notes = options.json ? std::cerr : std::cout;
  if (!options.dot.empty()) {
    std::ofstream out(options.dot);
    out << reporting::graphToDot(graph);
    if (!out) {
      throw core::InputError("--dot: cannot write '" + options.dot + "'; check that the directory exists");
    }
    notes << "wrote " << options.dot << "\n";
  }
  if (!options.png.empty()) {
    reporting::GraphRenderOptions render;
    render.title = options.title.empty() ? options.in : options.title;
    reporting::writeGraphPng(graph, options.png, render);
    notes << "wrote " << options.png << "\n";
  }
  if (options.json) {
    std::cout << reporting::graphToJson(graph).dump() << "\n";
    return 0;
  }
  int counts[3] = {0, 0, 0};
  for (const planning::GraphNode& node : graph.nodes()) {
    counts[static_cast<int>(node.colour)] += 1;
  }
  int connectivity = 0;
  for (const planning::GraphEdge& edge : graph.edges()) {
    connectivity += edge.type == planning::EdgeType::kConnectivity ? 1 : 0;
  }
  const planning::Subgraph subgraph = graph.graspArmSubgraph();
  std::cout << options.in << ": " << graph.nodeCount() << " nodes (" << counts[0] << " red, " << counts[1] << " blue, "
            << counts[2] << " green), " << graph.edgeCount() << " edges (" << connectivity << " connectivity, "
            << graph.edgeCount() - connectivity << " visibility)\n"
            << "  Grasp arm at node "
            << (graph.graspArmNode() == planning::kNoNode ? std::string("-") : std::to_string(graph.graspArmNode()))
            << "; its subgraph: " << subgraph.green.size() << " green, " << subgraph.red.size()
            << " red; lone blue nodes: " << graph.loneNodes().size() << "\n";
  return 0;
}

constexpr int kExitNotFound = 2;

struct PlanOptions {
  std::string depth;
  std::string intrinsics;
  std::string start;
  std::string goal;
  double clearance_m = planning::InImagePlannerConfig{}.clearance_m;
  std::uint32_t seed = 1;
  bool json = false;
};

core::CameraIntrinsics loadIntrinsics(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    throw core::InputError("--intrinsics: cannot open '" + path +
                           "'; give a JSON file {\"width\": W, \"height\": H, \"fx\", \"fy\", \"cx\", \"cy\"}");
  }
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& error) {
    throw core::InputError(path + ": not valid JSON: " + error.what());
  }
  core::CameraIntrinsics k;
  const auto field = [&](const char* key) -> const nlohmann::json& {
    if (!json.is_object() || !json.contains(key) || !json.at(key).is_number()) {
      throw core::InputError(path + ": field '" + key +
                             "' is missing or not a number (needed: width, height, fx, fy, cx, cy)");
    }
    return json.at(key);
  };
  k.width = field("width").get<int>();
  k.height = field("height").get<int>();
  k.fx = field("fx").get<double>();
  k.fy = field("fy").get<double>();
  k.cx = field("cx").get<double>();
  k.cy = field("cy").get<double>();
  k.validate(path);
  return k;
}

int runPlanInImage(const PlanOptions& options) {
  const Eigen::Vector3d start = parseNumbers(options.start, 3, "--start", "x y z in the camera frame, metres");
  const Eigen::Vector3d goal = parseNumbers(options.goal, 3, "--goal", "x y z in the camera frame, metres");
  if (!(options.clearance_m >= 0.0) || !std::isfinite(options.clearance_m)) {
    throw UsageError("--clearance: " + std::to_string(options.clearance_m) + " is not a distance >= 0 in metres");
  }
  const core::CameraIntrinsics intrinsics = loadIntrinsics(options.intrinsics);
  planning::DepthImage depth = reporting::readDepthPng(options.depth);
  if (depth.width != intrinsics.width || depth.height != intrinsics.height) {
    throw core::InputError("--depth '" + options.depth + "' is " + std::to_string(depth.width) + "x" +
                           std::to_string(depth.height) + " but --intrinsics '" + options.intrinsics + "' is for " +
                           std::to_string(intrinsics.width) + "x" + std::to_string(intrinsics.height));
  }
  planning::InImagePlannerConfig config;
  config.clearance_m = options.clearance_m;
  const auto begin = std::chrono::steady_clock::now();
  const planning::InImageRrtConnect planner(intrinsics, std::move(depth), config);
  const planning::InImagePlanResult result = planner.plan(start, goal, options.seed);
  const double time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count();

  if (options.json) {
    nlohmann::ordered_json out;
    out["found"] = result.found;
    nlohmann::ordered_json waypoints = nlohmann::ordered_json::array();
    for (const Eigen::Vector3d& p : result.waypoints_camera) {
      waypoints.push_back({p.x(), p.y(), p.z()});
    }
    out["waypoints_camera"] = waypoints;
    out["time_ms"] = time_ms;
    out["reason"] = result.reason;
    std::cout << out.dump() << "\n";
  } else if (result.found) {
    std::cout << "path found in " << std::fixed << std::setprecision(2) << time_ms << " ms, "
              << result.waypoints_camera.size() << " waypoints (camera frame, m):\n"
              << std::setprecision(4);
    for (const Eigen::Vector3d& p : result.waypoints_camera) {
      std::cout << "  " << p.x() << " " << p.y() << " " << p.z() << "\n";
    }
  } else {
    std::cout << "no path (" << std::fixed << std::setprecision(2) << time_ms << " ms): " << result.reason << "\n";
  }
  return result.found ? 0 : kExitNotFound;
}

// ---- plan-joints ----------------------------------------------------------------------

struct PlanJointsOptions {
  std::string urdf;
  std::string frame = "tcp";
  std::string start;
  std::string goal_joints;
  std::string goal_position;
  std::string goal_rotation;
  std::string base = "0 0 0 0";
  std::string obstacles;
  std::string other_joints;
  std::string other_base;
  bool no_ground = false;
  double velocity_scale = 1.0;
  std::uint32_t max_iterations = planning::JointSpacePlannerConfig{}.max_iterations;
  std::uint32_t seed = 1;
  bool json = false;
};

/// "x y z yaw_deg": where an arm's controller Base frame is in the world.
Eigen::Isometry3d parseBase(const std::string& text, std::string_view option) {
  const Eigen::VectorXd v = parseNumbers(text, 4, option, "x y z in metres and the yaw about world z in degrees");
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = v.head<3>();
  pose.linear() = Eigen::AngleAxisd(v[3] * std::numbers::pi / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return pose;
}

Eigen::Matrix3d parseGoalRotation(const std::string& text) {
  const Eigen::VectorXd v = parseNumbers(text, 9, "--goal-rotation", "a row-major 3x3 rotation matrix r00 r01 ... r22");
  Eigen::Matrix3d r;
  r << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
  const double orthogonality = (r.transpose() * r - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > 1e-4 || r.determinant() < 0.0) {
    std::ostringstream out;
    out << "--goal-rotation is not a rotation matrix (|R^T R - I| = " << orthogonality << ", det = " << r.determinant()
        << "); give 9 row-major values of an orthonormal matrix with determinant +1, to at least 6 decimals";
    throw UsageError(out.str());
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return svd.matrixU() * svd.matrixV().transpose();
}

/// Reads the obstacles file (YAML, or JSON, which YAML reads too), world frame:
///   boxes:   [{centre: [x, y, z], size: [sx, sy, sz], rpy_deg: [r, p, y]}]   (rpy optional)
///   spheres: [{centre: [x, y, z], radius: r}]
///   points:  [[x, y, z], ...]          (measured surface points, fused at octree_resolution_m)
///   octree_resolution_m: 0.02
///   ground_height_m: 0.0
planning::WorldObstacles loadObstacles(const std::string& path, bool ground) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw core::InputError("--obstacles: cannot open '" + path +
                           "'; give a YAML or JSON file with boxes, spheres, points");
  } catch (const YAML::Exception& error) {
    throw core::InputError(path + ": not valid YAML/JSON: " + error.what());
  }
  planning::WorldObstacles obstacles;
  obstacles.ground_plane = ground;
  if (root.IsNull()) return obstacles;
  if (!root.IsMap()) {
    throw core::InputError(path +
                           ": the top level must be a map with keys boxes, spheres, points, "
                           "octree_resolution_m, ground_height_m");
  }
  const auto fail = [&](const std::string& field, const std::string& fix) {
    throw core::InputError(path + ": " + field + " " + fix);
  };
  const auto number = [&](const YAML::Node& node, const std::string& field) {
    try {
      const double value = node.as<double>();
      if (!std::isfinite(value)) fail(field, "must be a finite number");
      return value;
    } catch (const YAML::Exception&) {
      fail(field, "must be a number");
    }
    return 0.0;
  };
  const auto vector3 = [&](const YAML::Node& node, const std::string& field) {
    if (!node || !node.IsSequence() || node.size() != 3) fail(field, "must be a list of 3 numbers [x, y, z]");
    return Eigen::Vector3d(number(node[0], field + "[0]"), number(node[1], field + "[1]"),
                           number(node[2], field + "[2]"));
  };
  const auto onlyKeys = [&](const YAML::Node& node, const std::string& field, std::initializer_list<std::string> keys) {
    if (!node.IsMap()) fail(field.empty() ? std::string("the top level") : field, "must be a map");
    for (const auto& entry : node) {
      const std::string key = entry.first.as<std::string>();
      if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
        std::string known;
        for (const std::string& k : keys) known += (known.empty() ? "" : ", ") + k;
        fail(field.empty() ? key : field + "." + key, "is not a known key (known: " + known + ")");
      }
    }
  };
  onlyKeys(root, "", {"boxes", "spheres", "points", "octree_resolution_m", "ground_height_m"});
  if (const YAML::Node boxes = root["boxes"]) {
    if (!boxes.IsSequence()) fail("boxes", "must be a list of {centre, size, rpy_deg}");
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      const std::string field = "boxes[" + std::to_string(i) + "]";
      onlyKeys(boxes[i], field, {"centre", "size", "rpy_deg"});
      planning::ObstacleBox box;
      box.world_T_box.translation() = vector3(boxes[i]["centre"], field + ".centre");
      box.size = vector3(boxes[i]["size"], field + ".size");
      if (!(box.size.minCoeff() > 0.0)) fail(field + ".size", "must be positive full extents in metres");
      if (const YAML::Node rpy = boxes[i]["rpy_deg"]) {
        const Eigen::Vector3d a = vector3(rpy, field + ".rpy_deg") * (std::numbers::pi / 180.0);
        box.world_T_box.linear() =
            (Eigen::AngleAxisd(a.z(), Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(a.y(), Eigen::Vector3d::UnitY()) *
             Eigen::AngleAxisd(a.x(), Eigen::Vector3d::UnitX()))
                .toRotationMatrix();
      }
      obstacles.boxes.push_back(box);
    }
  }
  if (const YAML::Node spheres = root["spheres"]) {
    if (!spheres.IsSequence()) fail("spheres", "must be a list of {centre, radius}");
    for (std::size_t i = 0; i < spheres.size(); ++i) {
      const std::string field = "spheres[" + std::to_string(i) + "]";
      onlyKeys(spheres[i], field, {"centre", "radius"});
      planning::ObstacleSphere sphere;
      sphere.centre = vector3(spheres[i]["centre"], field + ".centre");
      if (!spheres[i]["radius"]) fail(field + ".radius", "is missing (m)");
      sphere.radius = number(spheres[i]["radius"], field + ".radius");
      if (!(sphere.radius > 0.0)) fail(field + ".radius", "must be positive (m)");
      obstacles.spheres.push_back(sphere);
    }
  }
  if (const YAML::Node points = root["points"]) {
    if (!points.IsSequence()) fail("points", "must be a list of [x, y, z]");
    for (std::size_t i = 0; i < points.size(); ++i) {
      obstacles.occupied_points.push_back(vector3(points[i], "points[" + std::to_string(i) + "]"));
    }
  }
  if (const YAML::Node resolution = root["octree_resolution_m"]) {
    obstacles.octree_resolution_m = number(resolution, "octree_resolution_m");
    if (!(obstacles.octree_resolution_m >= 0.001 && obstacles.octree_resolution_m <= 1.0)) {
      fail("octree_resolution_m", "must be in [0.001, 1] m");
    }
  }
  if (const YAML::Node height = root["ground_height_m"]) {
    obstacles.ground_height_m = number(height, "ground_height_m");
  }
  return obstacles;
}

nlohmann::ordered_json jointsJson(const Eigen::VectorXd& q) {
  nlohmann::ordered_json array = nlohmann::ordered_json::array();
  for (Eigen::Index i = 0; i < q.size(); ++i) array.push_back(q[i]);
  return array;
}

int runPlanJoints(const PlanJointsOptions& options) {
  const bool to_joints = !options.goal_joints.empty();
  const bool to_pose = !options.goal_position.empty() || !options.goal_rotation.empty();
  if (to_joints == to_pose) {
    throw UsageError("give either --goal-joints, or --goal-position with --goal-rotation (not both, not neither)");
  }
  if (to_pose && (options.goal_position.empty() || options.goal_rotation.empty())) {
    throw UsageError("--goal-position and --goal-rotation go together: give both for a pose goal");
  }
  if (options.other_joints.empty() != options.other_base.empty()) {
    throw UsageError("--other-arm-joints and --other-arm-base go together: give both to plan around the other arm");
  }
  if (!(options.velocity_scale > 0.0 && options.velocity_scale <= 1.0)) {
    throw UsageError("--velocity-scale: " + std::to_string(options.velocity_scale) + " must be in (0, 1]");
  }
  if (options.max_iterations == 0) throw UsageError("--max-iterations must be at least 1");
  const core::RobotModel model = core::RobotModel::fromUrdfFile(
      options.urdf.empty() ? core::findDataFile("models/ur5/ur5.urdf") : std::filesystem::path(options.urdf));
  const core::JointVector6 start = parseNumbers(options.start, 6, "--start", "joint angles in radians");
  const Eigen::Isometry3d root_T_base = model.pose(Eigen::VectorXd::Zero(model.dof()), "base");
  const Eigen::Isometry3d world_T_root = parseBase(options.base, "--base") * root_T_base.inverse();

  planning::WorldObstacles obstacles;
  obstacles.ground_plane = !options.no_ground;
  if (!options.obstacles.empty()) obstacles = loadObstacles(options.obstacles, !options.no_ground);
  planning::ArmCollisionChecker checker(model, world_T_root, obstacles);
  if (!options.other_joints.empty()) {
    const Eigen::VectorXd other =
        parseNumbers(options.other_joints, 6, "--other-arm-joints", "joint angles in radians");
    checker.setOtherArm(model, parseBase(options.other_base, "--other-arm-base") * root_T_base.inverse(), {other});
  }
  planning::JointSpacePlannerConfig config;
  config.tip_frame = options.frame;
  config.velocity_scale = options.velocity_scale;
  config.max_iterations = options.max_iterations;
  const planning::JointSpacePlanner planner(model, config);

  const auto begin = std::chrono::steady_clock::now();
  planning::MoveResult result;
  if (to_joints) {
    const core::JointVector6 goal = parseNumbers(options.goal_joints, 6, "--goal-joints", "joint angles in radians");
    result = planner.planToJoints(checker, start, goal, options.seed);
  } else {
    Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
    target.translation() = parseNumbers(options.goal_position, 3, "--goal-position", "x y z in the world, metres");
    target.linear() = parseGoalRotation(options.goal_rotation);
    result = planner.planToPose(checker, start, target, options.seed);
  }
  const double time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count();

  // Arrival time at each waypoint; timeParameterize drops zero-length moves, so walk both.
  std::vector<double> times(result.path.size(), 0.0);
  std::size_t segment = 0;
  for (std::size_t i = 1; i < result.path.size(); ++i) {
    times[i] = times[i - 1];
    if ((result.path[i] - result.path[i - 1]).cwiseAbs().maxCoeff() > 0.0 &&
        segment < result.trajectory.segments.size()) {
      const planning::TrajectorySegment& s = result.trajectory.segments[segment++];
      times[i] = s.start_time_s + s.duration_s;
    }
  }
  const std::string method = result.direct ? "direct" : "RRT-Connect";
  if (options.json) {
    nlohmann::ordered_json out;
    out["planned"] = result.planned();
    out["status"] = std::string(planning::toString(result.status));
    out["reason"] = result.reason;
    out["method"] = result.planned() ? method : std::string();
    out["duration_s"] = result.trajectory.duration();
    nlohmann::ordered_json waypoints = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < result.path.size(); ++i) {
      nlohmann::ordered_json w;
      w["time_s"] = times[i];
      w["q"] = jointsJson(result.path[i]);
      waypoints.push_back(w);
    }
    out["waypoints"] = waypoints;
    out["iterations"] = result.iterations;
    out["time_ms"] = time_ms;
    std::cout << out.dump() << "\n";
  } else if (result.planned()) {
    std::cout << "planned (" << method
              << (result.direct ? "" : ", " + std::to_string(result.iterations) + " iterations") << ") in "
              << std::fixed << std::setprecision(2) << time_ms << " ms: " << result.path.size() << " waypoints, "
              << std::setprecision(3) << result.trajectory.duration() << " s at rest-to-rest trapezoids\n"
              << "  t [s]    q [rad]\n";
    for (std::size_t i = 0; i < result.path.size(); ++i) {
      std::cout << "  " << std::setw(7) << std::setprecision(3) << times[i] << " " << std::setprecision(4);
      for (int j = 0; j < 6; ++j) std::cout << " " << std::setw(8) << result.path[i][j];
      std::cout << "\n";
    }
  } else {
    std::cout << "refused (" << planning::toString(result.status) << "): " << result.reason << "\n";
  }
  return result.planned() ? 0 : kExitNotFound;
}

}  // namespace

void addPlanningCommands(CLI::App& app, CommandAction& action) {
  auto graph_options = std::make_shared<GraphOptions>();
  CLI::App* graph = app.add_subcommand("graph",
                                       "inspect an apple graph file (the coordinator's journal format) and "
                                       "export it as JSON, Graphviz DOT or a PNG in the paper's colours");
  graph->add_option("--in", graph_options->in, "apple graph file (coharvest-apple-graph format)")->required();
  graph->add_option("--png", graph_options->png, "write top and side views as PNG here");
  graph->add_option("--dot", graph_options->dot, "write Graphviz DOT here (lay out with: neato -n -Tsvg)");
  graph->add_option("--title", graph_options->title, "title of the PNG (default: the input path)");
  graph->add_flag("--json", graph_options->json, "print the graph as JSON instead of a summary");
  graph->footer(
      "Red: apple the Grasp arm registered; blue: seen only by the Search arm; green: waypoint. "
      "Green edges: free moves; red edges: visibility.");
  graph->callback([&action, graph_options] { action = [graph_options] { return runGraph(*graph_options); }; });

  auto plan_options = std::make_shared<PlanOptions>();
  CLI::App* plan = app.add_subcommand(
      "plan-in-image", "In-Image RRT-Connect (Sarabu, Ahlin & Hu 2019): a free path on one depth image, no map");
  plan->add_option("--depth", plan_options->depth, "depth image: 16-bit PNG in mm, 0 = no depth")->required();
  plan->add_option("--intrinsics", plan_options->intrinsics,
                   "camera JSON {\"width\", \"height\", \"fx\", \"fy\", \"cx\", \"cy\"}")
      ->required();
  plan->add_option("--start", plan_options->start, "start \"x y z\" in the camera optical frame, m")->required();
  plan->add_option("--goal", plan_options->goal, "goal \"x y z\" in the camera optical frame, m")->required();
  plan->add_option("--clearance", plan_options->clearance_m, "free space in front of the measured surface, m")
      ->capture_default_str();
  plan->add_option("--seed", plan_options->seed, "random seed (same seed, same path)")->capture_default_str();
  plan->add_flag("--json", plan_options->json, "print {\"found\", \"waypoints_camera\", \"time_ms\", \"reason\"}");
  plan->footer("Pixels without depth are unknown and never free. Exit code 2: no path (the reason says why).");
  plan->callback([&action, plan_options] { action = [plan_options] { return runPlanInImage(*plan_options); }; });

  auto joints_options = std::make_shared<PlanJointsOptions>();
  CLI::App* joints = app.add_subcommand(
      "plan-joints", "a collision-checked, time-parameterized joint move of one UR arm (FCL; RRT-Connect if needed)");
  joints->add_option("--start", joints_options->start, "current joints \"q1 ... q6\", rad")->required();
  joints->add_option("--goal-joints", joints_options->goal_joints, "goal joints \"q1 ... q6\", rad");
  joints->add_option("--goal-position", joints_options->goal_position,
                     "goal \"x y z\" of --frame in the world, m (IK)");
  joints->add_option("--goal-rotation", joints_options->goal_rotation,
                     "goal rotation of --frame in the world, row-major \"r00 r01 ... r22\"");
  joints
      ->add_option("--base", joints_options->base,
                   "world pose of the arm's Base frame \"x y z yaw_deg\" (the world frame of the goal and obstacles)")
      ->capture_default_str();
  joints->add_option("--obstacles", joints_options->obstacles,
                     "YAML/JSON, world frame: boxes [{centre, size, rpy_deg}], spheres [{centre, radius}], "
                     "points [[x, y, z]], octree_resolution_m, ground_height_m");
  joints->add_option("--other-arm-joints", joints_options->other_joints, "the other arm's joints \"q1 ... q6\", rad");
  joints->add_option("--other-arm-base", joints_options->other_base, "the other arm's Base frame \"x y z yaw_deg\"");
  joints->add_flag("--no-ground", joints_options->no_ground, "no ground plane (default: the ground is world z <= 0)");
  joints->add_option("--frame", joints_options->frame, "frame the goal pose is for")->capture_default_str();
  joints->add_option("--urdf", joints_options->urdf, "URDF of the arm (default: the shipped models/ur5/ur5.urdf)");
  joints->add_option("--velocity-scale", joints_options->velocity_scale, "fraction (0, 1] of the URDF velocity limits")
      ->capture_default_str();
  joints->add_option("--max-iterations", joints_options->max_iterations, "RRT-Connect iterations before refusing")
      ->capture_default_str();
  joints->add_option("--seed", joints_options->seed, "random seed (same seed, same path)")->capture_default_str();
  joints->add_flag("--json", joints_options->json,
                   "print {\"planned\", \"status\", \"reason\", \"method\", \"duration_s\", \"waypoints\": "
                   "[{\"time_s\", \"q\"}], \"iterations\", \"time_ms\"}");
  joints->footer(
      "Every returned move is re-checked densely against limits, self-collision, the ground, the obstacles and the "
      "other arm. Exit code 2: refused (the reason names what touches what).");
  joints->callback([&action, joints_options] { action = [joints_options] { return runPlanJoints(*joints_options); }; });
}

}  // namespace coharvest::apps
