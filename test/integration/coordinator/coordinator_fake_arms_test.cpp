// coharvest_coordinator against fake_arms over real Fast DDS (run inside run_isolated.sh): the
// seed paper's two-apple case end to end, then the same with the coordinator killed by SIGKILL
// mid-run and restarted on its journal.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace {

using namespace std::chrono_literals;

// A child process with stdout and stderr in a file; killed (SIGKILL) if still running at the end.
class Child {
 public:
  Child(std::vector<std::string> argv, const std::filesystem::path& log) {
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd >= 0) {
        dup2(fd, STDOUT_FILENO);
        dup2(fd, STDERR_FILENO);
        close(fd);
      }
      std::vector<char*> args;
      for (std::string& arg : argv) args.push_back(arg.data());
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~Child() { signal(SIGKILL); }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  /// Exit status once it exited within `timeout`, -1 if it is still running (a hang guard).
  int wait(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (pid_ > 0) {
      int status = 0;
      const pid_t done = waitpid(pid_, &status, WNOHANG);
      if (done == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      if (std::chrono::steady_clock::now() >= deadline) return -1;
      std::this_thread::sleep_for(20ms);
    }
    return -1;
  }
  void signal(int sig) {
    if (pid_ <= 0) return;
    ::kill(pid_, sig);
    if (sig == SIGKILL) {
      int status = 0;
      waitpid(pid_, &status, 0);
      pid_ = -1;
    }
  }

 private:
  pid_t pid_ = -1;
};

std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::vector<std::string> lines(const std::filesystem::path& path) {
  std::vector<std::string> out;
  std::istringstream in(readFile(path));
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

int countLines(const std::vector<std::string>& all, const std::string& line) {
  int n = 0;
  for (const std::string& l : all) n += l == line ? 1 : 0;
  return n;
}

bool waitForLine(const std::filesystem::path& path, const std::string& line, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (countLines(lines(path), line) > 0) return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

class CoordinatorFakeArmsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("coharvest_coordinator_it_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    events_ = dir_ / "events.txt";
    journal_ = dir_ / "coordinator.journal";
  }
  void TearDown() override {
    if (!HasFailure()) std::filesystem::remove_all(dir_);
    else std::cerr << "logs kept in " << dir_ << "\n";
  }
  // `work_s`: how long each fake command takes (wall).
  std::unique_ptr<Child> startArms(const std::string& work_s = "0.15") {
    auto arms = std::make_unique<Child>(
        std::vector<std::string>{COHARVEST_FAKE_ARMS, "--events", events_.string(), "--work-s", work_s},
        dir_ / "fake_arms.log");
    EXPECT_TRUE(waitForLine(events_, "READY", 60s));
    return arms;
  }
  std::unique_ptr<Child> startCoordinator() {
    return std::make_unique<Child>(
        std::vector<std::string>{COHARVEST_COORDINATOR, "--journal", journal_.string(), "--grasp-start", "0,0.4,0.5",
                                 "--grasp-base", "0,0,0", "--report-graph", (dir_ / "report").string()},
        dir_ / "coordinator.log");
  }
  std::vector<std::string> stopArms(Child& arms) {
    arms.signal(SIGTERM);
    EXPECT_EQ(arms.wait(30s), 0);
    return lines(events_);
  }

  std::filesystem::path dir_;
  std::filesystem::path events_;
  std::filesystem::path journal_;
};

TEST_F(CoordinatorFakeArmsTest, SeedPaperTwoApplesBothPickedOnce) {
  auto arms = startArms();
  auto coordinator = startCoordinator();
  // Generous: the run takes ~5 s; a loaded 2-core machine may take several times that.
  const int code = coordinator->wait(180s);
  const std::vector<std::string> events = stopArms(*arms);
  ASSERT_EQ(code, 0) << readFile(dir_ / "coordinator.log");

  // The coordinator begins with a scan by each arm.
  std::vector<std::string> commands;
  for (const std::string& e : events) {
    if (e.rfind("COMMAND ", 0) == 0) commands.push_back(e.substr(0, e.rfind(' ')));
  }
  ASSERT_GE(commands.size(), 2U);
  EXPECT_EQ(std::min(commands[0], commands[1]), "COMMAND grasp SCAN");
  EXPECT_EQ(std::max(commands[0], commands[1]), "COMMAND search SCAN");

  EXPECT_EQ(countLines(events, "PICK A"), 1) << readFile(events_);
  EXPECT_EQ(countLines(events, "PICK B"), 1) << readFile(events_);
  // B was reached through the Search arm's path: the proposal precedes B's grasp.
  const auto proposal = std::find_if(events.begin(), events.end(),
                                     [](const std::string& e) { return e.rfind("PATH_PROPOSAL", 0) == 0; });
  const auto grasp_b = std::find(events.begin(), events.end(), "GRASP B");
  ASSERT_NE(proposal, events.end());
  ASSERT_NE(grasp_b, events.end());
  EXPECT_LT(proposal - events.begin(), grasp_b - events.begin());
  EXPECT_TRUE(std::filesystem::exists(dir_ / "report" / "graph.png"));
  EXPECT_NE(readFile(dir_ / "report" / "graph.json").find("\"lone_nodes\": []"), std::string::npos);
}

TEST_F(CoordinatorFakeArmsTest, KilledCoordinatorResumesFromItsJournalWithoutRepicking) {
  // Slower arms: B takes five more commands after A lands in the bin (about 2 s), ample time
  // for the test to see "PICK A" and kill the coordinator before B is done.
  auto arms = startArms("0.4");
  auto first = startCoordinator();
  ASSERT_TRUE(waitForLine(events_, "PICK A", 120s)) << readFile(dir_ / "coordinator.log");
  first->signal(SIGKILL);  // like a crash: no cleanup runs
  ASSERT_EQ(countLines(lines(events_), "PICK B"), 0) << "the run ended before the crash; make the arms slower";

  auto second = startCoordinator();
  const int code = second->wait(180s);
  const std::vector<std::string> events = stopArms(*arms);
  const std::string log = readFile(dir_ / "coordinator.log");
  ASSERT_EQ(code, 0) << log;
  EXPECT_NE(log.find("resuming from the journal"), std::string::npos) << log;
  EXPECT_EQ(countLines(events, "PICK A"), 1) << readFile(events_);
  EXPECT_EQ(countLines(events, "PICK B"), 1) << readFile(events_);
  EXPECT_EQ(countLines(events, "GRASP A"), 1) << readFile(events_);
}

}  // namespace
