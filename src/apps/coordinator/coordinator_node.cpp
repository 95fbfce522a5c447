#include "coordinator_node.hpp"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <set>
#include <stdexcept>
#include <tuple>

namespace coharvest::apps::coordinator {

using coordination::ArmRole;
using coordination::CommandKind;
using coordination::CommandReport;
using coordination::CommandRequest;

namespace {

m::Point toPoint(const Eigen::Vector3d& v) {
  m::Point p;
  p.x(v.x());
  p.y(v.y());
  p.z(v.z());
  return p;
}

Eigen::Vector3d fromPoint(const m::Point& p) { return {p.x(), p.y(), p.z()}; }

std::string upper(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return out;
}

m::ArmCommandType commandType(CommandKind kind) {
  switch (kind) {
    case CommandKind::kScan:
      return m::ARM_COMMAND_TYPE_SCAN;
    case CommandKind::kMoveAlong:
      return m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS;
    case CommandKind::kApproachAndGrasp:
      return m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP;
    case CommandKind::kVerifyEmpty:
      return m::ARM_COMMAND_TYPE_VERIFY_EMPTY;
    case CommandKind::kPlace:
      return m::ARM_COMMAND_TYPE_PLACE;
    case CommandKind::kStop:
      return m::ARM_COMMAND_TYPE_STOP;
    case CommandKind::kConnectBlueNode:
      break;
  }
  throw std::logic_error("CommandKind " + std::string(coordination::toString(kind)) + " is not an ArmCommand");
}

void log(const std::string& line) { std::cout << "coharvest_coordinator: " << line << std::endl; }

// Wire ids of the graph's nodes and edges, for comparing snapshots.
using EdgeKey = std::tuple<std::uint64_t, std::uint64_t, int>;
EdgeKey edgeKey(const m::GraphEdge& e) { return {e.from_id(), e.to_id(), static_cast<int>(e.type())}; }

bool sameNode(const m::GraphNode& a, const m::GraphNode& b) {
  return a.type() == b.type() && a.position().x() == b.position().x() && a.position().y() == b.position().y() &&
         a.position().z() == b.position().z() && a.estimated_diameter() == b.estimated_diameter();
}

}  // namespace

std::uint64_t toWireNodeId(planning::NodeId id) {
  return id == planning::kNoNode ? 0U : static_cast<std::uint64_t>(id) + 1U;
}

std::optional<planning::NodeId> fromWireNodeId(std::uint64_t id) {
  if (id == 0U || id > static_cast<std::uint64_t>(std::numeric_limits<planning::NodeId>::max() - 1U) + 1U) {
    return std::nullopt;
  }
  return static_cast<planning::NodeId>(id - 1U);
}

transport::Arm toTransportArm(ArmRole role) {
  return role == ArmRole::kGrasp ? transport::Arm::kGrasp : transport::Arm::kSearch;
}

std::optional<ArmRole> fromMessageRole(m::ArmRole role) {
  switch (role) {
    case m::ARM_ROLE_GRASP:
      return ArmRole::kGrasp;
    case m::ARM_ROLE_SEARCH:
      return ArmRole::kSearch;
    default:
      return std::nullopt;
  }
}

m::ArmRole toMessageRole(ArmRole role) { return role == ArmRole::kGrasp ? m::ARM_ROLE_GRASP : m::ARM_ROLE_SEARCH; }

m::Time toStamp(double time_s) {
  const double clamped = std::isfinite(time_s) ? std::max(0.0, time_s) : 0.0;
  return transport::toMessageTime(std::chrono::nanoseconds(static_cast<std::int64_t>(std::llround(clamped * 1e9))));
}

double fromStamp(const m::Time& stamp) {
  return static_cast<double>(stamp.sec()) + static_cast<double>(stamp.nanosec()) * 1e-9;
}

OutgoingCommand toMessages(const CommandRequest& request, double now_s) {
  OutgoingCommand out;
  out.arm = request.arm;
  if (request.kind == CommandKind::kConnectBlueNode) {
    m::PathRequest path;
    path.stamp(toStamp(now_s));
    path.request_id(request.id);
    path.apple_node_id(toWireNodeId(request.target));
    path.apple_position(toPoint(request.target_location));
    for (const coordination::GoalNode& goal : request.goal_nodes) {
      path.subgraph_node_ids().push_back(toWireNodeId(goal.id));
      path.subgraph_positions().push_back(toPoint(goal.location));
    }
    out.path_request = std::move(path);
    return out;
  }
  m::ArmCommand command;
  command.stamp(toStamp(now_s));
  command.command_id(request.id);
  command.arm(toMessageRole(request.arm));
  command.type(commandType(request.kind));
  for (const Eigen::Vector3d& waypoint : request.waypoints) command.waypoints().push_back(toPoint(waypoint));
  command.target(toPoint(request.target_location));
  command.target_diameter(request.target_diameter_m);
  command.target_node_id(toWireNodeId(request.target));
  out.arm_command = std::move(command);
  return out;
}

std::optional<CommandReport> toReport(const m::ArmStatus& status) {
  if (status.active_command_id() == 0U) return std::nullopt;
  CommandReport report;
  switch (status.result()) {
    case m::COMMAND_RESULT_SUCCEEDED:
      report.succeeded = true;
      break;
    case m::COMMAND_RESULT_FAILED:
      report.reason = status.error_text();
      break;
    case m::COMMAND_RESULT_ABORTED:
      report.reason = status.error_text().empty() ? std::string("aborted") : "aborted: " + status.error_text();
      break;
    default:
      return std::nullopt;
  }
  report.target_absent = status.target_absent();
  report.holding_apple = status.holding_apple();
  report.arm_state_failure = !report.succeeded && coordination::isArmStateFailure(report.reason);
  if (!report.succeeded) report.blocked_waypoint = coordination::blockedWaypointOf(report.reason);
  if (!report.succeeded) report.unreachable_waypoint = coordination::unreachableWaypointOf(report.reason);
  if (status.has_reached_location()) report.reached_location = fromPoint(status.reached_location());
  return report;
}

std::vector<planning::AppleObservation> toObservations(const m::AppleObservations& message, double time_s) {
  std::vector<planning::AppleObservation> out;
  const planning::ObservingArm arm = message.observing_arm() == m::ARM_ROLE_GRASP ? planning::ObservingArm::kGraspArm
                                                                                 : planning::ObservingArm::kSearchArm;
  for (const m::AppleObservation& apple : message.apples()) {
    planning::AppleObservation o;
    o.arm = arm;
    o.location_world = fromPoint(apple.position());
    o.diameter_m = apple.diameter();
    o.time_s = time_s;
    o.by_pinhole = apple.method() == m::LOCALIZATION_METHOD_PINHOLE;
    o.camera_world = fromPoint(message.camera_pose().position());
    out.push_back(o);
  }
  return out;
}

m::GraphSnapshot toSnapshot(const planning::AppleGraph& graph, std::uint64_t revision, double now_s) {
  m::GraphSnapshot snapshot;
  snapshot.stamp(toStamp(now_s));
  snapshot.revision(revision);
  for (const planning::GraphNode& node : graph.nodes()) {
    m::GraphNode out;
    out.id(toWireNodeId(node.id));
    switch (node.colour) {
      case planning::NodeColour::kRed:
        out.type(m::GRAPH_NODE_TYPE_RED_APPLE);
        break;
      case planning::NodeColour::kBlue:
        out.type(m::GRAPH_NODE_TYPE_BLUE_APPLE);
        break;
      case planning::NodeColour::kGreen:
        out.type(m::GRAPH_NODE_TYPE_GREEN_WAYPOINT);
        break;
    }
    out.position(toPoint(node.location));
    // A verified-empty apple keeps its diameter in the graph, but on the wire a waypoint
    // carries none (validation allows 0 only for green nodes, and apples must be > 0).
    out.estimated_diameter(node.colour == planning::NodeColour::kGreen ? 0.0 : node.estimated_diameter_m);
    snapshot.nodes().push_back(out);
  }
  for (const planning::GraphEdge& edge : graph.edges()) {
    m::GraphEdge out;
    out.from_id(toWireNodeId(edge.from));
    out.to_id(toWireNodeId(edge.to));
    out.type(edge.type == planning::EdgeType::kConnectivity ? m::GRAPH_EDGE_TYPE_CONNECTIVITY
                                                            : m::GRAPH_EDGE_TYPE_VISIBILITY);
    // Validation wants lengths; visibility edges weigh their length here too, as in the graph.
    out.weight(edge.weight_m);
    snapshot.edges().push_back(out);
  }
  return snapshot;
}

m::GraphDelta toDelta(const m::GraphSnapshot& before, const m::GraphSnapshot& after) {
  m::GraphDelta delta;
  delta.stamp(after.stamp());
  delta.revision(after.revision());
  std::map<std::uint64_t, const m::GraphNode*> old_nodes;
  for (const m::GraphNode& node : before.nodes()) old_nodes[node.id()] = &node;
  std::set<std::uint64_t> new_ids;
  for (const m::GraphNode& node : after.nodes()) {
    new_ids.insert(node.id());
    const auto it = old_nodes.find(node.id());
    if (it == old_nodes.end() || !sameNode(*it->second, node)) delta.upserted_nodes().push_back(node);
  }
  for (const m::GraphNode& node : before.nodes()) {
    if (new_ids.count(node.id()) == 0U) delta.removed_node_ids().push_back(node.id());
  }
  std::map<EdgeKey, const m::GraphEdge*> old_edges;
  std::map<EdgeKey, const m::GraphEdge*> new_edges;
  for (const m::GraphEdge& edge : before.edges()) old_edges[edgeKey(edge)] = &edge;
  for (const m::GraphEdge& edge : after.edges()) new_edges[edgeKey(edge)] = &edge;
  for (const auto& [key, edge] : new_edges) {
    if (old_edges.count(key) == 0U) delta.added_edges().push_back(*edge);
  }
  for (const auto& [key, edge] : old_edges) {
    if (new_edges.count(key) == 0U) delta.removed_edges().push_back(*edge);
  }
  return delta;
}

std::string fsmStateName(ArmRole arm, std::string_view state) {
  return std::string(coordination::toString(arm)) + ":" + upper(state);
}

CoordinatorNode::CoordinatorNode(coordination::HarvestJournal& journal, coordination::CoordinatorConfig config,
                                 CoordinatorNodeConfig node_config, CoordinatorOutputs& outputs)
    : journal_(journal), coordinator_(journal, config), config_(node_config), outputs_(outputs) {}

template <class Fn>
void CoordinatorNode::guarded(const std::string& what, Fn&& fn) {
  try {
    fn();
  } catch (const std::invalid_argument& error) {
    ++counters_.rejected_inputs;
    log(what + " refused: " + error.what());
  } catch (const std::out_of_range& error) {
    ++counters_.rejected_inputs;
    log(what + " refused: " + error.what());
  } catch (const std::logic_error& error) {
    ++counters_.rejected_inputs;
    log(what + " refused: " + error.what());
  }
}

bool CoordinatorNode::seen(ArmRole arm) const { return last_heartbeat_wall_.count(arm) != 0U; }

bool CoordinatorNode::statusSeen(ArmRole arm) const {
  const auto it = status_seen_.find(arm);
  return it != status_seen_.end() && it->second;
}

bool CoordinatorNode::holding(ArmRole arm) const {
  const auto it = holding_.find(arm);
  return it != holding_.end() && it->second;
}

void CoordinatorNode::markOffline(ArmRole arm, double wall_s) {
  online_[arm] = false;
  unacknowledged_.erase(arm);  // the FSM answers for what the arm was doing
  // Its cup must be reported afresh: the last status may predate a crash mid-grasp.
  status_seen_[arm] = false;
  online_not_before_wall_[arm] = std::max(online_not_before_wall_[arm], wall_s);
}

bool CoordinatorNode::online(ArmRole arm) const {
  const auto it = online_.find(arm);
  return it != online_.end() && it->second;
}

void CoordinatorNode::onHeartbeat(ArmRole arm, double now_s, double wall_s, std::uint32_t pid) {
  wall_s_ = std::max(wall_s_, wall_s);
  if (pid != 0U) {
    std::uint32_t& known = pid_[arm];
    if (started_ && known != 0U && known != pid && online(arm)) {
      markOffline(arm, wall_s);
      log(std::string(coordination::toString(arm)) + " arm restarted (pid " + std::to_string(known) + " -> " +
          std::to_string(pid) + "): its command is lost");
      std::erase_if(held_, [arm](const HeldResult& h) { return h.arm == arm; });
      guarded("arm restarted", [&] { send(coordinator_.onArmOffline(arm, now_s), now_s); });
      publishChanges("arm_restarted", now_s);
      online_not_before_wall_[arm] = wall_s + config_.restart_settle_s;
    }
    known = pid;
  }
  last_heartbeat_wall_[arm] = wall_s;
  if (!started_) {
    online_[arm] = true;
    return;
  }
  const bool cup_known = statusSeen(arm) || wall_s >= online_not_before_wall_[arm] + config_.status_wait_s;
  if (!online(arm) && wall_s >= online_not_before_wall_[arm] && cup_known) {
    online_[arm] = true;
    const bool held = statusSeen(arm) && holding(arm);
    log(std::string(coordination::toString(arm)) + " arm is back online" +
        (statusSeen(arm) ? (held ? " holding an apple" : "") : " (no ArmStatus yet: assuming an empty cup)"));
    guarded("arm online", [&] { send(coordinator_.onArmOnline(arm, now_s, held), now_s); });
    publishChanges("arm_online", now_s);
  }
}

void CoordinatorNode::start(const Eigen::Vector3d& grasp_arm_location, double now_s, double wall_s) {
  started_ = true;
  wall_s_ = std::max(wall_s_, wall_s);
  for (const ArmRole arm : {ArmRole::kGrasp, ArmRole::kSearch}) {
    if (!seen(arm)) last_heartbeat_wall_[arm] = wall_s;
    online_[arm] = true;
  }
  if (holding(ArmRole::kGrasp)) log("the grasp arm holds an apple: it is placed first");
  send(coordinator_.start(grasp_arm_location, now_s, holding(ArmRole::kGrasp)), now_s);
  publishChanges("start", now_s);
}

void CoordinatorNode::send(const std::vector<CommandRequest>& requests, double now_s) {
  for (const CommandRequest& request : requests) {
    const OutgoingCommand out = toMessages(request, now_s);
    ++counters_.commands_sent;
    log("-> " + std::string(coordination::toString(request.arm)) + " #" + std::to_string(request.id) + " " +
        std::string(coordination::toString(request.kind)) +
        (request.target != planning::kNoNode ? " node " + std::to_string(request.target) : std::string()));
    if (out.path_request) {
      outputs_.sendPathRequest(*out.path_request);
    } else if (out.arm_command) {
      outputs_.sendArmCommand(request.arm, *out.arm_command);
    }
    unacknowledged_[request.arm] = Unacknowledged{out, request.id, wall_s_};
  }
}

void CoordinatorNode::resendUnacknowledged(double wall_s) {
  for (auto it = unacknowledged_.begin(); it != unacknowledged_.end();) {
    const auto& [arm, sent] = *it;
    const std::optional<CommandRequest> active = coordinator_.activeCommand(arm);
    if (!active || active->id != sent.id) {
      it = unacknowledged_.erase(it);  // ended or superseded: nothing to repeat
      continue;
    }
    if (online(arm) && wall_s - sent.sent_wall_s >= config_.command_resend_s) {
      log("no ArmStatus of the " + std::string(coordination::toString(arm)) + " arm has named #" + std::to_string(sent.id) +
          " for " + std::to_string(wall_s - sent.sent_wall_s) + " s: sent again");
      if (sent.out.path_request) outputs_.sendPathRequest(*sent.out.path_request);
      if (sent.out.arm_command) outputs_.sendArmCommand(arm, *sent.out.arm_command);
      it->second.sent_wall_s = wall_s;
    }
    ++it;
  }
}

void CoordinatorNode::deliver(const HeldResult& held, double now_s) {
  ++counters_.reports;
  log("<- " + std::string(coordination::toString(held.arm)) + " #" + std::to_string(held.command_id) +
      (held.report.succeeded ? " succeeded" : " failed: " + held.report.reason) +
      (held.report.target_absent ? " (target absent)" : ""));
  guarded("command result", [&] {
    send(coordinator_.onCommandResult(held.arm, held.command_id, held.report, now_s), now_s);
  });
  publishChanges(held.report.succeeded ? "command_succeeded" : "command_failed", now_s);
}

void CoordinatorNode::releaseHeld(double now_s, double wall_s, bool all_connect_for, std::uint64_t connect_id) {
  std::vector<HeldResult> ready;
  for (auto it = held_.begin(); it != held_.end();) {
    if (wall_s >= it->release_wall_s || (all_connect_for && it->command_id == connect_id)) {
      ready.push_back(*it);
      it = held_.erase(it);
    } else {
      ++it;
    }
  }
  for (const HeldResult& held : ready) deliver(held, now_s);
}

void CoordinatorNode::onArmStatus(const m::ArmStatus& status, double now_s, double wall_s) {
  const std::optional<ArmRole> arm = fromMessageRole(status.arm());
  if (!arm) return;
  status_seen_[*arm] = true;
  holding_[*arm] = status.holding_apple();
  wall_s_ = std::max(wall_s_, wall_s);
  if (const auto it = unacknowledged_.find(*arm); it != unacknowledged_.end() && it->second.id == status.active_command_id()) {
    unacknowledged_.erase(it);
  }
  if (!started_) return;
  const std::optional<CommandReport> report = toReport(status);
  if (!report) return;
  const std::optional<CommandRequest> active = coordinator_.activeCommand(*arm);
  // Arms repeat their last result at >= 2 Hz: only the end of the active command matters.
  if (!active || active->id != status.active_command_id()) return;
  for (const HeldResult& held : held_) {
    if (held.arm == *arm && held.command_id == status.active_command_id()) return;
  }
  HeldResult held{*arm, status.active_command_id(), *report, wall_s};
  if (active->kind == CommandKind::kScan) {
    held.release_wall_s = wall_s + config_.result_settle_s;
  } else if (active->kind == CommandKind::kConnectBlueNode && proposals_seen_.count(held.command_id) == 0U) {
    held.release_wall_s = wall_s + config_.connect_result_wait_s;
  } else {
    deliver(held, now_s);
    return;
  }
  held_.push_back(held);
}

void CoordinatorNode::onObservations(const m::AppleObservations& message, double now_s) {
  if (!started_) return;
  const bool grasp = message.observing_arm() == m::ARM_ROLE_GRASP;
  if (grasp && !message.at_viewpoint()) {
    // Without the place it was seen from, a Grasp arm sighting cannot get its visibility edge.
    return;
  }
  if (grasp) {
    // The viewpoint is a green node; the apples seen there hang from it, so it comes first.
    guarded("grasp arm viewpoint", [&] { send(coordinator_.onGraspArmMoved(fromPoint(message.viewpoint_position()), now_s), now_s); });
  }
  for (const planning::AppleObservation& observation : toObservations(message, now_s)) {
    ++counters_.observations;
    guarded("observation", [&] { send(coordinator_.onObservation(observation, now_s), now_s); });
  }
  publishChanges("observation", now_s);
}

void CoordinatorNode::onPathProposal(const m::PathProposal& proposal, double now_s) {
  if (!started_) return;
  proposals_seen_.insert(proposal.request_id());
  if (proposal.found()) {
    ++counters_.proposals_connected_or_tried;
    const std::optional<planning::NodeId> from = fromWireNodeId(proposal.start_node_id());
    const std::optional<planning::NodeId> target = fromWireNodeId(proposal.apple_node_id());
    if (!from || !target) {
      ++counters_.rejected_inputs;
      log("path proposal " + std::to_string(proposal.request_id()) + " names node ids that cannot exist");
    } else {
      std::vector<Eigen::Vector3d> waypoints;
      for (const m::Point& p : proposal.waypoints()) waypoints.push_back(fromPoint(p));
      log("<- path proposal #" + std::to_string(proposal.request_id()) + ": node " + std::to_string(*from) +
          " -> node " + std::to_string(*target) + ", " + std::to_string(waypoints.size()) + " waypoint(s)");
      guarded("path proposal", [&] { send(coordinator_.onPathProposal(*from, *target, waypoints, now_s), now_s); });
      publishChanges("path_proposal", now_s);
    }
  } else {
    log("<- path proposal #" + std::to_string(proposal.request_id()) + ": no path found");
  }
  // The arm's result for this request may be waiting for exactly this proposal.
  std::vector<HeldResult> ready;
  for (auto it = held_.begin(); it != held_.end();) {
    if (it->command_id == proposal.request_id()) {
      ready.push_back(*it);
      it = held_.erase(it);
    } else {
      ++it;
    }
  }
  for (const HeldResult& held : ready) deliver(held, now_s);
}

void CoordinatorNode::onEmergencyStop(const m::EmergencyStop& message, double now_s) {
  if (message.engaged() == estop_engaged_) return;
  estop_engaged_ = message.engaged();
  log(std::string("emergency stop ") + (estop_engaged_ ? "engaged" : "released") + " by " + message.source() +
      (message.reason().empty() ? std::string() : ": " + message.reason()));
  if (!started_) return;
  held_.clear();
  guarded("emergency stop", [&] {
    send(estop_engaged_ ? coordinator_.onEmergencyStop(now_s) : coordinator_.onResume(now_s, holding(ArmRole::kGrasp)),
         now_s);
  });
  publishChanges(estop_engaged_ ? "emergency_stop" : "resume", now_s);
}

void CoordinatorNode::tick(double now_s, double wall_s) {
  if (!started_) return;
  wall_s_ = std::max(wall_s_, wall_s);
  for (const ArmRole arm : {ArmRole::kGrasp, ArmRole::kSearch}) {
    if (online(arm) && wall_s - last_heartbeat_wall_[arm] > config_.heartbeat_timeout_s) {
      markOffline(arm, wall_s);
      log(std::string(coordination::toString(arm)) + " arm is offline (no heartbeat for " +
          std::to_string(wall_s - last_heartbeat_wall_[arm]) + " s)");
      std::erase_if(held_, [arm](const HeldResult& h) { return h.arm == arm; });
      guarded("arm offline", [&] { send(coordinator_.onArmOffline(arm, now_s), now_s); });
      publishChanges("arm_offline", now_s);
    }
  }
  releaseHeld(now_s, wall_s);
  guarded("tick", [&] { send(coordinator_.tick(now_s), now_s); });
  resendUnacknowledged(wall_s);
  publishChanges("timeout", now_s);
}

void CoordinatorNode::publishChanges(const std::string& trigger, double now_s) {
  const std::map<ArmRole, std::string> states{
      {ArmRole::kGrasp, fsmStateName(ArmRole::kGrasp, coordination::toString(coordinator_.graspState()))},
      {ArmRole::kSearch, fsmStateName(ArmRole::kSearch, coordination::toString(coordinator_.searchState()))}};
  for (const auto& [arm, state] : states) {
    std::string& last = last_state_[arm];
    if (last == state) continue;
    m::FsmState message;
    message.stamp(toStamp(now_s));
    message.state(state);
    message.previous_state(last);
    message.trigger(trigger);
    message.transition_count(++counters_.fsm_transitions);
    log("fsm " + (last.empty() ? std::string("(start)") : last) + " -> " + state + " on " + trigger);
    last = state;
    outputs_.publishFsmState(message);
  }
  m::GraphSnapshot snapshot = toSnapshot(journal_.graph(), revision_ + 1U, now_s);
  if (last_snapshot_) {
    m::GraphDelta delta = toDelta(*last_snapshot_, snapshot);
    if (delta.upserted_nodes().empty() && delta.removed_node_ids().empty() && delta.added_edges().empty() &&
        delta.removed_edges().empty()) {
      return;
    }
    ++revision_;
    ++counters_.graph_revisions;
    outputs_.publishGraph(snapshot, &delta);
  } else {
    ++revision_;
    ++counters_.graph_revisions;
    outputs_.publishGraph(snapshot, nullptr);
  }
  last_snapshot_ = std::move(snapshot);
}

}  // namespace coharvest::apps::coordinator
