// Planning figures (issue 6): Dijkstra on the apple graph at 1k / 10k / 100k nodes (target
// <= 1 ms at 10k), and In-Image RRT-Connect on the shipped depth-image cases (target p50
// <= 20 ms on 640x480): p50/p95 solve time, success rate, and the per-image preparation;
// joint-space planning with FCL checks (direct and RRT-Connect), and joint-space RRT-Connect
// over the occupancy octree fused from the same depth images as the In-Image cases.
//   build/<dir>/bin/bench_planning [--benchmark_filter=Dijkstra]
// BM_CompareInImageVsJointSpace puts the two planners side by side on the same queries.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include "coharvest/core/resource_paths.hpp"
#include "coharvest/planning/apple_graph.hpp"
#include "coharvest/planning/in_image_rrt_connect.hpp"
#include "coharvest/planning/joint_space_planner.hpp"
#include "coharvest/planning/occupancy_map.hpp"
#include "coharvest/reporting/depth_png.hpp"

namespace {

using coharvest::planning::AppleGraph;
using coharvest::planning::EdgeType;
using coharvest::planning::GraphEdge;
using coharvest::planning::GraphNode;
using coharvest::planning::NodeId;

// Waypoints on a jittered 3-D lattice, each joined to its +x, +y and +z neighbours (about
// three connectivity edges per node, like the Grasp arm's scan paths crossing each other).
AppleGraph latticeGraph(int count) {
  const int side = static_cast<int>(std::ceil(std::cbrt(static_cast<double>(count))));
  std::mt19937 random(42);
  std::uniform_real_distribution<double> jitter(-0.004, 0.004);
  std::vector<GraphNode> nodes;
  nodes.reserve(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    GraphNode node;
    node.id = static_cast<NodeId>(i);
    node.location = Eigen::Vector3d(i % side, (i / side) % side, i / (side * side)) * 0.02 +
                    Eigen::Vector3d(jitter(random), jitter(random), jitter(random));
    nodes.push_back(node);
  }
  std::vector<GraphEdge> edges;
  for (int i = 0; i < count; ++i) {
    for (const int step : {1, side, side * side}) {
      const int j = i + step;
      const bool wraps = (step == 1 && (i % side) == side - 1) || (step == side && ((i / side) % side) == side - 1);
      if (j < count && !wraps) {
        GraphEdge edge;
        edge.type = EdgeType::kConnectivity;
        edge.from = static_cast<NodeId>(i);
        edge.to = static_cast<NodeId>(j);
        edges.push_back(edge);
      }
    }
  }
  return AppleGraph::fromParts([](const Eigen::Vector3d&) { return true; }, {}, std::move(nodes), edges, 0);
}

void BM_DijkstraAcrossTheGraph(benchmark::State& state) {
  const AppleGraph graph = latticeGraph(static_cast<int>(state.range(0)));
  // The far corner: Dijkstra settles (nearly) every node before it gets there.
  const NodeId target = static_cast<NodeId>(graph.nodeCount() - 1);
  std::size_t hops = 0;
  for (auto _ : state) {
    const auto path = graph.shortestPath(target);
    hops = path.nodes.size();
    benchmark::DoNotOptimize(path);
  }
  state.counters["nodes"] = static_cast<double>(graph.nodeCount());
  state.counters["edges"] = static_cast<double>(graph.edgeCount());
  state.counters["path_nodes"] = static_cast<double>(hops);
}
BENCHMARK(BM_DijkstraAcrossTheGraph)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMicrosecond);

// ---- In-Image RRT-Connect on the shipped 640x480 cases (test/data/planning/) ----------

struct Case {
  coharvest::core::CameraIntrinsics intrinsics;
  coharvest::planning::DepthImage depth;
  coharvest::planning::InImagePlannerConfig config;
  Eigen::Vector3d start;
  Eigen::Vector3d goal;
};

Case loadCase(const std::string& name) {
  const std::string dir = std::string(COHARVEST_SOURCE_DIR) + "/test/data/planning/";
  std::ifstream in(dir + name + ".json");
  const nlohmann::json spec = nlohmann::json::parse(in);
  std::ifstream k_in(dir + spec.at("intrinsics").get<std::string>());
  const nlohmann::json k = nlohmann::json::parse(k_in);
  Case c;
  c.intrinsics = {k.at("width").get<int>(), k.at("height").get<int>(), k.at("fx").get<double>(),
                  k.at("fy").get<double>(), k.at("cx").get<double>(),  k.at("cy").get<double>()};
  c.depth = coharvest::reporting::readDepthPng(dir + spec.at("depth").get<std::string>());
  c.config.clearance_m = spec.at("clearance_m").get<double>();
  c.config.gripper_radius_m = spec.at("gripper_radius_m").get<double>();
  const auto& s = spec.at("start");
  const auto& g = spec.at("goal");
  c.start = {s.at(0).get<double>(), s.at(1).get<double>(), s.at(2).get<double>()};
  c.goal = {g.at(0).get<double>(), g.at(1).get<double>(), g.at(2).get<double>()};
  return c;
}

double percentile(std::vector<double> values, double fraction) {
  std::sort(values.begin(), values.end());
  const auto index = static_cast<std::size_t>(std::ceil(fraction * static_cast<double>(values.size()))) - 1;
  return values[std::min(index, values.size() - 1)];
}

// Solve time with the image already prepared (one new seed per iteration), plus the
// preparation (min-depth table) measured once per run.
void BM_InImageRrtConnect(benchmark::State& state, const std::string& name) {
  const Case c = loadCase(name);
  const auto prepare_begin = std::chrono::steady_clock::now();
  const coharvest::planning::InImageRrtConnect planner(c.intrinsics, c.depth, c.config);
  const double prepare_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - prepare_begin).count();
  std::vector<double> times_ms;
  int found = 0;
  std::uint32_t seed = 0;
  for (auto _ : state) {
    const auto begin = std::chrono::steady_clock::now();
    const auto result = planner.plan(c.start, c.goal, ++seed);
    times_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count());
    found += result.found ? 1 : 0;
    benchmark::DoNotOptimize(result);
  }
  state.counters["p50_ms"] = percentile(times_ms, 0.50);
  state.counters["p95_ms"] = percentile(times_ms, 0.95);
  state.counters["success"] = static_cast<double>(found) / static_cast<double>(times_ms.size());
  state.counters["prepare_ms"] = prepare_ms;
}
BENCHMARK_CAPTURE(BM_InImageRrtConnect, free_open, std::string("free_open"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_InImageRrtConnect, free_in_front_of_branch, std::string("free_in_front_of_branch"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_InImageRrtConnect, free_below_unknown_band, std::string("free_below_unknown_band"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_InImageRrtConnect, free_wide_hole, std::string("free_wide_hole"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_InImageRrtConnect, blocked_unknown_ring, std::string("blocked_unknown_ring"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_InImageRrtConnect, blocked_narrow_hole, std::string("blocked_narrow_hole"))
    ->Unit(benchmark::kMillisecond);

// Preparing a new 640x480 image (copy + min-depth sparse table): paid once per frame.
void BM_InImagePrepare(benchmark::State& state) {
  const Case c = loadCase("free_wide_hole");
  for (auto _ : state) {
    const coharvest::planning::InImageRrtConnect planner(c.intrinsics, c.depth, c.config);
    benchmark::DoNotOptimize(planner);
  }
}
BENCHMARK(BM_InImagePrepare)->Unit(benchmark::kMillisecond);

// ---- Joint-space planning with FCL checks -----------------------------------------------

using coharvest::core::JointVector6;
using coharvest::planning::ArmCollisionChecker;
using coharvest::planning::JointSpacePlanner;
using coharvest::planning::WorldObstacles;

const coharvest::core::RobotModel& ur5() {
  static const auto model =
      coharvest::core::RobotModel::fromUrdfFile(coharvest::core::findDataFile("models/ur5/ur5.urdf"));
  return model;
}

JointVector6 joints(double q1, double q2, double q3, double q4, double q5, double q6) {
  JointVector6 q;
  q << q1, q2, q3, q4, q5, q6;
  return q;
}

// Low left to low right in front of the arm; `boxed` puts a 0.15 x 0.15 x 0.3 m box where the
// straight move would sweep the gripper (the unit test's detour case).
WorldObstacles frontBox(bool boxed) {
  WorldObstacles obstacles;
  if (boxed) {
    const Eigen::Vector3d front = ur5().pose(joints(0.0, -1.2, 1.5, -1.8, -1.5708, 0.0), "tcp").translation();
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation() = Eigen::Vector3d(front.x(), front.y(), 0.15);
    obstacles.boxes.push_back({pose, Eigen::Vector3d(0.15, 0.15, 0.3)});
  }
  return obstacles;
}

void reportTimes(benchmark::State& state, const std::vector<double>& times_ms, int planned) {
  state.counters["p50_ms"] = percentile(times_ms, 0.50);
  state.counters["p95_ms"] = percentile(times_ms, 0.95);
  state.counters["success"] = static_cast<double>(planned) / static_cast<double>(times_ms.size());
}

void BM_JointSpacePlan(benchmark::State& state, bool boxed) {
  const ArmCollisionChecker checker(ur5(), Eigen::Isometry3d::Identity(), frontBox(boxed));
  const JointSpacePlanner planner(ur5());
  const JointVector6 left = joints(1.2, -1.2, 1.5, -1.8, -1.5708, 0.0);
  const JointVector6 right = joints(-1.2, -1.2, 1.5, -1.8, -1.5708, 0.0);
  std::vector<double> times_ms;
  int planned = 0;
  int direct = 0;
  double waypoints = 0.0;
  std::uint32_t seed = 0;
  for (auto _ : state) {
    const auto begin = std::chrono::steady_clock::now();
    const auto result = planner.planToJoints(checker, left, right, ++seed);
    times_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count());
    planned += result.planned() ? 1 : 0;
    direct += result.direct ? 1 : 0;
    waypoints += static_cast<double>(result.path.size());
    benchmark::DoNotOptimize(result);
  }
  reportTimes(state, times_ms, planned);
  state.counters["direct"] = static_cast<double>(direct) / static_cast<double>(times_ms.size());
  state.counters["waypoints"] = waypoints / static_cast<double>(times_ms.size());
}
BENCHMARK_CAPTURE(BM_JointSpacePlan, direct_free, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_JointSpacePlan, rrt_connect_around_box, true)->Unit(benchmark::kMillisecond);

// One FCL state check (limits, self, ground, one box) of the UR5.
void BM_JointSpaceStateCheck(benchmark::State& state) {
  const ArmCollisionChecker checker(ur5(), Eigen::Isometry3d::Identity(), frontBox(true));
  const JointVector6 q = joints(1.2, -1.2, 1.5, -1.8, -1.5708, 0.0);
  for (auto _ : state) {
    benchmark::DoNotOptimize(checker.check(q));
  }
}
BENCHMARK(BM_JointSpaceStateCheck)->Unit(benchmark::kMicrosecond);

// ---- The same queries as the In-Image cases, planned in joint space over a fused map -------
//
// The depth image is back-projected to world points and fused into an occupancy octree
// (2 cm leaves); the camera looks along world +y from 0.45 m up, and the Grasp arm stands
// 0.2 m ahead of it and 0.4 m to its right (of the placements tried, the one that reaches
// most of the cases' points, 0.3-1.2 m deep, with the tool along the viewing direction). The
// move is planToPose from the IK at the start point to the goal point, the tool axis along
// the camera's viewing direction; a case whose start or goal the arm cannot take is reported
// with the reason as its label. Pixels with no depth add no points, so
// unknown space is free here, where In-Image RRT-Connect never enters it: the two answer
// different questions on the blocked cases, which is part of what this comparison shows.

Eigen::Isometry3d caseCamera() {
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  world_T_camera.linear().col(0) = Eigen::Vector3d::UnitX();   // image right: world +x
  world_T_camera.linear().col(1) = -Eigen::Vector3d::UnitZ();  // image down: world -z
  world_T_camera.linear().col(2) = Eigen::Vector3d::UnitY();   // forward: world +y
  world_T_camera.translation() = Eigen::Vector3d(0.0, -0.6, 0.45);
  return world_T_camera;
}

WorldObstacles fuseDepth(const Case& c, const Eigen::Isometry3d& world_T_camera) {
  WorldObstacles map;
  map.octree_resolution_m = 0.02;
  for (int v = 0; v < c.depth.height; ++v) {
    for (int u = 0; u < c.depth.width; ++u) {
      const std::uint16_t raw = c.depth.at(u, v);
      if (raw == 0) continue;
      const double z = raw * c.depth.depth_scale_m;
      map.occupied_points.push_back(world_T_camera * Eigen::Vector3d((u - c.intrinsics.cx) * z / c.intrinsics.fx,
                                                                     (v - c.intrinsics.cy) * z / c.intrinsics.fy, z));
    }
  }
  return map;
}

void BM_JointSpaceOverFusedMap(benchmark::State& state, const std::string& name) {
  const Case c = loadCase(name);
  const Eigen::Isometry3d world_T_camera = caseCamera();
  Eigen::Isometry3d world_T_root = Eigen::Isometry3d::Identity();
  world_T_root.translation() = Eigen::Vector3d(0.4, -0.4, 0.0);
  const auto map_begin = std::chrono::steady_clock::now();
  const ArmCollisionChecker checker(ur5(), world_T_root, fuseDepth(c, world_T_camera));
  const double map_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - map_begin).count();
  const JointSpacePlanner planner(ur5());
  Eigen::Isometry3d start_pose = world_T_camera;
  start_pose.translation() = world_T_camera * c.start;
  Eigen::Isometry3d goal_pose = world_T_camera;
  goal_pose.translation() = world_T_camera * c.goal;
  // Start: the collision-free IK solution nearest an elbow-up home.
  const JointVector6 home = joints(1.5708, -1.2, 1.5, -1.8, -1.5708, 0.0);
  std::optional<JointVector6> start;
  const Eigen::Isometry3d base_T_world = (world_T_root * ur5().pose(Eigen::VectorXd::Zero(6), "base")).inverse();
  for (const JointVector6& q : planner.ik().solveNear(base_T_world * start_pose, home)) {
    if (checker.check(q) == coharvest::planning::StateValidity::kValid) {
      start = q;
      break;
    }
  }
  std::vector<double> times_ms;
  int planned = 0;
  std::uint32_t seed = 0;
  std::string reason;
  for (auto _ : state) {
    if (!start) {
      times_ms.push_back(0.0);
      reason = "no collision-free IK solution at the start point";
      continue;
    }
    const auto begin = std::chrono::steady_clock::now();
    const auto result = planner.planToPose(checker, *start, goal_pose, ++seed);
    times_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count());
    planned += result.planned() ? 1 : 0;
    if (!result.planned()) reason = result.reason;
    benchmark::DoNotOptimize(result);
  }
  reportTimes(state, times_ms, planned);
  state.counters["map_ms"] = map_ms;
  if (!reason.empty()) state.SetLabel(reason);
}
BENCHMARK_CAPTURE(BM_JointSpaceOverFusedMap, free_open, std::string("free_open"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_JointSpaceOverFusedMap, free_in_front_of_branch, std::string("free_in_front_of_branch"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_JointSpaceOverFusedMap, free_below_unknown_band, std::string("free_below_unknown_band"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_JointSpaceOverFusedMap, free_wide_hole, std::string("free_wide_hole"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_JointSpaceOverFusedMap, blocked_unknown_ring, std::string("blocked_unknown_ring"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_JointSpaceOverFusedMap, blocked_narrow_hole, std::string("blocked_narrow_hole"))
    ->Unit(benchmark::kMillisecond);

// ---- The other arm as an obstacle: its current configuration plus its planned trajectory --

// Two arms 1 m apart facing each other; the other arm's plan sweeps 2.4 rad of pan through
// the space in front of both, sampled at <= 1 cm of travel (about 200 configurations).
ArmCollisionChecker checkerWithOtherArmSweep() {
  ArmCollisionChecker checker(ur5(), Eigen::Isometry3d::Identity(), {});
  Eigen::Isometry3d world_T_other = Eigen::Isometry3d::Identity();
  world_T_other.translation() = Eigen::Vector3d(1.0, 0.0, 0.0);
  world_T_other.linear() = Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const JointVector6 left = joints(1.2, -1.2, 1.5, -1.8, -1.5708, 0.0);
  const JointVector6 right = joints(-1.2, -1.2, 1.5, -1.8, -1.5708, 0.0);
  checker.setOtherArm(ur5(), world_T_other, left,
                      coharvest::planning::timeParameterize({left, right}, JointVector6::Constant(1.0), 2.0));
  return checker;
}

void BM_JointSpaceStateCheckOtherArmSweep(benchmark::State& state) {
  const ArmCollisionChecker checker = checkerWithOtherArmSweep();
  const JointVector6 q = joints(1.2, -1.9, 0.6, -1.8, -1.5708, 0.0);  // clear of the sweep
  for (auto _ : state) {
    benchmark::DoNotOptimize(checker.check(q));
  }
  state.counters["other_arm_configurations"] = checker.otherArmConfigurations();
}
BENCHMARK(BM_JointSpaceStateCheckOtherArmSweep)->Unit(benchmark::kMicrosecond);

// Up from low left to high right, clear of the other arm's sweep (above it).
void BM_JointSpacePlanAroundOtherArmSweep(benchmark::State& state) {
  const ArmCollisionChecker checker = checkerWithOtherArmSweep();
  const JointSpacePlanner planner(ur5());
  const JointVector6 from = joints(1.2, -1.9, 0.6, -1.8, -1.5708, 0.0);
  const JointVector6 to = joints(-1.2, -1.9, 0.6, -1.8, -1.5708, 0.0);
  std::vector<double> times_ms;
  int planned = 0;
  std::uint32_t seed = 0;
  std::string reason;
  for (auto _ : state) {
    const auto begin = std::chrono::steady_clock::now();
    const auto result = planner.planToJoints(checker, from, to, ++seed);
    times_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count());
    planned += result.planned() ? 1 : 0;
    if (!result.planned()) reason = result.reason;
  }
  reportTimes(state, times_ms, planned);
  if (!reason.empty()) state.SetLabel(reason);
}
BENCHMARK(BM_JointSpacePlanAroundOtherArmSweep)->Unit(benchmark::kMillisecond)->Iterations(10);

// Fusing one 640x480 frame into a 2 cm OccupancyMap, and building the checker's octree from it.
void BM_OccupancyMapFuse(benchmark::State& state) {
  const Case c = loadCase("free_in_front_of_branch");
  std::size_t voxels = 0;
  for (auto _ : state) {
    coharvest::planning::OccupancyMap map;
    map.insertDepth(c.depth, c.intrinsics, caseCamera());
    voxels = map.size();
    benchmark::DoNotOptimize(map);
  }
  state.counters["voxels"] = static_cast<double>(voxels);
}
BENCHMARK(BM_OccupancyMapFuse)->Unit(benchmark::kMillisecond);

// ---- The comparison issue 6 asks for: the same queries, planned both ways ------------------
//
// Per case, each iteration plans the case's start -> goal once with In-Image RRT-Connect on
// the depth image, and once in joint space over the OccupancyMap fused from that same image
// (camera, start IK and goal pose as in BM_JointSpaceOverFusedMap above; the arm's placement
// chosen per case so that it can take both ends). Times exclude
// the per-image preparation (min-depth table; map fusion + octree), reported once as
// *_prepare_ms. Success counts differ by design on the blocked cases: unknown pixels are
// never free for In-Image RRT-Connect and are not obstacles in the map.
void BM_CompareInImageVsJointSpace(benchmark::State& state, const std::string& name) {
  const Case c = loadCase(name);
  const auto in_image_begin = std::chrono::steady_clock::now();
  const coharvest::planning::InImageRrtConnect in_image(c.intrinsics, c.depth, c.config);
  const double in_image_prepare_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - in_image_begin).count();

  const Eigen::Isometry3d world_T_camera = caseCamera();
  const auto map_begin = std::chrono::steady_clock::now();
  coharvest::planning::OccupancyMap map;
  map.insertDepth(c.depth, c.intrinsics, world_T_camera);
  WorldObstacles obstacles;
  map.addTo(obstacles);
  const double map_prepare_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - map_begin).count();
  const JointSpacePlanner planner(ur5());
  Eigen::Isometry3d start_pose = world_T_camera;
  start_pose.translation() = world_T_camera * c.start;
  Eigen::Isometry3d goal_pose = world_T_camera;
  goal_pose.translation() = world_T_camera * c.goal;
  const JointVector6 home = joints(1.5708, -1.2, 1.5, -1.8, -1.5708, 0.0);
  // The arm stands beside the camera where it can take both the start and the goal (the
  // cases reach 0.3-1.2 m deep, more than one placement covers): the first of these
  // placements with a collision-free IK solution at both, else the first one.
  const std::vector<Eigen::Vector3d> placements = {
      {0.4, -0.4, 0.0}, {0.4, -0.1, 0.0}, {0.4, 0.2, 0.0}, {-0.4, -0.1, 0.0}, {-0.4, 0.2, 0.0}};
  const auto freeIk = [&](const ArmCollisionChecker& at, const Eigen::Isometry3d& world_T_root,
                          const Eigen::Isometry3d& pose) -> std::optional<JointVector6> {
    const Eigen::Isometry3d base_T_world = (world_T_root * ur5().pose(Eigen::VectorXd::Zero(6), "base")).inverse();
    for (const JointVector6& q : planner.ik().solveNear(base_T_world * pose, home)) {
      if (at.check(q) == coharvest::planning::StateValidity::kValid) return q;
    }
    return std::nullopt;
  };
  std::optional<ArmCollisionChecker> chosen;
  std::optional<JointVector6> start;
  std::size_t placement = 0;
  for (std::size_t p = 0; p < placements.size() && !start; ++p) {
    Eigen::Isometry3d world_T_root = Eigen::Isometry3d::Identity();
    world_T_root.translation() = placements[p];
    ArmCollisionChecker at(ur5(), world_T_root, obstacles);
    const std::optional<JointVector6> q = freeIk(at, world_T_root, start_pose);
    if ((q && freeIk(at, world_T_root, goal_pose)) || p == 0) {
      chosen.emplace(std::move(at));
      placement = p;
      if (q && freeIk(*chosen, world_T_root, goal_pose)) start = q;
    }
  }
  const ArmCollisionChecker& checker = *chosen;

  std::vector<double> in_image_ms;
  std::vector<double> joint_ms;
  int in_image_found = 0;
  int joint_planned = 0;
  std::uint32_t seed = 0;
  std::string joint_reason =
      start ? "" : "joint space: no placement with collision-free IK solutions at both the start and the goal";
  for (auto _ : state) {
    ++seed;
    auto begin = std::chrono::steady_clock::now();
    const auto image_result = in_image.plan(c.start, c.goal, seed);
    in_image_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count());
    in_image_found += image_result.found ? 1 : 0;
    if (!start) {
      joint_ms.push_back(0.0);
      continue;
    }
    begin = std::chrono::steady_clock::now();
    const auto joint_result = planner.planToPose(checker, *start, goal_pose, seed);
    joint_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin).count());
    joint_planned += joint_result.planned() ? 1 : 0;
    if (!joint_result.planned()) joint_reason = "joint space: " + joint_result.reason;
  }
  const auto n = static_cast<double>(in_image_ms.size());
  state.counters["in_image_success"] = in_image_found / n;
  state.counters["in_image_p50_ms"] = percentile(in_image_ms, 0.50);
  state.counters["in_image_p95_ms"] = percentile(in_image_ms, 0.95);
  state.counters["in_image_prepare_ms"] = in_image_prepare_ms;
  state.counters["joint_success"] = joint_planned / n;
  state.counters["joint_p50_ms"] = percentile(joint_ms, 0.50);
  state.counters["joint_p95_ms"] = percentile(joint_ms, 0.95);
  state.counters["joint_prepare_ms"] = map_prepare_ms;
  state.counters["voxels"] = static_cast<double>(map.size());
  std::ostringstream label;
  label << "arm at (" << placements[placement].transpose() << ")" << (joint_reason.empty() ? "" : "; ") << joint_reason;
  state.SetLabel(label.str());
}
BENCHMARK_CAPTURE(BM_CompareInImageVsJointSpace, free_open, std::string("free_open"))
    ->Unit(benchmark::kMillisecond)
    ->Iterations(20);
BENCHMARK_CAPTURE(BM_CompareInImageVsJointSpace, free_in_front_of_branch, std::string("free_in_front_of_branch"))
    ->Unit(benchmark::kMillisecond)
    ->Iterations(20);
BENCHMARK_CAPTURE(BM_CompareInImageVsJointSpace, free_below_unknown_band, std::string("free_below_unknown_band"))
    ->Unit(benchmark::kMillisecond)
    ->Iterations(20);
BENCHMARK_CAPTURE(BM_CompareInImageVsJointSpace, free_wide_hole, std::string("free_wide_hole"))
    ->Unit(benchmark::kMillisecond)
    ->Iterations(20);
BENCHMARK_CAPTURE(BM_CompareInImageVsJointSpace, blocked_unknown_ring, std::string("blocked_unknown_ring"))
    ->Unit(benchmark::kMillisecond)
    ->Iterations(20);
BENCHMARK_CAPTURE(BM_CompareInImageVsJointSpace, blocked_narrow_hole, std::string("blocked_narrow_hole"))
    ->Unit(benchmark::kMillisecond)
    ->Iterations(20);

}  // namespace

BENCHMARK_MAIN();
