#include "coharvest/reporting/graph_export.hpp"

#include <charconv>
#include <sstream>

#include "coharvest/planning/apple_graph_io.hpp"

namespace coharvest::reporting {
namespace {

using planning::AppleGraph;
using planning::EdgeType;
using planning::GraphEdge;
using planning::GraphNode;
using planning::kNoNode;
using planning::NodeColour;
using planning::NodeId;

nlohmann::ordered_json idOrNull(NodeId id) {
  return id == kNoNode ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(id);
}

std::string shortest(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

const char* dotColour(NodeColour colour) {
  switch (colour) {
    case NodeColour::kRed:
      return "#dc0000";
    case NodeColour::kBlue:
      return "#0000dc";
    case NodeColour::kGreen:
      return "#00aa00";
  }
  return "black";
}

}  // namespace

nlohmann::ordered_json graphToJson(const AppleGraph& graph) {
  nlohmann::ordered_json out;
  out["format"] = "coharvest-apple-graph";
  out["version"] = planning::kAppleGraphFormatVersion;
  out["grasp_arm_node"] = idOrNull(graph.graspArmNode());
  nlohmann::ordered_json nodes = nlohmann::ordered_json::array();
  for (const GraphNode& node : graph.nodes()) {
    nlohmann::ordered_json entry;
    entry["id"] = node.id;
    entry["type"] = planning::toString(node.type);
    entry["colour"] = planning::toString(node.colour);
    entry["location"] = {node.location.x(), node.location.y(), node.location.z()};
    entry["estimated_diameter_m"] = node.estimated_diameter_m;
    entry["created_by"] = planning::toString(node.created_by);
    entry["created_at_s"] = node.created_at_s;
    entry["observations"] = node.observations;
    entry["verified_empty"] = node.verified_empty;
    entry["proposed_approach"] = idOrNull(node.proposed_approach);
    entry["placed_by"] = node.type == planning::NodeType::kWaypoint && !node.verified_empty ? "none"
                         : node.placed_by_pinhole                                            ? "pinhole"
                                                                                             : "depth";
    nodes.push_back(entry);
  }
  out["nodes"] = nodes;
  nlohmann::ordered_json edges = nlohmann::ordered_json::array();
  for (const GraphEdge& edge : graph.edges()) {
    nlohmann::ordered_json entry;
    entry["type"] = planning::toString(edge.type);
    entry["colour"] = edge.type == EdgeType::kConnectivity ? "green" : "red";
    entry["from"] = edge.from;
    entry["to"] = edge.to;
    entry["weight_m"] = edge.weight_m;
    edges.push_back(entry);
  }
  out["edges"] = edges;
  out["lone_nodes"] = graph.loneNodes();
  const planning::Subgraph subgraph = graph.graspArmSubgraph();
  out["grasp_arm_subgraph"] = {{"green", subgraph.green}, {"red", subgraph.red}};
  return out;
}

std::string graphToDot(const AppleGraph& graph) {
  std::ostringstream out;
  out << "digraph apple_graph {\n"
      << "  // coharvest apple graph; positions are the top view (x, y) in points (1 m = 300 pt): neato -n\n"
      << "  node [style=filled, fontcolor=white, fontsize=10];\n";
  for (const GraphNode& node : graph.nodes()) {
    const bool apple = node.type == planning::NodeType::kApple;
    out << "  n" << node.id << " [label=\"" << node.id << "\", shape=" << (apple ? "circle" : "box") << ", fillcolor=\""
        << dotColour(node.colour) << "\", color=\""
        << (node.id == graph.graspArmNode() ? "black" : dotColour(node.colour)) << "\""
        << (node.id == graph.graspArmNode() ? ", penwidth=3" : "") << ", pos=\"" << shortest(node.location.x() * 300.0)
        << "," << shortest(node.location.y() * 300.0) << "\", tooltip=\"" << planning::toString(node.colour) << " "
        << planning::toString(node.type) << " by " << planning::toString(node.created_by) << " at ("
        << shortest(node.location.x()) << ", " << shortest(node.location.y()) << ", " << shortest(node.location.z())
        << ") m\"];\n";
  }
  for (const GraphEdge& edge : graph.edges()) {
    const bool connectivity = edge.type == EdgeType::kConnectivity;
    out << "  n" << edge.from << " -> n" << edge.to << " [color=\"" << (connectivity ? "#00aa00" : "#dc0000") << "\""
        << (connectivity ? ", dir=none, penwidth=2" : ", style=dashed") << ", label=\"" << shortest(edge.weight_m)
        << "\", fontsize=8];\n";
  }
  out << "}\n";
  return out.str();
}

}  // namespace coharvest::reporting
