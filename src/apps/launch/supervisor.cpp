#include "supervisor.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <string_view>
#include <thread>

namespace coharvest::apps::launch {

std::string ChildExit::describe() const {
  if (signal != 0) return "killed by signal " + std::to_string(signal) + " (" + strsignal(signal) + ")";
  return "exit code " + std::to_string(exit_code);
}

Supervisor::~Supervisor() { shutdown(0.0); }

void Supervisor::start(const ChildSpec& spec) {
  std::filesystem::create_directories(spec.log.parent_path());
  const pid_t parent = getpid();
  const pid_t group = group_;
  // Built before fork: the launcher has DDS threads, and after fork only async-signal-safe
  // calls are allowed (no malloc).
  std::vector<char*> args;
  for (const std::string& arg : spec.argv) args.push_back(const_cast<char*>(arg.c_str()));
  args.push_back(nullptr);
  // The launcher's environment, with the spec's entries replacing any of the same name.
  std::vector<char*> env;
  for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
    const std::string_view entry(*e);
    const std::string_view name = entry.substr(0, entry.find('='));
    const bool replaced = std::any_of(spec.environment.begin(), spec.environment.end(), [&](const std::string& own) {
      return std::string_view(own).substr(0, own.find('=')) == name;
    });
    if (!replaced) env.push_back(*e);
  }
  for (const std::string& own : spec.environment) env.push_back(const_cast<char*>(own.c_str()));
  env.push_back(nullptr);
  const std::string log_path = spec.log.string();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("coharvest_launch: fork() failed for " + spec.name + ": " + strerror(errno));
  if (pid == 0) {
    if (group == 0 || setpgid(0, group) != 0) setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);  // the launcher died before prctl took effect
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    const int null_fd = open("/dev/null", O_RDONLY);
    if (null_fd >= 0) {
      dup2(null_fd, STDIN_FILENO);
      close(null_fd);
    }
    execve(args[0], args.data(), env.data());
    _exit(127);
  }
  // Both sides set the group so that it holds whichever runs first; if the old group emptied
  // (every child had exited), the child leads a new one.
  if (group == 0 || setpgid(pid, group) != 0) (void)setpgid(pid, pid);
  const pid_t actual = getpgid(pid);
  if (actual > 0) group_ = actual;
  for (Running& child : children_) {
    if (child.spec.name == spec.name) {
      child.pid = pid;
      child.spec = spec;
      return;
    }
  }
  children_.push_back({spec, pid, 0});
}

std::vector<ChildExit> Supervisor::poll() {
  std::vector<ChildExit> exits;
  for (Running& child : children_) {
    if (child.pid <= 0) continue;
    int status = 0;
    const pid_t done = waitpid(child.pid, &status, WNOHANG);
    if (done != child.pid) continue;
    ChildExit exit{child.spec.name};
    if (WIFEXITED(status)) exit.exit_code = WEXITSTATUS(status);
    if (WIFSIGNALED(status)) exit.signal = WTERMSIG(status);
    child.pid = -1;
    exits.push_back(exit);
  }
  return exits;
}

void Supervisor::shutdown(double grace_s) {
  std::set<pid_t> groups;
  for (const Running& child : children_) {
    if (child.pid > 0) {
      const pid_t g = getpgid(child.pid);
      if (g > 0) groups.insert(g);
      kill(child.pid, SIGTERM);
    }
  }
  for (const pid_t g : groups) killpg(g, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
  while (runningCount() > 0 && std::chrono::steady_clock::now() < deadline) {
    (void)poll();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  for (const pid_t g : groups) killpg(g, SIGKILL);
  for (Running& child : children_) {
    if (child.pid > 0) {
      kill(child.pid, SIGKILL);
      int status = 0;
      waitpid(child.pid, &status, 0);
      child.pid = -1;
    }
  }
}

bool Supervisor::running(const std::string& name) const {
  for (const Running& child : children_) {
    if (child.spec.name == name) return child.pid > 0;
  }
  return false;
}

pid_t Supervisor::pid(const std::string& name) const {
  for (const Running& child : children_) {
    if (child.spec.name == name) return child.pid;
  }
  return -1;
}

std::size_t Supervisor::runningCount() const {
  std::size_t n = 0;
  for (const Running& child : children_) n += child.pid > 0 ? 1U : 0U;
  return n;
}

int Supervisor::restarts(const std::string& name) const {
  for (const Running& child : children_) {
    if (child.spec.name == name) return child.restarts;
  }
  return 0;
}

void Supervisor::countRestart(const std::string& name) {
  for (Running& child : children_) {
    if (child.spec.name == name) ++child.restarts;
  }
}

}  // namespace coharvest::apps::launch
