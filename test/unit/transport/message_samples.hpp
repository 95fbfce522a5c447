#pragma once

// Valid, deterministic sample messages of every type, shared by the unit and integration
// tests. Values come from a seeded generator so that every field carries a distinct,
// non-round number: a round trip that swaps, truncates or drops a field changes the value.

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "coharvest/transport/message_traits.hpp"

namespace coharvest::transport::testing {

namespace m = coharvest_msgs::msg;

class SampleFactory {
 public:
  explicit SampleFactory(std::uint32_t seed) : random_(seed) {}

  double real(double low, double high) { return std::uniform_real_distribution<double>(low, high)(random_); }
  float real32(float low, float high) { return std::uniform_real_distribution<float>(low, high)(random_); }
  std::uint64_t id() { return std::uniform_int_distribution<std::uint64_t>(1, 1'000'000'000'000ULL)(random_); }

  m::Time time() {
    m::Time t;
    t.sec(std::uniform_int_distribution<std::int32_t>(0, 2'000'000'000)(random_));
    t.nanosec(std::uniform_int_distribution<std::uint32_t>(0, 999'999'999)(random_));
    return t;
  }
  m::Point point() {
    m::Point p;
    p.x(real(-2, 2));
    p.y(real(-2, 2));
    p.z(real(0, 3));
    return p;
  }
  m::Pose pose() {
    m::Pose p;
    p.position(point());
    double q[4] = {real(-1, 1), real(-1, 1), real(-1, 1), real(-1, 1)};
    const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    m::Quaternion o;
    o.x(q[0] / n);
    o.y(q[1] / n);
    o.z(q[2] / n);
    o.w(q[3] / n);
    p.orientation(o);
    return p;
  }
  std::vector<double> joints() {
    std::vector<double> q(6);
    for (double& v : q) v = real(-3.1, 3.1);
    return q;
  }

  m::RgbdFrame rgbdFrame(std::uint32_t width = 64, std::uint32_t height = 48) {
    m::RgbdFrame f;
    f.stamp(time());
    f.sequence_number(id());
    f.camera_name("grasp_wrist");
    f.frame_id("camera_color_optical_frame");
    f.width(width);
    f.height(height);
    m::CameraIntrinsics k;
    k.fx(real(500, 700));
    k.fy(real(500, 700));
    k.cx(width / 2.0 + real(-2, 2));
    k.cy(height / 2.0 + real(-2, 2));
    f.intrinsics(k);
    std::vector<std::uint8_t> bgr(static_cast<std::size_t>(width) * height * 3);
    for (std::size_t i = 0; i < bgr.size(); ++i) bgr[i] = static_cast<std::uint8_t>((i * 7 + random_()) & 0xFF);
    f.bgr8(std::move(bgr));
    std::vector<std::uint16_t> depth(static_cast<std::size_t>(width) * height);
    for (auto& d : depth) d = static_cast<std::uint16_t>(300 + random_() % 1500);
    f.depth_mm(std::move(depth));
    f.joint_positions(joints());
    return f;
  }

  m::Detections detections() {
    m::Detections d;
    d.stamp(time());
    d.frame_sequence(id());
    d.camera_name("search_wrist");
    d.image_width(640);
    d.image_height(480);
    for (int i = 0; i < 3; ++i) {
      m::Detection box;
      box.x_min(real32(0, 300));
      box.y_min(real32(0, 200));
      box.x_max(box.x_min() + real32(10, 300));
      box.y_max(box.y_min() + real32(10, 200));
      box.score(real32(0.3f, 1.0f));
      box.class_id(0);
      d.detections().push_back(box);
    }
    return d;
  }

  m::AppleObservations appleObservations() {
    m::AppleObservations o;
    o.stamp(time());
    o.frame_sequence(id());
    o.observing_arm(m::ARM_ROLE_SEARCH);
    o.camera_pose(pose());
    for (int i = 0; i < 2; ++i) {
      m::AppleObservation a;
      a.position(point());
      a.diameter(real(0.06, 0.09));
      a.confidence(real32(0.5f, 1.0f));
      a.method(i == 0 ? m::LOCALIZATION_METHOD_DEPTH : m::LOCALIZATION_METHOD_PINHOLE);
      o.apples().push_back(a);
    }
    return o;
  }

  m::JointState jointState() {
    m::JointState s;
    s.stamp(time());
    s.arm(m::ARM_ROLE_GRASP);
    s.position(joints());
    s.velocity(joints());
    s.effort(joints());
    return s;
  }

  m::JointCommand jointCommand() {
    m::JointCommand c;
    c.stamp(time());
    c.arm(m::ARM_ROLE_GRASP);
    c.mode(m::JOINT_COMMAND_MODE_VELOCITY);
    c.values(joints());
    return c;
  }

  m::JointTrajectory jointTrajectory() {
    m::JointTrajectory t;
    t.stamp(time());
    t.arm(m::ARM_ROLE_SEARCH);
    t.command_id(id());
    double time_from_start = 0.0;
    for (int i = 0; i < 4; ++i) {
      m::JointTrajectoryPoint p;
      p.positions(joints());
      p.velocities(i == 0 ? std::vector<double>{} : joints());
      time_from_start += real(0.1, 0.5);
      p.time_from_start(time_from_start);
      t.points().push_back(p);
    }
    return t;
  }

  m::ArmCommand armCommand() {
    m::ArmCommand c;
    c.stamp(time());
    c.command_id(id());
    c.arm(m::ARM_ROLE_GRASP);
    c.type(m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP);
    c.waypoints({point(), point(), point()});
    c.target(point());
    c.target_diameter(real(0.06, 0.09));
    c.target_node_id(id());
    return c;
  }

  m::ArmStatus armStatus() {
    m::ArmStatus s;
    s.stamp(time());
    s.arm(m::ARM_ROLE_GRASP);
    s.state(m::ARM_STATE_IDLE);
    s.active_command_id(id());
    s.result(m::COMMAND_RESULT_FAILED);
    s.error_text("apple slipped out of the cup at 0.12 m");
    s.has_reached_location(true);
    s.reached_location(point());
    return s;
  }

  m::PathRequest pathRequest() {
    m::PathRequest r;
    r.stamp(time());
    r.request_id(id());
    r.apple_node_id(id());
    r.apple_position(point());
    r.subgraph_node_ids({id(), id()});
    r.subgraph_positions({point(), point()});
    return r;
  }

  m::PathProposal pathProposal() {
    m::PathProposal p;
    p.stamp(time());
    p.request_id(id());
    p.apple_node_id(id());
    p.found(true);
    p.start_node_id(id());
    p.waypoints({point(), point()});
    return p;
  }

  m::GraphNode graphNode(std::uint64_t node_id, m::GraphNodeType type) {
    m::GraphNode n;
    n.id(node_id);
    n.type(type);
    n.position(point());
    n.estimated_diameter(type == m::GRAPH_NODE_TYPE_GREEN_WAYPOINT ? 0.0 : real(0.06, 0.09));
    return n;
  }
  m::GraphEdge graphEdge(std::uint64_t from, std::uint64_t to, m::GraphEdgeType type) {
    m::GraphEdge e;
    e.from_id(from);
    e.to_id(to);
    e.type(type);
    e.weight(type == m::GRAPH_EDGE_TYPE_CONNECTIVITY ? real(0.05, 0.5) : 0.0);
    return e;
  }

  m::GraphDelta graphDelta() {
    m::GraphDelta d;
    d.stamp(time());
    d.revision(id());
    d.upserted_nodes({graphNode(7, m::GRAPH_NODE_TYPE_BLUE_APPLE), graphNode(8, m::GRAPH_NODE_TYPE_GREEN_WAYPOINT)});
    d.removed_node_ids({3});
    d.added_edges({graphEdge(8, 2, m::GRAPH_EDGE_TYPE_CONNECTIVITY)});
    d.removed_edges({graphEdge(2, 3, m::GRAPH_EDGE_TYPE_VISIBILITY)});
    return d;
  }

  m::GraphSnapshot graphSnapshot() {
    m::GraphSnapshot s;
    s.stamp(time());
    s.revision(id());
    s.nodes({graphNode(1, m::GRAPH_NODE_TYPE_GREEN_WAYPOINT), graphNode(2, m::GRAPH_NODE_TYPE_GREEN_WAYPOINT),
             graphNode(3, m::GRAPH_NODE_TYPE_RED_APPLE), graphNode(4, m::GRAPH_NODE_TYPE_BLUE_APPLE)});
    s.edges({graphEdge(1, 2, m::GRAPH_EDGE_TYPE_CONNECTIVITY), graphEdge(2, 3, m::GRAPH_EDGE_TYPE_VISIBILITY)});
    return s;
  }

  m::FsmState fsmState() {
    m::FsmState s;
    s.stamp(time());
    s.state("GRASP_ARM_APPROACH");
    s.previous_state("GRASP_ARM_TRAVEL");
    s.trigger("arrived_at_waypoint");
    s.transition_count(id());
    return s;
  }

  m::Heartbeat heartbeat() {
    m::Heartbeat h;
    h.stamp(time());
    h.process_name("coharvest_arm.grasp");
    h.pid(static_cast<std::uint32_t>(id() % 4'000'000));
    h.sequence_number(id());
    return h;
  }

  m::SimClock simClock() {
    m::SimClock c;
    c.stamp(time());
    c.real_time_factor(real(0.5, 4.0));
    c.paused(true);
    return c;
  }

  m::SimGroundTruth simGroundTruth() {
    m::SimGroundTruth g;
    g.stamp(time());
    for (int i = 0; i < 3; ++i) {
      m::GroundTruthApple a;
      a.id(id());
      a.position(point());
      a.diameter(real(0.06, 0.09));
      a.picked(i == 1);
      a.state(i == 1 ? m::APPLE_TRUTH_STATE_PICKED : m::APPLE_TRUTH_STATE_HANGING);
      a.reachable_by_grasp_arm(i != 2);
      g.apples().push_back(a);
    }
    g.search_base_pose(pose());
    g.grasp_base_pose(pose());
    g.search_joint_positions(joints());
    g.grasp_joint_positions(joints());
    g.grasp_collisions(1);
    return g;
  }

  m::GripperCommand gripperCommand() {
    m::GripperCommand c;
    c.stamp(time());
    c.arm(m::ARM_ROLE_GRASP);
    c.vacuum_on(true);
    return c;
  }

  m::GripperState gripperState() {
    m::GripperState g;
    g.stamp(time());
    g.arm(m::ARM_ROLE_GRASP);
    g.vacuum_on(true);
    g.holding(true);
    return g;
  }

  m::EmergencyStop emergencyStop() {
    m::EmergencyStop e;
    e.stamp(time());
    e.engaged(true);
    e.source("operator");
    e.reason("person in the row");
    return e;
  }

  /// A valid sample of any top-level message type.
  template <class Message>
  Message make();

 private:
  std::mt19937 random_;
};

template <>
inline m::RgbdFrame SampleFactory::make<m::RgbdFrame>() {
  return rgbdFrame();
}
template <>
inline m::Detections SampleFactory::make<m::Detections>() {
  return detections();
}
template <>
inline m::AppleObservations SampleFactory::make<m::AppleObservations>() {
  return appleObservations();
}
template <>
inline m::JointState SampleFactory::make<m::JointState>() {
  return jointState();
}
template <>
inline m::JointCommand SampleFactory::make<m::JointCommand>() {
  return jointCommand();
}
template <>
inline m::JointTrajectory SampleFactory::make<m::JointTrajectory>() {
  return jointTrajectory();
}
template <>
inline m::ArmCommand SampleFactory::make<m::ArmCommand>() {
  return armCommand();
}
template <>
inline m::ArmStatus SampleFactory::make<m::ArmStatus>() {
  return armStatus();
}
template <>
inline m::PathRequest SampleFactory::make<m::PathRequest>() {
  return pathRequest();
}
template <>
inline m::PathProposal SampleFactory::make<m::PathProposal>() {
  return pathProposal();
}
template <>
inline m::GraphDelta SampleFactory::make<m::GraphDelta>() {
  return graphDelta();
}
template <>
inline m::GraphSnapshot SampleFactory::make<m::GraphSnapshot>() {
  return graphSnapshot();
}
template <>
inline m::FsmState SampleFactory::make<m::FsmState>() {
  return fsmState();
}
template <>
inline m::Heartbeat SampleFactory::make<m::Heartbeat>() {
  return heartbeat();
}
template <>
inline m::SimClock SampleFactory::make<m::SimClock>() {
  return simClock();
}
template <>
inline m::SimGroundTruth SampleFactory::make<m::SimGroundTruth>() {
  return simGroundTruth();
}
template <>
inline m::GripperCommand SampleFactory::make<m::GripperCommand>() {
  return gripperCommand();
}
template <>
inline m::GripperState SampleFactory::make<m::GripperState>() {
  return gripperState();
}
template <>
inline m::EmergencyStop SampleFactory::make<m::EmergencyStop>() {
  return emergencyStop();
}

}  // namespace coharvest::transport::testing
