#pragma once

// Compile-time facts about every coharvest message type: its generated Fast DDS type support
// and the name it carries on the wire. Names follow ROS 2's DDS convention (the C++ type
// coharvest_msgs::msg::RgbdFrame is registered as "coharvest_msgs::msg::dds_::RgbdFrame_"), so
// that ROS 2 tools and other DDS implementations on the same domain see the same types.

#include <coharvest_msgs/msg/AppleObservations.h>
#include <coharvest_msgs/msg/AppleObservationsPubSubTypes.h>
#include <coharvest_msgs/msg/ArmCommand.h>
#include <coharvest_msgs/msg/ArmCommandPubSubTypes.h>
#include <coharvest_msgs/msg/ArmStatus.h>
#include <coharvest_msgs/msg/ArmStatusPubSubTypes.h>
#include <coharvest_msgs/msg/Detections.h>
#include <coharvest_msgs/msg/DetectionsPubSubTypes.h>
#include <coharvest_msgs/msg/EmergencyStop.h>
#include <coharvest_msgs/msg/EmergencyStopPubSubTypes.h>
#include <coharvest_msgs/msg/FsmState.h>
#include <coharvest_msgs/msg/FsmStatePubSubTypes.h>
#include <coharvest_msgs/msg/Graph.h>
#include <coharvest_msgs/msg/GraphPubSubTypes.h>
#include <coharvest_msgs/msg/Gripper.h>
#include <coharvest_msgs/msg/GripperPubSubTypes.h>
#include <coharvest_msgs/msg/Heartbeat.h>
#include <coharvest_msgs/msg/HeartbeatPubSubTypes.h>
#include <coharvest_msgs/msg/JointCommand.h>
#include <coharvest_msgs/msg/JointCommandPubSubTypes.h>
#include <coharvest_msgs/msg/JointState.h>
#include <coharvest_msgs/msg/JointStatePubSubTypes.h>
#include <coharvest_msgs/msg/JointTrajectory.h>
#include <coharvest_msgs/msg/JointTrajectoryPubSubTypes.h>
#include <coharvest_msgs/msg/PathPlanning.h>
#include <coharvest_msgs/msg/PathPlanningPubSubTypes.h>
#include <coharvest_msgs/msg/RgbdFrame.h>
#include <coharvest_msgs/msg/RgbdFramePubSubTypes.h>
#include <coharvest_msgs/msg/Simulation.h>
#include <coharvest_msgs/msg/SimulationPubSubTypes.h>
#include <chrono>
#include <string_view>

namespace coharvest::transport {

/// Specialized for every top-level message: `PubSubType` (the generated TopicDataType),
/// `kName` ("RgbdFrame") and `kDdsTypeName` ("coharvest_msgs::msg::dds_::RgbdFrame_").
template <class Message>
struct MessageTraits;

#define COHARVEST_DECLARE_MESSAGE(Name)                                                   \
  template <>                                                                             \
  struct MessageTraits<coharvest_msgs::msg::Name> {                                       \
    using PubSubType = coharvest_msgs::msg::Name##PubSubType;                             \
    static constexpr std::string_view kName = #Name;                                      \
    static constexpr std::string_view kDdsTypeName = "coharvest_msgs::msg::dds_::" #Name "_"; \
  }

COHARVEST_DECLARE_MESSAGE(RgbdFrame);
COHARVEST_DECLARE_MESSAGE(Detections);
COHARVEST_DECLARE_MESSAGE(AppleObservations);
COHARVEST_DECLARE_MESSAGE(JointState);
COHARVEST_DECLARE_MESSAGE(JointCommand);
COHARVEST_DECLARE_MESSAGE(JointTrajectory);
COHARVEST_DECLARE_MESSAGE(ArmCommand);
COHARVEST_DECLARE_MESSAGE(ArmStatus);
COHARVEST_DECLARE_MESSAGE(PathRequest);
COHARVEST_DECLARE_MESSAGE(PathProposal);
COHARVEST_DECLARE_MESSAGE(GraphDelta);
COHARVEST_DECLARE_MESSAGE(GraphSnapshot);
COHARVEST_DECLARE_MESSAGE(FsmState);
COHARVEST_DECLARE_MESSAGE(Heartbeat);
COHARVEST_DECLARE_MESSAGE(SimClock);
COHARVEST_DECLARE_MESSAGE(SimGroundTruth);
COHARVEST_DECLARE_MESSAGE(GripperCommand);
COHARVEST_DECLARE_MESSAGE(GripperState);
COHARVEST_DECLARE_MESSAGE(EmergencyStop);

#undef COHARVEST_DECLARE_MESSAGE

/// Calls `visitor.template operator()<Message>()` once per top-level message type, in a fixed
/// order; lets tools and tests cover every type without repeating the list.
template <class Visitor>
void forEachMessageType(Visitor&& visitor) {
  namespace m = coharvest_msgs::msg;
  visitor.template operator()<m::RgbdFrame>();
  visitor.template operator()<m::Detections>();
  visitor.template operator()<m::AppleObservations>();
  visitor.template operator()<m::JointState>();
  visitor.template operator()<m::JointCommand>();
  visitor.template operator()<m::JointTrajectory>();
  visitor.template operator()<m::ArmCommand>();
  visitor.template operator()<m::ArmStatus>();
  visitor.template operator()<m::PathRequest>();
  visitor.template operator()<m::PathProposal>();
  visitor.template operator()<m::GraphDelta>();
  visitor.template operator()<m::GraphSnapshot>();
  visitor.template operator()<m::FsmState>();
  visitor.template operator()<m::Heartbeat>();
  visitor.template operator()<m::SimClock>();
  visitor.template operator()<m::SimGroundTruth>();
  visitor.template operator()<m::GripperCommand>();
  visitor.template operator()<m::GripperState>();
  visitor.template operator()<m::EmergencyStop>();
}

/// Time since the clock's epoch as a message stamp. Throws std::invalid_argument for a
/// negative time or one past 2038 (the int32 seconds of ROS 2's Time).
[[nodiscard]] coharvest_msgs::msg::Time toMessageTime(std::chrono::nanoseconds since_epoch);

/// The inverse of toMessageTime.
[[nodiscard]] std::chrono::nanoseconds fromMessageTime(const coharvest_msgs::msg::Time& time);

}  // namespace coharvest::transport
