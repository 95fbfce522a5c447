#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "coharvest/planning/apple_graph.hpp"

namespace coharvest::planning {

/// The journal's text form of an AppleGraph: one line per node and per edge, versioned, with
/// counts up front and an `end` line, so a journal cut off by a crash is recognised as
/// truncated instead of silently losing its tail. Numbers are written in their shortest exact
/// form (std::to_chars), so a round trip reproduces every double bit for bit.
///
///   coharvest-apple-graph 1
///   grasp_arm_node <id | ->
///   nodes <N>
///   n <id> <apple|waypoint> <red|blue|green> <x> <y> <z> <diameter_m> <grasp|search|planner>
///     <created_at_s> <observations> <verified_empty 0|1> <proposed_approach id | ->
///     [pinhole <camera x> <camera y> <camera z>]   (only a node placed by the pinhole model)
///   edges <M>
///   e <c|v> <from> <to>          (c: connectivity, v: visibility; weights are recomputed)
///   end
inline constexpr int kAppleGraphFormatVersion = 1;

[[nodiscard]] std::string serializeAppleGraph(const AppleGraph& graph);

/// Throws core::InputError naming `source`, the line, the field and what was expected: for a
/// wrong header or version, malformed or missing fields, truncation and broken semantics.
[[nodiscard]] AppleGraph parseAppleGraph(std::string_view text, std::string_view source, WorkspacePredicate workspace,
                                         AppleGraphConfig config = {});

/// Writes atomically enough for a journal: to `path`.tmp, then renamed over `path`. Throws
/// core::InputError when the file cannot be written.
void saveAppleGraph(const AppleGraph& graph, const std::filesystem::path& path);
/// Throws core::InputError when the file is missing, unreadable or malformed.
[[nodiscard]] AppleGraph loadAppleGraph(const std::filesystem::path& path, WorkspacePredicate workspace,
                                        AppleGraphConfig config = {});

}  // namespace coharvest::planning
