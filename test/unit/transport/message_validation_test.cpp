#include "coharvest/transport/message_validation.hpp"

#include <functional>
#include <limits>

#include <gtest/gtest.h>

#include "message_samples.hpp"

namespace coharvest::transport {
namespace {

namespace m = coharvest_msgs::msg;
using testing::SampleFactory;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

template <class Message>
class ValidSampleTest : public ::testing::Test {};

using AllMessages = ::testing::Types<m::RgbdFrame, m::Detections, m::AppleObservations, m::JointState, m::JointCommand,
                                     m::JointTrajectory, m::ArmCommand, m::ArmStatus, m::PathRequest, m::PathProposal,
                                     m::GraphDelta, m::GraphSnapshot, m::FsmState, m::Heartbeat, m::SimClock,
                                     m::SimGroundTruth, m::GripperCommand, m::GripperState, m::EmergencyStop>;
TYPED_TEST_SUITE(ValidSampleTest, AllMessages);

TYPED_TEST(ValidSampleTest, SampleFromFactoryIsAccepted) {
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    SampleFactory factory(seed);
    const ValidationResult result = validate(factory.make<TypeParam>());
    EXPECT_TRUE(result.ok()) << "seed " << seed << ": " << result.describe();
  }
}

TEST(DefaultMessageTest, MessagesWithRequiredFieldsRefuseTheirDefaults) {
  // A sender that forgot to fill a message in is caught. (An empty GraphSnapshot and a
  // stopped SimClock are legitimate, so those two are not listed.)
  EXPECT_EQ(validate(m::RgbdFrame()).field, "sequence_number");
  EXPECT_EQ(validate(m::Detections()).field, "camera_name");
  EXPECT_EQ(validate(m::AppleObservations()).field, "observing_arm");
  EXPECT_EQ(validate(m::JointState()).field, "arm");
  EXPECT_EQ(validate(m::JointCommand()).field, "arm");
  EXPECT_EQ(validate(m::JointTrajectory()).field, "arm");
  EXPECT_EQ(validate(m::ArmCommand()).field, "command_id");
  EXPECT_EQ(validate(m::ArmStatus()).field, "arm");
  EXPECT_EQ(validate(m::PathRequest()).field, "request_id");
  EXPECT_EQ(validate(m::PathProposal()).field, "request_id");
  EXPECT_EQ(validate(m::GraphDelta()).field, "revision");
  EXPECT_EQ(validate(m::FsmState()).field, "state");
  EXPECT_EQ(validate(m::Heartbeat()).field, "process_name");
  EXPECT_EQ(validate(m::SimGroundTruth()).field, "search_base_pose.orientation");
  EXPECT_EQ(validate(m::GripperCommand()).field, "arm");
  EXPECT_EQ(validate(m::EmergencyStop()).field, "source");
}

// One malformed message and the field and words its refusal must name.
struct MalformedCase {
  std::string name;
  std::function<ValidationResult(SampleFactory&)> make_and_validate;
  std::string field;
  std::string problem_contains;
};

void PrintTo(const MalformedCase& c, std::ostream* out) { *out << c.name; }

class MalformedMessageTest : public ::testing::TestWithParam<MalformedCase> {};

TEST_P(MalformedMessageTest, IsRefusedNamingTheField) {
  SampleFactory factory(42);
  const MalformedCase& c = GetParam();
  const ValidationResult result = c.make_and_validate(factory);
  ASSERT_FALSE(result.ok()) << c.name << " was accepted";
  EXPECT_EQ(result.field, c.field) << result.describe();
  EXPECT_NE(result.problem.find(c.problem_contains), std::string::npos) << result.describe();
}

template <class Message, class Mutate>
std::function<ValidationResult(SampleFactory&)> broken(Mutate mutate) {
  return [mutate](SampleFactory& factory) {
    Message message = factory.make<Message>();
    mutate(message);
    return validate(message);
  };
}

INSTANTIATE_TEST_SUITE_P(
    EveryRule, MalformedMessageTest,
    ::testing::Values(
        MalformedCase{"RgbdFrameColourShort", broken<m::RgbdFrame>([](auto& f) { f.bgr8().pop_back(); }), "bgr8",
                      "width*height*3 = 9216"},
        MalformedCase{"RgbdFrameDepthLong", broken<m::RgbdFrame>([](auto& f) { f.depth_mm().push_back(1); }),
                      "depth_mm", "width*height = 3072"},
        MalformedCase{"RgbdFrameWidthLiesAboutData", broken<m::RgbdFrame>([](auto& f) { f.width(65); }), "bgr8",
                      "has 9216 bytes"},
        MalformedCase{"RgbdFrameZeroHeight", broken<m::RgbdFrame>([](auto& f) { f.height(0); }), "height",
                      "is not in [1, 4096]"},
        MalformedCase{"RgbdFrameFiveJoints", broken<m::RgbdFrame>([](auto& f) { f.joint_positions().pop_back(); }),
                      "joint_positions", "has 5 values; a UR5 has 6 joints"},
        MalformedCase{"RgbdFrameNaNJoint", broken<m::RgbdFrame>([](auto& f) { f.joint_positions()[3] = kNaN; }),
                      "joint_positions[3]", "not a finite number"},
        MalformedCase{"RgbdFrameNegativeFocalLength", broken<m::RgbdFrame>([](auto& f) { f.intrinsics().fx(-1); }),
                      "intrinsics.fx", "is not in (0, 100000] px"},
        MalformedCase{"RgbdFramePrincipalPointOutside", broken<m::RgbdFrame>([](auto& f) { f.intrinsics().cy(49); }),
                      "intrinsics.cy", "is not in [0, 48] px"},
        MalformedCase{"RgbdFrameNoCameraName", broken<m::RgbdFrame>([](auto& f) { f.camera_name(""); }), "camera_name",
                      "is empty"},
        MalformedCase{"RgbdFrameBadNanoseconds", broken<m::RgbdFrame>([](auto& f) { f.stamp().nanosec(1000000000U); }),
                      "stamp.nanosec", "is not in [0, 999999999]"},
        MalformedCase{"DetectionsBoxPastEdge", broken<m::Detections>([](auto& d) { d.detections()[1].x_max(641.0f); }),
                      "detections[1].x_max", "px (x_min .. image_width)"},
        MalformedCase{"DetectionsInvertedBox",
                      broken<m::Detections>([](auto& d) { d.detections()[0].y_max(d.detections()[0].y_min() - 1); }),
                      "detections[0].y_max", "is not in"},
        MalformedCase{"DetectionsScoreAboveOne", broken<m::Detections>([](auto& d) { d.detections()[2].score(1.5f); }),
                      "detections[2].score", "is not in [0, 1]"},
        MalformedCase{"ObservationsUnknownArm",
                      broken<m::AppleObservations>([](auto& o) { o.observing_arm(static_cast<m::ArmRole>(7)); }),
                      "observing_arm", "7 is not a known value (valid: 1..2)"},
        MalformedCase{"ObservationsUnknownMethod", broken<m::AppleObservations>([](auto& o) {
                        o.apples()[1].method(static_cast<m::LocalizationMethod>(9));
                      }),
                      "apples[1].method", "9 is not a known value"},
        MalformedCase{"ObservationsZeroDiameter",
                      broken<m::AppleObservations>([](auto& o) { o.apples()[0].diameter(0); }), "apples[0].diameter",
                      "is not in (0, 0.5] m"},
        MalformedCase{"ObservationsInfinitePosition",
                      broken<m::AppleObservations>([](auto& o) { o.apples()[1].position().z(kInf); }),
                      "apples[1].position.z", "not a finite number"},
        MalformedCase{"ObservationsUnnormalizedPose",
                      broken<m::AppleObservations>([](auto& o) { o.camera_pose().orientation().w(2.0); }),
                      "camera_pose.orientation", "unit quaternion"},
        MalformedCase{"JointStateSevenJoints", broken<m::JointState>([](auto& s) { s.position().push_back(0.0); }),
                      "position", "has 7 values"},
        MalformedCase{"JointStateVelocityThreeValues", broken<m::JointState>([](auto& s) { s.velocity().resize(3); }),
                      "velocity", "(or leave it empty)"},
        MalformedCase{"JointCommandUnknownMode",
                      broken<m::JointCommand>([](auto& c) { c.mode(m::JOINT_COMMAND_MODE_UNSPECIFIED); }), "mode",
                      "0 is not a known value (valid: 1..2)"},
        MalformedCase{"JointTrajectoryTimeGoesBack",
                      broken<m::JointTrajectory>([](auto& traj) { traj.points()[2].time_from_start(0.0); }),
                      "points[2].time_from_start", "does not increase"},
        MalformedCase{"JointTrajectoryEmpty", broken<m::JointTrajectory>([](auto& traj) { traj.points().clear(); }),
                      "points", "at least one point"},
        MalformedCase{"ArmCommandNoId", broken<m::ArmCommand>([](auto& c) { c.command_id(0); }), "command_id",
                      "ids start at 1"},
        MalformedCase{"ArmCommandUnknownType",
                      broken<m::ArmCommand>([](auto& c) { c.type(static_cast<m::ArmCommandType>(8)); }), "type",
                      "8 is not a known value (valid: 1..7)"},
        MalformedCase{"ArmCommandMoveWithoutWaypoints", broken<m::ArmCommand>([](auto& c) {
                        c.type(m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS);
                        c.waypoints().clear();
                      }),
                      "waypoints", "needs at least one waypoint"},
        MalformedCase{"ArmCommandGraspWithoutDiameter", broken<m::ArmCommand>([](auto& c) { c.target_diameter(0); }),
                      "target_diameter", "(APPROACH_AND_GRASP)"},
        MalformedCase{"ArmCommandNaNWaypoint", broken<m::ArmCommand>([](auto& c) { c.waypoints()[2].x(kNaN); }),
                      "waypoints[2].x", "not a finite number"},
        MalformedCase{"ArmStatusFailureWithoutReason", broken<m::ArmStatus>([](auto& s) { s.error_text(""); }),
                      "error_text", "must say why"},
        MalformedCase{"ArmStatusUnknownState",
                      broken<m::ArmStatus>([](auto& s) { s.state(static_cast<m::ArmState>(4)); }), "state",
                      "4 is not a known value (valid: 1..3)"},
        MalformedCase{"PathRequestMismatchedSubgraph",
                      broken<m::PathRequest>([](auto& r) { r.subgraph_positions().pop_back(); }), "subgraph_positions",
                      "subgraph_node_ids has 2"},
        MalformedCase{"PathProposalFoundWithoutWaypoints",
                      broken<m::PathProposal>([](auto& p) { p.waypoints().clear(); }), "waypoints",
                      "although found is true"},
        MalformedCase{"GraphDeltaAppleWithoutSize",
                      broken<m::GraphDelta>([](auto& d) { d.upserted_nodes()[0].estimated_diameter(0); }),
                      "upserted_nodes[0].estimated_diameter", "is not in (0, 0.5] m"},
        MalformedCase{"GraphDeltaSelfLoop", broken<m::GraphDelta>([](auto& d) { d.added_edges()[0].to_id(8); }),
                      "added_edges[0].to_id", "an edge joins two nodes"},
        MalformedCase{"GraphSnapshotDuplicateNode", broken<m::GraphSnapshot>([](auto& s) { s.nodes()[3].id(1); }),
                      "nodes[3].id", "appears twice"},
        MalformedCase{"GraphSnapshotDanglingEdge", broken<m::GraphSnapshot>([](auto& s) { s.edges()[1].to_id(99); }),
                      "edges[1].to_id", "99 is not a node of the snapshot"},
        MalformedCase{"GraphSnapshotUnknownEdgeType",
                      broken<m::GraphSnapshot>([](auto& s) { s.edges()[0].type(static_cast<m::GraphEdgeType>(3)); }),
                      "edges[0].type", "3 is not a known value"},
        MalformedCase{"GraphSnapshotNegativeWeight",
                      broken<m::GraphSnapshot>([](auto& s) { s.edges()[0].weight(-0.1); }), "edges[0].weight",
                      "is negative"},
        MalformedCase{"FsmStateUnnamed", broken<m::FsmState>([](auto& s) { s.state(""); }), "state", "is empty"},
        MalformedCase{"HeartbeatNoProcess", broken<m::Heartbeat>([](auto& h) { h.process_name(""); }), "process_name",
                      "is empty"},
        MalformedCase{"SimClockNaNFactor", broken<m::SimClock>([](auto& c) { c.real_time_factor(kNaN); }),
                      "real_time_factor", "not a finite number"},
        MalformedCase{"SimGroundTruthFiveJoints",
                      broken<m::SimGroundTruth>([](auto& g) { g.grasp_joint_positions().pop_back(); }),
                      "grasp_joint_positions", "has 5 values"},
        MalformedCase{"SimGroundTruthNegativeTime", broken<m::SimGroundTruth>([](auto& g) { g.stamp().sec(-1); }),
                      "stamp.sec", "is negative"},
        MalformedCase{"SimGroundTruthUnknownAppleState", broken<m::SimGroundTruth>([](auto& g) {
                        g.apples()[0].state(static_cast<m::AppleTruthState>(9));
                      }),
                      "apples[0].state", "9 is not a known value"},
        MalformedCase{"ArmStatusNaNReachedLocation",
                      broken<m::ArmStatus>([](auto& s) { s.reached_location().y(kNaN); }), "reached_location.y",
                      "not a finite number"},
        MalformedCase{"ObservationsNaNViewpoint", broken<m::AppleObservations>([](auto& o) {
                        o.at_viewpoint(true);
                        o.viewpoint_position().x(kNaN);
                      }),
                      "viewpoint_position.x", "not a finite number"},
        MalformedCase{"ArmCommandVerifyWithoutDiameter", broken<m::ArmCommand>([](auto& c) {
                        c.type(m::ARM_COMMAND_TYPE_VERIFY_EMPTY);
                        c.target_diameter(0.0);
                      }),
                      "target_diameter", "VERIFY_EMPTY"},
        MalformedCase{"GripperCommandNoArm", broken<m::GripperCommand>([](auto& c) { c.arm(m::ARM_ROLE_UNSPECIFIED); }),
                      "arm", "0 is not a known value"},
        MalformedCase{"GripperHoldingWithoutVacuum", broken<m::GripperState>([](auto& g) { g.vacuum_on(false); }),
                      "holding", "without suction"},
        MalformedCase{"EmergencyStopAnonymous", broken<m::EmergencyStop>([](auto& e) { e.source(""); }), "source",
                      "is empty"}),
    [](const ::testing::TestParamInfo<MalformedCase>& param_info) { return param_info.param.name; });

TEST(ValidationResultTest, DescribeJoinsFieldAndProblem) {
  EXPECT_EQ(ValidationResult{}.describe(), "ok");
  EXPECT_EQ((ValidationResult{"apples[2].diameter", "0 is not in (0, 0.5] m"}).describe(),
            "apples[2].diameter: 0 is not in (0, 0.5] m");
}

}  // namespace
}  // namespace coharvest::transport
