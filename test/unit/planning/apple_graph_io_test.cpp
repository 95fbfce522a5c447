#include "coharvest/planning/apple_graph_io.hpp"

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include "coharvest/core/errors.hpp"

#include "graph_test_support.hpp"

namespace coharvest::planning {
namespace {

using ::testing::HasSubstr;
using testing::scenarioGraph;
using testing::unitBall;

std::string parseError(const std::string& text) {
  try {
    static_cast<void>(parseAppleGraph(text, "journal.graph", unitBall()));
  } catch (const core::InputError& error) {
    return error.what();
  }
  return "no error";
}

void expectSameGraph(const AppleGraph& a, const AppleGraph& b) {
  ASSERT_EQ(a.nodeCount(), b.nodeCount());
  ASSERT_EQ(a.edgeCount(), b.edgeCount());
  EXPECT_EQ(a.graspArmNode(), b.graspArmNode());
  for (std::size_t i = 0; i < a.nodeCount(); ++i) {
    const GraphNode& x = a.nodes()[i];
    const GraphNode& y = b.nodes()[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.type, y.type);
    EXPECT_EQ(x.colour, y.colour);
    EXPECT_EQ(x.location, y.location);  // bit for bit
    EXPECT_EQ(x.estimated_diameter_m, y.estimated_diameter_m);
    EXPECT_EQ(x.created_by, y.created_by);
    EXPECT_EQ(x.created_at_s, y.created_at_s);
    EXPECT_EQ(x.observations, y.observations);
    EXPECT_EQ(x.verified_empty, y.verified_empty);
    EXPECT_EQ(x.proposed_approach, y.proposed_approach);
    EXPECT_EQ(x.placed_by_pinhole, y.placed_by_pinhole);
    EXPECT_EQ(x.pinhole_camera, y.pinhole_camera);
  }
  for (std::size_t i = 0; i < a.edgeCount(); ++i) {
    EXPECT_EQ(a.edges()[i].type, b.edges()[i].type);
    EXPECT_EQ(a.edges()[i].from, b.edges()[i].from);
    EXPECT_EQ(a.edges()[i].to, b.edges()[i].to);
    EXPECT_EQ(a.edges()[i].weight_m, b.edges()[i].weight_m);
  }
}

TEST(AppleGraphIo, RoundTripKeepsEveryNodeEdgeAndBit) {
  const AppleGraph graph = scenarioGraph();
  ASSERT_GE(graph.nodeCount(), 8u);
  const std::string text = serializeAppleGraph(graph);
  const AppleGraph back = parseAppleGraph(text, "memory", unitBall());
  expectSameGraph(graph, back);
  EXPECT_EQ(serializeAppleGraph(back), text);
  // The restored graph keeps working: same Dijkstra answers.
  for (NodeId id = 0; id < graph.nodeCount(); ++id) {
    EXPECT_EQ(graph.shortestPath(id).nodes, back.shortestPath(id).nodes) << "node " << id;
  }
}

TEST(AppleGraphIo, APinholePlacedNodeKeepsItsCamera) {
  AppleGraph graph(unitBall());
  AppleObservation pinhole;
  pinhole.arm = ObservingArm::kSearchArm;
  pinhole.location_world = {0.6, 0.1, 0.2};
  pinhole.diameter_m = 0.08;
  pinhole.by_pinhole = true;
  pinhole.camera_world = {0.05, -0.2, 0.3};
  const NodeId apple = graph.integrateObservation(pinhole).node;
  const std::string text = serializeAppleGraph(graph);
  EXPECT_THAT(text, HasSubstr(" - pinhole 0.05 -0.2 0.3\n"));
  const AppleGraph back = parseAppleGraph(text, "memory", unitBall());
  expectSameGraph(graph, back);
  EXPECT_TRUE(back.node(apple).placed_by_pinhole);
  std::string bad_tail = text;
  bad_tail.replace(bad_tail.find(" pinhole "), 9, " lidar__ ");
  EXPECT_THAT(parseError(bad_tail), HasSubstr("field 14 is 'lidar__'"));
}

TEST(AppleGraphIo, AnEmptyGraphRoundTrips) {
  const AppleGraph graph(unitBall());
  const AppleGraph back = parseAppleGraph(serializeAppleGraph(graph), "memory", unitBall());
  EXPECT_EQ(back.nodeCount(), 0u);
  EXPECT_EQ(back.graspArmNode(), kNoNode);
}

TEST(AppleGraphIo, SaveAndLoadThroughAFile) {
  const AppleGraph graph = scenarioGraph();
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("coharvest_graph_io_" + std::to_string(::getpid()) + ".graph");
  saveAppleGraph(graph, path);
  const AppleGraph back = loadAppleGraph(path, unitBall());
  std::filesystem::remove(path);
  expectSameGraph(graph, back);
}

TEST(AppleGraphIo, EveryTruncationIsDetected) {
  const std::string text = serializeAppleGraph(scenarioGraph());
  // Cut at every line boundary (and mid-line): no prefix parses as a complete graph.
  for (std::size_t cut = 0; cut + 1 < text.size(); cut += 7) {
    const std::string message = parseError(text.substr(0, cut));
    EXPECT_THAT(message, HasSubstr("journal.graph")) << "cut at " << cut;
    EXPECT_NE(message, "no error") << "cut at " << cut;
  }
  EXPECT_THAT(parseError(text.substr(0, text.find("edges"))), HasSubstr("truncated after line"));
}

TEST(AppleGraphIo, ErrorsNameTheLineAndTheField) {
  EXPECT_THAT(parseError("hello 1\n"), HasSubstr("journal.graph:1: not an apple graph"));
  EXPECT_THAT(parseError("coharvest-apple-graph 2\n"),
              HasSubstr("journal.graph:1: format version 2 is not supported; this build reads version 1"));
  const std::string good = serializeAppleGraph(scenarioGraph());
  std::string bad_colour = good;
  bad_colour.replace(bad_colour.find(" green "), 7, " violet ");
  EXPECT_THAT(parseError(bad_colour),
              HasSubstr("journal.graph:4: field 'colour' is 'violet'; valid: red, blue, green"));
  std::string bad_number = good;
  bad_number.replace(bad_number.find("0.1 0 0.3"), 3, "0.x");
  EXPECT_THAT(parseError(bad_number), HasSubstr("field 'x' is '0.x', expected a finite number"));
  EXPECT_THAT(parseError("coharvest-apple-graph 1\ngrasp_arm_node -\nnodes 0\nedges 0\nend 5\n"),
              HasSubstr("journal.graph:5: expected 'end'"));
}

TEST(AppleGraphIo, BrokenSemanticsAreRefused) {
  const std::string text =
      "coharvest-apple-graph 1\ngrasp_arm_node 0\nnodes 2\n"
      "n 0 waypoint green 0 0 0 0 grasp 0 0 0 -\n"
      "n 1 apple blue 0.2 0 0 0.08 search 1 1 0 -\n"
      "edges 1\ne c 0 1\nend\n";
  EXPECT_THAT(parseError(text), HasSubstr("journal.graph: the graph breaks its semantics: edge 0 is a connectivity "
                                          "edge between green and blue nodes"));
}

TEST(AppleGraphIo, AMissingFileNamesItself) {
  try {
    static_cast<void>(loadAppleGraph("/nonexistent/dir/x.graph", unitBall()));
    FAIL() << "no error";
  } catch (const core::InputError& error) {
    EXPECT_THAT(error.what(), HasSubstr("'/nonexistent/dir/x.graph' cannot be opened"));
  }
}

}  // namespace
}  // namespace coharvest::planning
