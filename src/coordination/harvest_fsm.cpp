#include "coharvest/coordination/harvest_fsm.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace coharvest::coordination {
namespace {

using planning::kNoNode;
using planning::NodeColour;
using planning::NodeId;
using Guard = HarvestCoordinator::Guard;
using Action = HarvestCoordinator::Action;

template <typename State>
struct Transition {
  std::optional<State> from;  ///< nullopt: any state except `to`
  ArmEvent event;
  Guard guard;
  State to;
  Action action;
};

using G = GraspState;
using S = SearchState;
using E = ArmEvent;

// The Grasp arm's table (ARCHITECTURE.md prints it). Rows are tried in order; the first whose
// state, event and guard match fires. An event without a matching row is ignored.
const std::vector<Transition<GraspState>>& graspTable() {
  static const std::vector<Transition<GraspState>> table{
      {G::kIdle, E::kStart, Guard::kGraspArmHolding, G::kPlacingHeld, Action::kSendPlaceHeld},
      {G::kIdle, E::kStart, Guard::kAlways, G::kScanning, Action::kSendScan},
      {G::kScanning, E::kCommandSucceeded, Guard::kAlways, G::kSelectingTarget, Action::kNone},
      {G::kScanning, E::kCommandFailed, Guard::kRetryLeft, G::kScanning, Action::kSendScan},
      {G::kScanning, E::kCommandFailed, Guard::kOtherwise, G::kSelectingTarget, Action::kNone},
      {G::kScanning, E::kCommandTimedOut, Guard::kRetryLeft, G::kScanning, Action::kSendScan},
      {G::kScanning, E::kCommandTimedOut, Guard::kOtherwise, G::kSelectingTarget, Action::kNone},
      {G::kSelectingTarget, E::kEnter, Guard::kHasTarget, G::kTraversing, Action::kSendMoveAlongPath},
      {G::kSelectingTarget, E::kEnter, Guard::kWorkPending, G::kWaitingForWork, Action::kNone},
      // Before calling it a day: apples hidden from the first scan's viewpoints may show now.
      {G::kSelectingTarget, E::kEnter, Guard::kRescanLeft, G::kScanning, Action::kSendRescan},
      {G::kSelectingTarget, E::kEnter, Guard::kOtherwise, G::kFinished, Action::kNone},
      {G::kTraversing, E::kCommandSucceeded, Guard::kTargetIsBlue, G::kRegistering, Action::kSendRegisterScan},
      {G::kTraversing, E::kCommandSucceeded, Guard::kOtherwise, G::kApproaching, Action::kSendApproach},
      // The arm's own state failed it, not the apple: back to the last green node, then retry.
      {G::kTraversing, E::kCommandFailed, Guard::kArmStateFailure, G::kRecovering, Action::kRecoverAndRetry},
      {G::kTraversing, E::kCommandFailed, Guard::kAlways, G::kSelectingTarget, Action::kCountPickFailure},
      {G::kTraversing, E::kCommandTimedOut, Guard::kAlways, G::kSelectingTarget, Action::kCountPickFailure},
      {G::kRegistering, E::kCommandSucceeded, Guard::kTargetIsBlue, G::kSelectingTarget, Action::kCountPickFailure},
      {G::kRegistering, E::kCommandSucceeded, Guard::kOtherwise, G::kApproaching, Action::kSendApproach},
      {G::kRegistering, E::kCommandFailed, Guard::kArmStateFailure, G::kRecovering, Action::kRecoverAndRetry},
      {G::kRegistering, E::kCommandFailed, Guard::kAlways, G::kSelectingTarget, Action::kCountPickFailure},
      {G::kRegistering, E::kCommandTimedOut, Guard::kAlways, G::kSelectingTarget, Action::kCountPickFailure},
      {G::kApproaching, E::kCommandSucceeded, Guard::kAlways, G::kVerifying, Action::kSendVerify},
      {G::kApproaching, E::kCommandFailed, Guard::kTargetAbsent, G::kSelectingTarget, Action::kMarkEmpty},
      {G::kApproaching, E::kCommandFailed, Guard::kArmStateFailure, G::kRecovering, Action::kRecoverAndRetry},
      {G::kApproaching, E::kCommandFailed, Guard::kOtherwise, G::kSelectingTarget, Action::kCountPickFailure},
      {G::kApproaching, E::kCommandTimedOut, Guard::kAlways, G::kSelectingTarget, Action::kCountPickFailure},
      {G::kVerifying, E::kCommandSucceeded, Guard::kAlways, G::kPlacing, Action::kMarkEmptyAndPlace},
      {G::kVerifying, E::kCommandFailed, Guard::kAlways, G::kPlacing, Action::kSendPlace},
      {G::kVerifying, E::kCommandTimedOut, Guard::kAlways, G::kPlacing, Action::kSendPlace},
      {G::kPlacing, E::kCommandSucceeded, Guard::kAlways, G::kSelectingTarget, Action::kRecordPicked},
      // A PLACE that failed with the apple still in the cup: place it again before anything
      // else (the next approach would carry it into the tree); a second failure stops.
      {G::kPlacing, E::kCommandFailed, Guard::kReportHolding, G::kPlacingHeld, Action::kSendPlaceHeld},
      {G::kPlacing, E::kCommandFailed, Guard::kAlways, G::kSelectingTarget, Action::kNone},
      {G::kPlacing, E::kCommandTimedOut, Guard::kAlways, G::kSelectingTarget, Action::kNone},
      {G::kWaitingForWork, E::kGraphChanged, Guard::kHasTarget, G::kTraversing, Action::kSendMoveAlongPath},
      {G::kWaitingForWork, E::kGraphChanged, Guard::kWorkPending, G::kWaitingForWork, Action::kNone},
      {G::kWaitingForWork, E::kGraphChanged, Guard::kRescanLeft, G::kScanning, Action::kSendRescan},
      {G::kWaitingForWork, E::kGraphChanged, Guard::kOtherwise, G::kFinished, Action::kNone},
      {G::kFinished, E::kGraphChanged, Guard::kHasTarget, G::kTraversing, Action::kSendMoveAlongPath},
      {G::kRecovering, E::kCommandSucceeded, Guard::kAlways, G::kSelectingTarget, Action::kNone},
      // The last green node may have no IK for the tool as it is now: the scan's joint viewpoints need none.
      {G::kRecovering, E::kCommandFailed, Guard::kRecoveryScanLeft, G::kScanning, Action::kSendRecoveryScan},
      {G::kRecovering, E::kCommandFailed, Guard::kAlways, G::kEmergencyStopped, Action::kSendStop},
      {G::kRecovering, E::kCommandTimedOut, Guard::kAlways, G::kEmergencyStopped, Action::kSendStop},
      // An apple in the cup goes to the bin before anything else: never pick it twice.
      {G::kPlacingHeld, E::kCommandSucceeded, Guard::kNoApplesKnown, G::kScanning, Action::kSendScan},
      {G::kPlacingHeld, E::kCommandSucceeded, Guard::kOtherwise, G::kRecovering, Action::kRecordHeldAndMoveToLastNode},
      // Blocked on the way to the bin with the apple still held: from the last green node the
      // route is another; past max_held_returns it waits for a person.
      {G::kPlacingHeld, E::kCommandFailed, Guard::kHeldReturnLeft, G::kReturningHeld, Action::kSendReturnHeld},
      // Lost on the way (the cup reports empty): nothing is stuck, the arm is free; as a PLACE
      // that lost its apple (orchard_row seed 15 at 31e7a61: e-stopped at 244 of 480 s so).
      {G::kPlacingHeld, E::kCommandFailed, Guard::kReportEmpty, G::kSelectingTarget, Action::kNone},
      {G::kPlacingHeld, E::kCommandFailed, Guard::kAlways, G::kEmergencyStopped, Action::kSendStop},
      {G::kPlacingHeld, E::kCommandTimedOut, Guard::kAlways, G::kEmergencyStopped, Action::kSendStop},
      {G::kReturningHeld, E::kCommandSucceeded, Guard::kAlways, G::kPlacingHeld, Action::kSendPlaceHeld},
      {G::kReturningHeld, E::kCommandFailed, Guard::kAlways, G::kEmergencyStopped, Action::kSendStop},
      {G::kReturningHeld, E::kCommandTimedOut, Guard::kAlways, G::kEmergencyStopped, Action::kSendStop},
      {G::kOffline, E::kArmOnline, Guard::kGraspArmHolding, G::kPlacingHeld, Action::kSendPlaceHeld},
      {G::kOffline, E::kArmOnline, Guard::kAlways, G::kRecovering, Action::kSendMoveToLastNode},
      {G::kEmergencyStopped, E::kResume, Guard::kGraspArmHolding, G::kPlacingHeld, Action::kSendPlaceHeld},
      {G::kEmergencyStopped, E::kResume, Guard::kAlways, G::kRecovering, Action::kSendMoveToLastNode},
      {std::nullopt, E::kArmOffline, Guard::kAlways, G::kOffline, Action::kFailActive},
      {std::nullopt, E::kEmergencyStop, Guard::kAlways, G::kEmergencyStopped, Action::kSendStop},
  };
  return table;
}

const std::vector<Transition<SearchState>>& searchTable() {
  static const std::vector<Transition<SearchState>> table{
      {S::kIdle, E::kStart, Guard::kAlways, S::kScanning, Action::kSendScan},
      {S::kScanning, E::kCommandSucceeded, Guard::kAlways, S::kSelectingBlue, Action::kNone},
      {S::kScanning, E::kCommandFailed, Guard::kAlways, S::kSelectingBlue, Action::kNone},
      {S::kScanning, E::kCommandTimedOut, Guard::kAlways, S::kSelectingBlue, Action::kNone},
      {S::kSelectingBlue, E::kEnter, Guard::kHasLoneBlue, S::kConnecting, Action::kSendConnect},
      // Picks uncover apples that were behind: look again while that keeps finding some.
      {S::kSelectingBlue, E::kEnter, Guard::kRescanLeft, S::kScanning, Action::kSendRescan},
      {S::kSelectingBlue, E::kEnter, Guard::kOtherwise, S::kWaitingForWork, Action::kNone},
      {S::kConnecting, E::kCommandSucceeded, Guard::kBlueStillLone, S::kSelectingBlue, Action::kCountConnectFailure},
      {S::kConnecting, E::kCommandSucceeded, Guard::kOtherwise, S::kSelectingBlue, Action::kNone},
      {S::kConnecting, E::kCommandFailed, Guard::kArmStateFailure, S::kSelectingBlue, Action::kCountArmStateFailure},
      {S::kConnecting, E::kCommandFailed, Guard::kAlways, S::kSelectingBlue, Action::kCountConnectFailure},
      {S::kConnecting, E::kCommandTimedOut, Guard::kAlways, S::kSelectingBlue, Action::kCountConnectFailure},
      {S::kWaitingForWork, E::kGraphChanged, Guard::kHasLoneBlue, S::kConnecting, Action::kSendConnect},
      {S::kWaitingForWork, E::kGraphChanged, Guard::kRescanLeft, S::kScanning, Action::kSendRescan},
      {S::kOffline, E::kArmOnline, Guard::kAlways, S::kSelectingBlue, Action::kNone},
      {S::kEmergencyStopped, E::kResume, Guard::kAlways, S::kSelectingBlue, Action::kNone},
      {std::nullopt, E::kArmOffline, Guard::kAlways, S::kOffline, Action::kFailActive},
      {std::nullopt, E::kEmergencyStop, Guard::kAlways, S::kEmergencyStopped, Action::kSendStop},
  };
  return table;
}

template <typename State>
const Transition<State>* findRow(const std::vector<Transition<State>>& table, State state, ArmEvent event,
                                 const std::function<bool(Guard)>& holds) {
  for (const Transition<State>& row : table) {
    const bool state_matches = row.from ? *row.from == state : state != row.to;
    if (state_matches && row.event == event && holds(row.guard)) {
      return &row;
    }
  }
  return nullptr;
}

}  // namespace

std::string_view toString(GraspState state) {
  switch (state) {
    case G::kIdle:
      return "idle";
    case G::kScanning:
      return "scanning";
    case G::kSelectingTarget:
      return "selecting_target";
    case G::kTraversing:
      return "traversing";
    case G::kRegistering:
      return "registering";
    case G::kApproaching:
      return "approaching";
    case G::kVerifying:
      return "verifying";
    case G::kPlacing:
      return "placing";
    case G::kWaitingForWork:
      return "waiting_for_work";
    case G::kRecovering:
      return "recovering";
    case G::kPlacingHeld:
      return "placing_held";
    case G::kReturningHeld:
      return "returning_held";
    case G::kOffline:
      return "offline";
    case G::kEmergencyStopped:
      return "emergency_stopped";
    case G::kFinished:
      return "finished";
  }
  return "unknown";
}

std::string_view toString(SearchState state) {
  switch (state) {
    case S::kIdle:
      return "idle";
    case S::kScanning:
      return "scanning";
    case S::kSelectingBlue:
      return "selecting_blue";
    case S::kConnecting:
      return "connecting";
    case S::kWaitingForWork:
      return "waiting_for_work";
    case S::kOffline:
      return "offline";
    case S::kEmergencyStopped:
      return "emergency_stopped";
  }
  return "unknown";
}

std::string_view toString(ArmEvent event) {
  switch (event) {
    case E::kStart:
      return "start";
    case E::kEnter:
      return "enter";
    case E::kCommandSucceeded:
      return "command_succeeded";
    case E::kCommandFailed:
      return "command_failed";
    case E::kCommandTimedOut:
      return "command_timed_out";
    case E::kGraphChanged:
      return "graph_changed";
    case E::kArmOffline:
      return "arm_offline";
    case E::kArmOnline:
      return "arm_online";
    case E::kEmergencyStop:
      return "emergency_stop";
    case E::kResume:
      return "resume";
  }
  return "unknown";
}

std::string_view toString(CommandKind kind) {
  switch (kind) {
    case CommandKind::kScan:
      return "scan";
    case CommandKind::kMoveAlong:
      return "move_along";
    case CommandKind::kApproachAndGrasp:
      return "approach_and_grasp";
    case CommandKind::kVerifyEmpty:
      return "verify_empty";
    case CommandKind::kPlace:
      return "place";
    case CommandKind::kConnectBlueNode:
      return "connect_blue_node";
    case CommandKind::kStop:
      return "stop";
  }
  return "unknown";
}

bool isArmStateFailure(std::string_view reason) {
  auto has = [&](std::string_view phrase) { return reason.find(phrase) != std::string_view::npos; };
  // A stall on the approach's own moves (pre-grasp, contact, pull back) is the target's
  // surroundings holding the arm back, a branch or a neighbouring apple: on orchard_row seed 11
  // the same contact pose stalled four times in a row, 60 s of a 300 s run.
  const bool at_the_target =
      reason.starts_with("pre-grasp ") || reason.starts_with("contact ") || reason.starts_with("pull back ");
  if (at_the_target && has("did not reach the goal")) return false;
  if (has("start invalid") || has("stands in a contact") || has("internal error") || has("did not reach the goal") ||
      has("did not come to rest") || has("no camera frame captured")) {
    return true;
  }
  // The first leg goes to a green node the arm has stood at: planning it can only fail from
  // where the arm is now, unless the node itself has no free pose any more. Later legs or the
  // approach failing may be the target's doing.
  if (unreachableWaypointOf(reason)) return false;
  const bool first_leg = reason.starts_with("waypoint 1/");
  return first_leg && (has(": no IK solution") || has(": goal invalid") || has(": no path found") ||
                       has(": validation failed"));
}

bool approachHasNoPose(std::string_view reason) {
  auto has = [&](std::string_view phrase) { return reason.find(phrase) != std::string_view::npos; };
  // Apples stand in a pose only for a while (picked, knocked off, or placed anew by the next look):
  // a neighbour's core, a neighbour kept out whole ("the apple at"), one the graph knows.
  return (reason.starts_with("pre-grasp ") || reason.starts_with("contact ")) &&
         (has(": goal invalid") || has(": no IK solution")) && !has("the other arm") && !has("the core of the apple") &&
         !has("touches the apple at") && !has("the known apple at");
}

std::optional<int> blockedWaypointOf(std::string_view reason) {
  constexpr std::string_view kPrefix = "waypoint ";
  if (!reason.starts_with(kPrefix) || reason.find(": blocked: ") == std::string_view::npos) return std::nullopt;
  int k = 0;
  std::size_t i = kPrefix.size();
  for (; i < reason.size() && reason[i] >= '0' && reason[i] <= '9' && k < 100000; ++i) k = 10 * k + (reason[i] - '0');
  if (i == kPrefix.size() || i >= reason.size() || reason[i] != '/' || k < 1) return std::nullopt;
  return k;
}

std::optional<int> unreachableWaypointOf(std::string_view reason) {
  constexpr std::string_view kPrefix = "waypoint ";
  if (!reason.starts_with(kPrefix)) return std::nullopt;
  // The waypoint's own goal, not a later part of the text: "waypoint K/N (x, y, z): goal invalid".
  const std::size_t close = reason.find("): ");
  if (close == std::string_view::npos || reason.substr(close + 3).rfind("goal invalid", 0) != 0) return std::nullopt;
  if (reason.find("the other arm") != std::string_view::npos) return std::nullopt;  // it moves on
  int k = 0;
  std::size_t i = kPrefix.size();
  for (; i < reason.size() && reason[i] >= '0' && reason[i] <= '9' && k < 100000; ++i) k = 10 * k + (reason[i] - '0');
  if (i == kPrefix.size() || i >= reason.size() || reason[i] != '/' || k < 1) return std::nullopt;
  return k;
}

void CoordinatorConfig::validate() const {
  auto positive = [](int value, const char* field) {
    if (value < 1) {
      throw std::invalid_argument(std::string("CoordinatorConfig.") + field + " is " + std::to_string(value) +
                                  "; it must be at least 1");
    }
  };
  positive(max_scan_attempts, "max_scan_attempts");
  positive(max_pick_attempts, "max_pick_attempts");
  positive(max_connect_attempts, "max_connect_attempts");
  auto notNegative = [](int value, const char* field) {
    if (value < 0) {
      throw std::invalid_argument(std::string("CoordinatorConfig.") + field + " is " + std::to_string(value) +
                                  "; it must be 0 (off) or more");
    }
  };
  notNegative(max_rescan_rounds, "max_rescan_rounds");
  notNegative(max_arm_state_retries, "max_arm_state_retries");
  notNegative(max_recovery_scans, "max_recovery_scans");
  notNegative(max_held_returns, "max_held_returns");
  if (!(connect_retry_nearer_m >= 0.0) || !std::isfinite(connect_retry_nearer_m)) {
    throw std::invalid_argument("CoordinatorConfig.connect_retry_nearer_m is " + std::to_string(connect_retry_nearer_m) +
                                "; it must be 0 (never ask again) or a positive distance in m");
  }
  for (std::size_t i = 0; i < command_timeout_s.size(); ++i) {
    if (!(command_timeout_s[i] > 0.0) || !std::isfinite(command_timeout_s[i])) {
      throw std::invalid_argument("CoordinatorConfig.command_timeout_s[" +
                                  std::string(toString(static_cast<CommandKind>(i))) + "] must be a positive number");
    }
  }
}

HarvestCoordinator::HarvestCoordinator(HarvestJournal& journal, CoordinatorConfig config)
    : journal_(journal), config_(config) {
  config_.validate();
}

std::vector<CommandRequest> HarvestCoordinator::start(const Eigen::Vector3d& grasp_arm_location, double now_s,
                                                      bool grasp_arm_holding) {
  std::vector<CommandRequest> out;
  grasp_arm_holding_ = grasp_arm_holding;
  // Where the Grasp arm stands is the graph's first green node (a restart reuses its last one).
  const bool resumed = journal_.recovery().records_replayed > 0 && journal_.graph().graspArmNode() != kNoNode;
  if (!resumed) {
    (void)journal_.graspArmMoved(grasp_arm_location, now_s);
  }
  if (resumed) {
    // A restart: the graph and progress are back, the arms' positions and commands are not.
    if (grasp_arm_holding_) {
      enterGrasp(G::kPlacingHeld, now_s);
      act(ArmRole::kGrasp, Action::kSendPlaceHeld, nullptr, now_s, out);
    } else {
      enterGrasp(G::kRecovering, now_s);
      act(ArmRole::kGrasp, Action::kSendMoveToLastNode, nullptr, now_s, out);
    }
    enterSearch(S::kSelectingBlue, now_s);
    dispatchSearch(E::kEnter, nullptr, now_s, out);
    return out;
  }
  dispatchGrasp(E::kStart, nullptr, now_s, out);
  dispatchSearch(E::kStart, nullptr, now_s, out);
  return out;
}

std::vector<CommandRequest> HarvestCoordinator::onCommandResult(ArmRole arm, std::uint64_t command_id,
                                                                const CommandReport& report, double now_s) {
  std::vector<CommandRequest> out;
  const auto active = active_.find(arm);
  if (active == active_.end() || active->second.request.id != command_id) {
    return out;  // stale: an older command, or one already timed out
  }
  const CommandRequest request = active->second.request;
  active_.erase(active);
  if (arm == ArmRole::kGrasp && request.kind == CommandKind::kMoveAlong && report.succeeded) {
    // Each leg between consecutive waypoints was a checked, free move: record it in the graph.
    for (const Eigen::Vector3d& waypoint : request.waypoints) {
      (void)journal_.graspArmMoved(waypoint, now_s);
    }
  }
  const ArmEvent event = report.succeeded ? E::kCommandSucceeded : E::kCommandFailed;
  if (arm == ArmRole::kGrasp) {
    dispatchGrasp(event, &report, now_s, out);
    // Its moves add green nodes, which may bring a blue node given up on back within reach.
    wakeSearchArm(now_s, out);
  } else {
    dispatchSearch(event, &report, now_s, out);
  }
  return out;
}

std::vector<CommandRequest> HarvestCoordinator::onGraspArmMoved(const Eigen::Vector3d& location_world, double now_s) {
  std::vector<CommandRequest> out;
  const planning::GraspArmMoveResult moved = journal_.graspArmMoved(location_world, now_s);
  if (moved.created) wakeSearchArm(now_s, out);
  return out;
}

void HarvestCoordinator::wakeSearchArm(double now_s, std::vector<CommandRequest>& out) {
  if (search_state_ == S::kWaitingForWork && chooseLoneBlue().has_value()) {
    dispatchSearch(E::kGraphChanged, nullptr, now_s, out);
  }
}

std::vector<CommandRequest> HarvestCoordinator::onObservation(const planning::AppleObservation& observation,
                                                              double now_s) {
  std::vector<CommandRequest> out;
  if (observation.arm == planning::ObservingArm::kGraspArm && journal_.graph().graspArmNode() == kNoNode) {
    return out;  // the Grasp arm has not been placed in the graph yet: nothing to see it from
  }
  const planning::ObservationResult result = journal_.observe(observation);
  if (result.outcome == planning::ObservationOutcome::kNewRedNode ||
      result.outcome == planning::ObservationOutcome::kNewBlueNode ||
      result.outcome == planning::ObservationOutcome::kBlueTurnedRed) {
    if (result.outcome != planning::ObservationOutcome::kBlueTurnedRed) {
      ++apples_found_;
    }
    notifyGraphChanged(now_s, out);
  }
  return out;
}

std::vector<CommandRequest> HarvestCoordinator::onPathProposal(NodeId from, NodeId target,
                                                               const std::vector<Eigen::Vector3d>& waypoints_world,
                                                               double now_s) {
  std::vector<CommandRequest> out;
  const planning::ProposalResult result = journal_.connectProposedPath(from, target, waypoints_world, now_s);
  if (result.status == planning::ProposalStatus::kConnected) {
    notifyGraphChanged(now_s, out);
  }
  return out;
}

std::vector<CommandRequest> HarvestCoordinator::onArmOffline(ArmRole arm, double now_s) {
  std::vector<CommandRequest> out;
  if (arm == ArmRole::kGrasp) {
    dispatchGrasp(E::kArmOffline, nullptr, now_s, out);
  } else {
    dispatchSearch(E::kArmOffline, nullptr, now_s, out);
  }
  return out;
}

std::vector<CommandRequest> HarvestCoordinator::onArmOnline(ArmRole arm, double now_s, bool grasp_arm_holding) {
  std::vector<CommandRequest> out;
  if (arm == ArmRole::kGrasp) {
    grasp_arm_holding_ = grasp_arm_holding;
    dispatchGrasp(E::kArmOnline, nullptr, now_s, out);
  } else {
    dispatchSearch(E::kArmOnline, nullptr, now_s, out);
  }
  return out;
}

std::vector<CommandRequest> HarvestCoordinator::onEmergencyStop(double now_s) {
  std::vector<CommandRequest> out;
  dispatchGrasp(E::kEmergencyStop, nullptr, now_s, out);
  dispatchSearch(E::kEmergencyStop, nullptr, now_s, out);
  return out;
}

std::vector<CommandRequest> HarvestCoordinator::onResume(double now_s, bool grasp_arm_holding) {
  std::vector<CommandRequest> out;
  grasp_arm_holding_ = grasp_arm_holding;
  dispatchGrasp(E::kResume, nullptr, now_s, out);
  dispatchSearch(E::kResume, nullptr, now_s, out);
  return out;
}

std::vector<CommandRequest> HarvestCoordinator::tick(double now_s) {
  std::vector<CommandRequest> out;
  for (const ArmRole arm : {ArmRole::kGrasp, ArmRole::kSearch}) {
    const auto active = active_.find(arm);
    if (active == active_.end() || now_s < active->second.deadline_s ||
        active->second.request.kind == CommandKind::kStop) {
      continue;
    }
    active_.erase(active);
    CommandRequest stop;
    stop.arm = arm;
    stop.kind = CommandKind::kStop;
    send(stop, now_s, out);
    if (arm == ArmRole::kGrasp) {
      dispatchGrasp(E::kCommandTimedOut, nullptr, now_s, out);
    } else {
      dispatchSearch(E::kCommandTimedOut, nullptr, now_s, out);
    }
  }
  return out;
}

bool HarvestCoordinator::finished() const {
  const bool search_done = search_state_ == S::kWaitingForWork || search_state_ == S::kOffline;
  return grasp_state_ == G::kFinished && search_done && !chooseLoneBlue().has_value();
}

std::optional<CommandRequest> HarvestCoordinator::activeCommand(ArmRole arm) const {
  const auto active = active_.find(arm);
  if (active == active_.end()) {
    return std::nullopt;
  }
  return active->second.request;
}

void HarvestCoordinator::dispatchGrasp(ArmEvent event, const CommandReport* report, double now_s,
                                       std::vector<CommandRequest>& out) {
  const Transition<GraspState>* row =
      findRow(graspTable(), grasp_state_, event, [&](Guard g) { return guard(ArmRole::kGrasp, g, report); });
  if (row == nullptr) {
    return;
  }
  act(ArmRole::kGrasp, row->action, report, now_s, out);
  enterGrasp(row->to, now_s);
  if (row->action == Action::kRecordPicked || row->action == Action::kRecordHeldAndMoveToLastNode) {
    // A pick may uncover apples for the Search arm; it hears first, so that the Grasp arm's
    // next choice sees it scanning (work pending) rather than finishing.
    dispatchSearch(E::kGraphChanged, nullptr, now_s, out);
  }
  if (row->to == G::kSelectingTarget) {
    dispatchGrasp(E::kEnter, nullptr, now_s, out);
  }
}

void HarvestCoordinator::dispatchSearch(ArmEvent event, const CommandReport* report, double now_s,
                                        std::vector<CommandRequest>& out) {
  const Transition<SearchState>* row =
      findRow(searchTable(), search_state_, event, [&](Guard g) { return guard(ArmRole::kSearch, g, report); });
  if (row == nullptr) {
    return;
  }
  act(ArmRole::kSearch, row->action, report, now_s, out);
  enterSearch(row->to, now_s);
  if (row->to == S::kSelectingBlue) {
    dispatchSearch(E::kEnter, nullptr, now_s, out);
  }
  // What the Search arm does decides whether the Grasp arm still has work coming.
  if (row->to == S::kWaitingForWork || row->to == S::kOffline || row->to == S::kEmergencyStopped) {
    dispatchGrasp(E::kGraphChanged, nullptr, now_s, out);
  }
}

bool HarvestCoordinator::guard(ArmRole arm, Guard g, const CommandReport* report) const {
  switch (g) {
    case Guard::kAlways:
    case Guard::kOtherwise:
      return true;
    case Guard::kRetryLeft:
      return scan_attempts_ < config_.max_scan_attempts;
    case Guard::kHasTarget:
      return chooseTarget().has_value();
    case Guard::kTargetIsBlue:
      return target_ != kNoNode && journal_.graph().node(target_).colour == NodeColour::kBlue;
    case Guard::kWorkPending: {
      const bool search_working =
          search_state_ == S::kScanning || search_state_ == S::kConnecting || search_state_ == S::kSelectingBlue;
      const bool search_available = search_state_ != S::kOffline && search_state_ != S::kEmergencyStopped;
      return search_working || (search_available && chooseLoneBlue().has_value());
    }
    case Guard::kTargetAbsent:
      return report != nullptr && report->target_absent;
    case Guard::kHasLoneBlue:
      return arm == ArmRole::kSearch && chooseLoneBlue().has_value();
    case Guard::kBlueStillLone: {
      // The arm says it is done, but no accepted path reached the graph.
      if (connect_target_ == kNoNode) {
        return false;
      }
      const std::vector<NodeId> lone = journal_.graph().loneNodes();
      return std::find(lone.begin(), lone.end(), connect_target_) != lone.end();
    }
    case Guard::kGraspArmHolding:
      return arm == ArmRole::kGrasp && grasp_arm_holding_;
    case Guard::kReportHolding:
      return arm == ArmRole::kGrasp && report != nullptr && report->holding_apple;
    case Guard::kReportEmpty:
      return arm == ArmRole::kGrasp && report != nullptr && !report->holding_apple;
    case Guard::kRecoveryScanLeft:
      return recovery_scans_ < config_.max_recovery_scans;
    case Guard::kHeldReturnLeft:
      return arm == ArmRole::kGrasp && report != nullptr && report->holding_apple &&
             held_returns_ < config_.max_held_returns && journal_.graph().graspArmNode() != kNoNode;
    case Guard::kRescanLeft: {
      const auto rescans = rescans_.find(arm);
      const int done = rescans == rescans_.end() ? 0 : rescans->second;
      if (done >= config_.max_rescan_rounds) {
        return false;
      }
      const auto at_scan = apples_at_scan_.find(arm);
      const bool last_found_new = done == 0 || (at_scan != apples_at_scan_.end() && apples_found_ > at_scan->second);
      if (arm == ArmRole::kSearch) {
        // Only picks change what the Search arm can see from its fixed scan.
        return last_found_new && journal_.progress().picked.size() > picked_at_search_scan_;
      }
      return last_found_new;
    }
    case Guard::kArmStateFailure: {
      if (report == nullptr || !report->arm_state_failure) {
        return false;
      }
      const NodeId subject = arm == ArmRole::kGrasp ? target_ : connect_target_;
      const auto used = arm_state_failures_.find(subject);
      return (used == arm_state_failures_.end() ? 0 : used->second) < config_.max_arm_state_retries;
    }
    case Guard::kNoApplesKnown: {
      const std::vector<planning::GraphNode>& nodes = journal_.graph().nodes();
      return std::none_of(nodes.begin(), nodes.end(),
                          [](const planning::GraphNode& n) { return n.type == planning::NodeType::kApple; });
    }
  }
  return false;
}

void HarvestCoordinator::act(ArmRole arm, Action action, const CommandReport* report, double now_s,
                             std::vector<CommandRequest>& out) {
  const planning::AppleGraph& graph = journal_.graph();
  CommandRequest request;
  request.arm = arm;
  auto targetRequest = [&](CommandKind kind) {
    request.kind = kind;
    request.target = target_;
    request.target_location = graph.node(target_).location;
    request.target_diameter_m = graph.node(target_).estimated_diameter_m;
    send(request, now_s, out);
  };
  // The green node the final approach starts from: the last waypoint of the travelled path.
  auto viewpoint = [&]() { return target_path_.size() >= 2 ? target_path_[target_path_.size() - 2] : kNoNode; };
  switch (action) {
    case Action::kNone:
      return;
    case Action::kSendScan:
      if (arm == ArmRole::kGrasp) {
        ++scan_attempts_;
      } else {
        picked_at_search_scan_ = journal_.progress().picked.size();
      }
      apples_at_scan_[arm] = apples_found_;
      request.kind = CommandKind::kScan;
      send(request, now_s, out);
      return;
    case Action::kSendRescan:
      // The message has no scan-round field: the arm rescans its viewpoints as it would first.
      ++rescans_[arm];
      act(arm, Action::kSendScan, report, now_s, out);
      return;
    case Action::kSendRecoveryScan:
      ++recovery_scans_;
      scan_attempts_ = 0;
      act(arm, Action::kSendScan, report, now_s, out);
      return;
    case Action::kRecoverAndRetry:
      if (target_ != kNoNode) {
        ++arm_state_failures_[target_];
        if (report != nullptr && report->reason.starts_with("waypoint 1/") &&
            report->reason.find(": no path found") != std::string::npos && target_path_.size() >= 2) {
          const std::pair<NodeId, NodeId> leg{std::min(target_path_[0], target_path_[1]), std::max(target_path_[0], target_path_[1])};
          if (++first_leg_refusals_[leg] >= 2) blocked_legs_.insert(leg);
        }
      }
      act(arm, Action::kSendMoveToLastNode, report, now_s, out);
      return;
    case Action::kCountArmStateFailure:
      if (connect_target_ != kNoNode) {
        ++arm_state_failures_[connect_target_];
      }
      connect_target_ = kNoNode;
      return;
    case Action::kSendMoveAlongPath: {
      const std::optional<planning::GraphPath> path = chooseTarget();
      if (!path) {
        return;
      }
      target_ = path->nodes.back();
      target_path_ = path->nodes;
      request.kind = CommandKind::kMoveAlong;
      request.target = target_;
      request.target_location = graph.node(target_).location;
      // Every green node after the arm's own, up to the one the target is approached from.
      for (std::size_t i = 1; i + 1 < path->nodes.size(); ++i) {
        request.waypoints.push_back(graph.node(path->nodes[i]).location);
      }
      if (request.waypoints.empty()) {
        request.waypoints.push_back(graph.node(path->nodes.front()).location);  // already there
      }
      send(request, now_s, out);
      return;
    }
    case Action::kSendRegisterScan:
      targetRequest(CommandKind::kScan);
      return;
    case Action::kSendApproach:
      targetRequest(CommandKind::kApproachAndGrasp);
      return;
    case Action::kSendVerify:
      targetRequest(CommandKind::kVerifyEmpty);
      return;
    case Action::kSendPlace:
      request.kind = CommandKind::kPlace;
      send(request, now_s, out);
      return;
    case Action::kSendPlaceHeld: {
      // The apple in the cup is the last one the arm was sent to grasp; one already recorded
      // in the bin cannot be in the cup as well, so then it is placed without a record.
      const NodeId held = journal_.progress().grasp_target;
      target_ = held != kNoNode && journal_.progress().picked.count(held) == 0U ? held : kNoNode;
      target_path_.clear();
      grasp_arm_holding_ = false;  // used up: a later re-sync reports the cup afresh
      request.kind = CommandKind::kPlace;
      request.target = target_;
      send(request, now_s, out);
      return;
    }
    case Action::kSendReturnHeld:
      ++held_returns_;
      act(arm, Action::kSendMoveToLastNode, report, now_s, out);
      return;
    case Action::kRecordHeldAndMoveToLastNode:
      held_returns_ = 0;
      if (target_ != kNoNode) {
        journal_.applePicked(target_, now_s);
      }
      act(arm, Action::kSendMoveToLastNode, report, now_s, out);
      return;
    case Action::kMarkEmptyAndPlace: {
      const NodeId from = viewpoint();
      journal_.verifiedEmpty(target_, from != kNoNode && graph.node(from).colour == NodeColour::kGreen ? from : kNoNode,
                             now_s);
      // The arm stands at the (now green) apple node: that is where it comes back to.
      (void)journal_.graspArmMoved(graph.node(target_).location, now_s);
      request.kind = CommandKind::kPlace;
      send(request, now_s, out);
      return;
    }
    case Action::kMarkEmpty: {
      const NodeId from = viewpoint();
      journal_.verifiedEmpty(target_, from != kNoNode && graph.node(from).colour == NodeColour::kGreen ? from : kNoNode,
                             now_s);
      target_ = kNoNode;
      return;
    }
    case Action::kRecordPicked:
      if (target_ != kNoNode) {
        journal_.applePicked(target_, now_s);
      }
      recovery_scans_ = 0;
      target_ = kNoNode;
      target_path_.clear();
      return;
    case Action::kCountPickFailure: {
      if (target_ == kNoNode) {
        return;
      }
      // Waypoint K is path node K (node 0 is where the arm stood): the leg from node K - 1.
      if (report != nullptr && report->unreachable_waypoint) {
        // The way was at fault, not the apple: paths go round the node from now on. Waypoints
        // are the path's nodes between the arm's and the target (with none, the arm was sent to
        // its own node, which no path can go round); a node found unreachable twice counts
        // against the apple after all, or the same command would go out for ever.
        const auto k = static_cast<std::size_t>(*report->unreachable_waypoint);
        if (target_path_.size() > 2 && k + 1 < target_path_.size() && unreachable_nodes_.insert(target_path_[k]).second) {
          target_ = kNoNode;
          target_path_.clear();
          return;
        }
      }
      if (report != nullptr && report->blocked_waypoint &&
          static_cast<std::size_t>(*report->blocked_waypoint) < target_path_.size()) {
        const NodeId a = target_path_[static_cast<std::size_t>(*report->blocked_waypoint) - 1];
        const NodeId b = target_path_[static_cast<std::size_t>(*report->blocked_waypoint)];
        blocked_legs_.insert({std::min(a, b), std::max(a, b)});
      }
      if (report != nullptr && approachHasNoPose(report->reason)) {
        pick_failures_[target_] = config_.max_pick_attempts;
        journal_.appleAbandoned(target_, "no approach pose: " + report->reason, now_s);
      } else if (++pick_failures_[target_] >= config_.max_pick_attempts) {
        journal_.appleAbandoned(target_,
                                "gave up after " + std::to_string(pick_failures_[target_]) + " failed attempts" +
                                    (report != nullptr && !report->reason.empty() ? ": " + report->reason : ""),
                                now_s);
      }
      target_ = kNoNode;
      target_path_.clear();
      return;
    }
    case Action::kSendMoveToLastNode: {
      const NodeId last = graph.graspArmNode();
      if (last == kNoNode) {
        request.kind = CommandKind::kScan;
      } else {
        request.kind = CommandKind::kMoveAlong;
        request.waypoints.push_back(graph.node(last).location);
      }
      target_ = kNoNode;
      target_path_.clear();
      send(request, now_s, out);
      return;
    }
    case Action::kSendConnect: {
      const std::optional<NodeId> blue = chooseLoneBlue();
      if (!blue) {
        return;
      }
      connect_target_ = *blue;
      connect_nearest_m_ = nearestGreenM(*blue, graph.graspArmSubgraph().green);
      if (journal_.progress().unconnected.count(*blue) > 0) {
        // Asked again because a green node came nearer: one more attempt.
        connect_failures_[*blue] = config_.max_connect_attempts - 1;
      }
      request.kind = CommandKind::kConnectBlueNode;
      request.target = *blue;
      request.target_location = graph.node(*blue).location;
      request.target_diameter_m = graph.node(*blue).estimated_diameter_m;
      for (const NodeId green : graph.graspArmSubgraph().green) {
        request.goal_nodes.push_back({green, graph.node(green).location});
      }
      send(request, now_s, out);
      return;
    }
    case Action::kCountConnectFailure:
      if (connect_target_ != kNoNode && ++connect_failures_[connect_target_] >= config_.max_connect_attempts) {
        unconnected_nearest_m_[connect_target_] = connect_nearest_m_;
        std::ostringstream why;
        why.precision(2);
        why << std::fixed << "the Search arm found no free path to it (the nearest green node was " << connect_nearest_m_
            << " m away)";
        journal_.blueUnconnected(connect_target_, why.str(), now_s);
      }
      connect_target_ = kNoNode;
      return;
    case Action::kFailActive:
      active_.erase(arm);
      return;
    case Action::kSendStop:
      active_.erase(arm);
      request.kind = CommandKind::kStop;
      send(request, now_s, out);
      return;
  }
}

void HarvestCoordinator::send(CommandRequest request, double now_s, std::vector<CommandRequest>& out) {
  request.id = journal_.commandIssued(request.arm, std::string(toString(request.kind)), request.target, now_s);
  if (request.kind != CommandKind::kStop) {
    active_[request.arm] = Active{request, now_s + config_.command_timeout_s[static_cast<std::size_t>(request.kind)]};
  }
  out.push_back(std::move(request));
}

void HarvestCoordinator::enterGrasp(GraspState state, double now_s) {
  if (state != G::kScanning) {
    scan_attempts_ = 0;  // retries count within one scan only
  }
  if (state != grasp_state_) {
    journal_.fsmState(ArmRole::kGrasp, std::string(toString(state)), now_s);
  }
  grasp_state_ = state;
}

void HarvestCoordinator::enterSearch(SearchState state, double now_s) {
  if (state != search_state_) {
    journal_.fsmState(ArmRole::kSearch, std::string(toString(state)), now_s);
  }
  search_state_ = state;
}

std::optional<planning::GraphPath> HarvestCoordinator::chooseTarget() const {
  const planning::AppleGraph& graph = journal_.graph();
  if (graph.graspArmNode() == kNoNode) {
    return std::nullopt;
  }
  const HarvestProgress& progress = journal_.progress();
  // Round what MOVE_ALONGs found blocked or unreachable, when there is any.
  planning::AppleGraph::LegFilter avoid;
  if (!blocked_legs_.empty() || !unreachable_nodes_.empty()) {
    avoid = [this](NodeId from, NodeId to) {
      return unreachable_nodes_.count(to) == 0 && blocked_legs_.count({std::min(from, to), std::max(from, to)}) == 0;
    };
  }
  std::optional<planning::GraphPath> best;
  bool best_failed = false;
  for (const planning::GraphNode& node : graph.nodes()) {
    const bool candidate =
        node.colour == NodeColour::kRed || (node.colour == NodeColour::kBlue && node.proposed_approach != kNoNode);
    if (!candidate || progress.abandoned.count(node.id) > 0 || progress.picked.count(node.id) > 0) {
      continue;
    }
    // An apple that failed waits until every other has been tried: tried again at once, from
    // where the failure left the arm, it met the same wood or the same bad seal (orchard_row,
    // session 24's eight runs of seeds 11, 12, 14 and 15: 1 of 13 immediate retries picked its
    // apple, each 3-16 s), while the picks round it change what stands in the way.
    const auto failures = pick_failures_.find(node.id);
    const bool failed = failures != pick_failures_.end() && failures->second > 0;
    if (best && failed && !best_failed) {
      continue;
    }
    // Nearest by path cost first: the seed paper's aim is the least average time per apple.
    planning::GraphPath path = graph.shortestPath(node.id, avoid);
    if (path.status == planning::PathStatus::kFound &&
        (!best || (best_failed && !failed) || path.length_m < best->length_m)) {
      best = std::move(path);
      best_failed = failed;
    }
  }
  return best;
}

std::optional<NodeId> HarvestCoordinator::chooseLoneBlue() const {
  const planning::AppleGraph& graph = journal_.graph();
  const HarvestProgress& progress = journal_.progress();
  const NodeId arm_node = graph.graspArmNode();
  std::optional<NodeId> best;
  double best_distance = std::numeric_limits<double>::infinity();
  std::optional<std::vector<NodeId>> greens;  // the Grasp arm's subgraph, found once when needed
  for (const NodeId blue : graph.loneNodes()) {
    if (progress.abandoned.count(blue) > 0) {
      continue;
    }
    if (progress.unconnected.count(blue) > 0) {
      const auto last = unconnected_nearest_m_.find(blue);
      if (!(config_.connect_retry_nearer_m > 0.0) || last == unconnected_nearest_m_.end()) continue;
      if (!greens) greens = graph.graspArmSubgraph().green;
      if (nearestGreenM(blue, *greens) > last->second - config_.connect_retry_nearer_m) continue;
    }
    // The one nearest the Grasp arm first: its path is the shortest to add and to travel.
    const double distance =
        arm_node == kNoNode ? 0.0 : (graph.node(blue).location - graph.node(arm_node).location).norm();
    if (distance < best_distance) {
      best_distance = distance;
      best = blue;
    }
  }
  return best;
}

double HarvestCoordinator::nearestGreenM(NodeId node, const std::vector<NodeId>& greens) const {
  const planning::AppleGraph& graph = journal_.graph();
  double nearest = std::numeric_limits<double>::infinity();
  for (const NodeId green : greens) {
    nearest = std::min(nearest, (graph.node(green).location - graph.node(node).location).norm());
  }
  return nearest;
}

void HarvestCoordinator::notifyGraphChanged(double now_s, std::vector<CommandRequest>& out) {
  dispatchGrasp(E::kGraphChanged, nullptr, now_s, out);
  dispatchSearch(E::kGraphChanged, nullptr, now_s, out);
}

}  // namespace coharvest::coordination
