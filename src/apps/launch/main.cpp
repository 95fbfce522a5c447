// coharvest_launch: one command harvests a simulated tree. Starts coharvest_sim, the two
// coharvest_arm processes and coharvest_coordinator on a DDS domain of their own, supervises
// them, shows progress, shuts every child down at the end and writes the run report.
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "coharvest/core/errors.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "coharvest/sim/scene.hpp"
#include "coharvest/transport/message_queue.hpp"
#include "coharvest/transport/subscriber.hpp"

#include "launch_plan.hpp"
#include "run_report.hpp"
#include "supervisor.hpp"

namespace t = coharvest::transport;
using namespace coharvest::apps::launch;

namespace {

constexpr int kExitFinished = 0;
constexpr int kExitCrash = 1;
constexpr int kExitUsage = 2;
constexpr int kExitTimeout = 3;
constexpr int kExitInterrupted = 130;

volatile std::sig_atomic_t stop_requested = 0;
extern "C" void onStopSignal(int) { stop_requested = 1; }

void say(const std::string& line) { std::cout << "coharvest_launch: " << line << std::endl; }

double wallNow() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

t::QosClass qosOf(const std::string& topic) {
  const auto spec = t::findTopicSpec(topic);
  return spec ? spec->qos : t::QosClass::kReliable;
}

std::string tail(const std::filesystem::path& log, std::size_t max_lines) {
  std::ifstream in(log);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) {
    lines.push_back(line);
    if (lines.size() > max_lines) lines.erase(lines.begin());
  }
  std::string out;
  for (const std::string& line : lines) out += "    " + line + "\n";
  return out;
}

int run(LaunchOptions options) {
  // A bad scene stops the launch before any child exists.
  (void)coharvest::sim::loadSceneFile(options.scene, options.seed);
  if (options.bin_dir.empty()) options.bin_dir = std::filesystem::read_symlink("/proc/self/exe").parent_path();
  if (options.config_dir.empty()) {
    options.config_dir = coharvest::core::findDataFile("deploy/config/grasp_arm.yaml").parent_path();
  }
  const int domain = options.domain.value_or(domainForPid(getpid()));
  std::filesystem::create_directories(options.report_dir / "logs");
  const std::vector<ChildSpec> plan = planChildren(options, domain);
  // A previous run's coordinator outputs must not pass for this run's.
  for (const char* stale : {"coordinator_summary.json", "graph.json", "graph.png"}) {
    std::filesystem::remove(options.report_dir / stale);
  }
  for (const auto& entry : std::filesystem::directory_iterator(options.report_dir)) {
    const std::string file = entry.path().filename().string();
    if (file.rfind("camera_", 0) == 0 && entry.path().extension() == ".png") std::filesystem::remove(entry.path());
  }
  // A new launch is a new harvest: the previous run's journal would make the coordinator resume.
  if (std::filesystem::exists(journalPath(options))) {
    std::filesystem::rename(journalPath(options), journalPath(options).string() + ".previous");
  }

  // Participant ids are the launcher's to hand out (restarts get their own): one inherited from
  // the user's shell would make every child ask for the same id, and all but the first fail.
  if (const char* inherited = std::getenv(t::kDdsParticipantIdEnv); inherited != nullptr) {
    say(std::string("ignoring ") + t::kDdsParticipantIdEnv + "=" + inherited +
        " from the environment: the launcher gives each child its participant id");
    unsetenv(t::kDdsParticipantIdEnv);
  }
  t::ParticipantOptions participant_options;
  participant_options.profile_file = t::resolveProfileFileFromEnvironment("");
  participant_options.domain_id = domain;
  participant_options.name = "coharvest_launch";
  t::Participant participant(participant_options);
  t::MessageQueue queue;
  RunMonitor monitor;
  t::Subscriber<m::SimClock> clock(participant, t::topics::simClock(), qosOf(t::topics::simClock()), queue,
                                   [&](m::SimClock&& c) { monitor.onClock(c); });
  t::Subscriber<m::SimGroundTruth> truth(participant, t::topics::simGroundTruth(), qosOf(t::topics::simGroundTruth()),
                                         queue, [&](m::SimGroundTruth&& g) { monitor.onGroundTruth(g); });
  t::Subscriber<m::FsmState> fsm(participant, t::topics::fsmState(), qosOf(t::topics::fsmState()), queue,
                                 [&](m::FsmState&& s) { monitor.onFsmState(s); });
  t::Subscriber<m::ArmCommand> grasp_command(participant, t::topics::armCommand(t::Arm::kGrasp),
                                             qosOf(t::topics::armCommand(t::Arm::kGrasp)), queue,
                                             [&](m::ArmCommand&& c) { monitor.onGraspCommand(c); });
  t::Subscriber<m::ArmStatus> grasp_state(participant, t::topics::armState(t::Arm::kGrasp),
                                          qosOf(t::topics::armState(t::Arm::kGrasp)), queue,
                                          [&](m::ArmStatus&& s) { monitor.onGraspStatus(s); });
  // Detection quality and latency (observations, detections) and the report's camera pictures.
  std::vector<std::unique_ptr<t::Subscriber<m::AppleObservations>>> observations;
  std::vector<std::unique_ptr<t::Subscriber<m::Detections>>> detections;
  std::vector<std::unique_ptr<t::Subscriber<m::RgbdFrame>>> frames;
  monitor.enableSnapshots(options.report_dir, options.camera_snapshots);
  for (const t::Arm arm : {t::Arm::kGrasp, t::Arm::kSearch}) {
    const std::string name = arm == t::Arm::kGrasp ? "grasp" : "search";
    observations.push_back(std::make_unique<t::Subscriber<m::AppleObservations>>(
        participant, t::topics::observations(arm), qosOf(t::topics::observations(arm)), queue,
        [&monitor](m::AppleObservations&& o) { monitor.onObservations(o); }));
    detections.push_back(std::make_unique<t::Subscriber<m::Detections>>(
        participant, t::topics::detections(arm), qosOf(t::topics::detections(arm)), queue,
        [&monitor, name](m::Detections&& d) { monitor.onDetections(name, d); }));
    if (options.camera_snapshots > 0) {
      frames.push_back(std::make_unique<t::Subscriber<m::RgbdFrame>>(
          participant, t::topics::cameraRgbd(arm), qosOf(t::topics::cameraRgbd(arm)), queue,
          [&monitor, name](m::RgbdFrame&& f) { monitor.onFrame(name, f); }));
    }
  }

  std::signal(SIGINT, onStopSignal);
  std::signal(SIGTERM, onStopSignal);
  Supervisor supervisor;
  int restarts_so_far = 0;  // of all children: each restart gets a participant id of its own
  const double started = wallNow();
  say("scene " + options.scene.string() + ", DDS domain " + std::to_string(domain) + ", report in " +
      options.report_dir.string());
  for (const ChildSpec& child : plan) {
    supervisor.start(child);
    say("started " + child.name + " pid " + std::to_string(supervisor.pid(child.name)) + " (log " +
        child.log.string() + ")");
  }
  say("children in process group " + std::to_string(supervisor.processGroup()));

  RunMonitor::Meta meta;
  meta.scene = options.scene.string();
  meta.seed = options.seed;
  meta.domain = domain;
  int code = kExitCrash;
  double next_progress = started + options.progress_period_s;
  while (meta.exit_reason.empty()) {
    queue.waitAndDrain(std::chrono::milliseconds(50));
    const double wall = wallNow();
    for (const ChildExit& exit : supervisor.poll()) {
      if (!meta.exit_reason.empty()) {  // the run already ends: just keep the record
        if (!exit.clean()) meta.crashes.push_back(exit.name + ": " + exit.describe());
        continue;
      }
      const ChildSpec* spec = nullptr;
      for (const ChildSpec& c : plan) {
        if (c.name == exit.name) spec = &c;
      }
      if (spec != nullptr && spec->ends_run && exit.clean()) {
        meta.exit_reason = "finished";
        code = kExitFinished;
        continue;
      }
      const std::string what = exit.name + ": " + exit.describe();
      if (exit.exit_code == kExitUsage) {
        // Exit code 2 is a refused configuration: restarting would only repeat it.
        std::cerr << "coharvest_launch: " << exit.name << " refused its configuration (" << exit.describe()
                  << ")" << (spec != nullptr ? "; the end of " + spec->log.string() + ":\n" + tail(spec->log, 8) : "\n");
        meta.crashes.push_back(what);
        meta.exit_reason = "config_error:" + exit.name;
        code = kExitUsage;
        continue;
      }
      say("child " + what + (spec != nullptr ? " (log " + spec->log.string() + ")" : std::string()));
      meta.crashes.push_back(what);
      if (options.restart_on_crash && spec != nullptr && supervisor.restarts(exit.name) < options.max_restarts) {
        supervisor.countRestart(exit.name);
        ChildSpec restarted = *spec;
        if (const std::optional<int> id = restartParticipantId(restarts_so_far++)) {
          restarted.environment.push_back(std::string(t::kDdsParticipantIdEnv) + "=" + std::to_string(*id));
        }
        supervisor.start(restarted);
        say("restarted " + exit.name + " pid " + std::to_string(supervisor.pid(exit.name)) + " (" +
            std::to_string(supervisor.restarts(exit.name)) + " of " + std::to_string(options.max_restarts) + ")");
        continue;
      }
      meta.exit_reason = "crash:" + exit.name;
      code = kExitCrash;
      continue;
    }
    if (!meta.exit_reason.empty()) break;
    const double elapsed = wall - started;
    if (stop_requested != 0) {
      meta.exit_reason = "interrupted";
      code = kExitInterrupted;
    } else if ((monitor.clockSeen() && monitor.simTime() >= options.timeout_s) ||
               (!monitor.clockSeen() && elapsed >= std::max(options.timeout_s, 120.0))) {
      meta.exit_reason = "timeout";
      code = kExitTimeout;
    } else if (options.wall_timeout_s > 0.0 && elapsed >= options.wall_timeout_s) {
      meta.exit_reason = "wall_timeout";
      code = kExitTimeout;
    }
    if (wall >= next_progress) {
      say(monitor.progressLine(elapsed));
      next_progress = wall + options.progress_period_s;
    }
  }
  // The last pick's ground truth may still be on its way (5 Hz).
  const double linger_until = wallNow() + (code == kExitFinished ? 1.0 : 0.0);
  while (wallNow() < linger_until) queue.waitAndDrain(std::chrono::milliseconds(50));
  say("ending (" + meta.exit_reason + "): stopping " + std::to_string(supervisor.runningCount()) + " child(ren)");
  supervisor.shutdown(options.grace_s);
  queue.drain();

  meta.wall_time_s = wallNow() - started;
  for (const ChildSpec& c : plan) meta.restarts[c.name] = supervisor.restarts(c.name);
  nlohmann::ordered_json report = monitor.toJson(meta);
  // The coordinator's own account (written at its exit, also on SIGTERM), where it has one.
  const std::filesystem::path summary_path = options.report_dir / "coordinator_summary.json";
  if (std::filesystem::exists(summary_path)) {
    try {
      std::ifstream in(summary_path);
      const nlohmann::ordered_json summary = nlohmann::ordered_json::parse(in);
      report["picks_via_search_path"] = summary.value("picks_via_search_path", 0);
      report["coordinator"] = summary;
    } catch (const nlohmann::json::exception& error) {
      say("ignoring " + summary_path.string() + ": " + error.what());
    }
  }
  {
    std::ofstream out(options.report_dir / "report.json");
    out << report.dump(2) << "\n";
  }
  writeTimelinePng(monitor.timeline(), monitor.simTime(), options.report_dir / "timeline.png");
  writeReportHtml(report, options.report_dir);
  say(monitor.progressLine(meta.wall_time_s));
  std::cout << runSummary(report, options.report_dir) << std::flush;
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "coharvest_launch: harvest a simulated tree with the real processes (coharvest_sim, two coharvest_arm,\n"
      "coharvest_coordinator) on a DDS domain of their own, and write a report with pictures.\n"
      "Exit codes: 0 harvest finished, 1 a child crashed, 2 bad input, 3 timeout, 130 interrupted."};
  LaunchOptions options;
  std::string scene;
  std::string report;
  std::uint64_t seed = 0;
  int domain = 0;
  std::string bin_dir;
  std::string config_dir;
  app.add_option("--scene", scene, "scene YAML (e.g. sim/scenes/paper_two_apples.yaml)")->required();
  auto* seed_option = app.add_option("--seed", seed, "tree seed, replaces the scene's");
  app.add_option("--rtf", options.rtf, "simulator real-time factor (0: as fast as possible)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--timeout-s", options.timeout_s,
                 "end the run after this much sim time (wall time while no sim clock is seen, at least 120 s)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--wall-timeout-s", options.wall_timeout_s, "also end after this much wall time (0: no limit)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--report", report, "run directory: report.json, report.html, pictures, logs/")->required();
  app.add_flag("--record", options.record, "also record the run's DDS traffic into DIR/run.lcm (flight recorder)");
  app.add_flag("--restart-on-crash", options.restart_on_crash, "restart a child that crashed (at most --max-restarts)");
  app.add_option("--max-restarts", options.max_restarts, "restarts per child")->capture_default_str();
  auto* domain_option =
      app.add_option("--domain", domain, "DDS domain id (default: derived from the pid, so parallel runs never meet)")
          ->check(CLI::Range(0, 232));
  app.add_option("--bin-dir", bin_dir, "where the child binaries are (default: next to coharvest_launch)");
  app.add_option("--config-dir", config_dir, "arm configs grasp_arm.yaml/search_arm.yaml (default: deploy/config)");
  app.add_option("--camera-snapshots", options.camera_snapshots,
                 "camera frames with detection boxes kept for the report (at each scan and approach start; 0: none)")
      ->capture_default_str()
      ->check(CLI::Range(0, 64));
  app.add_option("--grace-s", options.grace_s, "seconds between SIGTERM and SIGKILL at shutdown")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--sim-arg", options.sim_args,
                 "one word appended to coharvest_sim's command line; repeatable, in order. Words that start "
                 "with '-' need the '=' form: --sim-arg=--drop-frames --sim-arg 0.3")
      ->expected(1)
      ->take_all();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitUsage;
  }
  options.scene = scene;
  options.report_dir = report;
  if (*seed_option) options.seed = seed;
  if (*domain_option) options.domain = domain;
  options.bin_dir = bin_dir;
  options.config_dir = config_dir;
  try {
    return run(options);
  } catch (const coharvest::core::InputError& error) {
    std::cerr << "coharvest_launch: " << error.what() << "\n";
    return kExitUsage;
  } catch (const std::exception& error) {
    std::cerr << "coharvest_launch: " << error.what() << "\n";
    return kExitCrash;
  }
}
