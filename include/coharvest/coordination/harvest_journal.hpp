#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "coharvest/coordination/journal.hpp"
#include "coharvest/planning/apple_graph.hpp"

namespace coharvest::coordination {

enum class ArmRole : std::uint8_t { kGrasp, kSearch };
[[nodiscard]] std::string_view toString(ArmRole role);

/// What the harvest has achieved beyond the graph itself: the coordinator's memory of which
/// apples are in the bin, which were given up, and which commands were issued.
struct HarvestProgress {
  std::set<planning::NodeId> picked;                  ///< apple nodes whose apple is in the bin
  std::map<planning::NodeId, std::string> abandoned;  ///< apple node -> why it cannot be picked
  /// Blue node -> why the Search arm found no path to it. Not a verdict on the apple: the Grasp
  /// arm may still register it (red) and pick it, and a later path request may connect it
  /// (orchard_row seed 12: five blue nodes given up 8 s into the run, against the scan grid's
  /// far green nodes, later turned red and were never tried while this counted as abandoned).
  std::map<planning::NodeId, std::string> unconnected;
  std::uint64_t last_command_id = 0;                  ///< command ids are never reused
  std::map<ArmRole, std::string> fsm_state;           ///< last recorded state per arm
  /// Target of the Grasp arm's latest approach_and_grasp command: the apple in its cup when it
  /// reports holding one after a crash (kNoNode before the first approach).
  planning::NodeId grasp_target = planning::kNoNode;
  /// Apple nodes a Search-arm path (In-Image RRT-Connect) connected to the Grasp arm's
  /// subgraph. Kept here because the graph forgets the proposal once the node turns red.
  std::set<planning::NodeId> connected_by_path;
  double last_time_s = 0.0;                           ///< latest time stamp recorded
};

/// What happened when the journal was opened.
struct RecoveryReport {
  std::size_t records_replayed = 0;
  std::uintmax_t dropped_bytes = 0;
  std::string tail_problem;  ///< non-empty when a torn or corrupt tail was cut off
};

/// The coordinator's crash-safe state: an AppleGraph plus HarvestProgress, rebuilt at start by
/// replaying the journal, and changed only through the methods below, each of which records
/// the change durably before returning (so the caller acts on it only once it is on disk).
///
/// Graph changes are journalled as the operations that made them (observation, move, proposal,
/// verified empty). AppleGraph is deterministic, so replaying them rebuilds the same graph with
/// the same node ids, bit for bit; changes that left the graph as it was are not recorded.
class HarvestJournal {
 public:
  /// Opens or creates the journal at `path` and replays it. Throws core::InputError naming the
  /// file and the record when a checksummed record cannot be replayed (the journal belongs to
  /// another configuration, or was edited).
  HarvestJournal(const std::filesystem::path& path, planning::WorkspacePredicate workspace,
                 planning::AppleGraphConfig config = {}, bool durable = true);

  [[nodiscard]] const planning::AppleGraph& graph() const { return graph_; }
  [[nodiscard]] const HarvestProgress& progress() const { return progress_; }
  [[nodiscard]] const RecoveryReport& recovery() const { return recovery_; }

  planning::ObservationResult observe(const planning::AppleObservation& observation);
  planning::GraspArmMoveResult graspArmMoved(const Eigen::Vector3d& location_world, double time_s);
  void verifiedEmpty(planning::NodeId apple, planning::NodeId reached_from, double time_s);
  planning::ProposalResult connectProposedPath(planning::NodeId from, planning::NodeId target,
                                               const std::vector<Eigen::Vector3d>& waypoints_world, double time_s);
  /// The apple of `apple` is in the bin. Throws std::invalid_argument unless it is an apple node
  /// (or one verified empty since).
  void applePicked(planning::NodeId apple, double time_s);
  /// Gives up on an apple (e.g. every approach failed); `reason` is kept for the report.
  void appleAbandoned(planning::NodeId apple, const std::string& reason, double time_s);
  /// The Search arm gave up connecting the blue node `apple` for now; `reason` is kept for the report.
  void blueUnconnected(planning::NodeId apple, const std::string& reason, double time_s);
  /// Reserves the next command id for `arm` and records it; returns it.
  std::uint64_t commandIssued(ArmRole arm, const std::string& kind, planning::NodeId target, double time_s);
  void fsmState(ArmRole arm, const std::string& state, double time_s);

 private:
  void apply(const JournalRecord& record);
  void record(const std::string& payload);
  /// Records `kind apple time reason` and keeps the reason in `reasons` (abandon, unconnected).
  void recordReason(std::string_view kind, planning::NodeId apple, const std::string& reason, double time_s,
                    std::map<planning::NodeId, std::string>& reasons);

  std::filesystem::path path_;
  planning::AppleGraph graph_;
  HarvestProgress progress_;
  RecoveryReport recovery_;
  std::unique_ptr<JournalWriter> writer_;
};

}  // namespace coharvest::coordination
