#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "coharvest/core/ur_inverse_kinematics.hpp"

namespace coharvest::planning {

/// The coordinator's graph G = (N, E) in the world frame, with the seed paper's semantics
/// (shared/docs/DESIGN.md, "The graph"):
///  - red apple node: registered by the Grasp arm inside its workspace; a candidate path exists
///    (it has a VisibilityEdge from the green node it was seen from);
///  - blue apple node: seen only by the Search arm, inside the Grasp arm's workspace; spawned lone;
///  - green node (a WaypointNode): every place the Grasp arm moved to, waypoints the Search arm's
///    planner proposed, and apple nodes verified empty, kept as waypoints;
///  - green ConnectivityEdge: a free straight-line move between two green nodes;
///  - red VisibilityEdge: from a green node, this red apple was seen. A red node keeps exactly
///    one, from the closest green node the Grasp arm saw it from: the final approach starts
///    there, and a closer view is a shorter and better-observed approach.
/// Every edge weighs its Euclidean length. Nodes are never deleted, so a NodeId stays valid for
/// the graph's life (the coordinator's journal refers to them).
using NodeId = std::uint32_t;
inline constexpr NodeId kNoNode = std::numeric_limits<NodeId>::max();

enum class NodeType : std::uint8_t { kApple, kWaypoint };
enum class NodeColour : std::uint8_t { kRed, kBlue, kGreen };
enum class NodeCreator : std::uint8_t { kGraspArm, kSearchArm, kPlanner };
enum class EdgeType : std::uint8_t { kConnectivity, kVisibility };
enum class ObservingArm : std::uint8_t { kGraspArm, kSearchArm };

[[nodiscard]] std::string_view toString(NodeType type);
[[nodiscard]] std::string_view toString(NodeColour colour);
[[nodiscard]] std::string_view toString(NodeCreator creator);
[[nodiscard]] std::string_view toString(EdgeType type);

struct GraphNode {
  NodeId id = kNoNode;
  Eigen::Vector3d location = Eigen::Vector3d::Zero();  ///< world frame, m
  NodeType type = NodeType::kWaypoint;
  NodeColour colour = NodeColour::kGreen;
  /// Apple diameter estimate (m), kept after the node turns green; 0 for pure waypoints.
  double estimated_diameter_m = 0.0;
  NodeCreator created_by = NodeCreator::kGraspArm;
  double created_at_s = 0.0;  ///< time passed in by the caller (the coordinator's clock)
  /// How many observations were fused into location and diameter (0 for waypoints); for a
  /// pinhole-placed node, how many pinhole looks were associated with it (the nearest placed it).
  std::uint32_t observations = 0;
  /// Every observation fused into `location` was a pinhole placement (box size and an assumed
  /// diameter; depth unreliable): its bearing from `pinhole_camera` is good, its range is not,
  /// so association reaches further along that ray. The first depth placement replaces it.
  bool placed_by_pinhole = false;
  /// For a pinhole-placed node: the camera position (world) of the look that placed it.
  Eigen::Vector3d pinhole_camera = Eigen::Vector3d::Zero();
  /// An apple node the Grasp arm found empty (picked, or a false detection); now a waypoint.
  bool verified_empty = false;
  /// For a blue node connected by a proposed path: the path's last waypoint, from which the
  /// Grasp arm is expected to see the apple. Stored on the node, not as an edge, because the
  /// paper's edges are only connectivity (green-green) and visibility (green-red).
  NodeId proposed_approach = kNoNode;
};

struct GraphEdge {
  EdgeType type = EdgeType::kConnectivity;
  NodeId from = kNoNode;  ///< for a VisibilityEdge: the green node the apple was seen from
  NodeId to = kNoNode;    ///< for a VisibilityEdge: the red apple node
  double weight_m = 0.0;  ///< Euclidean distance between the two locations
};

/// Is a world point inside the Grasp arm's workspace? Passed in, so the graph knows nothing
/// about the arm.
using WorkspacePredicate = std::function<bool(const Eigen::Vector3d&)>;

/// A spherical shell around the Grasp arm's shoulder: within `outer_radius_m` (the arm's
/// reach) and outside `inner_radius_m` (the column above and below the base, where the wrist
/// cannot go without a singularity).
struct SphericalShellWorkspace {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< world frame, m
  double inner_radius_m = 0.0;
  double outer_radius_m = 0.0;

  /// The UR5 with its Base frame at `base_origin_world` (z up): centre at the shoulder axis,
  /// 0.089159 m above the base (DH d1, shared/data/ur5/params.md), outer radius 0.85 m (the UR5
  /// CB3 data sheet's "reach 850 mm"; not verified against a stored copy of the data sheet,
  /// params.md section 7; it agrees with |a2| + |a3| = 0.817 m plus the wrist), inner radius
  /// 0.15 m (the base column: the base is 0.149 m across).
  [[nodiscard]] static SphericalShellWorkspace ur5(const Eigen::Vector3d& base_origin_world);
  /// The apple centres a UR arm's tip can touch: centre at the shoulder (DH d1 above
  /// `base_origin_world`), outer radius farthestTipReach(ik) plus `beyond_tip_m` (the cup
  /// touches the skin; the centre lies one apple radius further on), inner radius as ur5().
  /// The flange's 0.85 m plus the tool length is no bound for the tip: with the elbow straight
  /// and the wrist turned out the UR5's TCP reaches 1.085 m from the shoulder, and the shell
  /// built on 0.85 + 0.16 m kept 28 of 101 apples the simulator's IK reaches on orchard_row
  /// (seeds 11-15) out of the graph for good.
  [[nodiscard]] static SphericalShellWorkspace ofTipReach(const core::UrInverseKinematics& ik,
                                                          const Eigen::Vector3d& base_origin_world, double beyond_tip_m);
  /// The farthest `ik`'s tip frame gets from the shoulder (the point of joint 1's axis at DH
  /// d1) over all joint values (limits not applied), m: a grid over q2..q5 (q1 turns about the
  /// shoulder, q6 about the tool axis: neither changes it), refined by coordinate ascent.
  [[nodiscard]] static double farthestTipReach(const core::UrInverseKinematics& ik);
  /// Throws std::invalid_argument unless 0 <= inner < outer and all values are finite.
  void validate() const;
  [[nodiscard]] bool contains(const Eigen::Vector3d& point_world) const;
  [[nodiscard]] WorkspacePredicate predicate() const;
};

/// An offset from a point placed by a camera, split along the camera's ray through that point
/// (positive: deeper) and across it, with the camera's range to the point. The pinhole model's
/// bearing is good and its range is not, so the two are judged apart.
struct RayOffset {
  double range = 0.0;
  double along = 0.0;
  double across = 0.0;
};
[[nodiscard]] RayOffset splitAlongRay(const Eigen::Vector3d& camera, const Eigen::Vector3d& placed,
                                      const Eigen::Vector3d& offset);
/// What a gate of `gate_m` compares with for a pinhole placement: the offset across the ray as
/// it is, along it scaled by gate / max(gate, range_share x range), its range's uncertainty.
[[nodiscard]] double pinholeGatedDistance(const RayOffset& offset, double gate_m, double range_share);

struct AppleGraphConfig {
  /// An observation is the same apple as a node when their centres are this close (m). Two
  /// distinct apples' centres are at least one diameter apart (>= 0.06 m for the smallest fruit
  /// a harvester takes); a repeated detection of one apple lands within a few centimetres, a
  /// partly hidden one farther: at 0.035 m (half a small apple) orchard_row seed 13 gave one
  /// apple two red nodes 3.6 cm apart, and the Grasp arm tried it four times instead of two.
  double association_distance_m = 0.05;
  /// ... and their diameters differ by at most this much (m), unless either centre lies inside
  /// the other's sphere (one fruit, seen partly once).
  double association_diameter_tolerance_m = 0.025;
  /// How far off, as a share of its range from the camera, a pinhole placement's range may be:
  /// association reaches this far along a pinhole placement's ray (scaled down to the
  /// association distance), and only the association distance across it. The pinhole range is
  /// the assumed diameter over the box size: camera_faults (every apple's depth holed) placed
  /// apples 4-8 cm too deep from ~0.27 m, and at a 5 cm sphere the Search arm's pinhole node
  /// for B (5.3 cm from the Grasp arm's view of it) became a second node for one apple.
  double pinhole_range_share = 0.35;
  /// A Grasp-arm pose this close to an existing green node reuses that node (m): the arm came
  /// back to a known waypoint (e.g. travelling a Dijkstra path), it did not make a new one.
  double waypoint_merge_distance_m = 0.01;
  /// An apple observation this close to a verified-empty node is ignored (m): the place was
  /// checked and the detection there is the same false positive (or the apple already picked).
  double verified_empty_suppression_m = 0.035;
  /// A proposed path must end this close to its blue node (m): the approach point.
  double max_approach_distance_m = 0.30;

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
};

/// One fused apple detection, already in the world frame.
struct AppleObservation {
  ObservingArm arm = ObservingArm::kGraspArm;
  Eigen::Vector3d location_world = Eigen::Vector3d::Zero();
  double diameter_m = 0.0;
  double time_s = 0.0;
  /// Placed by the pinhole model (depth unreliable): `diameter_m` was assumed, not measured,
  /// and the range along the ray from `camera_world` is uncertain.
  bool by_pinhole = false;
  /// The camera's position (world) at capture; needed (finite, off the apple) when by_pinhole.
  Eigen::Vector3d camera_world = Eigen::Vector3d::Zero();
};

enum class ObservationOutcome : std::uint8_t {
  kNewRedNode,        ///< Grasp arm, new apple inside the workspace: red node + visibility edge
  kNewBlueNode,       ///< Search arm only, new apple inside the Grasp arm's workspace: lone blue node
  kUpdatedNode,       ///< fused into an existing apple node (colour unchanged)
  kBlueTurnedRed,     ///< the Grasp arm saw a blue node: now red, with a visibility edge
  kOutsideWorkspace,  ///< ignored: the Grasp arm could never pick it
  kSuppressed,        ///< ignored: at a place already verified empty
};
[[nodiscard]] std::string_view toString(ObservationOutcome outcome);

struct ObservationResult {
  ObservationOutcome outcome = ObservationOutcome::kOutsideWorkspace;
  NodeId node = kNoNode;  ///< the node created, updated or that suppressed it
};

struct GraspArmMoveResult {
  NodeId node = kNoNode;
  bool created = false;  ///< false: an existing green node within the merge distance was reused
};

enum class ProposalStatus : std::uint8_t { kConnected, kRejected };

struct ProposalResult {
  ProposalStatus status = ProposalStatus::kRejected;
  std::vector<NodeId> waypoints;  ///< the green nodes added, in path order
  std::string reason;             ///< why it was rejected; empty when connected
};

/// The Grasp arm's connected subgraph: green nodes reachable from its current node through
/// ConnectivityEdges, and the red apples seen from them.
struct Subgraph {
  std::vector<NodeId> green;  ///< ascending ids
  std::vector<NodeId> red;    ///< ascending ids
};

enum class PathStatus : std::uint8_t {
  kFound,
  kNoGraspArmNode,  ///< the Grasp arm has not been placed in the graph yet
  kUnreachable,     ///< the target is not connected to the Grasp arm's subgraph
};
[[nodiscard]] std::string_view toString(PathStatus status);

/// How the last hop of a GraphPath reaches its target.
enum class FinalHop : std::uint8_t {
  kConnectivity,      ///< the target is green: every hop is a ConnectivityEdge
  kVisibility,        ///< the target is red: the last hop is its VisibilityEdge
  kProposedApproach,  ///< the target is blue: the last hop goes from its proposed approach waypoint
};

struct GraphPath {
  PathStatus status = PathStatus::kUnreachable;
  std::vector<NodeId> nodes;  ///< from the Grasp arm's node to the target, both included
  double length_m = 0.0;
  FinalHop final_hop = FinalHop::kConnectivity;
};

class AppleGraph {
 public:
  /// Throws std::invalid_argument when `workspace` is empty or `config` is invalid.
  AppleGraph(WorkspacePredicate workspace, AppleGraphConfig config = {});

  [[nodiscard]] const AppleGraphConfig& config() const { return config_; }
  [[nodiscard]] std::size_t nodeCount() const { return nodes_.size(); }
  [[nodiscard]] std::size_t edgeCount() const { return edges_.size(); }
  [[nodiscard]] const std::vector<GraphNode>& nodes() const { return nodes_; }
  [[nodiscard]] const std::vector<GraphEdge>& edges() const { return edges_; }
  /// Throws std::out_of_range naming the id and the valid range.
  [[nodiscard]] const GraphNode& node(NodeId id) const;
  /// Indices into edges() of the edges touching `id`.
  [[nodiscard]] const std::vector<std::uint32_t>& incidentEdges(NodeId id) const;
  [[nodiscard]] bool hasEdge(EdgeType type, NodeId from, NodeId to) const;
  /// The green node the Grasp arm is at, or kNoNode before its first move.
  [[nodiscard]] NodeId graspArmNode() const { return grasp_arm_node_; }
  [[nodiscard]] bool contains(const Eigen::Vector3d& point_world) const { return workspace_(point_world); }

  /// Fuses an apple detection into the graph (data association by distance and size; see
  /// AppleGraphConfig). A Grasp-arm observation needs the Grasp arm placed first: throws
  /// std::logic_error otherwise. Throws std::invalid_argument for a non-finite location or a
  /// diameter outside (0, 0.3] m.
  ObservationResult integrateObservation(const AppleObservation& observation);

  /// The Grasp arm has moved (free, straight) to `location_world`: adds a green node (or
  /// reuses one within waypoint_merge_distance_m) and a ConnectivityEdge from its previous node.
  GraspArmMoveResult graspArmMoved(const Eigen::Vector3d& location_world, double time_s);

  /// The Grasp arm reached red apple `apple` and found it empty (picked, or a false
  /// detection). The node keeps its location and diameter, becomes a green waypoint, and its
  /// VisibilityEdge becomes a ConnectivityEdge: the arm just moved that straight line free
  /// (seed paper: empty apple nodes are reused as waypoints). `reached_from` names the green
  /// node the approach started from when it was not the visibility edge's (kNoNode: that one).
  /// Throws std::invalid_argument unless `apple` is a red node and `reached_from` green.
  void markVerifiedEmpty(NodeId apple, NodeId reached_from = kNoNode);

  /// Adds a path proposed by the Search arm's planner: `waypoints_world` are chained as new
  /// green nodes (created by the planner) with ConnectivityEdges, starting from green node
  /// `from` of the Grasp arm's subgraph and ending at the approach point of blue node
  /// `target`, which records it as its proposed approach. Rejected with a reason (nothing
  /// added) when `from` is not in the Grasp arm's subgraph, `target` is not blue, a waypoint
  /// is outside the workspace, or the path ends farther than max_approach_distance_m from the
  /// apple. Throws std::invalid_argument for unknown ids, no waypoints or non-finite values.
  ProposalResult connectProposedPath(NodeId from, NodeId target, const std::vector<Eigen::Vector3d>& waypoints_world,
                                     double time_s);

  [[nodiscard]] Subgraph graspArmSubgraph() const;
  /// Blue nodes not yet connected by a proposed path: the Search arm's work list (ascending ids).
  [[nodiscard]] std::vector<NodeId> loneNodes() const;

  /// Dijkstra from the Grasp arm's node to `target` through ConnectivityEdges only. A red
  /// target is entered through its VisibilityEdge, a blue target from its
  /// proposed approach waypoint; a lone blue node is unreachable. Throws std::out_of_range for
  /// an unknown id.
  [[nodiscard]] GraphPath shortestPath(NodeId target) const;
  /// Whether the leg between two green nodes may be travelled (the coordinator's legs found
  /// blocked, waypoints found unreachable).
  using LegFilter = std::function<bool(NodeId from, NodeId to)>;
  /// The same, through the ConnectivityEdges `allowed` passes only (empty: all of them).
  [[nodiscard]] GraphPath shortestPath(NodeId target, const LegFilter& allowed) const;

  /// Rebuilds a graph from stored parts (the journal's reader). Validates every invariant of
  /// the semantics and throws std::invalid_argument naming the first broken one.
  /// Edge weights are recomputed from the node locations. Node ids must be 0, 1, 2, ...
  static AppleGraph fromParts(WorkspacePredicate workspace, AppleGraphConfig config, std::vector<GraphNode> nodes,
                              const std::vector<GraphEdge>& edges, NodeId grasp_arm_node);

 private:
  NodeId addNode(GraphNode node);
  void addEdge(EdgeType type, NodeId from, NodeId to);
  void requireNode(NodeId id, std::string_view what) const;
  [[nodiscard]] NodeId findAppleMatch(const AppleObservation& observation) const;
  /// The distance association gates (config_.association_distance_m): Euclidean between depth
  /// placements; along a pinhole placement's ray, scaled down by its range uncertainty.
  [[nodiscard]] double associationDistance(const GraphNode& node, const AppleObservation& observation,
                                           double gate_m) const;
  /// The node nearest by `distance` within `radius` that `accept` passes.
  [[nodiscard]] NodeId findNearest(double radius, const std::function<double(const GraphNode&)>& distance,
                                   const std::function<bool(const GraphNode&)>& accept) const;
  void fuse(GraphNode& node, const AppleObservation& observation);
  /// Repoints (or adds) the VisibilityEdge of red node `apple` to green node `viewpoint`.
  void setVisibility(NodeId apple, NodeId viewpoint);
  [[nodiscard]] std::vector<bool> graspArmComponent() const;
  void addConnectivity(NodeId a, NodeId b, double weight_m);

  /// ConnectivityEdges only, as (neighbour, weight) arcs in compressed sparse rows: what Dijkstra
  /// walks, contiguous so that a query streams through memory and touches no edge it cannot use.
  struct Arc {
    NodeId node;
    double weight_m;
  };
  /// Derived from connectivity_links_ on the first const query after a change: rebuilding per
  /// mutation would make fromParts quadratic and every graspArmMoved O(E). Concurrent const
  /// queries may race to build it, hence the mutex and the acquire/release flag; a mutation
  /// only runs with exclusive access (the usual const/non-const contract), so it just clears
  /// the flag. Copies and moves start unbuilt, which keeps AppleGraph copyable and movable.
  class ConnectivityIndex {
   public:
    ConnectivityIndex() = default;
    ConnectivityIndex(const ConnectivityIndex& /*other*/) {}
    ConnectivityIndex(ConnectivityIndex&& /*other*/) noexcept {}
    ConnectivityIndex& operator=(const ConnectivityIndex& other) {
      if (this != &other) {
        invalidate();
      }
      return *this;
    }
    ConnectivityIndex& operator=(ConnectivityIndex&& other) noexcept {
      if (this != &other) {
        invalidate();
      }
      return *this;
    }
    ~ConnectivityIndex() = default;

    void invalidate() { built_.store(false, std::memory_order_release); }
    /// Rows for nodes [0, nodeCount()); a node added after the build has no ConnectivityEdge
    /// (adding one invalidates the index), so its row is empty.
    [[nodiscard]] std::size_t nodeCount() const { return offsets_.empty() ? 0 : offsets_.size() - 1; }
    [[nodiscard]] const std::vector<std::uint32_t>& offsets() const { return offsets_; }
    [[nodiscard]] const std::vector<Arc>& arcs() const { return arcs_; }
    /// Shortest and longest ConnectivityEdge, and all of them end to end (no path is longer).
    [[nodiscard]] double minWeight() const { return min_weight_m_; }
    [[nodiscard]] double maxWeight() const { return max_weight_m_; }
    [[nodiscard]] double totalWeight() const { return total_weight_m_; }

   private:
    friend class AppleGraph;
    std::atomic<bool> built_{false};
    std::mutex build_mutex_;
    std::vector<std::uint32_t> offsets_;
    std::vector<Arc> arcs_;
    double min_weight_m_ = 0.0;
    double max_weight_m_ = 0.0;
    double total_weight_m_ = 0.0;
  };
  /// Builds the index if a mutation made it stale; safe from concurrent const calls.
  [[nodiscard]] const ConnectivityIndex& connectivityIndex() const;

  WorkspacePredicate workspace_;
  AppleGraphConfig config_;
  std::vector<GraphNode> nodes_;
  std::vector<GraphEdge> edges_;
  std::vector<std::vector<std::uint32_t>> incident_;
  /// Every ConnectivityEdge in the order it became one (a verified-empty conversion appends
  /// when it happens, not at the edge's index): the index rebuilds each node's row in this
  /// order, so a row, and so a query's choice between equal-length routes, never depends on
  /// when the index happened to be rebuilt.
  struct ConnectivityLink {
    NodeId a;
    NodeId b;
    double weight_m;
  };
  std::vector<ConnectivityLink> connectivity_links_;
  mutable ConnectivityIndex connectivity_index_;
  NodeId grasp_arm_node_ = kNoNode;
};

}  // namespace coharvest::planning
