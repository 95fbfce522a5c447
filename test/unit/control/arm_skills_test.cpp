#include "coharvest/control/arm_skills.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <filesystem>
#include <iostream>
#include <random>
#include <stdexcept>
#include <utility>

#include <gtest/gtest.h>

#include "coharvest/core/resource_paths.hpp"
#include "fake_arm_driver.hpp"

namespace coharvest::control {
namespace {

using testing::FakeArmDriver;
using testing::FakeFramePerception;

using testing::deg;
using testing::kDeg;

constexpr double kPi = 3.14159265358979323846;

// The Grasp arm of sim/scenes/paper_two_apples.yaml and its apple A.
const Eigen::Vector3d kAppleA(-0.22, -0.15, 1.40);

ArmConfig graspConfig() {
  ArmConfig c;
  c.source = "test";
  c.role = ArmRole::kGrasp;
  c.world_T_base = Eigen::Isometry3d::Identity();
  c.world_T_base.translation() = Eigen::Vector3d(-0.60, -0.36, 1.0);
  c.initial_q = deg(-89.2, -113.6, 103.9, 9.7, -179.2, -90.0);
  c.scan_viewpoints = {deg(-80.0, -113.6, 103.9, 9.7, -179.2, -90.0), deg(-98.0, -113.6, 103.9, 9.7, -179.2, -90.0)};
  c.bin_q = deg(65.0, -50.0, 115.0, -155.0, -90.0, 0.0);
  return c;
}

struct Rig {
  explicit Rig(ArmConfig config_in = graspConfig())
      : config(std::move(config_in)),
        model(core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"))),
        driver(config.initial_q),
        perception(CameraPoseModel(model, config.world_T_base)),
        source(driver, perception),
        skills(driver, source, model, config, core::CameraIntrinsics{640, 480, 615.0, 615.0, 320.0, 240.0},
               [this](const ViewpointObservation& v) { observations.push_back(v); }) {}

  ArmConfig config;
  core::RobotModel model;
  FakeArmDriver driver;
  FakeFramePerception perception;
  SynchronousPerception source;
  std::vector<ViewpointObservation> observations;
  ArmSkills skills;
};

TEST(ArmSkillsTest, ScanVisitsEveryViewpointAndPublishesItsObservationsAtRest) {
  Rig rig;
  rig.perception.apples = {kAppleA};
  ArmTask task{1, SkillKind::kScan, {}, std::nullopt, 0.0};
  const SkillOutcome outcome = rig.skills.run(task);
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  ASSERT_EQ(rig.observations.size(), rig.config.scan_viewpoints.size());
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  for (std::size_t i = 0; i < rig.observations.size(); ++i) {
    const ViewpointObservation& v = rig.observations[i];
    EXPECT_TRUE(v.at_viewpoint);
    // The frame was captured at the viewpoint, at rest, and the green node is the TCP there.
    EXPECT_LT((v.frame.joints - rig.config.scan_viewpoints[i]).cwiseAbs().maxCoeff(), 0.02);
    EXPECT_LT((v.viewpoint_position - poses.worldTTcp(rig.config.scan_viewpoints[i]).translation()).norm(), 0.01);
    ASSERT_EQ(v.frame.apples.size(), 1U);
  }
  ASSERT_TRUE(outcome.reached_location.has_value());
  EXPECT_LT((*outcome.reached_location - poses.worldTTcp(rig.config.scan_viewpoints.back()).translation()).norm(), 0.01);
  EXPECT_EQ(rig.driver.trajectories.size(), 2U);
}

/// Distance from `point` to the camera's optical axis (its z through its origin), and how far
/// along the axis it lies.
std::pair<double, double> offAxis(const Eigen::Isometry3d& world_T_camera, const Eigen::Vector3d& point) {
  const Eigen::Vector3d in_camera = world_T_camera.inverse(Eigen::Isometry) * point;
  return {in_camera.head<2>().norm(), in_camera.z()};
}

TEST(ScanViewsTest, CameraLooksThroughTheTargetFromTheStandoffWithImageUp) {
  ScanViewSettings views;
  views.standoff_m = 0.55;
  for (const Eigen::Vector3d& from : {Eigen::Vector3d(-1.0, 0.0, 0.0), Eigen::Vector3d(-1.0, 0.4, 0.3),
                                      Eigen::Vector3d(-0.3, -1.0, -0.5)}) {
    views.look_from = from.normalized();
    const Eigen::Vector3d target(-0.1, -0.4, 1.3);
    const Eigen::Isometry3d camera = scanCameraPose(target, views);
    const auto [off, along] = offAxis(camera, target);
    EXPECT_LT(off, 1e-9);
    EXPECT_NEAR(along, 0.55, 1e-9);  // in front of the camera, not behind
    EXPECT_NEAR((camera.linear().transpose() * camera.linear() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(camera.linear().determinant(), 1.0, 1e-12);
    // Image up (-y of the optical frame) points up, and the image rows stay level.
    EXPECT_GT(-camera.linear().col(1).z(), 0.5);
    EXPECT_NEAR(camera.linear().col(0).z(), 0.0, 1e-12);
  }
}

TEST(ScanViewsTest, TheTcpPoseFoundByIkPutsTheCameraOnTheView) {
  const ArmConfig config = graspConfig();
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const CameraPoseModel poses(model, config.world_T_base);
  const Eigen::Isometry3d tcp_T_camera =
      poses.worldTTcp(config.initial_q).inverse(Eigen::Isometry) * poses.worldTCamera(config.initial_q);
  const core::UrInverseKinematics ik(model, "base", "tcp");
  ScanViewSettings views;
  views.standoff_m = 0.5;
  views.targets = {Eigen::Vector3d(-0.1, -0.06, 1.45), Eigen::Vector3d(-0.1, -0.7, 1.0), Eigen::Vector3d(-0.1, 0.1, 1.6)};
  const std::vector<ScanView> ordered =
      orderScanViews(views, tcp_T_camera, poses.worldTTcp(config.initial_q).translation());
  ASSERT_EQ(ordered.size(), 3U);
  for (const ScanView& view : ordered) {
    const std::optional<core::JointVector6> q =
        ik.nearest(config.world_T_base.inverse(Eigen::Isometry) * view.world_T_tcp, config.initial_q);
    ASSERT_TRUE(q.has_value()) << view.target.transpose();
    // The camera as the arm's own FK puts it at those joints, not as the conversion assumed.
    const Eigen::Isometry3d camera = poses.worldTCamera(*q);
    const auto [off, along] = offAxis(camera, view.target);
    EXPECT_LT(off, 1e-3) << view.target.transpose();
    EXPECT_NEAR(along, 0.5, 1e-3);
    EXPECT_NEAR((camera.translation() - view.world_T_camera.translation()).norm(), 0.0, 1e-3);
    EXPECT_GT(-camera.linear().col(1).z(), 0.9);  // upright
  }
}

TEST(ScanViewsTest, AGridIsSweptAsASerpentineFromTheCornerNearestTheTcp) {
  ScanViewSettings views;
  views.standoff_m = 0.5;
  // 3 columns (y) x 2 rows (z), expanded as the loader does: x, then y, then z.
  for (const double y : {-0.8, -0.4, 0.0}) {
    for (const double z : {0.9, 1.3}) views.targets.emplace_back(-0.1, y, z);
  }
  views.grid_counts = {1, 3, 2};
  const Eigen::Isometry3d tcp_T_camera = Eigen::Isometry3d::Identity();  // camera at the TCP: positions compare directly
  for (const Eigen::Vector3d& corner : {Eigen::Vector3d(-0.1, 0.0, 1.3), Eigen::Vector3d(-0.1, -0.8, 0.9)}) {
    const Eigen::Vector3d tcp_now = corner + Eigen::Vector3d(-0.5, 0.05, 0.05);  // just off that corner's view
    const std::vector<ScanView> ordered = orderScanViews(views, tcp_T_camera, tcp_now);
    ASSERT_EQ(ordered.size(), 6U);
    EXPECT_NEAR((ordered.front().target - corner).norm(), 0.0, 1e-12);
    double length = 0.0;
    for (std::size_t i = 1; i < ordered.size(); ++i) {
      const double step = (ordered[i].target - ordered[i - 1].target).norm();
      // Every move goes to a grid neighbour (0.4 m apart both ways): no diagonal, no jump back.
      EXPECT_NEAR(step, 0.4, 1e-9) << i;
      length += step;
    }
    EXPECT_NEAR(length, 2.0, 1e-9);
    for (const Eigen::Vector3d& t : views.targets) {
      EXPECT_EQ(std::count_if(ordered.begin(), ordered.end(), [&](const ScanView& v) { return (v.target - t).norm() < 1e-12; }), 1);
    }
  }
  // Rows run along the short steps: 4 columns 0.3 m apart x 2 rows 0.6 m apart cost 6 x 0.3 +
  // 0.6 = 2.4 m swept along y, 4 x 0.6 + 3 x 0.3 = 3.3 m zig-zagging along z.
  views.targets.clear();
  for (const double y : {-0.9, -0.6, -0.3, 0.0}) {
    for (const double z : {0.9, 1.5}) views.targets.emplace_back(-0.1, y, z);
  }
  views.grid_counts = {1, 4, 2};
  const std::vector<ScanView> ordered = orderScanViews(views, tcp_T_camera, Eigen::Vector3d(-0.6, -0.9, 0.9));
  ASSERT_EQ(ordered.size(), 8U);
  EXPECT_NEAR((ordered.front().target - Eigen::Vector3d(-0.1, -0.9, 0.9)).norm(), 0.0, 1e-12);
  const std::vector<double> steps{0.3, 0.3, 0.3, 0.6, 0.3, 0.3, 0.3};
  for (std::size_t i = 1; i < ordered.size(); ++i) {
    EXPECT_NEAR((ordered[i].target - ordered[i - 1].target).norm(), steps[i - 1], 1e-9) << i;
  }
}

TEST(ScanViewsTest, AListIsVisitedNearestFirst) {
  ScanViewSettings views;
  views.targets = {Eigen::Vector3d(0.0, 1.0, 1.0), Eigen::Vector3d(0.0, -1.0, 1.0), Eigen::Vector3d(0.0, 0.1, 1.0),
                   Eigen::Vector3d(0.0, -0.5, 1.0)};
  const std::vector<ScanView> ordered =
      orderScanViews(views, Eigen::Isometry3d::Identity(), Eigen::Vector3d(-0.55, -0.45, 1.0));
  ASSERT_EQ(ordered.size(), 4U);
  const std::vector<double> ys{-0.5, -1.0, 0.1, 1.0};
  for (std::size_t i = 0; i < 4; ++i) EXPECT_NEAR(ordered[i].target.y(), ys[i], 1e-12) << i;
}

TEST(ArmSkillsTest, ScanLooksAtEachViewAfterTheJointViewpointsAndSkipsTheUnreachable) {
  ArmConfig config = graspConfig();
  ScanViewSettings views;
  views.standoff_m = 0.5;
  views.targets = {Eigen::Vector3d(-0.1, -0.06, 1.45), Eigen::Vector3d(2.5, 2.5, 1.0), Eigen::Vector3d(-0.1, -0.4, 1.25)};
  config.scan_views = views;
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  const SkillOutcome outcome = rig.skills.run(ArmTask{21, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  ASSERT_EQ(rig.observations.size(), 4U) << outcome.reason;  // 2 joint viewpoints + 2 reachable views
  EXPECT_NE(outcome.reason.find("4/5 viewpoints"), std::string::npos) << outcome.reason;
  // The far target is skipped with its reason, the others were still looked at.
  EXPECT_NE(outcome.reason.find("looking at (2.500, 2.500, 1.000)"), std::string::npos) << outcome.reason;
  EXPECT_NE(outcome.reason.find("no IK solution"), std::string::npos) << outcome.reason;
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_LT((rig.observations[i].frame.joints - rig.config.scan_viewpoints[i]).cwiseAbs().maxCoeff(), 0.02);
  }
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  for (std::size_t i = 2; i < 4; ++i) {
    const ViewpointObservation& v = rig.observations[i];
    EXPECT_TRUE(v.at_viewpoint);
    // Captured at rest where the camera looks at one of the targets from the standoff (the arm
    // stops within the arrival tolerance, a few mm at the camera).
    double best = 1.0;
    for (const Eigen::Vector3d& t : {views.targets[0], views.targets[2]}) {
      const auto [off, along] = offAxis(v.frame.world_T_camera, t);
      if (std::abs(along - 0.5) < 0.02) best = std::min(best, off);
    }
    EXPECT_LT(best, 0.02) << i;
    EXPECT_LT((v.viewpoint_position - poses.worldTTcp(v.frame.joints).translation()).norm(), 1e-9);
  }
  EXPECT_EQ(rig.driver.trajectories.size(), 4U);
}

TEST(ArmSkillsTest, ShippedOrchardScanReachesEveryViewFromTheStartPose) {
  // The grid was chosen from the arm's geometry; this holds it to it: every view has a
  // collision-free IK solution and a checked move from the one before, the Search arm standing
  // at its start, as on sim/scenes/orchard_row.yaml.
  const std::filesystem::path root(COHARVEST_SOURCE_DIR);
  ArmConfig config = loadArmConfig(root / "deploy" / "config" / "grasp_arm_orchard_row.yaml");
  applyScene(config, root / "sim" / "scenes" / "orchard_row.yaml");
  ASSERT_TRUE(config.scan_views.has_value());
  Rig rig(config);
  rig.driver.other = OtherArmReading{0.0, deg(101.2, -87.0, 88.2, -181.2, -11.2, 90.0), {}};
  const SkillOutcome outcome = rig.skills.run(ArmTask{31, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  const std::size_t total = config.scan_viewpoints.size() + config.scan_views->targets.size();
  EXPECT_EQ(rig.observations.size(), total) << outcome.reason;
  EXPECT_EQ(outcome.reason.find("skipped"), std::string::npos) << outcome.reason;
  std::cout << "orchard scan: " << outcome.reason << ", " << rig.driver.now() << " s of fake time\n"
            << rig.skills.motionTimings() << "\n";
}

TEST(ArmSkillsTest, ScanWithConfirmationLeavesOutAnAppleSeenFromOneViewpointOnly) {
  ArmConfig config = graspConfig();
  config.detector.scan_min_views = 2;
  Rig rig(config);
  const Eigen::Vector3d ghost(0.17, -0.22, 1.33);
  rig.perception.apples = {kAppleA, ghost};
  // The ghost is in the first viewpoint's frame only; A is in both.
  rig.driver.on_wait = [&](double) {
    if (rig.perception.calls >= 1) rig.perception.apples = {kAppleA + Eigen::Vector3d(0.01, 0.0, 0.0)};
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{13, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  ASSERT_EQ(rig.observations.size(), 2U);
  for (const ViewpointObservation& v : rig.observations) {
    EXPECT_TRUE(v.at_viewpoint);
    ASSERT_EQ(v.frame.apples.size(), 1U);
    EXPECT_LT((v.frame.apples.front().position_world - kAppleA).norm(), 0.02);
  }
  EXPECT_NE(outcome.reason.find("1 seen from fewer than 2 viewpoints"), std::string::npos) << outcome.reason;
}

TEST(ArmSkillsTest, MoveToAnUnreachableWaypointFailsWithoutSendingATrajectory) {
  Rig rig;
  ArmTask task{2, SkillKind::kMoveAlong, {Eigen::Vector3d(2.0, 2.0, 1.0)}, kAppleA, 0.08};
  const SkillOutcome outcome = rig.skills.run(task);
  EXPECT_EQ(outcome.result, SkillResult::kFailed);
  EXPECT_NE(outcome.reason.find("waypoint 1/1"), std::string::npos) << outcome.reason;
  EXPECT_TRUE(rig.driver.trajectories.empty());
  EXPECT_TRUE(rig.observations.empty());
}

TEST(ArmSkillsTest, MoveIntoTheGroundFailsWithoutSendingATrajectory) {
  ArmConfig config = graspConfig();
  config.world_T_base.translation().z() = 0.15;  // an arm on the ground: the waypoint lies below it
  Rig rig(config);
  const Eigen::Vector3d below(-0.2, -0.36, -0.10);
  ArmTask task{3, SkillKind::kMoveAlong, {below}, Eigen::Vector3d(-0.2, -0.36, -0.5), 0.0};
  const SkillOutcome outcome = rig.skills.run(task);
  EXPECT_EQ(outcome.result, SkillResult::kFailed);
  EXPECT_FALSE(outcome.reason.empty());
  EXPECT_TRUE(rig.driver.trajectories.empty());
}

TEST(ArmSkillsTest, MoveAlongPublishesEachWaypointAsAViewpointEvenWithoutApples) {
  Rig rig;
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const Eigen::Vector3d start = poses.worldTTcp(rig.config.initial_q).translation();
  const Eigen::Vector3d w1 = start + Eigen::Vector3d(0.03, 0.0, 0.03);
  const Eigen::Vector3d w2 = start + Eigen::Vector3d(0.06, 0.02, 0.05);
  ArmTask task{4, SkillKind::kMoveAlong, {w1, w2}, kAppleA, 0.08};
  const SkillOutcome outcome = rig.skills.run(task);
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  ASSERT_EQ(rig.observations.size(), 2U);
  EXPECT_LT((rig.observations[0].viewpoint_position - w1).norm(), 0.01);
  EXPECT_LT((rig.observations[1].viewpoint_position - w2).norm(), 0.01);
  EXPECT_TRUE(rig.observations[1].frame.apples.empty());
  ASSERT_TRUE(outcome.reached_location.has_value());
  EXPECT_LT((*outcome.reached_location - w2).norm(), 0.01);
  // The camera looks at the target from the last waypoint.
  const Eigen::Isometry3d tcp = poses.worldTTcp(rig.driver.joints()->position);
  EXPECT_GT(tcp.linear().col(2).dot((kAppleA - w2).normalized()), 0.999);
}

TEST(ArmSkillsTest, ApplesInTheHarvestBinOrOnTheGroundAreNoObservations) {
  ArmConfig config = graspConfig();
  ArmConfig::FixedBox bin;
  bin.name = "the harvest bin";
  bin.centre = Eigen::Vector3d(-0.40, -0.60, 0.15);
  bin.size = Eigen::Vector3d(0.4, 0.3, 0.3);
  config.fixed_boxes = {bin};
  Rig rig(config);
  // A hanging, one lying in the bin (its centre 4 cm under the top), one on its top, one fallen
  // to the ground beside the tree, and one hanging 10 cm over the bin's top.
  rig.perception.apples = {kAppleA, Eigen::Vector3d(-0.40, -0.60, 0.26), Eigen::Vector3d(-0.35, -0.55, 0.335),
                           Eigen::Vector3d(0.1, -0.3, 0.04), Eigen::Vector3d(-0.40, -0.60, 0.44)};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const Eigen::Vector3d w1 = poses.worldTTcp(rig.config.initial_q).translation() + Eigen::Vector3d(0.03, 0.0, 0.03);
  ASSERT_TRUE(rig.skills.run(ArmTask{4, SkillKind::kMoveAlong, {w1}, std::nullopt, 0.0}).succeeded());
  ASSERT_EQ(rig.observations.size(), 1U);
  const std::vector<LocatedApple>& published = rig.observations[0].frame.apples;
  ASSERT_EQ(published.size(), 2U);
  EXPECT_LT((published[0].position_world - kAppleA).norm(), 1e-9);
  EXPECT_LT((published[1].position_world - Eigen::Vector3d(-0.40, -0.60, 0.44)).norm(), 1e-9);
  EXPECT_EQ(rig.observations[0].off_tree_left_out, 3);
}

TEST(ArmSkillsTest, MoveAlongWithAnAppleInTheCupPublishesItsViewpointsButNoApples) {
  // Carried back to a node to be placed from there: the held apple fills the view and hangs on
  // no tree, so nothing this look locates may become a node.
  Rig rig;
  rig.perception.apples = {kAppleA};
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  ASSERT_TRUE(rig.driver.gripper()->holding);
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const Eigen::Vector3d w1 = poses.worldTTcp(rig.config.initial_q).translation() + Eigen::Vector3d(0.03, 0.0, 0.03);
  const SkillOutcome outcome = rig.skills.run(ArmTask{4, SkillKind::kMoveAlong, {w1}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  ASSERT_EQ(rig.observations.size(), 1U);
  EXPECT_TRUE(rig.observations[0].frame.apples.empty());

  Rig empty_cup;  // the same look with the cup empty sees apple A
  empty_cup.perception.apples = {kAppleA};
  ASSERT_TRUE(empty_cup.skills.run(ArmTask{4, SkillKind::kMoveAlong, {w1}, std::nullopt, 0.0}).succeeded());
  ASSERT_EQ(empty_cup.observations.size(), 1U);
  EXPECT_EQ(empty_cup.observations[0].frame.apples.size(), 1U);
}

TEST(ArmSkillsTest, ApproachFailsWithTargetAbsentWhenNoDetectionIsNear) {
  Rig rig;
  rig.perception.apples = {kAppleA + Eigen::Vector3d(0.0, 0.3, 0.0)};
  ArmTask task{5, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08};
  const SkillOutcome outcome = rig.skills.run(task);
  EXPECT_EQ(outcome.result, SkillResult::kFailed);
  EXPECT_TRUE(outcome.target_absent);
  EXPECT_TRUE(rig.driver.trajectories.empty());
  EXPECT_TRUE(rig.driver.vacuum_commands.empty());
}

TEST(ArmSkillsTest, ApproachSealsAtTheSurfaceAndPullsBackHolding) {
  Rig rig;
  rig.perception.apples = {kAppleA + Eigen::Vector3d(0.01, 0.0, 0.0)};  // the live detection refines the target
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const Eigen::Vector3d centre = rig.perception.apples.front();
  double seal_distance = -1.0;
  rig.driver.seals = [&](const core::JointVector6& q) {
    const Eigen::Isometry3d tcp = poses.worldTTcp(q);
    const Eigen::Vector3d to_centre = centre - tcp.translation();
    seal_distance = std::abs(to_centre.norm() - 0.04);
    const double angle = std::acos(std::clamp(tcp.linear().col(2).dot(to_centre.normalized()), -1.0, 1.0));
    return seal_distance <= 0.012 && angle <= 0.35;
  };
  ArmTask task{6, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08};
  const SkillOutcome outcome = rig.skills.run(task);
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_TRUE(outcome.holding_apple);
  EXPECT_LE(seal_distance, 0.012);
  // Pulled back along the approach axis, away from the apple.
  const Eigen::Vector3d tcp = poses.worldTTcp(rig.driver.joints()->position).translation();
  EXPECT_GT((tcp - centre).norm(), 0.04 + rig.config.grasp.pull_back_m - 0.01);
}

TEST(ArmSkillsTest, ThePullBackKeepsTheHeldAppleOnItsLineWhereTheStraightJointMoveWouldBowOffIt) {
  // An apple 20 cm in front of the shoulder, low: the straight joint move of the 15 cm pull
  // bows 1.9 cm off the tool's line, through what the line keeps clear of.
  Rig rig;
  const Eigen::Vector3d apple(-0.40, -0.60, 0.95);
  rig.perception.apples = {apple};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  rig.driver.seals = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - apple).norm() < 0.052; };
  const SkillOutcome outcome = rig.skills.run(ArmTask{7, SkillKind::kApproachAndGrasp, {}, apple, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << rig.skills.motionTimings();
  // The pull: the move that leaves the sealed cup (its TCP on the skin) for 15 cm back.
  const auto leaves_the_skin = [&](const planning::JointTrajectory& t) {
    return !t.segments.empty() && (poses.worldTTcp(t.segments.front().from).translation() - apple).norm() < 0.052 &&
           (poses.worldTTcp(t.segments.back().to).translation() - apple).norm() > 0.15;
  };
  const auto found = std::find_if(rig.driver.trajectories.begin(), rig.driver.trajectories.end(), leaves_the_skin);
  ASSERT_NE(found, rig.driver.trajectories.end()) << rig.skills.motionTimings();
  const planning::JointTrajectory& pull = *found;
  const Eigen::Vector3d from = poses.worldTTcp(pull.segments.front().from).translation();
  const Eigen::Vector3d to = poses.worldTTcp(pull.segments.back().to).translation();
  EXPECT_NEAR((to - from).norm(), rig.config.grasp.pull_back_m, 0.01);
  double stray = 0.0;
  for (const planning::TrajectorySegment& seg : pull.segments) {
    for (int u = 0; u <= 50; ++u) {
      const Eigen::Vector3d p = poses.worldTTcp(seg.from + (seg.to - seg.from) * (u / 50.0)).translation();
      const double t = std::clamp((p - from).dot(to - from) / (to - from).squaredNorm(), 0.0, 1.0);
      stray = std::max(stray, (p - (from + t * (to - from))).norm());
    }
  }
  EXPECT_LE(stray, 0.0101) << rig.skills.motionTimings();
  // A few segments, not a stop every centimetre, and timed as one move: the arm passes the
  // inner points at speed.
  ASSERT_GE(pull.segments.size(), 2U) << rig.skills.motionTimings();
  EXPECT_LE(pull.segments.size(), 4U) << rig.skills.motionTimings();
  EXPECT_NE(rig.skills.motionTimings().find("strays"), std::string::npos) << rig.skills.motionTimings();
  for (std::size_t i = 1; i < pull.segments.size(); ++i) {
    EXPECT_GT(pull.sample(pull.segments[i].start_time_s).velocity.norm(), 0.05) << "the pull stops at its point " << i;
  }
  const planning::JointTrajectory apart = planning::timeParameterize(
      [&] {
        std::vector<core::JointVector6> points{pull.segments.front().from};
        for (const planning::TrajectorySegment& seg : pull.segments) points.push_back(seg.to);
        return points;
      }(),
      [&] {
        core::JointVector6 v;
        for (int j = 0; j < 6; ++j) v[j] = rig.model.joints()[static_cast<std::size_t>(j)].limits.velocity * rig.config.motion.velocity_scale;
        return v;
      }(),
      rig.config.motion.acceleration_rad_s2);
  EXPECT_LT(pull.duration(), 0.85 * apart.duration()) << pull.duration() << " s against " << apart.duration() << " s rest-to-rest";
}

TEST(ArmSkillsTest, ApproachTurnsTheWristWhereTheCameraWouldMeetSomethingBetweenThePreGraspAndTheSkin) {
  // Where the camera passes halfway from the pre-grasp pose to the skin on the approach the arm
  // makes with nothing in the way.
  std::optional<Eigen::Vector3d> camera_halfway;
  Eigen::Vector3d tcp_halfway = Eigen::Vector3d::Zero();
  {
    Rig probe;
    probe.perception.apples = {kAppleA};
    const CameraPoseModel poses(probe.model, probe.config.world_T_base);
    const double halfway = 0.04 + 0.5 * (probe.config.grasp.standoff_m + probe.config.grasp.contact_offset_m);
    probe.driver.seals = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.052; };
    probe.driver.on_wait = [&](double) {
      const core::JointVector6 q = probe.driver.joints()->position;
      const Eigen::Vector3d tcp = poses.worldTTcp(q).translation();
      if (!camera_halfway && !probe.driver.vacuum_commands.empty()) return;
      if (!camera_halfway && std::abs((tcp - kAppleA).norm() - halfway) < 0.004) {
        camera_halfway = poses.worldTCamera(q).translation();
        tcp_halfway = tcp;
      }
    };
    const SkillOutcome outcome = probe.skills.run(ArmTask{30, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
    ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
    ASSERT_TRUE(camera_halfway.has_value());
    EXPECT_EQ(probe.skills.motionTimings().find("wrist turned"), std::string::npos) << probe.skills.motionTimings();
  }
  // A twig there: the pre-grasp pose and the contact pose are both free as that approach made
  // them, the line between them is not.
  ArmConfig config = graspConfig();
  ArmConfig::FixedBox twig;
  twig.name = "a twig";
  twig.centre = *camera_halfway;
  twig.size = Eigen::Vector3d(0.03, 0.03, 0.03);
  config.fixed_boxes = {twig};
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  rig.driver.seals = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.052; };
  std::optional<Eigen::Vector3d> axis_at_seal;
  rig.driver.on_wait = [&](double) {
    if (!axis_at_seal && rig.driver.gripper()->holding) axis_at_seal = poses.worldTTcp(rig.driver.joints()->position).linear().col(2);
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{31, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << rig.skills.motionTimings();
  // Along the same line (the camera's line of sight), the wrist turned: no detour was needed.
  EXPECT_NE(rig.skills.motionTimings().find("approached along axis 1/"), std::string::npos) << rig.skills.motionTimings();
  EXPECT_NE(rig.skills.motionTimings().find("wrist turned"), std::string::npos) << rig.skills.motionTimings();
  ASSERT_TRUE(axis_at_seal.has_value());
  EXPECT_GT(axis_at_seal->dot((kAppleA - tcp_halfway).normalized()), std::cos(10.0 * kDeg));  // the tilted axes are 20 deg off
}

TEST(ArmSkillsTest, APreGraspPoseOutOfReachOnEveryLineIsBroughtHalfWayNearerTheApple) {
  // 1.6 m back from the skin along any of the approach's axes lies beyond the UR5's reach (apple
  // A is 0.53 m from the shoulder, the reach about 0.95 m): every line is refused at its
  // pre-grasp pose; at half that (0.8 m) some line is free.
  ArmConfig config = graspConfig();
  config.grasp.standoff_m = 1.6;
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  rig.driver.seals = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.052; };
  std::optional<double> farthest_before_seal;
  rig.driver.on_wait = [&](double) {
    if (!rig.driver.vacuum_commands.empty()) return;
    const double d = (poses.worldTTcp(rig.driver.joints()->position).translation() - kAppleA).norm();
    farthest_before_seal = std::max(farthest_before_seal.value_or(0.0), d);
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{32, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << rig.skills.motionTimings();
  EXPECT_TRUE(outcome.holding_apple);
  EXPECT_NE(rig.skills.motionTimings().find("pre-grasp 80 cm from the skin"), std::string::npos) << rig.skills.motionTimings();
  // It went out to the pre-grasp pose 0.84 m from the centre (0.8 m from the skin), never to
  // the 1.64 m of the whole standoff. The one line the arm's own IK branch keeps free over those
  // 80 cm is a wide one (axis 15), and the joint path to it swings out to ~0.93 m on the way.
  ASSERT_TRUE(farthest_before_seal.has_value());
  EXPECT_GT(*farthest_before_seal, 0.8);
  EXPECT_LT(*farthest_before_seal, 1.0) << rig.skills.motionTimings();
}

TEST(ArmSkillsTest, ALineTheCupWasStoppedOnIsTriedLastWhenTheSameAppleIsApproachedAgain) {
  Rig rig;
  rig.perception.apples = {kAppleA};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  rig.driver.seals = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.052; };
  // Twigs no camera mapped across the first line 4 cm before the skin: the cup gets no nearer
  // the apple than that within 8 degrees of that line. Where the line is comes from the first
  // approach's contact move.
  std::optional<Eigen::Vector3d> twig;
  const double at = 0.04 + 0.04;
  std::optional<Eigen::Vector3d> first_axis;
  rig.driver.blocks = [&](const core::JointVector6& q) {
    const Eigen::Vector3d tcp = poses.worldTTcp(q).translation();
    return twig && (tcp - kAppleA).norm() < at - 0.005 && (kAppleA - tcp).normalized().dot(*first_axis) > std::cos(8.0 * kDeg);
  };
  rig.driver.on_wait = [&](double) {
    const Eigen::Isometry3d tcp = poses.worldTTcp(rig.driver.joints()->position);
    if (!twig && std::abs((tcp.translation() - kAppleA).norm() - at) < 0.012 && !rig.driver.trajectories.empty()) {
      // Only on the approach's last stretch, pointing at the apple (the straight joint move
      // there bows up to ~9 degrees off the line).
      if (tcp.linear().col(2).dot((kAppleA - tcp.translation()).normalized()) > 0.98) {
        twig = tcp.translation();
        first_axis = (kAppleA - tcp.translation()).normalized();
      }
    }
  };
  const SkillOutcome first = rig.skills.run(ArmTask{32, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(twig.has_value()) << first.reason;
  ASSERT_FALSE(first.succeeded());
  EXPECT_NE(first.reason.find("blocked"), std::string::npos) << first.reason;
  // The arm is back where it looked from (the fake puts it there) and tries the apple again:
  // from there the same line would meet the same twigs.
  rig.driver.holdPosition(rig.config.initial_q);
  rig.driver.waitFor(0.1);  // a frame from there
  std::optional<Eigen::Vector3d> axis_at_seal;
  rig.driver.on_wait = [&](double) {
    if (!axis_at_seal && rig.driver.gripper()->holding) axis_at_seal = poses.worldTTcp(rig.driver.joints()->position).linear().col(2);
  };
  const SkillOutcome again = rig.skills.run(ArmTask{33, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(again.succeeded()) << again.reason << " | " << rig.skills.motionTimings();
  EXPECT_NE(rig.skills.motionTimings().find("1 axis/axes blocked before on this apple tried last"), std::string::npos)
      << rig.skills.motionTimings();
  ASSERT_TRUE(axis_at_seal.has_value());
  EXPECT_LT(axis_at_seal->dot(*first_axis), std::cos(10.0 * kDeg));
}

TEST(ArmSkillsTest, AnAppleLostWhilePullingBackIsCalledAbsentOnlyWhenTheLookAfterFindsItGone) {
  for (const bool fell : {true, false}) {
    Rig rig;
    rig.perception.apples = {kAppleA};
    const CameraPoseModel poses(rig.model, rig.config.world_T_base);
    rig.driver.seals = [&](const core::JointVector6& q) {
      const Eigen::Isometry3d tcp = poses.worldTTcp(q);
      return std::abs((kAppleA - tcp.translation()).norm() - 0.04) <= 0.012;
    };
    // The seal gives way 5 cm out; the apple falls with it, or stays on its stem.
    rig.driver.loses = [&](const core::JointVector6& q) {
      const bool out = (poses.worldTTcp(q).translation() - kAppleA).norm() > 0.09;
      if (out && fell) rig.perception.apples.clear();
      return out;
    };
    const SkillOutcome outcome = rig.skills.run(ArmTask{8, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
    EXPECT_EQ(outcome.result, SkillResult::kFailed) << outcome.reason;
    EXPECT_NE(outcome.reason.find("lost while pulling back"), std::string::npos) << outcome.reason;
    EXPECT_FALSE(outcome.holding_apple);
    // Gone: the coordinator marks the node empty instead of sending the arm back to it.
    EXPECT_EQ(outcome.target_absent, fell) << outcome.reason;
  }
}

// The cup seals on A's skin, within 0.35 rad of the line to its centre.
std::function<bool(const core::JointVector6&)> sealsOnA(const CameraPoseModel& poses) {
  return [&poses](const core::JointVector6& q) {
    const Eigen::Isometry3d tcp = poses.worldTTcp(q);
    const Eigen::Vector3d to_centre = kAppleA - tcp.translation();
    return std::abs(to_centre.norm() - 0.04) <= 0.012 && tcp.linear().col(2).dot(to_centre.normalized()) >= std::cos(0.35);
  };
}

// `task` (an approach to A) run on `rig` with A alone in view: its move to the pre-grasp pose
// (empty when the approach failed).
planning::JointTrajectory preGraspMoveToAAlone(Rig& rig, const CameraPoseModel& poses, const ArmTask& task) {
  rig.perception.apples = {kAppleA};
  rig.driver.seals = sealsOnA(poses);
  if (!rig.skills.run(task).succeeded() || rig.driver.trajectories.empty()) return {};
  return rig.driver.trajectories.front();
}

TEST(ArmSkillsTest, AnApproachGoesRoundTheCoreOfAnAppleInTheCupsWayNotThroughIt) {
  const ArmTask task{6, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08};
  // A alone: where the cup passes half-way to the pre-grasp pose is where the neighbour hangs.
  Rig alone;
  const CameraPoseModel poses(alone.model, alone.config.world_T_base);
  const planning::JointTrajectory to_pre = preGraspMoveToAAlone(alone, poses, task);
  ASSERT_GT(to_pre.duration(), 0.0);
  const Eigen::Vector3d neighbour = poses.worldTTcp(to_pre.sample(0.5 * to_pre.duration()).position).translation();
  ASSERT_GT((neighbour - kAppleA).norm(), 0.1) << "the neighbour would be the target";

  for (const double share : {0.0, 0.5}) {
    ArmConfig config = graspConfig();
    config.grasp.neighbour_core_share = share;
    Rig rig(config);
    rig.perception.apples = {kAppleA, neighbour};
    rig.driver.seals = sealsOnA(poses);
    const SkillOutcome outcome = rig.skills.run(task);
    double nearest = std::numeric_limits<double>::infinity();
    for (const planning::JointTrajectory& t : rig.driver.trajectories) {
      for (int k = 0; k <= 100; ++k) {
        const Eigen::Vector3d tcp = poses.worldTTcp(t.sample(t.duration() * k / 100.0).position).translation();
        nearest = std::min(nearest, (tcp - neighbour).norm());
      }
    }
    if (share == 0.0) {
      EXPECT_LT(nearest, 0.01) << "without cores the cup drives through the neighbour's centre";
    } else {
      EXPECT_TRUE(outcome.succeeded()) << outcome.reason;
      EXPECT_GT(nearest, 0.5 * 0.04) << "the cup passed inside the neighbour's core";
    }
  }
}

// How far `centre` lies from the gripper's cylinder at `tcp` (radius 4 cm, from 16 cm to 1 cm
// behind the tool point, models/ur5/ur5.urdf), less `radius`: < 0 where a sphere there overlaps it.
double gripperClearance(const Eigen::Isometry3d& tcp, const Eigen::Vector3d& centre, double radius) {
  const Eigen::Vector3d z = tcp.linear().col(2);
  const double t = (centre - tcp.translation()).dot(z);
  const double axial = t - std::clamp(t, -0.16, -0.01);
  const double radial = std::max(0.0, (centre - tcp.translation() - t * z).norm() - 0.04);
  return std::hypot(axial, radial) - radius;
}

TEST(ArmSkillsTest, TheMoveToThePreGraspPoseKeepsOutOfTheNeighboursWholeTheLineInOnlyOutOfTheirCores) {
  const ArmTask task{6, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08};
  // A neighbour (4 cm in radius, as the fake measures every apple) beside the gripper where A's
  // own pre-grasp move is 70 % of the way: 4 cm behind the tool point, 7 cm aside.
  Rig alone;
  const CameraPoseModel poses(alone.model, alone.config.world_T_base);
  const planning::JointTrajectory to_pre = preGraspMoveToAAlone(alone, poses, task);
  ASSERT_GT(to_pre.duration(), 0.0);
  const Eigen::Isometry3d passing = poses.worldTTcp(to_pre.sample(0.7 * to_pre.duration()).position);
  const Eigen::Vector3d neighbour = passing.translation() - 0.04 * passing.linear().col(2) - 0.07 * passing.linear().col(0);
  ASSERT_GT((neighbour - kAppleA).norm(), 0.1) << "the neighbour would be the target";

  for (const double whole : {0.0, 1.0}) {
    ArmConfig config = graspConfig();
    config.grasp.neighbour_core_share = 0.5;
    config.grasp.pre_grasp_neighbour_share = whole;
    Rig rig(config);
    rig.perception.apples = {kAppleA, neighbour};
    rig.driver.seals = sealsOnA(poses);
    const SkillOutcome outcome = rig.skills.run(task);
    ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << rig.skills.motionTimings();
    ASSERT_FALSE(rig.driver.trajectories.empty());
    // How near the gripper's cylinder comes to the neighbour's skin on the move to the pre-grasp pose.
    const planning::JointTrajectory& pre = rig.driver.trajectories.front();
    double nearest = std::numeric_limits<double>::infinity();
    for (int k = 0; k <= 200; ++k) {
      nearest = std::min(nearest, gripperClearance(poses.worldTTcp(pre.sample(pre.duration() * k / 200.0).position), neighbour, 0.04));
    }
    if (whole == 0.0) {
      EXPECT_LT(nearest, -0.01) << "round the core alone the cup passes through the neighbour's outer half";
    } else {
      EXPECT_GT(nearest, -0.002) << "the cup passed inside the neighbour";
      EXPECT_NE(rig.skills.motionTimings().find("1 neighbour(s) kept out whole"), std::string::npos) << rig.skills.motionTimings();
    }
  }
}

TEST(ArmSkillsTest, APreGraspPoseAmongTheNeighboursWholeIsReachedRoundTheirCores) {
  ArmConfig config = graspConfig();
  config.grasp.neighbour_core_share = 0.5;
  config.grasp.pre_grasp_neighbour_share = 1.0;
  const ArmTask task{6, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08};
  // A cluster: eight apples 9-16 cm from A's centre on the arm's side, none nearer another than
  // 8 cm. Whole they leave no pre-grasp pose on any line; round their cores one is reached.
  std::vector<Eigen::Vector3d> apples{kAppleA};
  for (const Eigen::Vector3d& offset :
       {Eigen::Vector3d(-0.0429, 0.0985, 0.0320), Eigen::Vector3d(-0.1537, -0.0249, -0.0074), Eigen::Vector3d(-0.0148, 0.1210, -0.0505),
        Eigen::Vector3d(-0.0355, -0.0162, -0.0830), Eigen::Vector3d(-0.0880, 0.0361, -0.1363), Eigen::Vector3d(-0.0857, -0.0679, -0.0447),
        Eigen::Vector3d(-0.0942, -0.1332, 0.0375), Eigen::Vector3d(-0.0173, 0.0862, 0.1438)}) {
    apples.push_back(kAppleA + offset);
  }
  const auto run = [&](const ArmConfig& c, std::string& timings) {
    Rig rig(c);
    const CameraPoseModel poses(rig.model, rig.config.world_T_base);
    rig.perception.apples = apples;
    rig.driver.seals = [&](const core::JointVector6& q) {
      return std::abs((kAppleA - poses.worldTTcp(q).translation()).norm() - 0.04) <= 0.012;
    };
    const SkillOutcome outcome = rig.skills.run(task);
    timings = rig.skills.motionTimings();
    return outcome;
  };
  std::string timings;
  const SkillOutcome outcome = run(config, timings);
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << timings;
  EXPECT_NE(timings.find("8 neighbour(s) kept out whole"), std::string::npos) << timings;
  EXPECT_NE(timings.find("pre-grasp round the neighbours whole refused on every line"), std::string::npos) << timings;
  EXPECT_NE(timings.find("pre-grasp round the neighbours' cores "), std::string::npos) << timings;

  // Kept out whole all the way in, the same apple has no approach.
  ArmConfig whole_only = config;
  whole_only.grasp.neighbour_core_share = 1.0;
  std::string refused_timings;
  EXPECT_FALSE(run(whole_only, refused_timings).succeeded()) << refused_timings;
}

TEST(ArmSkillsTest, AMoveAlongGoesRoundTheApplesTheGraphKnowsButNotRoundTheOneItIsAfter) {
  // A 25 cm move along the row, an apple the graph holds (4 cm in radius) on the cup's way half
  // way along it, out of the camera's sight.
  const auto run = [](double share, const std::vector<KnownApple>& known, std::string& timings) {
    ArmConfig config = graspConfig();
    config.grasp.known_apple_share = share;
    Rig rig(config);
    rig.skills.setKnownApples(known);
    const CameraPoseModel poses(rig.model, rig.config.world_T_base);
    const Eigen::Vector3d start = poses.worldTTcp(rig.config.initial_q).translation();
    const Eigen::Vector3d w1 = start + Eigen::Vector3d(0.0, 0.25, 0.0);
    const SkillOutcome outcome = rig.skills.run(ArmTask{4, SkillKind::kMoveAlong, {w1}, std::nullopt, 0.0});
    timings = rig.skills.motionTimings();
    EXPECT_TRUE(outcome.succeeded()) << outcome.reason << " | " << timings;
    // How near the gripper's cylinder comes to the known apple's skin.
    double nearest = std::numeric_limits<double>::infinity();
    for (const planning::JointTrajectory& t : rig.driver.trajectories) {
      for (int k = 0; k <= 200; ++k) {
        nearest = std::min(nearest, gripperClearance(poses.worldTTcp(t.sample(t.duration() * k / 200.0).position),
                                                     known.front().centre, 0.5 * known.front().diameter_m));
      }
    }
    return nearest;
  };
  Rig probe;
  const CameraPoseModel poses(probe.model, probe.config.world_T_base);
  const Eigen::Isometry3d at_start = poses.worldTTcp(probe.config.initial_q);
  const Eigen::Vector3d half_way = at_start.translation() + Eigen::Vector3d(0.0, 0.125, 0.0) - 0.08 * at_start.linear().col(2);
  const std::vector<KnownApple> known{{half_way, 0.08}};
  std::string timings;
  EXPECT_LT(run(0.0, known, timings), -0.02) << "off, the cup goes through it";
  EXPECT_EQ(timings.find("known apple"), std::string::npos) << timings;
  EXPECT_GT(run(1.0, known, timings), -0.002) << "the cup passed inside the apple the graph holds";
  EXPECT_NE(timings.find("1 known apple(s)"), std::string::npos) << timings;
  // A bad entry is left out, not an obstacle.
  EXPECT_GT(run(1.0, {known.front(), {Eigen::Vector3d(std::nan(""), 0.0, 1.0), 0.08}, {half_way, 0.0}}, timings), -0.002);
  EXPECT_NE(timings.find("1 known apple(s)"), std::string::npos) << timings;
}

TEST(ArmSkillsTest, TheApproachLeavesTheKnownApplesNearItsTargetToItsOwnLooks) {
  ArmConfig config = graspConfig();
  config.grasp.known_apple_share = 1.0;
  Rig rig(config);
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  rig.perception.apples = {kAppleA};
  rig.driver.seals = [&](const core::JointVector6& q) {
    return std::abs((kAppleA - poses.worldTTcp(q).translation()).norm() - 0.04) <= 0.012;
  };
  // The graph's A, 2 cm nearer the camera than the look's, and an apple 10 cm in front of it:
  // the approach's own looks place those. 40 cm off, one its moves keep out of.
  const Eigen::Vector3d towards_camera = (poses.worldTCamera(config.initial_q).translation() - kAppleA).normalized();
  const Eigen::Vector3d front = kAppleA + 0.10 * towards_camera;
  rig.skills.setKnownApples({{kAppleA + 0.02 * towards_camera, 0.08}, {front, 0.08}, {kAppleA + Eigen::Vector3d(0.0, 0.0, 0.4), 0.08}});
  const SkillOutcome outcome = rig.skills.run(ArmTask{6, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << rig.skills.motionTimings();
  EXPECT_NE(rig.skills.motionTimings().find("1 known apple(s)"), std::string::npos) << rig.skills.motionTimings();

  // With no clearance round the target all three are obstacles.
  config.grasp.known_apple_clearance_m = 0.0;
  Rig hemmed(config);
  hemmed.perception.apples = {kAppleA};
  hemmed.driver.seals = rig.driver.seals;
  hemmed.skills.setKnownApples({{kAppleA + 0.02 * towards_camera, 0.08}, {front, 0.08}, {kAppleA + Eigen::Vector3d(0.0, 0.0, 0.4), 0.08}});
  (void)hemmed.skills.run(ArmTask{7, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  EXPECT_NE(hemmed.skills.motionTimings().find("3 known apple(s)"), std::string::npos) << hemmed.skills.motionTimings();
}

TEST(ArmSkillsTest, ApproachCreepsAlongTheAxisUntilTheCupSealsOnASkinDeeperThanLocated) {
  ArmConfig config = graspConfig();
  config.grasp.seal_search_m = 0.03;
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  // The skin lies 1.5 cm deeper than the located 4 cm radius (a pinhole range error): the cup
  // meets it only after creeping 2 cm past the contact pose.
  rig.driver.seals = [&](const core::JointVector6& q) {
    return (poses.worldTTcp(q).translation() - kAppleA).norm() <= 0.04 - 0.015 + 0.002;
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{8, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_NE(outcome.reason.find("2 cm past the located surface"), std::string::npos) << outcome.reason;
  // One slow move that stopped at the seal, not a planned, settled and waited-on step per cm.
  const std::string timings = rig.skills.motionTimings();
  EXPECT_NE(timings.find("feeling for the skin stopped at"), std::string::npos) << timings;
  EXPECT_EQ(timings.find("creep "), std::string::npos) << timings;

  // Without the search the same apple is not sealed.
  Rig strict;
  strict.perception.apples = {kAppleA};
  strict.driver.seals = rig.driver.seals;
  const SkillOutcome refused = strict.skills.run(ArmTask{9, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  EXPECT_EQ(refused.result, SkillResult::kFailed);
  EXPECT_NE(refused.reason.find("did not seal"), std::string::npos) << refused.reason;
}

TEST(ArmSkillsTest, AnAppleThePinholeModelPlacesTooDeepIsFoundAndFeltForFromBeforeItsSurface) {
  // No depth on the apple: every look places it a quarter too deep along the camera ray (8 cm
  // at the pre-grasp pose), beyond the 8 cm gate and far past its skin.
  ArmConfig config = graspConfig();
  config.grasp.seal_search_m = 0.03;
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  rig.perception.pinhole_range_scale = 1.25;
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  double closest = 1.0;
  bool pushed = false;  // the cup went behind the true skin (it would push the apple away)
  rig.driver.seals = [&](const core::JointVector6& q) {
    const double d = (poses.worldTTcp(q).translation() - kAppleA).norm();
    closest = std::min(closest, d);
    pushed = pushed || d < 0.04 - 0.012;
    return std::abs(d - 0.04) <= 0.012;
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{12, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_TRUE(outcome.holding_apple);
  EXPECT_FALSE(pushed) << "the cup came within " << closest << " m of the centre";
  EXPECT_NE(outcome.reason.find("before the located surface (range by the pinhole model)"), std::string::npos)
      << outcome.reason;

}

TEST(ArmSkillsTest, APinholeReLookThatPutsTheAppleDeeperThanTheAimKeepsTheAim) {
  // hil camera_faults: no depth on the apple; the first look places it 5 % too deep, the look
  // from the pre-grasp pose (its box cut by the gripper's tube) 35 % too deep and 4 cm below. The cup must
  // meet the apple on its centre line: aimed where the cut box put it, it comes in 4 cm off.
  ArmConfig config = graspConfig();
  config.grasp.seal_search_m = 0.03;
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  rig.perception.pinhole_range_scale = 1.05;
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const auto range = [&](const core::JointVector6& q) { return (poses.worldTCamera(q).translation() - kAppleA).norm(); };
  ASSERT_GT(range(rig.config.initial_q), 0.35);
  rig.perception.clipped_at = [&](const core::JointVector6& q) { return range(q) < 0.35; };
  rig.perception.clipped_range_scale = 1.35;
  rig.perception.clipped_offset = Eigen::Vector3d(0.0, 0.0, -0.04);
  double worst_angle = 0.0;
  rig.driver.seals = [&](const core::JointVector6& q) {
    const Eigen::Isometry3d tcp = poses.worldTTcp(q);
    const Eigen::Vector3d to_centre = kAppleA - tcp.translation();
    if (std::abs(to_centre.norm() - 0.04) > 0.012) return false;
    const double angle = std::acos(std::clamp(tcp.linear().col(2).dot(to_centre.normalized()), -1.0, 1.0));
    worst_angle = std::max(worst_angle, angle);
    return angle < 0.25;  // the sim's cup seals only near the apple's centre line
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{16, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " (cup up to " << worst_angle << " rad off the centre)";
  EXPECT_TRUE(outcome.holding_apple);
  EXPECT_NE(outcome.reason.find("cm deeper: kept the aim"), std::string::npos) << outcome.reason;

  // A re-look that places it nearer than the aim is taken: the first look 10 % too deep, the
  // near one right.
  Rig nearer(config);
  nearer.perception.apples = {kAppleA};
  nearer.perception.pinhole_range_scale = 1.1;
  nearer.perception.clipped_at = [&](const core::JointVector6& q) { return range(q) < 0.35; };
  nearer.perception.clipped_range_scale = 1.0;
  bool pushed = false;
  nearer.driver.seals = [&](const core::JointVector6& q) {
    const double d = (poses.worldTTcp(q).translation() - kAppleA).norm();
    pushed = pushed || d < 0.04 - 0.012;
    return std::abs(d - 0.04) <= 0.012;
  };
  const SkillOutcome taken = nearer.skills.run(ArmTask{17, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(taken.succeeded()) << taken.reason;
  EXPECT_FALSE(pushed);
  EXPECT_EQ(taken.reason.find("kept the aim"), std::string::npos) << taken.reason;
}

TEST(ArmSkillsTest, ApproachFailsWhenTheCupDoesNotSeal) {
  Rig rig;
  rig.perception.apples = {kAppleA};
  rig.driver.seals = [](const core::JointVector6&) { return false; };
  const SkillOutcome outcome = rig.skills.run(ArmTask{7, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  EXPECT_EQ(outcome.result, SkillResult::kFailed);
  EXPECT_FALSE(outcome.holding_apple);
  EXPECT_NE(outcome.reason.find("seal"), std::string::npos) << outcome.reason;
  ASSERT_FALSE(rig.driver.vacuum_commands.empty());
  EXPECT_FALSE(rig.driver.vacuum_commands.back());  // vacuum off again
}

TEST(ArmSkillsTest, AFailedApproachLeavesTheTreeTheWayTheCupCameInBeforeItReports) {
  Rig rig;
  rig.perception.apples = {kAppleA};
  rig.driver.seals = [](const core::JointVector6&) { return false; };
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const core::JointVector6 node = rig.driver.joints()->position;
  const SkillOutcome outcome = rig.skills.run(ArmTask{7, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_EQ(outcome.result, SkillResult::kFailed);
  // The coordinator reads the approach's own reason; leaving the tree adds nothing to it.
  EXPECT_TRUE(outcome.reason.starts_with("grasp: the cup did not seal")) << outcome.reason;
  // The cup went in to the apple's skin, and came out again to the node it began at, by the
  // straight joint move, before the command ended.
  ASSERT_GE(rig.driver.trajectories.size(), 3u);
  const planning::JointTrajectory& out = rig.driver.trajectories.back();
  EXPECT_LT((poses.worldTTcp(out.segments.front().from).translation() - kAppleA).norm(), 0.1);
  EXPECT_LT((out.segments.back().to - node).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((rig.driver.joints()->position - node).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_NE(rig.skills.motionTimings().find("after the failed approach, back at the node it began from"), std::string::npos)
      << rig.skills.motionTimings();
  // An approach that never left the node has nothing to leave.
  const std::size_t sent = rig.driver.trajectories.size();
  rig.perception.apples.clear();
  const SkillOutcome absent = rig.skills.run(ArmTask{8, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  EXPECT_TRUE(absent.target_absent) << absent.reason;
  EXPECT_EQ(rig.driver.trajectories.size(), sent);
}

TEST(ArmSkillsTest, ApproachCallsATargetTooNarrowForAnAppleAbsentWithoutSwitchingTheVacuumOn) {
  // A leaf edge the detector took for an apple: from the pre-grasp pose depth measures it 1.4 cm across.
  Rig rig;
  rig.perception.apples = {kAppleA};
  rig.perception.diameter_m = 0.014;
  const SkillOutcome outcome = rig.skills.run(ArmTask{10, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.075});
  EXPECT_EQ(outcome.result, SkillResult::kFailed);
  EXPECT_TRUE(outcome.target_absent);
  EXPECT_NE(outcome.reason.find("min_apple_diameter_m"), std::string::npos) << outcome.reason;
  EXPECT_TRUE(rig.driver.vacuum_commands.empty());

  // With the gate off the same target is grasped at.
  ArmConfig config = graspConfig();
  config.grasp.min_apple_diameter_m = 0.0;
  Rig open(config);
  open.perception.apples = {kAppleA};
  open.perception.diameter_m = 0.014;
  open.driver.seals = [](const core::JointVector6&) { return false; };
  const SkillOutcome pressed = open.skills.run(ArmTask{11, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.075});
  EXPECT_FALSE(pressed.target_absent);
  EXPECT_FALSE(open.driver.vacuum_commands.empty());
}

TEST(ArmSkillsTest, AnAppleMissedFromItsNodeIsLookedForAgainAsTheNodeFirstLooked) {
  Rig rig;
  rig.perception.apples = {kAppleA};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  // The scan sees apple A from its first viewpoint; then the arm comes back to that node
  // looking at A, with other joints, and from there a leaf hides A.
  const core::JointVector6 seen_with = rig.config.scan_viewpoints.front();
  const Eigen::Vector3d node = poses.worldTTcp(seen_with).translation();
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  ASSERT_TRUE(rig.skills.run(ArmTask{2, SkillKind::kMoveAlong, {node}, kAppleA, 0.08}).succeeded());
  const core::JointVector6 looking = rig.driver.joints()->position;
  ASSERT_GT((looking - seen_with).cwiseAbs().maxCoeff(), 0.05) << "the look at A must turn the wrist";
  rig.perception.hidden_at = [&](const core::JointVector6& q) {
    return (poses.worldTTcp(q).translation() - node).norm() < 0.01 && (q - seen_with).cwiseAbs().maxCoeff() > 0.02;
  };
  rig.driver.seals = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.06; };
  const SkillOutcome outcome = rig.skills.run(ArmTask{3, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_NE(outcome.reason.find("looked again"), std::string::npos) << outcome.reason;

  // Hidden from every look at the node, it is absent, and the reason says both looks were made.
  Rig hidden;
  hidden.perception.apples = {kAppleA};
  ASSERT_TRUE(hidden.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  ASSERT_TRUE(hidden.skills.run(ArmTask{2, SkillKind::kMoveAlong, {node}, kAppleA, 0.08}).succeeded());
  hidden.perception.hidden_at = [&](const core::JointVector6& q) {
    return (poses.worldTTcp(q).translation() - node).norm() < 0.01;
  };
  const SkillOutcome absent = hidden.skills.run(ArmTask{3, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  EXPECT_TRUE(absent.target_absent) << absent.reason;
  EXPECT_NE(absent.reason.find("looked again"), std::string::npos) << absent.reason;
  // A look again from the same node is no way into the tree: nothing to walk back.
  EXPECT_EQ(hidden.skills.motionTimings().find("after the failed approach"), std::string::npos) << hidden.skills.motionTimings();
  EXPECT_LT((poses.worldTTcp(hidden.driver.joints()->position).translation() - node).norm(), 0.01);
}

TEST(ArmSkillsTest, AnAppleLeavesHideIsApproachedWhereTheGraphHasItAndFeltFor) {
  // Leaves across apple A: its box is where A projects, its depth fits no apple, and the
  // pinhole range of the part in view puts it twice as far as it is, far outside the gate.
  ArmConfig config = graspConfig();
  config.grasp.seal_search_m = 0.03;
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  rig.perception.occluded = [](const Eigen::Vector3d&) { return true; };
  rig.perception.occluded_range_scale = 2.0;
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  bool pushed = false;
  rig.driver.seals = [&](const core::JointVector6& q) {
    const double d = (poses.worldTTcp(q).translation() - kAppleA).norm();
    pushed = pushed || d < 0.04 - 0.012;
    return std::abs(d - 0.04) <= 0.012;
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{13, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_TRUE(outcome.holding_apple);
  EXPECT_FALSE(pushed);
  EXPECT_NE(outcome.reason.find("partly hidden"), std::string::npos) << outcome.reason;

  // A box there that depth places 12 cm nearer is another apple in front: A counts as absent.
  Rig front;
  const Eigen::Vector3d camera = poses.worldTCamera(front.config.initial_q).translation();
  const Eigen::Vector3d nearer = kAppleA - 0.12 * (kAppleA - camera).normalized();
  front.perception.apples = {nearer};
  const SkillOutcome absent = front.skills.run(ArmTask{14, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  EXPECT_EQ(absent.result, SkillResult::kFailed);
  EXPECT_TRUE(absent.target_absent) << absent.reason;
  EXPECT_TRUE(front.driver.vacuum_commands.empty());
}

TEST(ArmSkillsTest, AnAppleOutOfSightAtThePreGraspPoseIsFeltForWhereTheFirstLookHadIt) {
  // Seen from the start, nothing in view 8-12 cm from the skin (a leaf across the lens): the
  // approach keeps the first look's aim and feels for the skin instead of calling it absent.
  ArmConfig config = graspConfig();
  config.grasp.seal_search_m = 0.03;
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const double start_range = (poses.worldTCamera(rig.config.initial_q).translation() - kAppleA).norm();
  ASSERT_GT(start_range, 0.35);
  rig.perception.hidden_at = [&](const core::JointVector6& q) {
    return (poses.worldTCamera(q).translation() - kAppleA).norm() < 0.35;
  };
  rig.driver.seals = [&](const core::JointVector6& q) {
    return std::abs((poses.worldTTcp(q).translation() - kAppleA).norm() - 0.04) <= 0.012;
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{15, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_TRUE(outcome.holding_apple);
  EXPECT_FALSE(outcome.target_absent);
  EXPECT_NE(outcome.reason.find("out of sight at the pre-grasp pose"), std::string::npos) << outcome.reason;
}

TEST(ArmSkillsTest, ScanLeavesOutPartlyHiddenApplesWhosePinholeRangeIsAGuess) {
  const Eigen::Vector3d hidden = kAppleA + Eigen::Vector3d(0.0, 0.12, 0.0);
  const auto count = [](const Rig& rig, perception::PinholeReason reason) {
    int n = 0;
    for (const ViewpointObservation& v : rig.observations) {
      for (const LocatedApple& a : v.frame.apples) n += a.method == perception::LocalizationMethod::kPinhole &&
                                                        a.pinhole_reason == reason ? 1 : 0;
    }
    return n;
  };
  Rig rig;
  rig.perception.apples = {kAppleA, hidden};
  rig.perception.occluded = [&](const Eigen::Vector3d& p) { return (p - hidden).norm() < 1e-9; };
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  ASSERT_FALSE(rig.observations.empty());
  for (const ViewpointObservation& v : rig.observations) {
    ASSERT_EQ(v.frame.apples.size(), 1U);
    EXPECT_LT((v.frame.apples.front().position_world - kAppleA).norm(), 1e-9);
    EXPECT_EQ(v.occluded_left_out, 1);
  }
  // Asked for, they go out as seen.
  ArmConfig config = graspConfig();
  config.detector.publish_occluded_pinhole = true;
  Rig all(config);
  all.perception.apples = {kAppleA, hidden};
  all.perception.occluded = rig.perception.occluded;
  ASSERT_TRUE(all.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  EXPECT_EQ(count(all, perception::PinholeReason::kInconsistentDepth), static_cast<int>(all.observations.size()));
  // An apple placed by the pinhole model for want of depth is published either way.
  Rig holes;
  holes.perception.apples = {kAppleA};
  holes.perception.pinhole_range_scale = 1.1;
  ASSERT_TRUE(holes.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  EXPECT_EQ(count(holes, perception::PinholeReason::kNoDepth), static_cast<int>(holes.observations.size()));
}

TEST(ArmSkillsTest, VerifyEmptyReportsWhetherTheTargetIsStillThere) {
  Rig rig;
  EXPECT_TRUE(rig.skills.run(ArmTask{8, SkillKind::kVerifyEmpty, {}, kAppleA, 0.08}).target_absent);
  rig.perception.apples = {kAppleA + Eigen::Vector3d(0.02, 0.0, 0.0)};
  const SkillOutcome present = rig.skills.run(ArmTask{9, SkillKind::kVerifyEmpty, {}, kAppleA, 0.08});
  EXPECT_TRUE(present.succeeded());
  EXPECT_FALSE(present.target_absent);
}

TEST(ArmSkillsTest, PlaceReleasesOverTheBinAndReturnsToThePoseItLeft) {
  Rig rig;
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  const SkillOutcome outcome = rig.skills.run(ArmTask{10, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_FALSE(rig.driver.gripper()->holding);
  // The straight joint move to bin_q is refused here: out by a detour, back along the same
  // detour segment by segment (free in the world a moment ago), not by a new one.
  ASSERT_GE(rig.driver.trajectories.size(), 2U);
  const planning::JointTrajectory& out = rig.driver.trajectories.front();
  ASSERT_GT(out.segments.size(), 1U);
  ASSERT_EQ(rig.driver.trajectories.size(), 1 + out.segments.size());
  for (std::size_t i = 1; i < rig.driver.trajectories.size(); ++i) {
    EXPECT_LT((rig.driver.trajectories[i].segments.back().to - out.segments[out.segments.size() - i].from).cwiseAbs().maxCoeff(),
              1e-6)
        << "move " << i << " back";
  }
  EXPECT_LT((rig.driver.joints()->position - rig.config.initial_q).cwiseAbs().maxCoeff(), 0.02);
}

TEST(ArmSkillsTest, PlaceAtADropPointReleasesThereWithTheToolAsItWas) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  Rig rig(config);
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const Eigen::Isometry3d before = poses.worldTTcp(rig.config.initial_q);
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  std::optional<Eigen::Isometry3d> released_at;
  rig.driver.on_wait = [&](double) {
    if (!released_at && !rig.driver.vacuum_commands.empty() && !rig.driver.vacuum_commands.back()) {
      released_at = poses.worldTTcp(rig.driver.joints()->position);
    }
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{12, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  ASSERT_TRUE(released_at.has_value()) << "the vacuum was never switched off";
  EXPECT_LT((released_at->translation() - *config.bin_drop_xyz).norm(), 0.01);
  // Only the place changed: a drop point is a short move, not a swing of every joint.
  EXPECT_GT(released_at->linear().col(2).dot(before.linear().col(2)), 0.99);
  EXPECT_FALSE(rig.driver.gripper()->holding);
  EXPECT_LT((rig.driver.joints()->position - rig.config.initial_q).cwiseAbs().maxCoeff(), 0.02);
}

// The skills' checker, rebuilt here: ground only, the config's padding.
planning::ArmCollisionChecker skillsChecker(const core::RobotModel& model, const ArmConfig& config) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.dof());
  planning::WorldObstacles ground;
  ground.ground_plane = true;
  planning::CollisionCheckConfig c;
  c.link_padding_m = config.motion.link_padding_m;
  c.max_step_displacement_m = config.motion.link_padding_m;
  return planning::ArmCollisionChecker(model, config.world_T_base * model.pose(zero, 0, model.linkIndex("base")),
                                       ground, c);
}

/// The skills' view of the world before anything is mapped: the ground and the config's fixed boxes.
planning::ArmCollisionChecker fixedBoxesChecker(const core::RobotModel& model, const ArmConfig& config) {
  planning::WorldObstacles world;
  world.ground_plane = true;
  for (const ArmConfig::FixedBox& b : config.fixed_boxes) {
    planning::ObstacleBox box;
    box.world_T_box.translation() = b.centre;
    box.size = b.size;
    world.boxes.push_back(box);
  }
  planning::CollisionCheckConfig c;
  c.link_padding_m = config.motion.link_padding_m;
  c.max_step_displacement_m = config.motion.link_padding_m;
  return planning::ArmCollisionChecker(
      model, config.world_T_base * model.pose(Eigen::VectorXd::Zero(model.dof()), 0, model.linkIndex("base")), world, c);
}

TEST(ArmSkillsTest, PlaceFoldsInAtThePicksPanTurnsFoldedAndComesBackTheSameWay) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);  // joint 0 is the pick's
  // Stretched out at a pick, 0.7 m from the base, turned 40 deg from the start pose.
  config.initial_q = deg(-49.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  Rig rig(config);
  const core::JointVector6 pick = config.initial_q;
  ASSERT_EQ(skillsChecker(rig.model, config).check(pick), planning::StateValidity::kValid);
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  std::optional<Eigen::Vector3d> released_at;
  rig.driver.on_wait = [&](double) {
    if (!released_at && !rig.driver.vacuum_commands.empty() && !rig.driver.vacuum_commands.back()) {
      released_at = poses.worldTTcp(rig.driver.joints()->position).translation();
    }
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{14, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  ASSERT_TRUE(released_at.has_value()) << "the vacuum was never switched off";
  EXPECT_LT((*released_at - *config.bin_drop_xyz).norm(), 0.01);
  // Fold in, turn to the bin, back to the fold, back to the pick: four moves.
  ASSERT_EQ(rig.driver.trajectories.size(), 4U);
  core::JointVector6 fold = *config.place_fold_q;
  fold[0] = pick[0];
  const planning::JointTrajectory& in = rig.driver.trajectories[0];
  ASSERT_FALSE(in.segments.empty());
  for (const planning::TrajectorySegment& segment : in.segments) {
    // The fold keeps the shoulder pan: the arm comes out the way it reached in, then turns.
    EXPECT_NEAR(segment.from[0], pick[0], 1e-6);
    EXPECT_NEAR(segment.to[0], pick[0], 1e-6);
  }
  EXPECT_LT((in.segments.back().to - fold).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((rig.driver.trajectories[1].segments.front().from - fold).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT((rig.driver.trajectories[2].segments.back().to - fold).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((rig.driver.joints()->position - pick).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_FALSE(rig.driver.gripper()->holding);
}

TEST(ArmSkillsTest, PlaceChecksTheHeldAppleAndKeepsItWhereOnlyTheAppleWouldMeetSomething) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  config.initial_q = deg(-49.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const CameraPoseModel poses(model, config.world_T_base);
  // Where the folded drop puts a held apple (its skin at the TCP, 4.25 cm radius): a twig
  // there, 2 cm across, clear of the cup itself.
  core::JointVector6 fold = *config.place_fold_q;
  fold[0] = config.initial_q[0];
  const Eigen::Vector3d axis = poses.worldTTcp(fold).linear().col(2);
  ArmConfig::FixedBox twig;
  twig.name = "a twig";
  twig.centre = *config.bin_drop_xyz + 0.05 * axis;
  twig.size = Eigen::Vector3d(0.02, 0.02, 0.02);
  config.fixed_boxes = {twig};
  Rig rig(config);
  std::optional<Eigen::Isometry3d> released_at;
  rig.driver.on_wait = [&](double) {
    if (!released_at && !rig.driver.vacuum_commands.empty() && !rig.driver.vacuum_commands.back()) {
      released_at = poses.worldTTcp(rig.driver.joints()->position);
    }
  };
  // Holding an apple: no drop this arm can make keeps the apple off the twig, so PLACE fails
  // and the apple stays in the cup (nothing is let go outside the bin).
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  const SkillOutcome held = rig.skills.run(ArmTask{15, SkillKind::kPlace, {}, std::nullopt, 0.0});
  EXPECT_EQ(held.result, SkillResult::kFailed);
  EXPECT_FALSE(released_at.has_value());
  EXPECT_TRUE(rig.driver.gripper()->holding);
  // With the cup empty the same folded drop is free: the apple is no part of the arm any more.
  rig.driver.setVacuum(false);
  rig.driver.vacuum_commands.clear();
  const SkillOutcome empty = rig.skills.run(ArmTask{16, SkillKind::kPlace, {}, std::nullopt, 0.0});
  EXPECT_NE(empty.reason.find("lost on the way to the bin"), std::string::npos) << empty.reason;
  ASSERT_TRUE(released_at.has_value()) << empty.reason;
  EXPECT_LT((released_at->translation() - *config.bin_drop_xyz).norm(), 0.01);
  EXPECT_GT(released_at->linear().col(2).dot(axis), 0.99);
}


TEST(ArmSkillsTest, PlaceLeavesTheTreeTheWayTheCupCameInAndEndsAtTheNodeTheApproachBegan) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  rig.driver.seals = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.052; };
  const core::JointVector6 node = rig.driver.joints()->position;
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08}).succeeded());
  const core::JointVector6 picked = rig.driver.joints()->position;
  ASSERT_GT((picked - node).cwiseAbs().maxCoeff(), 0.05);
  const std::size_t before = rig.driver.trajectories.size();
  const SkillOutcome outcome = rig.skills.run(ArmTask{2, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  // Straight back to the node first, then the fold.
  ASSERT_GT(rig.driver.trajectories.size(), before + 1);
  const planning::JointTrajectory& out = rig.driver.trajectories[before];
  EXPECT_LT((out.segments.front().from - picked).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT((out.segments.back().to - node).cwiseAbs().maxCoeff(), 1e-6);
  // It ends at the node, not back in the tree where the apple was.
  EXPECT_LT((rig.driver.joints()->position - node).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_NE(outcome.reason.find("at the node the approach began from"), std::string::npos) << outcome.reason;
  EXPECT_FALSE(rig.driver.gripper()->holding);
}

namespace {
// A Grasp arm that picked apple A from a node of its own (not the fold it starts in) and placed
// it with the way back left for the next command.
struct PlacedWithTheWayBackOwed {
  explicit PlacedWithTheWayBackOwed(ArmConfig::PlaceWayBack way, bool turn_from_node = false)
      : rig(config(way, turn_from_node)), poses(rig.model, rig.config.world_T_base) {
    rig.perception.apples = {kAppleA};
    rig.driver.seals = [this](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.052; };
    const Eigen::Vector3d start = poses.worldTTcp(rig.driver.joints()->position).translation();
    node_xyz = start + 0.5 * (kAppleA - start);
    const SkillOutcome to_node = rig.skills.run(ArmTask{1, SkillKind::kMoveAlong, {node_xyz}, kAppleA, 0.08});
    if (!to_node.succeeded()) throw std::runtime_error("to the node: " + to_node.reason);
    node = rig.driver.joints()->position;
    const SkillOutcome grasp = rig.skills.run(ArmTask{2, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
    if (!grasp.succeeded()) throw std::runtime_error("grasp: " + grasp.reason);
    placed = rig.skills.run(ArmTask{3, SkillKind::kPlace, {}, std::nullopt, 0.0});
  }
  static ArmConfig config(ArmConfig::PlaceWayBack way, bool turn_from_node) {
    ArmConfig c = graspConfig();
    c.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
    c.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
    c.place_way_back = way;
    c.place_turn_from_node = turn_from_node;
    return c;
  }
  Rig rig;
  CameraPoseModel poses;
  Eigen::Vector3d node_xyz;
  core::JointVector6 node;
  SkillOutcome placed;
};
}  // namespace

TEST(ArmSkillsTest, APlaceThatLeavesTheWayBackEndsFoldedAndTheNextMoveAlongLeavesStraightFromTheFold) {
  PlacedWithTheWayBackOwed at_once(ArmConfig::PlaceWayBack::kAtOnce);
  ASSERT_TRUE(at_once.placed.succeeded()) << at_once.placed.reason;
  EXPECT_LT((at_once.rig.driver.joints()->position - at_once.node).cwiseAbs().maxCoeff(), 0.02);

  PlacedWithTheWayBackOwed owed(ArmConfig::PlaceWayBack::kWithNextMove);
  ASSERT_TRUE(owed.placed.succeeded()) << owed.placed.reason;
  EXPECT_NE(owed.placed.reason.find("goes with the next command"), std::string::npos) << owed.placed.reason;
  const core::JointVector6 folded = owed.rig.driver.joints()->position;
  for (int j = 1; j < 5; ++j) EXPECT_NEAR(folded[j], (*owed.rig.config.place_fold_q)[j], 0.02) << "joint " << j;
  ASSERT_GT((folded - owed.node).cwiseAbs().maxCoeff(), 0.1) << "the node is the fold: the test shows nothing";
  EXPECT_FALSE(owed.rig.driver.gripper()->holding);
  // Compared with the same PLACE that walked the way back: its own last move went to the node.
  EXPECT_GT(at_once.rig.driver.trajectories.size(), owed.rig.driver.trajectories.size());

  // The next target's leg: one trajectory, from the fold to the waypoint.
  const Eigen::Vector3d next_xyz = owed.node_xyz + Eigen::Vector3d(0.0, 0.0, -0.05);
  const std::size_t before = owed.rig.driver.trajectories.size();
  const SkillOutcome moved = owed.rig.skills.run(ArmTask{4, SkillKind::kMoveAlong, {next_xyz}, kAppleA, 0.08});
  ASSERT_TRUE(moved.succeeded()) << moved.reason;
  ASSERT_EQ(owed.rig.driver.trajectories.size(), before + 1);
  const planning::JointTrajectory& leg = owed.rig.driver.trajectories.back();
  EXPECT_LT((leg.segments.front().from - folded).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT((owed.poses.worldTTcp(owed.rig.driver.joints()->position).translation() - next_xyz).norm(), 0.01);
  EXPECT_NE(owed.rig.skills.motionTimings().find("from the fold to waypoint 1/1"), std::string::npos)
      << owed.rig.skills.motionTimings();
  // The owed way is used up: a second MOVE_ALONG plans from where the arm stands.
  const SkillOutcome again = owed.rig.skills.run(ArmTask{5, SkillKind::kMoveAlong, {owed.node_xyz}, kAppleA, 0.08});
  ASSERT_TRUE(again.succeeded()) << again.reason;
  EXPECT_EQ(owed.rig.skills.motionTimings().find("fold"), std::string::npos) << owed.rig.skills.motionTimings();
}

TEST(ArmSkillsTest, AnyOtherCommandAfterAPlaceThatLeftTheWayBackWalksItFirst) {
  PlacedWithTheWayBackOwed owed(ArmConfig::PlaceWayBack::kWithNextMove);
  ASSERT_TRUE(owed.placed.succeeded()) << owed.placed.reason;
  const std::size_t before = owed.rig.driver.trajectories.size();
  const SkillOutcome scanned = owed.rig.skills.run(ArmTask{4, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_TRUE(scanned.succeeded()) << scanned.reason;
  ASSERT_GT(owed.rig.driver.trajectories.size(), before);
  // The scan's first move begins at the node: the way back was walked before its viewpoints.
  EXPECT_LT((owed.rig.driver.trajectories[before].segments.back().to - owed.node).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(ArmSkillsTest, APlaceThatEndsOverTheBinLeavesTheTurnToTheFoldToo) {
  PlacedWithTheWayBackOwed folded(ArmConfig::PlaceWayBack::kWithNextMove);
  ASSERT_TRUE(folded.placed.succeeded()) << folded.placed.reason;
  PlacedWithTheWayBackOwed over_bin(ArmConfig::PlaceWayBack::kFromTheBin);
  ASSERT_TRUE(over_bin.placed.succeeded()) << over_bin.placed.reason;
  EXPECT_NE(over_bin.placed.reason.find("left over it at"), std::string::npos) << over_bin.placed.reason;
  EXPECT_FALSE(over_bin.rig.driver.gripper()->holding);
  // It stands where it released: the TCP at the drop point, not at the fold.
  const core::JointVector6 at_bin = over_bin.rig.driver.joints()->position;
  EXPECT_LT((over_bin.poses.worldTTcp(at_bin).translation() - *over_bin.rig.config.bin_drop_xyz).norm(), 0.02);
  EXPECT_GT((at_bin - folded.rig.driver.joints()->position).cwiseAbs().maxCoeff(), 0.1);
  // The same PLACE, one move fewer: the turn back to the fold.
  EXPECT_EQ(over_bin.rig.driver.trajectories.size() + 1, folded.rig.driver.trajectories.size());

  // The next target's leg: one trajectory, from the bin to the waypoint.
  const Eigen::Vector3d next_xyz = over_bin.node_xyz + Eigen::Vector3d(0.0, 0.0, -0.05);
  const std::size_t before = over_bin.rig.driver.trajectories.size();
  const SkillOutcome moved = over_bin.rig.skills.run(ArmTask{4, SkillKind::kMoveAlong, {next_xyz}, kAppleA, 0.08});
  ASSERT_TRUE(moved.succeeded()) << moved.reason;
  ASSERT_EQ(over_bin.rig.driver.trajectories.size(), before + 1) << over_bin.rig.skills.motionTimings();
  EXPECT_LT((over_bin.rig.driver.trajectories.back().segments.front().from - at_bin).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT((over_bin.poses.worldTTcp(over_bin.rig.driver.joints()->position).translation() - next_xyz).norm(), 0.01);
  EXPECT_NE(over_bin.rig.skills.motionTimings().find("from the bin to waypoint 1/1"), std::string::npos)
      << over_bin.rig.skills.motionTimings();
}

TEST(ArmSkillsTest, AnyOtherCommandAfterAPlaceThatEndedOverTheBinTurnsToTheFoldThenWalksIn) {
  PlacedWithTheWayBackOwed folded(ArmConfig::PlaceWayBack::kWithNextMove);
  ASSERT_TRUE(folded.placed.succeeded()) << folded.placed.reason;
  const core::JointVector6 fold = folded.rig.driver.joints()->position;
  PlacedWithTheWayBackOwed over_bin(ArmConfig::PlaceWayBack::kFromTheBin);
  ASSERT_TRUE(over_bin.placed.succeeded()) << over_bin.placed.reason;
  const std::size_t before = over_bin.rig.driver.trajectories.size();
  const SkillOutcome scanned = over_bin.rig.skills.run(ArmTask{4, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_TRUE(scanned.succeeded()) << scanned.reason;
  ASSERT_GT(over_bin.rig.driver.trajectories.size(), before + 1);
  // To the fold first, then into the node, before the scan's viewpoints.
  EXPECT_LT((over_bin.rig.driver.trajectories[before].segments.back().to - fold).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((over_bin.rig.driver.trajectories[before + 1].segments.back().to - over_bin.node).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(ArmSkillsTest, APlaceBackAtTheNodeTurnsToTheBinInOneMoveAndComesBackByItReversed) {
  PlacedWithTheWayBackOwed folded(ArmConfig::PlaceWayBack::kFromTheBin);
  ASSERT_TRUE(folded.placed.succeeded()) << folded.placed.reason;
  PlacedWithTheWayBackOwed direct(ArmConfig::PlaceWayBack::kFromTheBin, true);
  ASSERT_TRUE(direct.placed.succeeded()) << direct.placed.reason;
  const std::string timings = direct.rig.skills.motionTimings();
  EXPECT_NE(timings.find("straight from the node to the bin drop point"), std::string::npos) << timings;
  EXPECT_EQ(timings.find("folding in"), std::string::npos) << timings;
  // The fold and the turn in one move.
  EXPECT_EQ(direct.rig.driver.trajectories.size() + 1, folded.rig.driver.trajectories.size());
  // Over the bin with the cup as the fold's turn has it.
  const Eigen::Isometry3d there = direct.poses.worldTTcp(direct.rig.driver.joints()->position);
  const Eigen::Isometry3d as_folded = folded.poses.worldTTcp(folded.rig.driver.joints()->position);
  EXPECT_LT((there.translation() - *direct.rig.config.bin_drop_xyz).norm(), 0.02);
  EXPECT_LT(Eigen::AngleAxisd(there.linear().transpose() * as_folded.linear()).angle(), 0.05);
  EXPECT_FALSE(direct.rig.driver.gripper()->holding);
  EXPECT_NE(direct.placed.reason.find("the way back to the node the approach began from (1 move(s))"), std::string::npos)
      << direct.placed.reason;
  // Any command but a MOVE_ALONG walks back first: by the move out reversed, straight into the node.
  const std::size_t before = direct.rig.driver.trajectories.size();
  const core::JointVector6 over_the_bin = direct.rig.driver.joints()->position;
  ASSERT_TRUE(direct.rig.skills.run(ArmTask{4, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  ASSERT_GT(direct.rig.driver.trajectories.size(), before);
  const auto& back = direct.rig.driver.trajectories[before];
  EXPECT_LT((back.segments.front().from - over_the_bin).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT((back.segments.back().to - direct.node).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(back.segments.size(), 1U) << "one straight move";
  // with_next_move too ends over the bin then, and says so: there was no fold to turn back to.
  PlacedWithTheWayBackOwed next_move(ArmConfig::PlaceWayBack::kWithNextMove, true);
  ASSERT_TRUE(next_move.placed.succeeded()) << next_move.placed.reason;
  EXPECT_NE(next_move.placed.reason.find("left over it at"), std::string::npos) << next_move.placed.reason;
  EXPECT_LT((next_move.poses.worldTTcp(next_move.rig.driver.joints()->position).translation() -
             *next_move.rig.config.bin_drop_xyz).norm(), 0.02);
}

TEST(ArmSkillsTest, APlaceWhoseStraightWayOutMeetsWhatTheApproachWentRoundLeavesByTheApproachsOwnMoves) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  const core::JointVector6 node = config.initial_q;
  const auto seals = [](const CameraPoseModel& poses) {
    return [&poses](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.052; };
  };
  // Where the pick leaves the arm with nothing in the way.
  core::JointVector6 picked;
  {
    Rig free_rig(config);
    free_rig.perception.apples = {kAppleA};
    const CameraPoseModel poses(free_rig.model, free_rig.config.world_T_base);
    free_rig.driver.seals = seals(poses);
    ASSERT_TRUE(free_rig.skills.run(ArmTask{1, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08}).succeeded());
    picked = free_rig.driver.joints()->position;
  }
  // A post where the camera passes part-way along the straight joint move between the node and
  // there: the approach goes round it, the straight way out would meet it. Going round it may
  // leave the arm at another pick pose (another line, the wrist turned otherwise), whose straight
  // way out misses the post: the first post, of a few along the way out of the picks seen, whose
  // straight way out from the pick the arm made with it in place passes the camera through it.
  const CameraPoseModel poses(core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf")), config.world_T_base);
  const auto camera_meets = [&](const core::JointVector6& from, const Eigen::Vector3d& centre) {
    for (double f = 0.0; f <= 1.0; f += 0.01) {
      // The camera's own body is ~4 cm across: within 3 cm of the 3 cm post's centre it is in it.
      if ((poses.worldTCamera(from + f * (node - from)).translation() - centre).norm() < 0.03) return true;
    }
    return false;
  };
  std::unique_ptr<Rig> placed_rig;
  std::vector<core::JointVector6> picks{picked};
  for (std::size_t k = 0; k < picks.size() && k < 3 && !placed_rig; ++k) {
    for (const double along : {0.5, 0.4, 0.6, 0.3, 0.7}) {
      ArmConfig::FixedBox post;
      post.name = "a post";
      post.centre = poses.worldTCamera(picks[k] + along * (node - picks[k])).translation();
      post.size = Eigen::Vector3d(0.03, 0.03, 0.03);
      if ((post.centre - kAppleA).norm() < 0.1) continue;
      ArmConfig with_post = config;
      with_post.fixed_boxes.push_back(post);
      auto candidate = std::make_unique<Rig>(with_post);
      candidate->perception.apples = {kAppleA};
      candidate->driver.seals = seals(poses);
      if (!candidate->skills.run(ArmTask{1, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08}).succeeded()) continue;
      const core::JointVector6 there = candidate->driver.joints()->position;
      if (camera_meets(there, post.centre)) {
        placed_rig = std::move(candidate);
        break;
      }
      picks.push_back(there);
    }
  }
  ASSERT_NE(placed_rig, nullptr) << "no post that the approach goes round and the straight way out meets";
  Rig& rig = *placed_rig;
  const std::size_t before = rig.driver.trajectories.size();
  const SkillOutcome outcome = rig.skills.run(ArmTask{2, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  // Out through the approach's own waypoints (the first move ends short of the node), to the
  // node, and back there at the end.
  ASSERT_GT(rig.driver.trajectories.size(), before + 2);
  EXPECT_GT((rig.driver.trajectories[before].segments.back().to - node).cwiseAbs().maxCoeff(), 0.02);
  const bool reached_node_first = std::any_of(
      rig.driver.trajectories.begin() + static_cast<std::ptrdiff_t>(before),
      rig.driver.trajectories.end() - 1,
      [&](const planning::JointTrajectory& t) { return (t.segments.back().to - node).cwiseAbs().maxCoeff() < 1e-6; });
  EXPECT_TRUE(reached_node_first);
  EXPECT_NE(outcome.reason.find("at the node the approach began from"), std::string::npos) << outcome.reason;
  EXPECT_LT((rig.driver.joints()->position - node).cwiseAbs().maxCoeff(), 0.02);
}

TEST(ArmSkillsTest, PlaceFoldsWithEveryJointTheShortWayRound) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  // The pick left wrist 3 a whole turn from the fold's -90 deg.
  config.initial_q = deg(-49.2, -45.0, 35.0, 10.0, -179.2, 270.0);
  Rig rig(config);
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  const SkillOutcome outcome = rig.skills.run(ArmTask{17, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  ASSERT_FALSE(rig.driver.trajectories.empty());
  const core::JointVector6 folded = rig.driver.trajectories.front().segments.back().to;
  EXPECT_NEAR(folded[5], config.initial_q[5], 1e-9) << "wrist 3 turned a whole turn for nothing";
  for (int j = 1; j < 5; ++j) EXPECT_NEAR(folded[j], (*config.place_fold_q)[j], 1e-9) << "joint " << j;
  EXPECT_LT((folded - config.initial_q).cwiseAbs().maxCoeff(), kPi);
}

TEST(ArmSkillsTest, AFoldWhoseElbowMeetsABranchOverThePedestalIsMadeLeanedAndTheTurnStaysFolded) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  config.initial_q = deg(-49.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  const core::JointVector6 pick = config.initial_q;
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  // A branch where every upright way into the fold puts the elbow (orchard_row seed 14).
  const std::vector<core::JointVector6> upright = foldPostures(*config.place_fold_q, pick, model);
  ArmConfig::FixedBox branch;
  branch.name = "a branch";
  branch.centre = config.world_T_base * model.pose(upright.front(), "forearm_link", "base").translation();
  branch.size = Eigen::Vector3d(0.04, 0.04, 0.04);
  config.fixed_boxes = {branch};
  {
    const planning::ArmCollisionChecker checker = fixedBoxesChecker(model, config);
    ASSERT_EQ(checker.check(pick), planning::StateValidity::kValid);
    for (const core::JointVector6& p : upright) ASSERT_NE(checker.check(p), planning::StateValidity::kValid);
  }
  const auto place = [&](const std::vector<double>& leans) {
    ArmConfig with = config;
    with.place_fold_leans = leans;
    auto rig = std::make_unique<Rig>(with);
    rig->driver.seals = [](const core::JointVector6&) { return true; };
    rig->driver.setVacuum(true);
    const SkillOutcome outcome = rig->skills.run(ArmTask{17, SkillKind::kPlace, {}, std::nullopt, 0.0});
    return std::make_pair(std::move(rig), outcome);
  };
  const auto [rig, outcome] = place(config.place_fold_leans);
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_EQ(outcome.reason.find("turned unfolded"), std::string::npos) << outcome.reason;
  ASSERT_FALSE(rig->driver.trajectories.empty());
  // Folded leaned back 15 deg, the first lean: the elbow 0.11 m off the branch.
  const core::JointVector6 folded = rig->driver.trajectories.front().segments.back().to;
  EXPECT_NEAR(folded[1], upright.front()[1] + 15.0 * kDeg, 1e-9);
  EXPECT_NEAR(folded[2], upright.front()[2] - 15.0 * kDeg, 1e-9);
  EXPECT_LT((rig->driver.joints()->position - pick).cwiseAbs().maxCoeff(), 0.02);
  // Without leans the fold is refused and the arm turns stretched out.
  const auto [unleaned_rig, unleaned] = place({});
  EXPECT_NE(unleaned.reason.find("turned unfolded"), std::string::npos) << unleaned.reason;
}

TEST(ArmSkillsTest, AFoldWithNoStraightWayInFreeIsReachedByADetourAndTheTurnStaysFolded) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  config.place_fold_leans.clear();
  // Stretched out at a pick the arm started at: there is no trail to step back along.
  config.initial_q = deg(-49.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  const core::JointVector6 pick = config.initial_q;
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const CameraPoseModel poses(model, config.world_T_base);
  // A small post where the cup passes 70 % of the way along each straight way into the fold.
  const std::vector<core::JointVector6> ways = foldPostures(*config.place_fold_q, pick, model);
  for (const core::JointVector6& p : ways) {
    ArmConfig::FixedBox post;
    post.name = "a post";
    post.centre = poses.worldTTcp(pick + 0.7 * (p - pick)).translation();
    post.size = Eigen::Vector3d(0.03, 0.03, 0.03);
    config.fixed_boxes.push_back(post);
  }
  {
    const planning::ArmCollisionChecker checker = fixedBoxesChecker(model, config);
    ASSERT_EQ(checker.check(ways.front()), planning::StateValidity::kValid);
    for (const core::JointVector6& p : ways) ASSERT_FALSE(checker.checkMotion(pick, p).valid);
  }
  Rig rig(config);
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  const SkillOutcome outcome = rig.skills.run(ArmTask{17, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_EQ(outcome.reason.find("turned unfolded"), std::string::npos) << outcome.reason;
  // Out: the detour into the fold, the folded turn; in: to the fold, then the detour reversed.
  ASSERT_GE(rig.driver.trajectories.size(), 3U);
  const auto& into_fold = rig.driver.trajectories.front();
  EXPECT_GT(into_fold.segments.size(), 1U) << "a detour, not the straight move";
  EXPECT_LT((into_fold.segments.back().to - ways.front()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((rig.driver.trajectories[1].segments.front().from - ways.front()).cwiseAbs().maxCoeff(), 0.02)
      << "the turn to the bin starts folded";
  EXPECT_LT((rig.driver.joints()->position - pick).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_FALSE(rig.driver.gripper()->holding);
}

TEST(ArmSkillsFoldTest, PosturesAreTheShortWayThenAWristTheLongWayThenAsConfigured) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const core::JointVector6 fold = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  const core::JointVector6 pick = deg(-49.2, -50.0, 77.5, -100.0, -126.4, 270.0);
  const std::vector<core::JointVector6> postures = foldPostures(fold, pick, model);
  ASSERT_EQ(postures.size(), 5U);
  for (const core::JointVector6& p : postures) EXPECT_NEAR(p[0], pick[0], 1e-12) << "the pick's pan is kept";
  const core::JointVector6& short_way = postures[0];
  for (int j = 1; j < 6; ++j) EXPECT_LE(std::abs(short_way[j] - pick[j]), kPi + 1e-9) << "joint " << j;
  EXPECT_NEAR(short_way[5], 270.0 * kDeg, 1e-9);
  // Wrist 1 stands at -100 deg, the fold's at 9.7: the long way ends at -350.3.
  EXPECT_NEAR(postures[1][3], -350.3 * kDeg, 1e-9);
  EXPECT_NEAR(postures[1][4], short_way[4], 1e-12);
  // Wrist 2 stands at -126.4, the fold's at -179.2: the long way ends at 180.8.
  EXPECT_NEAR(postures[2][4], 180.8 * kDeg, 1e-9);
  EXPECT_NEAR(postures[2][3], short_way[3], 1e-12);
  EXPECT_NEAR(postures[3][3], postures[1][3], 1e-12);
  EXPECT_NEAR(postures[3][4], postures[2][4], 1e-12);
  core::JointVector6 configured = fold;
  configured[0] = pick[0];
  EXPECT_LT((postures[4] - configured).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(ArmSkillsFoldTest, LeanedPosturesFollowWithTheForearmAndTheToolAsTheyWere) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const core::JointVector6 fold = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  const core::JointVector6 pick = deg(-49.2, -50.0, 77.5, -100.0, -126.4, 270.0);
  const std::vector<core::JointVector6> upright = foldPostures(fold, pick, model);
  const std::vector<double> leans = {15.0 * kDeg, 30.0 * kDeg, -15.0 * kDeg};
  const std::vector<core::JointVector6> postures = foldPostures(fold, pick, model, leans);
  ASSERT_EQ(upright.size(), 5U);
  ASSERT_EQ(postures.size(), 4 * upright.size());
  for (std::size_t i = 0; i < upright.size(); ++i) EXPECT_LT((postures[i] - upright[i]).cwiseAbs().maxCoeff(), 1e-12) << i;
  for (std::size_t l = 0; l < leans.size(); ++l) {
    for (std::size_t i = 0; i < upright.size(); ++i) {
      const core::JointVector6& leaned = postures[(l + 1) * upright.size() + i];
      const core::JointVector6& base = upright[i];
      EXPECT_NEAR(leaned[1], base[1] + leans[l], 1e-12);
      EXPECT_NEAR(leaned[2], base[2] - leans[l], 1e-12);
      for (const int j : {0, 3, 4, 5}) EXPECT_NEAR(leaned[j], base[j], 1e-12) << "joint " << j;
      // The tool points as it did: the apple hangs the same way.
      const Eigen::Isometry3d tool = model.pose(leaned, "tcp", "base");
      const Eigen::Isometry3d as_folded = model.pose(base, "tcp", "base");
      EXPECT_LT((tool.linear() - as_folded.linear()).norm(), 1e-9);
      // The elbow swings about the shoulder: 2 * 0.425 m * sin(lean / 2) from where it was.
      const double moved = (model.pose(leaned, "forearm_link", "base").translation() -
                            model.pose(base, "forearm_link", "base").translation()).norm();
      EXPECT_NEAR(moved, 2.0 * 0.425 * std::sin(std::abs(leans[l]) / 2.0), 2e-3);
    }
  }
}

TEST(ArmSkillsFoldTest, TheDropTurnsTheToolAsThePanAloneWould) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const ArmConfig config = graspConfig();
  const CameraPoseModel poses(model, config.world_T_base);
  const core::JointVector6 folded = deg(-20.0, -113.6, 103.9, -62.8, -126.4, 270.0);
  for (const double pan_deg : {-95.0, -40.0, 30.0}) {
    core::JointVector6 turned = folded;
    turned[0] = pan_deg * kDeg;
    const Eigen::Isometry3d there = poses.worldTTcp(turned);
    const Eigen::Isometry3d drop = turnedWithThePan(poses.worldTTcp(folded), there.translation(), config.world_T_base);
    EXPECT_LT((drop.translation() - there.translation()).norm(), 1e-12);
    EXPECT_LT((drop.linear() - there.linear()).norm(), 1e-9) << "pan " << pan_deg << " deg";
  }
  // A drop further out or lower keeps the turned orientation: the rest of the arm only reaches.
  core::JointVector6 turned = folded;
  turned[0] = -95.0 * kDeg;
  const Eigen::Vector3d lower = poses.worldTTcp(turned).translation() + Eigen::Vector3d(0.0, 0.0, -0.2);
  EXPECT_LT((turnedWithThePan(poses.worldTTcp(folded), lower, config.world_T_base).linear() - poses.worldTTcp(turned).linear()).norm(), 1e-9);
}

TEST(ArmSkillsFoldTest, SomePostureFoldsFreeFromNearlyEveryPickWhereTheConfiguredOneOftenMeetsTheWrist) {
  // Random valid picks in front of the Grasp arm (ground only): the straight move into the
  // configured fold self-collides from about two in five; one of foldPostures' is free from
  // nearly all (8,000 draws: 61 % and 96 %).
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const ArmConfig config = graspConfig();
  const planning::ArmCollisionChecker checker = skillsChecker(model, config);
  const core::JointVector6 fold = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int valid = 0;
  int configured_free = 0;
  int some_free = 0;
  for (int k = 0; k < 700; ++k) {
    const core::JointVector6 pick = deg(60.0 * u(rng), -45.0 + 40.0 * u(rng), 35.0 + 60.0 * u(rng), 10.0 + 170.0 * u(rng),
                                        -179.2 + 120.0 * u(rng), -90.0 + 100.0 * u(rng));
    if (checker.check(pick) != planning::StateValidity::kValid) continue;
    ++valid;
    const auto free = [&](const core::JointVector6& p) {
      return checker.check(p) == planning::StateValidity::kValid && checker.checkMotion(pick, p).valid;
    };
    const std::vector<core::JointVector6> postures = foldPostures(fold, pick, model);
    if (free(postures.back())) ++configured_free;
    if (std::any_of(postures.begin(), postures.end(), free)) ++some_free;
  }
  ASSERT_GT(valid, 300);
  EXPECT_LT(configured_free, 0.75 * valid) << "the configured fold alone: " << configured_free << " of " << valid;
  EXPECT_GT(some_free, 0.9 * valid) << some_free << " of " << valid;
}

TEST(ArmSkillsTest, AFoldRefusedWhereThePickWasIsTriedAgainAfterAStepBackAlongTheTrail) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  config.place_fold_leans.clear();  // the posts below stand on the upright folds only
  // The scan reaches out to W1, then turns further to W2, where the pick is.
  const core::JointVector6 w1 = deg(-89.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  const core::JointVector6 w2 = deg(-29.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  config.scan_viewpoints = {w1, w2};
  // A post on the way of the fold at W2's pan (where the cup passes 70 % of the way in), clear
  // of the fold at W1's pan and of the moves between W1 and W2.
  core::JointVector6 fold_at_w2 = *config.place_fold_q;
  fold_at_w2[0] = w2[0];
  core::JointVector6 fold_at_w1 = *config.place_fold_q;
  fold_at_w1[0] = w1[0];
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const CameraPoseModel poses(model, config.world_T_base);
  ArmConfig::FixedBox post;
  post.name = "a post";
  post.centre = poses.worldTTcp(w2 + 0.7 * (fold_at_w2 - w2)).translation();
  post.size = Eigen::Vector3d(0.03, 0.03, 0.03);
  config.fixed_boxes = {post};
  {
    const planning::ArmCollisionChecker checker = fixedBoxesChecker(model, config);
    ASSERT_FALSE(checker.checkMotion(w2, fold_at_w2).valid);
    ASSERT_TRUE(checker.checkMotion(w1, fold_at_w1).valid);
    ASSERT_TRUE(checker.checkMotion(w2, w1).valid);
    ASSERT_TRUE(checker.checkMotion(w1, w2).valid);
  }
  Rig rig(config);
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  ASSERT_LT((rig.driver.joints()->position - w2).cwiseAbs().maxCoeff(), 0.02);
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  const std::size_t before = rig.driver.trajectories.size();
  const SkillOutcome outcome = rig.skills.run(ArmTask{2, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  // Back to W1, fold there, turn, back to the fold, to W1, to W2.
  ASSERT_EQ(rig.driver.trajectories.size(), before + 6U);
  EXPECT_LT((rig.driver.trajectories[before].segments.back().to - w1).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((rig.driver.trajectories[before + 1].segments.back().to - fold_at_w1).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_NE(outcome.reason.find("backed out 1 step"), std::string::npos) << outcome.reason;
  EXPECT_LT((rig.driver.joints()->position - w2).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_FALSE(rig.driver.gripper()->holding);
}

TEST(ArmSkillsTest, APlaceThatSteppedBackSeveralPointsComesBackInByTheStraightMovesTheCheckerPasses) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  config.place_fold_q = deg(0.0, -113.6, 103.9, 9.7, -179.2, -90.0);
  config.place_fold_leans.clear();  // the posts below stand on the upright folds only
  // The arm stands reached out at W0, the scan turns it to W1, then to W2, where the pick is.
  const core::JointVector6 w0 = deg(-119.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  const core::JointVector6 w1 = deg(-59.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  const core::JointVector6 w2 = deg(-29.2, -45.0, 35.0, 10.0, -179.2, -90.0);
  config.initial_q = w0;
  config.scan_viewpoints = {w0, w1, w2};
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const CameraPoseModel poses(model, config.world_T_base);
  // Posts on the folds at W2's and W1's pans; the fold at W0's pan is free.
  for (const core::JointVector6& w : {w2, w1}) {
    core::JointVector6 fold = *config.place_fold_q;
    fold[0] = w[0];
    ArmConfig::FixedBox post;
    post.name = "a post";
    post.centre = poses.worldTTcp(w + 0.7 * (fold - w)).translation();
    post.size = Eigen::Vector3d(0.03, 0.03, 0.03);
    config.fixed_boxes.push_back(post);
  }
  Rig rig(config);
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  ASSERT_LT((rig.driver.joints()->position - w2).cwiseAbs().maxCoeff(), 0.02);
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  const std::size_t before = rig.driver.trajectories.size();
  const SkillOutcome outcome = rig.skills.run(ArmTask{2, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_NE(outcome.reason.find("backed out 2 step(s)"), std::string::npos) << outcome.reason;
  EXPECT_NE(outcome.reason.find("1 of them skipped on the way in"), std::string::npos) << outcome.reason;
  // Out: to W1, to W0, fold, turn. In: to the fold, to W0, then W0 -> W2 in one move.
  ASSERT_EQ(rig.driver.trajectories.size(), before + 7U);
  const auto& last = rig.driver.trajectories.back();
  EXPECT_LT((last.segments.front().from - w0).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT((last.segments.back().to - w2).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((rig.driver.joints()->position - w2).cwiseAbs().maxCoeff(), 0.02);
}

TEST(ArmSkillsTest, AnAppleLostOnTheWayToTheBinIsAFailedPlaceAndTheArmStillComesBack) {
  ArmConfig config = graspConfig();
  config.bin_drop_xyz = Eigen::Vector3d(-0.385, -0.72, 1.20);
  Rig rig(config);
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  ASSERT_TRUE(rig.driver.gripper()->holding);
  // Knocked off the cup half way to the bin (a branch the held apple met).
  rig.driver.loses = [&](const core::JointVector6& q) { return poses.worldTTcp(q).translation().y() < -0.4; };
  const SkillOutcome outcome = rig.skills.run(ArmTask{13, SkillKind::kPlace, {}, std::nullopt, 0.0});
  EXPECT_EQ(outcome.result, SkillResult::kFailed);
  EXPECT_NE(outcome.reason.find("lost on the way to the bin"), std::string::npos) << outcome.reason;
  EXPECT_LT((rig.driver.joints()->position - rig.config.initial_q).cwiseAbs().maxCoeff(), 0.02);
  ASSERT_FALSE(rig.driver.vacuum_commands.empty());
  EXPECT_FALSE(rig.driver.vacuum_commands.back());
}

TEST(ArmSkillsTest, RetreatBacksAwayAlongTheToolAxis) {
  Rig rig;
  const CameraPoseModel poses(rig.model, rig.config.world_T_base);
  const Eigen::Isometry3d before = poses.worldTTcp(rig.config.initial_q);
  const SkillOutcome outcome = rig.skills.run(ArmTask{11, SkillKind::kRetreat, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  const Eigen::Vector3d moved = poses.worldTTcp(rig.driver.joints()->position).translation() - before.translation();
  EXPECT_NEAR(moved.dot(-before.linear().col(2)), rig.config.grasp.retreat_m, 0.01);
}

TEST(ArmSkillsTest, AMoveStoppedShortByAnUnknownObstacleFailsAsBlockedAndStopsPushing) {
  Rig rig;
  const core::JointVector6 start = rig.driver.joints()->position;
  const core::JointVector6 goal = rig.config.scan_viewpoints[1];
  ASSERT_GT((goal - start).cwiseAbs().maxCoeff(), 0.15);  // far enough to be stopped > 0.1 rad short
  const int joint = [&] {
    Eigen::Index j = 0;
    (goal - start).cwiseAbs().maxCoeff(&j);
    return static_cast<int>(j);
  }();
  // A branch a fifth of the way: the joint cannot pass it.
  const double wall = start[joint] + (goal[joint] - start[joint]) / 5.0;
  const double direction = goal[joint] > start[joint] ? 1.0 : -1.0;
  rig.driver.blocks = [&](const core::JointVector6& q) { return direction * (q[joint] - wall) > 0.0; };
  const int holds_before = rig.driver.holds;
  const SkillOutcome outcome = rig.skills.run(ArmTask{13, SkillKind::kScan, {}, std::nullopt, 0.0});
  // The scan goes on past an unreachable viewpoint; the blocked one is named in the reason.
  const std::size_t blocked = outcome.reason.find("blocked: the arm stopped");
  ASSERT_NE(blocked, std::string::npos) << outcome.reason;
  EXPECT_GT(rig.driver.holds, holds_before);  // it stopped pushing into the obstacle
  // Half a second after it stood still, not after the trajectory and the settle timeout ran out.
  const std::size_t after = outcome.reason.find(" after ", blocked);
  ASSERT_NE(after, std::string::npos) << outcome.reason;
  EXPECT_LT(std::stod(outcome.reason.substr(after + 7)), rig.config.motion.settle_timeout_s) << outcome.reason;
}

TEST(ArmSkillsTest, AbortStopsTheArmMidMoveAndEndsAborted) {
  Rig rig;
  rig.driver.on_wait = [&](double t) {
    if (t > 0.3) rig.skills.requestAbort();
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{12, SkillKind::kScan, {}, std::nullopt, 0.0});
  EXPECT_EQ(outcome.result, SkillResult::kAborted);
  EXPECT_GE(rig.driver.holds, 1);
  // Stopped where it was: short of the first viewpoint.
  EXPECT_GT((rig.driver.joints()->position - rig.config.scan_viewpoints[0]).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_TRUE(rig.observations.empty());
}


/// A pose `depth_deg` past where turning one joint away from `from` first makes a self or
/// ground contact, as a disturbed move leaves the arm; nullopt when no joint gets there within 90 deg.
std::optional<core::JointVector6> justInsideAContact(const planning::ArmCollisionChecker& checker,
                                                     const core::JointVector6& from, double depth_deg) {
  for (int joint : {1, 2, 3}) {
    for (double sign : {1.0, -1.0}) {
      for (double a = 0.5; a <= 90.0; a += 0.5) {
        core::JointVector6 q = from;
        q[joint] += sign * a * kDeg;
        const planning::StateValidity v = checker.check(q);
        if (v == planning::StateValidity::kValid) continue;
        if (v != planning::StateValidity::kSelfCollision && v != planning::StateValidity::kGroundCollision) break;
        q[joint] += sign * depth_deg * kDeg;
        if (checker.check(q) == v) return q;
        break;
      }
    }
  }
  return std::nullopt;
}

TEST(ArmSkillsTest, AnArmLeftInAContactEscapesBeforeTheCommandedMove) {
  ArmConfig config = graspConfig();
  config.world_T_base.translation().z() = 0.45;  // low enough for the arm to reach the ground
  Rig probe(config);
  const planning::ArmCollisionChecker checker = skillsChecker(probe.model, config);
  ASSERT_EQ(checker.check(config.scan_viewpoints.front()), planning::StateValidity::kValid);
  const std::optional<core::JointVector6> stuck = justInsideAContact(checker, config.scan_viewpoints.front(), 1.5);
  ASSERT_TRUE(stuck.has_value()) << "no self or ground contact near the viewpoint";
  config.initial_q = *stuck;
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  const SkillOutcome outcome = rig.skills.run(ArmTask{21, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_EQ(rig.observations.size(), config.scan_viewpoints.size());
  ASSERT_FALSE(rig.skills.recoveries().empty());
  EXPECT_EQ(rig.skills.recoveries().find("FAILED"), std::string::npos) << rig.skills.recoveries();
  // The escape left from where the arm stood and ended in a free pose (when it ends at
  // viewpoint 1 the move there is empty and not sent; the move to viewpoint 2 follows).
  ASSERT_GE(rig.driver.trajectories.size(), 2U) << rig.skills.recoveries();
  const planning::JointTrajectory& escape = rig.driver.trajectories.front();
  EXPECT_LT((escape.sample(0.0).position - *stuck).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(checker.check(escape.sample(escape.duration()).position), planning::StateValidity::kValid);
  // Only within the relaxed first degrees may the escape touch anything.
  const double relax = config.motion.recovery_relax_deg * kDeg;
  for (double t = 0.0; t <= escape.duration(); t += escape.duration() / 200.0) {
    const core::JointVector6 q = escape.sample(t).position;
    if ((q - *stuck).cwiseAbs().maxCoeff() > relax + 1e-6) {
      EXPECT_EQ(checker.check(q), planning::StateValidity::kValid) << "at t = " << t;
    }
  }
}

TEST(ArmSkillsTest, AnArmPushedIntoAContactEscapesTheWayItCameFirst) {
  ArmConfig config = graspConfig();
  config.world_T_base.translation().z() = 0.45;
  config.motion.recovery_retreat_m = 0.0;  // no retreat: the trail or the scan viewpoint
  const core::JointVector6 viewpoint = config.scan_viewpoints.back();
  const core::JointVector6 elsewhere = config.scan_viewpoints.front();
  config.scan_viewpoints = {viewpoint};
  config.initial_q = viewpoint;
  Rig rig(config);
  const planning::ArmCollisionChecker checker = skillsChecker(rig.model, config);
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  const Eigen::Vector3d there = rig.skills.poses().worldTTcp(elsewhere).translation();
  ASSERT_TRUE(rig.skills.run(ArmTask{2, SkillKind::kMoveAlong, {there}, std::nullopt, 0.0}).succeeded());
  const core::JointVector6 arrived = rig.driver.joints()->position;
  // A branch pushes the arm 1.5 deg into a contact beside where it arrived (shoulder_link
  // touches wrist_2_link; on the way back the contact slides to gripper_link for a degree).
  const std::optional<core::JointVector6> stuck = justInsideAContact(checker, arrived, 1.5);
  ASSERT_TRUE(stuck.has_value()) << "no self or ground contact near where the move ended";
  rig.driver.holdPosition(*stuck);
  const std::size_t sent = rig.driver.trajectories.size();
  const SkillOutcome outcome = rig.skills.run(ArmTask{3, SkillKind::kMoveAlong, {there}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << rig.skills.recoveries();
  EXPECT_NE(rig.skills.recoveries().find("via the way it came, 1 segment(s) back"), std::string::npos)
      << rig.skills.recoveries();
  ASSERT_GT(rig.driver.trajectories.size(), sent);
  const planning::JointTrajectory& escape = rig.driver.trajectories[sent];
  EXPECT_LT((escape.sample(escape.duration()).position - arrived).cwiseAbs().maxCoeff(), 1e-6) << "back where it was";
}

TEST(ArmSkillsTest, AnArmDeepInAContactRefusesToDragItsLinksOut) {
  ArmConfig config = graspConfig();
  config.world_T_base.translation().z() = 0.45;
  config.motion.recovery_relax_deg = 0.0;  // no contact may be kept at all: no escape is free
  Rig probe(config);
  const planning::ArmCollisionChecker checker = skillsChecker(probe.model, config);
  const std::optional<core::JointVector6> stuck = justInsideAContact(checker, config.scan_viewpoints.front(), 1.5);
  ASSERT_TRUE(stuck.has_value());
  config.initial_q = *stuck;
  Rig rig(config);
  const SkillOutcome outcome = rig.skills.run(ArmTask{22, SkillKind::kRetreat, {}, std::nullopt, 0.0});
  EXPECT_EQ(outcome.result, SkillResult::kFailed);
  EXPECT_NE(outcome.reason.find("stands in a contact"), std::string::npos) << outcome.reason;
  EXPECT_NE(rig.skills.recoveries().find("no free escape"), std::string::npos) << rig.skills.recoveries();
  EXPECT_TRUE(rig.driver.trajectories.empty());
}

// The other arm's pose in the tests where it stands in the way: upright.
const core::JointVector6 kUpright = deg(0, -90, 0, -90, 0, 0);

// The grasp config starting at viewpoint 2, with the other arm's base just beyond the TCP at
// viewpoint 1 (seen from viewpoint 2): the nearest place where viewpoint 1 touches the other
// arm standing upright and viewpoint 2 does not. nullopt when there is no such place.
std::optional<ArmConfig> otherArmBeyondViewpointOne() {
  ArmConfig config = graspConfig();
  config.initial_q = config.scan_viewpoints[1];
  Rig probe(config);
  const CameraPoseModel poses(probe.model, config.world_T_base);
  planning::ArmCollisionChecker checker = skillsChecker(probe.model, config);
  const Eigen::Vector3d tcp1 = poses.worldTTcp(config.scan_viewpoints[0]).translation();
  Eigen::Vector3d away = tcp1 - poses.worldTTcp(config.scan_viewpoints[1]).translation();
  away.z() = 0.0;
  away.normalize();
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(probe.model.dof());
  for (double k = 0.0; k <= 0.4; k += 0.01) {
    Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
    base.translation() = tcp1 + away * k - Eigen::Vector3d(0.0, 0.0, 0.05);
    checker.setOtherArm(probe.model, base * probe.model.pose(zero, 0, probe.model.linkIndex("base")),
                        std::vector<Eigen::VectorXd>{kUpright});
    if (checker.check(config.scan_viewpoints[0]) == planning::StateValidity::kOtherArmCollision &&
        checker.check(config.scan_viewpoints[1]) == planning::StateValidity::kValid) {
      config.other_world_T_base = base;
      return config;
    }
  }
  return std::nullopt;
}

TEST(ArmSkillsTest, AMoveIntoTheOtherArmIsRefused) {
  const std::optional<ArmConfig> placed = otherArmBeyondViewpointOne();
  ASSERT_TRUE(placed.has_value()) << "no place for the other arm that blocks viewpoint 1 only";
  const ArmConfig& config = *placed;
  {
    Rig rig(config);  // the other arm's pose known, but no reading of it: nothing to avoid
    const SkillOutcome outcome = rig.skills.run(ArmTask{23, SkillKind::kScan, {}, std::nullopt, 0.0});
    ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
    EXPECT_EQ(rig.observations.size(), 2U);
  }
  Rig rig(config);
  rig.driver.other = OtherArmReading{0.0, kUpright, {}};
  const SkillOutcome blocked = rig.skills.run(ArmTask{24, SkillKind::kScan, {}, std::nullopt, 0.0});
  // Viewpoint 1 is inside the other arm: only viewpoint 2 was reached.
  ASSERT_EQ(rig.observations.size(), 1U) << blocked.reason;
  EXPECT_LT((rig.observations.front().frame.joints - config.scan_viewpoints[1]).cwiseAbs().maxCoeff(), 0.02);
  for (const planning::JointTrajectory& t : rig.driver.trajectories) {
    EXPECT_GT((t.sample(t.duration()).position - config.scan_viewpoints[0]).cwiseAbs().maxCoeff(), 0.02);
  }
}

TEST(ArmSkillsTest, AMoveTheOtherArmBeganToCrossWhileItWasPlannedIsNotSent) {
  const std::optional<ArmConfig> placed = otherArmBeyondViewpointOne();
  ASSERT_TRUE(placed.has_value()) << "no place for the other arm that blocks viewpoint 1 only";
  // With no other arm in sight, the scan's first trajectory (to viewpoint 1) goes out after two
  // reads of the other arm: the one its plan was made with, and the one just before it is sent.
  Rig probe(*placed);
  ASSERT_TRUE(probe.skills.run(ArmTask{25, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  ASSERT_EQ(probe.observations.size(), 2U);
  ASSERT_FALSE(probe.driver.other_reads_at_send.empty());
  EXPECT_EQ(probe.driver.other_reads_at_send.front(), 2);
  // orchard_row seed 12: the other arm began its move into this one's path after this one had
  // planned against it standing elsewhere, and their links met.
  Rig rig(*placed);
  rig.driver.late_other = OtherArmReading{0.0, kUpright, {}};
  rig.driver.late_other_from_read = 2;
  const SkillOutcome outcome = rig.skills.run(ArmTask{26, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_EQ(rig.observations.size(), 1U) << outcome.reason;
  EXPECT_LT((rig.observations.front().frame.joints - placed->scan_viewpoints[1]).cwiseAbs().maxCoeff(), 0.02);
  for (const planning::JointTrajectory& t : rig.driver.trajectories) {
    EXPECT_GT((t.sample(t.duration()).position - placed->scan_viewpoints[0]).cwiseAbs().maxCoeff(), 0.02);
  }
}

// orchard_row seed 12: PLACE and CONNECT were sent at the same sim time, each arm had checked
// its path against the other standing still, and their links met 0.9 s later.
TEST(ArmSkillsTest, TheSearchArmGivesWayToAMoveTheOtherArmBeganAsItsOwnWasSent) {
  const std::optional<ArmConfig> placed = otherArmBeyondViewpointOne();
  ASSERT_TRUE(placed.has_value()) << "no place for the other arm that blocks viewpoint 1 only";
  struct Run {
    std::size_t observations = 0;
    int holds = 0;
    std::string timings;
    bool reached_viewpoint_one = false;
  };
  // The other arm is heard `heard_after_s` after this arm sent its first move (to viewpoint 1),
  // standing in viewpoint 1 on a move it began `began_after_s` after that send.
  const auto scan = [&](ArmRole role, double began_after_s, double heard_after_s) {
    ArmConfig config = *placed;
    config.role = role;
    Rig rig(config);
    double sent_s = -1.0;
    rig.driver.on_wait = [&](double now) {
      if (sent_s < 0.0 && !rig.driver.trajectories.empty()) sent_s = now;  // the first wait after the send
      if (sent_s >= 0.0 && !rig.driver.other && now >= sent_s + heard_after_s) {
        rig.driver.other = OtherArmReading{now, kUpright, {kUpright}, sent_s + began_after_s};
      }
    };
    const SkillOutcome outcome = rig.skills.run(ArmTask{29, SkillKind::kScan, {}, std::nullopt, 0.0});
    EXPECT_TRUE(outcome.succeeded()) << outcome.reason;
    EXPECT_GT(rig.driver.trajectories.front().duration(), 0.7);  // still moving when the other arm is heard
    Run r;
    r.observations = rig.observations.size();
    r.holds = rig.driver.holds;
    r.timings = rig.skills.motionTimings();
    for (const ViewpointObservation& o : rig.observations) {
      r.reached_viewpoint_one |= (o.frame.joints - placed->scan_viewpoints[0]).cwiseAbs().maxCoeff() < 0.02;
    }
    return r;
  };
  const Run search = scan(ArmRole::kSearch, -0.02, 0.1);
  EXPECT_EQ(search.observations, 1U) << search.timings;
  EXPECT_FALSE(search.reached_viewpoint_one);
  EXPECT_GE(search.holds, 1);
  EXPECT_NE(search.timings.find("viewpoint 1/2: yielded"), std::string::npos) << search.timings;
  EXPECT_NE(search.timings.find("planned again"), std::string::npos) << search.timings;
  // The Grasp arm goes on: the Search arm is the one to give way.
  // (Standing in the other arm there, as a fake lets it, it does not get back to viewpoint 2.)
  const Run grasp = scan(ArmRole::kGrasp, -0.02, 0.1);
  EXPECT_TRUE(grasp.reached_viewpoint_one) << grasp.timings;
  EXPECT_EQ(grasp.timings.find("yielded"), std::string::npos) << grasp.timings;
  // A move the other arm began well after this one's was sent was checked by the other arm
  // against it: no reason to give way to it.
  const Run later = scan(ArmRole::kSearch, 0.5, 0.6);
  EXPECT_TRUE(later.reached_viewpoint_one) << later.timings;
  EXPECT_EQ(later.timings.find("yielded"), std::string::npos) << later.timings;
}

TEST(ArmSkillsTest, AnArmAHairPastAJointLimitMovesOnAndOneFurtherPastIsRefused) {
  ArmConfig config = graspConfig();
  Rig probe(config);
  const double upper = probe.model.joints()[0].limits.upper;
  // orchard_row seed 15: wrist 3 came to rest 1e-4 rad past its limit after the drop. The pan
  // here: 2 pi of it is the same arm, a wrist 3 at 2 pi would turn the camera into the forearm.
  config.initial_q = config.scan_viewpoints[1];
  config.initial_q[0] = upper + 2e-4;
  {
    Rig rig(config);
    const SkillOutcome outcome = rig.skills.run(ArmTask{27, SkillKind::kScan, {}, std::nullopt, 0.0});
    ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
    EXPECT_EQ(rig.observations.size(), 2U);
    ASSERT_FALSE(rig.driver.trajectories.empty());
    EXPECT_NEAR(rig.driver.trajectories.front().sample(0.0).position[0], upper, 1e-12);
  }
  config.initial_q[0] = upper + 0.05;  // not a hair: the arm is where it must not be
  Rig rig(config);
  const SkillOutcome outcome = rig.skills.run(ArmTask{28, SkillKind::kScan, {}, std::nullopt, 0.0});
  EXPECT_FALSE(outcome.succeeded());
  EXPECT_NE(outcome.reason.find("outside the joint limits: shoulder_pan_joint"), std::string::npos) << outcome.reason;
}

TEST(ArmSkillsTest, LookAtPosePointsTheCupAxisAtTheTarget) {
  const Eigen::Vector3d p(0.1, 0.2, 0.3);
  const Eigen::Vector3d target(0.5, -0.1, 0.9);
  const Eigen::Isometry3d pose = ArmSkills::lookAtPose(p, target, Eigen::Matrix3d::Identity());
  EXPECT_GT(pose.linear().col(2).dot((target - p).normalized()), 1.0 - 1e-12);
  EXPECT_NEAR((pose.linear().transpose() * pose.linear() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(pose.linear().determinant(), 1.0, 1e-12);
}


TEST(ArmSkillsTest, TheCoresOfTheFirstLooksNeighboursStayWhereTheNearerLookNoLongerSeesThem) {
  const auto apple = [](const Eigen::Vector3d& p, double diameter, perception::LocalizationMethod method) {
    LocatedApple a;
    a.position_world = p;
    a.diameter_m = diameter;
    a.method = method;
    return a;
  };
  const Eigen::Vector3d out_of_view(0.10, 0.12, 1.30);
  const Eigen::Vector3d seen_again(0.10, -0.10, 1.30);
  PerceivedFrame first;
  first.apples = {apple(kAppleA, 0.08, perception::LocalizationMethod::kDepth),
                  apple(out_of_view, 0.08, perception::LocalizationMethod::kDepth),
                  apple(seen_again, 0.08, perception::LocalizationMethod::kDepth)};
  const std::vector<planning::ObstacleSphere> earlier = neighbourCores({}, first, &first.apples[0], 0.5);
  ASSERT_EQ(earlier.size(), 2U);
  EXPECT_NEAR(earlier[0].radius, 0.02, 1e-12);

  // From the pre-grasp pose: the target, 1 cm off where the first look had it, and one neighbour
  // placed 1.5 cm off; the other neighbour is out of the view.
  PerceivedFrame near;
  near.apples = {apple(kAppleA + Eigen::Vector3d(0.01, 0.0, 0.0), 0.08, perception::LocalizationMethod::kDepth),
                 apple(seen_again + Eigen::Vector3d(0.0, 0.015, 0.0), 0.08, perception::LocalizationMethod::kDepth)};
  const std::vector<planning::ObstacleSphere> kept = neighbourCores(earlier, near, &near.apples[0], 0.5);
  ASSERT_EQ(kept.size(), 2U) << "one core per neighbour: the one seen again replaced, the one out of view kept";
  const auto core_at = [&](const Eigen::Vector3d& p) {
    return std::count_if(kept.begin(), kept.end(), [&](const planning::ObstacleSphere& c) { return (c.centre - p).norm() < 1e-9; });
  };
  EXPECT_EQ(core_at(out_of_view), 1);
  EXPECT_EQ(core_at(seen_again + Eigen::Vector3d(0.0, 0.015, 0.0)), 1) << "the neighbour is where the newer look has it";
  // Without the earlier cores only what this look sees.
  EXPECT_EQ(neighbourCores({}, near, &near.apples[0], 0.5).size(), 1U);

  // A core of the first look that the target now covers (its first place was off by a few
  // centimetres, and what looked like a neighbour was the target) is dropped.
  const std::vector<planning::ObstacleSphere> on_target{{kAppleA + Eigen::Vector3d(0.0, 0.0, 0.03), 0.02, "on the target"}};
  PerceivedFrame alone;
  alone.apples = {apple(kAppleA, 0.08, perception::LocalizationMethod::kDepth)};
  EXPECT_TRUE(neighbourCores(on_target, alone, &alone.apples[0], 0.5).empty());
  // No cores at all when the share is 0.
  EXPECT_TRUE(neighbourCores(earlier, near, &near.apples[0], 0.0).empty());

  // A neighbour the near look sees only partly (leaves: placed by the pinhole model, no core of
  // its own) keeps the first look's core.
  PerceivedFrame partly;
  partly.apples = {near.apples[0], apple(seen_again + Eigen::Vector3d(0.0, 0.015, 0.0), 0.08,
                                         perception::LocalizationMethod::kPinhole)};
  const std::vector<planning::ObstacleSphere> still = neighbourCores(earlier, partly, &partly.apples[0], 0.5);
  ASSERT_EQ(still.size(), 2U);
  EXPECT_EQ(std::count_if(still.begin(), still.end(),
                          [&](const planning::ObstacleSphere& c) { return (c.centre - seen_again).norm() < 1e-9; }),
            1);
}


TEST(ArmSkillsTest, AnAppleWhoseLinesNearTheShouldersAreAllBlockedIsApproachedFromFurtherRound) {
  // The seven lines the approach tries first: the camera's line of sight, the cup's, the
  // shoulder's and its four 0.35 tilts (arm_skills.cpp). A 1 cm twig on each, 21 cm out from the
  // apple's centre, where the gripper (15 cm long, 4 cm round) stands at the pre-grasp pose at
  // the whole standoff (12 cm from the skin) and at half of it.
  ArmConfig probe_config = graspConfig();
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const CameraPoseModel poses(model, probe_config.world_T_base);
  const Eigen::Vector3d shoulder = probe_config.world_T_base * Eigen::Vector3d(0.0, 0.0, 0.089159);
  const Eigen::Vector3d straight = (kAppleA - shoulder).normalized();
  std::vector<Eigen::Vector3d> near_lines{(kAppleA - poses.worldTCamera(probe_config.initial_q).translation()).normalized(),
                                          (kAppleA - poses.worldTTcp(probe_config.initial_q).translation()).normalized(), straight};
  for (const Eigen::Vector3d& tilt : {Eigen::Vector3d(0, 0, 0.35), Eigen::Vector3d(0, 0, -0.35), Eigen::Vector3d(0, 0.35, 0),
                                      Eigen::Vector3d(0, -0.35, 0)}) {
    near_lines.push_back((straight + tilt).normalized());
  }
  ArmConfig config = graspConfig();
  for (std::size_t k = 0; k < near_lines.size(); ++k) {
    ArmConfig::FixedBox twig;
    twig.name = "twig " + std::to_string(k + 1);
    twig.centre = kAppleA - 0.21 * near_lines[k];
    twig.size = Eigen::Vector3d::Constant(0.01);
    config.fixed_boxes.push_back(twig);
  }
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  rig.driver.seals = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.052; };
  std::optional<Eigen::Vector3d> axis_at_seal;
  rig.driver.on_wait = [&](double) {
    if (!axis_at_seal && rig.driver.gripper()->holding) axis_at_seal = poses.worldTTcp(rig.driver.joints()->position).linear().col(2);
  };
  const SkillOutcome outcome = rig.skills.run(ArmTask{32, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << rig.skills.motionTimings();
  ASSERT_TRUE(axis_at_seal.has_value());
  for (const Eigen::Vector3d& line : near_lines) {
    EXPECT_LT(axis_at_seal->dot(line), std::cos(10.0 * kDeg)) << "sealed along a line with a twig on it | " << rig.skills.motionTimings();
  }
  EXPECT_GT(axis_at_seal->dot(straight), std::cos(40.0 * kDeg)) << "the wide lines are about 20-35 degrees off the shoulder's";
}

TEST(ArmSkillsTest, ALineIsOpenOnlyWhenTheArmsOwnBranchIsFreeAllAlongIt) {
  // A twig the elbow or a wrist joint meets, on the IK branch the arm takes, as the cup comes in
  // along the camera's line of sight to the skin; another branch of that contact pose is free of
  // it. A check that takes any free solution at a few points passed such lines, and the arm,
  // which cannot change branch on a line move, was stopped on them (orchard_row: the upper arm
  // in mapped wood 1-2 cm into the feel for the skin).
  const ArmConfig probe = graspConfig();
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const CameraPoseModel poses(model, probe.world_T_base);
  const core::UrInverseKinematics ik(model, "base", "tcp");
  const Eigen::Isometry3d world_T_root =
      probe.world_T_base * model.pose(Eigen::VectorXd::Zero(model.dof()), 0, model.linkIndex("base"));
  const Eigen::Vector3d line = (kAppleA - poses.worldTCamera(probe.initial_q).translation()).normalized();
  const Eigen::Matrix3d reference = poses.worldTTcp(probe.initial_q).linear();
  const double radius = 0.04;
  const auto on_line = [&](double from_skin) {
    return probe.world_T_base.inverse(Eigen::Isometry) *
           ArmSkills::lookAtPose(kAppleA - line * (radius + from_skin), kAppleA, reference);
  };
  const auto blocked_by = [&](const Eigen::Vector3d& at, const core::JointVector6& joints) {
    planning::WorldObstacles obstacles;
    planning::ObstacleBox box;
    box.world_T_box.translation() = at;
    box.size = Eigen::Vector3d::Constant(0.02);
    obstacles.boxes.push_back(box);
    const planning::ArmCollisionChecker checker(model, world_T_root, obstacles);
    return checker.check(joints) != planning::StateValidity::kValid;
  };
  // What the pre-grasp plan takes: the first free solution nearest the joints now.
  std::optional<core::JointVector6> pre_grasp_on_branch;
  for (const core::JointVector6& q : ik.solveNear(on_line(probe.grasp.standoff_m), probe.initial_q)) {
    if (!blocked_by(Eigen::Vector3d(9.0, 9.0, 9.0), q)) {
      pre_grasp_on_branch = q;
      break;
    }
  }
  ASSERT_TRUE(pre_grasp_on_branch.has_value());
  core::JointVector6 contact_on_branch = *pre_grasp_on_branch;
  for (double from_skin = probe.grasp.standoff_m - 0.01; from_skin > probe.grasp.contact_offset_m - 1e-9; from_skin -= 0.01) {
    const std::optional<core::JointVector6> next = ik.nearest(on_line(std::max(from_skin, probe.grasp.contact_offset_m)), contact_on_branch);
    ASSERT_TRUE(next.has_value());
    contact_on_branch = *next;
  }
  // Somewhere that branch's links reach at the contact pose and not at the pre-grasp pose or the
  // start, while another branch reaches the skin free of it: searched on a 2 cm grid round the
  // links at the contact pose.
  const std::vector<core::JointVector6> contact_branches = ik.solveNear(on_line(probe.grasp.contact_offset_m), contact_on_branch);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const Eigen::Isometry3d& link : model.linkPoses(contact_on_branch)) {
    lo = lo.cwiseMin(world_T_root * link.translation());
    hi = hi.cwiseMax(world_T_root * link.translation());
  }
  std::optional<Eigen::Vector3d> twig;
  for (double x = lo.x() - 0.1; x < hi.x() + 0.1 && !twig; x += 0.02) {
    for (double y = lo.y() - 0.1; y < hi.y() + 0.1 && !twig; y += 0.02) {
      for (double z = lo.z() - 0.1; z < hi.z() + 0.1 && !twig; z += 0.02) {
        const Eigen::Vector3d at(x, y, z);
        if (!blocked_by(at, contact_on_branch) || blocked_by(at, *pre_grasp_on_branch) || blocked_by(at, probe.initial_q)) continue;
        if (std::all_of(contact_branches.begin() + 1, contact_branches.end(),
                        [&](const core::JointVector6& other) { return blocked_by(at, other); })) {
          continue;
        }
        twig = at;
      }
    }
  }
  ASSERT_TRUE(twig.has_value()) << "no point blocks that branch's contact pose alone";
  ArmConfig config = graspConfig();
  config.fixed_boxes.push_back({"twig", *twig, Eigen::Vector3d::Constant(0.02)});
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  rig.driver.seals = [&](const core::JointVector6& j) { return (poses.worldTTcp(j).translation() - kAppleA).norm() < 0.052; };
  const SkillOutcome outcome = rig.skills.run(ArmTask{33, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason << " | " << rig.skills.motionTimings();
  // Another line (or the same axis with the wrist turned, another branch) taken from the start:
  // no move on the way was refused.
  EXPECT_EQ(rig.skills.motionTimings().find("refused"), std::string::npos) << rig.skills.motionTimings();
  EXPECT_EQ(rig.skills.motionTimings().find("blocked"), std::string::npos) << rig.skills.motionTimings();
}

TEST(ArmSkillsTest, OnTheWayToThePreGraspPoseTheGripperGoesRoundTheAppleItApproaches) {
  // The arm begins behind A and below it (10 cm from its centre, 150 degrees round from the
  // shoulder's line), looking at it. Its first approach is stopped on the line in by something no
  // map shows; the next tries another line first, whose pre-grasp pose lies on the other side of
  // A: the straight joint move there ran the gripper 2.8 cm into A (as on hil paper_two_apples at
  // 5df96b8, where apple B was knocked off at 138 N). It goes round A instead.
  const ArmTask task{6, SkillKind::kApproachAndGrasp, {}, kAppleA, 0.08};
  Rig probe;
  const CameraPoseModel poses(probe.model, probe.config.world_T_base);
  const Eigen::Vector3d shoulder = probe.config.world_T_base * Eigen::Vector3d(0.0, 0.0, 0.089159);
  const Eigen::Vector3d out = (kAppleA - shoulder).normalized();
  const Eigen::Vector3d side = out.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d below = -side.cross(out).normalized();
  const Eigen::Vector3d from_apple = -std::cos(150.0 * kDeg) * out + std::sin(150.0 * kDeg) * below;
  const Eigen::Isometry3d behind =
      ArmSkills::lookAtPose(kAppleA + 0.10 * from_apple, kAppleA, poses.worldTTcp(probe.config.initial_q).linear());
  const core::UrInverseKinematics ik(probe.model, "base", "tcp");
  const std::optional<core::JointVector6> start = ik.nearest(probe.config.world_T_base.inverse(Eigen::Isometry) * behind, probe.config.initial_q);
  ASSERT_TRUE(start.has_value());
  ArmConfig config = graspConfig();
  config.initial_q = *start;
  config.scan_viewpoints = {*start};
  Rig rig(config);
  rig.perception.apples = {kAppleA};
  rig.driver.seals = sealsOnA(poses);
  rig.driver.blocks = [&](const core::JointVector6& q) { return (poses.worldTTcp(q).translation() - kAppleA).norm() < 0.075; };
  const SkillOutcome first = rig.skills.run(task);
  ASSERT_FALSE(first.succeeded());
  ASSERT_NE(first.reason.find("blocked"), std::string::npos) << first.reason;
  rig.driver.blocks = nullptr;
  const std::size_t from = rig.driver.trajectories.size();
  const SkillOutcome second = rig.skills.run(task);
  ASSERT_TRUE(second.succeeded()) << second.reason << " | " << rig.skills.motionTimings();
  ASSERT_GT(rig.driver.trajectories.size(), from);
  EXPECT_NE(rig.skills.motionTimings().find("blocked before on this apple tried last"), std::string::npos) << rig.skills.motionTimings();
  // How near the gripper's cylinder comes to A's skin on the way to the pre-grasp pose.
  const planning::JointTrajectory& pre = rig.driver.trajectories[from];
  double nearest = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= 200; ++k) {
    nearest = std::min(nearest, gripperClearance(poses.worldTTcp(pre.sample(pre.duration() * k / 200.0).position), kAppleA, 0.04));
  }
  EXPECT_GT(nearest, -0.002) << "the gripper passed " << -nearest << " m into the apple it approached | " << rig.skills.motionTimings();
}

}  // namespace
}  // namespace coharvest::control
