#pragma once

// What coharvest_launch starts, as plain values: the options after validation and the command
// line of every child. Kept apart from the process handling so tests can check it directly.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace coharvest::apps::launch {

struct LaunchOptions {
  std::filesystem::path scene;
  std::optional<std::uint64_t> seed;
  double rtf = 1.0;             ///< the simulator's real-time factor; 0 = as fast as possible
  double timeout_s = 600.0;     ///< sim seconds (wall seconds until the sim clock is seen)
  double wall_timeout_s = 0.0;  ///< a wall-clock guard on top; 0 = none
  std::filesystem::path report_dir;
  bool record = false;
  bool restart_on_crash = false;
  int max_restarts = 3;               ///< per child, with --restart-on-crash
  std::optional<int> domain;          ///< default: derived from the pid (domainForPid)
  std::filesystem::path bin_dir;      ///< where the child binaries are; default: next to coharvest_launch
  std::filesystem::path config_dir;   ///< arm configs <role>_arm.yaml; default: the shipped deploy/config
  double grace_s = 5.0;               ///< SIGTERM -> SIGKILL
  double progress_period_s = 3.0;
  int camera_snapshots = 8;           ///< camera frames with boxes in the report; 0: none (no frame traffic)
  /// Appended to coharvest_sim's command line as given (fault scenarios: --drop-frames 0.3 ...);
  /// the simulator validates them, and a bad one ends the run as its config_error.
  std::vector<std::string> sim_args;
};

/// A DDS domain for this run: parallel runs (different pids) land on different domains with
/// high probability, and never on 0, where people run their tools by default.
[[nodiscard]] int domainForPid(long pid);

struct ChildSpec {
  std::string name;               ///< "sim", "grasp_arm", "search_arm", "coordinator", "recorder"
  std::vector<std::string> argv;  ///< argv[0] is the binary's full path
  std::filesystem::path log;      ///< stdout + stderr
  /// The run ends when this child exits (the coordinator: it exits when the harvest is done).
  bool ends_run = false;
  /// "NAME=value" entries set in the child's environment on top of the launcher's.
  std::vector<std::string> environment{};
};

/// The RTPS participant id of the `restart_index`-th restart of the run (0 for the first, of
/// whichever child): ids from 20 up, above the ones Fast DDS hands out to the run's first
/// participants, each used once, so a restarted child never takes over the shared-memory port of
/// the process it replaces (transport::kDdsParticipantIdEnv). Empty once the ids run out (the
/// child then lets Fast DDS choose).
[[nodiscard]] std::optional<int> restartParticipantId(int restart_index);

/// The children in start order. Throws core::InputError naming the binary when one is missing
/// from `options.bin_dir` or the arm config is missing from `options.config_dir`.
[[nodiscard]] std::vector<ChildSpec> planChildren(const LaunchOptions& options, int domain);

/// Where the coordinator keeps its journal in a run directory.
[[nodiscard]] std::filesystem::path journalPath(const LaunchOptions& options);

}  // namespace coharvest::apps::launch
