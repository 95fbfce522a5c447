#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "coharvest/coordination/harvest_journal.hpp"

namespace coharvest::coordination {

/// States of the Grasp arm's cycle (seed paper): scan -> select target -> traverse green
/// edges -> (register, for a target the Search arm found) -> approach-and-grasp -> verify the
/// node is empty -> place -> next.
enum class GraspState : std::uint8_t {
  kIdle,
  kScanning,
  kSelectingTarget,
  kTraversing,
  kRegistering,
  kApproaching,
  kVerifying,
  kPlacing,
  kWaitingForWork,
  kRecovering,
  /// After a restart or re-sync the Grasp arm reported an apple in its cup: it goes to the bin
  /// before anything else, so that apple is never picked again.
  kPlacingHeld,
  /// A held apple's PLACE failed (blocked on the way to the bin): the arm goes back to the last
  /// green node first and places it again from there, CoordinatorConfig::max_held_returns times.
  kReturningHeld,
  kOffline,
  kEmergencyStopped,
  kFinished,
};

/// States of the Search arm: scan, then for each lone blue node Heuristic Positioning +
/// In-Image RRT-Connect (one kConnectBlueNode command) until none is left.
/// The run is over when the Grasp arm is kFinished and the Search arm has nothing left to
/// connect (HarvestCoordinator::finished()).
enum class SearchState : std::uint8_t {
  kIdle,
  kScanning,
  kSelectingBlue,
  kConnecting,
  kWaitingForWork,
  kOffline,
  kEmergencyStopped,
};

/// What happens to an arm's state machine. kEnter is the completion event of the choice
/// states (kSelectingTarget, kSelectingBlue): their rows fire as soon as they are entered.
enum class ArmEvent : std::uint8_t {
  kStart,
  kEnter,
  kCommandSucceeded,
  kCommandFailed,
  kCommandTimedOut,
  kGraphChanged,
  kArmOffline,
  kArmOnline,
  kEmergencyStop,
  kResume,
};

[[nodiscard]] std::string_view toString(GraspState state);
[[nodiscard]] std::string_view toString(SearchState state);
[[nodiscard]] std::string_view toString(ArmEvent event);

enum class CommandKind : std::uint8_t {
  kScan,              ///< run the arm's scan routine and report apples seen
  kMoveAlong,         ///< collision-checked joint motion through `waypoints`
  kApproachAndGrasp,  ///< servo on the live detection of `target`, grasp at the surface
  kVerifyEmpty,       ///< look at `target_location`: is an apple still there?
  kPlace,             ///< drop the carried apple into the bin, then return to the node it left
  kConnectBlueNode,   ///< Search arm: Heuristic Positioning + In-Image RRT-Connect to `target`
  kStop,              ///< stop now (emergency stop or timeout)
};
[[nodiscard]] std::string_view toString(CommandKind kind);

/// A green node the Search arm may connect a lone blue node to.
struct GoalNode {
  planning::NodeId id = planning::kNoNode;
  Eigen::Vector3d location = Eigen::Vector3d::Zero();
};

/// A command for an arm process; the coordinator's process wrapper turns it into a message.
struct CommandRequest {
  std::uint64_t id = 0;
  ArmRole arm = ArmRole::kGrasp;
  CommandKind kind = CommandKind::kStop;
  planning::NodeId target = planning::kNoNode;
  Eigen::Vector3d target_location = Eigen::Vector3d::Zero();
  double target_diameter_m = 0.0;
  std::vector<Eigen::Vector3d> waypoints;  ///< kMoveAlong: world frame, in order
  std::vector<GoalNode> goal_nodes;        ///< kConnectBlueNode: the Grasp arm's subgraph
};

/// What an arm reports when a command ends.
struct CommandReport {
  bool succeeded = false;
  /// kApproachAndGrasp / kVerifyEmpty: no apple was found at the target (a false detection or
  /// an apple already gone): the node is verified empty.
  bool target_absent = false;
  /// kMoveAlong: where the arm's TCP ended up (world), to place it in the graph.
  std::optional<Eigen::Vector3d> reached_location;
  std::string reason;  ///< why it failed
  /// The failure came from the arm's own state, not from the target: see isArmStateFailure().
  /// The process wrapper sets it from the reason; such a failure does not count against the
  /// apple (or blue node).
  bool arm_state_failure = false;
  /// The Grasp arm's cup holds an apple as the command ends (ArmStatus.holding_apple).
  bool holding_apple = false;
  /// kMoveAlong: the waypoint (1-based) whose move ran into something no map had; the wrapper
  /// sets it from the reason (blockedWaypointOf).
  std::optional<int> blocked_waypoint;
  /// kMoveAlong: the waypoint (1-based) that has no free pose any more (unreachableWaypointOf).
  std::optional<int> unreachable_waypoint;
};

/// The rule for CommandReport::arm_state_failure, applied to the arm's error_text: a failure
/// before the arm left its start says nothing about the target. That is: the arm's current
/// configuration is itself invalid ("start invalid", or it "stands in a contact" no escape
/// move could leave), the first leg of a move could not be
/// planned ("waypoint 1/..." with no plan: the first waypoint is a green node already reached,
/// so only the arm's present pose can be at fault), the arm process threw ("internal error"),
/// or the driver failed (the arm "did not reach the goal", "did not come to rest", "no camera
/// frame captured"), except where a move of the approach itself ("pre-grasp ", "contact ",
/// "pull back " at the start) did not reach its goal: there the target's surroundings held the
/// arm back, and a retry meets them again. Matching is on these phrases anywhere in the text, case-sensitive, since
/// the arm composes them from fixed strings (src/control/arm_skills.cpp, MoveStatus names).
[[nodiscard]] bool isArmStateFailure(std::string_view reason);

/// K of an arm's "waypoint K/N (x, y, z): blocked: ..." (a move of MOVE_ALONG_WAYPOINTS that
/// stopped short against something its plan did not know of), else nullopt.
[[nodiscard]] std::optional<int> blockedWaypointOf(std::string_view reason);

/// K of an arm's "waypoint K/N (x, y, z): goal invalid ..." where the other arm is not what the
/// goal met: every IK solution of the waypoint's pose, and the joints the arm once stood there
/// with, are in collision now (wood mapped since over a green node), so no target is reached
/// through it; else nullopt. Such a failure is neither the target's nor the arm's own state.
[[nodiscard]] std::optional<int> unreachableWaypointOf(std::string_view reason);

/// An approach refused because no pre-grasp pose had a free IK solution on any approach axis
/// ("pre-grasp (x, y, z): goal invalid ..." or "...: no IK solution ..."), or the contact pose
/// on the axis it took had none ("contact (x, y, z): ..."), and not for the other arm or a
/// neighbouring apple's core standing there (both go away): the same apple with the same tree
/// refuses the same way, so a retry only costs the traverse to it (orchard_row seeds 11 and 13:
/// four contact refusals retried, each refused again at the same pose within 1 mm).
[[nodiscard]] bool approachHasNoPose(std::string_view reason);

struct CoordinatorConfig {
  int max_scan_attempts = 2;     ///< per scan, before going on with what is known
  int max_pick_attempts = 2;     ///< per apple, before it is abandoned
  int max_connect_attempts = 2;  ///< per blue node, before the Search arm gives up on it for now
  /// A blue node the Search arm gave up on is asked for again, once, whenever the Grasp arm's
  /// subgraph has a green node this much nearer to it (m) than when it was last asked for; 0: never.
  /// The first requests go out against the scan grid's green nodes, mostly too far from the
  /// apple for one image (Heuristic Positioning fits two nodes about 0.7 m apart at its 0.75 m
  /// stand-off): orchard_row seed 12 gave up on six blue nodes 8 s into the run.
  double connect_retry_nearer_m = 0.1;
  /// Rescans (scans with the work run out) per arm, each only while the previous one found a
  /// new apple; 0 turns them off.
  int max_rescan_rounds = 2;
  /// Failures from the arm's own state (CommandReport::arm_state_failure) per target that end
  /// in a recovery and a retry instead of counting against the target; past this they count.
  int max_arm_state_retries = 2;
  /// A failed recovery (the move back to the last green node) is answered this many times in a
  /// row with a scan, whose viewpoints are joint configurations and need no IK, before the arm is
  /// stopped for a person; a pick resets the count. 0: stop at once.
  int max_recovery_scans = 2;
  /// A held apple whose PLACE failed again (kPlacingHeld) is carried back to the last green node
  /// and placed from there this many times before the arm is stopped for a person (orchard_row
  /// seed 14: two PLACEs blocked by one scaffold branch had stopped the Grasp arm at 118 of
  /// 300 s); a successful place resets the count. 0: stop at once.
  int max_held_returns = 1;
  /// Seconds of sim/arm time a command may take before it counts as failed (and the arm is
  /// told to stop). Indexed by CommandKind.
  std::array<double, 7> command_timeout_s{120.0, 60.0, 40.0, 20.0, 40.0, 120.0, 5.0};

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
};

/// The coordinator's decision logic for both arms: two explicit transition tables (see
/// ARCHITECTURE.md, "Coordinator state tables") driven by command results, observations,
/// path proposals, liveness and e-stop, over the graph kept in a HarvestJournal. Pure: every
/// input carries the time, every output is a list of commands to send; nothing here talks to
/// a network. Every command and state change is journalled before it is returned.
class HarvestCoordinator {
 public:
  HarvestCoordinator(HarvestJournal& journal, CoordinatorConfig config = {});

  /// Starts both arms; `grasp_arm_location` (world, the Grasp arm's TCP now) becomes the first
  /// green node. After a restart from a non-empty journal it resumes instead: the Grasp arm
  /// first returns to its last green node, since the journal cannot know where it stopped.
  /// `grasp_arm_holding` (ArmStatus.holding_apple): an apple is in its cup, so it is placed
  /// first and recorded as the journal's last approach target (HarvestProgress::grasp_target).
  [[nodiscard]] std::vector<CommandRequest> start(const Eigen::Vector3d& grasp_arm_location, double now_s,
                                                  bool grasp_arm_holding = false);
  /// The Grasp arm reached a viewpoint or waypoint (a free move, checked by its planner): a
  /// green node. Arms report this as they go, before the observations made there. A new green
  /// node can bring a blue node the Search arm gave up on back within reach (see
  /// CoordinatorConfig::connect_retry_nearer_m): the path request then goes out.
  [[nodiscard]] std::vector<CommandRequest> onGraspArmMoved(const Eigen::Vector3d& location_world, double now_s);
  /// An arm ended command `command_id`. Reports for commands that are no longer active
  /// (stale, or after a timeout) are ignored.
  [[nodiscard]] std::vector<CommandRequest> onCommandResult(ArmRole arm, std::uint64_t command_id,
                                                            const CommandReport& report, double now_s);
  /// An apple detection in the world frame, from either arm.
  [[nodiscard]] std::vector<CommandRequest> onObservation(const planning::AppleObservation& observation, double now_s);
  /// The Search arm proposes a free path from green node `from` to blue node `target`. A
  /// proposal the graph rejects (reason in the journal's graph rules) changes nothing. Throws
  /// std::invalid_argument for unknown node ids or non-finite waypoints: the process wrapper
  /// validates messages before they get here.
  [[nodiscard]] std::vector<CommandRequest> onPathProposal(planning::NodeId from, planning::NodeId target,
                                                           const std::vector<Eigen::Vector3d>& waypoints_world,
                                                           double now_s);
  [[nodiscard]] std::vector<CommandRequest> onArmOffline(ArmRole arm, double now_s);
  /// `grasp_arm_holding`: as for start(); only read for the Grasp arm.
  [[nodiscard]] std::vector<CommandRequest> onArmOnline(ArmRole arm, double now_s, bool grasp_arm_holding = false);
  [[nodiscard]] std::vector<CommandRequest> onEmergencyStop(double now_s);
  [[nodiscard]] std::vector<CommandRequest> onResume(double now_s, bool grasp_arm_holding = false);
  /// Checks command deadlines; call it regularly.
  [[nodiscard]] std::vector<CommandRequest> tick(double now_s);

  [[nodiscard]] GraspState graspState() const { return grasp_state_; }
  [[nodiscard]] SearchState searchState() const { return search_state_; }
  /// Both arms have nothing left to do.
  [[nodiscard]] bool finished() const;
  [[nodiscard]] planning::NodeId currentTarget() const { return target_; }
  /// The active command of an arm, if any.
  [[nodiscard]] std::optional<CommandRequest> activeCommand(ArmRole arm) const;

  // Guards and actions of the tables (public so that the tables can name them).
  enum class Guard : std::uint8_t {
    kAlways,
    kRetryLeft,
    kHasTarget,
    kTargetIsBlue,
    kWorkPending,
    kTargetAbsent,
    kHasLoneBlue,
    kBlueStillLone,
    kGraspArmHolding,
    kReportHolding,
    kReportEmpty,
    kNoApplesKnown,
    kRescanLeft,
    kArmStateFailure,
    kRecoveryScanLeft,
    kHeldReturnLeft,
    kOtherwise
  };
  enum class Action : std::uint8_t {
    kNone,
    kSendScan,
    kSendRescan,
    kSendRecoveryScan,
    kRecoverAndRetry,
    kCountArmStateFailure,
    kSendMoveAlongPath,
    kSendRegisterScan,
    kSendApproach,
    kSendVerify,
    kSendPlace,
    kSendPlaceHeld,
    kRecordHeldAndMoveToLastNode,
    kSendReturnHeld,
    kMarkEmptyAndPlace,
    kMarkEmpty,
    kRecordPicked,
    kCountPickFailure,
    kSendMoveToLastNode,
    kSendConnect,
    kCountConnectFailure,
    kFailActive,
    kSendStop
  };

 private:
  struct Active {
    CommandRequest request;
    double deadline_s = 0.0;
  };

  void dispatchGrasp(ArmEvent event, const CommandReport* report, double now_s, std::vector<CommandRequest>& out);
  void dispatchSearch(ArmEvent event, const CommandReport* report, double now_s, std::vector<CommandRequest>& out);
  [[nodiscard]] bool guard(ArmRole arm, Guard guard, const CommandReport* report) const;
  void act(ArmRole arm, Action action, const CommandReport* report, double now_s, std::vector<CommandRequest>& out);
  void send(CommandRequest request, double now_s, std::vector<CommandRequest>& out);
  void enterGrasp(GraspState state, double now_s);
  void enterSearch(SearchState state, double now_s);
  /// Cheapest pickable target by Dijkstra path length from the Grasp arm's node.
  [[nodiscard]] std::optional<planning::GraphPath> chooseTarget() const;
  [[nodiscard]] std::optional<planning::NodeId> chooseLoneBlue() const;
  /// Distance (m) from `node` to the nearest of `greens` (the Grasp arm's subgraph; infinity: none).
  [[nodiscard]] double nearestGreenM(planning::NodeId node, const std::vector<planning::NodeId>& greens) const;
  void notifyGraphChanged(double now_s, std::vector<CommandRequest>& out);
  /// A waiting Search arm is sent the path request that new green nodes made possible.
  void wakeSearchArm(double now_s, std::vector<CommandRequest>& out);

  HarvestJournal& journal_;
  CoordinatorConfig config_;
  GraspState grasp_state_ = GraspState::kIdle;
  SearchState search_state_ = SearchState::kIdle;
  std::map<ArmRole, Active> active_;
  planning::NodeId target_ = planning::kNoNode;
  std::vector<planning::NodeId> target_path_;
  planning::NodeId connect_target_ = planning::kNoNode;
  int scan_attempts_ = 0;
  /// What the process wrapper last said about the Grasp arm's cup (start/online/resume).
  bool grasp_arm_holding_ = false;
  std::map<planning::NodeId, int> pick_failures_;
  std::map<planning::NodeId, int> connect_failures_;
  /// Per blue node given up on (HarvestProgress::unconnected): its nearest green node's distance
  /// when it was last asked for (m). Not journalled: after a restart such nodes are not asked again.
  std::map<planning::NodeId, double> unconnected_nearest_m_;
  double connect_nearest_m_ = 0.0;  ///< the same for connect_target_, when its request went out
  /// Graph legs (node pairs, lower id first) a MOVE_ALONG was blocked on: the arm met wood no
  /// camera had mapped there, and would meet it again (orchard_row seed 14: two short legs blocked
  /// 15 times in 90 s, 38 collisions in the run, no pick). Targets whose path takes one are not chosen.
  std::set<std::pair<planning::NodeId, planning::NodeId>> blocked_legs_;
  /// Per first leg of a MOVE_ALONG (node pair, lower id first): how often it could not be planned
  /// ("waypoint 1/N: ... no path found") and the arm was sent back to its node to try again. At 2
  /// the leg joins blocked_legs_: the retries are per apple, and a leg on every apple's path was
  /// tried 16 times in 110 s (orchard_row seed 14 at db7733a, wood felt by the upper arm across it).
  std::map<std::pair<planning::NodeId, planning::NodeId>, int> first_leg_refusals_;
  /// Green nodes a MOVE_ALONG found no free pose at any more (unreachableWaypointOf): paths go
  /// round them (orchard_row seed 12: one such node on every path, 12 apples abandoned in 1 s,
  /// each after two failed traversals). Not journalled.
  std::set<planning::NodeId> unreachable_nodes_;
  /// Apple nodes added to the graph so far (new red or blue nodes), to tell whether a rescan
  /// found anything.
  int apples_found_ = 0;
  /// Per arm: rescans sent, and apples_found_ when the last one (or the first scan) was sent.
  std::map<ArmRole, int> rescans_;
  std::map<ArmRole, int> apples_at_scan_;
  /// Picks recorded when the Search arm's last scan was sent: picks uncover apples behind.
  std::size_t picked_at_search_scan_ = 0;
  std::map<planning::NodeId, int> arm_state_failures_;
  int recovery_scans_ = 0;  ///< in a row, since the last pick
  int held_returns_ = 0;    ///< kReturningHeld trips since a held apple was last placed
};

}  // namespace coharvest::coordination
