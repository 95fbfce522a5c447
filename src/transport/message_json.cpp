#include "coharvest/transport/message_json.hpp"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <sstream>

// to_json overloads live in the messages' own namespace so that nlohmann finds them by ADL for
// nested structs and sequences of them; `static` keeps them private to this file.
namespace coharvest_msgs::msg {

using Json = nlohmann::ordered_json;

// Enumerators by their IDL name; a value no enumerator has (a newer peer, or corruption) is
// shown as its number instead of being hidden.
static Json enumJson(std::uint32_t value, std::initializer_list<const char*> names) {
  if (value < names.size()) return *(names.begin() + value);
  return value;
}

static void to_json(Json& j, const ArmRole& v) {
  j = enumJson(v, {"ARM_ROLE_UNSPECIFIED", "ARM_ROLE_SEARCH", "ARM_ROLE_GRASP"});
}
static void to_json(Json& j, const LocalizationMethod& v) {
  j = enumJson(v, {"LOCALIZATION_METHOD_UNSPECIFIED", "LOCALIZATION_METHOD_DEPTH", "LOCALIZATION_METHOD_PINHOLE"});
}
static void to_json(Json& j, const JointCommandMode& v) {
  j = enumJson(v, {"JOINT_COMMAND_MODE_UNSPECIFIED", "JOINT_COMMAND_MODE_POSITION", "JOINT_COMMAND_MODE_VELOCITY"});
}
static void to_json(Json& j, const ArmCommandType& v) {
  j = enumJson(v, {"ARM_COMMAND_TYPE_UNSPECIFIED", "ARM_COMMAND_TYPE_SCAN", "ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS",
                   "ARM_COMMAND_TYPE_APPROACH_AND_GRASP", "ARM_COMMAND_TYPE_PLACE", "ARM_COMMAND_TYPE_STOP",
                   "ARM_COMMAND_TYPE_VERIFY_EMPTY", "ARM_COMMAND_TYPE_RETREAT"});
}
static void to_json(Json& j, const ArmState& v) {
  j = enumJson(v, {"ARM_STATE_UNSPECIFIED", "ARM_STATE_IDLE", "ARM_STATE_EXECUTING", "ARM_STATE_FAULT"});
}
static void to_json(Json& j, const CommandResult& v) {
  j = enumJson(v, {"COMMAND_RESULT_NONE", "COMMAND_RESULT_RUNNING", "COMMAND_RESULT_SUCCEEDED", "COMMAND_RESULT_FAILED",
                   "COMMAND_RESULT_ABORTED"});
}
static void to_json(Json& j, const GraphNodeType& v) {
  j = enumJson(v, {"GRAPH_NODE_TYPE_UNSPECIFIED", "GRAPH_NODE_TYPE_RED_APPLE", "GRAPH_NODE_TYPE_BLUE_APPLE",
                   "GRAPH_NODE_TYPE_GREEN_WAYPOINT"});
}
static void to_json(Json& j, const AppleTruthState& v) {
  j = enumJson(v, {"APPLE_TRUTH_STATE_HANGING", "APPLE_TRUTH_STATE_GRASPED", "APPLE_TRUTH_STATE_PICKED",
                   "APPLE_TRUTH_STATE_DROPPED"});
}
static void to_json(Json& j, const GraphEdgeType& v) {
  j = enumJson(v, {"GRAPH_EDGE_TYPE_UNSPECIFIED", "GRAPH_EDGE_TYPE_CONNECTIVITY", "GRAPH_EDGE_TYPE_VISIBILITY"});
}

// Nested structs are declared before any use so that every overload is visible where the
// nlohmann templates instantiate.
static void to_json(Json& j, const Time& v);
static void to_json(Json& j, const Point& v);
static void to_json(Json& j, const Quaternion& v);
static void to_json(Json& j, const Pose& v);
static void to_json(Json& j, const CameraIntrinsics& v);
static void to_json(Json& j, const Detection& v);
static void to_json(Json& j, const AppleObservation& v);
static void to_json(Json& j, const JointTrajectoryPoint& v);
static void to_json(Json& j, const GraphNode& v);
static void to_json(Json& j, const GraphEdge& v);
static void to_json(Json& j, const GroundTruthApple& v);

#define COHARVEST_FIELD(name) j[#name] = v.name()

static void to_json(Json& j, const Time& v) {
  COHARVEST_FIELD(sec);
  COHARVEST_FIELD(nanosec);
}
static void to_json(Json& j, const Point& v) {
  COHARVEST_FIELD(x);
  COHARVEST_FIELD(y);
  COHARVEST_FIELD(z);
}
static void to_json(Json& j, const Quaternion& v) {
  COHARVEST_FIELD(x);
  COHARVEST_FIELD(y);
  COHARVEST_FIELD(z);
  COHARVEST_FIELD(w);
}
static void to_json(Json& j, const Pose& v) {
  COHARVEST_FIELD(position);
  COHARVEST_FIELD(orientation);
}
static void to_json(Json& j, const CameraIntrinsics& v) {
  COHARVEST_FIELD(fx);
  COHARVEST_FIELD(fy);
  COHARVEST_FIELD(cx);
  COHARVEST_FIELD(cy);
}
static void to_json(Json& j, const Detection& v) {
  COHARVEST_FIELD(x_min);
  COHARVEST_FIELD(y_min);
  COHARVEST_FIELD(x_max);
  COHARVEST_FIELD(y_max);
  COHARVEST_FIELD(score);
  COHARVEST_FIELD(class_id);
}
static void to_json(Json& j, const AppleObservation& v) {
  COHARVEST_FIELD(position);
  COHARVEST_FIELD(diameter);
  COHARVEST_FIELD(confidence);
  COHARVEST_FIELD(method);
}
static void to_json(Json& j, const JointTrajectoryPoint& v) {
  COHARVEST_FIELD(positions);
  COHARVEST_FIELD(velocities);
  COHARVEST_FIELD(time_from_start);
}
static void to_json(Json& j, const GraphNode& v) {
  COHARVEST_FIELD(id);
  COHARVEST_FIELD(type);
  COHARVEST_FIELD(position);
  COHARVEST_FIELD(estimated_diameter);
}
static void to_json(Json& j, const GraphEdge& v) {
  COHARVEST_FIELD(from_id);
  COHARVEST_FIELD(to_id);
  COHARVEST_FIELD(type);
  COHARVEST_FIELD(weight);
}
static void to_json(Json& j, const GroundTruthApple& v) {
  COHARVEST_FIELD(id);
  COHARVEST_FIELD(position);
  COHARVEST_FIELD(diameter);
  COHARVEST_FIELD(picked);
  COHARVEST_FIELD(state);
  COHARVEST_FIELD(reachable_by_grasp_arm);
  COHARVEST_FIELD(in_bin);
}

}  // namespace coharvest_msgs::msg

namespace coharvest::transport {

namespace m = coharvest_msgs::msg;
using Json = nlohmann::ordered_json;

Json toJson(const m::RgbdFrame& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(sequence_number);
  COHARVEST_FIELD(camera_name);
  COHARVEST_FIELD(frame_id);
  COHARVEST_FIELD(width);
  COHARVEST_FIELD(height);
  COHARVEST_FIELD(intrinsics);
  j["bgr8"] = Json{{"bytes", v.bgr8().size()}};
  // The depth summary tells at a glance whether the camera sees anything and at what range.
  const auto& depth = v.depth_mm();
  std::size_t valid = 0;
  std::uint16_t min_mm = std::numeric_limits<std::uint16_t>::max();
  std::uint16_t max_mm = 0;
  for (const std::uint16_t d : depth) {
    if (d == 0) continue;
    ++valid;
    min_mm = std::min(min_mm, d);
    max_mm = std::max(max_mm, d);
  }
  Json depth_json{{"values", depth.size()}, {"valid", valid}};
  if (valid > 0) {
    depth_json["min_mm"] = min_mm;
    depth_json["max_mm"] = max_mm;
  }
  j["depth_mm"] = depth_json;
  COHARVEST_FIELD(joint_positions);
  return j;
}

Json toJson(const m::Detections& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(frame_sequence);
  COHARVEST_FIELD(camera_name);
  COHARVEST_FIELD(image_width);
  COHARVEST_FIELD(image_height);
  COHARVEST_FIELD(detections);
  return j;
}

Json toJson(const m::AppleObservations& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(frame_sequence);
  COHARVEST_FIELD(observing_arm);
  COHARVEST_FIELD(camera_pose);
  COHARVEST_FIELD(apples);
  COHARVEST_FIELD(at_viewpoint);
  COHARVEST_FIELD(viewpoint_position);
  return j;
}

Json toJson(const m::JointState& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(arm);
  COHARVEST_FIELD(position);
  COHARVEST_FIELD(velocity);
  COHARVEST_FIELD(effort);
  return j;
}

Json toJson(const m::JointCommand& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(arm);
  COHARVEST_FIELD(mode);
  COHARVEST_FIELD(values);
  return j;
}

Json toJson(const m::JointTrajectory& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(arm);
  COHARVEST_FIELD(command_id);
  COHARVEST_FIELD(points);
  return j;
}

Json toJson(const m::ArmCommand& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(command_id);
  COHARVEST_FIELD(arm);
  COHARVEST_FIELD(type);
  COHARVEST_FIELD(waypoints);
  COHARVEST_FIELD(target);
  COHARVEST_FIELD(target_diameter);
  COHARVEST_FIELD(target_node_id);
  return j;
}

Json toJson(const m::ArmStatus& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(arm);
  COHARVEST_FIELD(state);
  COHARVEST_FIELD(active_command_id);
  COHARVEST_FIELD(result);
  COHARVEST_FIELD(error_text);
  COHARVEST_FIELD(target_absent);
  COHARVEST_FIELD(has_reached_location);
  COHARVEST_FIELD(reached_location);
  COHARVEST_FIELD(holding_apple);
  return j;
}

Json toJson(const m::PathRequest& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(request_id);
  COHARVEST_FIELD(apple_node_id);
  COHARVEST_FIELD(apple_position);
  COHARVEST_FIELD(subgraph_node_ids);
  COHARVEST_FIELD(subgraph_positions);
  return j;
}

Json toJson(const m::PathProposal& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(request_id);
  COHARVEST_FIELD(apple_node_id);
  COHARVEST_FIELD(found);
  COHARVEST_FIELD(start_node_id);
  COHARVEST_FIELD(waypoints);
  return j;
}

Json toJson(const m::GraphDelta& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(revision);
  COHARVEST_FIELD(upserted_nodes);
  COHARVEST_FIELD(removed_node_ids);
  COHARVEST_FIELD(added_edges);
  COHARVEST_FIELD(removed_edges);
  return j;
}

Json toJson(const m::GraphSnapshot& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(revision);
  COHARVEST_FIELD(nodes);
  COHARVEST_FIELD(edges);
  return j;
}

Json toJson(const m::FsmState& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(state);
  COHARVEST_FIELD(previous_state);
  COHARVEST_FIELD(trigger);
  COHARVEST_FIELD(transition_count);
  return j;
}

Json toJson(const m::Heartbeat& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(process_name);
  COHARVEST_FIELD(pid);
  COHARVEST_FIELD(sequence_number);
  return j;
}

Json toJson(const m::SimClock& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(real_time_factor);
  COHARVEST_FIELD(paused);
  return j;
}

Json toJson(const m::SimGroundTruth& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(apples);
  COHARVEST_FIELD(search_base_pose);
  COHARVEST_FIELD(grasp_base_pose);
  COHARVEST_FIELD(search_joint_positions);
  COHARVEST_FIELD(grasp_joint_positions);
  COHARVEST_FIELD(search_collisions);
  COHARVEST_FIELD(grasp_collisions);
  return j;
}

Json toJson(const m::GripperCommand& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(arm);
  COHARVEST_FIELD(vacuum_on);
  return j;
}

Json toJson(const m::GripperState& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(arm);
  COHARVEST_FIELD(vacuum_on);
  COHARVEST_FIELD(holding);
  return j;
}

Json toJson(const m::EmergencyStop& v) {
  Json j;
  COHARVEST_FIELD(stamp);
  COHARVEST_FIELD(engaged);
  COHARVEST_FIELD(source);
  COHARVEST_FIELD(reason);
  return j;
}

#undef COHARVEST_FIELD

namespace {

bool isScalar(const Json& value) { return !value.is_object() && !value.is_array(); }

// Values printed on their key's line: scalars, empty containers and sequences of scalars.
bool isInline(const Json& value) {
  return isScalar(value) || value.empty() || (value.is_array() && std::all_of(value.begin(), value.end(), isScalar));
}

std::string inlineText(const Json& value) {
  if (value.is_object()) return "{}";
  if (!value.is_array()) return value.dump();
  std::string text = "[";
  for (std::size_t i = 0; i < value.size(); ++i) text += (i ? ", " : "") + value[i].dump();
  return text + "]";
}

void writeYaml(std::ostringstream& out, const Json& value, int indent) {
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  if (value.is_object()) {
    for (const auto& [key, item] : value.items()) {
      if (isInline(item)) {
        out << pad << key << ": " << inlineText(item) << "\n";
      } else {
        out << pad << key << ":\n";
        writeYaml(out, item, indent + 2);
      }
    }
  } else if (value.is_array()) {
    for (const Json& item : value) {
      if (isInline(item)) {
        out << pad << "- " << inlineText(item) << "\n";
        continue;
      }
      // "- " and the item's first line share a line; the rest stays indented under it.
      std::ostringstream nested;
      writeYaml(nested, item, indent + 2);
      out << pad << "- " << nested.str().substr(static_cast<std::size_t>(indent) + 2);
    }
  } else {
    out << pad << value.dump() << "\n";
  }
}

}  // namespace

std::string toYaml(const Json& value) {
  std::ostringstream out;
  writeYaml(out, value, 0);
  return out.str();
}

}  // namespace coharvest::transport
