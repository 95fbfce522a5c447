#include "coharvest/planning/apple_graph.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <type_traits>
#include <utility>

namespace coharvest::planning {
namespace {

std::string number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

bool finite(const Eigen::Vector3d& v) { return v.allFinite(); }

void requireFinite(const Eigen::Vector3d& v, std::string_view what) {
  if (!finite(v)) {
    throw std::invalid_argument(std::string(what) + " is not finite (" + number(v.x()) + ", " + number(v.y()) + ", " +
                                number(v.z()) + "); give a world-frame point in metres");
  }
}

void requireNonNegative(double value, std::string_view field) {
  if (!std::isfinite(value) || value < 0.0) {
    throw std::invalid_argument("AppleGraphConfig." + std::string(field) + " is " + number(value) +
                                "; it must be a finite number >= 0 (metres)");
  }
}

constexpr double kMaxAppleDiameterM = 0.3;

constexpr double kUnreached = std::numeric_limits<double>::infinity();

/// What Dijkstra keeps per node, side by side: one relaxation touches one cache line, not three.
struct NodeState {
  double distance;
  NodeId previous;              ///< meaningful only where distance is finite
  std::uint32_t heap_position;  ///< meaningful only while the node is open
};

/// Dijkstra's open set: an indexed 4-ary min-heap with decrease-key. Each node sits in it at
/// most once (no stale entries to pop and skip), and four children per level halve the depth
/// of a binary heap while a node's children share a cache line. Ordered by (distance, id): the
/// smaller id first among equal distances, the order the lazy std::priority_queue of
/// (distance, id) pairs it replaces settled nodes in, so equal-length routes resolve as before.
class OpenSet {
 public:
  struct Entry {
    double key;
    NodeId node;
  };

  void reset(NodeState* states) {
    heap_.clear();
    states_ = states;
  }
  [[nodiscard]] bool empty() const { return heap_.empty(); }

  void push(NodeId node, double key) {
    heap_.push_back({key, node});
    siftUp(heap_.size() - 1, {key, node});
  }
  /// `node` must be in the heap, and `key` no larger than its current one.
  void decrease(NodeId node, double key) { siftUp(states_[node].heap_position, {key, node}); }

  Entry pop() {
    const Entry top = heap_.front();
    const Entry last = heap_.back();
    heap_.pop_back();
    if (!heap_.empty()) {
      siftDown(last);
    }
    return top;
  }

 private:
  static constexpr std::size_t kArity = 4;

  static bool before(const Entry& a, const Entry& b) { return a.key < b.key || (a.key == b.key && a.node < b.node); }

  void place(std::size_t at, const Entry& entry) {
    heap_[at] = entry;
    states_[entry.node].heap_position = static_cast<std::uint32_t>(at);
  }

  void siftUp(std::size_t at, const Entry& entry) {
    while (at > 0) {
      const std::size_t parent = (at - 1) / kArity;
      if (!before(entry, heap_[parent])) {
        break;
      }
      place(at, heap_[parent]);
      at = parent;
    }
    place(at, entry);
  }

  void siftDown(const Entry& entry) {
    const std::size_t size = heap_.size();
    std::size_t at = 0;
    while (true) {
      const std::size_t first = at * kArity + 1;
      if (first >= size) {
        break;
      }
      const std::size_t end = std::min(first + kArity, size);
      std::size_t best = first;
      for (std::size_t child = first + 1; child < end; ++child) {
        if (before(heap_[child], heap_[best])) {
          best = child;
        }
      }
      if (!before(heap_[best], entry)) {
        break;
      }
      place(at, heap_[best]);
      at = best;
    }
    place(at, entry);
  }

  std::vector<Entry> heap_;
  NodeState* states_ = nullptr;
};

/// Dijkstra's open set when edge lengths are of one scale (a lattice of scan waypoints): Dial's
/// buckets of width at most half the shortest edge, kept in a ring. Everything in the lowest
/// bucket is final, as a path through any other open node is at least one shortest edge longer;
/// so the lowest bucket is settled in insertion order with no heap at all, and relaxations
/// from it only ever land in later buckets. Distances are those of any Dijkstra (each is the
/// least sum over settled neighbours, whatever order they settle in); only which of two
/// exactly equal routes wins may differ from the heap. Improvements push a fresh entry and
/// the stale one is skipped when popped: a node's latest entry is the only one whose key
/// equals its distance.
class BucketRing {
 public:
  struct Entry {
    double key;
    NodeId node;
  };

  void reset(double width, std::size_t ring) {
    for (std::size_t i = 0; i < std::min(ring_, buckets_.size()); ++i) {
      buckets_[i].clear();  // an early exit leaves entries behind
    }
    if (buckets_.size() < ring) {
      buckets_.resize(ring);
    }
    width_ = width;
    ring_ = ring;
    current_ = 0;
    cursor_ = 0;
    open_ = 0;
  }
  [[nodiscard]] bool empty() const { return open_ == 0; }
  void push(NodeId node, double key) {
    buckets_[static_cast<std::size_t>(static_cast<std::uint64_t>(key / width_) % ring_)].push_back({key, node});
    ++open_;
  }
  Entry pop() {
    std::vector<Entry>* bucket = &buckets_[current_ % ring_];
    while (cursor_ == bucket->size()) {
      bucket->clear();
      cursor_ = 0;
      ++current_;
      bucket = &buckets_[current_ % ring_];
    }
    --open_;
    return (*bucket)[cursor_++];
  }

 private:
  std::vector<std::vector<Entry>> buckets_;
  double width_ = 1.0;
  std::size_t ring_ = 0;
  std::uint64_t current_ = 0;
  std::size_t cursor_ = 0;
  std::size_t open_ = 0;
};

/// Buckets pay when the longest edge spans few of them; beyond this many the ring would be
/// mostly empty buckets to step over, and the heap is the better open set.
constexpr double kMaxBucketsPerEdge = 4096.0;

/// Per-thread buffers, so that repeated queries allocate nothing and concurrent const queries
/// on one graph (or on different graphs) never share them.
struct DijkstraScratch {
  std::vector<NodeState> states;
  OpenSet open;
  BucketRing buckets;

  void reset(std::size_t node_count) {
    states.assign(node_count, NodeState{kUnreached, kNoNode, 0});
    open.reset(states.data());
  }
};

/// Settles nodes from `start` until `goal` is settled or nothing is left open; leaves each
/// reached node's distance and previous node in `states`. Queue: OpenSet or BucketRing.
template <typename Queue, typename Arc>
void settle(Queue& open, NodeState* const states, const std::uint32_t* const offsets, const Arc* const arcs,
            NodeId rows, NodeId start, NodeId goal) {
  constexpr bool kLazy = std::is_same_v<Queue, BucketRing>;
  states[start].distance = 0.0;
  open.push(start, 0.0);
  while (!open.empty()) {
    const auto [cost, current] = open.pop();
    if constexpr (kLazy) {
      if (cost != states[current].distance) {
        continue;  // superseded by a later improvement
      }
    }
    if (current == goal) {
      return;
    }
    if (current >= rows) {
      continue;  // placed after the index was built, so it has no ConnectivityEdge yet
    }
    // Only proven free moves between waypoints: never through a red or blue apple node.
    const Arc* arc = arcs + offsets[current];
    const Arc* const last = arcs + offsets[current + 1];
    for (; arc != last; ++arc) {
      const double candidate = cost + arc->weight_m;
      NodeState& next = states[arc->node];
      if (candidate < next.distance) {
        // Weights are >= 0, so a node improved here is either new or still open: a settled
        // one already holds a distance <= cost.
        [[maybe_unused]] const bool is_new = next.distance == kUnreached;
        next.distance = candidate;
        next.previous = current;
        if constexpr (kLazy) {
          open.push(arc->node, candidate);
        } else if (is_new) {
          open.push(arc->node, candidate);
        } else {
          open.decrease(arc->node, candidate);
        }
      }
    }
  }
}

DijkstraScratch& dijkstraScratch() {
  thread_local DijkstraScratch scratch;
  return scratch;
}

}  // namespace

std::string_view toString(NodeType type) { return type == NodeType::kApple ? "apple" : "waypoint"; }

std::string_view toString(NodeColour colour) {
  switch (colour) {
    case NodeColour::kRed:
      return "red";
    case NodeColour::kBlue:
      return "blue";
    case NodeColour::kGreen:
      return "green";
  }
  return "?";
}

std::string_view toString(NodeCreator creator) {
  switch (creator) {
    case NodeCreator::kGraspArm:
      return "grasp";
    case NodeCreator::kSearchArm:
      return "search";
    case NodeCreator::kPlanner:
      return "planner";
  }
  return "?";
}

std::string_view toString(EdgeType type) { return type == EdgeType::kConnectivity ? "connectivity" : "visibility"; }

std::string_view toString(ObservationOutcome outcome) {
  switch (outcome) {
    case ObservationOutcome::kNewRedNode:
      return "new red node";
    case ObservationOutcome::kNewBlueNode:
      return "new blue node";
    case ObservationOutcome::kUpdatedNode:
      return "updated node";
    case ObservationOutcome::kBlueTurnedRed:
      return "blue turned red";
    case ObservationOutcome::kOutsideWorkspace:
      return "outside the Grasp arm's workspace";
    case ObservationOutcome::kSuppressed:
      return "suppressed: place verified empty";
  }
  return "?";
}

std::string_view toString(PathStatus status) {
  switch (status) {
    case PathStatus::kFound:
      return "found";
    case PathStatus::kNoGraspArmNode:
      return "the Grasp arm is not in the graph yet";
    case PathStatus::kUnreachable:
      return "not connected to the Grasp arm's subgraph";
  }
  return "?";
}

SphericalShellWorkspace SphericalShellWorkspace::ur5(const Eigen::Vector3d& base_origin_world) {
  SphericalShellWorkspace workspace;
  workspace.centre = base_origin_world + Eigen::Vector3d(0.0, 0.0, 0.089159);
  workspace.inner_radius_m = 0.15;
  workspace.outer_radius_m = 0.85;
  return workspace;
}

double SphericalShellWorkspace::farthestTipReach(const core::UrInverseKinematics& ik) {
  const Eigen::Vector3d shoulder(0.0, 0.0, ik.dh().d1);
  const auto reach = [&](const core::JointVector6& q) { return (ik.forward(q).translation() - shoulder).norm(); };
  // 12 steps a joint (30 degrees) put a start within reach of the one maximum's basin; the
  // ascent from the best few then settles it to well under a millimetre.
  constexpr int kSteps = 12;
  constexpr double kPi = 3.14159265358979323846;
  std::vector<std::pair<double, core::JointVector6>> starts;
  core::JointVector6 q = core::JointVector6::Zero();
  for (int a = 0; a < kSteps; ++a) {
    for (int b = 0; b < kSteps; ++b) {
      for (int c = 0; c < kSteps; ++c) {
        for (int d = 0; d < kSteps; ++d) {
          q << 0.0, -kPi + 2.0 * kPi * a / kSteps, -kPi + 2.0 * kPi * b / kSteps, -kPi + 2.0 * kPi * c / kSteps,
              -kPi + 2.0 * kPi * d / kSteps, 0.0;
          starts.emplace_back(reach(q), q);
        }
      }
    }
  }
  constexpr std::size_t kAscents = 8;
  std::partial_sort(starts.begin(), starts.begin() + kAscents, starts.end(),
                    [](const auto& x, const auto& y) { return x.first > y.first; });
  double best = 0.0;
  for (std::size_t s = 0; s < kAscents; ++s) {
    auto [value, at] = starts[s];
    for (double step = 0.2; step > 1e-6;) {
      bool improved = false;
      for (int joint = 1; joint <= 4; ++joint) {
        for (const double delta : {step, -step}) {
          core::JointVector6 next = at;
          next[joint] += delta;
          const double r = reach(next);
          if (r > value) {
            value = r;
            at = next;
            improved = true;
          }
        }
      }
      if (!improved) step *= 0.5;
    }
    best = std::max(best, value);
  }
  return best;
}

SphericalShellWorkspace SphericalShellWorkspace::ofTipReach(const core::UrInverseKinematics& ik,
                                                            const Eigen::Vector3d& base_origin_world,
                                                            double beyond_tip_m) {
  if (!std::isfinite(beyond_tip_m) || beyond_tip_m < 0.0) {
    throw std::invalid_argument("SphericalShellWorkspace::ofTipReach: beyond_tip_m is " + number(beyond_tip_m) +
                                "; it must be >= 0 m (an apple's radius)");
  }
  SphericalShellWorkspace workspace = ur5(base_origin_world);
  workspace.centre = base_origin_world + Eigen::Vector3d(0.0, 0.0, ik.dh().d1);
  workspace.outer_radius_m = farthestTipReach(ik) + beyond_tip_m;
  return workspace;
}

void SphericalShellWorkspace::validate() const {
  if (!centre.allFinite()) {
    throw std::invalid_argument("SphericalShellWorkspace.centre is not finite");
  }
  if (!std::isfinite(inner_radius_m) || !std::isfinite(outer_radius_m) || inner_radius_m < 0.0 ||
      outer_radius_m <= inner_radius_m) {
    throw std::invalid_argument("SphericalShellWorkspace radii inner " + number(inner_radius_m) + " m, outer " +
                                number(outer_radius_m) + " m are invalid; need 0 <= inner < outer, finite");
  }
}

bool SphericalShellWorkspace::contains(const Eigen::Vector3d& point_world) const {
  const double distance = (point_world - centre).norm();
  return distance >= inner_radius_m && distance <= outer_radius_m;
}

WorkspacePredicate SphericalShellWorkspace::predicate() const {
  validate();
  return [shell = *this](const Eigen::Vector3d& point) { return shell.contains(point); };
}

void AppleGraphConfig::validate() const {
  requireNonNegative(association_distance_m, "association_distance_m");
  requireNonNegative(association_diameter_tolerance_m, "association_diameter_tolerance_m");
  requireNonNegative(waypoint_merge_distance_m, "waypoint_merge_distance_m");
  requireNonNegative(verified_empty_suppression_m, "verified_empty_suppression_m");
  requireNonNegative(max_approach_distance_m, "max_approach_distance_m");
  if (!std::isfinite(pinhole_range_share) || pinhole_range_share < 0.0 || pinhole_range_share > 1.0) {
    throw std::invalid_argument("AppleGraphConfig.pinhole_range_share is " + number(pinhole_range_share) +
                                "; it must lie in [0, 1] (a share of the range)");
  }
}

AppleGraph::AppleGraph(WorkspacePredicate workspace, AppleGraphConfig config)
    : workspace_(std::move(workspace)), config_(config) {
  if (!workspace_) {
    throw std::invalid_argument(
        "AppleGraph: the workspace predicate is empty; pass e.g. "
        "SphericalShellWorkspace::ur5(base).predicate()");
  }
  config_.validate();
}

const GraphNode& AppleGraph::node(NodeId id) const {
  if (id >= nodes_.size()) {
    throw std::out_of_range("AppleGraph: node id " + std::to_string(id) + " does not exist (valid: 0.." +
                            (nodes_.empty() ? std::string("none") : std::to_string(nodes_.size() - 1)) + ")");
  }
  return nodes_[id];
}

const std::vector<std::uint32_t>& AppleGraph::incidentEdges(NodeId id) const {
  static_cast<void>(node(id));
  return incident_[id];
}

bool AppleGraph::hasEdge(EdgeType type, NodeId from, NodeId to) const {
  if (from >= nodes_.size() || to >= nodes_.size()) {
    return false;
  }
  for (const std::uint32_t index : incident_[from]) {
    const GraphEdge& edge = edges_[index];
    if (edge.type != type) {
      continue;
    }
    if ((edge.from == from && edge.to == to) ||
        (type == EdgeType::kConnectivity && edge.from == to && edge.to == from)) {
      return true;
    }
  }
  return false;
}

void AppleGraph::requireNode(NodeId id, std::string_view what) const {
  if (id >= nodes_.size()) {
    throw std::invalid_argument(std::string(what) + ": node id " + std::to_string(id) + " does not exist (valid: 0.." +
                                (nodes_.empty() ? std::string("none") : std::to_string(nodes_.size() - 1)) + ")");
  }
}

NodeId AppleGraph::addNode(GraphNode node) {
  node.id = static_cast<NodeId>(nodes_.size());
  nodes_.push_back(node);
  incident_.emplace_back();
  return node.id;
}

void AppleGraph::addEdge(EdgeType type, NodeId from, NodeId to) {
  if (from == to || hasEdge(type, from, to)) {
    return;
  }
  GraphEdge edge;
  edge.type = type;
  edge.from = from;
  edge.to = to;
  edge.weight_m = (nodes_[from].location - nodes_[to].location).norm();
  const auto index = static_cast<std::uint32_t>(edges_.size());
  edges_.push_back(edge);
  incident_[from].push_back(index);
  incident_[to].push_back(index);
  if (type == EdgeType::kConnectivity) {
    addConnectivity(from, to, edge.weight_m);
  }
}

void AppleGraph::addConnectivity(NodeId a, NodeId b, double weight_m) {
  connectivity_links_.push_back({a, b, weight_m});
  connectivity_index_.invalidate();
}

const AppleGraph::ConnectivityIndex& AppleGraph::connectivityIndex() const {
  ConnectivityIndex& index = connectivity_index_;
  if (index.built_.load(std::memory_order_acquire)) {
    return index;
  }
  const std::lock_guard<std::mutex> lock(index.build_mutex_);
  if (index.built_.load(std::memory_order_relaxed)) {
    return index;  // another const caller built it while this one waited
  }
  const std::size_t count = nodes_.size();
  index.offsets_.assign(count + 1, 0);
  for (const ConnectivityLink& link : connectivity_links_) {
    ++index.offsets_[link.a + 1];
    ++index.offsets_[link.b + 1];
  }
  for (std::size_t i = 0; i < count; ++i) {
    index.offsets_[i + 1] += index.offsets_[i];
  }
  index.arcs_.resize(index.offsets_[count]);
  std::vector<std::uint32_t> cursor(index.offsets_.begin(), index.offsets_.end() - 1);
  index.min_weight_m_ = connectivity_links_.empty() ? 0.0 : std::numeric_limits<double>::infinity();
  index.max_weight_m_ = 0.0;
  index.total_weight_m_ = 0.0;
  for (const ConnectivityLink& link : connectivity_links_) {
    index.arcs_[cursor[link.a]++] = {link.b, link.weight_m};
    index.arcs_[cursor[link.b]++] = {link.a, link.weight_m};
    index.min_weight_m_ = std::min(index.min_weight_m_, link.weight_m);
    index.max_weight_m_ = std::max(index.max_weight_m_, link.weight_m);
    index.total_weight_m_ += link.weight_m;
  }
  index.built_.store(true, std::memory_order_release);
  return index;
}

NodeId AppleGraph::findNearest(double radius, const std::function<double(const GraphNode&)>& distance,
                               const std::function<bool(const GraphNode&)>& accept) const {
  NodeId best = kNoNode;
  double best_distance = radius;
  for (const GraphNode& candidate : nodes_) {
    const double d = distance(candidate);
    if (d <= best_distance && accept(candidate)) {
      best = candidate.id;
      best_distance = d;
    }
  }
  return best;
}

RayOffset splitAlongRay(const Eigen::Vector3d& camera, const Eigen::Vector3d& placed, const Eigen::Vector3d& offset) {
  RayOffset o;
  o.range = (placed - camera).norm();
  const Eigen::Vector3d ray = (placed - camera) / std::max(o.range, 1e-9);
  o.along = offset.dot(ray);
  o.across = (offset - o.along * ray).norm();
  return o;
}

double pinholeGatedDistance(const RayOffset& offset, double gate_m, double range_share) {
  return std::hypot(offset.across, offset.along * gate_m / std::max(gate_m, range_share * offset.range));
}

double AppleGraph::associationDistance(const GraphNode& node, const AppleObservation& observation,
                                       double gate_m) const {
  const Eigen::Vector3d offset = observation.location_world - node.location;
  double distance = offset.norm();
  if (observation.by_pinhole) {
    distance = std::min(distance, pinholeGatedDistance(splitAlongRay(observation.camera_world, observation.location_world, offset),
                                                       gate_m, config_.pinhole_range_share));
  }
  if (node.placed_by_pinhole) {
    distance = std::min(distance, pinholeGatedDistance(splitAlongRay(node.pinhole_camera, node.location, offset), gate_m,
                                                       config_.pinhole_range_share));
  }
  return distance;
}

NodeId AppleGraph::findAppleMatch(const AppleObservation& observation) const {
  const double gate = config_.association_distance_m;
  return findNearest(
      gate, [&](const GraphNode& candidate) { return associationDistance(candidate, observation, gate); },
      [&](const GraphNode& candidate) {
        if (candidate.type != NodeType::kApple) return false;
        // A pinhole placement's diameter was assumed, not measured: it says nothing about which fruit.
        if (observation.by_pinhole || candidate.placed_by_pinhole) return true;
        if (std::abs(candidate.estimated_diameter_m - observation.diameter_m) <= config_.association_diameter_tolerance_m) {
          return true;
        }
        // A centre inside the other's sphere is one fruit, whatever the sizes say: an apple seen
        // partly (leaves, the image's edge) measures small. On orchard_row seed 11 a first look
        // that measured one 4.5 cm across and a full view of it at 7 cm made two nodes 1.5 cm
        // apart; after the pick the other was travelled to and found empty 120 s later.
        const double larger_radius = 0.5 * std::max(candidate.estimated_diameter_m, observation.diameter_m);
        return (candidate.location - observation.location_world).norm() < larger_radius;
      });
}

void AppleGraph::fuse(GraphNode& node, const AppleObservation& observation) {
  if (observation.by_pinhole) {
    if (!node.placed_by_pinhole) {
      return;  // a depth placement stands; the pinhole look only confirms the apple is there
    }
    // Both pinhole: the range error grows with the range (the same diameter guess over a
    // smaller box), so the nearer look places the node instead of being averaged with a worse one.
    node.observations += 1;
    if ((observation.location_world - observation.camera_world).norm() <
        (node.location - node.pinhole_camera).norm()) {
      node.location = observation.location_world;
      node.pinhole_camera = observation.camera_world;
    }
    return;
  }
  if (node.placed_by_pinhole) {
    // The first depth placement replaces the pinhole ones, which were centimetres off in range.
    node.placed_by_pinhole = false;
    node.location = observation.location_world;
    node.estimated_diameter_m = observation.diameter_m;
    node.observations = 1;
    return;
  }
  // Running mean: every depth detection is equally trusted; the estimate settles as views accumulate.
  const double n = static_cast<double>(node.observations);
  node.location = (node.location * n + observation.location_world) / (n + 1.0);
  node.estimated_diameter_m = (node.estimated_diameter_m * n + observation.diameter_m) / (n + 1.0);
  node.observations += 1;
}

void AppleGraph::setVisibility(NodeId apple, NodeId viewpoint) {
  for (const std::uint32_t index : incident_[apple]) {
    GraphEdge& edge = edges_[index];
    if (edge.type != EdgeType::kVisibility || edge.to != apple) {
      continue;
    }
    if (edge.from == viewpoint) {
      return;
    }
    const double new_weight = (nodes_[viewpoint].location - nodes_[apple].location).norm();
    if (new_weight >= edge.weight_m) {
      return;
    }
    auto& old_list = incident_[edge.from];
    old_list.erase(std::remove(old_list.begin(), old_list.end(), index), old_list.end());
    edge.from = viewpoint;
    edge.weight_m = new_weight;
    incident_[viewpoint].push_back(index);
    return;
  }
  addEdge(EdgeType::kVisibility, viewpoint, apple);
}

ObservationResult AppleGraph::integrateObservation(const AppleObservation& observation) {
  requireFinite(observation.location_world, "AppleObservation.location_world");
  if (!std::isfinite(observation.diameter_m) || observation.diameter_m <= 0.0 ||
      observation.diameter_m > kMaxAppleDiameterM) {
    throw std::invalid_argument("AppleObservation.diameter_m is " + number(observation.diameter_m) +
                                "; it must lie in (0, 0.3] m");
  }
  if (observation.by_pinhole) {
    requireFinite(observation.camera_world, "AppleObservation.camera_world (of a pinhole placement)");
    if ((observation.location_world - observation.camera_world).norm() < 1e-3) {
      throw std::invalid_argument(
          "AppleObservation.camera_world lies on the apple it placed by the pinhole model; it must be the "
          "camera's position at capture (AppleObservations.camera_pose)");
    }
  }
  const bool by_grasp_arm = observation.arm == ObservingArm::kGraspArm;
  if (by_grasp_arm && grasp_arm_node_ == kNoNode) {
    throw std::logic_error(
        "AppleGraph: a Grasp-arm observation arrived before the Grasp arm was placed; call "
        "graspArmMoved() with its current position first");
  }
  if (!workspace_(observation.location_world)) {
    return {ObservationOutcome::kOutsideWorkspace, kNoNode};
  }

  const NodeId match = findAppleMatch(observation);
  if (match == kNoNode) {
    const double gate = config_.verified_empty_suppression_m;
    const NodeId empty = findNearest(
        gate, [&](const GraphNode& candidate) { return associationDistance(candidate, observation, gate); },
        [](const GraphNode& candidate) { return candidate.verified_empty; });
    if (empty != kNoNode) {
      return {ObservationOutcome::kSuppressed, empty};
    }
    GraphNode apple;
    apple.type = NodeType::kApple;
    apple.location = observation.location_world;
    apple.estimated_diameter_m = observation.diameter_m;
    apple.observations = 1;
    apple.created_at_s = observation.time_s;
    apple.placed_by_pinhole = observation.by_pinhole;
    if (observation.by_pinhole) apple.pinhole_camera = observation.camera_world;
    if (by_grasp_arm) {
      apple.colour = NodeColour::kRed;
      apple.created_by = NodeCreator::kGraspArm;
      const NodeId id = addNode(apple);
      addEdge(EdgeType::kVisibility, grasp_arm_node_, id);
      return {ObservationOutcome::kNewRedNode, id};
    }
    apple.colour = NodeColour::kBlue;
    apple.created_by = NodeCreator::kSearchArm;
    return {ObservationOutcome::kNewBlueNode, addNode(apple)};
  }

  GraphNode& node = nodes_[match];
  fuse(node, observation);
  if (!by_grasp_arm) {
    return {ObservationOutcome::kUpdatedNode, match};
  }
  if (node.colour == NodeColour::kBlue) {
    node.colour = NodeColour::kRed;
    node.proposed_approach = kNoNode;
    addEdge(EdgeType::kVisibility, grasp_arm_node_, match);
    return {ObservationOutcome::kBlueTurnedRed, match};
  }
  setVisibility(match, grasp_arm_node_);
  return {ObservationOutcome::kUpdatedNode, match};
}

GraspArmMoveResult AppleGraph::graspArmMoved(const Eigen::Vector3d& location_world, double time_s) {
  requireFinite(location_world, "graspArmMoved location");
  GraspArmMoveResult result;
  result.node = findNearest(config_.waypoint_merge_distance_m,
                            [&](const GraphNode& candidate) { return (candidate.location - location_world).norm(); },
                            [](const GraphNode& candidate) { return candidate.colour == NodeColour::kGreen; });
  if (result.node == kNoNode) {
    GraphNode waypoint;
    waypoint.type = NodeType::kWaypoint;
    waypoint.colour = NodeColour::kGreen;
    waypoint.location = location_world;
    waypoint.created_by = NodeCreator::kGraspArm;
    waypoint.created_at_s = time_s;
    result.node = addNode(waypoint);
    result.created = true;
  }
  if (grasp_arm_node_ != kNoNode) {
    addEdge(EdgeType::kConnectivity, grasp_arm_node_, result.node);
  }
  grasp_arm_node_ = result.node;
  return result;
}

void AppleGraph::markVerifiedEmpty(NodeId apple, NodeId reached_from) {
  requireNode(apple, "markVerifiedEmpty");
  GraphNode& node = nodes_[apple];
  if (node.colour != NodeColour::kRed) {
    throw std::invalid_argument("markVerifiedEmpty: node " + std::to_string(apple) + " is " +
                                std::string(toString(node.colour)) +
                                ", not red; only an apple the Grasp arm registered (red) can be verified empty");
  }
  if (reached_from != kNoNode) {
    requireNode(reached_from, "markVerifiedEmpty reached_from");
    if (nodes_[reached_from].colour != NodeColour::kGreen) {
      throw std::invalid_argument("markVerifiedEmpty: reached_from node " + std::to_string(reached_from) + " is " +
                                  std::string(toString(nodes_[reached_from].colour)) + ", not a green waypoint");
    }
  }
  node.type = NodeType::kWaypoint;
  node.colour = NodeColour::kGreen;
  node.verified_empty = true;
  // The visibility edge was the approach the arm just travelled: it is now a proven free move.
  for (const std::uint32_t index : incident_[apple]) {
    GraphEdge& edge = edges_[index];
    if (edge.type == EdgeType::kVisibility && edge.to == apple) {
      if (reached_from == kNoNode || reached_from == edge.from) {
        edge.type = EdgeType::kConnectivity;
        addConnectivity(edge.from, apple, edge.weight_m);
        return;
      }
      // Approached from elsewhere: the old view line was never travelled, so it is dropped.
      auto& old_list = incident_[edge.from];
      old_list.erase(std::remove(old_list.begin(), old_list.end(), index), old_list.end());
      edge.type = EdgeType::kConnectivity;
      edge.from = reached_from;
      edge.weight_m = (nodes_[reached_from].location - node.location).norm();
      incident_[reached_from].push_back(index);
      addConnectivity(reached_from, apple, edge.weight_m);
      return;
    }
  }
}

ProposalResult AppleGraph::connectProposedPath(NodeId from, NodeId target,
                                               const std::vector<Eigen::Vector3d>& waypoints_world, double time_s) {
  requireNode(from, "connectProposedPath from");
  requireNode(target, "connectProposedPath target");
  if (waypoints_world.empty()) {
    throw std::invalid_argument("connectProposedPath: no waypoints; a proposal needs at least its approach point");
  }
  for (std::size_t i = 0; i < waypoints_world.size(); ++i) {
    requireFinite(waypoints_world[i], "connectProposedPath waypoint " + std::to_string(i));
  }
  ProposalResult result;
  if (grasp_arm_node_ == kNoNode || !graspArmComponent()[from]) {
    result.reason = "start node " + std::to_string(from) + " is not in the Grasp arm's connected subgraph";
    return result;
  }
  if (nodes_[target].colour != NodeColour::kBlue) {
    result.reason = "target node " + std::to_string(target) + " is " + std::string(toString(nodes_[target].colour)) +
                    ", not a blue apple";
    return result;
  }
  for (std::size_t i = 0; i < waypoints_world.size(); ++i) {
    if (!workspace_(waypoints_world[i])) {
      result.reason = "waypoint " + std::to_string(i) + " lies outside the Grasp arm's workspace";
      return result;
    }
  }
  const double approach = (waypoints_world.back() - nodes_[target].location).norm();
  if (approach > config_.max_approach_distance_m) {
    result.reason = "the path ends " + number(approach) + " m from the apple; at most " +
                    number(config_.max_approach_distance_m) + " m allowed";
    return result;
  }
  NodeId previous = from;
  for (const Eigen::Vector3d& point : waypoints_world) {
    // The planner's first point is often the start node itself: no zero-length node for it.
    if ((point - nodes_[previous].location).norm() <= config_.waypoint_merge_distance_m) {
      continue;
    }
    GraphNode waypoint;
    waypoint.type = NodeType::kWaypoint;
    waypoint.colour = NodeColour::kGreen;
    waypoint.location = point;
    waypoint.created_by = NodeCreator::kPlanner;
    waypoint.created_at_s = time_s;
    const NodeId id = addNode(waypoint);
    addEdge(EdgeType::kConnectivity, previous, id);
    result.waypoints.push_back(id);
    previous = id;
  }
  nodes_[target].proposed_approach = previous;
  result.status = ProposalStatus::kConnected;
  return result;
}

std::vector<bool> AppleGraph::graspArmComponent() const {
  std::vector<bool> reached(nodes_.size(), false);
  if (grasp_arm_node_ == kNoNode) {
    return reached;
  }
  const ConnectivityIndex& index = connectivityIndex();
  const std::vector<std::uint32_t>& offsets = index.offsets();
  const std::vector<Arc>& arcs = index.arcs();
  std::vector<NodeId> stack{grasp_arm_node_};
  reached[grasp_arm_node_] = true;
  while (!stack.empty()) {
    const NodeId current = stack.back();
    stack.pop_back();
    if (current >= index.nodeCount()) {
      continue;
    }
    for (std::uint32_t i = offsets[current]; i < offsets[current + 1]; ++i) {
      if (!reached[arcs[i].node]) {
        reached[arcs[i].node] = true;
        stack.push_back(arcs[i].node);
      }
    }
  }
  return reached;
}

Subgraph AppleGraph::graspArmSubgraph() const {
  const std::vector<bool> reached = graspArmComponent();
  Subgraph subgraph;
  for (NodeId id = 0; id < nodes_.size(); ++id) {
    if (reached[id]) {
      subgraph.green.push_back(id);
    }
  }
  for (const GraphEdge& edge : edges_) {
    if (edge.type == EdgeType::kVisibility && reached[edge.from]) {
      subgraph.red.push_back(edge.to);
    }
  }
  std::sort(subgraph.red.begin(), subgraph.red.end());
  subgraph.red.erase(std::unique(subgraph.red.begin(), subgraph.red.end()), subgraph.red.end());
  return subgraph;
}

std::vector<NodeId> AppleGraph::loneNodes() const {
  std::vector<NodeId> lone;
  for (const GraphNode& candidate : nodes_) {
    if (candidate.colour == NodeColour::kBlue && candidate.proposed_approach == kNoNode) {
      lone.push_back(candidate.id);
    }
  }
  return lone;
}

GraphPath AppleGraph::shortestPath(NodeId target) const { return shortestPath(target, LegFilter{}); }

GraphPath AppleGraph::shortestPath(NodeId target, const LegFilter& allowed) const {
  static_cast<void>(node(target));
  GraphPath path;
  if (grasp_arm_node_ == kNoNode) {
    path.status = PathStatus::kNoGraspArmNode;
    return path;
  }
  // The green node Dijkstra must reach, and the last hop from it to the target.
  NodeId entry = kNoNode;
  double last_hop = 0.0;
  const GraphNode& goal = nodes_[target];
  switch (goal.colour) {
    case NodeColour::kGreen:
      entry = target;
      path.final_hop = FinalHop::kConnectivity;
      break;
    case NodeColour::kRed:
      for (const std::uint32_t index : incident_[target]) {
        const GraphEdge& edge = edges_[index];
        if (edge.type == EdgeType::kVisibility && edge.to == target) {
          entry = edge.from;
          last_hop = edge.weight_m;
        }
      }
      path.final_hop = FinalHop::kVisibility;
      break;
    case NodeColour::kBlue:
      entry = goal.proposed_approach;
      if (entry != kNoNode) {
        last_hop = (nodes_[entry].location - goal.location).norm();
      }
      path.final_hop = FinalHop::kProposedApproach;
      break;
  }
  if (entry == kNoNode) {
    path.status = PathStatus::kUnreachable;
    return path;
  }

  const ConnectivityIndex& index = connectivityIndex();
  const std::vector<std::uint32_t>& offsets = index.offsets();
  const std::vector<Arc>& arcs = index.arcs();
  const NodeId rows = static_cast<NodeId>(index.nodeCount());
  DijkstraScratch& scratch = dijkstraScratch();
  scratch.reset(nodes_.size());
  NodeState* const states = scratch.states.data();
  const double width = index.minWeight() / 2.0;
  if (allowed) {
    // Rare (a leg found blocked) and small: the rows filtered into a copy, walked by the heap.
    std::vector<std::uint32_t> kept_offsets(offsets.size(), 0);
    std::vector<Arc> kept_arcs;
    kept_arcs.reserve(arcs.size());
    for (NodeId from = 0; from < rows; ++from) {
      for (std::uint32_t a = offsets[from]; a < offsets[from + 1]; ++a) {
        if (allowed(from, arcs[a].node)) kept_arcs.push_back(arcs[a]);
      }
      kept_offsets[from + 1] = static_cast<std::uint32_t>(kept_arcs.size());
    }
    settle(scratch.open, states, kept_offsets.data(), kept_arcs.data(), rows, grasp_arm_node_, entry);
  } else if (width > 0.0 && index.maxWeight() / width <= kMaxBucketsPerEdge && index.totalWeight() / width < 0x1p52) {
    // The ring must hold every bucket the longest edge can reach, and bucket numbers must stay
    // exact integers in a double: otherwise (or with a zero-length edge) the heap does it.
    scratch.buckets.reset(width, static_cast<std::size_t>(index.maxWeight() / width) + 3);
    settle(scratch.buckets, states, offsets.data(), arcs.data(), rows, grasp_arm_node_, entry);
  } else {
    settle(scratch.open, states, offsets.data(), arcs.data(), rows, grasp_arm_node_, entry);
  }
  if (states[entry].distance == kUnreached) {
    path.status = PathStatus::kUnreachable;
    return path;
  }
  for (NodeId at = entry; at != kNoNode; at = states[at].previous) {
    path.nodes.push_back(at);
  }
  std::reverse(path.nodes.begin(), path.nodes.end());
  if (entry != target) {
    path.nodes.push_back(target);
  }
  path.length_m = states[entry].distance + last_hop;
  path.status = PathStatus::kFound;
  return path;
}

AppleGraph AppleGraph::fromParts(WorkspacePredicate workspace, AppleGraphConfig config, std::vector<GraphNode> nodes,
                                 const std::vector<GraphEdge>& edges, NodeId grasp_arm_node) {
  AppleGraph graph(std::move(workspace), config);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const GraphNode& node = nodes[i];
    const std::string name = "node " + std::to_string(i);
    if (node.id != i) {
      throw std::invalid_argument(name + " has id " + std::to_string(node.id) + "; ids must be 0, 1, 2, ... in order");
    }
    requireFinite(node.location, name + " location");
    const bool apple_colour = node.colour == NodeColour::kRed || node.colour == NodeColour::kBlue;
    if (apple_colour != (node.type == NodeType::kApple)) {
      throw std::invalid_argument(name + " is a " + std::string(toString(node.colour)) + " " +
                                  std::string(toString(node.type)) + "; apples are red or blue, waypoints are green");
    }
    if (node.verified_empty && node.colour != NodeColour::kGreen) {
      throw std::invalid_argument(name + " is verified empty but not green");
    }
    if (node.placed_by_pinhole) {
      requireFinite(node.pinhole_camera, name + " pinhole_camera");
      if (node.type != NodeType::kApple && !node.verified_empty) {
        throw std::invalid_argument(name + " is placed by the pinhole model but is a plain waypoint; only apples are placed");
      }
      if ((node.location - node.pinhole_camera).norm() < 1e-3) {
        throw std::invalid_argument(name + " is placed by the pinhole model from a camera on the node itself");
      }
    }
    if (node.proposed_approach != kNoNode &&
        (node.colour != NodeColour::kBlue || node.proposed_approach >= nodes.size() ||
         nodes[node.proposed_approach].colour != NodeColour::kGreen)) {
      throw std::invalid_argument(name +
                                  " has a proposed approach, but only a blue node may, and it must name a "
                                  "green node");
    }
    graph.nodes_.push_back(node);
    graph.incident_.emplace_back();
  }
  std::vector<int> visibility_count(nodes.size(), 0);
  for (std::size_t i = 0; i < edges.size(); ++i) {
    const GraphEdge& edge = edges[i];
    const std::string name = "edge " + std::to_string(i);
    if (edge.from >= nodes.size() || edge.to >= nodes.size() || edge.from == edge.to) {
      throw std::invalid_argument(name + " joins " + std::to_string(edge.from) + " and " + std::to_string(edge.to) +
                                  "; both must be distinct existing node ids");
    }
    const NodeColour from = nodes[edge.from].colour;
    const NodeColour to = nodes[edge.to].colour;
    if (edge.type == EdgeType::kConnectivity && (from != NodeColour::kGreen || to != NodeColour::kGreen)) {
      throw std::invalid_argument(name + " is a connectivity edge between " + std::string(toString(from)) + " and " +
                                  std::string(toString(to)) + " nodes; it must join two green nodes");
    }
    if (edge.type == EdgeType::kVisibility) {
      if (from != NodeColour::kGreen || to != NodeColour::kRed) {
        throw std::invalid_argument(name + " is a visibility edge from a " + std::string(toString(from)) + " to a " +
                                    std::string(toString(to)) + " node; it must go from a green node to a red one");
      }
      if (++visibility_count[edge.to] > 1) {
        throw std::invalid_argument(name + " is a second visibility edge of red node " + std::to_string(edge.to) +
                                    "; a red node has exactly one");
      }
    }
    if (graph.hasEdge(edge.type, edge.from, edge.to)) {
      throw std::invalid_argument(name + " repeats an earlier edge between " + std::to_string(edge.from) + " and " +
                                  std::to_string(edge.to));
    }
    graph.addEdge(edge.type, edge.from, edge.to);
  }
  for (const GraphNode& node : graph.nodes_) {
    if (node.colour == NodeColour::kRed && visibility_count[node.id] != 1) {
      throw std::invalid_argument("red node " + std::to_string(node.id) +
                                  " has no visibility edge; every red node is seen from a green node");
    }
  }
  if (grasp_arm_node != kNoNode &&
      (grasp_arm_node >= nodes.size() || nodes[grasp_arm_node].colour != NodeColour::kGreen)) {
    throw std::invalid_argument("the Grasp arm's node " + std::to_string(grasp_arm_node) +
                                " is not a green node of the graph");
  }
  graph.grasp_arm_node_ = grasp_arm_node;
  return graph;
}

}  // namespace coharvest::planning
