#include "coharvest/planning/apple_graph_io.hpp"

#include <charconv>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "coharvest/core/errors.hpp"

namespace coharvest::planning {
namespace {

constexpr std::string_view kMagic = "coharvest-apple-graph";

void appendNumber(std::string& out, double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, result.ptr);
}

void appendId(std::string& out, NodeId id) {
  if (id == kNoNode) {
    out += '-';
  } else {
    out += std::to_string(id);
  }
}

// Splits the text into lines and each line into space-separated tokens, remembering line numbers.
class LineReader {
 public:
  LineReader(std::string_view text, std::string_view source) : text_(text), source_(source) {}

  /// The next non-empty line's tokens; throws "truncated" when the text ends first.
  std::vector<std::string_view> next(std::string_view expecting) {
    while (position_ < text_.size()) {
      std::size_t end = text_.find('\n', position_);
      if (end == std::string_view::npos) {
        end = text_.size();
      }
      std::string_view line = text_.substr(position_, end - position_);
      position_ = end + 1;
      ++line_number_;
      if (!line.empty() && line.back() == '\r') {
        line.remove_suffix(1);
      }
      std::vector<std::string_view> tokens;
      std::size_t at = 0;
      while (at < line.size()) {
        while (at < line.size() && line[at] == ' ') {
          ++at;
        }
        std::size_t stop = at;
        while (stop < line.size() && line[stop] != ' ') {
          ++stop;
        }
        if (stop > at) {
          tokens.push_back(line.substr(at, stop - at));
        }
        at = stop;
      }
      if (!tokens.empty()) {
        return tokens;
      }
    }
    throw core::InputError(std::string(source_) + ": truncated after line " + std::to_string(line_number_) +
                           ": expected " + std::string(expecting) +
                           "; the journal was cut off (restore it from its previous copy)");
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw core::InputError(std::string(source_) + ":" + std::to_string(line_number_) + ": " + what);
  }

  void expectCount(const std::vector<std::string_view>& tokens, std::size_t count, std::string_view layout) const {
    if (tokens.size() != count) {
      fail("expected " + std::to_string(count) + " fields '" + std::string(layout) + "', found " +
           std::to_string(tokens.size()));
    }
  }

  double number(std::string_view token, std::string_view field) const {
    double value = 0.0;
    const auto [pointer, error] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (error != std::errc() || pointer != token.data() + token.size() || !std::isfinite(value)) {
      fail("field '" + std::string(field) + "' is '" + std::string(token) + "', expected a finite number");
    }
    return value;
  }

  std::uint64_t whole(std::string_view token, std::string_view field) const {
    std::uint64_t value = 0;
    const auto [pointer, error] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (error != std::errc() || pointer != token.data() + token.size()) {
      fail("field '" + std::string(field) + "' is '" + std::string(token) + "', expected a whole number >= 0");
    }
    return value;
  }

  NodeId id(std::string_view token, std::string_view field, bool allow_none) const {
    if (allow_none && token == "-") {
      return kNoNode;
    }
    const std::uint64_t value = whole(token, field);
    if (value >= kNoNode) {
      fail("field '" + std::string(field) + "' is " + std::string(token) + ", larger than any node id");
    }
    return static_cast<NodeId>(value);
  }

 private:
  std::string_view text_;
  std::string_view source_;
  std::size_t position_ = 0;
  int line_number_ = 0;
};

template <typename Enum, std::size_t N>
Enum parseWord(const LineReader& reader, std::string_view token, std::string_view field,
               const std::pair<std::string_view, Enum> (&choices)[N]) {
  std::string valid;
  for (const auto& [word, value] : choices) {
    if (token == word) {
      return value;
    }
    valid += (valid.empty() ? "" : ", ") + std::string(word);
  }
  reader.fail("field '" + std::string(field) + "' is '" + std::string(token) + "'; valid: " + valid);
}

constexpr std::pair<std::string_view, NodeType> kTypes[] = {{"apple", NodeType::kApple},
                                                            {"waypoint", NodeType::kWaypoint}};
constexpr std::pair<std::string_view, NodeColour> kColours[] = {
    {"red", NodeColour::kRed}, {"blue", NodeColour::kBlue}, {"green", NodeColour::kGreen}};
constexpr std::pair<std::string_view, NodeCreator> kCreators[] = {
    {"grasp", NodeCreator::kGraspArm}, {"search", NodeCreator::kSearchArm}, {"planner", NodeCreator::kPlanner}};
constexpr std::pair<std::string_view, EdgeType> kEdgeTypes[] = {{"c", EdgeType::kConnectivity},
                                                                {"v", EdgeType::kVisibility}};

}  // namespace

std::string serializeAppleGraph(const AppleGraph& graph) {
  std::string out;
  out.reserve(64 + graph.nodeCount() * 96 + graph.edgeCount() * 16);
  out += std::string(kMagic) + " " + std::to_string(kAppleGraphFormatVersion) + "\n";
  out += "grasp_arm_node ";
  appendId(out, graph.graspArmNode());
  out += "\nnodes " + std::to_string(graph.nodeCount()) + "\n";
  for (const GraphNode& node : graph.nodes()) {
    out += "n ";
    out += std::to_string(node.id);
    out += ' ';
    out += toString(node.type);
    out += ' ';
    out += toString(node.colour);
    for (int axis = 0; axis < 3; ++axis) {
      out += ' ';
      appendNumber(out, node.location[axis]);
    }
    out += ' ';
    appendNumber(out, node.estimated_diameter_m);
    out += ' ';
    out += toString(node.created_by);
    out += ' ';
    appendNumber(out, node.created_at_s);
    out += ' ';
    out += std::to_string(node.observations);
    out += node.verified_empty ? " 1 " : " 0 ";
    appendId(out, node.proposed_approach);
    if (node.placed_by_pinhole) {
      out += " pinhole";
      for (int axis = 0; axis < 3; ++axis) {
        out += ' ';
        appendNumber(out, node.pinhole_camera[axis]);
      }
    }
    out += '\n';
  }
  out += "edges " + std::to_string(graph.edgeCount()) + "\n";
  for (const GraphEdge& edge : graph.edges()) {
    out += edge.type == EdgeType::kConnectivity ? "e c " : "e v ";
    out += std::to_string(edge.from);
    out += ' ';
    out += std::to_string(edge.to);
    out += '\n';
  }
  out += "end\n";
  return out;
}

AppleGraph parseAppleGraph(std::string_view text, std::string_view source, WorkspacePredicate workspace,
                           AppleGraphConfig config) {
  LineReader reader(text, source);
  auto header = reader.next("the header 'coharvest-apple-graph 1'");
  if (header.size() != 2 || header[0] != kMagic) {
    reader.fail("not an apple graph: expected the header '" + std::string(kMagic) + " " +
                std::to_string(kAppleGraphFormatVersion) + "'");
  }
  const std::uint64_t version = reader.whole(header[1], "version");
  if (version != static_cast<std::uint64_t>(kAppleGraphFormatVersion)) {
    reader.fail("format version " + std::string(header[1]) + " is not supported; this build reads version " +
                std::to_string(kAppleGraphFormatVersion));
  }
  auto grasp = reader.next("'grasp_arm_node <id | ->'");
  if (grasp.size() != 2 || grasp[0] != "grasp_arm_node") {
    reader.fail("expected 'grasp_arm_node <id | ->'");
  }
  const NodeId grasp_arm_node = reader.id(grasp[1], "grasp_arm_node", true);

  auto node_header = reader.next("'nodes <count>'");
  if (node_header.size() != 2 || node_header[0] != "nodes") {
    reader.fail("expected 'nodes <count>'");
  }
  const std::uint64_t node_count = reader.whole(node_header[1], "nodes");
  std::vector<GraphNode> nodes;
  constexpr std::string_view kNodeLayout =
      "n id type colour x y z diameter_m created_by created_at_s observations verified_empty proposed_approach "
      "(+ 'pinhole cx cy cz' for a node placed by the pinhole model: 17)";
  for (std::uint64_t i = 0; i < node_count; ++i) {
    auto tokens = reader.next("node line " + std::to_string(i) + " of " + std::to_string(node_count));
    if (tokens[0] != "n") {
      reader.fail("expected node line " + std::to_string(i) + " of " + std::to_string(node_count) +
                  " ('n ...'), found '" + std::string(tokens[0]) + "'");
    }
    if (tokens.size() != 17) reader.expectCount(tokens, 13, kNodeLayout);
    GraphNode node;
    node.id = reader.id(tokens[1], "id", false);
    node.type = parseWord(reader, tokens[2], "type", kTypes);
    node.colour = parseWord(reader, tokens[3], "colour", kColours);
    node.location = {reader.number(tokens[4], "x"), reader.number(tokens[5], "y"), reader.number(tokens[6], "z")};
    node.estimated_diameter_m = reader.number(tokens[7], "diameter_m");
    node.created_by = parseWord(reader, tokens[8], "created_by", kCreators);
    node.created_at_s = reader.number(tokens[9], "created_at_s");
    const std::uint64_t observations = reader.whole(tokens[10], "observations");
    node.observations = static_cast<std::uint32_t>(std::min<std::uint64_t>(observations, UINT32_MAX));
    if (tokens[11] != "0" && tokens[11] != "1") {
      reader.fail("field 'verified_empty' is '" + std::string(tokens[11]) + "'; valid: 0, 1");
    }
    node.verified_empty = tokens[11] == "1";
    node.proposed_approach = reader.id(tokens[12], "proposed_approach", true);
    if (tokens.size() == 17) {
      if (tokens[13] != "pinhole") {
        reader.fail("field 14 is '" + std::string(tokens[13]) + "'; after proposed_approach a node line has " +
                    "nothing or 'pinhole <camera x> <camera y> <camera z>'");
      }
      node.placed_by_pinhole = true;
      node.pinhole_camera = {reader.number(tokens[14], "pinhole camera x"), reader.number(tokens[15], "pinhole camera y"),
                             reader.number(tokens[16], "pinhole camera z")};
    }
    nodes.push_back(node);
  }

  auto edge_header = reader.next("'edges <count>'");
  if (edge_header.size() != 2 || edge_header[0] != "edges") {
    reader.fail("expected 'edges <count>' after " + std::to_string(node_count) + " node lines, found '" +
                std::string(edge_header[0]) + "'");
  }
  const std::uint64_t edge_count = reader.whole(edge_header[1], "edges");
  std::vector<GraphEdge> edges;
  for (std::uint64_t i = 0; i < edge_count; ++i) {
    auto tokens = reader.next("edge line " + std::to_string(i) + " of " + std::to_string(edge_count));
    if (tokens[0] != "e") {
      reader.fail("expected edge line " + std::to_string(i) + " of " + std::to_string(edge_count) +
                  " ('e ...'), found '" + std::string(tokens[0]) + "'");
    }
    reader.expectCount(tokens, 4, "e c|v from to");
    GraphEdge edge;
    edge.type = parseWord(reader, tokens[1], "edge type", kEdgeTypes);
    edge.from = reader.id(tokens[2], "from", false);
    edge.to = reader.id(tokens[3], "to", false);
    edges.push_back(edge);
  }
  auto end = reader.next("'end'");
  if (end.size() != 1 || end[0] != "end") {
    reader.fail("expected 'end' after " + std::to_string(edge_count) + " edge lines, found '" + std::string(end[0]) +
                "'");
  }
  try {
    return AppleGraph::fromParts(std::move(workspace), config, std::move(nodes), edges, grasp_arm_node);
  } catch (const std::invalid_argument& error) {
    throw core::InputError(std::string(source) + ": the graph breaks its semantics: " + error.what());
  }
}

void saveAppleGraph(const AppleGraph& graph, const std::filesystem::path& path) {
  const std::filesystem::path temporary = path.string() + ".tmp";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    const std::string text = serializeAppleGraph(graph);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.flush();
    if (!out) {
      throw core::InputError("cannot write apple graph to '" + temporary.string() +
                             "'; check that the directory exists and is writable");
    }
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error) {
    throw core::InputError("cannot rename '" + temporary.string() + "' to '" + path.string() + "': " + error.message());
  }
}

AppleGraph loadAppleGraph(const std::filesystem::path& path, WorkspacePredicate workspace, AppleGraphConfig config) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw core::InputError("apple graph file '" + path.string() +
                           "' cannot be opened; give a file written by the coordinator's journal or saveAppleGraph()");
  }
  std::ostringstream text;
  text << in.rdbuf();
  return parseAppleGraph(text.str(), path.string(), std::move(workspace), config);
}

}  // namespace coharvest::planning
