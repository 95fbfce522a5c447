#pragma once

// Child processes of coharvest_launch. Every child runs in one process group of its own (so a
// signal reaches all of them and none is left behind) and gets PR_SET_PDEATHSIG(SIGKILL) (so
// it dies with the launcher even when the launcher is killed with SIGKILL).

#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

#include "launch_plan.hpp"

namespace coharvest::apps::launch {

/// How a child ended.
struct ChildExit {
  std::string name;
  int exit_code = -1;  ///< -1 when killed by a signal
  int signal = 0;
  [[nodiscard]] std::string describe() const;  ///< "exit code 2", "killed by signal 9 (Killed)"
  [[nodiscard]] bool clean() const { return exit_code == 0; }
};

class Supervisor {
 public:
  Supervisor() = default;
  ~Supervisor();
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  /// Starts `spec` (log appended); throws std::runtime_error when fork/exec setup fails.
  void start(const ChildSpec& spec);
  /// Reaps every child that exited since the last call.
  [[nodiscard]] std::vector<ChildExit> poll();
  /// SIGTERM to every child, SIGKILL to what is left after `grace_s`; reaps all.
  void shutdown(double grace_s);
  [[nodiscard]] bool running(const std::string& name) const;
  /// The pid of the running child `name`, -1 when none runs (tests kill children by it).
  [[nodiscard]] pid_t pid(const std::string& name) const;
  [[nodiscard]] std::size_t runningCount() const;
  /// The process group of the children (0 before the first start).
  [[nodiscard]] pid_t processGroup() const { return group_; }
  [[nodiscard]] int restarts(const std::string& name) const;
  void countRestart(const std::string& name);

 private:
  struct Running {
    ChildSpec spec;
    pid_t pid = -1;
    int restarts = 0;
  };
  std::vector<Running> children_;
  pid_t group_ = 0;
};

}  // namespace coharvest::apps::launch
