// The coordinator process's translation layer and wrapper logic, driven with plain messages:
// FakeOutputs records what would go on the wire; no DDS participant is created.
#include "coordinator_node.hpp"

#include <filesystem>

#include <gtest/gtest.h>

#include "coharvest/transport/message_validation.hpp"

namespace coharvest::apps::coordinator {
namespace {

using coordination::ArmRole;
using coordination::CommandKind;
using coordination::CommandRequest;

const Eigen::Vector3d kGraspHome(0.0, 0.40, 0.50);
const Eigen::Vector3d kViewpoint(0.05, 0.42, 0.52);
const Eigen::Vector3d kAppleA(0.10, 0.60, 0.60);
const Eigen::Vector3d kAppleB(-0.20, 0.60, 0.50);

m::Point point(const Eigen::Vector3d& v) {
  m::Point p;
  p.x(v.x());
  p.y(v.y());
  p.z(v.z());
  return p;
}

CommandRequest request(CommandKind kind) {
  CommandRequest r;
  r.id = 42;
  r.arm = ArmRole::kGrasp;
  r.kind = kind;
  r.target = 3;
  r.target_location = kAppleA;
  r.target_diameter_m = 0.08;
  return r;
}

TEST(CoordinatorTranslation, WireNodeIdsAreShiftedByOneSoThatZeroMeansNone) {
  EXPECT_EQ(toWireNodeId(0), 1U);
  EXPECT_EQ(toWireNodeId(planning::kNoNode), 0U);
  EXPECT_EQ(fromWireNodeId(1), 0U);
  EXPECT_FALSE(fromWireNodeId(0).has_value());
  EXPECT_FALSE(fromWireNodeId(std::uint64_t{1} << 40).has_value());
}

TEST(CoordinatorTranslation, EachArmCommandKindMapsToItsMessageType) {
  const std::vector<std::pair<CommandKind, m::ArmCommandType>> cases{
      {CommandKind::kScan, m::ARM_COMMAND_TYPE_SCAN},
      {CommandKind::kMoveAlong, m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS},
      {CommandKind::kApproachAndGrasp, m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP},
      {CommandKind::kVerifyEmpty, m::ARM_COMMAND_TYPE_VERIFY_EMPTY},
      {CommandKind::kPlace, m::ARM_COMMAND_TYPE_PLACE},
      {CommandKind::kStop, m::ARM_COMMAND_TYPE_STOP}};
  for (const auto& [kind, type] : cases) {
    CommandRequest r = request(kind);
    if (kind == CommandKind::kMoveAlong) r.waypoints = {kGraspHome, kViewpoint};
    const OutgoingCommand out = toMessages(r, 12.5);
    ASSERT_TRUE(out.arm_command.has_value()) << coordination::toString(kind);
    EXPECT_FALSE(out.path_request.has_value());
    const m::ArmCommand& c = *out.arm_command;
    EXPECT_EQ(c.type(), type) << coordination::toString(kind);
    EXPECT_EQ(c.command_id(), 42U);
    EXPECT_EQ(c.arm(), m::ARM_ROLE_GRASP);
    EXPECT_EQ(c.target_node_id(), 4U);
    EXPECT_DOUBLE_EQ(c.target().y(), kAppleA.y());
    EXPECT_DOUBLE_EQ(c.target_diameter(), 0.08);
    EXPECT_EQ(c.stamp().sec(), 12);
    EXPECT_EQ(c.stamp().nanosec(), 500000000U);
    EXPECT_TRUE(transport::validate(c).ok()) << transport::validate(c).describe();
  }
}

TEST(CoordinatorTranslation, MoveAlongCarriesTheWaypointsInOrder) {
  CommandRequest r = request(CommandKind::kMoveAlong);
  r.waypoints = {kGraspHome, kViewpoint, kAppleB};
  const m::ArmCommand c = *toMessages(r, 0.0).arm_command;
  ASSERT_EQ(c.waypoints().size(), 3U);
  EXPECT_DOUBLE_EQ(c.waypoints()[0].z(), kGraspHome.z());
  EXPECT_DOUBLE_EQ(c.waypoints()[1].x(), kViewpoint.x());
  EXPECT_DOUBLE_EQ(c.waypoints()[2].x(), kAppleB.x());
}

TEST(CoordinatorTranslation, ConnectBlueNodeBecomesAPathRequestWithTheCommandId) {
  CommandRequest r = request(CommandKind::kConnectBlueNode);
  r.arm = ArmRole::kSearch;
  r.target = 2;
  r.target_location = kAppleB;
  r.goal_nodes = {{0, kGraspHome}, {5, kViewpoint}};
  const OutgoingCommand out = toMessages(r, 1.0);
  ASSERT_TRUE(out.path_request.has_value());
  EXPECT_FALSE(out.arm_command.has_value());
  EXPECT_EQ(out.arm, ArmRole::kSearch);
  const m::PathRequest& p = *out.path_request;
  EXPECT_EQ(p.request_id(), 42U);
  EXPECT_EQ(p.apple_node_id(), 3U);
  EXPECT_DOUBLE_EQ(p.apple_position().x(), kAppleB.x());
  ASSERT_EQ(p.subgraph_node_ids().size(), 2U);
  EXPECT_EQ(p.subgraph_node_ids()[0], 1U);
  EXPECT_EQ(p.subgraph_node_ids()[1], 6U);
  ASSERT_EQ(p.subgraph_positions().size(), 2U);
  EXPECT_DOUBLE_EQ(p.subgraph_positions()[1].y(), kViewpoint.y());
  EXPECT_TRUE(transport::validate(p).ok()) << transport::validate(p).describe();
}

m::ArmStatus status(m::CommandResult result, std::uint64_t id, ArmRole arm = ArmRole::kGrasp) {
  m::ArmStatus s;
  s.arm(toMessageRole(arm));
  s.state(m::ARM_STATE_IDLE);
  s.active_command_id(id);
  s.result(result);
  return s;
}

TEST(CoordinatorTranslation, ArmStatusBecomesAReportOnlyWhenTheCommandEnded) {
  m::ArmStatus done = status(m::COMMAND_RESULT_SUCCEEDED, 7);
  done.has_reached_location(true);
  done.reached_location(point(kViewpoint));
  const auto ok = toReport(done);
  ASSERT_TRUE(ok.has_value());
  EXPECT_TRUE(ok->succeeded);
  ASSERT_TRUE(ok->reached_location.has_value());
  EXPECT_DOUBLE_EQ(ok->reached_location->x(), kViewpoint.x());

  m::ArmStatus failed = status(m::COMMAND_RESULT_FAILED, 7);
  failed.error_text("no apple at the target");
  failed.target_absent(true);
  const auto bad = toReport(failed);
  ASSERT_TRUE(bad.has_value());
  EXPECT_FALSE(bad->succeeded);
  EXPECT_TRUE(bad->target_absent);
  EXPECT_EQ(bad->reason, "no apple at the target");
  EXPECT_FALSE(bad->reached_location.has_value());

  const auto aborted = toReport(status(m::COMMAND_RESULT_ABORTED, 7));
  ASSERT_TRUE(aborted.has_value());
  EXPECT_FALSE(aborted->succeeded);
  EXPECT_EQ(aborted->reason, "aborted");

  EXPECT_FALSE(toReport(status(m::COMMAND_RESULT_RUNNING, 7)).has_value());
  EXPECT_FALSE(toReport(status(m::COMMAND_RESULT_NONE, 7)).has_value());
  EXPECT_FALSE(toReport(status(m::COMMAND_RESULT_SUCCEEDED, 0)).has_value());
}

class FakeOutputs : public CoordinatorOutputs {
 public:
  void sendArmCommand(ArmRole arm, const m::ArmCommand& command) override {
    (arm == ArmRole::kGrasp ? grasp : search).push_back(command);
  }
  void sendPathRequest(const m::PathRequest& request) override { path_requests.push_back(request); }
  void publishGraph(const m::GraphSnapshot& snapshot, const m::GraphDelta* delta) override {
    snapshots.push_back(snapshot);
    if (delta != nullptr) deltas.push_back(*delta);
  }
  void publishFsmState(const m::FsmState& state) override { fsm.push_back(state); }

  std::vector<m::ArmCommand> grasp;
  std::vector<m::ArmCommand> search;
  std::vector<m::PathRequest> path_requests;
  std::vector<m::GraphSnapshot> snapshots;
  std::vector<m::GraphDelta> deltas;
  std::vector<m::FsmState> fsm;
};

class CoordinatorNodeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = std::filesystem::temp_directory_path() /
            ("coharvest_coordinator_node_" +
             std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::remove(path_);
    journal_ = std::make_unique<coordination::HarvestJournal>(
        path_, planning::SphericalShellWorkspace::ur5(Eigen::Vector3d::Zero()).predicate(),
        planning::AppleGraphConfig{}, false);
    CoordinatorNodeConfig config;
    config.heartbeat_timeout_s = 2.0;
    config.result_settle_s = 0.3;
    config.connect_result_wait_s = 2.0;
    node_ = std::make_unique<CoordinatorNode>(*journal_, coordination::CoordinatorConfig{}, config, out_);
  }
  void TearDown() override {
    node_.reset();
    journal_.reset();
    std::filesystem::remove(path_);
  }
  void startBoth() {
    node_->onHeartbeat(ArmRole::kGrasp, now_, wall_);
    node_->onHeartbeat(ArmRole::kSearch, now_, wall_);
    node_->start(kGraspHome, now_, wall_);
  }
  m::AppleObservations seen(ArmRole arm, const std::vector<Eigen::Vector3d>& apples,
                            std::optional<Eigen::Vector3d> viewpoint) {
    m::AppleObservations o;
    o.observing_arm(toMessageRole(arm));
    for (const Eigen::Vector3d& a : apples) {
      m::AppleObservation apple;
      apple.position(point(a));
      apple.diameter(0.075);
      apple.confidence(0.9F);
      apple.method(m::LOCALIZATION_METHOD_DEPTH);
      o.apples().push_back(apple);
    }
    if (viewpoint) {
      o.at_viewpoint(true);
      o.viewpoint_position(point(*viewpoint));
    }
    return o;
  }
  // Heartbeats for both arms, then a tick, `dt` wall seconds later.
  void advance(double dt) {
    now_ += dt;
    wall_ += dt;
    node_->onHeartbeat(ArmRole::kGrasp, now_, wall_);
    node_->onHeartbeat(ArmRole::kSearch, now_, wall_);
    node_->tick(now_, wall_);
  }

  std::filesystem::path path_;
  std::unique_ptr<coordination::HarvestJournal> journal_;
  FakeOutputs out_;
  std::unique_ptr<CoordinatorNode> node_;
  double now_ = 100.0;
  double wall_ = 5000.0;
};

TEST_F(CoordinatorNodeTest, StartSendsScanToBothArmsAndPublishesGraphAndStates) {
  startBoth();
  ASSERT_EQ(out_.grasp.size(), 1U);
  ASSERT_EQ(out_.search.size(), 1U);
  EXPECT_EQ(out_.grasp[0].type(), m::ARM_COMMAND_TYPE_SCAN);
  EXPECT_EQ(out_.search[0].type(), m::ARM_COMMAND_TYPE_SCAN);
  EXPECT_NE(out_.grasp[0].command_id(), out_.search[0].command_id());
  ASSERT_EQ(out_.snapshots.size(), 1U);
  EXPECT_EQ(out_.snapshots[0].nodes().size(), 1U);  // the Grasp arm's start, a green node
  EXPECT_TRUE(transport::validate(out_.snapshots[0]).ok());
  ASSERT_EQ(out_.fsm.size(), 2U);
  EXPECT_EQ(out_.fsm[0].state(), "grasp:SCANNING");
  EXPECT_EQ(out_.fsm[0].previous_state(), "");
  EXPECT_EQ(out_.fsm[1].state(), "search:SCANNING");
  EXPECT_EQ(out_.fsm[1].transition_count(), 2U);
}

TEST_F(CoordinatorNodeTest, GraspViewpointEntersTheGraphBeforeTheApplesSeenThere) {
  startBoth();
  node_->onObservations(seen(ArmRole::kGrasp, {kAppleA}, kViewpoint), now_);
  const planning::AppleGraph& graph = journal_->graph();
  ASSERT_EQ(graph.nodeCount(), 3U);  // home, viewpoint, apple A
  const planning::NodeId viewpoint = graph.graspArmNode();
  EXPECT_NEAR((graph.node(viewpoint).location - kViewpoint).norm(), 0.0, 1e-12);
  planning::NodeId apple = planning::kNoNode;
  for (const planning::GraphNode& n : graph.nodes()) {
    if (n.type == planning::NodeType::kApple) apple = n.id;
  }
  ASSERT_NE(apple, planning::kNoNode);
  EXPECT_EQ(graph.node(apple).colour, planning::NodeColour::kRed);
  // The visibility edge hangs from the viewpoint, not from where the arm was before.
  EXPECT_TRUE(graph.hasEdge(planning::EdgeType::kVisibility, viewpoint, apple));
  EXPECT_FALSE(graph.hasEdge(planning::EdgeType::kVisibility, 0, apple));
  // The delta names only what is new.
  ASSERT_FALSE(out_.deltas.empty());
  EXPECT_EQ(out_.deltas.back().upserted_nodes().size(), 2U);
  EXPECT_TRUE(transport::validate(out_.deltas.back()).ok()) << transport::validate(out_.deltas.back()).describe();
}

TEST_F(CoordinatorNodeTest, GraspObservationsAwayFromAViewpointAreIgnored) {
  startBoth();
  node_->onObservations(seen(ArmRole::kGrasp, {kAppleA}, std::nullopt), now_);
  EXPECT_EQ(journal_->graph().nodeCount(), 1U);
  node_->onObservations(seen(ArmRole::kSearch, {kAppleB}, std::nullopt), now_);
  EXPECT_EQ(journal_->graph().nodeCount(), 2U);
  EXPECT_EQ(journal_->graph().node(1).colour, planning::NodeColour::kBlue);
}

TEST_F(CoordinatorNodeTest, ScanResultWaitsForObservationsPublishedJustBeforeIt) {
  startBoth();
  const std::uint64_t grasp_scan = out_.grasp[0].command_id();
  node_->onArmStatus(status(m::COMMAND_RESULT_SUCCEEDED, grasp_scan), now_, wall_);
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kScanning);
  // Repeats of the same result (arms publish status at >= 2 Hz) are not queued twice.
  node_->onArmStatus(status(m::COMMAND_RESULT_SUCCEEDED, grasp_scan), now_, wall_);
  // The observation overtaken by the result on another topic still counts for this scan.
  node_->onObservations(seen(ArmRole::kGrasp, {kAppleA}, kViewpoint), now_);
  advance(0.1);
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kScanning);
  advance(0.3);
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kTraversing);
  ASSERT_EQ(out_.grasp.size(), 2U);
  EXPECT_EQ(out_.grasp[1].type(), m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS);
  EXPECT_EQ(node_->counters().reports, 1U);
}

TEST_F(CoordinatorNodeTest, ConnectResultIsDeliveredWhenItsProposalArrives) {
  startBoth();
  node_->onObservations(seen(ArmRole::kSearch, {kAppleB}, std::nullopt), now_);
  node_->onArmStatus(status(m::COMMAND_RESULT_SUCCEEDED, out_.search[0].command_id(), ArmRole::kSearch), now_, wall_);
  advance(0.5);
  ASSERT_EQ(out_.path_requests.size(), 1U);
  const m::PathRequest request = out_.path_requests[0];
  EXPECT_EQ(node_->coordinator().searchState(), coordination::SearchState::kConnecting);
  // The arm's result overtakes its proposal: it is held, not counted as a failed connection.
  node_->onArmStatus(status(m::COMMAND_RESULT_SUCCEEDED, request.request_id(), ArmRole::kSearch), now_, wall_);
  EXPECT_EQ(node_->coordinator().searchState(), coordination::SearchState::kConnecting);
  m::PathProposal proposal;
  proposal.request_id(request.request_id());
  proposal.apple_node_id(request.apple_node_id());
  proposal.found(true);
  proposal.start_node_id(request.subgraph_node_ids()[0]);
  const Eigen::Vector3d start(request.subgraph_positions()[0].x(), request.subgraph_positions()[0].y(),
                              request.subgraph_positions()[0].z());
  proposal.waypoints().push_back(point(start + 0.5 * (kAppleB - start)));
  proposal.waypoints().push_back(point(start + 0.8 * (kAppleB - start)));
  node_->onPathProposal(proposal, now_);
  const planning::NodeId blue = *fromWireNodeId(request.apple_node_id());
  EXPECT_NE(journal_->graph().node(blue).proposed_approach, planning::kNoNode);
  EXPECT_TRUE(journal_->graph().loneNodes().empty());
  EXPECT_NE(node_->coordinator().searchState(), coordination::SearchState::kConnecting);
}

TEST_F(CoordinatorNodeTest, ConnectResultAfterItsProposalIsDeliveredAtOnce) {
  startBoth();
  node_->onObservations(seen(ArmRole::kSearch, {kAppleB}, std::nullopt), now_);
  node_->onArmStatus(status(m::COMMAND_RESULT_SUCCEEDED, out_.search[0].command_id(), ArmRole::kSearch), now_, wall_);
  advance(0.5);
  ASSERT_EQ(out_.path_requests.size(), 1U);
  const m::PathRequest request = out_.path_requests[0];
  m::PathProposal none;
  none.request_id(request.request_id());
  none.apple_node_id(request.apple_node_id());
  none.found(false);
  node_->onPathProposal(none, now_);
  m::ArmStatus failed = status(m::COMMAND_RESULT_FAILED, request.request_id(), ArmRole::kSearch);
  failed.error_text("no path");
  node_->onArmStatus(failed, now_, wall_);
  // No wait for a proposal that already came: the failure is counted now and retried.
  EXPECT_EQ(node_->counters().reports, 2U);
  EXPECT_EQ(out_.path_requests.size(), 2U);
}

TEST_F(CoordinatorNodeTest, ProposalWithUnknownNodesIsLoggedAndDropped) {
  startBoth();
  m::PathProposal proposal;
  proposal.request_id(99);
  proposal.apple_node_id(77);
  proposal.found(true);
  proposal.start_node_id(1);
  proposal.waypoints().push_back(point(kViewpoint));
  EXPECT_NO_THROW(node_->onPathProposal(proposal, now_));
  EXPECT_EQ(node_->counters().rejected_inputs, 1U);
  EXPECT_EQ(journal_->graph().nodeCount(), 1U);
}

TEST_F(CoordinatorNodeTest, ACommandNoArmStatusNamesIsSentAgainWithItsIdUntilOneDoes) {
  startBoth();
  ASSERT_EQ(out_.grasp.size(), 1U);
  const std::uint64_t scan = out_.grasp[0].command_id();
  advance(1.0);
  EXPECT_EQ(out_.grasp.size(), 1U) << "not before command_resend_s";
  advance(1.5);  // 2.5 s and no status named the scan: the first sample may never have arrived
  ASSERT_EQ(out_.grasp.size(), 2U);
  EXPECT_EQ(out_.grasp[1].command_id(), scan);
  EXPECT_EQ(out_.grasp[1].type(), m::ARM_COMMAND_TYPE_SCAN);
  // A status that names an older command does not count; one that names this one does.
  node_->onArmStatus(status(m::COMMAND_RESULT_NONE, 0), now_, wall_);
  advance(2.5);
  ASSERT_EQ(out_.grasp.size(), 3U);
  node_->onArmStatus(status(m::COMMAND_RESULT_RUNNING, scan), now_, wall_);
  advance(2.5);
  advance(2.5);
  EXPECT_EQ(out_.grasp.size(), 3U) << "the arm has it";
  // The Search arm never answered: its scan went out again every 2.5 s tick.
  EXPECT_GE(out_.search.size(), 4U);
  for (const m::ArmCommand& c : out_.search) EXPECT_EQ(c.command_id(), out_.search[0].command_id());
}

TEST_F(CoordinatorNodeTest, SilentArmGoesOfflineAndComesBack) {
  startBoth();
  now_ += 3.0;
  wall_ += 3.0;
  node_->onHeartbeat(ArmRole::kSearch, now_, wall_);
  node_->tick(now_, wall_);
  EXPECT_FALSE(node_->online(ArmRole::kGrasp));
  EXPECT_TRUE(node_->online(ArmRole::kSearch));
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kOffline);
  EXPECT_EQ(out_.fsm.back().state(), "grasp:OFFLINE");
  EXPECT_EQ(out_.fsm.back().trigger(), "arm_offline");
  const std::size_t sent = out_.grasp.size();
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_);
  EXPECT_FALSE(node_->online(ArmRole::kGrasp)) << "its cup is unknown until it sends an ArmStatus";
  node_->onArmStatus(status(m::COMMAND_RESULT_NONE, 0), now_, wall_);
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_);
  EXPECT_TRUE(node_->online(ArmRole::kGrasp));
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kRecovering);
  ASSERT_EQ(out_.grasp.size(), sent + 1U);
  EXPECT_EQ(out_.grasp.back().type(), m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS);
}

TEST_F(CoordinatorNodeTest, ArmRestartedWithinTheTimeoutIsResynchronised) {
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_, 100);
  node_->onHeartbeat(ArmRole::kSearch, now_, wall_, 200);
  node_->start(kGraspHome, now_, wall_);
  const std::size_t sent = out_.grasp.size();
  wall_ += 0.25;
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_, 100);  // same process: nothing happens
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kScanning);
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_, 101);  // a new process: its scan died with the old one
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kOffline);
  EXPECT_FALSE(node_->coordinator().activeCommand(ArmRole::kGrasp).has_value());
  wall_ += 0.25;
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_, 101);  // too early: its readers may not match yet
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kOffline);
  wall_ += 0.5;
  node_->onArmStatus(status(m::COMMAND_RESULT_NONE, 0), now_, wall_);
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_, 101);
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kRecovering);
  ASSERT_EQ(out_.grasp.size(), sent + 1U);
  EXPECT_EQ(out_.grasp.back().type(), m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS);
  EXPECT_EQ(node_->coordinator().searchState(), coordination::SearchState::kScanning);
}

TEST_F(CoordinatorNodeTest, EmergencyStopStopsBothArmsOnceAndResumeRecovers) {
  startBoth();
  m::EmergencyStop stop;
  stop.engaged(true);
  stop.source("operator");
  node_->onEmergencyStop(stop, now_);
  node_->onEmergencyStop(stop, now_);  // a repeat is not a second press
  ASSERT_EQ(out_.grasp.size(), 2U);
  EXPECT_EQ(out_.grasp.back().type(), m::ARM_COMMAND_TYPE_STOP);
  ASSERT_EQ(out_.search.size(), 2U);
  EXPECT_EQ(out_.search.back().type(), m::ARM_COMMAND_TYPE_STOP);
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kEmergencyStopped);
  stop.engaged(false);
  node_->onEmergencyStop(stop, now_);
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kRecovering);
}

TEST_F(CoordinatorNodeTest, ARestartedGraspArmHoldingAnAppleIsSentToPlaceIt) {
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_, 100);
  node_->onHeartbeat(ArmRole::kSearch, now_, wall_, 200);
  node_->start(kGraspHome, now_, wall_);
  const std::size_t sent = out_.grasp.size();
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_, 101);
  ASSERT_EQ(node_->coordinator().graspState(), coordination::GraspState::kOffline);
  wall_ += 1.0;
  m::ArmStatus cup = status(m::COMMAND_RESULT_NONE, 0);
  cup.holding_apple(true);
  node_->onArmStatus(cup, now_, wall_);
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_, 101);
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kPlacingHeld);
  ASSERT_EQ(out_.grasp.size(), sent + 1U);
  EXPECT_EQ(out_.grasp.back().type(), m::ARM_COMMAND_TYPE_PLACE);
}

TEST_F(CoordinatorNodeTest, AStartWithAnAppleInTheCupPlacesItFirst) {
  m::ArmStatus cup = status(m::COMMAND_RESULT_NONE, 0);
  cup.holding_apple(true);
  node_->onArmStatus(cup, now_, wall_);  // before start: only remembered
  EXPECT_TRUE(node_->statusSeen(ArmRole::kGrasp));
  startBoth();
  ASSERT_FALSE(out_.grasp.empty());
  EXPECT_EQ(out_.grasp[0].type(), m::ARM_COMMAND_TYPE_PLACE);
  EXPECT_EQ(out_.search[0].type(), m::ARM_COMMAND_TYPE_SCAN);
}

TEST_F(CoordinatorNodeTest, AReturningArmThatSendsNoStatusComesOnlineAfterAWhile) {
  startBoth();
  now_ += 3.0;
  wall_ += 3.0;
  node_->onHeartbeat(ArmRole::kSearch, now_, wall_);
  node_->tick(now_, wall_);
  ASSERT_FALSE(node_->online(ArmRole::kGrasp));
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_ += 1.0);
  EXPECT_FALSE(node_->online(ArmRole::kGrasp));
  node_->onHeartbeat(ArmRole::kGrasp, now_, wall_ += 3.0);
  EXPECT_TRUE(node_->online(ArmRole::kGrasp)) << "an arm without ArmStatus must not stay offline forever";
  EXPECT_EQ(node_->coordinator().graspState(), coordination::GraspState::kRecovering);
}

}  // namespace
}  // namespace coharvest::apps::coordinator
