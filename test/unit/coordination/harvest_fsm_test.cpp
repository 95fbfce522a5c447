// HarvestCoordinator table-tested against scripted arms. FakeArms only records what the
// coordinator asks for and answers as a test tells it to: no middleware, no simulator.
#include "coharvest/coordination/harvest_fsm.hpp"

#include <deque>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace coharvest::coordination {
namespace {

using planning::kNoNode;
using planning::NodeColour;
using planning::NodeId;
using planning::ObservingArm;

const Eigen::Vector3d kGraspHome(0.0, 0.40, 0.50);
const Eigen::Vector3d kAppleA(0.10, 0.60, 0.60);
const Eigen::Vector3d kAppleB(-0.20, 0.60, 0.50);

planning::AppleObservation seen(ObservingArm arm, const Eigen::Vector3d& where, double time_s) {
  planning::AppleObservation o;
  o.arm = arm;
  o.location_world = where;
  o.diameter_m = 0.075;
  o.time_s = time_s;
  return o;
}

CommandReport ok() {
  CommandReport report;
  report.succeeded = true;
  return report;
}

CommandReport failed(const std::string& reason, bool target_absent = false) {
  CommandReport report;
  report.succeeded = false;
  report.reason = reason;
  report.target_absent = target_absent;
  return report;
}

// What the process wrapper builds from an ArmStatus whose error_text is `reason`.
CommandReport failedAsTheArmSays(const std::string& reason) {
  CommandReport report = failed(reason);
  report.arm_state_failure = isArmStateFailure(reason);
  report.blocked_waypoint = blockedWaypointOf(reason);
  report.unreachable_waypoint = unreachableWaypointOf(reason);
  return report;
}

// Collects the commands sent to each arm, in order.
class FakeArms {
 public:
  void receive(const std::vector<CommandRequest>& commands) {
    for (const CommandRequest& command : commands) {
      log.push_back(command);
      (command.arm == ArmRole::kGrasp ? grasp : search).push_back(command);
    }
  }
  CommandRequest lastFor(ArmRole arm) const {
    const auto& list = arm == ArmRole::kGrasp ? grasp : search;
    EXPECT_FALSE(list.empty());
    return list.empty() ? CommandRequest{} : list.back();
  }
  std::vector<CommandRequest> log;
  std::vector<CommandRequest> grasp;
  std::vector<CommandRequest> search;
};

class HarvestFsmTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = std::filesystem::temp_directory_path() /
            ("coharvest_fsm_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::remove(path_);
    open();
  }
  void TearDown() override {
    coordinator_.reset();
    journal_.reset();
    std::filesystem::remove(path_);
  }
  void open(CoordinatorConfig config = {}) {
    coordinator_.reset();
    journal_.reset();
    journal_ = std::make_unique<HarvestJournal>(
        path_, planning::SphericalShellWorkspace::ur5(Eigen::Vector3d::Zero()).predicate(),
        planning::AppleGraphConfig{}, false);
    coordinator_ = std::make_unique<HarvestCoordinator>(*journal_, config);
  }
  // Answers the active command of `arm`.
  void answer(ArmRole arm, const CommandReport& report) {
    const std::optional<CommandRequest> active = coordinator_->activeCommand(arm);
    ASSERT_TRUE(active.has_value()) << "no active command for " << toString(arm);
    arms_.receive(coordinator_->onCommandResult(arm, active->id, report, now_ += 1.0));
  }
  CommandKind activeKind(ArmRole arm) const {
    const std::optional<CommandRequest> active = coordinator_->activeCommand(arm);
    return active ? active->kind : CommandKind::kStop;
  }
  void observe(ObservingArm arm, const Eigen::Vector3d& where) {
    arms_.receive(coordinator_->onObservation(seen(arm, where, now_), now_));
  }
  // Runs the Grasp arm through approach, verify and place for its current target.
  void pickCurrentTarget() {
    ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kApproachAndGrasp);
    answer(ArmRole::kGrasp, ok());
    ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kVerifyEmpty);
    answer(ArmRole::kGrasp, ok());
    ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
    answer(ArmRole::kGrasp, ok());
  }
  // Apple A picked, then the MOVE_ALONG to B: back through A's viewpoint, then the Search
  // arm's two planner waypoints (-0.10, 0.50, 0.50) and (-0.18, 0.52, 0.50), B's only way.
  void pickAThenHeadForBByThePlannersPath() {
    startAndScan();
    answer(ArmRole::kSearch, ok());
    answer(ArmRole::kGrasp, ok());
    answer(ArmRole::kGrasp, ok());
    arms_.receive(coordinator_->onPathProposal(0, 2, {{-0.10, 0.50, 0.50}, {-0.18, 0.52, 0.50}}, now_));
    answer(ArmRole::kSearch, ok());
    pickCurrentTarget();
  }
  // A PLACE that fails blocked with the apple still in the cup.
  CommandReport blockedHolding() const {
    CommandReport blocked = failed("to the bin drop point: blocked: the arm stopped short");
    blocked.holding_apple = true;
    return blocked;
  }
  // Apple A in the cup, its PLACE and the placing_held retry both blocked.
  void blockBothPlacesOfAppleA() {
    ASSERT_NO_FATAL_FAILURE(graspAppleA());
    answer(ArmRole::kGrasp, ok());
    ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
    answer(ArmRole::kGrasp, blockedHolding());
    ASSERT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
    answer(ArmRole::kGrasp, blockedHolding());  // blocked again, from where the first one stopped
    ASSERT_EQ(coordinator_->graspState(), GraspState::kReturningHeld);
  }
  // Drives the Grasp arm to apple A (node 1) and lets the approach succeed: A is in the cup.
  void graspAppleA() {
    startAndScan();
    answer(ArmRole::kSearch, ok());
    answer(ArmRole::kGrasp, ok());
    answer(ArmRole::kGrasp, ok());
    ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kApproachAndGrasp);
    answer(ArmRole::kGrasp, ok());
    ASSERT_EQ(coordinator_->graspState(), GraspState::kVerifying);
  }
  // After startAndScan, the Search arm's two path requests for B fail: B is unconnected.
  void searchArmGivesUpOnB() {
    startAndScan();
    answer(ArmRole::kSearch, ok());
    answer(ArmRole::kSearch, failed("no viewpoint"));
    answer(ArmRole::kSearch, failed("no viewpoint"));
    ASSERT_EQ(journal_->progress().unconnected.count(2), 1U);
    ASSERT_EQ(coordinator_->searchState(), SearchState::kWaitingForWork);
  }
  // Start, Grasp arm sees A during its scan, Search arm sees B; both scans end.
  void startAndScan() {
    arms_.receive(coordinator_->start(kGraspHome, now_));
    ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kScan);
    ASSERT_EQ(activeKind(ArmRole::kSearch), CommandKind::kScan);
    observe(ObservingArm::kGraspArm, kAppleA);
    observe(ObservingArm::kSearchArm, kAppleB);
  }

  std::filesystem::path path_;
  std::unique_ptr<HarvestJournal> journal_;
  std::unique_ptr<HarvestCoordinator> coordinator_;
  FakeArms arms_;
  double now_ = 0.0;
};

TEST_F(HarvestFsmTest, SeedPaperTwoAppleCase) {
  startAndScan();
  EXPECT_EQ(journal_->graph().node(1).colour, NodeColour::kRed);   // A: registered by the Grasp arm
  EXPECT_EQ(journal_->graph().node(2).colour, NodeColour::kBlue);  // B: only the Search arm saw it

  // The Search arm goes for the lone blue node with the Grasp arm's subgraph as goals.
  answer(ArmRole::kSearch, ok());
  ASSERT_EQ(coordinator_->searchState(), SearchState::kConnecting);
  const CommandRequest connect = arms_.lastFor(ArmRole::kSearch);
  EXPECT_EQ(connect.kind, CommandKind::kConnectBlueNode);
  EXPECT_EQ(connect.target, 2U);
  ASSERT_EQ(connect.goal_nodes.size(), 1U);
  EXPECT_EQ(connect.goal_nodes[0].id, 0U);

  // The Grasp arm picks A, the nearest red node.
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  EXPECT_EQ(coordinator_->currentTarget(), 1U);
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kApproaching);

  // Meanwhile In-Image RRT-Connect connects B.
  arms_.receive(coordinator_->onPathProposal(0, 2, {{-0.10, 0.50, 0.50}, {-0.18, 0.52, 0.50}}, now_));
  answer(ArmRole::kSearch, ok());
  EXPECT_EQ(coordinator_->searchState(), SearchState::kWaitingForWork);

  pickCurrentTarget();
  EXPECT_EQ(journal_->progress().picked.count(1), 1U);
  EXPECT_EQ(journal_->graph().node(1).colour, NodeColour::kGreen);  // verified empty, kept as a waypoint

  // Next target: B, through the proposed path, registered on arrival, then picked.
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  EXPECT_EQ(coordinator_->currentTarget(), 2U);
  const CommandRequest travel = arms_.lastFor(ArmRole::kGrasp);
  ASSERT_EQ(travel.waypoints.size(), 3U);  // back through A's old viewpoint, then the two planner waypoints
  EXPECT_TRUE(travel.waypoints.back().isApprox(Eigen::Vector3d(-0.18, 0.52, 0.50)));
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kRegistering);
  observe(ObservingArm::kGraspArm, kAppleB);
  EXPECT_EQ(journal_->graph().node(2).colour, NodeColour::kRed);
  answer(ArmRole::kGrasp, ok());
  pickCurrentTarget();

  EXPECT_EQ(journal_->progress().picked, (std::set<NodeId>{1, 2}));
  // The picks may have uncovered apples: the Search arm rescans (it was told at the first
  // pick), the Grasp arm waits for it, then rescans itself before finishing.
  EXPECT_EQ(coordinator_->graspState(), GraspState::kWaitingForWork);
  ASSERT_EQ(activeKind(ArmRole::kSearch), CommandKind::kScan);
  answer(ArmRole::kSearch, ok());
  EXPECT_EQ(coordinator_->searchState(), SearchState::kWaitingForWork);
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kScan);
  EXPECT_FALSE(coordinator_->finished());
  answer(ArmRole::kGrasp, ok());  // nothing new: no further round
  EXPECT_EQ(coordinator_->graspState(), GraspState::kFinished);
  EXPECT_TRUE(coordinator_->finished());
}

TEST(BlockedWaypointOf, ReadsTheWaypointOfABlockedMoveOnly) {
  EXPECT_EQ(blockedWaypointOf("waypoint 2/3 (-0.100, 0.500, 0.500): blocked: the arm stopped 0.4 rad short of the goal"),
            std::optional<int>(2));
  EXPECT_EQ(blockedWaypointOf("waypoint 1/1 (0.1, 0.2, 0.3): no path found"), std::nullopt);
  EXPECT_EQ(blockedWaypointOf("pre-grasp (0.1, 0.2, 0.3): blocked: the arm stopped"), std::nullopt);
  EXPECT_EQ(blockedWaypointOf("waypoint /3: blocked: "), std::nullopt);
  EXPECT_EQ(blockedWaypointOf("waypoint 0/3 (0, 0, 0): blocked: "), std::nullopt);
}

TEST_F(HarvestFsmTest, ALegAMoveWasBlockedOnIsNotTravelledAgain) {
  // To B after picking A: back through A's viewpoint, then the two planner waypoints; the
  // traversal fails with `reason`. Returns how many MOVE_ALONGs went for B.
  const auto travelToBFailing = [&](const std::string& reason) {
    coordinator_.reset();
    journal_.reset();
    std::filesystem::remove(path_);
    arms_ = FakeArms{};
    open();
    pickAThenHeadForBByThePlannersPath();
    EXPECT_EQ(coordinator_->currentTarget(), 2U);
    EXPECT_EQ(arms_.lastFor(ArmRole::kGrasp).waypoints.size(), 3U);
    answer(ArmRole::kGrasp, failedAsTheArmSays(reason));
    return std::count_if(arms_.grasp.begin(), arms_.grasp.end(), [](const CommandRequest& c) {
      return c.kind == CommandKind::kMoveAlong && c.target == 2U;
    });
  };
  // The second leg, towards the first planner waypoint, meets a branch no camera saw: B is
  // reached through that leg only, and a retry would meet the branch again.
  EXPECT_EQ(travelToBFailing("waypoint 2/3 (-0.100, 0.500, 0.500): blocked: the arm stopped 0.4 rad short of the goal "
                             "after 6.2 s (it met something the plan did not know of)"),
            1);
  EXPECT_NE(coordinator_->currentTarget(), 2U);
  EXPECT_EQ(journal_->progress().abandoned.count(2), 0U);
  // A leg that could not be planned is tried again, as before.
  EXPECT_EQ(travelToBFailing("waypoint 2/3 (-0.100, 0.500, 0.500): no path found"), 2);
  EXPECT_EQ(coordinator_->currentTarget(), 2U);
}

TEST_F(HarvestFsmTest, AFirstLegThatCannotBePlannedTwiceIsGoneRound) {
  pickAThenHeadForBByThePlannersPath();
  ASSERT_EQ(coordinator_->currentTarget(), 2U);
  const std::string reason =
      "waypoint 1/3 (0.100, 0.600, 0.600): no path found (the straight move collides and RRT-Connect found no path within "
      "5000 iterations)";
  ASSERT_TRUE(isArmStateFailure(reason)) << "the arm's state: tried again from its node";
  const auto to_b = [&] {
    return std::count_if(arms_.grasp.begin(), arms_.grasp.end(),
                         [](const CommandRequest& c) { return c.kind == CommandKind::kMoveAlong && c.target == 2U; });
  };
  answer(ArmRole::kGrasp, failedAsTheArmSays(reason));
  answer(ArmRole::kGrasp, ok());  // back at its node
  ASSERT_EQ(to_b(), 2) << "tried again once";
  answer(ArmRole::kGrasp, failedAsTheArmSays(reason));
  answer(ArmRole::kGrasp, ok());
  // The same leg refused twice: B's only way goes through it, so B waits; it is not given up on.
  EXPECT_EQ(to_b(), 2);
  EXPECT_NE(coordinator_->currentTarget(), 2U);
  EXPECT_EQ(journal_->progress().abandoned.count(2), 0U);
}

TEST_F(HarvestFsmTest, AWaypointWithNoFreePoseLeftIsGoneRoundAndNotCountedAgainstTheApple) {
  pickAThenHeadForBByThePlannersPath();
  ASSERT_EQ(coordinator_->currentTarget(), 2U);
  const CommandRequest& to_b = arms_.lastFor(ArmRole::kGrasp);
  ASSERT_EQ(to_b.waypoints.size(), 3U);  // A's viewpoint, the two planner waypoints
  ASSERT_LT((to_b.waypoints[1] - Eigen::Vector3d(-0.10, 0.50, 0.50)).norm(), 1e-9);
  // orchard_row seed 12: wood mapped since over the first planner waypoint.
  const std::string reason =
      "waypoint 2/3 (-0.100, 0.500, 0.500): goal invalid (all 4 IK solutions within the limits are invalid "
      "(first: collision with an obstacle: gripper_link touches the tree (wood map, 1627 voxels) at (-0.1, 0.5, 0.46)))";
  ASSERT_FALSE(isArmStateFailure(reason));
  const std::size_t sent = arms_.grasp.size();
  answer(ArmRole::kGrasp, failedAsTheArmSays(reason));
  // No other way to B: it is not tried again through that node, and not given up on either.
  EXPECT_NE(coordinator_->currentTarget(), 2U);
  EXPECT_EQ(journal_->progress().abandoned.count(2), 0U);
  for (std::size_t i = sent; i < arms_.grasp.size(); ++i) {
    for (const Eigen::Vector3d& w : arms_.grasp[i].waypoints) {
      EXPECT_GT((w - Eigen::Vector3d(-0.10, 0.50, 0.50)).norm(), 1e-6) << "command " << i << " goes through the node";
    }
  }
}

TEST_F(HarvestFsmTest, TheGraspArmRescansWhileRescansFindNewApples) {
  CoordinatorConfig config;
  config.max_rescan_rounds = 3;
  open(config);
  arms_.receive(coordinator_->start(kGraspHome, now_));
  observe(ObservingArm::kGraspArm, kAppleA);
  answer(ArmRole::kSearch, ok());  // sees nothing, no picks yet: no Search arm rescan
  EXPECT_EQ(coordinator_->searchState(), SearchState::kWaitingForWork);
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, ok());
  pickCurrentTarget();
  // The pick wakes the Search arm's rescan; it finds nothing.
  ASSERT_EQ(activeKind(ArmRole::kSearch), CommandKind::kScan);
  answer(ArmRole::kSearch, ok());
  // Work ran out: round 1 from where the arm stands, and it finds apple B.
  ASSERT_EQ(coordinator_->graspState(), GraspState::kScanning);
  const std::size_t scans_before = arms_.grasp.size();
  observe(ObservingArm::kGraspArm, kAppleB);
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing) << "round 1 found B";
  EXPECT_GT(arms_.grasp.size(), scans_before);
  answer(ArmRole::kGrasp, ok());
  pickCurrentTarget();
  ASSERT_EQ(activeKind(ArmRole::kSearch), CommandKind::kScan);
  answer(ArmRole::kSearch, ok());
  // Round 1 found something, so round 2 runs; it finds nothing, so there is no round 3.
  ASSERT_EQ(coordinator_->graspState(), GraspState::kScanning);
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(coordinator_->graspState(), GraspState::kFinished);
  EXPECT_TRUE(coordinator_->finished());
  EXPECT_EQ(journal_->progress().picked, (std::set<NodeId>{1, 2}));
}

TEST_F(HarvestFsmTest, RescansStopAtMaxRescanRounds) {
  CoordinatorConfig config;
  config.max_rescan_rounds = 1;
  open(config);
  arms_.receive(coordinator_->start(kGraspHome, now_));
  answer(ArmRole::kSearch, ok());
  answer(ArmRole::kGrasp, ok());  // first scan: nothing
  ASSERT_EQ(coordinator_->graspState(), GraspState::kScanning) << "round 1";
  observe(ObservingArm::kGraspArm, kAppleA);
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, ok());
  pickCurrentTarget();
  answer(ArmRole::kSearch, ok());  // the Search arm's rescan after the pick
  EXPECT_EQ(coordinator_->graspState(), GraspState::kFinished) << "round 1 found A, but the rounds are used up";
  EXPECT_TRUE(coordinator_->finished());
}

TEST_F(HarvestFsmTest, ZeroRescanRoundsTurnRescansOff) {
  CoordinatorConfig config;
  config.max_rescan_rounds = 0;
  open(config);
  arms_.receive(coordinator_->start(kGraspHome, now_));
  answer(ArmRole::kSearch, ok());
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(coordinator_->graspState(), GraspState::kFinished) << "0 turns rescans off";
}

TEST(UnreachableWaypoint, IsAWaypointsOwnGoalInvalidForAnythingButTheOtherArm) {
  EXPECT_EQ(unreachableWaypointOf("waypoint 1/4 (0.157, -0.281, 1.264): goal invalid (all 4 IK solutions within the "
                                  "limits are invalid (first: collision with an obstacle: gripper_link touches the tree "
                                  "(wood map, 1627 voxels) at (0.160, -0.280, 1.220)))"),
            1);
  EXPECT_EQ(unreachableWaypointOf("waypoint 3/5 (0, 0, 0): goal invalid (self-collision)"), 3);
  EXPECT_EQ(unreachableWaypointOf("waypoint 1/4 (0, 0, 0): goal invalid (collision with the other arm)"), std::nullopt);
  EXPECT_EQ(unreachableWaypointOf("waypoint 1/4 (0, 0, 0): no path found (goal invalid)"), std::nullopt);
  EXPECT_EQ(unreachableWaypointOf("waypoint 1/4 (0, 0, 0): start invalid"), std::nullopt);
  EXPECT_EQ(unreachableWaypointOf("pre-grasp (0, 0, 0): goal invalid"), std::nullopt);
  EXPECT_EQ(unreachableWaypointOf("waypoint x/4 (0, 0, 0): goal invalid"), std::nullopt);
}

TEST(ArmStateFailure, TellsTheArmsOwnStateFromTheTargets) {
  EXPECT_TRUE(isArmStateFailure("waypoint 1/2 (0.1, 0.2, 0.3): start invalid (collision with the other arm)"));
  EXPECT_TRUE(isArmStateFailure("approach: start invalid"));
  // orchard_row seed 13: 17 apples abandoned, each for the arm's own stuck pose.
  EXPECT_TRUE(isArmStateFailure("waypoint 1/1 (-0.440, -0.585, 0.966): the arm stands in a contact (self-collision: "
                                "upper_arm_link touches camera_link) and no escape (2 tried: retreat, scan viewpoints) "
                                "is free beyond the first 5.000000 deg"));
  EXPECT_TRUE(isArmStateFailure("waypoint 1/1 (0.1, 0.2, 0.3): no IK solution"));
  EXPECT_TRUE(isArmStateFailure("internal error: bad optional access"));
  EXPECT_TRUE(isArmStateFailure("waypoint 2/3 (0, 0, 0): the arm did not reach the goal within 4 s"));
  EXPECT_TRUE(isArmStateFailure("approach: no camera frame captured at rest within the frame timeout"));
  // Beyond the first leg, or at the target, the failure may be the apple's.
  EXPECT_FALSE(isArmStateFailure("waypoint 2/2 (0.1, 0.2, 0.3): no IK solution"));
  EXPECT_FALSE(isArmStateFailure("approach: no apple detected within 0.05 m"));
  EXPECT_FALSE(isArmStateFailure("grasp: the cup did not seal within 2 s"));
  // Stopped far short of a free-planned goal: a branch the arm did not know of, the target's
  // surroundings; retrying from the same place meets it again.
  EXPECT_FALSE(isArmStateFailure("pre-grasp (0.04, 0.2, 0.96): blocked: the arm stopped 0.46 rad short of the goal after 6.3 s"));
  // A move of the approach itself that stalled short of its pose: what is round the apple held
  // it back, and the same pose stalls again (orchard_row seed 11, four times).
  EXPECT_FALSE(isArmStateFailure("contact (0.208, -0.410, 0.855): the arm did not reach the goal within 5.6 s (largest joint error 0.055 rad)"));
  EXPECT_FALSE(isArmStateFailure("pre-grasp (-0.203, 0.142, 0.585): the arm did not reach the goal within 5.57 s (largest joint error 0.031 rad)"));
  EXPECT_FALSE(isArmStateFailure("pull back (0.1, 0.2, 0.3): the arm did not reach the goal within 5 s"));
  EXPECT_FALSE(isArmStateFailure(""));
}

TEST_F(HarvestFsmTest, AFailureOfTheArmsOwnStateRecoversAndRetriesWithoutCounting) {
  startAndScan();
  answer(ArmRole::kSearch, failed("search scan failed"));
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  const NodeId arm_node = journal_->graph().graspArmNode();
  for (int retry = 0; retry < CoordinatorConfig{}.max_arm_state_retries; ++retry) {
    answer(ArmRole::kGrasp, failedAsTheArmSays("waypoint 1/1 (0, 0.4, 0.5): start invalid (self collision)"));
    ASSERT_EQ(coordinator_->graspState(), GraspState::kRecovering);
    const CommandRequest recovery = arms_.lastFor(ArmRole::kGrasp);
    EXPECT_EQ(recovery.kind, CommandKind::kMoveAlong);
    ASSERT_EQ(recovery.waypoints.size(), 1U);
    EXPECT_TRUE(recovery.waypoints[0].isApprox(journal_->graph().node(arm_node).location)) << "its last green node";
    answer(ArmRole::kGrasp, ok());
    ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing) << "retried";
    EXPECT_EQ(coordinator_->currentTarget(), 1U);
  }
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kApproaching);
  answer(ArmRole::kGrasp, failed("branch in the way"));
  EXPECT_EQ(journal_->progress().abandoned.count(1), 0U) << "only one failure counted against A";
  // Past max_arm_state_retries the arm's own failures count like any other.
  answer(ArmRole::kGrasp, failedAsTheArmSays("waypoint 1/1 (0, 0.4, 0.5): start invalid (self collision)"));
  EXPECT_EQ(journal_->progress().abandoned.count(1), 1U);
}

TEST_F(HarvestFsmTest, ASearchArmFailureOfItsOwnStateDoesNotCountAgainstTheBlueNode) {
  CoordinatorConfig config;
  config.max_connect_attempts = 1;
  open(config);
  startAndScan();
  answer(ArmRole::kSearch, ok());
  ASSERT_EQ(coordinator_->searchState(), SearchState::kConnecting);
  answer(ArmRole::kSearch, failedAsTheArmSays("internal error: camera pose unknown"));
  EXPECT_EQ(journal_->progress().unconnected.count(2), 0U);
  ASSERT_EQ(coordinator_->searchState(), SearchState::kConnecting) << "retried";
  answer(ArmRole::kSearch, failed("no path in image"));
  EXPECT_EQ(journal_->progress().unconnected.count(2), 1U);
}

TEST_F(HarvestFsmTest, GraspArmWaitsWhileTheSearchArmStillWorks) {
  arms_.receive(coordinator_->start(kGraspHome, now_));
  observe(ObservingArm::kSearchArm, kAppleB);
  answer(ArmRole::kGrasp, ok());  // nothing of its own to pick
  EXPECT_EQ(coordinator_->graspState(), GraspState::kWaitingForWork);
  answer(ArmRole::kSearch, ok());
  ASSERT_EQ(journal_->graph().node(1).colour, NodeColour::kBlue);
  arms_.receive(coordinator_->onPathProposal(0, 1, {{-0.15, 0.52, 0.50}}, now_));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kTraversing) << "the connection wakes the waiting Grasp arm";
  EXPECT_EQ(coordinator_->currentTarget(), 1U);
}

TEST_F(HarvestFsmTest, AnApproachWithNoPreGraspPoseIsAbandonedAtOnceOneTheOtherArmBlocksIsRetried) {
  startAndScan();
  answer(ArmRole::kSearch, failed("search scan failed"));
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kApproaching);
  // The other arm in the way: it moves on, so the apple is tried again.
  answer(ArmRole::kGrasp, failedAsTheArmSays("pre-grasp (0.10, -0.30, 1.04): goal invalid (all 8 IK solutions within "
                                             "the limits are invalid (first: collision with an obstacle: gripper_link "
                                             "touches the other arm's wrist_3_link))"));
  EXPECT_EQ(journal_->progress().abandoned.count(1), 0U);
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  EXPECT_EQ(coordinator_->currentTarget(), 1U);
  answer(ArmRole::kGrasp, ok());
  // The arm's own shape or the tree: it would refuse the same way again.
  answer(ArmRole::kGrasp, failedAsTheArmSays("pre-grasp (0.10, -0.30, 1.04): goal invalid (all 8 IK solutions within "
                                             "the limits are invalid (first: self-collision: base_link_inertia touches "
                                             "forearm_link))"));
  ASSERT_EQ(journal_->progress().abandoned.count(1), 1U);
  EXPECT_THAT(journal_->progress().abandoned.at(1), ::testing::HasSubstr("no approach pose"));
  EXPECT_NE(coordinator_->currentTarget(), 1U);
}

TEST(ApproachHasNoPose, OnlyARefusedPreGraspOrContactPoseThatNoOtherArmOrAppleStandsIn) {
  EXPECT_TRUE(approachHasNoPose("pre-grasp (0, 0, 1): no IK solution within the joint limits"));
  EXPECT_TRUE(approachHasNoPose("pre-grasp (0, 0, 1): goal invalid (wrist_1_link touches the tree (wood map, 9 voxels))"));
  EXPECT_FALSE(approachHasNoPose("pre-grasp (0, 0, 1): no path found (RRT-Connect found no path)"));
  EXPECT_TRUE(approachHasNoPose("contact (0, 0, 1): goal invalid (gripper_link touches the tree)"));
  EXPECT_TRUE(approachHasNoPose("contact (0, 0, 1): no IK solution (no IK solution within the joint limits)"));
  EXPECT_FALSE(approachHasNoPose(
      "contact (0, 0, 1): goal invalid (gripper_link touches the core of the apple at (0.1, 0, 1))"));
  EXPECT_FALSE(approachHasNoPose(
      "pre-grasp round the neighbours' cores (0, 0, 1): goal invalid (camera_link touches the apple at (0.1, 0, 1))"));
  EXPECT_FALSE(approachHasNoPose("pre-grasp (0, 0, 1): goal invalid (wrist_1_link touches the known apple at (0.3, 0, 1))"));
  EXPECT_TRUE(approachHasNoPose(
      "pre-grasp round the neighbours' cores (0, 0, 1): goal invalid (base_link_inertia touches wrist_1_link)"));
  EXPECT_FALSE(approachHasNoPose("contact (0, 0, 1): no path found (the straight move is refused 40 % of the way)"));
  EXPECT_FALSE(approachHasNoPose("grasp: the cup did not seal within 2 s at (0, 0, 1)"));
  EXPECT_FALSE(approachHasNoPose("pre-grasp (0, 0, 1): goal invalid (gripper_link touches the other arm's forearm_link)"));
  EXPECT_FALSE(approachHasNoPose("waypoint 1/2 (0, 0, 1): goal invalid"));
}

TEST_F(HarvestFsmTest, AFailedApproachIsRetriedThenAbandoned) {
  startAndScan();
  answer(ArmRole::kSearch, failed("search scan failed"));
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, failed("branch in the way"));
  // Second attempt on the same apple.
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  EXPECT_EQ(coordinator_->currentTarget(), 1U);
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, failed("branch in the way"));
  ASSERT_EQ(journal_->progress().abandoned.count(1), 1U);
  EXPECT_THAT(journal_->progress().abandoned.at(1), ::testing::HasSubstr("branch in the way"));
  EXPECT_NE(coordinator_->currentTarget(), 1U);
}

TEST_F(HarvestFsmTest, AnAppleThatFailedWaitsUntilTheOthersHaveBeenTried) {
  arms_.receive(coordinator_->start(kGraspHome, now_));
  observe(ObservingArm::kGraspArm, kAppleA);
  observe(ObservingArm::kGraspArm, kAppleB);
  answer(ArmRole::kSearch, ok());
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  const NodeId first = coordinator_->currentTarget();
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kApproachAndGrasp);
  answer(ArmRole::kGrasp, failed("the cup did not seal"));
  // The arm stands at the failed apple's node, its nearest: the other one goes first all the same.
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  const NodeId second = coordinator_->currentTarget();
  EXPECT_NE(second, first);
  answer(ArmRole::kGrasp, ok());
  pickCurrentTarget();
  EXPECT_EQ(journal_->progress().picked, (std::set<NodeId>{second}));
  // Then the failed one, its second and last attempt.
  ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  EXPECT_EQ(coordinator_->currentTarget(), first);
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, failed("the cup did not seal"));
  EXPECT_EQ(journal_->progress().abandoned.count(first), 1U);
}

TEST_F(HarvestFsmTest, AnAppleThatIsNotThereTurnsGreen) {
  startAndScan();
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, failed("no apple at the target", /*target_absent=*/true));
  EXPECT_EQ(journal_->graph().node(1).colour, NodeColour::kGreen);
  EXPECT_TRUE(journal_->graph().node(1).verified_empty);
  EXPECT_TRUE(journal_->progress().picked.empty()) << "a false detection is not a pick";
  EXPECT_TRUE(journal_->progress().abandoned.empty());
}

TEST_F(HarvestFsmTest, ScanFailureIsRetriedOnceThenWorkGoesOn) {
  arms_.receive(coordinator_->start(kGraspHome, now_));
  observe(ObservingArm::kGraspArm, kAppleA);
  answer(ArmRole::kGrasp, failed("camera hiccup"));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kScanning);
  EXPECT_EQ(arms_.grasp.size(), 2U);
  answer(ArmRole::kGrasp, failed("camera hiccup"));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kTraversing) << "goes on with the apple it already knows";
}

TEST_F(HarvestFsmTest, ATimedOutCommandIsStoppedAndCountsAsFailed) {
  startAndScan();
  answer(ArmRole::kSearch, ok());
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kMoveAlong);
  const std::uint64_t stale = coordinator_->activeCommand(ArmRole::kGrasp)->id;
  const CoordinatorConfig defaults;
  arms_.receive(
      coordinator_->tick(now_ + defaults.command_timeout_s[static_cast<std::size_t>(CommandKind::kMoveAlong)] + 1.0));
  const auto stop = std::find_if(arms_.grasp.rbegin(), arms_.grasp.rend(),
                                 [](const CommandRequest& c) { return c.kind == CommandKind::kStop; });
  ASSERT_NE(stop, arms_.grasp.rend()) << "the arm is told to stop";
  EXPECT_EQ(coordinator_->graspState(), GraspState::kTraversing) << "first failure: tries the apple again";
  // The late answer to the timed-out command changes nothing.
  const GraspState before = coordinator_->graspState();
  const std::uint64_t active = coordinator_->activeCommand(ArmRole::kGrasp)->id;
  arms_.receive(coordinator_->onCommandResult(ArmRole::kGrasp, stale, ok(), now_ + 100.0));
  EXPECT_EQ(coordinator_->graspState(), before);
  EXPECT_EQ(coordinator_->activeCommand(ArmRole::kGrasp)->id, active);
}

TEST_F(HarvestFsmTest, AnArmThatGoesOfflineIsResynchronisedWhenItReturns) {
  startAndScan();
  answer(ArmRole::kSearch, ok());
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kApproaching);
  const std::size_t sent = arms_.grasp.size();
  arms_.receive(coordinator_->onArmOffline(ArmRole::kGrasp, now_));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kOffline);
  EXPECT_FALSE(coordinator_->activeCommand(ArmRole::kGrasp).has_value()) << "its command counts as failed";
  EXPECT_EQ(arms_.grasp.size(), sent) << "nothing is sent to an offline arm";
  arms_.receive(coordinator_->onArmOnline(ArmRole::kGrasp, now_));
  ASSERT_EQ(coordinator_->graspState(), GraspState::kRecovering);
  EXPECT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kMoveAlong);
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(coordinator_->graspState(), GraspState::kTraversing);
  EXPECT_EQ(coordinator_->currentTarget(), 1U) << "the interrupted apple is picked, not forgotten";
  EXPECT_TRUE(journal_->progress().abandoned.empty());
}

TEST_F(HarvestFsmTest, EmergencyStopHaltsBothArmsAtOnce) {
  startAndScan();
  const std::size_t before = arms_.log.size();
  arms_.receive(coordinator_->onEmergencyStop(now_));
  ASSERT_EQ(arms_.log.size(), before + 2);
  EXPECT_EQ(arms_.log[before].kind, CommandKind::kStop);
  EXPECT_EQ(arms_.log[before + 1].kind, CommandKind::kStop);
  EXPECT_NE(arms_.log[before].arm, arms_.log[before + 1].arm);
  EXPECT_EQ(coordinator_->graspState(), GraspState::kEmergencyStopped);
  EXPECT_EQ(coordinator_->searchState(), SearchState::kEmergencyStopped);
  // Results and new apples do not move a stopped arm.
  observe(ObservingArm::kSearchArm, Eigen::Vector3d(0.3, 0.5, 0.4));
  EXPECT_EQ(arms_.log.size(), before + 2);
  arms_.receive(coordinator_->onResume(now_));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kRecovering);
  EXPECT_EQ(coordinator_->searchState(), SearchState::kConnecting);
}

TEST_F(HarvestFsmTest, ARestartedCoordinatorResumesWithoutRepeatingAPick) {
  startAndScan();
  answer(ArmRole::kSearch, ok());
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, ok());
  pickCurrentTarget();
  ASSERT_EQ(journal_->progress().picked.count(1), 1U);
  const std::uint64_t last_id = journal_->progress().last_command_id;

  open();  // kill -9 and restart: only the journal survives
  EXPECT_EQ(journal_->progress().picked.count(1), 1U);
  arms_.receive(coordinator_->start(Eigen::Vector3d(1.0, 1.0, 1.0), now_));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kRecovering);
  EXPECT_GT(coordinator_->activeCommand(ArmRole::kGrasp)->id, last_id) << "command ids are never reused";
  answer(ArmRole::kGrasp, ok());
  // Apple 1 is in the bin; only the lone blue node is left, for the Search arm.
  EXPECT_NE(coordinator_->currentTarget(), 1U);
  EXPECT_EQ(coordinator_->searchState(), SearchState::kConnecting);
  EXPECT_EQ(arms_.lastFor(ArmRole::kSearch).target, 2U);
}

std::size_t approachesTo(const std::vector<CommandRequest>& commands, std::size_t from, NodeId target) {
  std::size_t count = 0;
  for (std::size_t i = from; i < commands.size(); ++i) {
    count += commands[i].kind == CommandKind::kApproachAndGrasp && commands[i].target == target ? 1U : 0U;
  }
  return count;
}

TEST_F(HarvestFsmTest, ARestartWithAnAppleInTheCupPlacesItAndNeverPicksItAgain) {
  ASSERT_NO_FATAL_FAILURE(graspAppleA());
  open();  // kill -9 mid-verify: the journal knows which apple was being grasped
  EXPECT_EQ(journal_->progress().grasp_target, 1U);
  EXPECT_EQ(journal_->progress().picked.count(1), 0U);
  const std::size_t before = arms_.grasp.size();
  arms_.receive(coordinator_->start(Eigen::Vector3d(1.0, 1.0, 1.0), now_, /*grasp_arm_holding=*/true));
  ASSERT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
  EXPECT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace) << "the apple goes to the bin before anything else";
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(journal_->progress().picked.count(1), 1U) << "the held apple is recorded as picked";
  ASSERT_EQ(coordinator_->graspState(), GraspState::kRecovering);
  EXPECT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kMoveAlong);
  answer(ArmRole::kGrasp, ok());
  EXPECT_NE(coordinator_->currentTarget(), 1U);
  EXPECT_EQ(approachesTo(arms_.grasp, before, 1), 0U) << "apple A must never be approached again";

  open();  // and a second restart still knows it is in the bin
  EXPECT_EQ(journal_->progress().picked.count(1), 1U);
}

TEST_F(HarvestFsmTest, AGraspArmThatComesBackHoldingAnApplePlacesItFirst) {
  ASSERT_NO_FATAL_FAILURE(graspAppleA());
  const std::size_t before = arms_.grasp.size();
  arms_.receive(coordinator_->onArmOffline(ArmRole::kGrasp, now_));
  arms_.receive(coordinator_->onArmOnline(ArmRole::kGrasp, now_, /*grasp_arm_holding=*/true));
  ASSERT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
  EXPECT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(journal_->progress().picked.count(1), 1U);
  answer(ArmRole::kGrasp, ok());  // back at the last green node
  EXPECT_EQ(approachesTo(arms_.grasp, before, 1), 0U);
}

TEST_F(HarvestFsmTest, AnEmptyCupAfterReSyncRetriesTheApple) {
  // The arm died before the vacuum held: apple A is still on the tree and still a target.
  ASSERT_NO_FATAL_FAILURE(graspAppleA());
  arms_.receive(coordinator_->onArmOffline(ArmRole::kGrasp, now_));
  arms_.receive(coordinator_->onArmOnline(ArmRole::kGrasp, now_, /*grasp_arm_holding=*/false));
  ASSERT_EQ(coordinator_->graspState(), GraspState::kRecovering);
  EXPECT_EQ(journal_->progress().picked.count(1), 0U);
}

TEST_F(HarvestFsmTest, ResumingFromAnEmergencyStopWithAnAppleInTheCupPlacesIt) {
  ASSERT_NO_FATAL_FAILURE(graspAppleA());
  arms_.receive(coordinator_->onEmergencyStop(now_));
  arms_.receive(coordinator_->onResume(now_, /*grasp_arm_holding=*/true));
  ASSERT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(journal_->progress().picked.count(1), 1U);
}

TEST_F(HarvestFsmTest, AHeldAppleThatCannotBePlacedWaitsForAPerson) {
  ASSERT_NO_FATAL_FAILURE(graspAppleA());
  open();
  arms_.receive(coordinator_->start(kGraspHome, now_, true));
  // As the arm reports it: every report carries the gripper's reading, here still holding.
  CommandReport unreachable = failed("bin unreachable");
  unreachable.holding_apple = true;
  answer(ArmRole::kGrasp, unreachable);
  // The journal knows the last green node: one trip back there, then a place again.
  ASSERT_EQ(coordinator_->graspState(), GraspState::kReturningHeld);
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  answer(ArmRole::kGrasp, unreachable);
  EXPECT_EQ(coordinator_->graspState(), GraspState::kEmergencyStopped);
  EXPECT_EQ(arms_.lastFor(ArmRole::kGrasp).kind, CommandKind::kStop);
  EXPECT_EQ(journal_->progress().picked.count(1), 0U) << "not in the bin: not recorded";
}

TEST_F(HarvestFsmTest, APlaceThatFailsWithTheAppleStillInTheCupIsMadeAgainBeforeAnythingElse) {
  ASSERT_NO_FATAL_FAILURE(graspAppleA());
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  CommandReport blocked = failed("to the bin drop point: blocked: the arm stopped short");
  blocked.holding_apple = true;
  answer(ArmRole::kGrasp, blocked);
  EXPECT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace) << "no approach with an apple in the cup";
  EXPECT_EQ(arms_.lastFor(ArmRole::kGrasp).target, 1U);
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(journal_->progress().picked.count(1), 1U);
}

TEST_F(HarvestFsmTest, AHeldAppleBlockedTwiceOnTheWayToTheBinIsCarriedBackToItsNodeAndPlacedFromThere) {
  ASSERT_NO_FATAL_FAILURE(blockBothPlacesOfAppleA());
  const CommandRequest back = arms_.lastFor(ArmRole::kGrasp);
  ASSERT_EQ(back.kind, CommandKind::kMoveAlong) << "no approach, no stop: back to the last green node";
  const planning::AppleGraph& graph = journal_->graph();
  ASSERT_EQ(back.waypoints.size(), 1U);
  EXPECT_LT((back.waypoints.front() - graph.node(graph.graspArmNode()).location).norm(), 1e-9);
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  EXPECT_EQ(arms_.lastFor(ArmRole::kGrasp).target, 1U);
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(journal_->progress().picked.count(1), 1U);
  EXPECT_NE(coordinator_->graspState(), GraspState::kEmergencyStopped);
}

TEST_F(HarvestFsmTest, AHeldAppleStillBlockedAfterTheTripBackWaitsForAPerson) {
  ASSERT_NO_FATAL_FAILURE(blockBothPlacesOfAppleA());
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
  answer(ArmRole::kGrasp, blockedHolding());  // max_held_returns (1) used up
  EXPECT_EQ(coordinator_->graspState(), GraspState::kEmergencyStopped);
  EXPECT_EQ(arms_.lastFor(ArmRole::kGrasp).kind, CommandKind::kStop);
  EXPECT_EQ(journal_->progress().picked.count(1), 0U);
}

TEST_F(HarvestFsmTest, AHeldAppleWhoseTripBackFailsWaitsForAPerson) {
  ASSERT_NO_FATAL_FAILURE(blockBothPlacesOfAppleA());
  answer(ArmRole::kGrasp, failed("waypoint 1/1: blocked"));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kEmergencyStopped);
  EXPECT_EQ(arms_.lastFor(ArmRole::kGrasp).kind, CommandKind::kStop);
}

TEST_F(HarvestFsmTest, APlaceThatFailsWithAnEmptyCupGoesOnToTheNextApple) {
  ASSERT_NO_FATAL_FAILURE(graspAppleA());
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  answer(ArmRole::kGrasp, failed("place: the apple was lost on the way to the bin"));
  EXPECT_NE(coordinator_->graspState(), GraspState::kPlacingHeld);
  EXPECT_NE(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  EXPECT_EQ(journal_->progress().picked.count(1), 0U);
}

TEST_F(HarvestFsmTest, APlaceAgainThatLosesTheAppleGoesOnToTheNextAppleNotToAStop) {
  ASSERT_NO_FATAL_FAILURE(graspAppleA());
  answer(ArmRole::kGrasp, ok());
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  answer(ArmRole::kGrasp, blockedHolding());
  ASSERT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
  answer(ArmRole::kGrasp, failed("place: the apple was lost on the way to the bin (the gripper reported holding nothing)"));
  EXPECT_NE(coordinator_->graspState(), GraspState::kEmergencyStopped);
  EXPECT_NE(coordinator_->graspState(), GraspState::kPlacingHeld);
  EXPECT_NE(arms_.lastFor(ArmRole::kGrasp).kind, CommandKind::kStop);
  EXPECT_NE(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  EXPECT_EQ(journal_->progress().picked.count(1), 0U);
}

TEST_F(HarvestFsmTest, AFreshRunWithAnAppleInTheCupPlacesItThenScans) {
  arms_.receive(coordinator_->start(kGraspHome, now_, true));
  ASSERT_EQ(coordinator_->graspState(), GraspState::kPlacingHeld);
  EXPECT_EQ(activeKind(ArmRole::kSearch), CommandKind::kScan) << "the Search arm need not wait";
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(coordinator_->graspState(), GraspState::kScanning);
  EXPECT_TRUE(journal_->progress().picked.empty()) << "no journal: nothing known to record";
}

TEST_F(HarvestFsmTest, AHeldAppleAlreadyRecordedInTheBinIsNotRecordedTwice) {
  startAndScan();
  answer(ArmRole::kSearch, ok());
  answer(ArmRole::kGrasp, ok());
  answer(ArmRole::kGrasp, ok());
  pickCurrentTarget();
  ASSERT_EQ(journal_->progress().picked.count(1), 1U);
  open();
  // A stale holding flag (or a second apple sucked up on the way out): placed, no record.
  arms_.receive(coordinator_->start(kGraspHome, now_, true));
  ASSERT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kPlace);
  EXPECT_EQ(arms_.lastFor(ArmRole::kGrasp).target, kNoNode);
  answer(ArmRole::kGrasp, ok());
  EXPECT_EQ(coordinator_->graspState(), GraspState::kRecovering);
}

TEST_F(HarvestFsmTest, ABlueNodeWithoutAFreePathIsGivenUp) {
  startAndScan();
  answer(ArmRole::kSearch, ok());
  ASSERT_EQ(coordinator_->searchState(), SearchState::kConnecting);
  answer(ArmRole::kSearch, failed("no path in image"));
  ASSERT_EQ(coordinator_->searchState(), SearchState::kConnecting) << "second attempt";
  // Claims success but no accepted proposal arrived: still a failure.
  answer(ArmRole::kSearch, ok());
  ASSERT_EQ(journal_->progress().unconnected.count(2), 1U);
  EXPECT_THAT(journal_->progress().unconnected.at(2),
              ::testing::HasSubstr("no free path to it (the nearest green node was 0.28 m away)"));
  EXPECT_EQ(journal_->progress().abandoned.count(2), 0U) << "the Search arm's verdict is not the apple's";
  EXPECT_EQ(coordinator_->searchState(), SearchState::kWaitingForWork);
}

TEST_F(HarvestFsmTest, ABlueNodeWithoutAPathIsPickedOnceTheGraspArmRegistersIt) {
  ASSERT_NO_FATAL_FAILURE(searchArmGivesUpOnB());
  // On its way to A the Grasp arm sees B too: B is red now, and its own target.
  observe(ObservingArm::kGraspArm, kAppleB);
  ASSERT_EQ(journal_->graph().node(2).colour, NodeColour::kRed);
  answer(ArmRole::kGrasp, ok());  // scan
  answer(ArmRole::kGrasp, ok());  // move along to A
  ASSERT_EQ(coordinator_->currentTarget(), 1U);
  pickCurrentTarget();
  EXPECT_EQ(coordinator_->currentTarget(), 2U);
  EXPECT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kMoveAlong);
}

TEST_F(HarvestFsmTest, ABlueNodeGivenUpOnIsAskedForAgainWhenAGreenNodeComesNearer) {
  ASSERT_NO_FATAL_FAILURE(searchArmGivesUpOnB());
  const auto connects = [&] {
    return std::count_if(arms_.search.begin(), arms_.search.end(),
                         [](const CommandRequest& c) { return c.kind == CommandKind::kConnectBlueNode; });
  };
  ASSERT_EQ(connects(), 2);
  // B stood 0.28 m from the only green node. A new one 0.05 m nearer is not enough ...
  const Eigen::Vector3d toward_b = (kAppleB - kGraspHome).normalized();
  arms_.receive(coordinator_->onGraspArmMoved(kGraspHome + 0.05 * toward_b, now_ += 1.0));
  EXPECT_EQ(connects(), 2);
  EXPECT_EQ(coordinator_->searchState(), SearchState::kWaitingForWork);
  // ... one 0.15 m nearer is: the request goes out once more, naming the new green node.
  arms_.receive(coordinator_->onGraspArmMoved(kGraspHome + 0.15 * toward_b, now_ += 1.0));
  ASSERT_EQ(connects(), 3);
  ASSERT_EQ(coordinator_->searchState(), SearchState::kConnecting);
  const CommandRequest again = arms_.lastFor(ArmRole::kSearch);
  EXPECT_EQ(again.target, 2U);
  EXPECT_EQ(again.goal_nodes.size(), 3U);
  // One attempt per nearer green node: a failure gives it up again at once.
  answer(ArmRole::kSearch, failed("no viewpoint"));
  EXPECT_EQ(coordinator_->searchState(), SearchState::kWaitingForWork);
  EXPECT_THAT(journal_->progress().unconnected.at(2), ::testing::HasSubstr("was 0.13 m away"));
  // It connects on a later try: no longer given up on.
  arms_.receive(coordinator_->onGraspArmMoved(kGraspHome + 0.27 * toward_b, now_ += 1.0));
  ASSERT_EQ(coordinator_->searchState(), SearchState::kConnecting);
  arms_.receive(coordinator_->onPathProposal(3, 2, {kAppleB - 0.05 * toward_b}, now_ += 1.0));
  EXPECT_EQ(journal_->progress().unconnected.count(2), 0U);
}

TEST_F(HarvestFsmTest, ABlueNodeGivenUpOnIsNotAskedForAgainWhenRetriesAreOff) {
  CoordinatorConfig config;
  config.connect_retry_nearer_m = 0.0;
  open(config);
  ASSERT_NO_FATAL_FAILURE(searchArmGivesUpOnB());
  arms_.receive(coordinator_->onGraspArmMoved(kAppleB + Eigen::Vector3d(0.0, -0.05, 0.0), now_ += 1.0));
  EXPECT_EQ(coordinator_->searchState(), SearchState::kWaitingForWork);
  config.connect_retry_nearer_m = -0.1;
  EXPECT_THAT([&] { config.validate(); }, ::testing::ThrowsMessage<std::invalid_argument>(
                                              ::testing::HasSubstr("CoordinatorConfig.connect_retry_nearer_m")));
}

TEST_F(HarvestFsmTest, EveryStateHasAWayOut) {
  // Drive into each state with its command active, then check that failure, offline and
  // e-stop each leave it (the table has no dead ends).
  startAndScan();
  answer(ArmRole::kSearch, ok());
  for (const CommandKind expected : {CommandKind::kScan, CommandKind::kMoveAlong, CommandKind::kApproachAndGrasp}) {
    ASSERT_EQ(activeKind(ArmRole::kGrasp), expected);
    if (expected != CommandKind::kApproachAndGrasp) {
      answer(ArmRole::kGrasp, ok());
    }
  }
  const GraspState approaching = coordinator_->graspState();
  arms_.receive(coordinator_->onArmOffline(ArmRole::kGrasp, now_));
  EXPECT_NE(coordinator_->graspState(), approaching);
  arms_.receive(coordinator_->onEmergencyStop(now_));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kEmergencyStopped);
  arms_.receive(coordinator_->onResume(now_));
  // A failed recovery is answered with a scan (joint viewpoints, no IK) max_recovery_scans
  // times in a row; after that it waits for a person.
  for (int i = 0; i < CoordinatorConfig{}.max_recovery_scans; ++i) {
    ASSERT_EQ(coordinator_->graspState(), GraspState::kRecovering);
    answer(ArmRole::kGrasp, failed("cannot reach the last node"));
    ASSERT_EQ(coordinator_->graspState(), GraspState::kScanning);
    EXPECT_EQ(activeKind(ArmRole::kGrasp), CommandKind::kScan);
    answer(ArmRole::kGrasp, ok());
    ASSERT_EQ(coordinator_->graspState(), GraspState::kTraversing);
    // Back to a recovery without a pick in between (an arm restart).
    arms_.receive(coordinator_->onArmOffline(ArmRole::kGrasp, now_));
    arms_.receive(coordinator_->onArmOnline(ArmRole::kGrasp, now_));
  }
  ASSERT_EQ(coordinator_->graspState(), GraspState::kRecovering);
  answer(ArmRole::kGrasp, failed("cannot reach the last node"));
  EXPECT_EQ(coordinator_->graspState(), GraspState::kEmergencyStopped) << "a failed recovery waits for a person";
}

TEST(CoordinatorConfig, RejectsNonsense) {
  CoordinatorConfig config;
  config.max_pick_attempts = 0;
  EXPECT_THROW(config.validate(), std::invalid_argument);
  config = CoordinatorConfig{};
  config.max_rescan_rounds = -1;
  EXPECT_THROW(config.validate(), std::invalid_argument);
  config = CoordinatorConfig{};
  config.max_arm_state_retries = -1;
  EXPECT_THROW(config.validate(), std::invalid_argument);
  config = CoordinatorConfig{};
  config.command_timeout_s[2] = -1.0;
  try {
    config.validate();
    FAIL();
  } catch (const std::invalid_argument& error) {
    EXPECT_THAT(error.what(), ::testing::HasSubstr("approach_and_grasp"));
  }
}

}  // namespace
}  // namespace coharvest::coordination
