#pragma once

// What coharvest_launch learns about a run from the bus (ground truth, sim clock, FSM states,
// the Grasp arm's commands and statuses, both arms' observations, detections and camera
// frames), and the report it writes from that: report.json, timeline.png, camera snapshots and
// report.html. Fed with plain messages, so tests need no DDS.

#include <cstdint>
#include <deque>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "coharvest/transport/message_traits.hpp"

namespace coharvest::apps::launch {

namespace m = coharvest_msgs::msg;

/// Nearest-rank percentiles of a sample: {"count", "p50", "p90", "max", "mean"} (nulls when empty).
[[nodiscard]] nlohmann::ordered_json percentiles(std::vector<double> values);

/// An observation counts as a true positive within this distance of a true apple centre.
inline constexpr double kDetectionMatchRadiusM = 0.05;

/// A camera frame with the detection boxes drawn on it, saved at a key moment of the run.
struct CameraSnapshot {
  std::string file;    ///< relative to the report directory
  std::string arm;     ///< "grasp", "search"
  std::string moment;  ///< "scan_start", "approach_start"
  double stamp_s = 0.0;
  std::size_t detections = 0;
};

struct FsmSegment {
  std::string arm;    ///< "grasp", "search"
  std::string state;  ///< "APPROACHING"
  double start_s = 0.0;
};

class RunMonitor {
 public:
  void onClock(const m::SimClock& clock);
  void onGroundTruth(const m::SimGroundTruth& truth);
  void onFsmState(const m::FsmState& state);
  void onGraspCommand(const m::ArmCommand& command);
  void onGraspStatus(const m::ArmStatus& status);
  /// Received now (sim time of the latest clock): matched against ground truth in toJson().
  void onObservations(const m::AppleObservations& observations);
  /// `arm` is "grasp" or "search". Detections of a frame seen after a SCANNING start (either
  /// arm) or an APPROACHING start (Grasp arm) are drawn on that frame and saved as a PNG in
  /// the snapshot directory, once per moment, at most `max` in all.
  void onDetections(const std::string& arm, const m::Detections& detections);
  void onFrame(const std::string& arm, const m::RgbdFrame& frame);
  /// No snapshots are taken until this is called with max > 0.
  void enableSnapshots(const std::filesystem::path& dir, int max);
  [[nodiscard]] bool snapshotsWanted() const { return snapshot_max_ > 0 && static_cast<int>(snapshots_.size()) < snapshot_max_; }
  [[nodiscard]] const std::vector<CameraSnapshot>& snapshots() const { return snapshots_; }

  [[nodiscard]] bool clockSeen() const { return sim_time_s_.has_value(); }
  [[nodiscard]] double simTime() const { return sim_time_s_.value_or(0.0); }
  [[nodiscard]] double realTimeFactor() const { return rtf_; }
  [[nodiscard]] int applesTotal() const { return apples_total_; }
  [[nodiscard]] int applesReachable() const { return apples_reachable_; }
  [[nodiscard]] int applesPicked() const { return static_cast<int>(in_bin_.size()); }
  /// Of the apples in the bin, those the ground truth counts reachable: the pick rate's
  /// numerator (the arm also picks apples the simulator's conservative check calls unreachable).
  [[nodiscard]] int reachableApplesPicked() const;
  [[nodiscard]] int applesDropped() const { return apples_dropped_; }
  [[nodiscard]] int falsePicks() const { return false_picks_; }
  [[nodiscard]] const std::vector<double>& cycleTimes() const { return cycle_times_s_; }
  [[nodiscard]] std::uint32_t collisions() const { return search_collisions_ + grasp_collisions_; }
  [[nodiscard]] const std::vector<FsmSegment>& timeline() const { return timeline_; }
  /// "grasp:APPROACHING search:CONNECTING", or "" before the coordinator spoke.
  [[nodiscard]] std::string currentStates() const;
  /// One progress line for the terminal.
  [[nodiscard]] std::string progressLine(double wall_s) const;

  struct Meta {
    std::string scene;
    std::optional<std::uint64_t> seed;
    double wall_time_s = 0.0;
    std::string exit_reason;
    int domain = 0;
    std::map<std::string, int> restarts;
    std::vector<std::string> crashes;  ///< "grasp_arm: killed by signal 9 (Killed)"
  };
  [[nodiscard]] nlohmann::ordered_json toJson(const Meta& meta) const;

 private:
  std::optional<double> sim_time_s_;
  double rtf_ = 0.0;
  std::optional<double> harvest_start_s_;
  double last_pick_s_ = 0.0;
  int apples_total_ = 0;
  int apples_reachable_ = 0;
  int apples_dropped_ = 0;
  int false_picks_ = 0;
  std::set<std::uint64_t> in_bin_;
  std::vector<double> cycle_times_s_;
  std::uint32_t search_collisions_ = 0;
  std::uint32_t grasp_collisions_ = 0;
  std::vector<FsmSegment> timeline_;
  std::map<std::string, std::string> current_;
  std::map<std::uint64_t, m::ArmCommandType> grasp_commands_;
  std::set<std::uint64_t> judged_;

  struct SeenApple {
    std::string arm;
    double x = 0.0, y = 0.0, z = 0.0;
    double delay_s = 0.0;  ///< receipt minus capture, sim time
  };
  std::vector<SeenApple> observed_;
  std::map<std::string, std::vector<double>> observation_delay_s_;
  std::map<std::string, std::vector<double>> detection_delay_s_;
  struct TrueApple {
    double x = 0.0, y = 0.0, z = 0.0;  ///< where it hung (frozen once it leaves the stem)
    bool reachable = false;
  };
  std::map<std::uint64_t, TrueApple> true_apples_;

  struct Frame {
    std::uint64_t sequence = 0;
    double stamp_s = 0.0;
    int width = 0;
    int height = 0;
    std::vector<std::uint8_t> bgr;
  };
  void saveSnapshot(const std::string& arm, const std::string& moment, const Frame& frame, const m::Detections& d);
  std::filesystem::path snapshot_dir_;
  int snapshot_max_ = 0;
  std::map<std::string, std::string> pending_moment_;          ///< arm -> moment awaiting its detections
  std::map<std::string, std::deque<Frame>> frames_;            ///< recent frames while a moment is pending
  std::map<std::string, m::Detections> detections_waiting_;    ///< arrived before their frame
  std::vector<CameraSnapshot> snapshots_;
};

/// Both arms' FSM states over sim time as coloured bands (PNG). Throws core::InputError when
/// the file cannot be written.
void writeTimelinePng(const std::vector<FsmSegment>& timeline, double end_s, const std::filesystem::path& path);

/// report.html beside report.json: the numbers and the pictures found in `dir` (graph,
/// timeline, and the camera snapshots listed in report["camera_snapshots"]).
void writeReportHtml(const nlohmann::ordered_json& report, const std::filesystem::path& dir);

/// What a person reads on the terminal when the run ends: apples picked of reachable, drops,
/// false picks, collisions, sim and wall time, why the run ended, and where report.html is,
/// from report.json's numbers (a missing number shows as "?"). Several lines, newline-ended.
[[nodiscard]] std::string runSummary(const nlohmann::ordered_json& report, const std::filesystem::path& dir);

}  // namespace coharvest::apps::launch
