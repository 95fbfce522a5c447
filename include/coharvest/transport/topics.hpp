#pragma once

// Every coharvest topic, named in ROS 2's DDS convention ("rt/" + the ROS topic name), and the
// QoS class each one uses. The QoS itself lives in XML (third_party_configs/fastdds/qos.xml)
// so it can be tuned in the field without a rebuild.

#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace coharvest::transport {

/// How a topic's samples are delivered; each class is a data_writer/data_reader profile pair
/// in qos.xml named coharvest_<class>_writer / coharvest_<class>_reader.
enum class QosClass {
  kStream,     ///< sensor streams: best effort, keep last 1 (a late frame is worth nothing)
  kReliable,   ///< commands, statuses, observations, paths, graph deltas: reliable, keep last 32
  kLatched,    ///< graph snapshot: reliable, transient local, keep last 1 (late joiners get it)
  kHeartbeat,  ///< liveliness MANUAL_BY_TOPIC + deadline: a dead or hung peer is noticed
};

/// "stream", "reliable", "latched", "heartbeat": the <class> part of the profile names.
[[nodiscard]] std::string_view qosClassName(QosClass qos);

/// The two arms, as they appear in topic names ("search", "grasp").
enum class Arm { kSearch, kGrasp };
[[nodiscard]] std::string_view armName(Arm arm);

/// A topic pattern: `pattern` may contain "{arm}" or "{process}".
struct TopicSpec {
  std::string_view pattern;     ///< e.g. "rt/{arm}/camera/rgbd"
  std::string_view type_name;   ///< short message name, e.g. "RgbdFrame"
  QosClass qos;
};

/// Every topic coharvest uses (for `coharvest topic list` and the recorder).
[[nodiscard]] std::span<const TopicSpec> knownTopics();

/// The spec whose pattern matches `topic_name` ("rt/grasp/camera/rgbd"), if any.
[[nodiscard]] std::optional<TopicSpec> findTopicSpec(std::string_view topic_name);

namespace topics {
[[nodiscard]] std::string cameraRgbd(Arm arm);        ///< rt/<arm>/camera/rgbd, RgbdFrame
[[nodiscard]] std::string detections(Arm arm);        ///< rt/<arm>/detections, Detections
[[nodiscard]] std::string observations(Arm arm);      ///< rt/<arm>/observations, AppleObservations
[[nodiscard]] std::string jointStates(Arm arm);       ///< rt/<arm>/joint_states, JointState
[[nodiscard]] std::string jointCommand(Arm arm);      ///< rt/<arm>/joint_command, JointCommand
[[nodiscard]] std::string jointTrajectory(Arm arm);   ///< rt/<arm>/joint_trajectory, JointTrajectory
[[nodiscard]] std::string armCommand(Arm arm);        ///< rt/<arm>/command, ArmCommand
[[nodiscard]] std::string armState(Arm arm);          ///< rt/<arm>/state, ArmStatus
[[nodiscard]] std::string pathRequest();              ///< rt/search/path_request, PathRequest
[[nodiscard]] std::string pathProposal();             ///< rt/search/path_proposal, PathProposal
[[nodiscard]] std::string graphDelta();               ///< rt/coordinator/graph_delta, GraphDelta
[[nodiscard]] std::string graphSnapshot();            ///< rt/coordinator/graph_snapshot, GraphSnapshot
[[nodiscard]] std::string fsmState();                 ///< rt/coordinator/fsm_state, FsmState
/// rt/<process>/heartbeat, Heartbeat. `process` must be a non-empty [a-z0-9_] name; throws
/// std::invalid_argument naming it otherwise.
[[nodiscard]] std::string heartbeat(std::string_view process);
[[nodiscard]] std::string simClock();                 ///< rt/sim/clock, SimClock
[[nodiscard]] std::string simGroundTruth();           ///< rt/sim/ground_truth, SimGroundTruth
[[nodiscard]] std::string gripperCommand(Arm arm);    ///< rt/<arm>/gripper_command, GripperCommand
[[nodiscard]] std::string gripperState(Arm arm);      ///< rt/<arm>/gripper_state, GripperState
[[nodiscard]] std::string emergencyStop();            ///< rt/estop, EmergencyStop
}  // namespace topics

}  // namespace coharvest::transport
