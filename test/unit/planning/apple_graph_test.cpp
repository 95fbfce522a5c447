#include "coharvest/planning/apple_graph.hpp"

#include <algorithm>
#include <limits>
#include <random>
#include <stdexcept>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"

namespace coharvest::planning {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

// A 1 m ball around the world origin stands in for the Grasp arm's workspace.
WorkspacePredicate unitBall() { return SphericalShellWorkspace{Eigen::Vector3d::Zero(), 0.0, 1.0}.predicate(); }

AppleObservation seen(ObservingArm arm, const Eigen::Vector3d& location, double diameter = 0.08, double time = 1.0) {
  AppleObservation observation;
  observation.arm = arm;
  observation.location_world = location;
  observation.diameter_m = diameter;
  observation.time_s = time;
  return observation;
}

template <typename F>
std::string messageOf(F&& f) {
  try {
    f();
  } catch (const std::exception& error) {
    return error.what();
  }
  return "no exception";
}

TEST(SphericalShellWorkspace, ContainsTheShellOnly) {
  const SphericalShellWorkspace shell{Eigen::Vector3d(1.0, 0.0, 0.0), 0.2, 0.5};
  EXPECT_TRUE(shell.contains({1.3, 0.0, 0.0}));
  EXPECT_TRUE(shell.contains({1.0, 0.0, 0.5}));
  EXPECT_FALSE(shell.contains({1.1, 0.0, 0.0}));  // inside the inner radius
  EXPECT_FALSE(shell.contains({1.6, 0.0, 0.0}));  // beyond the reach
}

TEST(SphericalShellWorkspace, Ur5IsCentredOnTheShoulder) {
  const SphericalShellWorkspace shell = SphericalShellWorkspace::ur5({0.5, 0.0, 0.0});
  EXPECT_NEAR(shell.centre.z(), 0.089159, 1e-12);
  EXPECT_NEAR(shell.outer_radius_m, 0.85, 1e-12);
  EXPECT_TRUE(shell.contains({0.5 + 0.84, 0.0, 0.089159}));
  EXPECT_FALSE(shell.contains({0.5 + 0.86, 0.0, 0.089159}));
}

TEST(SphericalShellWorkspace, TipReachIsTheFarthestTheUr5CupGetsFromTheShoulder) {
  const core::UrInverseKinematics ik(core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf")), "base",
                                     "tcp");
  const double reach = SphericalShellWorkspace::farthestTipReach(ik);
  // Maximised independently from the UR5 DH table (shared/data/ur5/params.md) with the 0.16 m
  // cup on d6: 1.0846 m, elbow straight, wrist turned out.
  EXPECT_NEAR(reach, 1.0846, 0.001);
  // No configuration gets the tip farther, and random ones come close.
  std::mt19937 random(7);
  std::uniform_real_distribution<double> angle(-3.14159, 3.14159);
  const Eigen::Vector3d shoulder(0.0, 0.0, ik.dh().d1);
  double farthest_sampled = 0.0;
  for (int i = 0; i < 20000; ++i) {
    core::JointVector6 q;
    for (int j = 0; j < 6; ++j) q[j] = angle(random);
    farthest_sampled = std::max(farthest_sampled, (ik.forward(q).translation() - shoulder).norm());
  }
  EXPECT_LE(farthest_sampled, reach + 1e-9);
  EXPECT_GT(farthest_sampled, reach - 0.02);

  const SphericalShellWorkspace shell = SphericalShellWorkspace::ofTipReach(ik, {0.5, 0.0, 0.0}, 0.04);
  EXPECT_NEAR(shell.centre.z(), 0.089159, 1e-6);
  EXPECT_NEAR(shell.outer_radius_m, reach + 0.04, 1e-12);
  // An apple centre 1.10 m out (the cup on its skin 1.06 m out) is in; the flange-based shell
  // (0.85 + 0.16 m) left it out.
  EXPECT_TRUE(shell.contains({0.5 + 1.10, 0.0, 0.089159}));
  EXPECT_FALSE(shell.contains({0.5 + reach + 0.05, 0.0, 0.089159}));
  EXPECT_THAT(messageOf([&] { (void)SphericalShellWorkspace::ofTipReach(ik, Eigen::Vector3d::Zero(), -0.01); }),
              HasSubstr("beyond_tip_m"));
}

TEST(SphericalShellWorkspace, RejectsInvertedRadii) {
  const SphericalShellWorkspace shell{Eigen::Vector3d::Zero(), 0.5, 0.2};
  EXPECT_THAT(messageOf([&] { shell.validate(); }), HasSubstr("need 0 <= inner < outer"));
}

TEST(AppleGraph, RejectsAnEmptyWorkspaceAndABadConfig) {
  EXPECT_THAT(messageOf([] { AppleGraph graph{WorkspacePredicate{}}; }), HasSubstr("workspace predicate is empty"));
  AppleGraphConfig config;
  config.association_distance_m = -1.0;
  EXPECT_THAT(messageOf([&] { AppleGraph graph(unitBall(), config); }),
              HasSubstr("AppleGraphConfig.association_distance_m is -1"));
}

TEST(AppleGraph, GraspArmMovesAddGreenNodesChainedByConnectivityEdges) {
  AppleGraph graph(unitBall());
  const GraspArmMoveResult first = graph.graspArmMoved({0.1, 0.0, 0.0}, 0.0);
  const GraspArmMoveResult second = graph.graspArmMoved({0.1, 0.3, 0.4}, 1.0);
  ASSERT_TRUE(first.created);
  ASSERT_TRUE(second.created);
  EXPECT_EQ(graph.graspArmNode(), second.node);
  const GraphNode& node = graph.node(second.node);
  EXPECT_EQ(node.colour, NodeColour::kGreen);
  EXPECT_EQ(node.type, NodeType::kWaypoint);
  EXPECT_EQ(node.created_by, NodeCreator::kGraspArm);
  EXPECT_DOUBLE_EQ(node.created_at_s, 1.0);
  ASSERT_EQ(graph.edgeCount(), 1u);
  EXPECT_EQ(graph.edges()[0].type, EdgeType::kConnectivity);
  EXPECT_NEAR(graph.edges()[0].weight_m, 0.5, 1e-12);
  EXPECT_TRUE(graph.hasEdge(EdgeType::kConnectivity, second.node, first.node));  // undirected
}

TEST(AppleGraph, ReturningToAKnownWaypointReusesItWithoutDuplicateEdges) {
  AppleGraph graph(unitBall());
  const NodeId a = graph.graspArmMoved({0.1, 0.0, 0.0}, 0.0).node;
  const NodeId b = graph.graspArmMoved({0.4, 0.0, 0.0}, 1.0).node;
  const GraspArmMoveResult back = graph.graspArmMoved({0.105, 0.0, 0.0}, 2.0);
  EXPECT_FALSE(back.created);
  EXPECT_EQ(back.node, a);
  graph.graspArmMoved({0.4, 0.002, 0.0}, 3.0);
  EXPECT_EQ(graph.graspArmNode(), b);
  EXPECT_EQ(graph.nodeCount(), 2u);
  EXPECT_EQ(graph.edgeCount(), 1u);
}

TEST(AppleGraph, GraspArmObservationBeforeTheArmIsPlacedIsRefused) {
  AppleGraph graph(unitBall());
  EXPECT_THAT(messageOf([&] {
                graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.3, 0, 0}));
              }),
              HasSubstr("call graspArmMoved()"));
}

TEST(AppleGraph, GraspArmSeesANewAppleInsideItsWorkspace_RedNodeAndVisibilityEdge) {
  AppleGraph graph(unitBall());
  const NodeId viewpoint = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  const ObservationResult result =
      graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.3, 0.4, 0.0}, 0.08, 5.0));
  ASSERT_EQ(result.outcome, ObservationOutcome::kNewRedNode);
  const GraphNode& apple = graph.node(result.node);
  EXPECT_EQ(apple.colour, NodeColour::kRed);
  EXPECT_EQ(apple.type, NodeType::kApple);
  EXPECT_EQ(apple.created_by, NodeCreator::kGraspArm);
  EXPECT_DOUBLE_EQ(apple.created_at_s, 5.0);
  EXPECT_DOUBLE_EQ(apple.estimated_diameter_m, 0.08);
  ASSERT_EQ(graph.edgeCount(), 1u);
  const GraphEdge& edge = graph.edges()[0];
  EXPECT_EQ(edge.type, EdgeType::kVisibility);
  EXPECT_EQ(edge.from, viewpoint);
  EXPECT_EQ(edge.to, result.node);
  EXPECT_NEAR(edge.weight_m, 0.5, 1e-12);
  EXPECT_THAT(graph.loneNodes(), IsEmpty());
}

TEST(AppleGraph, ObservationsOutsideTheWorkspaceAreIgnoredForBothArms) {
  AppleGraph graph(unitBall());
  graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0);
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kGraspArm, {1.2, 0, 0})).outcome,
            ObservationOutcome::kOutsideWorkspace);
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kSearchArm, {0, 1.2, 0})).outcome,
            ObservationOutcome::kOutsideWorkspace);
  EXPECT_EQ(graph.nodeCount(), 1u);
}

TEST(AppleGraph, SearchArmOnlyObservationSpawnsALoneBlueNode) {
  AppleGraph graph(unitBall());
  graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0);
  const ObservationResult result = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.5, 0.0, 0.2}));
  ASSERT_EQ(result.outcome, ObservationOutcome::kNewBlueNode);
  EXPECT_EQ(graph.node(result.node).colour, NodeColour::kBlue);
  EXPECT_EQ(graph.node(result.node).created_by, NodeCreator::kSearchArm);
  EXPECT_THAT(graph.incidentEdges(result.node), IsEmpty());
  EXPECT_THAT(graph.loneNodes(), ElementsAre(result.node));
}

TEST(AppleGraph, RepeatedObservationsAreAssociatedByDistanceAndSize) {
  AppleGraph graph(unitBall());
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.5, 0.0, 0.0}, 0.08)).node;
  const ObservationResult again = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.52, 0.0, 0.0}, 0.09));
  EXPECT_EQ(again.outcome, ObservationOutcome::kUpdatedNode);
  EXPECT_EQ(again.node, apple);
  EXPECT_NEAR(graph.node(apple).location.x(), 0.51, 1e-12);
  EXPECT_NEAR(graph.node(apple).estimated_diameter_m, 0.085, 1e-12);
  EXPECT_EQ(graph.node(apple).observations, 2u);

  // 4.5 cm off (a partly hidden view of it): still the same apple, no second node to try again.
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.51, 0.045, 0.0}, 0.08)).node, apple);
  EXPECT_EQ(graph.node(apple).observations, 3u);
  // Too far away: a neighbouring apple (centres of two apples are a diameter apart).
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.58, 0.0, 0.0}, 0.08)).outcome,
            ObservationOutcome::kNewBlueNode);
  // Within the association distance but outside the apple's sphere (centre at (0.51, 0.015),
  // radius ~4.2 cm), and half its size: a small neighbour beside it.
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.51, -0.03, 0.0}, 0.04)).outcome,
            ObservationOutcome::kNewBlueNode);
  EXPECT_EQ(graph.nodeCount(), 3u);
  // Half its size but its centre 1 cm from the apple's: inside it, so the same fruit seen partly
  // (two fruit cannot overlap), however small it measured.
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.51, 0.025, 0.0}, 0.04)).node, apple);
  EXPECT_EQ(graph.node(apple).observations, 4u);
  EXPECT_EQ(graph.nodeCount(), 3u);
}

AppleObservation seenByPinhole(ObservingArm arm, const Eigen::Vector3d& location, const Eigen::Vector3d& camera,
                               double diameter = 0.08) {
  AppleObservation observation = seen(arm, location, diameter);
  observation.by_pinhole = true;
  observation.camera_world = camera;
  return observation;
}

// camera_faults at e146964: the Search arm's pinhole node for B lay 5.3 cm from the Grasp arm's
// view of it, mostly in range, and B got a second node.
TEST(AppleGraph, APinholeNodeReachesFurtherAlongItsRayOnlyAndADepthPlacementReplacesIt) {
  AppleGraph graph(unitBall());
  graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0);
  const Eigen::Vector3d search_camera(0.0, 0.0, 0.0);
  const NodeId apple =
      graph.integrateObservation(seenByPinhole(ObservingArm::kSearchArm, {0.6, 0.0, 0.0}, search_camera)).node;
  EXPECT_TRUE(graph.node(apple).placed_by_pinhole);
  EXPECT_EQ(graph.node(apple).pinhole_camera, search_camera);

  // 5.4 cm off, across the ray by 5.4 cm: as far as any other apple; a neighbour.
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.6, 0.054, 0.0}, 0.08)).outcome,
            ObservationOutcome::kNewRedNode);
  // 5.4 cm off, but 5.3 cm of it in range (0.35 x 0.6 m may be): the same apple, though its
  // measured 5 cm is 3 cm from the 8 cm the pinhole model assumed.
  const ObservationResult seen_by_depth =
      graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.547, -0.01, 0.0}, 0.05));
  EXPECT_EQ(seen_by_depth.outcome, ObservationOutcome::kBlueTurnedRed);
  EXPECT_EQ(seen_by_depth.node, apple);
  EXPECT_EQ(graph.nodeCount(), 3u);
  // The depth placement replaces the pinhole one rather than averaging with it.
  EXPECT_FALSE(graph.node(apple).placed_by_pinhole);
  EXPECT_EQ(graph.node(apple).location, Eigen::Vector3d(0.547, -0.01, 0.0));
  EXPECT_EQ(graph.node(apple).estimated_diameter_m, 0.05);
  EXPECT_EQ(graph.node(apple).observations, 1u);

  // A later pinhole look 7 cm deeper along its ray is the same apple and moves nothing.
  const ObservationResult pinhole_again =
      graph.integrateObservation(seenByPinhole(ObservingArm::kSearchArm, {0.617, -0.0113, 0.0}, search_camera));
  EXPECT_EQ(pinhole_again.outcome, ObservationOutcome::kUpdatedNode);
  EXPECT_EQ(pinhole_again.node, apple);
  EXPECT_EQ(graph.node(apple).location, Eigen::Vector3d(0.547, -0.01, 0.0));
  EXPECT_EQ(graph.node(apple).observations, 1u);
  // Now the node is depth-placed: a depth view 5.4 cm off in the same direction is another apple.
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.601, -0.0107, 0.0}, 0.05)).outcome,
            ObservationOutcome::kNewRedNode);
}

TEST(AppleGraph, OfTwoPinholeLooksTheNearerPlacesTheNode) {
  AppleGraph graph(unitBall());
  const NodeId apple =
      graph.integrateObservation(seenByPinhole(ObservingArm::kSearchArm, {0.6, 0.0, 0.0}, {0.0, 0.0, 0.0})).node;
  EXPECT_EQ(graph.integrateObservation(seenByPinhole(ObservingArm::kSearchArm, {0.56, 0.005, 0.0}, {0.3, 0.0, 0.0}))
                .node,
            apple);
  EXPECT_EQ(graph.node(apple).location, Eigen::Vector3d(0.56, 0.005, 0.0));
  EXPECT_EQ(graph.node(apple).pinhole_camera, Eigen::Vector3d(0.3, 0.0, 0.0));
  EXPECT_EQ(graph.node(apple).observations, 2u);
  // A farther look, 8 cm deeper along its own ray: associated, but it does not move the node.
  EXPECT_EQ(graph.integrateObservation(seenByPinhole(ObservingArm::kSearchArm, {0.64, 0.0, 0.0}, {0.0, 0.0, 0.0}))
                .node,
            apple);
  EXPECT_EQ(graph.node(apple).location, Eigen::Vector3d(0.56, 0.005, 0.0));
  EXPECT_EQ(graph.node(apple).observations, 3u);
  EXPECT_TRUE(graph.node(apple).placed_by_pinhole);
  EXPECT_EQ(graph.nodeCount(), 1u);
}

TEST(AppleGraph, APinholeObservationNeedsTheCameraItWasMadeFrom) {
  AppleGraph graph(unitBall());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(messageOf([&] {
                graph.integrateObservation(seenByPinhole(ObservingArm::kSearchArm, {0.5, 0.0, 0.0}, {nan, 0.0, 0.0}));
              }),
              HasSubstr("camera_world"));
  EXPECT_THAT(messageOf([&] {
                graph.integrateObservation(seenByPinhole(ObservingArm::kSearchArm, {0.5, 0.0, 0.0}, {0.5, 0.0, 0.0}));
              }),
              HasSubstr("camera_pose"));
  EXPECT_EQ(graph.nodeCount(), 0u);
  AppleGraphConfig config;
  config.pinhole_range_share = 1.5;
  EXPECT_THAT(messageOf([&] { (void)AppleGraph(unitBall(), config); }), HasSubstr("pinhole_range_share"));
}

TEST(AppleGraph, RejectsAnImplausibleDiameter) {
  AppleGraph graph(unitBall());
  EXPECT_THAT(messageOf([&] {
                graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.5, 0, 0}, 0.0));
              }),
              HasSubstr("diameter_m is 0; it must lie in (0, 0.3] m"));
}

TEST(AppleGraph, GraspArmSeeingABlueNodeTurnsItRedWithAVisibilityEdge) {
  AppleGraph graph(unitBall());
  graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0);
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.5, 0.0, 0.0})).node;
  const NodeId viewpoint = graph.graspArmMoved({0.2, 0.0, 0.0}, 2.0).node;
  const ObservationResult result = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.51, 0.0, 0.0}));
  EXPECT_EQ(result.outcome, ObservationOutcome::kBlueTurnedRed);
  EXPECT_EQ(result.node, apple);
  EXPECT_EQ(graph.node(apple).colour, NodeColour::kRed);
  EXPECT_TRUE(graph.hasEdge(EdgeType::kVisibility, viewpoint, apple));
  EXPECT_THAT(graph.loneNodes(), IsEmpty());
}

TEST(AppleGraph, SearchArmSeeingARedNodeOnlyUpdatesIt) {
  AppleGraph graph(unitBall());
  graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0);
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.5, 0.0, 0.0})).node;
  const ObservationResult result = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.5, 0.01, 0.0}));
  EXPECT_EQ(result.outcome, ObservationOutcome::kUpdatedNode);
  EXPECT_EQ(graph.node(apple).colour, NodeColour::kRed);
  EXPECT_EQ(graph.edgeCount(), 1u);
}

TEST(AppleGraph, ARedNodeKeepsOneVisibilityEdgeFromItsClosestViewpoint) {
  AppleGraph graph(unitBall());
  const NodeId far = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.6, 0.0, 0.0})).node;
  const NodeId near = graph.graspArmMoved({0.4, 0.0, 0.0}, 1.0).node;
  graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.6, 0.0, 0.0}));
  EXPECT_TRUE(graph.hasEdge(EdgeType::kVisibility, near, apple));
  EXPECT_FALSE(graph.hasEdge(EdgeType::kVisibility, far, apple));
  // Seen again from farther away: the closer view stays.
  graph.graspArmMoved({0.0, 0.1, 0.0}, 2.0);
  graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.6, 0.0, 0.0}));
  EXPECT_TRUE(graph.hasEdge(EdgeType::kVisibility, near, apple));
  int visibility = 0;
  for (const GraphEdge& edge : graph.edges()) {
    visibility += edge.type == EdgeType::kVisibility ? 1 : 0;
  }
  EXPECT_EQ(visibility, 1);
  EXPECT_THAT(graph.incidentEdges(far), ::testing::SizeIs(1));  // its connectivity edge only
}

TEST(AppleGraph, AVerifiedEmptyAppleBecomesAGreenWaypointConnectedToItsViewpoint) {
  AppleGraph graph(unitBall());
  const NodeId viewpoint = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.5, 0.0, 0.0}, 0.07)).node;
  graph.markVerifiedEmpty(apple);
  const GraphNode& node = graph.node(apple);
  EXPECT_EQ(node.colour, NodeColour::kGreen);
  EXPECT_EQ(node.type, NodeType::kWaypoint);
  EXPECT_TRUE(node.verified_empty);
  EXPECT_DOUBLE_EQ(node.location.x(), 0.5);
  EXPECT_DOUBLE_EQ(node.estimated_diameter_m, 0.07);
  EXPECT_TRUE(graph.hasEdge(EdgeType::kConnectivity, viewpoint, apple));
  EXPECT_FALSE(graph.hasEdge(EdgeType::kVisibility, viewpoint, apple));
  const GraphPath path = graph.shortestPath(apple);
  ASSERT_EQ(path.status, PathStatus::kFound);
  EXPECT_EQ(path.final_hop, FinalHop::kConnectivity);
  EXPECT_THAT(path.nodes, ElementsAre(viewpoint, apple));
}

TEST(AppleGraph, VerifiedEmptyApproachedFromAnotherWaypointConnectsThatOne) {
  AppleGraph graph(unitBall());
  const NodeId viewpoint = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.5, 0.0, 0.0})).node;
  const NodeId other = graph.graspArmMoved({0.3, 0.2, 0.0}, 1.0).node;
  graph.markVerifiedEmpty(apple, other);
  EXPECT_TRUE(graph.hasEdge(EdgeType::kConnectivity, other, apple));
  EXPECT_FALSE(graph.hasEdge(EdgeType::kConnectivity, viewpoint, apple));
  EXPECT_THAT(graph.incidentEdges(viewpoint), ::testing::SizeIs(1));
}

TEST(AppleGraph, OnlyRedNodesCanBeVerifiedEmpty) {
  AppleGraph graph(unitBall());
  graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0);
  const NodeId blue = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.5, 0.0, 0.0})).node;
  EXPECT_THAT(messageOf([&] { graph.markVerifiedEmpty(blue); }), HasSubstr("is blue, not red"));
}

TEST(AppleGraph, DetectionsAtAVerifiedEmptyPlaceAreSuppressed) {
  AppleGraph graph(unitBall());
  graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0);
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.5, 0.0, 0.0})).node;
  graph.markVerifiedEmpty(apple);
  const ObservationResult again = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.51, 0.0, 0.0}));
  EXPECT_EQ(again.outcome, ObservationOutcome::kSuppressed);
  EXPECT_EQ(again.node, apple);
  EXPECT_EQ(graph.nodeCount(), 2u);
  // A pinhole look 6 cm deeper along its ray is that place too; a depth one there is not.
  EXPECT_EQ(graph.integrateObservation(seenByPinhole(ObservingArm::kGraspArm, {0.56, 0.0, 0.0}, {0.0, 0.0, 0.0}))
                .outcome,
            ObservationOutcome::kSuppressed);
  EXPECT_EQ(graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.56, 0.0, 0.0})).outcome,
            ObservationOutcome::kNewRedNode);
}

struct ProposalFixture : ::testing::Test {
  AppleGraph graph{unitBall()};
  NodeId start = kNoNode;
  NodeId blue = kNoNode;
  void SetUp() override {
    start = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
    blue = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.6, 0.3, 0.0})).node;
  }
};

TEST_F(ProposalFixture, AConnectedProposalAddsPlannerWaypointsAndLinksTheBlueNode) {
  const ProposalResult result =
      graph.connectProposedPath(start, blue, {{0.0, 0.0, 0.0}, {0.3, 0.3, 0.0}, {0.5, 0.3, 0.0}}, 7.0);
  ASSERT_EQ(result.status, ProposalStatus::kConnected) << result.reason;
  ASSERT_EQ(result.waypoints.size(), 2u);  // the first point is the start node itself
  EXPECT_EQ(graph.node(result.waypoints[0]).created_by, NodeCreator::kPlanner);
  EXPECT_EQ(graph.node(result.waypoints[0]).colour, NodeColour::kGreen);
  EXPECT_TRUE(graph.hasEdge(EdgeType::kConnectivity, start, result.waypoints[0]));
  EXPECT_TRUE(graph.hasEdge(EdgeType::kConnectivity, result.waypoints[0], result.waypoints[1]));
  EXPECT_EQ(graph.node(blue).colour, NodeColour::kBlue);
  EXPECT_EQ(graph.node(blue).proposed_approach, result.waypoints[1]);
  EXPECT_THAT(graph.loneNodes(), IsEmpty());

  const GraphPath path = graph.shortestPath(blue);
  ASSERT_EQ(path.status, PathStatus::kFound);
  EXPECT_EQ(path.final_hop, FinalHop::kProposedApproach);
  EXPECT_THAT(path.nodes, ElementsAre(start, result.waypoints[0], result.waypoints[1], blue));
  EXPECT_NEAR(path.length_m, std::sqrt(0.18) + 0.2 + 0.1, 1e-12);
}

TEST_F(ProposalFixture, ProposalsAreRejectedWithAReasonAndAddNothing) {
  EXPECT_THAT(graph.connectProposedPath(start, blue, {{0.2, 0.3, 0.0}}, 1.0).reason,
              HasSubstr("ends 0.4 m from the apple; at most 0.3 m allowed"));
  EXPECT_THAT(graph.connectProposedPath(start, blue, {{0.0, 1.2, 0.0}, {0.5, 0.3, 0.0}}, 1.0).reason,
              HasSubstr("waypoint 0 lies outside"));
  EXPECT_THAT(graph.connectProposedPath(start, start, {{0.5, 0.3, 0.0}}, 1.0).reason, HasSubstr("not a blue apple"));
  EXPECT_THAT(graph.connectProposedPath(blue, blue, {{0.5, 0.3, 0.0}}, 1.0).reason,
              HasSubstr("not in the Grasp arm's connected subgraph"));
  EXPECT_EQ(graph.nodeCount(), 2u);
  EXPECT_EQ(graph.edgeCount(), 0u);
  EXPECT_THAT(messageOf([&] {
                static_cast<void>(graph.connectProposedPath(start, 99, {{0.5, 0.3, 0.0}}, 1.0));
              }),
              HasSubstr("node id 99 does not exist (valid: 0..1)"));
}

// A quadrilateral with a long and a short route from a, where the arm stands, to d.
struct Quadrilateral {
  AppleGraph graph{unitBall()};
  NodeId a = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  NodeId b = graph.graspArmMoved({0.4, 0.0, 0.0}, 1.0).node;
  NodeId d = graph.graspArmMoved({0.4, 0.1, 0.0}, 2.0).node;
  NodeId c = graph.graspArmMoved({0.1, 0.1, 0.0}, 3.0).node;
  NodeId back_at_a = graph.graspArmMoved({0.0, 0.0, 0.0}, 4.0).node;
};

TEST(AppleGraph, DijkstraTakesTheShorterOfTwoRoutes) {
  Quadrilateral q;
  AppleGraph& graph = q.graph;
  const NodeId a = q.a, b = q.b, c = q.c, d = q.d;
  ASSERT_EQ(graph.graspArmNode(), a);
  const GraphPath to_d = graph.shortestPath(d);
  ASSERT_EQ(to_d.status, PathStatus::kFound);
  EXPECT_THAT(to_d.nodes, ElementsAre(a, c, d));  // 0.441 m, not a-b-d at 0.5 m
  EXPECT_NEAR(to_d.length_m, std::sqrt(0.02) + 0.3, 1e-12);
  const GraphPath to_b = graph.shortestPath(b);
  EXPECT_THAT(to_b.nodes, ElementsAre(a, b));
}

TEST(AppleGraph, DijkstraGoesRoundTheLegsAFilterRefuses) {
  Quadrilateral q;
  const AppleGraph& graph = q.graph;
  const NodeId a = q.a, b = q.b, c = q.c, d = q.d;
  ASSERT_EQ(q.back_at_a, a);
  // c has no free pose any more: the long way, through b.
  const GraphPath round_c = graph.shortestPath(d, [&](NodeId, NodeId to) { return to != c; });
  ASSERT_EQ(round_c.status, PathStatus::kFound);
  EXPECT_THAT(round_c.nodes, ElementsAre(a, b, d));
  EXPECT_NEAR(round_c.length_m, 0.5, 1e-12);
  // Both ways refused: unreachable, and the unfiltered query is as before.
  const GraphPath none = graph.shortestPath(d, [&](NodeId, NodeId to) { return to != c && to != b; });
  EXPECT_EQ(none.status, PathStatus::kUnreachable);
  EXPECT_THAT(graph.shortestPath(d).nodes, ElementsAre(a, c, d));
}

TEST(AppleGraph, DijkstraReachesARedAppleThroughItsVisibilityEdge) {
  AppleGraph graph(unitBall());
  const NodeId a = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  const NodeId b = graph.graspArmMoved({0.3, 0.0, 0.0}, 1.0).node;
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.3, 0.4, 0.0})).node;
  graph.graspArmMoved({0.0, 0.0, 0.0}, 2.0);
  const GraphPath path = graph.shortestPath(apple);
  ASSERT_EQ(path.status, PathStatus::kFound);
  EXPECT_EQ(path.final_hop, FinalHop::kVisibility);
  EXPECT_THAT(path.nodes, ElementsAre(a, b, apple));
  EXPECT_NEAR(path.length_m, 0.7, 1e-12);
}

TEST(AppleGraph, DijkstraNeverReachesALoneBlueNodeOrAnotherComponent) {
  AppleGraph graph(unitBall());
  graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0);
  const NodeId blue = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.1, 0.0, 0.0})).node;
  EXPECT_EQ(graph.shortestPath(blue).status, PathStatus::kUnreachable);
  EXPECT_THAT(graph.shortestPath(blue).nodes, IsEmpty());

  // A green node of another component, reachable only if a path could run through apple nodes.
  std::vector<GraphNode> nodes = graph.nodes();
  GraphNode island;
  island.id = 2;
  island.location = {0.2, 0.0, 0.0};
  nodes.push_back(island);
  const AppleGraph split = AppleGraph::fromParts(unitBall(), {}, nodes, {}, graph.graspArmNode());
  EXPECT_EQ(split.shortestPath(2).status, PathStatus::kUnreachable);
  EXPECT_THAT(split.graspArmSubgraph().green, ElementsAre(0u));
}

TEST(AppleGraph, DijkstraBeforeTheGraspArmIsPlacedAndForUnknownIds) {
  AppleGraph graph(unitBall());
  const NodeId blue = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.1, 0.0, 0.0})).node;
  EXPECT_EQ(graph.shortestPath(blue).status, PathStatus::kNoGraspArmNode);
  EXPECT_THAT(messageOf([&] { static_cast<void>(graph.shortestPath(7)); }),
              HasSubstr("node id 7 does not exist (valid: 0..0)"));
}

TEST(AppleGraph, DijkstraSeesEveryMutationMadeAfterAnEarlierQuery) {
  AppleGraph graph(unitBall());
  // A square walked a -> b -> c -> d: from d the only way back to a is all the way round.
  const NodeId a = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  const NodeId b = graph.graspArmMoved({0.3, 0.0, 0.0}, 1.0).node;
  const NodeId c = graph.graspArmMoved({0.3, 0.3, 0.0}, 2.0).node;
  const NodeId d = graph.graspArmMoved({0.0, 0.3, 0.0}, 3.0).node;
  EXPECT_THAT(graph.shortestPath(a).nodes, ElementsAre(d, c, b, a));

  // Closing the square adds edge d-a: the next query must take it, not the cached long way.
  graph.graspArmMoved({0.0, 0.0, 0.0}, 4.0);
  ASSERT_EQ(graph.graspArmNode(), a);
  const GraphPath closed = graph.shortestPath(d);
  EXPECT_THAT(closed.nodes, ElementsAre(a, d));
  EXPECT_NEAR(closed.length_m, 0.3, 1e-12);

  // A node added after a query (no connectivity yet), then converted to a waypoint.
  const NodeId apple = graph.integrateObservation(seen(ObservingArm::kGraspArm, {-0.2, 0.0, 0.0})).node;
  EXPECT_THAT(graph.shortestPath(apple).nodes, ElementsAre(a, apple));
  graph.markVerifiedEmpty(apple);
  const GraphPath through_empty = graph.shortestPath(apple);
  ASSERT_EQ(through_empty.status, PathStatus::kFound);
  EXPECT_EQ(through_empty.final_hop, FinalHop::kConnectivity);
  EXPECT_THAT(through_empty.nodes, ElementsAre(a, apple));
  graph.graspArmMoved({-0.2, 0.0, 0.0}, 5.0);  // the arm now stands on the converted node
  EXPECT_THAT(graph.shortestPath(c).nodes, ElementsAre(apple, a, b, c));

  // A proposed path's waypoints, added after all those queries, are walkable at once.
  const NodeId blue = graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.0, -0.5, 0.0})).node;
  EXPECT_EQ(graph.shortestPath(blue).status, PathStatus::kUnreachable);
  const ProposalResult proposal = graph.connectProposedPath(a, blue, {{0.0, -0.2, 0.0}, {0.0, -0.4, 0.0}}, 6.0);
  ASSERT_EQ(proposal.status, ProposalStatus::kConnected) << proposal.reason;
  const GraphPath to_blue = graph.shortestPath(blue);
  ASSERT_EQ(to_blue.status, PathStatus::kFound);
  EXPECT_THAT(to_blue.nodes, ElementsAre(apple, a, proposal.waypoints[0], proposal.waypoints[1], blue));
  EXPECT_NEAR(to_blue.length_m, 0.2 + 0.4 + 0.1, 1e-12);
}

TEST(AppleGraph, ACopyAnswersForItsOwnEdgesAfterEitherIsChanged) {
  AppleGraph original(unitBall());
  const NodeId a = original.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  const NodeId b = original.graspArmMoved({0.3, 0.0, 0.0}, 1.0).node;
  const NodeId c = original.graspArmMoved({0.3, 0.3, 0.0}, 2.0).node;
  ASSERT_EQ(original.shortestPath(a).nodes.size(), 3u);  // c, b, a: builds the original's index
  AppleGraph copy = original;
  copy.graspArmMoved({0.0, 0.0, 0.0}, 3.0);  // the copy gains edge c-a and stands at a
  EXPECT_THAT(copy.shortestPath(c).nodes, ElementsAre(a, c));
  EXPECT_THAT(original.shortestPath(a).nodes, ElementsAre(c, b, a));
  original = copy;
  EXPECT_THAT(original.shortestPath(c).nodes, ElementsAre(a, c));
}

// Plain O(n^2) Dijkstra over GraphEdge lists, written from the definition: the distance of
// every node from `start` through ConnectivityEdges only.
std::vector<double> ReferenceDijkstra(const AppleGraph& graph, NodeId start) {
  const double infinity = std::numeric_limits<double>::infinity();
  std::vector<double> distance(graph.nodeCount(), infinity);
  std::vector<bool> settled(graph.nodeCount(), false);
  distance[start] = 0.0;
  while (true) {
    NodeId best = kNoNode;
    for (NodeId id = 0; id < graph.nodeCount(); ++id) {
      if (!settled[id] && distance[id] < infinity && (best == kNoNode || distance[id] < distance[best])) {
        best = id;
      }
    }
    if (best == kNoNode) {
      return distance;
    }
    settled[best] = true;
    for (const GraphEdge& edge : graph.edges()) {
      if (edge.type != EdgeType::kConnectivity || (edge.from != best && edge.to != best)) {
        continue;
      }
      const NodeId other = edge.from == best ? edge.to : edge.from;
      distance[other] = std::min(distance[other], distance[best] + edge.weight_m);
    }
  }
}

// Random waypoints joined to random near neighbours, red apples seen from random waypoints,
// blue apples with and without a proposed approach. `twin` adds a waypoint 10 um from another:
// an edge that short makes the shortest path fall back from distance buckets to the heap.
AppleGraph randomGraph(std::uint32_t seed, bool twin) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> coordinate(-0.5, 0.5);
  std::uniform_int_distribution<int> kind(0, 9);
  const int count = 300;
  std::vector<GraphNode> nodes;
  std::vector<NodeId> green;
  for (int i = 0; i < count; ++i) {
    GraphNode node;
    node.id = static_cast<NodeId>(i);
    node.location = {coordinate(random), coordinate(random), coordinate(random)};
    if (twin && i == 1) {
      node.location = nodes[0].location + Eigen::Vector3d(1e-5, 0.0, 0.0);
    }
    const int k = kind(random);
    if (i > 1 && k == 0) {
      node.type = NodeType::kApple;
      node.colour = NodeColour::kRed;
    } else if (i > 1 && k == 1) {
      node.type = NodeType::kApple;
      node.colour = NodeColour::kBlue;
    } else {
      green.push_back(node.id);
    }
    nodes.push_back(node);
  }
  std::vector<GraphEdge> edges;
  std::vector<std::pair<NodeId, NodeId>> joined;
  const auto join = [&](EdgeType type, NodeId from, NodeId to) {
    const std::pair<NodeId, NodeId> key{std::min(from, to), std::max(from, to)};
    if (from == to || std::find(joined.begin(), joined.end(), key) != joined.end()) {
      return;
    }
    joined.push_back(key);
    GraphEdge edge;
    edge.type = type;
    edge.from = from;
    edge.to = to;
    edges.push_back(edge);
  };
  if (twin) {
    join(EdgeType::kConnectivity, 0, 1);
  }
  std::uniform_int_distribution<std::size_t> pick(0, green.size() - 1);
  for (const NodeId from : green) {
    // Joined to the nearest of a few random waypoints: short edges of one scale, as on scans.
    for (int e = 0; e < 2; ++e) {
      NodeId best = kNoNode;
      for (int tries = 0; tries < 12; ++tries) {
        const NodeId to = green[pick(random)];
        if (to != from && (best == kNoNode || (nodes[to].location - nodes[from].location).norm() <
                                                   (nodes[best].location - nodes[from].location).norm())) {
          best = to;
        }
      }
      join(EdgeType::kConnectivity, from, best);
    }
  }
  for (GraphNode& node : nodes) {
    if (node.colour == NodeColour::kRed) {
      join(EdgeType::kVisibility, green[pick(random)], node.id);
    } else if (node.colour == NodeColour::kBlue && node.id % 2 == 0) {
      node.proposed_approach = green[pick(random)];
    }
  }
  return AppleGraph::fromParts([](const Eigen::Vector3d&) { return true; }, {}, std::move(nodes), edges, green[0]);
}

// The green node a target is entered from and the length of that last hop, per the semantics.
std::pair<NodeId, double> entryOf(const AppleGraph& graph, NodeId target) {
  const GraphNode& goal = graph.node(target);
  if (goal.colour == NodeColour::kGreen) {
    return {target, 0.0};
  }
  if (goal.colour == NodeColour::kBlue) {
    if (goal.proposed_approach == kNoNode) {
      return {kNoNode, 0.0};
    }
    return {goal.proposed_approach, (graph.node(goal.proposed_approach).location - goal.location).norm()};
  }
  for (const GraphEdge& edge : graph.edges()) {
    if (edge.type == EdgeType::kVisibility && edge.to == target) {
      return {edge.from, edge.weight_m};
    }
  }
  return {kNoNode, 0.0};
}

TEST(AppleGraph, DijkstraLengthsMatchAReferenceDijkstraOnRandomGraphs) {
  for (const bool twin : {false, true}) {
    for (const std::uint32_t seed : {1u, 2u, 3u, 4u}) {
      SCOPED_TRACE("seed " + std::to_string(seed) + (twin ? " with a 10 um edge" : ""));
      const AppleGraph graph = randomGraph(seed, twin);
      const std::vector<double> reference = ReferenceDijkstra(graph, graph.graspArmNode());
      int found = 0;
      for (NodeId target = 0; target < graph.nodeCount(); ++target) {
        const auto [entry, last_hop] = entryOf(graph, target);
        const GraphPath path = graph.shortestPath(target);
        if (entry == kNoNode || reference[entry] == std::numeric_limits<double>::infinity()) {
          EXPECT_EQ(path.status, PathStatus::kUnreachable) << "target " << target;
          continue;
        }
        ++found;
        ASSERT_EQ(path.status, PathStatus::kFound) << "target " << target;
        EXPECT_EQ(path.length_m, reference[entry] + last_hop) << "target " << target;
        // The path itself: from the arm, along ConnectivityEdges between green nodes only.
        ASSERT_GE(path.nodes.size(), 1u);
        EXPECT_EQ(path.nodes.front(), graph.graspArmNode());
        EXPECT_EQ(path.nodes.back(), target);
        const std::size_t walked = entry == target ? path.nodes.size() : path.nodes.size() - 1;
        double length = last_hop;
        for (std::size_t i = 0; i + 1 < walked; ++i) {
          EXPECT_EQ(graph.node(path.nodes[i + 1]).colour, NodeColour::kGreen);
          ASSERT_TRUE(graph.hasEdge(EdgeType::kConnectivity, path.nodes[i], path.nodes[i + 1]))
              << path.nodes[i] << " - " << path.nodes[i + 1];
          length += (graph.node(path.nodes[i]).location - graph.node(path.nodes[i + 1]).location).norm();
        }
        EXPECT_NEAR(path.length_m, length, 1e-9);
      }
      EXPECT_GT(found, 50);  // the graph is connected enough for the comparison to mean something
    }
  }
}

TEST(AppleGraph, ConcurrentQueriesOnAFreshlyChangedGraphAgreeWithOneThread) {
  for (const bool twin : {false, true}) {
    AppleGraph graph = randomGraph(7, twin);
    std::vector<GraphPath> expected;
    for (NodeId target = 0; target < graph.nodeCount(); ++target) {
      expected.push_back(graph.shortestPath(target));
    }
    // A mutation leaves the index unbuilt: the threads below race to build it and to query.
    graph.graspArmMoved(graph.node(graph.graspArmNode()).location, 1.0);
    std::vector<std::vector<GraphPath>> seen_by(4);
    std::vector<std::thread> threads;
    for (std::size_t t = 0; t < seen_by.size(); ++t) {
      threads.emplace_back([&graph, &results = seen_by[t]] {
        for (NodeId target = 0; target < graph.nodeCount(); ++target) {
          results.push_back(graph.shortestPath(target));
        }
      });
    }
    for (std::thread& thread : threads) {
      thread.join();
    }
    for (const std::vector<GraphPath>& results : seen_by) {
      ASSERT_EQ(results.size(), expected.size());
      for (std::size_t i = 0; i < results.size(); ++i) {
        EXPECT_EQ(results[i].status, expected[i].status);
        EXPECT_EQ(results[i].nodes, expected[i].nodes);
        EXPECT_EQ(results[i].length_m, expected[i].length_m);
      }
    }
  }
}

TEST(AppleGraph, TheGraspArmSubgraphHoldsItsGreenComponentAndTheRedApplesSeenFromIt) {
  AppleGraph graph(unitBall());
  const NodeId a = graph.graspArmMoved({0.0, 0.0, 0.0}, 0.0).node;
  const NodeId red = graph.integrateObservation(seen(ObservingArm::kGraspArm, {0.5, 0.0, 0.0})).node;
  const NodeId b = graph.graspArmMoved({0.2, 0.2, 0.0}, 1.0).node;
  graph.integrateObservation(seen(ObservingArm::kSearchArm, {0.0, 0.6, 0.0}));  // lone blue: not in it
  const Subgraph subgraph = graph.graspArmSubgraph();
  EXPECT_THAT(subgraph.green, ElementsAre(a, b));
  EXPECT_THAT(subgraph.red, ElementsAre(red));
}

TEST(AppleGraph, FromPartsRefusesBrokenSemantics) {
  GraphNode green;
  green.id = 0;
  GraphNode red;
  red.id = 1;
  red.type = NodeType::kApple;
  red.colour = NodeColour::kRed;
  red.location = {0.3, 0.0, 0.0};
  GraphEdge connectivity;
  connectivity.type = EdgeType::kConnectivity;
  connectivity.from = 0;
  connectivity.to = 1;
  EXPECT_THAT(messageOf([&] {
                AppleGraph::fromParts(unitBall(), {}, {green, red}, {connectivity}, 0);
              }),
              HasSubstr("edge 0 is a connectivity edge between green and red nodes"));
  EXPECT_THAT(messageOf([&] {
                AppleGraph::fromParts(unitBall(), {}, {green, red}, {}, 0);
              }),
              HasSubstr("red node 1 has no visibility edge"));
  GraphNode green_apple = red;
  green_apple.colour = NodeColour::kGreen;
  EXPECT_THAT(messageOf([&] {
                AppleGraph::fromParts(unitBall(), {}, {green, green_apple}, {}, 0);
              }),
              HasSubstr("node 1 is a green apple"));
  GraphEdge visibility = connectivity;
  visibility.type = EdgeType::kVisibility;
  const AppleGraph ok = AppleGraph::fromParts(unitBall(), {}, {green, red}, {visibility}, 0);
  EXPECT_NEAR(ok.edges()[0].weight_m, 0.3, 1e-12);
  EXPECT_EQ(ok.shortestPath(1).status, PathStatus::kFound);
}

}  // namespace
}  // namespace coharvest::planning
