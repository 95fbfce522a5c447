#include "coharvest/planning/joint_space_planner.hpp"

#include <cmath>
#include <numbers>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "coharvest/core/resource_paths.hpp"

namespace coharvest::planning {
namespace {

using core::JointVector6;
using ::testing::HasSubstr;

JointVector6 joints(double q1, double q2, double q3, double q4, double q5, double q6) {
  JointVector6 q;
  q << q1, q2, q3, q4, q5, q6;
  return q;
}

Eigen::Isometry3d translation(double x, double y, double z) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(x, y, z);
  return pose;
}

class JointSpacePlannerTest : public ::testing::Test {
 protected:
  // Arm A stands at the world origin; arm B (when used) 1 m along x, facing it.
  JointSpacePlannerTest()
      : model_(core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"))),
        world_T_b_(translation(1.0, 0.0, 0.0) * Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitZ())) {}

  [[nodiscard]] Eigen::Vector3d tcpWorld(const JointVector6& q, const Eigen::Isometry3d& world_T_root) const {
    return world_T_root * model_.pose(q, "tcp").translation();
  }

  /// Every state of every segment at `density` times the planner's density is valid.
  // A 30 cm post where the TCP is at front_, between left_ and right_: their straight move meets it.
  [[nodiscard]] WorldObstacles postInFront() const {
    WorldObstacles obstacles;
    const Eigen::Vector3d blocked = tcpWorld(front_, Eigen::Isometry3d::Identity());
    obstacles.boxes.push_back({translation(blocked.x(), blocked.y(), 0.15), Eigen::Vector3d(0.15, 0.15, 0.3)});
    return obstacles;
  }
  static void expectPathValid(const ArmCollisionChecker& checker, const std::vector<JointVector6>& path,
                              double density) {
    ASSERT_GE(path.size(), 2U);
    for (std::size_t i = 0; i + 1 < path.size(); ++i) {
      const MotionCheck check = checker.checkMotion(path[i], path[i + 1], density);
      EXPECT_TRUE(check.valid) << "segment " << i << ": " << toString(check.first_failure) << " at "
                               << check.failure_fraction;
      EXPECT_GE(check.checked_states, 2);
    }
  }

  core::RobotModel model_;
  Eigen::Isometry3d world_T_b_;
  // Reaching low to the left, and low to the right: the straight move sweeps the space in front.
  JointVector6 left_ = joints(1.2, -1.2, 1.5, -1.8, -1.5708, 0.0);
  JointVector6 right_ = joints(-1.2, -1.2, 1.5, -1.8, -1.5708, 0.0);
  JointVector6 front_ = joints(0.0, -1.2, 1.5, -1.8, -1.5708, 0.0);
};

TEST_F(JointSpacePlannerTest, ChecksLimitsGroundAndSelfCollision) {
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), {});
  EXPECT_EQ(checker.check(left_), StateValidity::kValid);
  JointVector6 beyond = left_;
  beyond[2] = 3.5;  // the elbow's limit is +-pi
  EXPECT_EQ(checker.check(beyond), StateValidity::kOutsideLimits);
  EXPECT_EQ(checker.check(Eigen::VectorXd::Zero(5)), StateValidity::kInvalidVector);

  const JointVector6 down = joints(0.0, 0.5, 0.0, 0.0, 0.0, 0.0);
  ASSERT_LT(tcpWorld(down, Eigen::Isometry3d::Identity()).z(), 0.0);
  EXPECT_EQ(checker.check(down), StateValidity::kGroundCollision);

  const JointVector6 folded = joints(0.0, -1.0, 2.8, 0.0, 0.0, 0.0);  // the wrist folded onto the base
  EXPECT_EQ(checker.check(folded), StateValidity::kSelfCollision);

  // explain() gives the same verdicts, naming what touches what.
  EXPECT_EQ(checker.explain(beyond).describe(), "outside the joint limits: elbow_joint");
  EXPECT_EQ(checker.explain(down).validity, StateValidity::kGroundCollision);
  EXPECT_THAT(checker.explain(down).describe(), HasSubstr("touches the ground"));
  const CollisionDetail self = checker.explain(folded);
  EXPECT_EQ(self.validity, StateValidity::kSelfCollision);
  EXPECT_NE(self.link, self.other);
  EXPECT_GE(model_.linkIndex(self.link), 0);
  EXPECT_GE(model_.linkIndex(self.other), 0);
  EXPECT_EQ(checker.explain(left_).describe(), "valid");

  // Neighbours overlap at their joint by construction and are never paired.
  const int shoulder = model_.linkIndex("shoulder_link");
  const int upper_arm = model_.linkIndex("upper_arm_link");
  for (const auto& [a, b] : checker.selfCollisionPairs()) {
    EXPECT_FALSE((a == shoulder && b == upper_arm) || (a == upper_arm && b == shoulder));
  }
  EXPECT_FALSE(checker.selfCollisionPairs().empty());
}

TEST_F(JointSpacePlannerTest, BoxSphereAndOctreeObstaclesAreSeen) {
  const Eigen::Vector3d tcp = tcpWorld(left_, Eigen::Isometry3d::Identity());
  WorldObstacles sphere;
  sphere.spheres.push_back({tcp, 0.05});
  EXPECT_EQ(ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), sphere).check(left_),
            StateValidity::kObstacleCollision);
  EXPECT_EQ(ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), sphere).check(right_), StateValidity::kValid);
  // A refusal names a sphere as it was given, or by its index.
  EXPECT_EQ(ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), sphere).explain(left_).other, "sphere 0");
  sphere.spheres.front().name = "the apple at the tcp";
  EXPECT_EQ(ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), sphere).explain(left_).other, "the apple at the tcp");

  WorldObstacles box;
  box.boxes.push_back({translation(tcp.x(), tcp.y(), tcp.z()), Eigen::Vector3d(0.1, 0.1, 0.1)});
  EXPECT_EQ(ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), box).check(left_),
            StateValidity::kObstacleCollision);

  // A measured wall of points through the tcp, as a depth frame would give.
  WorldObstacles cloud;
  for (double dx = -0.1; dx <= 0.1; dx += 0.01) {
    for (double dz = -0.1; dz <= 0.1; dz += 0.01) {
      cloud.occupied_points.emplace_back(tcp.x() + dx, tcp.y(), tcp.z() + dz);
    }
  }
  EXPECT_EQ(ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), cloud).check(left_),
            StateValidity::kObstacleCollision);
  EXPECT_EQ(ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), cloud).check(right_), StateValidity::kValid);
  // explain() says where: a contact on the wall (y = tcp.y, within a leaf's half size), near the tcp.
  const CollisionDetail hit = ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), cloud).explain(left_);
  ASSERT_EQ(hit.validity, StateValidity::kObstacleCollision);
  ASSERT_TRUE(hit.contact_world.has_value()) << hit.describe();
  EXPECT_NEAR(hit.contact_world->y(), tcp.y(), 0.06);
  EXPECT_LT((*hit.contact_world - tcp).norm(), 0.3);
  EXPECT_THAT(hit.describe(), HasSubstr(" at ("));
  // The same wall 0.3 m away is clear.
  for (Eigen::Vector3d& p : cloud.occupied_points) p.y() += 0.3;
  EXPECT_EQ(ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), cloud).check(left_), StateValidity::kValid);
}

TEST_F(JointSpacePlannerTest, ACarriedSphereIsCheckedLikeALinkUntilItIsPutDown) {
  const Eigen::Isometry3d world_T_tcp = model_.pose(left_, "tcp");
  // A twig 9 cm ahead of the cup: clear of the arm, not of an apple held in the cup.
  WorldObstacles twig;
  twig.spheres.push_back({world_T_tcp * Eigen::Vector3d(0.0, 0.0, 0.09), 0.01});
  ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), twig);
  ASSERT_EQ(checker.check(left_), StateValidity::kValid);
  const int plain_states = checker.motionStates(left_, right_);
  checker.setCarried(CarriedSphere{"tcp", Eigen::Vector3d(0.0, 0.0, 0.045), 0.04, "the held apple"});
  EXPECT_EQ(checker.check(left_), StateValidity::kObstacleCollision);
  EXPECT_EQ(checker.explain(left_).link, "the held apple");
  EXPECT_EQ(checker.check(right_), StateValidity::kValid);
  // Its reach beyond the cup makes a move's sampling denser.
  EXPECT_GT(checker.motionStates(left_, right_), plain_states);
  checker.setCarried(std::nullopt);
  EXPECT_EQ(checker.check(left_), StateValidity::kValid);
  EXPECT_EQ(checker.motionStates(left_, right_), plain_states);

  // Not checked against the arm's own links (it refused a PLACE fold the arm can make).
  ArmCollisionChecker free(model_, Eigen::Isometry3d::Identity(), WorldObstacles{});
  const Eigen::Vector3d forearm_in_tcp = world_T_tcp.inverse() * model_.pose(left_, "forearm_link").translation();
  free.setCarried(CarriedSphere{"tcp", forearm_in_tcp, 0.03, "the held apple"});
  EXPECT_EQ(free.check(left_), StateValidity::kValid);

  EXPECT_THROW(free.setCarried(CarriedSphere{"no_such_link", Eigen::Vector3d::Zero(), 0.04, "x"}), std::invalid_argument);
  EXPECT_THROW(free.setCarried(CarriedSphere{"tcp", Eigen::Vector3d::Zero(), 0.0, "x"}), std::invalid_argument);
}

TEST_F(JointSpacePlannerTest, FreeMoveIsDirect) {
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), {});
  const JointSpacePlanner planner(model_);
  const MoveResult result = planner.planToJoints(checker, left_, right_);
  ASSERT_TRUE(result.planned()) << result.reason;
  EXPECT_TRUE(result.direct);
  ASSERT_EQ(result.path.size(), 2U);
  EXPECT_TRUE(result.path.back().isApprox(right_));
  expectPathValid(checker, result.path, 10.0);
}

TEST_F(JointSpacePlannerTest, PathThroughAKnownObstacleIsDetoured) {
  const WorldObstacles obstacles = postInFront();
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);
  ASSERT_EQ(checker.check(left_), StateValidity::kValid);
  ASSERT_EQ(checker.check(right_), StateValidity::kValid);
  const MotionCheck straight = checker.checkMotion(left_, right_);
  ASSERT_FALSE(straight.valid);
  EXPECT_EQ(straight.first_failure, StateValidity::kObstacleCollision);

  const JointSpacePlanner planner(model_);
  const MoveResult result = planner.planToJoints(checker, left_, right_, 7);
  ASSERT_TRUE(result.planned()) << result.reason;
  EXPECT_FALSE(result.direct);
  EXPECT_GE(result.path.size(), 3U);
  EXPECT_TRUE(result.path.front().isApprox(left_));
  EXPECT_TRUE(result.path.back().isApprox(right_));
  expectPathValid(checker, result.path, 10.0);

  // Deterministic for a seed.
  const MoveResult again = planner.planToJoints(checker, left_, right_, 7);
  ASSERT_EQ(again.path.size(), result.path.size());
  for (std::size_t i = 0; i < again.path.size(); ++i) EXPECT_TRUE(again.path[i].isApprox(result.path[i]));
}

TEST_F(JointSpacePlannerTest, PartialShortcutsMakeADetourQuickerAndKeepItFree) {
  const WorldObstacles obstacles = postInFront();
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);
  JointSpacePlannerConfig greedy_only;
  greedy_only.partial_shortcut_checks = 0;
  const JointSpacePlanner plain(model_, greedy_only);
  const JointSpacePlanner shortcut(model_);
  double plain_s = 0.0;
  double shortcut_s = 0.0;
  for (std::uint32_t seed = 1; seed <= 8; ++seed) {
    const MoveResult a = plain.planToJoints(checker, left_, right_, seed);
    const MoveResult b = shortcut.planToJoints(checker, left_, right_, seed);
    ASSERT_TRUE(a.planned()) << a.reason;
    ASSERT_TRUE(b.planned()) << b.reason;
    EXPECT_LE(b.trajectory.duration(), a.trajectory.duration() + 1e-9) << "seed " << seed;
    EXPECT_TRUE(b.path.front().isApprox(left_));
    EXPECT_TRUE(b.path.back().isApprox(right_));
    expectPathValid(checker, b.path, 10.0);
    plain_s += a.trajectory.duration();
    shortcut_s += b.trajectory.duration();
  }
  EXPECT_LT(shortcut_s, plain_s - 0.1) << "greedy only " << plain_s << " s, with partial shortcuts " << shortcut_s << " s";
  greedy_only.partial_shortcut_checks = -1;
  EXPECT_THROW(greedy_only.validate(), std::invalid_argument);
}

TEST_F(JointSpacePlannerTest, AMovesOwnIterationCapStopsTheSearchEarlierThanTheConfigsButNeverLater) {
  const WorldObstacles obstacles = postInFront();
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);
  const JointSpacePlanner planner(model_);
  const MoveResult free_budget = planner.planToJoints(checker, left_, right_, 7);
  ASSERT_TRUE(free_budget.planned()) << free_budget.reason;
  ASSERT_GT(free_budget.iterations, 1U);
  const MoveResult capped = planner.planToJoints(checker, left_, right_, 7, PathSearch::kStraightOrRrt, 1);
  EXPECT_EQ(capped.status, MoveStatus::kNoPathFound);
  EXPECT_LE(capped.iterations, 1U);
  EXPECT_THAT(capped.reason, HasSubstr("found no path within 1 iterations"));
  const MoveResult capped_pose =
      planner.planToPose(checker, left_, model_.pose(right_, "tcp"), 7, PathSearch::kStraightOrRrt, 1);
  EXPECT_EQ(capped_pose.status, MoveStatus::kNoPathFound) << capped_pose.reason;
  // A cap above the config's budget does not raise it.
  JointSpacePlannerConfig small;
  small.max_iterations = 1;
  const MoveResult above = JointSpacePlanner(model_, small).planToJoints(checker, left_, right_, 7, PathSearch::kStraightOrRrt, 100000);
  EXPECT_THAT(above.reason, HasSubstr("found no path within 1 iterations"));
}

TEST_F(JointSpacePlannerTest, MotionIsFreeGivesCheckMotionsVerdictWhereverTheMoveIsHit) {
  // A thin plate that the sweeps cross for a few checked states only, and a box: a state
  // motionIsFree skipped would show as a move it passes and checkMotion refuses.
  WorldObstacles obstacles;
  const Eigen::Vector3d blocked = tcpWorld(front_, Eigen::Isometry3d::Identity());
  obstacles.boxes.push_back({translation(blocked.x(), blocked.y(), 0.3), Eigen::Vector3d(0.6, 0.006, 0.6)});
  obstacles.boxes.push_back({translation(-blocked.x(), blocked.y() + 0.3, 0.2), Eigen::Vector3d(0.1, 0.1, 0.4)});
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);
  std::uint32_t state = 12345;
  const auto uniform = [&](double lo, double hi) {
    state = state * 1664525U + 1013904223U;  // Numerical Recipes' LCG: the same draws everywhere
    return lo + (hi - lo) * (static_cast<double>(state >> 8) / static_cast<double>(1U << 24));
  };
  int free = 0;
  int refused = 0;
  for (int trial = 0; trial < 300; ++trial) {
    JointVector6 a = front_;
    JointVector6 b = front_;
    a[0] = uniform(-2.0, 2.0);
    b[0] = uniform(-2.0, 2.0);
    a[1] = uniform(-1.6, -0.8);
    b[1] = uniform(-1.6, -0.8);
    for (const double density : {0.25, 1.0}) {
      const bool expected = checker.checkMotion(a, b, density).valid;
      EXPECT_EQ(checker.motionIsFree(a, b, density), expected) << "trial " << trial << " density " << density;
      ++(expected ? free : refused);
    }
  }
  // Both verdicts were put to the test.
  EXPECT_GT(free, 50);
  EXPECT_GT(refused, 50);
}

TEST_F(JointSpacePlannerTest, ACoarseSearchStillReturnsOnlyDenselyCheckedPaths) {
  const WorldObstacles obstacles = postInFront();
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);
  // So coarse that the search sees only the ends of each move: it goes straight through the box,
  // the dense check refuses that, and the search runs again densely.
  JointSpacePlannerConfig config;
  config.search_density = 1e-4;
  const MoveResult result = JointSpacePlanner(model_, config).planToJoints(checker, left_, right_, 7);
  ASSERT_TRUE(result.planned()) << result.reason;
  EXPECT_FALSE(result.direct);
  EXPECT_GE(result.path.size(), 3U);
  expectPathValid(checker, result.path, 1.0);
  // The shipped share finds a path through the same scene that passes a check ten times as dense.
  const MoveResult shipped = JointSpacePlanner(model_).planToJoints(checker, left_, right_, 7);
  ASSERT_TRUE(shipped.planned()) << shipped.reason;
  expectPathValid(checker, shipped.path, 10.0);
}

TEST_F(JointSpacePlannerTest, AlongLineKeepsTheTipOnTheLineAndStopsBeforeWhatIsOnIt) {
  const JointSpacePlanner planner(model_);
  const Eigen::Isometry3d start_tip = model_.pose(front_, "tcp");
  // 12 cm sideways (the tool's x), orientation kept: clear of the ground the tool points at.
  const Eigen::Vector3d sideways = start_tip.linear().col(0);
  Eigen::Isometry3d target = start_tip;
  target.translation() += 0.12 * sideways;
  const ArmCollisionChecker open(model_, Eigen::Isometry3d::Identity(), WorldObstacles{});
  const std::vector<JointVector6> path = planner.alongLine(open, front_, target, 0.01);
  ASSERT_EQ(path.size(), 13U);
  EXPECT_TRUE(path.front().isApprox(front_));
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector3d tip = model_.pose(path[i], "tcp").translation();
    const Eigen::Vector3d on_line = start_tip.translation() + (static_cast<double>(i) / 12.0) * (target.translation() - start_tip.translation());
    EXPECT_LT((tip - on_line).norm(), 1e-6) << "point " << i;
    EXPECT_TRUE(open.checkMotion(path[i - 1], path[i]).valid) << "step " << i;
  }
  EXPECT_LT((model_.pose(path.back(), "tcp").translation() - target.translation()).norm(), 1e-6);
  // A wall across the line 8 cm out: the points stop before the gripper reaches it.
  WorldObstacles box;
  box.boxes.push_back({translation(0, 0, 0), Eigen::Vector3d(0.01, 0.3, 0.3)});
  box.boxes.front().world_T_box = start_tip;
  box.boxes.front().world_T_box.translation() += 0.08 * sideways;
  const ArmCollisionChecker blocked(model_, Eigen::Isometry3d::Identity(), box);
  const std::vector<JointVector6> short_path = planner.alongLine(blocked, front_, target, 0.01);
  ASSERT_GE(short_path.size(), 2U);
  EXPECT_LT(short_path.size(), 9U);
  for (std::size_t i = 1; i < short_path.size(); ++i) EXPECT_TRUE(blocked.checkMotion(short_path[i - 1], short_path[i]).valid);
}

TEST_F(JointSpacePlannerTest, AStraightOnlyMoveIsRefusedWhereADetourWouldBeNeeded) {
  const WorldObstacles obstacles = postInFront();
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);
  const JointSpacePlanner planner(model_);
  const MoveResult refused = planner.planToJoints(checker, left_, right_, 7, PathSearch::kStraightOnly);
  EXPECT_FALSE(refused.planned());
  EXPECT_EQ(refused.status, MoveStatus::kNoPathFound);
  EXPECT_TRUE(refused.path.empty());
  EXPECT_NE(refused.reason.find("no detour was allowed"), std::string::npos) << refused.reason;
  EXPECT_NE(refused.reason.find(std::string(toString(StateValidity::kObstacleCollision))), std::string::npos)
      << refused.reason;
  // Which link meets what, and where: "an obstacle" alone leaves the user guessing.
  EXPECT_NE(refused.reason.find(" touches "), std::string::npos) << refused.reason;
  EXPECT_NE(refused.reason.find(" at ("), std::string::npos) << refused.reason;
  // The same move with nothing in the way is the straight one.
  const ArmCollisionChecker open(model_, Eigen::Isometry3d::Identity(), WorldObstacles{});
  const MoveResult straight = planner.planToJoints(open, left_, right_, 7, PathSearch::kStraightOnly);
  ASSERT_TRUE(straight.planned()) << straight.reason;
  EXPECT_TRUE(straight.direct);
}

TEST_F(JointSpacePlannerTest, MovesThatCannotBeValidatedAreRefusedWithAReason) {
  const WorldObstacles obstacles = postInFront();
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);

  JointSpacePlannerConfig config;
  config.max_iterations = 1;
  const MoveResult starved = JointSpacePlanner(model_, config).planToJoints(checker, left_, right_);
  EXPECT_EQ(starved.status, MoveStatus::kNoPathFound);
  EXPECT_TRUE(starved.path.empty());
  EXPECT_THAT(starved.reason, HasSubstr("RRT-Connect found no path within 1 iterations"));

  const JointSpacePlanner planner(model_);
  const MoveResult into = planner.planToJoints(checker, left_, front_);
  EXPECT_EQ(into.status, MoveStatus::kGoalInvalid);
  EXPECT_THAT(into.reason, HasSubstr("collision with an obstacle"));
  EXPECT_TRUE(into.path.empty());

  const MoveResult from = planner.planToJoints(checker, front_, left_);
  EXPECT_EQ(from.status, MoveStatus::kStartInvalid);

  // A pose inside the box: every IK solution collides.
  Eigen::Isometry3d inside = model_.pose(front_, "tcp");
  const Eigen::Vector3d blocked = tcpWorld(front_, Eigen::Isometry3d::Identity());
  inside.translation() = Eigen::Vector3d(blocked.x(), blocked.y(), 0.2);
  const MoveResult pose = planner.planToPose(checker, left_, inside);
  EXPECT_EQ(pose.status, MoveStatus::kGoalInvalid);
  EXPECT_THAT(pose.reason, HasSubstr("IK solutions within the limits are invalid"));

  const MoveResult far = planner.planToPose(checker, left_, translation(3.0, 0.0, 0.5));
  EXPECT_EQ(far.status, MoveStatus::kNoIkSolution);
  EXPECT_THAT(far.reason, HasSubstr("no IK solution within the joint limits for tcp"));
}

TEST_F(JointSpacePlannerTest, CancellationEndsAnRrtConnectSearch) {
  const WorldObstacles obstacles = postInFront();
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);
  ASSERT_FALSE(checker.checkMotion(left_, right_).valid);  // the search is needed

  JointSpacePlanner planner(model_);
  int asked = 0;
  planner.setCancellation([&asked] {
    ++asked;
    return true;
  });
  const MoveResult cancelled = planner.planToJoints(checker, left_, right_, 7);
  EXPECT_EQ(cancelled.status, MoveStatus::kCancelled);
  EXPECT_TRUE(cancelled.path.empty());
  EXPECT_GE(asked, 1);
  EXPECT_EQ(cancelled.iterations, 0U);  // asked before the first iteration
  EXPECT_THAT(cancelled.reason, HasSubstr("cancelled"));

  // Never cancelled: the same search succeeds, so the status above came from the cancellation.
  planner.setCancellation([] { return false; });
  EXPECT_TRUE(planner.planToJoints(checker, left_, right_, 7).planned());
  // A free straight move needs no search and is never cancelled.
  planner.setCancellation([] { return true; });
  const ArmCollisionChecker open(model_, Eigen::Isometry3d::Identity(), WorldObstacles{});
  EXPECT_TRUE(planner.planToJoints(open, left_, right_).planned());
}

TEST_F(JointSpacePlannerTest, PlanToPoseEndsAtThePose) {
  const Eigen::Isometry3d world_T_a = translation(0.2, -0.1, 0.0);
  const ArmCollisionChecker checker(model_, world_T_a, {});
  const JointSpacePlanner planner(model_);
  const Eigen::Isometry3d target = world_T_a * model_.pose(right_, "tcp");
  const MoveResult result = planner.planToPose(checker, left_, target);
  ASSERT_TRUE(result.planned()) << result.reason;
  const Eigen::Isometry3d reached = world_T_a * model_.pose(result.path.back(), "tcp");
  EXPECT_LT((reached.translation() - target.translation()).norm(), 1e-6);
  EXPECT_LT(Eigen::AngleAxisd(reached.linear().transpose() * target.linear()).angle(), 1e-6);
}

TEST_F(JointSpacePlannerTest, TheTwoArmsNeverCollide) {
  const JointVector6 b_reaching = front_;  // arm B reaches into the space arm A sweeps
  ArmCollisionChecker a_checker(model_, Eigen::Isometry3d::Identity(), {});
  a_checker.setOtherArm(model_, world_T_b_, {b_reaching});
  ASSERT_EQ(a_checker.check(left_), StateValidity::kValid);
  ASSERT_EQ(a_checker.check(right_), StateValidity::kValid);
  const MotionCheck straight = a_checker.checkMotion(left_, right_);
  ASSERT_FALSE(straight.valid);
  EXPECT_EQ(straight.first_failure, StateValidity::kOtherArmCollision);

  const JointSpacePlanner planner(model_);
  const MoveResult result = planner.planToJoints(a_checker, left_, right_, 3);
  ASSERT_TRUE(result.planned()) << result.reason;
  expectPathValid(a_checker, result.path, 10.0);

  // Seen from arm B: it is clear of arm A at every state of A's path (10x density).
  std::vector<Eigen::VectorXd> a_states;
  for (std::size_t i = 0; i + 1 < result.path.size(); ++i) {
    const int n = a_checker.motionStates(result.path[i], result.path[i + 1], 10.0);
    for (int k = 0; k < n; ++k) {
      a_states.emplace_back(result.path[i] + (result.path[i + 1] - result.path[i]) * (static_cast<double>(k) / (n - 1)));
    }
  }
  ArmCollisionChecker b_checker(model_, world_T_b_, {});
  b_checker.setOtherArm(model_, Eigen::Isometry3d::Identity(), a_states);
  EXPECT_EQ(b_checker.check(b_reaching), StateValidity::kValid);
  // ...and that check can fail: A's straight sweep does hit B.
  b_checker.setOtherArm(model_, Eigen::Isometry3d::Identity(), {Eigen::VectorXd(front_)});
  EXPECT_EQ(b_checker.check(b_reaching), StateValidity::kOtherArmCollision);

  // The other arm's planned trajectory counts, not only its current state.
  a_checker.setOtherArm(model_, world_T_b_, {joints(1.2, -1.2, 1.5, -1.8, -1.5708, 0.0), b_reaching});
  EXPECT_EQ(a_checker.check(front_), StateValidity::kOtherArmCollision);
  a_checker.clearOtherArm();
  EXPECT_EQ(a_checker.check(front_), StateValidity::kValid);
}

// The two arms as the shipped sim/scenes/paper_two_apples.yaml places them (read from it, so
// that a change there is checked here): bases 1.2 m apart, both 1 m up on pedestals, no yaw.
class TwoArmSceneTest : public JointSpacePlannerTest {
 protected:
  TwoArmSceneTest() {
    const YAML::Node arms =
        YAML::LoadFile(std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/paper_two_apples.yaml")["arms"];
    const auto base = [&](const char* arm) {
      const YAML::Node xyz = arms[arm]["base_xyz"];
      return translation(xyz[0].as<double>(), xyz[1].as<double>(), xyz[2].as<double>());
    };
    const auto initial = [&](const char* arm) {
      const YAML::Node q = arms[arm]["initial_q_deg"];
      JointVector6 out;
      for (int j = 0; j < 6; ++j) out[j] = q[static_cast<std::size_t>(j)].as<double>() * std::numbers::pi / 180.0;
      return out;
    };
    const Eigen::Isometry3d root_T_base = model_.pose(Eigen::VectorXd::Zero(6), "base");
    grasp_base_ = base("grasp");
    grasp_root_ = grasp_base_ * root_T_base.inverse();
    search_root_ = base("search") * root_T_base.inverse();
    grasp_initial_ = initial("grasp");
    search_initial_ = initial("search");
  }
  Eigen::Isometry3d grasp_base_;
  Eigen::Isometry3d grasp_root_;
  Eigen::Isometry3d search_root_;
  JointVector6 grasp_initial_;
  JointVector6 search_initial_;
};

TEST_F(TwoArmSceneTest, TheShippedInitialPosesAreFree) {
  ASSERT_NEAR((grasp_base_.translation() - search_root_.translation()).head<2>().norm(), 1.2, 1e-9);
  ArmCollisionChecker grasp(model_, grasp_root_, {});
  ArmCollisionChecker search(model_, search_root_, {});
  EXPECT_EQ(grasp.explain(grasp_initial_).describe(), "valid");
  EXPECT_EQ(search.explain(search_initial_).describe(), "valid");
  grasp.setOtherArm(model_, search_root_, {Eigen::VectorXd(search_initial_)});
  search.setOtherArm(model_, grasp_root_, {Eigen::VectorXd(grasp_initial_)});
  EXPECT_EQ(grasp.check(grasp_initial_), StateValidity::kValid);
  EXPECT_EQ(search.check(search_initial_), StateValidity::kValid);
}

TEST_F(TwoArmSceneTest, ReachingIntoTheOtherArmIsRefusedNamingBothLinks) {
  ArmCollisionChecker grasp(model_, grasp_root_, {});
  grasp.setOtherArm(model_, search_root_, {Eigen::VectorXd(search_initial_)});
  // The Grasp arm's tcp at the Search arm's wrist 1, the tool pointing away from its own base.
  const Eigen::Vector3d wrist = search_root_ * model_.pose(search_initial_, "wrist_1_link").translation();
  const Eigen::Vector3d z = (wrist - grasp_base_.translation()).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();
  tip.linear() << x, z.cross(x), z;
  tip.translation() = wrist;
  const JointSpacePlanner planner(model_);
  const std::vector<JointVector6> solutions = planner.ik().solveNear(grasp_base_.inverse() * tip, grasp_initial_);
  ASSERT_FALSE(solutions.empty());
  const CollisionDetail detail = grasp.explain(solutions.front());
  EXPECT_EQ(detail.validity, StateValidity::kOtherArmCollision);
  EXPECT_EQ(detail.link, "gripper_link");
  EXPECT_EQ(detail.other, "wrist_1_link");
  EXPECT_EQ(detail.other_configuration, 0);
  EXPECT_EQ(detail.describe(),
            "collision with the other arm: gripper_link touches the other arm's wrist_1_link (its configuration 0)");
  // Without the other arm the same configuration is free: the refusal is the other arm's.
  grasp.clearOtherArm();
  EXPECT_EQ(grasp.check(solutions.front()), StateValidity::kValid);

  grasp.setOtherArm(model_, search_root_, {Eigen::VectorXd(search_initial_)});
  const MoveResult move = planner.planToPose(grasp, grasp_initial_, tip);
  EXPECT_EQ(move.status, MoveStatus::kGoalInvalid);
  EXPECT_THAT(move.reason, HasSubstr("touches the other arm's"));
  EXPECT_TRUE(move.path.empty());
}

TEST_F(JointSpacePlannerTest, AMoveThroughTheOtherArmsPlannedSweepIsRefused) {
  // Arm B will sweep from its left to its right through the space in front of both arms;
  // arm A moves from its left into that space.
  const JointTrajectory b_plan = timeParameterize({left_, right_}, JointVector6::Constant(1.0), 2.0);
  ArmCollisionChecker a_checker(model_, Eigen::Isometry3d::Identity(), {});
  // Where B is now and where it will stop are both clear of A's move...
  a_checker.setOtherArm(model_, world_T_b_, {Eigen::VectorXd(left_), Eigen::VectorXd(right_)});
  ASSERT_TRUE(a_checker.checkMotion(left_, front_).valid);
  a_checker.setOtherArm(model_, world_T_b_, left_, JointTrajectory{});
  EXPECT_EQ(a_checker.otherArmConfigurations(), 1);
  ASSERT_TRUE(a_checker.checkMotion(left_, front_).valid);
  // ...but not B on its way.
  a_checker.setOtherArm(model_, world_T_b_, left_, b_plan);
  EXPECT_GT(a_checker.otherArmConfigurations(), 100);  // 2.4 rad of pan sampled at <= 1 cm of travel
  const MotionCheck into = a_checker.checkMotion(left_, front_);
  EXPECT_FALSE(into.valid);
  EXPECT_EQ(into.first_failure, StateValidity::kOtherArmCollision);
  const MoveResult refused = JointSpacePlanner(model_).planToJoints(a_checker, left_, front_);
  EXPECT_EQ(refused.status, MoveStatus::kGoalInvalid);
  EXPECT_THAT(refused.reason, HasSubstr("collision with the other arm: "));

  // A move A may make is clear of B's whole sweep, re-checked at 3x the sample density
  // without the samples' inflation.
  const JointVector6 a_up = joints(1.2, -1.9, 0.6, -1.8, -1.5708, 0.0);
  ASSERT_TRUE(a_checker.checkMotion(left_, a_up).valid);
  const int n = a_checker.motionStates(left_, right_, 3.0);
  std::vector<Eigen::VectorXd> b_dense;
  for (int k = 0; k < n; ++k) b_dense.emplace_back(left_ + (right_ - left_) * (static_cast<double>(k) / (n - 1)));
  ArmCollisionChecker dense(model_, Eigen::Isometry3d::Identity(), {});
  dense.setOtherArm(model_, world_T_b_, b_dense);
  EXPECT_TRUE(dense.checkMotion(left_, a_up, 3.0).valid);
}

TEST_F(JointSpacePlannerTest, TimingRespectsVelocityAndAccelerationLimits) {
  const WorldObstacles obstacles = postInFront();
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), obstacles);
  JointSpacePlannerConfig config;
  config.acceleration_limit = 2.0;
  config.velocity_scale = 0.5;
  const MoveResult result = JointSpacePlanner(model_, config).planToJoints(checker, left_, right_, 7);
  ASSERT_TRUE(result.planned()) << result.reason;
  const JointTrajectory& trajectory = result.trajectory;
  ASSERT_EQ(trajectory.segments.size(), result.path.size() - 1);
  const double duration = trajectory.duration();
  ASSERT_GT(duration, 0.0);

  double peak_acceleration = 0.0;
  const double dt = 1e-3;
  JointTrajectorySample previous = trajectory.sample(0.0);
  EXPECT_TRUE(previous.position.isApprox(left_));
  EXPECT_LT(previous.velocity.norm(), 1e-12);
  for (double t = dt; t <= duration; t += dt) {
    const JointTrajectorySample s = trajectory.sample(t);
    for (int j = 0; j < 6; ++j) {
      const double v_limit = model_.joints()[static_cast<std::size_t>(j)].limits.velocity * 0.5;
      EXPECT_LE(std::abs(s.velocity[j]), v_limit * (1.0 + 1e-9)) << "joint " << j << " at " << t;
      EXPECT_LE(std::abs(s.acceleration[j]), 2.0 * (1.0 + 1e-9)) << "joint " << j << " at " << t;
      peak_acceleration = std::max(peak_acceleration, std::abs(s.acceleration[j]));
    }
    // Positions integrate the velocities (trapezoid rule, exact up to the ramps' curvature).
    const JointVector6 integrated = previous.position + 0.5 * dt * (previous.velocity + s.velocity);
    EXPECT_LT((integrated - s.position).cwiseAbs().maxCoeff(), 1e-5) << "at " << t;
    previous = s;
  }
  EXPECT_TRUE(trajectory.sample(duration).position.isApprox(right_));
  EXPECT_LT(trajectory.sample(duration).velocity.norm(), 1e-12);
  // It uses what it is allowed: the limits are reached, not just respected.
  EXPECT_GT(peak_acceleration, 2.0 * 0.999);
  // At every waypoint the arm is at rest on the validated path.
  for (const TrajectorySegment& seg : trajectory.segments) {
    EXPECT_LT(trajectory.sample(seg.start_time_s).velocity.norm(), 1e-9);
  }
}

TEST_F(JointSpacePlannerTest, TrapezoidReachesCruiseOnLongMoves) {
  const JointVector6 v = JointVector6::Constant(1.0);
  const JointTrajectory t = timeParameterize({JointVector6::Zero(), joints(3.0, 0.0, 0.0, 0.0, 0.0, 0.0)}, v, 2.0);
  ASSERT_EQ(t.segments.size(), 1U);
  // 3 rad at 1 rad/s with 2 rad/s^2 ramps: 0.5 s up, 0.5 s down, 2.5 s cruising.
  EXPECT_NEAR(t.duration(), 3.5, 1e-12);
  EXPECT_NEAR(t.sample(1.75).velocity[0], 1.0, 1e-12);
  EXPECT_NEAR(t.sample(1.75).position[0], 1.5, 1e-12);
  // Short: triangular, never reaching 1 rad/s.
  const JointTrajectory s = timeParameterize({JointVector6::Zero(), joints(0.0, 0.0, 0.0, 0.0, 0.0, 0.18)}, v, 2.0);
  EXPECT_NEAR(s.duration(), 0.6, 1e-12);
  EXPECT_NEAR(s.sample(0.3).velocity[5], 0.6, 1e-12);
}

TEST_F(JointSpacePlannerTest, AsOneMoveTheArmPassesTheInnerWaypointsAtSpeedOnTheSegmentsChecked) {
  // IK points along a line: four segments that nearly line up.
  const std::vector<JointVector6> path{joints(0.0, -1.2, 1.5, -1.8, -1.5, 0.0), joints(0.10, -1.15, 1.45, -1.80, -1.5, 0.01),
                                       joints(0.21, -1.09, 1.41, -1.81, -1.5, 0.02), joints(0.30, -1.04, 1.36, -1.82, -1.5, 0.02),
                                       joints(0.42, -0.98, 1.30, -1.82, -1.5, 0.03)};
  const JointVector6 v(3.0, 3.0, 3.0, 3.2, 3.2, 3.2);
  const double a = 5.0;
  const JointTrajectory apart = timeParameterize(path, v, a);
  const JointTrajectory one = timeAsOneMove(path, v, a);
  ASSERT_EQ(one.segments.size(), 4U);
  // Stopping at each point costs each segment's ramps: one ramp up and one down instead.
  EXPECT_LT(one.duration(), 0.6 * apart.duration()) << one.duration() << " s against " << apart.duration() << " s";
  EXPECT_LT(one.sample(0.0).velocity.norm(), 1e-12);
  EXPECT_LT(one.sample(one.duration()).velocity.norm(), 1e-12);
  EXPECT_TRUE(one.sample(one.duration()).position.isApprox(path.back(), 1e-12));
  for (std::size_t i = 1; i < one.segments.size(); ++i) {
    const double at = one.segments[i].start_time_s;
    EXPECT_TRUE(one.sample(at).position.isApprox(path[i], 1e-9)) << "waypoint " << i;
    EXPECT_GT(one.sample(at).velocity.norm(), 0.05) << "the arm stops at waypoint " << i;
  }
  // Every sample on the straight joint move of its segment, within every joint's limits.
  for (int k = 0; k <= 2000; ++k) {
    const double t = one.duration() * k / 2000.0;
    const JointTrajectorySample q = one.sample(t);
    const auto seg = std::find_if(one.segments.begin(), one.segments.end(),
                                  [&](const TrajectorySegment& s) { return t <= s.start_time_s + s.duration_s + 1e-12; });
    ASSERT_NE(seg, one.segments.end());
    const JointVector6 along = seg->to - seg->from;
    const double f = (q.position - seg->from).dot(along) / along.squaredNorm();
    EXPECT_GE(f, -1e-9);
    EXPECT_LE(f, 1.0 + 1e-9);
    EXPECT_LT((q.position - (seg->from + f * along)).norm(), 1e-9) << "off segment at " << t << " s";
    for (int j = 0; j < 6; ++j) {
      EXPECT_LE(std::abs(q.velocity[j]), v[j] * (1.0 + 1e-9)) << "joint " << j << " at " << t << " s";
      EXPECT_LE(std::abs(q.acceleration[j]), a * (1.0 + 1e-9)) << "joint " << j << " at " << t << " s";
    }
  }
  // One segment: the same move either way.
  const JointTrajectory single = timeAsOneMove({path[0], path[4]}, v, a);
  EXPECT_NEAR(single.duration(), timeParameterize({path[0], path[4]}, v, a).duration(), 1e-12);
  // Slowed as a whole: twice the time, the same places.
  JointTrajectory slow = one;
  stretchTrajectory(slow, 2.0);
  EXPECT_NEAR(slow.duration(), 2.0 * one.duration(), 1e-12);
  for (int k = 0; k <= 20; ++k) {
    const double t = one.duration() * k / 20.0;
    EXPECT_TRUE(slow.sample(2.0 * t).position.isApprox(one.sample(t).position, 1e-9)) << t;
  }
}

TEST_F(JointSpacePlannerTest, ASampledTrajectoryNeverPassesTheEndsOfItsSegmentsNotEvenByRounding) {
  // A move that ends with wrist_3 at its limit, -2 pi: every sample within the limits, or the
  // controller (the sim) refuses the whole trajectory. From + 1.0 * (to - from) rounds past `to`
  // for some starts.
  const double lower = model_.joints()[5].limits.lower;
  ASSERT_NEAR(lower, -2.0 * std::numbers::pi, 1e-12);
  int samples = 0;
  for (int k = 0; k < 400; ++k) {
    const double from = -6.2 + 12.4 * k / 400.0 + 1e-7 * k;
    const JointTrajectory t =
        timeParameterize({joints(0.0, -1.2, 1.5, -1.8, -1.5708, from), joints(0.0, -1.2, 1.5, -1.8, -1.5708, lower)},
                         JointVector6::Constant(3.0), 2.0);
    for (int i = 0; i <= 20; ++i) {
      const double at = t.duration() * (1.0 - 1e-3 * i / 20.0);
      EXPECT_GE(t.sample(at).position[5], lower) << "from " << from << " at " << at << " of " << t.duration() << " s";
      ++samples;
    }
  }
  EXPECT_EQ(samples, 400 * 21);
}

TEST_F(JointSpacePlannerTest, BadArgumentsThrowNamingTheValue) {
  CollisionCheckConfig bad;
  bad.max_joint_step_rad = 0.0;
  EXPECT_THAT([&] { (void)ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), {}, bad); },
              ::testing::ThrowsMessage<std::invalid_argument>(
                  HasSubstr("CollisionCheckConfig.max_joint_step_rad = 0 is invalid: it must be in (0, 0.1] rad")));
  JointSpacePlannerConfig config;
  config.acceleration_limit = -1.0;
  EXPECT_THAT([&] { (void)JointSpacePlanner(model_, config); },
              ::testing::ThrowsMessage<std::invalid_argument>(
                  HasSubstr("JointSpacePlannerConfig.acceleration_limit = -1 is invalid")));
  JointSpacePlannerConfig coarse;
  coarse.search_density = 0.0;
  EXPECT_THAT([&] { (void)JointSpacePlanner(model_, coarse); },
              ::testing::ThrowsMessage<std::invalid_argument>(
                  HasSubstr("JointSpacePlannerConfig.search_density = 0 is invalid: it must be in (0, 1]")));
  WorldObstacles obstacles;
  obstacles.boxes.push_back({Eigen::Isometry3d::Identity(), Eigen::Vector3d(0.1, -0.1, 0.1)});
  EXPECT_THAT([&] { (void)ArmCollisionChecker(model_, Eigen::Isometry3d::Identity(), obstacles); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("WorldObstacles.boxes: size")));
  const ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), {});
  EXPECT_THAT([&] { (void)checker.checkMotion(Eigen::VectorXd::Zero(6), Eigen::VectorXd::Zero(4)); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("the move's end has 4 entries")));
}

TEST_F(JointSpacePlannerTest, ReplacedObstaclesBlockAndFreeAMove) {
  // A wall of voxels across the space the straight left -> right move sweeps, as the arm's wood
  // map adds it after the checker was built with the ground only.
  const Eigen::Vector3d blocked = tcpWorld(front_, Eigen::Isometry3d::Identity());
  WorldObstacles wall;
  for (double dx = -0.1; dx <= 0.1; dx += 0.02) {
    for (double dz = -0.1; dz <= 0.1; dz += 0.02) wall.occupied_points.emplace_back(blocked.x() + dx, blocked.y(), blocked.z() + dz);
  }
  wall.occupied_points_name = "the tree (wood map, 121 voxels)";
  ArmCollisionChecker checker(model_, Eigen::Isometry3d::Identity(), {});
  ASSERT_TRUE(checker.checkMotion(left_, right_).valid);

  checker.setObstacles(wall);
  const MotionCheck through = checker.checkMotion(left_, right_);
  EXPECT_FALSE(through.valid);
  EXPECT_EQ(through.first_failure, StateValidity::kObstacleCollision);
  const CollisionDetail detail = checker.explain(front_);
  EXPECT_EQ(detail.validity, StateValidity::kObstacleCollision);
  EXPECT_THAT(detail.describe(), HasSubstr("touches the tree (wood map, 121 voxels)"));
  const JointSpacePlanner planner(model_);
  const MoveResult refused = planner.planToJoints(checker, left_, front_);
  EXPECT_EQ(refused.status, MoveStatus::kGoalInvalid);
  EXPECT_THAT(refused.reason, HasSubstr("the tree (wood map, 121 voxels)"));

  // A bad obstacle is refused and leaves the wall in place.
  WorldObstacles bad;
  bad.spheres.push_back({Eigen::Vector3d::Zero(), -1.0});
  EXPECT_THROW(checker.setObstacles(bad), std::invalid_argument);
  EXPECT_FALSE(checker.checkMotion(left_, right_).valid);

  // Without the voxels (the ground kept) the same move is free again, and the ground still counts.
  checker.setObstacles(WorldObstacles{});
  EXPECT_TRUE(checker.checkMotion(left_, right_).valid);
  EXPECT_EQ(checker.check(joints(0.0, 0.5, 0.0, 0.0, 0.0, 0.0)), StateValidity::kGroundCollision);
}

}  // namespace
}  // namespace coharvest::planning
