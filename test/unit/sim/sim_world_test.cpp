#include "coharvest/sim/sim_world.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <set>
#include <sstream>

#include "coharvest/core/resource_paths.hpp"
#include "coharvest/sim/render_geometry.hpp"

namespace coharvest::sim {
namespace {

using ::testing::HasSubstr;

const core::RobotModel& ur5() {
  static const core::RobotModel model =
      core::RobotModel::fromUrdfFile(std::string(COHARVEST_SOURCE_DIR) + "/models/ur5/ur5.urdf");
  return model;
}

/// The shipped arm placement, no generated tree, the given apples (and optional trunk).
SceneDescription sceneWith(const std::vector<Eigen::Vector3d>& apples, std::optional<Eigen::Vector3d> trunk = {}) {
  std::ostringstream yaml;
  yaml << "name: test\n"
          "arms:\n"
          "  grasp: {base_xyz: [-0.60, -0.36, 1.0], initial_q_deg: [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]}\n"
          "  search: {base_xyz: [-1.56, 0.36, 1.0], initial_q_deg: [101.2, -87.0, 88.2, -181.2, -11.2, 90.0]}\n";
  if (trunk) {
    yaml << "tree: {generate: true, seed: 2, branch_count: 0, apple_count: 0, leaf_clusters_per_branch: 0, "
            "trunk_base: ["
         << trunk->x() << ", " << trunk->y() << ", 0]}\n";
  } else {
    yaml << "tree: {generate: false}\n";
  }
  yaml << "backdrop: {enabled: false}\n";
  if (!apples.empty()) {
    yaml << "apples:\n";
    for (const Eigen::Vector3d& p : apples) {
      yaml << "  - {position: [" << p.x() << ", " << p.y() << ", " << p.z() << "], diameter_m: 0.08}\n";
    }
  }
  return loadSceneString(yaml.str(), "test.yaml");
}

core::D435CameraModel camera160() {
  core::D435Parameters p;
  p.color = core::CameraIntrinsics{160, 120, 153.75, 153.75, 80.0, 60.0};
  return core::D435CameraModel(p);
}

/// The Grasp arm's TCP at its initial joint positions, from the model.
Eigen::Isometry3d initialTcp(const SceneDescription& scene) {
  const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(scene.grasp_arm.initial_q.data(), 6);
  return scene.grasp_arm.world_T_base * ur5().pose(q, "tcp", "base");
}

TEST(SimWorld, HangingAppleStaysFor60Seconds) {
  const Eigen::Vector3d where(0.3, 1.2, 1.6);
  SimWorld world(sceneWith({where}), ur5(), SimWorldConfig{}, camera160());
  world.step(60.0);
  EXPECT_NEAR(world.time(), 60.0, 1e-6);
  const GroundTruth truth = world.groundTruth();
  ASSERT_EQ(truth.apples.size(), 1U);
  EXPECT_EQ(truth.apples[0].state, AppleState::kHanging);
  EXPECT_LT((truth.apples[0].position - where).norm(), 0.002);
}

TEST(SimWorld, PulledAt40NItDetachesBelow20NItStays) {
  const Eigen::Vector3d where(0.3, 1.2, 1.6);
  SimWorld pulled(sceneWith({where}), ur5(), SimWorldConfig{}, camera160());
  pulled.setAppleExternalForce(0, Eigen::Vector3d(25.0, 0.0, -31.2));  // |F| = 40 N, down and away
  pulled.step(0.2);
  EXPECT_EQ(pulled.groundTruth().apples[0].state, AppleState::kDropped);
  // Recorded as knocked off, with the load that broke the stem.
  const std::vector<AppleLossEvent> losses = pulled.appleLossesSince(0);
  ASSERT_EQ(losses.size(), 1U);
  EXPECT_EQ(losses[0].apple_id, 0);
  EXPECT_EQ(losses[0].what, "knocked off its stem");
  EXPECT_GT(losses[0].force_n, 20.0);
  EXPECT_FALSE(losses[0].arm.has_value());
  EXPECT_TRUE(losses[0].pressed_against.empty()) << losses[0].pressed_against;  // pulled, touching nothing
  EXPECT_TRUE(pulled.appleLossesSince(1).empty());
  pulled.setAppleExternalForce(0, Eigen::Vector3d::Zero());
  pulled.step(1.0);
  // It fell to the ground (radius 4 cm).
  EXPECT_NEAR(pulled.groundTruth().apples[0].position.z(), 0.04, 0.01);

  SimWorld tugged(sceneWith({where}), ur5(), SimWorldConfig{}, camera160());
  tugged.setAppleExternalForce(0, Eigen::Vector3d(0.0, 0.0, -15.0));  // plus its weight: < 20 N
  tugged.step(1.0);
  EXPECT_EQ(tugged.groundTruth().apples[0].state, AppleState::kHanging);
}

TEST(SimWorld, StemBreakForceComesFromTheScene) {
  SceneDescription scene = sceneWith({Eigen::Vector3d(0.3, 1.2, 1.6)});
  scene.stem_break_force_n = 60.0;
  SimWorld world(scene, ur5(), SimWorldConfig{}, camera160());
  world.setAppleExternalForce(0, Eigen::Vector3d(0.0, 0.0, -40.0));
  world.step(0.5);
  EXPECT_EQ(world.groundTruth().apples[0].state, AppleState::kHanging);
}

TEST(SimWorld, ASealOverloadedPastTheSuctionLimitGivesWayAndIsRecorded) {
  const SceneDescription probe = sceneWith({});
  const Eigen::Isometry3d tcp = initialTcp(probe);
  const Eigen::Vector3d centre = tcp.translation() + 0.042 * tcp.linear().col(2);
  SimWorld world(sceneWith({centre}), ur5(), SimWorldConfig{}, camera160());
  world.step(0.02);
  ASSERT_EQ(world.grasp(ArmRole::kGrasp).status, GraspStatus::kGrasped);
  // 80 N pulling the apple off the cup, past the stem's 20 N and the cup's 50 N.
  world.setAppleExternalForce(0, 80.0 * tcp.linear().col(2));
  world.step(0.2);
  EXPECT_FALSE(world.heldApple(ArmRole::kGrasp).has_value());
  const std::vector<AppleLossEvent> losses = world.appleLossesSince(0);
  ASSERT_FALSE(losses.empty());
  const AppleLossEvent& last = losses.back();
  EXPECT_EQ(last.what, "seal gave way");
  EXPECT_EQ(last.apple_id, 0);
  ASSERT_TRUE(last.arm.has_value());
  EXPECT_EQ(*last.arm, ArmRole::kGrasp);
  EXPECT_GT(last.force_n, SimWorldConfig{}.suction_force_limit_n);
  EXPECT_TRUE(last.pressed_against.empty()) << last.pressed_against;  // a pull, not a push against anything
}

TEST(SimWorld, GripperGraspsWhenAlignedAndPicksByPulling) {
  const SceneDescription probe = sceneWith({});
  const Eigen::Isometry3d tcp = initialTcp(probe);
  const double r = 0.04;
  // The apple sits on the cup: centre one radius along the cup axis.
  const Eigen::Vector3d centre = tcp.translation() + (r + 0.002) * tcp.linear().col(2);
  SimWorld world(sceneWith({centre}), ur5(), SimWorldConfig{}, camera160());
  world.step(0.02);
  const GraspResult result = world.grasp(ArmRole::kGrasp);
  EXPECT_EQ(result.status, GraspStatus::kGrasped);
  EXPECT_EQ(result.apple_id, 0);
  EXPECT_LT(result.distance_m, 0.012);
  EXPECT_EQ(world.heldApple(ArmRole::kGrasp), 0);
  EXPECT_EQ(world.groundTruth().apples[0].state, AppleState::kGrasped);
  EXPECT_EQ(world.grasp(ArmRole::kGrasp).status, GraspStatus::kAlreadyHolding);

  // Pull back: turn the shoulder lift so that the TCP leaves along its axis and the stem breaks.
  core::JointVector6 q = world.jointState(ArmRole::kGrasp).position;
  q[2] += 0.5;  // elbow: retracts the wrist
  world.setJointTargets(ArmRole::kGrasp, q);
  world.step(1.5);
  const GroundTruth truth = world.groundTruth();
  EXPECT_EQ(truth.apples[0].state, AppleState::kPicked);
  // Carried on the cup.
  const Eigen::Isometry3d tcp_now = world.tcpPose(ArmRole::kGrasp);
  EXPECT_NEAR((truth.apples[0].position - tcp_now.translation()).norm(), r + 0.002, 0.01);
  EXPECT_GT((truth.apples[0].position - centre).norm(), 0.05);
  EXPECT_TRUE(world.appleLossesSince(0).empty());  // a pick is not a loss

  world.release(ArmRole::kGrasp);
  EXPECT_FALSE(world.heldApple(ArmRole::kGrasp).has_value());
  world.step(1.5);
  EXPECT_EQ(world.groundTruth().apples[0].state, AppleState::kDropped);
  EXPECT_LT(world.groundTruth().apples[0].position.z(), 0.1);
}

TEST(SimWorld, GripperFailsWhenMisalignedOrTooFar) {
  const SceneDescription probe = sceneWith({});
  const Eigen::Isometry3d tcp = initialTcp(probe);
  const double r = 0.04;
  // Beside the cup: the TCP touches its surface but the cup axis points past it (90 degrees).
  const Eigen::Vector3d beside = tcp.translation() + (r + 0.002) * tcp.linear().col(0);
  SimWorld side(sceneWith({beside}), ur5(), SimWorldConfig{}, camera160());
  const GraspResult misaligned = side.grasp(ArmRole::kGrasp);
  EXPECT_EQ(misaligned.status, GraspStatus::kMisaligned);
  EXPECT_NEAR(misaligned.angle_rad, 1.5707963, 0.05);
  EXPECT_FALSE(side.heldApple(ArmRole::kGrasp).has_value());
  EXPECT_EQ(side.groundTruth().apples[0].state, AppleState::kHanging);

  // In line but 5 cm short of the skin.
  const Eigen::Vector3d ahead = tcp.translation() + (r + 0.05) * tcp.linear().col(2);
  SimWorld far(sceneWith({ahead}), ur5(), SimWorldConfig{}, camera160());
  const GraspResult missed = far.grasp(ArmRole::kGrasp);
  EXPECT_EQ(missed.status, GraspStatus::kNoAppleInTolerance);
  EXPECT_NEAR(missed.distance_m, 0.05, 0.002);
  EXPECT_EQ(far.groundTruth().apples[0].state, AppleState::kHanging);
}

TEST(SimWorld, JointsReachTheirTargetsWithinTheVelocityLimit) {
  SimWorld world(sceneWith({}), ur5(), SimWorldConfig{}, camera160());
  const core::JointVector6 start = world.jointState(ArmRole::kGrasp).position;
  core::JointVector6 target = start;
  target += core::JointVector6::Constant(0.6);
  world.setJointTargets(ArmRole::kGrasp, target);
  double fastest = 0.0;
  // 0.6 rad at pi rad/s takes at least 0.19 s.
  for (int i = 0; i < 150; ++i) {
    world.step(0.001);
    fastest = std::max(fastest, world.jointState(ArmRole::kGrasp).velocity.cwiseAbs().maxCoeff());
  }
  EXPECT_GT((world.jointState(ArmRole::kGrasp).position - target).cwiseAbs().maxCoeff(), 0.01);
  world.step(2.0);
  for (int i = 0; i < 2000; ++i) {
    world.step(0.001);
    fastest = std::max(fastest, world.jointState(ArmRole::kGrasp).velocity.cwiseAbs().maxCoeff());
  }
  const JointState state = world.jointState(ArmRole::kGrasp);
  EXPECT_LT((state.position - target).cwiseAbs().maxCoeff(), 2e-3);
  EXPECT_LT(fastest, 3.141592653589793 * 1.05);
  EXPECT_GT(fastest, 3.141592653589793 * 0.8);
  // The other arm held still.
  EXPECT_LT((world.jointState(ArmRole::kSearch).position - world.jointState(ArmRole::kSearch).target)
                .cwiseAbs()
                .maxCoeff(),
            2e-3);
}

TEST(SimWorld, ATrajectorysVelocityFedForwardKeepsTheJointsOnItWithoutLag) {
  // The shoulder pan (no gravity on it) follows a 1 rad/s ramp for 0.6 s, once given the ramp's
  // velocity, once only its positions: the position loop alone lags v / gain (1/12 rad).
  double error_with = 0.0;
  double error_without = 0.0;
  for (const bool feed_forward : {true, false}) {
    SimWorld world(sceneWith({}), ur5(), SimWorldConfig{}, camera160());
    const core::JointVector6 start = world.jointState(ArmRole::kGrasp).position;
    core::JointVector6 velocity = core::JointVector6::Zero();
    velocity[0] = 1.0;
    core::JointVector6 q = start;
    for (int i = 1; i <= 600; ++i) {
      q[0] = start[0] + 0.001 * i;
      world.setJointTargets(ArmRole::kGrasp, q, feed_forward ? velocity : core::JointVector6::Zero());
      world.step(0.001);
    }
    (feed_forward ? error_with : error_without) = std::abs(world.jointState(ArmRole::kGrasp).position[0] - q[0]);
  }
  EXPECT_LT(error_with, 0.01);
  EXPECT_GT(error_without, 0.06);
}

TEST(SimWorld, TargetsOutsideTheLimitsAreRefused) {
  SimWorld world(sceneWith({}), ur5(), SimWorldConfig{}, camera160());
  core::JointVector6 q = world.jointState(ArmRole::kSearch).position;
  q[2] = 3.5;
  try {
    world.setJointTargets(ArmRole::kSearch, q);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("joint 'elbow_joint' of the search arm is 3.5"));
    EXPECT_THAT(e.what(), HasSubstr("[-3.14159"));
  }
  SimWorldConfig slow;
  slow.physics_rate_hz = 200.0;
  try {
    SimWorld bad(sceneWith({}), ur5(), slow, camera160());
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("physics_rate_hz is 200"));
  }
}

TEST(SimWorld, SameSceneAndSeedGiveTheSameGroundTruth) {
  const auto run = [](std::uint64_t seed) {
    SceneDescription scene = loadSceneFile(std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/orchard_row.yaml", seed);
    SimWorld world(scene, ur5(), SimWorldConfig{}, camera160());
    core::JointVector6 q = world.jointState(ArmRole::kGrasp).position;
    q[0] += 0.2;
    world.setJointTargets(ArmRole::kGrasp, q);
    world.step(0.3);
    return world.groundTruth();
  };
  const GroundTruth a = run(11);
  const GroundTruth b = run(11);
  const GroundTruth c = run(12);
  ASSERT_EQ(a.apples.size(), b.apples.size());
  ASSERT_GE(a.apples.size(), 30U);
  int reachable = 0;
  for (std::size_t i = 0; i < a.apples.size(); ++i) {
    EXPECT_EQ(a.apples[i].position, b.apples[i].position);
    EXPECT_EQ(a.apples[i].state, b.apples[i].state);
    EXPECT_EQ(a.apples[i].reachable_by_grasp_arm, b.apples[i].reachable_by_grasp_arm);
    reachable += a.apples[i].reachable_by_grasp_arm ? 1 : 0;
  }
  EXPECT_EQ(a.collision_count, b.collision_count);
  EXPECT_NE(a.apples[0].position, c.apples[0].position);
  // A realistic share is out of the Grasp arm's reach, most is within it.
  EXPECT_GT(reachable, static_cast<int>(a.apples.size()) / 3);
  EXPECT_LT(reachable, static_cast<int>(a.apples.size()));
}

TEST(SimWorld, ReachabilityFollowsTheGraspArmsWorkspace) {
  const Eigen::Vector3d near(-0.2, -0.3, 1.5);  // 0.4 m in front of the Grasp arm's base
  const Eigen::Vector3d far(1.5, 2.5, 1.5);
  SimWorld world(sceneWith({near, far}), ur5(), SimWorldConfig{}, camera160());
  const GroundTruth truth = world.groundTruth();
  EXPECT_TRUE(truth.apples[0].reachable_by_grasp_arm);
  EXPECT_EQ(truth.apples[0].grasp_reach.blocked_by, ReachBlock::kNone);
  EXPECT_FALSE(truth.apples[1].reachable_by_grasp_arm);
  EXPECT_FALSE(truth.apples[1].grasp_reach.ik_reachable);
  EXPECT_EQ(truth.apples[1].grasp_reach.blocked_by, ReachBlock::kNoIk);
  EXPECT_EQ(describeReach(truth.apples[1].grasp_reach), "no IK at the grasp pose");
}

// The trunk at (-0.15, -0.36): on the line from the Grasp arm's shoulder (-0.60, -0.36, 1.09) to
// an apple 0.12 m beyond it, and 0.30 m to the side of the same apple moved along the row.
constexpr double kTrunkX = -0.15;
constexpr double kTrunkY = -0.36;

TEST(SimWorld, AnAppleBehindTheTrunkIsNotReachableTheSameAppleBesideItIs) {
  const Eigen::Vector3d behind(kTrunkX + 0.12, kTrunkY, 1.3);
  SimWorld hidden(sceneWith({behind}, Eigen::Vector3d(kTrunkX, kTrunkY, 0.0)), ur5(), SimWorldConfig{}, camera160());
  const AppleTruth hidden_apple = hidden.groundTruth().apples.at(0);
  // The arm reaches it: only the trunk in the cup's way makes it unreachable.
  EXPECT_TRUE(hidden_apple.grasp_reach.ik_reachable);
  EXPECT_FALSE(hidden_apple.reachable_by_grasp_arm);
  EXPECT_EQ(hidden_apple.grasp_reach.blocked_by, ReachBlock::kTrunk);
  EXPECT_EQ(describeReach(hidden_apple.grasp_reach), "enclosed by trunk");

  const Eigen::Vector3d beside(kTrunkX + 0.12, kTrunkY + 0.30, 1.3);
  SimWorld open(sceneWith({beside}, Eigen::Vector3d(kTrunkX, kTrunkY, 0.0)), ur5(), SimWorldConfig{}, camera160());
  const AppleTruth open_apple = open.groundTruth().apples.at(0);
  EXPECT_TRUE(open_apple.reachable_by_grasp_arm);
  EXPECT_EQ(open_apple.grasp_reach.blocked_by, ReachBlock::kNone);

  // Without the trunk the hidden spot is reachable too.
  SimWorld bare(sceneWith({behind}), ur5(), SimWorldConfig{}, camera160());
  EXPECT_TRUE(bare.groundTruth().apples.at(0).reachable_by_grasp_arm);
}

TEST(SimWorld, AnAppleBehindAnotherIsNotReachableUntilThatOneIsGone) {
  const Eigen::Vector3d shoulder(-0.60, -0.36, 1.089159);
  const Eigen::Vector3d back(-0.03, -0.36, 1.3);
  // 0.09 m nearer the arm on the line of approach: 8 cm apples 1 cm apart.
  const Eigen::Vector3d front = back + 0.09 * (shoulder - back).normalized();
  SimWorld both(sceneWith({back, front}), ur5(), SimWorldConfig{}, camera160());
  const GroundTruth truth = both.groundTruth();
  EXPECT_TRUE(truth.apples[1].reachable_by_grasp_arm);
  EXPECT_FALSE(truth.apples[0].reachable_by_grasp_arm);
  EXPECT_EQ(truth.apples[0].grasp_reach.blocked_by, ReachBlock::kApple);
  EXPECT_EQ(truth.apples[0].grasp_reach.blocker, 1);
  EXPECT_EQ(describeReach(truth.apples[0].grasp_reach), "behind apple 2");
  SimWorld alone(sceneWith({back}), ur5(), SimWorldConfig{}, camera160());
  EXPECT_TRUE(alone.groundTruth().apples[0].reachable_by_grasp_arm);
}

TEST(SimWorld, AnAppleWhosePreGraspPoseIsOutOfReachIsNotReachable) {
  const Eigen::Vector3d near(-0.2, -0.3, 1.5);  // 0.57 m from the shoulder
  // Backed off 1.6 m along the approach the pre-grasp pose lies ~1 m behind the shoulder, past
  // the UR5's 0.85 m reach; the grasp pose itself is as reachable as before.
  SimWorldConfig far_back;
  far_back.pre_grasp_distance_m = 1.6;
  SimWorld backed_off(sceneWith({near}), ur5(), far_back, camera160());
  const GraspReach reach = backed_off.groundTruth().apples.at(0).grasp_reach;
  EXPECT_TRUE(reach.ik_reachable);
  EXPECT_FALSE(reach.reachable);
  EXPECT_EQ(reach.blocked_by, ReachBlock::kNoPreGraspIk) << describeReach(reach);
  SimWorld standard(sceneWith({near}), ur5(), SimWorldConfig{}, camera160());
  EXPECT_TRUE(standard.groundTruth().apples.at(0).reachable_by_grasp_arm);
}

TEST(CollisionEpisodes, ConstantContactFor2SecondsCountsOnce) {
  CollisionEpisodes episodes(0.25);
  const ContactPair pair{0, 7, "branch 3"};
  int begun = 0;
  for (int step = 0; step <= 2000; ++step) {  // 1 kHz
    begun += episodes.touch(pair, step * 0.001) ? 1 : 0;
  }
  EXPECT_EQ(begun, 1);
  EXPECT_EQ(episodes.episodes(), 1);
}

TEST(CollisionEpisodes, ContactsHalfASecondApartCountTwiceAShortBreakOnce) {
  CollisionEpisodes episodes(0.25);
  const ContactPair pair{1, 4, "ground"};
  EXPECT_TRUE(episodes.touch(pair, 1.0));
  EXPECT_FALSE(episodes.touch(pair, 1.1));   // 0.1 s apart: the same scrape
  EXPECT_FALSE(episodes.touch(pair, 1.35));  // 0.25 s apart: still within the quiet gap
  EXPECT_TRUE(episodes.touch(pair, 1.85));   // 0.5 s apart: a second collision
  EXPECT_EQ(episodes.episodes(), 2);
}

TEST(CollisionEpisodes, PairsAreCountedApartAndTheGapMustBePositive) {
  CollisionEpisodes episodes;
  EXPECT_TRUE(episodes.touch({0, 7, "trunk"}, 0.0));
  EXPECT_TRUE(episodes.touch({0, 8, "trunk"}, 0.0));     // another link
  EXPECT_TRUE(episodes.touch({1, 7, "trunk"}, 0.0));     // the other arm
  EXPECT_TRUE(episodes.touch({0, 7, "branch 1"}, 0.0));  // another body
  EXPECT_FALSE(episodes.touch({0, 7, "trunk"}, 0.01));
  EXPECT_EQ(episodes.episodes(), 4);
  EXPECT_THROW(CollisionEpisodes(0.0), std::invalid_argument);
}

TEST(SimWorld, ArmAgainstWoodIsACollision) {
  const SceneDescription probe = sceneWith({});
  const Eigen::Isometry3d tcp = initialTcp(probe);
  // A trunk through the gripper.
  SimWorld world(sceneWith({}, tcp.translation() - 0.1 * tcp.linear().col(2)), ur5(), SimWorldConfig{}, camera160());
  world.step(0.05);
  const GroundTruth truth = world.groundTruth();
  EXPECT_GE(truth.collision_count[0], 1);
  ASSERT_FALSE(truth.collisions.empty());
  EXPECT_EQ(truth.collisions.front().other, "trunk");
  EXPECT_EQ(truth.collisions.front().arm, ArmRole::kGrasp);
  EXPECT_EQ(truth.collision_count[1], 0);
  EXPECT_EQ(world.collisionsSince(0).size(), truth.collisions.size());
  EXPECT_TRUE(world.collisionsSince(truth.collisions.size()).empty());
  // Held against the trunk for 2 s, each link in contact is one collision, not one per contact.
  world.step(2.0);
  const GroundTruth later = world.groundTruth();
  std::set<std::pair<std::string, std::string>> pairs;
  for (const CollisionEvent& event : later.collisions) {
    EXPECT_TRUE(pairs.insert({event.link, event.other}).second) << event.link << " vs " << event.other << " twice";
  }
  EXPECT_EQ(later.collision_count[0], static_cast<int>(later.collisions.size()));
}

/// Where the middle of the Grasp arm's forearm passes half-way through panSweep().
Eigen::Vector3d halfWayThroughTheSweep() {
  const SceneDescription probe = sceneWith({});
  const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(probe.grasp_arm.initial_q.data(), 6);
  const Eigen::Isometry3d& world_T_base = probe.grasp_arm.world_T_base;
  const Eigen::Vector3d forearm_middle =
      world_T_base * (0.5 * (ur5().pose(q, "forearm_link", "base").translation() +
                             ur5().pose(q, "wrist_1_link", "base").translation()));
  const Eigen::Vector3d shoulder_axis = world_T_base.linear().col(2);
  return world_T_base.translation() +
         Eigen::AngleAxisd(0.15, shoulder_axis) * (forearm_middle - world_T_base.translation());
}

/// Pans the Grasp arm's shoulder 0.3 rad round and runs 2 s; returns the commanded pan.
double panSweep(SimWorld& world) {
  core::JointVector6 target = world.jointState(ArmRole::kGrasp).position;
  target[0] += 0.3;
  world.setJointTargets(ArmRole::kGrasp, target);
  world.step(2.0);
  return target[0];
}

/// Sweeps the Grasp arm's shoulder 0.3 rad round, the forearm (which lies radially, so that it
/// moves square to its length) into a vertical twig (an explicit apple's, 0.12 m, held at the
/// stem end) set across its path half-way; returns the shoulder's error after.
double sweepIntoATwig(double wood_elastic_modulus_pa) {
  const Eigen::Vector3d there = halfWayThroughTheSweep();
  // The twig's held (lower) end 6 cm below the forearm's axis; the apple hangs a stem below that.
  const Eigen::Vector3d twig_foot = there - Eigen::Vector3d(0, 0, 0.06);
  const Eigen::Vector3d apple = twig_foot - Eigen::Vector3d(0, 0, 0.04 + 0.025);
  SimWorldConfig config;
  config.wood_elastic_modulus_pa = wood_elastic_modulus_pa;
  SimWorld world(sceneWith({apple}), ur5(), config, camera160());
  const double pan = panSweep(world);
  const GroundTruth truth = world.groundTruth();
  EXPECT_GE(truth.collision_count[0], 1) << "the sweep never touched the twig";
  return std::abs(world.jointState(ArmRole::kGrasp).position[0] - pan);
}

TEST(SimWorld, ATwigPushedByTheArmGivesWayAsItsWoodBendsWoodThatDoesNotBendStopsTheArm) {
  // The shipped modulus (green wood) and a far softer one let the forearm push the 10 mm twig
  // aside; 1e14 Pa makes every contact as hard as branch_contact_cfm allows, as all wood was.
  EXPECT_LT(sweepIntoATwig(SimWorldConfig{}.wood_elastic_modulus_pa), 0.02);
  EXPECT_LT(sweepIntoATwig(1e8), 0.02);
  EXPECT_GT(sweepIntoATwig(1e14), 0.05);
}

TEST(SimWorld, AnAppleKnockedOffByAnArmNamesTheLinkThatHitIt) {
  // An apple hanging in the forearm's way as the shoulder pans 0.3 rad round.
  SimWorld world(sceneWith({halfWayThroughTheSweep()}), ur5(), SimWorldConfig{}, camera160());
  (void)panSweep(world);
  const std::vector<AppleLossEvent> losses = world.appleLossesSince(0);
  ASSERT_EQ(losses.size(), 1U);
  EXPECT_EQ(losses[0].what, "knocked off its stem");
  EXPECT_FALSE(losses[0].arm.has_value());
  EXPECT_THAT(losses[0].pressed_against, HasSubstr("grasp arm "));
}

TEST(SimWorld, FramesCarryTheJointStateAtCapture) {
  const SceneDescription probe = sceneWith({});
  const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(probe.grasp_arm.initial_q.data(), 6);
  const Eigen::Isometry3d camera = probe.grasp_arm.world_T_base * ur5().pose(q, "camera_color_optical_frame", "base");
  const Eigen::Vector3d in_view = camera * Eigen::Vector3d(0.0, 0.0, 0.5);
  SimWorld world(sceneWith({in_view}), ur5(), SimWorldConfig{}, camera160());
  core::JointVector6 target = world.jointState(ArmRole::kGrasp).position;
  target[5] += 0.3;
  world.setJointTargets(ArmRole::kGrasp, target);
  world.step(0.05);
  const JointState state = world.jointState(ArmRole::kGrasp);
  const RgbdImage image = world.render(ArmRole::kGrasp);
  EXPECT_EQ(image.joint_positions, state.position);
  EXPECT_DOUBLE_EQ(image.stamp_s, world.time());
  EXPECT_EQ(image.frame.intrinsics.width, 160);
  long apple_pixels = 0;
  for (const std::uint32_t id : image.frame.object_id) {
    apple_pixels += objectCategory(id) == ObjectCategory::kApple ? 1 : 0;
  }
  EXPECT_GT(apple_pixels, 50);
  const Eigen::Isometry3d expected =
      probe.grasp_arm.world_T_base * ur5().pose(Eigen::VectorXd(state.position), "camera_color_optical_frame", "base");
  EXPECT_TRUE(image.world_T_camera.isApprox(expected, 1e-12));
}

}  // namespace
}  // namespace coharvest::sim
