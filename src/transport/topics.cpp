#include "coharvest/transport/topics.hpp"

#include <array>
#include <stdexcept>

namespace coharvest::transport {
namespace {

constexpr std::array<TopicSpec, 19> kTopics{{
    {"rt/{arm}/camera/rgbd", "RgbdFrame", QosClass::kStream},
    {"rt/{arm}/detections", "Detections", QosClass::kStream},
    {"rt/{arm}/observations", "AppleObservations", QosClass::kReliable},
    {"rt/{arm}/joint_states", "JointState", QosClass::kStream},
    {"rt/{arm}/joint_command", "JointCommand", QosClass::kReliable},
    {"rt/{arm}/joint_trajectory", "JointTrajectory", QosClass::kReliable},
    {"rt/{arm}/command", "ArmCommand", QosClass::kReliable},
    {"rt/{arm}/state", "ArmStatus", QosClass::kReliable},
    {"rt/search/path_request", "PathRequest", QosClass::kReliable},
    {"rt/search/path_proposal", "PathProposal", QosClass::kReliable},
    {"rt/coordinator/graph_delta", "GraphDelta", QosClass::kReliable},
    {"rt/coordinator/graph_snapshot", "GraphSnapshot", QosClass::kLatched},
    {"rt/coordinator/fsm_state", "FsmState", QosClass::kReliable},
    {"rt/{process}/heartbeat", "Heartbeat", QosClass::kHeartbeat},
    {"rt/sim/clock", "SimClock", QosClass::kStream},
    {"rt/sim/ground_truth", "SimGroundTruth", QosClass::kStream},
    {"rt/{arm}/gripper_command", "GripperCommand", QosClass::kReliable},
    {"rt/{arm}/gripper_state", "GripperState", QosClass::kStream},
    {"rt/estop", "EmergencyStop", QosClass::kReliable},
}};

bool isProcessName(std::string_view name) {
  if (name.empty()) {
    return false;
  }
  for (const char c : name) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) {
      return false;
    }
  }
  return true;
}

// Does `name` match `pattern`, where "{arm}" is search|grasp and "{process}" one path segment?
bool matches(std::string_view pattern, std::string_view name) {
  const std::size_t open = pattern.find('{');
  if (open == std::string_view::npos) {
    return pattern == name;
  }
  const std::size_t close = pattern.find('}', open);
  const std::string_view prefix = pattern.substr(0, open);
  const std::string_view placeholder = pattern.substr(open, close - open + 1);
  const std::string_view suffix = pattern.substr(close + 1);
  if (name.size() < prefix.size() + suffix.size() || name.substr(0, prefix.size()) != prefix ||
      name.substr(name.size() - suffix.size()) != suffix) {
    return false;
  }
  const std::string_view middle = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  if (placeholder == "{arm}") {
    return middle == "search" || middle == "grasp";
  }
  return isProcessName(middle);
}

std::string armTopic(Arm arm, std::string_view suffix) {
  return "rt/" + std::string(armName(arm)) + std::string(suffix);
}

}  // namespace

std::string_view qosClassName(QosClass qos) {
  switch (qos) {
    case QosClass::kStream:
      return "stream";
    case QosClass::kReliable:
      return "reliable";
    case QosClass::kLatched:
      return "latched";
    case QosClass::kHeartbeat:
      return "heartbeat";
  }
  throw std::invalid_argument("qosClassName: unknown QosClass " + std::to_string(static_cast<int>(qos)));
}

std::string_view armName(Arm arm) {
  switch (arm) {
    case Arm::kSearch:
      return "search";
    case Arm::kGrasp:
      return "grasp";
  }
  throw std::invalid_argument("armName: unknown Arm " + std::to_string(static_cast<int>(arm)));
}

std::span<const TopicSpec> knownTopics() { return kTopics; }

std::optional<TopicSpec> findTopicSpec(std::string_view topic_name) {
  for (const TopicSpec& spec : kTopics) {
    if (matches(spec.pattern, topic_name)) {
      return spec;
    }
  }
  return std::nullopt;
}

namespace topics {
std::string cameraRgbd(Arm arm) { return armTopic(arm, "/camera/rgbd"); }
std::string detections(Arm arm) { return armTopic(arm, "/detections"); }
std::string observations(Arm arm) { return armTopic(arm, "/observations"); }
std::string jointStates(Arm arm) { return armTopic(arm, "/joint_states"); }
std::string jointCommand(Arm arm) { return armTopic(arm, "/joint_command"); }
std::string jointTrajectory(Arm arm) { return armTopic(arm, "/joint_trajectory"); }
std::string armCommand(Arm arm) { return armTopic(arm, "/command"); }
std::string armState(Arm arm) { return armTopic(arm, "/state"); }
std::string pathRequest() { return "rt/search/path_request"; }
std::string pathProposal() { return "rt/search/path_proposal"; }
std::string graphDelta() { return "rt/coordinator/graph_delta"; }
std::string graphSnapshot() { return "rt/coordinator/graph_snapshot"; }
std::string fsmState() { return "rt/coordinator/fsm_state"; }
std::string heartbeat(std::string_view process) {
  if (!isProcessName(process)) {
    throw std::invalid_argument("topics::heartbeat: process name '" + std::string(process) +
                                "' must be non-empty and use only a-z, 0-9 and _");
  }
  return "rt/" + std::string(process) + "/heartbeat";
}
std::string simClock() { return "rt/sim/clock"; }
std::string simGroundTruth() { return "rt/sim/ground_truth"; }
std::string gripperCommand(Arm arm) { return armTopic(arm, "/gripper_command"); }
std::string gripperState(Arm arm) { return armTopic(arm, "/gripper_state"); }
std::string emergencyStop() { return "rt/estop"; }
}  // namespace topics

}  // namespace coharvest::transport
