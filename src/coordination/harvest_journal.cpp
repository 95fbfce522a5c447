#include "coharvest/coordination/harvest_journal.hpp"

#include <charconv>
#include <sstream>
#include <stdexcept>

#include "coharvest/core/errors.hpp"

namespace coharvest::coordination {
namespace {

using planning::NodeId;

// Shortest text that reads back to the same double, so a replay is bit-exact.
void appendNumber(std::string& out, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.push_back(' ');
  out.append(buffer, result.ptr);
}

void appendId(std::string& out, NodeId id) {
  out.push_back(' ');
  out += id == planning::kNoNode ? std::string("-") : std::to_string(id);
}

// Reads the space-separated fields of one payload, failing with the field's position.
class Fields {
 public:
  explicit Fields(std::string_view text) : text_(text) {}

  std::string_view word() {
    while (position_ < text_.size() && text_[position_] == ' ') {
      ++position_;
    }
    const std::size_t start = position_;
    while (position_ < text_.size() && text_[position_] != ' ') {
      ++position_;
    }
    if (start == position_) {
      throw std::invalid_argument("field " + std::to_string(++index_) + " is missing");
    }
    ++index_;
    return text_.substr(start, position_ - start);
  }
  double number() {
    const std::string_view token = word();
    double value = 0.0;
    const auto result = std::from_chars(token.data(), token.data() + token.size(), value);
    if (result.ec != std::errc() || result.ptr != token.data() + token.size()) {
      throw std::invalid_argument("field " + std::to_string(index_) + " '" + std::string(token) + "' is not a number");
    }
    return value;
  }
  std::uint64_t unsignedInteger() { return toUnsigned(word()); }
  NodeId id() {
    const std::string_view token = word();
    return token == "-" ? planning::kNoNode : static_cast<NodeId>(toUnsigned(token));
  }
  Eigen::Vector3d vector() {
    const double x = number();
    const double y = number();
    const double z = number();
    return {x, y, z};
  }
  std::string rest() {
    while (position_ < text_.size() && text_[position_] == ' ') {
      ++position_;
    }
    std::string remainder(text_.substr(position_));
    position_ = text_.size();
    return remainder;
  }
  [[nodiscard]] bool atEnd() const {
    return text_.substr(position_).find_first_not_of(' ') == std::string_view::npos;
  }
  void end() {
    if (!atEnd()) {
      throw std::invalid_argument("unexpected text after field " + std::to_string(index_));
    }
  }

 private:
  [[nodiscard]] std::uint64_t toUnsigned(std::string_view token) const {
    std::uint64_t value = 0;
    const auto result = std::from_chars(token.data(), token.data() + token.size(), value);
    if (result.ec != std::errc() || result.ptr != token.data() + token.size()) {
      throw std::invalid_argument("field " + std::to_string(index_) + " '" + std::string(token) +
                                  "' is not a whole number");
    }
    return value;
  }

  std::string_view text_;
  std::size_t position_ = 0;
  int index_ = 0;
};

ArmRole parseRole(std::string_view word) {
  if (word == "grasp") {
    return ArmRole::kGrasp;
  }
  if (word == "search") {
    return ArmRole::kSearch;
  }
  throw std::invalid_argument("unknown arm '" + std::string(word) + "' (grasp or search)");
}

std::string oneLine(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') {
      c = ' ';
    }
  }
  return text;
}

// Command kinds and state names are single fields of a record.
std::string oneWord(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r' || c == ' ' || c == '\t') {
      c = '_';
    }
  }
  return text.empty() ? std::string("_") : text;
}

// The journal names command kinds by the coordinator's words (toString(CommandKind)).
void noteGraspTarget(HarvestProgress& progress, ArmRole arm, std::string_view command, NodeId target) {
  if (arm == ArmRole::kGrasp && command == "approach_and_grasp" && target != planning::kNoNode) {
    progress.grasp_target = target;
  }
}

}  // namespace

std::string_view toString(ArmRole role) { return role == ArmRole::kGrasp ? "grasp" : "search"; }

HarvestJournal::HarvestJournal(const std::filesystem::path& path, planning::WorkspacePredicate workspace,
                               planning::AppleGraphConfig config, bool durable)
    : path_(path), graph_(std::move(workspace), config) {
  JournalReadResult existing;
  writer_ = std::make_unique<JournalWriter>(path, durable, &existing);
  for (const JournalRecord& record : existing.records) {
    try {
      apply(record);
    } catch (const std::exception& error) {
      throw core::InputError("journal '" + path.string() + "', record " + std::to_string(record.sequence) + " ('" +
                             record.payload.substr(0, 80) + "') cannot be replayed: " + error.what() +
                             "; it was written with another configuration or edited by hand");
    }
  }
  recovery_.records_replayed = existing.records.size();
  recovery_.dropped_bytes = existing.dropped_bytes;
  recovery_.tail_problem = existing.tail_problem;
}

void HarvestJournal::apply(const JournalRecord& record) {
  Fields fields(record.payload);
  const std::string_view kind = fields.word();
  if (kind == "obs") {
    planning::AppleObservation observation;
    observation.arm = parseRole(fields.word()) == ArmRole::kGrasp ? planning::ObservingArm::kGraspArm
                                                                  : planning::ObservingArm::kSearchArm;
    observation.location_world = fields.vector();
    observation.diameter_m = fields.number();
    observation.time_s = fields.number();
    // An optional tail (records written before it are depth placements): the camera a pinhole
    // placement was made from.
    if (!fields.atEnd()) {
      const std::string_view method = fields.word();
      if (method != "pinhole") {
        throw std::invalid_argument("'" + std::string(method) +
                                    "' after the time: expected nothing or 'pinhole <camera x y z>'");
      }
      observation.by_pinhole = true;
      observation.camera_world = fields.vector();
    }
    fields.end();
    (void)graph_.integrateObservation(observation);
    progress_.last_time_s = observation.time_s;
  } else if (kind == "move") {
    const Eigen::Vector3d location = fields.vector();
    const double time_s = fields.number();
    fields.end();
    (void)graph_.graspArmMoved(location, time_s);
    progress_.last_time_s = time_s;
  } else if (kind == "empty") {
    const NodeId apple = fields.id();
    const NodeId reached_from = fields.id();
    progress_.last_time_s = fields.number();
    fields.end();
    graph_.markVerifiedEmpty(apple, reached_from);
  } else if (kind == "path") {
    const NodeId from = fields.id();
    const NodeId target = fields.id();
    const double time_s = fields.number();
    const std::uint64_t count = fields.unsignedInteger();
    std::vector<Eigen::Vector3d> waypoints;
    for (std::uint64_t i = 0; i < count; ++i) {
      waypoints.push_back(fields.vector());
    }
    fields.end();
    const planning::ProposalResult result = graph_.connectProposedPath(from, target, waypoints, time_s);
    if (result.status != planning::ProposalStatus::kConnected) {
      throw std::invalid_argument("a path recorded as connected is now rejected: " + result.reason);
    }
    progress_.connected_by_path.insert(target);
    progress_.unconnected.erase(target);
    progress_.last_time_s = time_s;
  } else if (kind == "picked") {
    const NodeId apple = fields.id();
    progress_.last_time_s = fields.number();
    fields.end();
    (void)graph_.node(apple);
    progress_.picked.insert(apple);
    progress_.abandoned.erase(apple);
  } else if (kind == "abandon" || kind == "unconnected") {
    const NodeId apple = fields.id();
    progress_.last_time_s = fields.number();
    (void)graph_.node(apple);
    (kind == "abandon" ? progress_.abandoned : progress_.unconnected)[apple] = fields.rest();
  } else if (kind == "cmd") {
    const std::uint64_t id = fields.unsignedInteger();
    const ArmRole role = parseRole(fields.word());
    const std::string command(fields.word());
    const NodeId target = fields.id();
    progress_.last_time_s = fields.number();
    fields.end();
    if (id <= progress_.last_command_id) {
      throw std::invalid_argument("command id " + std::to_string(id) + " reused");
    }
    progress_.last_command_id = id;
    noteGraspTarget(progress_, role, command, target);
  } else if (kind == "fsm") {
    const ArmRole role = parseRole(fields.word());
    const std::string state(fields.word());
    progress_.last_time_s = fields.number();
    fields.end();
    progress_.fsm_state[role] = state;
  } else {
    throw std::invalid_argument("unknown record kind '" + std::string(kind) + "'");
  }
}

void HarvestJournal::record(const std::string& payload) { writer_->append(payload); }

planning::ObservationResult HarvestJournal::observe(const planning::AppleObservation& observation) {
  const std::size_t nodes_before = graph_.nodeCount();
  const std::size_t edges_before = graph_.edgeCount();
  const planning::ObservationResult result = graph_.integrateObservation(observation);
  const bool changed = result.outcome != planning::ObservationOutcome::kOutsideWorkspace &&
                       result.outcome != planning::ObservationOutcome::kSuppressed;
  if (changed || graph_.nodeCount() != nodes_before || graph_.edgeCount() != edges_before) {
    std::string payload = "obs ";
    payload += observation.arm == planning::ObservingArm::kGraspArm ? "grasp" : "search";
    appendNumber(payload, observation.location_world.x());
    appendNumber(payload, observation.location_world.y());
    appendNumber(payload, observation.location_world.z());
    appendNumber(payload, observation.diameter_m);
    appendNumber(payload, observation.time_s);
    if (observation.by_pinhole) {
      payload += " pinhole";
      appendNumber(payload, observation.camera_world.x());
      appendNumber(payload, observation.camera_world.y());
      appendNumber(payload, observation.camera_world.z());
    }
    record(payload);
    progress_.last_time_s = observation.time_s;
  }
  return result;
}

planning::GraspArmMoveResult HarvestJournal::graspArmMoved(const Eigen::Vector3d& location_world, double time_s) {
  const NodeId before = graph_.graspArmNode();
  const std::size_t edges_before = graph_.edgeCount();
  const planning::GraspArmMoveResult result = graph_.graspArmMoved(location_world, time_s);
  if (result.created || result.node != before || graph_.edgeCount() != edges_before) {
    std::string payload = "move";
    appendNumber(payload, location_world.x());
    appendNumber(payload, location_world.y());
    appendNumber(payload, location_world.z());
    appendNumber(payload, time_s);
    record(payload);
    progress_.last_time_s = time_s;
  }
  return result;
}

void HarvestJournal::verifiedEmpty(NodeId apple, NodeId reached_from, double time_s) {
  graph_.markVerifiedEmpty(apple, reached_from);
  std::string payload = "empty";
  appendId(payload, apple);
  appendId(payload, reached_from);
  appendNumber(payload, time_s);
  record(payload);
  progress_.last_time_s = time_s;
}

planning::ProposalResult HarvestJournal::connectProposedPath(NodeId from, NodeId target,
                                                             const std::vector<Eigen::Vector3d>& waypoints_world,
                                                             double time_s) {
  planning::ProposalResult result = graph_.connectProposedPath(from, target, waypoints_world, time_s);
  if (result.status == planning::ProposalStatus::kConnected) {
    std::string payload = "path";
    appendId(payload, from);
    appendId(payload, target);
    appendNumber(payload, time_s);
    payload += ' ';
    payload += std::to_string(waypoints_world.size());
    for (const Eigen::Vector3d& waypoint : waypoints_world) {
      appendNumber(payload, waypoint.x());
      appendNumber(payload, waypoint.y());
      appendNumber(payload, waypoint.z());
    }
    record(payload);
    progress_.connected_by_path.insert(target);
    progress_.unconnected.erase(target);
    progress_.last_time_s = time_s;
  }
  return result;
}

void HarvestJournal::applePicked(NodeId apple, double time_s) {
  const planning::GraphNode& node = graph_.node(apple);
  // A picked apple's node is usually verified empty (a waypoint now) by the time it is in the bin.
  if (node.type != planning::NodeType::kApple && !node.verified_empty) {
    throw std::invalid_argument("node " + std::to_string(apple) +
                                " is a plain waypoint, not an apple: nothing was picked");
  }
  std::string payload = "picked";
  appendId(payload, apple);
  appendNumber(payload, time_s);
  record(payload);
  progress_.picked.insert(apple);
  progress_.abandoned.erase(apple);
  progress_.last_time_s = time_s;
}

void HarvestJournal::appleAbandoned(NodeId apple, const std::string& reason, double time_s) {
  recordReason("abandon", apple, reason, time_s, progress_.abandoned);
}

std::uint64_t HarvestJournal::commandIssued(ArmRole arm, const std::string& kind, NodeId target, double time_s) {
  const std::uint64_t id = progress_.last_command_id + 1;
  std::string payload = "cmd ";
  payload += std::to_string(id);
  payload += ' ';
  payload += toString(arm);
  payload += ' ';
  payload += oneWord(kind);
  appendId(payload, target);
  appendNumber(payload, time_s);
  record(payload);
  progress_.last_command_id = id;
  progress_.last_time_s = time_s;
  noteGraspTarget(progress_, arm, oneWord(kind), target);
  return id;
}

void HarvestJournal::blueUnconnected(NodeId apple, const std::string& reason, double time_s) {
  recordReason("unconnected", apple, reason, time_s, progress_.unconnected);
}

void HarvestJournal::recordReason(std::string_view kind, NodeId apple, const std::string& reason, double time_s,
                                  std::map<NodeId, std::string>& reasons) {
  (void)graph_.node(apple);
  std::string payload(kind);
  appendId(payload, apple);
  appendNumber(payload, time_s);
  payload += ' ';
  payload += oneLine(reason);
  record(payload);
  reasons[apple] = oneLine(reason);
  progress_.last_time_s = time_s;
}

void HarvestJournal::fsmState(ArmRole arm, const std::string& state, double time_s) {
  std::string payload = "fsm ";
  payload += toString(arm);
  payload += ' ';
  payload += oneWord(state);
  appendNumber(payload, time_s);
  record(payload);
  progress_.fsm_state[arm] = oneWord(state);
  progress_.last_time_s = time_s;
}

}  // namespace coharvest::coordination
