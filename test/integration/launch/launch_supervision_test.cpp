// coharvest_launch as a process (inside run_isolated.sh: it opens a DDS participant): bad input
// stops it with exit 2 before any child exists; with stand-in children (FakeChild shell scripts
// in a --bin-dir) a refused configuration, Ctrl-C and a crash with --restart-on-crash all end
// with no child left in the children's process group.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string readFile(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// coharvest_launch in a process group of its own (like a shell job), output in files.
class Launcher {
 public:
  Launcher(std::vector<std::string> args, const fs::path& dir) : out_(dir / "launch.out"), err_(dir / "launch.err") {
    args.insert(args.begin(), COHARVEST_LAUNCH);
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::string out = out_.string();
    const std::string err = err_.string();
    pid_ = fork();
    if (pid_ == 0) {
      setpgid(0, 0);
      const int o = open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(o, STDOUT_FILENO);
      dup2(e, STDERR_FILENO);
      execv(argv[0], argv.data());
      _exit(127);
    }
    setpgid(pid_, pid_);
  }
  ~Launcher() {
    if (pid_ > 0) {
      killpg(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  Launcher(const Launcher&) = delete;
  Launcher& operator=(const Launcher&) = delete;

  /// Exit code, 128 + signal, or -1 when it did not end within `timeout` (hang guard).
  int wait(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(20ms);
    }
    return -1;
  }
  /// The children's process group once the launcher announced it, else 0.
  pid_t childGroup(std::chrono::milliseconds timeout) const {
    const std::regex line("children in process group ([0-9]+)");
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      std::smatch match;
      const std::string text = readFile(out_);
      if (std::regex_search(text, match, line)) return static_cast<pid_t>(std::stol(match[1]));
      std::this_thread::sleep_for(20ms);
    }
    return 0;
  }
  void signal(int sig) const { kill(pid_, sig); }
  [[nodiscard]] pid_t pid() const { return pid_; }
  [[nodiscard]] std::string out() const { return readFile(out_); }
  [[nodiscard]] std::string err() const { return readFile(err_); }

 private:
  fs::path out_;
  fs::path err_;
  pid_t pid_ = -1;
};

// No process is left in group `group`. A grandchild killed with its group is reaped by init
// a moment later, so wait a little (until the group is gone, 10 s at most).
bool groupEmpty(pid_t group) {
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (killpg(group, 0) != 0 && errno == ESRCH) return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

class LaunchSupervisionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("coharvest_launch_it_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "bin");
    fs::create_directories(dir_ / "config");
    std::ofstream(dir_ / "config" / "grasp_arm.yaml") << "# stand-in\n";
    std::ofstream(dir_ / "config" / "search_arm.yaml") << "# stand-in\n";
  }
  void TearDown() override {
    if (HasFailure()) {
      std::cerr << "kept " << dir_ << "\n";
    } else {
      fs::remove_all(dir_);
    }
  }
  // A stand-in child binary: a shell script with `body`.
  void fakeChild(const std::string& name, const std::string& body) {
    const fs::path path = dir_ / "bin" / name;
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    fs::permissions(path, fs::perms::owner_all);
  }
  std::vector<std::string> args(std::vector<std::string> extra = {}) {
    std::vector<std::string> a{"--scene", std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/paper_two_apples.yaml",
                               "--report", (dir_ / "run").string(), "--bin-dir", (dir_ / "bin").string(),
                               "--config-dir", (dir_ / "config").string(), "--grace-s", "2"};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  }
  fs::path dir_;
};

TEST_F(LaunchSupervisionTest, BadSceneFileIsNamedAndNoChildStarts) {
  const fs::path scene = dir_ / "broken_scene.yaml";
  std::ofstream(scene) << "name: broken\narms:\n  grasp:\n    base_xyz: [0, 0]\n";
  fakeChild("coharvest_sim", "exec sleep 600");
  Launcher launcher({"--scene", scene.string(), "--report", (dir_ / "run").string(), "--bin-dir",
                     (dir_ / "bin").string(), "--config-dir", (dir_ / "config").string()},
                    dir_);
  const pid_t group = launcher.pid();
  EXPECT_EQ(launcher.wait(60s), 2);
  EXPECT_NE(launcher.err().find(scene.string()), std::string::npos) << launcher.err();
  EXPECT_TRUE(groupEmpty(group));
  EXPECT_FALSE(fs::exists(dir_ / "run" / "logs" / "sim.log"));
}

TEST_F(LaunchSupervisionTest, ChildRefusingItsConfigurationStopsTheRunWithExit2AndNoOrphans) {
  fakeChild("coharvest_sim", "exec sleep 600");
  fakeChild("coharvest_arm", "exec sleep 600");
  fakeChild("coharvest_coordinator", "sleep 1; echo 'coordinator.yaml: field x is bad' >&2; exit 2");
  Launcher launcher(args(), dir_);
  const pid_t group = launcher.childGroup(60s);
  ASSERT_GT(group, 0) << launcher.out();
  EXPECT_EQ(launcher.wait(120s), 2) << launcher.out() << launcher.err();
  EXPECT_NE(launcher.err().find("field x is bad"), std::string::npos) << launcher.err();
  EXPECT_TRUE(groupEmpty(group)) << "children left in process group " << group;
  const std::string report = readFile(dir_ / "run" / "report.json");
  EXPECT_NE(report.find("\"exit_reason\": \"config_error:coordinator\""), std::string::npos) << report;
  EXPECT_TRUE(fs::exists(dir_ / "run" / "report.html"));
}

TEST_F(LaunchSupervisionTest, CtrlCStopsEveryChild) {
  fakeChild("coharvest_sim", "exec sleep 600");
  fakeChild("coharvest_arm", "exec sleep 600");
  // A child that ignores SIGTERM must still go (SIGKILL after the grace period).
  fakeChild("coharvest_coordinator", "trap '' TERM; while true; do sleep 1; done");
  Launcher launcher(args(), dir_);
  const pid_t group = launcher.childGroup(60s);
  ASSERT_GT(group, 0) << launcher.out();
  launcher.signal(SIGINT);
  EXPECT_EQ(launcher.wait(120s), 130) << launcher.out() << launcher.err();
  EXPECT_TRUE(groupEmpty(group)) << "children left in process group " << group;
  EXPECT_NE(readFile(dir_ / "run" / "report.json").find("\"exit_reason\": \"interrupted\""), std::string::npos);
}

TEST_F(LaunchSupervisionTest, CrashedArmIsRestartedAndTheRunFinishes) {
  fakeChild("coharvest_sim", "exec sleep 600");
  // Each arm crashes on its first start (like a kill -9), then runs.
  // Each start notes the participant id it was given ("auto" when none).
  fakeChild("coharvest_arm", "echo \"${COHARVEST_DDS_PARTICIPANT_ID:-auto}\" >> \"" + (dir_ / "ids_").string() +
                                 "$2\"; m=\"" + (dir_ / "crashed_").string() +
                                 "$2\"; if [ ! -f \"$m\" ]; then touch \"$m\"; kill -9 $$; fi; exec sleep 600");
  fakeChild("coharvest_coordinator", "sleep 3; exit 0");
  // An id exported in the user's shell must not reach the children: all would ask for it.
  setenv("COHARVEST_DDS_PARTICIPANT_ID", "7", 1);
  Launcher launcher(args({"--restart-on-crash"}), dir_);
  unsetenv("COHARVEST_DDS_PARTICIPANT_ID");
  const pid_t group = launcher.childGroup(60s);
  ASSERT_GT(group, 0);
  EXPECT_EQ(launcher.wait(120s), 0) << launcher.out() << launcher.err();
  EXPECT_TRUE(groupEmpty(group));
  const std::string out = launcher.out();
  EXPECT_NE(out.find("restarted grasp_arm"), std::string::npos) << out;
  EXPECT_NE(out.find("restarted search_arm"), std::string::npos) << out;
  EXPECT_NE(out.find("ignoring COHARVEST_DDS_PARTICIPANT_ID=7"), std::string::npos) << out;
  const std::string report = readFile(dir_ / "run" / "report.json");
  EXPECT_NE(report.find("\"exit_reason\": \"finished\""), std::string::npos) << report;
  EXPECT_NE(report.find("\"grasp_arm\": 1"), std::string::npos) << report;
  // First starts let Fast DDS choose; each restart got an id of its own, never one a killed
  // process had (its shared-memory port would be a zombie the peers still write to).
  const std::string grasp_ids = readFile(dir_ / "ids_grasp");
  const std::string search_ids = readFile(dir_ / "ids_search");
  const std::regex restarted_id(R"(auto\n(2[01])\n)");
  std::smatch grasp_match;
  std::smatch search_match;
  ASSERT_TRUE(std::regex_match(grasp_ids, grasp_match, restarted_id)) << grasp_ids;
  ASSERT_TRUE(std::regex_match(search_ids, search_match, restarted_id)) << search_ids;
  EXPECT_NE(grasp_match[1].str(), search_match[1].str());
}

TEST_F(LaunchSupervisionTest, CrashWithoutRestartEndsTheRun) {
  fakeChild("coharvest_sim", "sleep 1; kill -9 $$");
  fakeChild("coharvest_arm", "exec sleep 600");
  fakeChild("coharvest_coordinator", "exec sleep 600");
  Launcher launcher(args(), dir_);
  const pid_t group = launcher.childGroup(60s);
  ASSERT_GT(group, 0);
  EXPECT_EQ(launcher.wait(120s), 1) << launcher.out() << launcher.err();
  EXPECT_TRUE(groupEmpty(group));
  EXPECT_NE(readFile(dir_ / "run" / "report.json").find("\"exit_reason\": \"crash:sim\""), std::string::npos);
}

}  // namespace
