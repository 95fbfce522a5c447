#include "launch_plan.hpp"

#include <sstream>

#include "coharvest/core/errors.hpp"
#include "coharvest/transport/participant.hpp"

namespace coharvest::apps::launch {

namespace {

std::string number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

std::filesystem::path binary(const LaunchOptions& options, const std::string& name) {
  const std::filesystem::path path = options.bin_dir / name;
  if (!std::filesystem::exists(path)) {
    throw core::InputError("coharvest_launch: the child binary '" + path.string() +
                           "' does not exist; build it (cmake --build --preset release) or pass --bin-dir");
  }
  return path;
}

std::filesystem::path armConfig(const LaunchOptions& options, const std::string& role) {
  // A scene whose tree wants another scan (orchard_row's wall against paper_two_apples' two
  // apples) has its own <role>_arm_<scene file stem>.yaml beside the general one.
  const std::filesystem::path for_scene =
      options.config_dir / (role + "_arm_" + options.scene.stem().string() + ".yaml");
  if (std::filesystem::exists(for_scene)) return for_scene;
  const std::filesystem::path path = options.config_dir / (role + "_arm.yaml");
  if (!std::filesystem::exists(path)) {
    throw core::InputError("coharvest_launch: the arm config '" + path.string() +
                           "' does not exist; pass --config-dir with " + role + "_arm.yaml in it");
  }
  return path;
}

}  // namespace

int domainForPid(long pid) {
  // [1, 232]: 232 is the highest id whose RTPS ports stay below 65535.
  return 1 + static_cast<int>((pid < 0 ? -pid : pid) % 232);
}

std::filesystem::path journalPath(const LaunchOptions& options) { return options.report_dir / "coordinator.journal"; }

std::vector<ChildSpec> planChildren(const LaunchOptions& options, int domain) {
  const std::string d = std::to_string(domain);
  const std::string scene = options.scene.string();
  const std::filesystem::path logs = options.report_dir / "logs";
  std::vector<ChildSpec> children;
  // The recorder first, so that it hears the run from its first message.
  if (options.record) {
    children.push_back({"recorder",
                        {binary(options, "coharvest_record").string(), "--out", (options.report_dir / "run.lcm").string(),
                         "--domain", d, "--no-lcm"},
                        logs / "recorder.log"});
  }

  ChildSpec sim{"sim", {binary(options, "coharvest_sim").string(), "--scene", scene}, logs / "sim.log"};
  if (options.seed) {
    sim.argv.push_back("--seed");
    sim.argv.push_back(std::to_string(*options.seed));
  }
  sim.argv.insert(sim.argv.end(), {"--rtf", number(options.rtf), "--domain", d});
  sim.argv.insert(sim.argv.end(), options.sim_args.begin(), options.sim_args.end());
  children.push_back(sim);

  for (const std::string role : {"grasp", "search"}) {
    children.push_back({role + "_arm",
                        {binary(options, "coharvest_arm").string(), "--role", role, "--config",
                         armConfig(options, role).string(), "--scene", scene, "--domain", d},
                        logs / (role + "_arm.log")});
    if (role == "search") {
      // The In-Image RRT-Connect attempts, for the report (the paper's in-image path figures).
      children.back().argv.insert(children.back().argv.end(),
                                  {"--connect-pictures", (options.report_dir / "connect").string()});
    }
  }

  ChildSpec coordinator{"coordinator",
                        {binary(options, "coharvest_coordinator").string(), "--journal",
                         journalPath(options).string(), "--scene", scene, "--domain", d, "--sim-time",
                         "--report-graph", options.report_dir.string()},
                        logs / "coordinator.log"};
  coordinator.ends_run = true;
  children.push_back(coordinator);

  return children;
}

std::optional<int> restartParticipantId(int restart_index) {
  // A run's first participants (launcher, simulator, two arms, coordinator, recorder) take ids
  // 0-5; 20 leaves room for topic tools started beside it.
  constexpr int kFirstRestartId = 20;
  if (restart_index < 0 || kFirstRestartId + restart_index > transport::kMaxParticipantId) return std::nullopt;
  return kFirstRestartId + restart_index;
}

}  // namespace coharvest::apps::launch
