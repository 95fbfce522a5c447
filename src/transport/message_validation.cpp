#include "coharvest/transport/message_validation.hpp"

#include <cmath>
#include <set>
#include <sstream>
#include <string_view>
#include <vector>

namespace coharvest::transport {

namespace m = coharvest_msgs::msg;

namespace {

// Records the first broken rule; later checks are skipped once one failed, so the result
// names the field a fix should start with.
class Checker {
 public:
  [[nodiscard]] bool failed() const { return !result_.ok(); }
  [[nodiscard]] ValidationResult result() && { return std::move(result_); }

  void fail(const std::string& field, const std::string& problem) {
    if (!failed()) {
      result_.field = field;
      result_.problem = problem;
    }
  }

  void finite(const std::string& field, double value) {
    if (!failed() && !std::isfinite(value)) {
      fail(field, format(value) + " is not a finite number");
    }
  }

  // value in [low, high] (or (low, high] when open_low).
  void inRange(const std::string& field, double value, double low, double high, std::string_view unit,
               bool open_low = false) {
    finite(field, value);
    if (failed()) return;
    const bool low_ok = open_low ? value > low : value >= low;
    if (!low_ok || value > high) {
      fail(field, format(value) + " is not in " + (open_low ? "(" : "[") + format(low) + ", " + format(high) + "]" +
                      (unit.empty() ? "" : " " + std::string(unit)));
    }
  }

  void nonEmpty(const std::string& field, const std::string& value) {
    if (!failed() && value.empty()) {
      fail(field, "is empty; it must name something");
    }
  }

  void positiveId(const std::string& field, std::uint64_t id) {
    if (!failed() && id == 0) {
      fail(field, "is 0; ids start at 1");
    }
  }

  template <class Enum>
  void enumIn(const std::string& field, Enum value, Enum first, Enum last) {
    const auto raw = static_cast<std::uint32_t>(value);
    if (!failed() && (raw < static_cast<std::uint32_t>(first) || raw > static_cast<std::uint32_t>(last))) {
      fail(field, std::to_string(raw) +
                      " is not a known value (valid: " + std::to_string(static_cast<std::uint32_t>(first)) + ".." +
                      std::to_string(static_cast<std::uint32_t>(last)) + ")");
    }
  }

  void time(const std::string& field, const m::Time& t) {
    if (!failed() && t.sec() < 0) {
      fail(field + ".sec", std::to_string(t.sec()) + " is negative");
    }
    if (!failed() && t.nanosec() >= 1000000000U) {
      fail(field + ".nanosec", std::to_string(t.nanosec()) + " is not in [0, 999999999]");
    }
  }

  void point(const std::string& field, const m::Point& p) {
    finite(field + ".x", p.x());
    finite(field + ".y", p.y());
    finite(field + ".z", p.z());
  }

  void pose(const std::string& field, const m::Pose& p) {
    point(field + ".position", p.position());
    const m::Quaternion& q = p.orientation();
    const std::string o = field + ".orientation";
    finite(o + ".x", q.x());
    finite(o + ".y", q.y());
    finite(o + ".z", q.z());
    finite(o + ".w", q.w());
    if (failed()) return;
    const double norm = std::sqrt(q.x() * q.x() + q.y() * q.y() + q.z() * q.z() + q.w() * q.w());
    // 1e-3 admits float round-trips of a normalized quaternion, refuses unnormalized ones.
    if (std::abs(norm - 1.0) > 1e-3) {
      fail(o, "has norm " + format(norm) + "; a rotation needs a unit quaternion (|norm - 1| <= 0.001)");
    }
  }

  void joints(const std::string& field, const std::vector<double>& values, bool may_be_empty) {
    if (failed()) return;
    if (values.size() != kUr5JointCount && !(may_be_empty && values.empty())) {
      fail(field, "has " + std::to_string(values.size()) + " values; a UR5 has " + std::to_string(kUr5JointCount) +
                      " joints" + (may_be_empty ? " (or leave it empty)" : ""));
      return;
    }
    for (std::size_t i = 0; i < values.size(); ++i) {
      finite(field + "[" + std::to_string(i) + "]", values[i]);
    }
  }

  void arm(const std::string& field, m::ArmRole role) { enumIn(field, role, m::ARM_ROLE_SEARCH, m::ARM_ROLE_GRASP); }

  static std::string format(double value) {
    std::ostringstream out;
    out << value;
    return out.str();
  }

 private:
  ValidationResult result_;
};

std::string at(const std::string& field, std::size_t index) { return field + "[" + std::to_string(index) + "]"; }

void checkGraphNode(Checker& check, const std::string& field, const m::GraphNode& node) {
  check.positiveId(field + ".id", node.id());
  check.enumIn(field + ".type", node.type(), m::GRAPH_NODE_TYPE_RED_APPLE, m::GRAPH_NODE_TYPE_GREEN_WAYPOINT);
  check.point(field + ".position", node.position());
  if (node.type() == m::GRAPH_NODE_TYPE_GREEN_WAYPOINT) {
    check.inRange(field + ".estimated_diameter", node.estimated_diameter(), 0.0, kMaxAppleDiameter, "m");
  } else {
    check.inRange(field + ".estimated_diameter", node.estimated_diameter(), 0.0, kMaxAppleDiameter, "m", true);
  }
}

void checkGraphEdge(Checker& check, const std::string& field, const m::GraphEdge& edge) {
  check.positiveId(field + ".from_id", edge.from_id());
  check.positiveId(field + ".to_id", edge.to_id());
  if (!check.failed() && edge.from_id() == edge.to_id()) {
    check.fail(field + ".to_id", "equals from_id " + std::to_string(edge.from_id()) + "; an edge joins two nodes");
  }
  check.enumIn(field + ".type", edge.type(), m::GRAPH_EDGE_TYPE_CONNECTIVITY, m::GRAPH_EDGE_TYPE_VISIBILITY);
  check.finite(field + ".weight", edge.weight());
  if (!check.failed() && edge.weight() < 0.0) {
    check.fail(field + ".weight", Checker::format(edge.weight()) + " is negative; weights are lengths in m");
  }
}

}  // namespace

std::string ValidationResult::describe() const { return ok() ? "ok" : field + ": " + problem; }

ValidationResult validate(const m::RgbdFrame& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.positiveId("sequence_number", message.sequence_number());
  check.nonEmpty("camera_name", message.camera_name());
  check.inRange("width", message.width(), 1, kMaxImageSide, "px");
  check.inRange("height", message.height(), 1, kMaxImageSide, "px");
  if (!check.failed()) {
    const std::size_t pixels = static_cast<std::size_t>(message.width()) * message.height();
    if (message.bgr8().size() != pixels * 3) {
      check.fail("bgr8", "has " + std::to_string(message.bgr8().size()) +
                             " bytes; width*height*3 = " + std::to_string(pixels * 3));
    } else if (message.depth_mm().size() != pixels) {
      check.fail("depth_mm", "has " + std::to_string(message.depth_mm().size()) +
                                 " values; width*height = " + std::to_string(pixels));
    }
  }
  const m::CameraIntrinsics& k = message.intrinsics();
  check.inRange("intrinsics.fx", k.fx(), 0.0, 1e5, "px", true);
  check.inRange("intrinsics.fy", k.fy(), 0.0, 1e5, "px", true);
  check.inRange("intrinsics.cx", k.cx(), 0.0, message.width(), "px");
  check.inRange("intrinsics.cy", k.cy(), 0.0, message.height(), "px");
  check.joints("joint_positions", message.joint_positions(), false);
  return std::move(check).result();
}

ValidationResult validate(const m::Detections& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.nonEmpty("camera_name", message.camera_name());
  check.inRange("image_width", message.image_width(), 1, kMaxImageSide, "px");
  check.inRange("image_height", message.image_height(), 1, kMaxImageSide, "px");
  for (std::size_t i = 0; i < message.detections().size() && !check.failed(); ++i) {
    const m::Detection& d = message.detections()[i];
    const std::string f = at("detections", i);
    check.inRange(f + ".x_min", d.x_min(), 0.0, message.image_width(), "px");
    check.inRange(f + ".x_max", d.x_max(), d.x_min(), message.image_width(), "px (x_min .. image_width)");
    check.inRange(f + ".y_min", d.y_min(), 0.0, message.image_height(), "px");
    check.inRange(f + ".y_max", d.y_max(), d.y_min(), message.image_height(), "px (y_min .. image_height)");
    check.inRange(f + ".score", d.score(), 0.0, 1.0, "");
  }
  return std::move(check).result();
}

ValidationResult validate(const m::AppleObservations& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.arm("observing_arm", message.observing_arm());
  check.pose("camera_pose", message.camera_pose());
  for (std::size_t i = 0; i < message.apples().size() && !check.failed(); ++i) {
    const m::AppleObservation& a = message.apples()[i];
    const std::string f = at("apples", i);
    check.point(f + ".position", a.position());
    check.inRange(f + ".diameter", a.diameter(), 0.0, kMaxAppleDiameter, "m", true);
    check.inRange(f + ".confidence", a.confidence(), 0.0, 1.0, "");
    check.enumIn(f + ".method", a.method(), m::LOCALIZATION_METHOD_DEPTH, m::LOCALIZATION_METHOD_PINHOLE);
  }
  if (message.at_viewpoint()) {
    check.point("viewpoint_position", message.viewpoint_position());
  }
  return std::move(check).result();
}

ValidationResult validate(const m::JointState& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.arm("arm", message.arm());
  check.joints("position", message.position(), false);
  check.joints("velocity", message.velocity(), true);
  check.joints("effort", message.effort(), true);
  return std::move(check).result();
}

ValidationResult validate(const m::JointCommand& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.arm("arm", message.arm());
  check.enumIn("mode", message.mode(), m::JOINT_COMMAND_MODE_POSITION, m::JOINT_COMMAND_MODE_VELOCITY);
  check.joints("values", message.values(), false);
  return std::move(check).result();
}

ValidationResult validate(const m::JointTrajectory& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.arm("arm", message.arm());
  if (message.points().empty()) {
    check.fail("points", "is empty; a trajectory needs at least one point");
  }
  double previous_time = -1.0;
  for (std::size_t i = 0; i < message.points().size() && !check.failed(); ++i) {
    const m::JointTrajectoryPoint& p = message.points()[i];
    const std::string f = at("points", i);
    check.joints(f + ".positions", p.positions(), false);
    check.joints(f + ".velocities", p.velocities(), true);
    check.finite(f + ".time_from_start", p.time_from_start());
    if (!check.failed() && !(p.time_from_start() > previous_time)) {
      check.fail(f + ".time_from_start",
                 Checker::format(p.time_from_start()) + " s does not increase (previous " +
                     (i == 0 ? std::string("none; the first must be >= 0") : Checker::format(previous_time) + " s") +
                     ")");
    }
    previous_time = p.time_from_start();
  }
  return std::move(check).result();
}

ValidationResult validate(const m::ArmCommand& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.positiveId("command_id", message.command_id());
  check.arm("arm", message.arm());
  check.enumIn("type", message.type(), m::ARM_COMMAND_TYPE_SCAN, m::ARM_COMMAND_TYPE_RETREAT);
  for (std::size_t i = 0; i < message.waypoints().size(); ++i) {
    check.point(at("waypoints", i), message.waypoints()[i]);
  }
  check.point("target", message.target());
  check.finite("target_diameter", message.target_diameter());
  if (check.failed()) return std::move(check).result();
  if (message.type() == m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS && message.waypoints().empty()) {
    check.fail("waypoints", "is empty; MOVE_ALONG_WAYPOINTS needs at least one waypoint");
  }
  if (message.type() == m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP || message.type() == m::ARM_COMMAND_TYPE_VERIFY_EMPTY) {
    check.inRange("target_diameter", message.target_diameter(), 0.0, kMaxAppleDiameter,
                  message.type() == m::ARM_COMMAND_TYPE_VERIFY_EMPTY ? "m (VERIFY_EMPTY)" : "m (APPROACH_AND_GRASP)",
                  true);
  }
  return std::move(check).result();
}

ValidationResult validate(const m::ArmStatus& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.arm("arm", message.arm());
  check.enumIn("state", message.state(), m::ARM_STATE_IDLE, m::ARM_STATE_FAULT);
  check.enumIn("result", message.result(), m::COMMAND_RESULT_NONE, m::COMMAND_RESULT_ABORTED);
  if (!check.failed() && message.error_text().empty() &&
      (message.state() == m::ARM_STATE_FAULT || message.result() == m::COMMAND_RESULT_FAILED)) {
    check.fail("error_text", "is empty; a FAULT state or FAILED result must say why");
  }
  if (message.has_reached_location()) {
    check.point("reached_location", message.reached_location());
  }
  return std::move(check).result();
}

ValidationResult validate(const m::PathRequest& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.positiveId("request_id", message.request_id());
  check.positiveId("apple_node_id", message.apple_node_id());
  check.point("apple_position", message.apple_position());
  if (!check.failed() && message.subgraph_node_ids().size() != message.subgraph_positions().size()) {
    check.fail("subgraph_positions", "has " + std::to_string(message.subgraph_positions().size()) +
                                         " entries; subgraph_node_ids has " +
                                         std::to_string(message.subgraph_node_ids().size()));
  }
  for (std::size_t i = 0; i < message.subgraph_node_ids().size(); ++i) {
    check.positiveId(at("subgraph_node_ids", i), message.subgraph_node_ids()[i]);
  }
  for (std::size_t i = 0; i < message.subgraph_positions().size(); ++i) {
    check.point(at("subgraph_positions", i), message.subgraph_positions()[i]);
  }
  return std::move(check).result();
}

ValidationResult validate(const m::PathProposal& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.positiveId("request_id", message.request_id());
  check.positiveId("apple_node_id", message.apple_node_id());
  if (!check.failed() && message.found() && message.waypoints().empty()) {
    check.fail("waypoints", "is empty although found is true");
  }
  if (!check.failed() && !message.found() && !message.waypoints().empty()) {
    check.fail("waypoints", "has " + std::to_string(message.waypoints().size()) + " points although found is false");
  }
  if (message.found()) {
    check.positiveId("start_node_id", message.start_node_id());
  }
  for (std::size_t i = 0; i < message.waypoints().size(); ++i) {
    check.point(at("waypoints", i), message.waypoints()[i]);
  }
  return std::move(check).result();
}

ValidationResult validate(const m::GraphDelta& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.positiveId("revision", message.revision());
  for (std::size_t i = 0; i < message.upserted_nodes().size(); ++i) {
    checkGraphNode(check, at("upserted_nodes", i), message.upserted_nodes()[i]);
  }
  for (std::size_t i = 0; i < message.removed_node_ids().size(); ++i) {
    check.positiveId(at("removed_node_ids", i), message.removed_node_ids()[i]);
  }
  for (std::size_t i = 0; i < message.added_edges().size(); ++i) {
    checkGraphEdge(check, at("added_edges", i), message.added_edges()[i]);
  }
  for (std::size_t i = 0; i < message.removed_edges().size(); ++i) {
    checkGraphEdge(check, at("removed_edges", i), message.removed_edges()[i]);
  }
  return std::move(check).result();
}

ValidationResult validate(const m::GraphSnapshot& message) {
  Checker check;
  check.time("stamp", message.stamp());
  std::set<std::uint64_t> ids;
  for (std::size_t i = 0; i < message.nodes().size() && !check.failed(); ++i) {
    const m::GraphNode& node = message.nodes()[i];
    checkGraphNode(check, at("nodes", i), node);
    if (!check.failed() && !ids.insert(node.id()).second) {
      check.fail(at("nodes", i) + ".id", std::to_string(node.id()) + " appears twice; node ids are unique");
    }
  }
  for (std::size_t i = 0; i < message.edges().size() && !check.failed(); ++i) {
    const m::GraphEdge& edge = message.edges()[i];
    checkGraphEdge(check, at("edges", i), edge);
    if (!check.failed() && ids.count(edge.from_id()) == 0) {
      check.fail(at("edges", i) + ".from_id", std::to_string(edge.from_id()) + " is not a node of the snapshot");
    }
    if (!check.failed() && ids.count(edge.to_id()) == 0) {
      check.fail(at("edges", i) + ".to_id", std::to_string(edge.to_id()) + " is not a node of the snapshot");
    }
  }
  return std::move(check).result();
}

ValidationResult validate(const m::FsmState& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.nonEmpty("state", message.state());
  return std::move(check).result();
}

ValidationResult validate(const m::Heartbeat& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.nonEmpty("process_name", message.process_name());
  check.positiveId("sequence_number", message.sequence_number());
  return std::move(check).result();
}

ValidationResult validate(const m::SimClock& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.inRange("real_time_factor", message.real_time_factor(), 0.0, 1e6, "");
  return std::move(check).result();
}

ValidationResult validate(const m::SimGroundTruth& message) {
  Checker check;
  check.time("stamp", message.stamp());
  for (std::size_t i = 0; i < message.apples().size() && !check.failed(); ++i) {
    const m::GroundTruthApple& a = message.apples()[i];
    const std::string f = at("apples", i);
    check.positiveId(f + ".id", a.id());
    check.point(f + ".position", a.position());
    check.inRange(f + ".diameter", a.diameter(), 0.0, kMaxAppleDiameter, "m", true);
    check.enumIn(f + ".state", a.state(), m::APPLE_TRUTH_STATE_HANGING, m::APPLE_TRUTH_STATE_DROPPED);
  }
  check.pose("search_base_pose", message.search_base_pose());
  check.pose("grasp_base_pose", message.grasp_base_pose());
  check.joints("search_joint_positions", message.search_joint_positions(), false);
  check.joints("grasp_joint_positions", message.grasp_joint_positions(), false);
  return std::move(check).result();
}

ValidationResult validate(const m::GripperCommand& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.arm("arm", message.arm());
  return std::move(check).result();
}

ValidationResult validate(const m::GripperState& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.arm("arm", message.arm());
  if (!check.failed() && message.holding() && !message.vacuum_on()) {
    check.fail("holding", "is true with vacuum_on false; a vacuum cup holds nothing without suction");
  }
  return std::move(check).result();
}

ValidationResult validate(const m::EmergencyStop& message) {
  Checker check;
  check.time("stamp", message.stamp());
  check.nonEmpty("source", message.source());
  return std::move(check).result();
}

}  // namespace coharvest::transport
