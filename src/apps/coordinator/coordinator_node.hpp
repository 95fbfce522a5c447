#pragma once

// The coordinator process's logic between DDS and the pure HarvestCoordinator: message <->
// value translation and the bookkeeping the pure layer leaves to its wrapper (liveness,
// e-stop edges, graph/FSM publication, message reordering across topics). No DDS entity lives
// here: outputs go through CoordinatorOutputs, so tests drive it with plain messages.

#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "coharvest/coordination/harvest_fsm.hpp"
#include "coharvest/planning/apple_graph.hpp"
#include "coharvest/transport/message_traits.hpp"
#include "coharvest/transport/topics.hpp"

namespace coharvest::apps::coordinator {

namespace m = coharvest_msgs::msg;

/// Graph node ids on the wire are the graph's NodeId + 1: messages reserve 0 for "none"
/// (ArmCommand.target_node_id) and validation refuses 0 elsewhere, while the graph's first
/// node is 0.
[[nodiscard]] std::uint64_t toWireNodeId(planning::NodeId id);
/// nullopt for 0 or an id that cannot be a NodeId.
[[nodiscard]] std::optional<planning::NodeId> fromWireNodeId(std::uint64_t id);

[[nodiscard]] transport::Arm toTransportArm(coordination::ArmRole role);
/// nullopt for ARM_ROLE_UNSPECIFIED.
[[nodiscard]] std::optional<coordination::ArmRole> fromMessageRole(m::ArmRole role);
[[nodiscard]] m::ArmRole toMessageRole(coordination::ArmRole role);

[[nodiscard]] m::Time toStamp(double time_s);
[[nodiscard]] double fromStamp(const m::Time& stamp);

/// What one CommandRequest becomes on the wire: an ArmCommand on rt/<arm>/command, or (for
/// kConnectBlueNode) a PathRequest on rt/search/path_request with request_id = command id.
struct OutgoingCommand {
  coordination::ArmRole arm = coordination::ArmRole::kGrasp;
  std::optional<m::ArmCommand> arm_command;
  std::optional<m::PathRequest> path_request;
};
[[nodiscard]] OutgoingCommand toMessages(const coordination::CommandRequest& request, double now_s);

/// The end of a command as the pure layer wants it, from an ArmStatus whose result is
/// SUCCEEDED, FAILED or ABORTED for a non-zero active_command_id; nullopt otherwise (RUNNING,
/// NONE: nothing ended).
[[nodiscard]] std::optional<coordination::CommandReport> toReport(const m::ArmStatus& status);

/// The apples of one message as graph observations, stamped `time_s`.
[[nodiscard]] std::vector<planning::AppleObservation> toObservations(const m::AppleObservations& message,
                                                                     double time_s);

/// The whole graph; `revision` > 0.
[[nodiscard]] m::GraphSnapshot toSnapshot(const planning::AppleGraph& graph, std::uint64_t revision, double now_s);
/// What changed from `before` to `after` (both snapshots of the same growing graph).
[[nodiscard]] m::GraphDelta toDelta(const m::GraphSnapshot& before, const m::GraphSnapshot& after);

/// "grasp:APPROACHING", "search:SELECTING_BLUE".
[[nodiscard]] std::string fsmStateName(coordination::ArmRole arm, std::string_view state);

/// Where the logic's messages go (DDS in the process, a recorder in tests).
class CoordinatorOutputs {
 public:
  virtual ~CoordinatorOutputs() = default;
  virtual void sendArmCommand(coordination::ArmRole arm, const m::ArmCommand& command) = 0;
  virtual void sendPathRequest(const m::PathRequest& request) = 0;
  /// `delta` is null for the first snapshot.
  virtual void publishGraph(const m::GraphSnapshot& snapshot, const m::GraphDelta* delta) = 0;
  virtual void publishFsmState(const m::FsmState& state) = 0;
};

struct CoordinatorNodeConfig {
  /// An arm whose heartbeat is older than this (wall seconds) is offline.
  double heartbeat_timeout_s = 2.0;
  /// A SCAN or connect result waits this long (wall seconds) for the observations or path
  /// proposal the arm published just before it: they travel on other topics, and DDS orders
  /// samples only within one topic.
  double result_settle_s = 0.3;
  double connect_result_wait_s = 2.0;
  double restart_settle_s = 0.5;
  /// A returning arm is online once it also sent an ArmStatus (whether an apple is in the
  /// Grasp arm's cup decides what it does first), or after this long without one.
  double status_wait_s = 3.0;
  /// A command or path request that no ArmStatus of its arm has named within this many wall
  /// seconds is sent again, with the same id (the arm takes an id once). A reliable, volatile
  /// DDS reader that matches its writer only after a sample was written treats that sample as
  /// history: in one orchard_row run the Grasp arm never got its first SCAN and stood still
  /// for the command's 120 s timeout.
  double command_resend_s = 2.0;
};

/// Counts for the log and the summary.
struct CoordinatorCounters {
  std::uint64_t commands_sent = 0;
  std::uint64_t reports = 0;
  std::uint64_t observations = 0;
  std::uint64_t proposals_connected_or_tried = 0;
  std::uint64_t rejected_inputs = 0;  ///< inputs the pure layer refused (unknown ids...)
  std::uint64_t graph_revisions = 0;
  std::uint64_t fsm_transitions = 0;
};

/// Feeds validated messages into a HarvestCoordinator and sends what it asks for. `now_s` is
/// the coordinator's clock (sim time when the simulator runs), `wall_s` a monotonic wall clock
/// for liveness and settling. Every handler catches the pure layer's std::invalid_argument /
/// std::out_of_range / std::logic_error for bad ids, logs it and goes on.
class CoordinatorNode {
 public:
  CoordinatorNode(coordination::HarvestJournal& journal, coordination::CoordinatorConfig config,
                  CoordinatorNodeConfig node_config, CoordinatorOutputs& outputs);

  /// The arm's heartbeat arrived. Before start() it only marks the arm seen; after, an arm that
  /// was offline comes back online. A new `pid` (0: unknown) means the arm process restarted
  /// faster than the heartbeat timeout: its command died with it, so it goes offline at once
  /// and comes back with a heartbeat `restart_settle_s` later (its readers need to match).
  void onHeartbeat(coordination::ArmRole arm, double now_s, double wall_s, std::uint32_t pid = 0);
  [[nodiscard]] bool seen(coordination::ArmRole arm) const;
  /// An ArmStatus of `arm` arrived (before start(), or since it last went offline).
  [[nodiscard]] bool statusSeen(coordination::ArmRole arm) const;
  /// The arm's latest ArmStatus.holding_apple (false before any).
  [[nodiscard]] bool holding(coordination::ArmRole arm) const;
  [[nodiscard]] bool started() const { return started_; }

  void start(const Eigen::Vector3d& grasp_arm_location, double now_s, double wall_s);

  void onArmStatus(const m::ArmStatus& status, double now_s, double wall_s);
  void onObservations(const m::AppleObservations& message, double now_s);
  void onPathProposal(const m::PathProposal& proposal, double now_s);
  void onEmergencyStop(const m::EmergencyStop& message, double now_s);
  /// Deadlines, liveness, held results; call at >= 5 Hz.
  void tick(double now_s, double wall_s);

  [[nodiscard]] bool finished() const { return started_ && coordinator_.finished(); }
  [[nodiscard]] const coordination::HarvestCoordinator& coordinator() const { return coordinator_; }
  [[nodiscard]] const CoordinatorCounters& counters() const { return counters_; }
  [[nodiscard]] bool online(coordination::ArmRole arm) const;

 private:
  struct HeldResult {
    coordination::ArmRole arm;
    std::uint64_t command_id;
    coordination::CommandReport report;
    double release_wall_s;
  };

  void send(const std::vector<coordination::CommandRequest>& requests, double now_s);
  void deliver(const HeldResult& held, double now_s);
  void releaseHeld(double now_s, double wall_s, bool all_connect_for = false, std::uint64_t connect_id = 0);
  /// Publishes the graph and FSM state when they changed; `trigger` names the input.
  void publishChanges(const std::string& trigger, double now_s);
  template <class Fn>
  void guarded(const std::string& what, Fn&& fn);

  coordination::HarvestJournal& journal_;
  coordination::HarvestCoordinator coordinator_;
  CoordinatorNodeConfig config_;
  CoordinatorOutputs& outputs_;
  bool started_ = false;
  std::map<coordination::ArmRole, double> last_heartbeat_wall_;
  std::map<coordination::ArmRole, bool> online_;
  std::map<coordination::ArmRole, std::uint32_t> pid_;
  std::map<coordination::ArmRole, double> online_not_before_wall_;
  std::map<coordination::ArmRole, bool> status_seen_;
  std::map<coordination::ArmRole, bool> holding_;
  void markOffline(coordination::ArmRole arm, double wall_s);
  /// The last command or path request sent to each arm until one of its ArmStatus names it.
  struct Unacknowledged {
    OutgoingCommand out;
    std::uint64_t id = 0;
    double sent_wall_s = 0.0;
  };
  std::map<coordination::ArmRole, Unacknowledged> unacknowledged_;
  void resendUnacknowledged(double wall_s);
  double wall_s_ = 0.0;  ///< the latest wall time an input carried (send() has none of its own)
  bool estop_engaged_ = false;
  std::vector<HeldResult> held_;
  /// Path requests whose proposal already arrived: their result need not wait for it.
  std::set<std::uint64_t> proposals_seen_;
  std::optional<m::GraphSnapshot> last_snapshot_;
  std::uint64_t revision_ = 0;
  std::map<coordination::ArmRole, std::string> last_state_;
  CoordinatorCounters counters_;
};

}  // namespace coharvest::apps::coordinator
