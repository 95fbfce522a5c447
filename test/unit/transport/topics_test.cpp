#include "coharvest/transport/topics.hpp"

#include <gtest/gtest.h>

#include <set>
#include <stdexcept>

namespace coharvest::transport {
namespace {

TEST(TopicsTest, NamesFollowRos2Convention) {
  EXPECT_EQ(topics::cameraRgbd(Arm::kGrasp), "rt/grasp/camera/rgbd");
  EXPECT_EQ(topics::jointStates(Arm::kSearch), "rt/search/joint_states");
  EXPECT_EQ(topics::armState(Arm::kGrasp), "rt/grasp/state");
  EXPECT_EQ(topics::pathProposal(), "rt/search/path_proposal");
  EXPECT_EQ(topics::graphSnapshot(), "rt/coordinator/graph_snapshot");
  EXPECT_EQ(topics::heartbeat("coordinator"), "rt/coordinator/heartbeat");
}

TEST(TopicsTest, EveryBuilderIsFoundWithItsTypeAndQos) {
  struct Expected {
    std::string topic;
    std::string_view type;
    QosClass qos;
  };
  const std::vector<Expected> expected{
      {topics::cameraRgbd(Arm::kSearch), "RgbdFrame", QosClass::kStream},
      {topics::detections(Arm::kGrasp), "Detections", QosClass::kStream},
      {topics::observations(Arm::kGrasp), "AppleObservations", QosClass::kReliable},
      {topics::jointStates(Arm::kGrasp), "JointState", QosClass::kStream},
      {topics::jointCommand(Arm::kSearch), "JointCommand", QosClass::kReliable},
      {topics::jointTrajectory(Arm::kSearch), "JointTrajectory", QosClass::kReliable},
      {topics::armCommand(Arm::kGrasp), "ArmCommand", QosClass::kReliable},
      {topics::armState(Arm::kSearch), "ArmStatus", QosClass::kReliable},
      {topics::pathRequest(), "PathRequest", QosClass::kReliable},
      {topics::pathProposal(), "PathProposal", QosClass::kReliable},
      {topics::graphDelta(), "GraphDelta", QosClass::kReliable},
      {topics::graphSnapshot(), "GraphSnapshot", QosClass::kLatched},
      {topics::fsmState(), "FsmState", QosClass::kReliable},
      {topics::heartbeat("sim"), "Heartbeat", QosClass::kHeartbeat},
      {topics::simClock(), "SimClock", QosClass::kStream},
      {topics::simGroundTruth(), "SimGroundTruth", QosClass::kStream},
      {topics::gripperCommand(Arm::kGrasp), "GripperCommand", QosClass::kReliable},
      {topics::gripperState(Arm::kSearch), "GripperState", QosClass::kStream},
      {topics::emergencyStop(), "EmergencyStop", QosClass::kReliable},
  };
  std::set<std::string_view> types;
  for (const Expected& e : expected) {
    const auto spec = findTopicSpec(e.topic);
    ASSERT_TRUE(spec.has_value()) << e.topic;
    EXPECT_EQ(spec->type_name, e.type) << e.topic;
    EXPECT_EQ(spec->qos, e.qos) << e.topic;
    types.insert(spec->type_name);
  }
  EXPECT_EQ(types.size(), knownTopics().size()) << "every known topic pattern has a builder";
}

TEST(TopicsTest, UnknownTopicsAreNotMatched) {
  EXPECT_FALSE(findTopicSpec("rt/left/camera/rgbd").has_value());
  EXPECT_FALSE(findTopicSpec("grasp/camera/rgbd").has_value());
  EXPECT_FALSE(findTopicSpec("rt/Bad-Name/heartbeat").has_value());
  EXPECT_FALSE(findTopicSpec("rt/coordinator/graph").has_value());
}

TEST(TopicsTest, HeartbeatRefusesProcessNamesThatAreNotOneSegment) {
  try {
    (void)topics::heartbeat("arm/grasp");
    FAIL() << "a name with '/' was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_STREQ(error.what(),
                 "topics::heartbeat: process name 'arm/grasp' must be non-empty and use only a-z, 0-9 and _");
  }
  EXPECT_THROW((void)topics::heartbeat(""), std::invalid_argument);
}

TEST(TopicsTest, QosClassNamesMatchTheXmlProfileNames) {
  EXPECT_EQ(qosClassName(QosClass::kStream), "stream");
  EXPECT_EQ(qosClassName(QosClass::kReliable), "reliable");
  EXPECT_EQ(qosClassName(QosClass::kLatched), "latched");
  EXPECT_EQ(qosClassName(QosClass::kHeartbeat), "heartbeat");
}

}  // namespace
}  // namespace coharvest::transport
