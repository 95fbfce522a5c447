// coharvest_coordinator: the process around the pure HarvestCoordinator. It holds the graph and
// the journal, drives both arms over DDS, watches their heartbeats and the e-stop, publishes
// the graph and FSM state, and exits 0 when the harvest is finished (or on SIGINT/SIGTERM).
#include <algorithm>
#include <csignal>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "coharvest/core/errors.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"
#include "coharvest/coordination/harvest_journal.hpp"
#include "coharvest/reporting/graph_export.hpp"
#include "coharvest/reporting/graph_rendering.hpp"
#include "coharvest/sim/scene.hpp"
#include "coharvest/transport/message_queue.hpp"
#include "coharvest/transport/publisher.hpp"
#include "coharvest/transport/subscriber.hpp"

#include "coordinator_node.hpp"

namespace t = coharvest::transport;
namespace c = coharvest::coordination;
using namespace coharvest::apps::coordinator;

namespace {

constexpr int kUsageError = 2;

volatile std::sig_atomic_t stop_requested = 0;
extern "C" void onStopSignal(int) { stop_requested = 1; }

void log(const std::string& line) { std::cout << "coharvest_coordinator: " << line << std::endl; }

double wallNow() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Options {
  std::string journal;
  std::string grasp_start;
  std::string grasp_base;
  std::string scene;
  int domain = 0;
  std::string profile;
  double heartbeat_timeout_s = 2.0;
  double tick_hz = 10.0;
  double settle_s = 0.3;
  std::string report_graph;
  bool sim_time = false;
  int max_rescan_rounds = c::CoordinatorConfig{}.max_rescan_rounds;
  int max_arm_state_retries = c::CoordinatorConfig{}.max_arm_state_retries;
};

Eigen::Vector3d parsePoint(const std::string& text, const std::string& option) {
  std::string cleaned = text;
  for (char& ch : cleaned) {
    if (ch == ',') ch = ' ';
  }
  std::istringstream in(cleaned);
  Eigen::Vector3d p;
  for (int i = 0; i < 3; ++i) {
    if (!(in >> p[i]) || !std::isfinite(p[i])) {
      throw CLI::ValidationError(option, "'" + text + "' must be three finite numbers x,y,z in metres");
    }
  }
  std::string rest;
  if (in >> rest) throw CLI::ValidationError(option, "'" + text + "' has more than three numbers; give x,y,z");
  return p;
}

// Where the Grasp arm starts and what it can reach: --scene gives both (its base pose, and the
// TCP by forward kinematics of its initial joints); --grasp-start/--grasp-base override them.
struct GraspArmSetup {
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  Eigen::Vector3d base = Eigen::Vector3d::Zero();
  std::string source;
};

GraspArmSetup graspArmSetup(const Options& options) {
  GraspArmSetup setup;
  bool have_start = false;
  if (!options.scene.empty()) {
    const coharvest::sim::SceneDescription scene = coharvest::sim::loadSceneFile(options.scene);
    const coharvest::sim::ArmPlacement& grasp = scene.grasp_arm;
    const coharvest::core::RobotModel ur5 =
        coharvest::core::RobotModel::fromUrdfFile(coharvest::core::findDataFile("models/ur5/ur5.urdf"));
    Eigen::VectorXd q(6);
    for (int i = 0; i < 6; ++i) q[i] = grasp.initial_q[static_cast<std::size_t>(i)];
    const Eigen::Isometry3d base_T_tcp = ur5.pose(q, "tcp", "base");
    setup.start = (grasp.world_T_base * base_T_tcp).translation();
    setup.base = grasp.world_T_base.translation();
    setup.source = "scene " + options.scene + " (FK of the grasp arm's initial_q_deg)";
    have_start = true;
  }
  if (!options.grasp_base.empty()) setup.base = parsePoint(options.grasp_base, "--grasp-base");
  if (!options.grasp_start.empty()) {
    setup.start = parsePoint(options.grasp_start, "--grasp-start");
    setup.source = "--grasp-start";
    have_start = true;
  }
  if (!have_start) {
    throw CLI::ValidationError("--grasp-start/--scene",
                               "the Grasp arm's start is unknown; give --scene FILE or --grasp-start x,y,z");
  }
  return setup;
}

t::QosClass qosOf(const std::string& topic) {
  const auto spec = t::findTopicSpec(topic);
  return spec ? spec->qos : t::QosClass::kReliable;
}

class DdsOutputs : public CoordinatorOutputs {
 public:
  explicit DdsOutputs(t::Participant& participant)
      : grasp_command_(participant, t::topics::armCommand(t::Arm::kGrasp),
                       qosOf(t::topics::armCommand(t::Arm::kGrasp))),
        search_command_(participant, t::topics::armCommand(t::Arm::kSearch),
                        qosOf(t::topics::armCommand(t::Arm::kSearch))),
        path_request_(participant, t::topics::pathRequest(), qosOf(t::topics::pathRequest())),
        snapshot_(participant, t::topics::graphSnapshot(), qosOf(t::topics::graphSnapshot())),
        delta_(participant, t::topics::graphDelta(), qosOf(t::topics::graphDelta())),
        fsm_(participant, t::topics::fsmState(), qosOf(t::topics::fsmState())) {}

  void sendArmCommand(c::ArmRole arm, const m::ArmCommand& command) override {
    (arm == c::ArmRole::kGrasp ? grasp_command_ : search_command_).publish(command);
  }
  void sendPathRequest(const m::PathRequest& request) override { path_request_.publish(request); }
  void publishGraph(const m::GraphSnapshot& snapshot, const m::GraphDelta* delta) override {
    snapshot_.publish(snapshot);
    if (delta != nullptr) delta_.publish(*delta);
  }
  void publishFsmState(const m::FsmState& state) override { fsm_.publish(state); }

  /// Someone (coharvest_launch, a recorder, `coharvest topic echo`) listens to the FSM states.
  [[nodiscard]] bool observed() const { return fsm_.matchedSubscribers() > 0; }

  [[nodiscard]] bool commandsMatched(c::ArmRole arm) const {
    if (arm == c::ArmRole::kGrasp) return grasp_command_.matchedSubscribers() > 0;
    return search_command_.matchedSubscribers() > 0 && path_request_.matchedSubscribers() > 0;
  }

 private:
  t::Publisher<m::ArmCommand> grasp_command_;
  t::Publisher<m::ArmCommand> search_command_;
  t::Publisher<m::PathRequest> path_request_;
  t::Publisher<m::GraphSnapshot> snapshot_;
  t::Publisher<m::GraphDelta> delta_;
  t::Publisher<m::FsmState> fsm_;
};

void writeReport(const std::filesystem::path& dir, const c::HarvestJournal& journal, const CoordinatorNode& node) {
  std::filesystem::create_directories(dir);
  {
    std::ofstream out(dir / "graph.json");
    out << coharvest::reporting::graphToJson(journal.graph()).dump(2) << "\n";
  }
  coharvest::reporting::GraphRenderOptions render;
  render.title = "coharvest: final graph";
  coharvest::reporting::writeGraphPng(journal.graph(), dir / "graph.png", render);
  nlohmann::ordered_json summary;
  summary["finished"] = node.finished();
  summary["grasp_state"] = c::toString(node.coordinator().graspState());
  summary["search_state"] = c::toString(node.coordinator().searchState());
  summary["picked_nodes"] = journal.progress().picked;
  nlohmann::ordered_json abandoned = nlohmann::ordered_json::object();
  for (const auto& [id, reason] : journal.progress().abandoned) abandoned[std::to_string(id)] = reason;
  summary["abandoned_nodes"] = abandoned;
  // Blue nodes the Search arm found no path to and that are still lone: nobody tried to pick them.
  nlohmann::ordered_json unconnected = nlohmann::ordered_json::object();
  const std::vector<coharvest::planning::NodeId> lone = journal.graph().loneNodes();
  for (const auto& [id, reason] : journal.progress().unconnected) {
    if (std::find(lone.begin(), lone.end(), id) != lone.end()) unconnected[std::to_string(id)] = reason;
  }
  summary["unconnected_blue_nodes"] = unconnected;
  // Picked after the Search arm's In-Image RRT-Connect path connected them (seed paper's B).
  int via_search_path = 0;
  for (const coharvest::planning::NodeId id : journal.progress().picked) {
    if (journal.progress().connected_by_path.count(id) != 0) ++via_search_path;
  }
  summary["picks_via_search_path"] = via_search_path;
  summary["last_command_id"] = journal.progress().last_command_id;
  const CoordinatorCounters& counters = node.counters();
  summary["commands_sent"] = counters.commands_sent;
  summary["observations"] = counters.observations;
  summary["graph_revisions"] = counters.graph_revisions;
  summary["rejected_inputs"] = counters.rejected_inputs;
  std::ofstream out(dir / "coordinator_summary.json");
  out << summary.dump(2) << "\n";
}

int run(const Options& options) {
  const GraspArmSetup setup = graspArmSetup(options);
  if (!std::isfinite(options.heartbeat_timeout_s) || options.heartbeat_timeout_s <= 0.0) {
    throw CLI::ValidationError("--heartbeat-timeout-s", "must be > 0 seconds");
  }
  // The graph keeps apples whose centre the vacuum cup's TCP can touch: as far from the shoulder
  // as the TCP gets (1.085 m for the UR5 with its 0.16 m cup, computed from the model) plus a
  // typical apple's radius (65-90 mm fruit). Unreachable apples inside this shell are caught by
  // the arm's IK and abandoned after max_pick_attempts.
  constexpr double kTypicalAppleRadiusM = 0.04;
  const coharvest::core::UrInverseKinematics ur5_tcp(
      coharvest::core::RobotModel::fromUrdfFile(coharvest::core::findDataFile("models/ur5/ur5.urdf")), "base", "tcp");
  const coharvest::planning::SphericalShellWorkspace workspace =
      coharvest::planning::SphericalShellWorkspace::ofTipReach(ur5_tcp, setup.base, kTypicalAppleRadiusM);
  log("workspace: apple centres " + std::to_string(workspace.inner_radius_m) + "-" +
      std::to_string(workspace.outer_radius_m) + " m from the Grasp arm's shoulder");
  c::HarvestJournal journal(options.journal, workspace.predicate());
  const c::RecoveryReport& recovery = journal.recovery();
  log("journal " + options.journal + ": " + std::to_string(recovery.records_replayed) + " record(s) replayed, " +
      std::to_string(journal.graph().nodeCount()) + " node(s), " + std::to_string(journal.progress().picked.size()) +
      " picked" + (recovery.tail_problem.empty() ? std::string() : "; cut a torn tail: " + recovery.tail_problem));

  t::ParticipantOptions participant_options;
  participant_options.profile_file = t::resolveProfileFileFromEnvironment(options.profile);
  participant_options.domain_id = options.domain;
  participant_options.name = "coharvest_coordinator";
  t::Participant participant(participant_options);
  t::MessageQueue queue;
  DdsOutputs outputs(participant);
  CoordinatorNodeConfig node_config;
  node_config.heartbeat_timeout_s = options.heartbeat_timeout_s;
  node_config.result_settle_s = options.settle_s;
  c::CoordinatorConfig coordinator_config;
  coordinator_config.max_rescan_rounds = options.max_rescan_rounds;
  coordinator_config.max_arm_state_retries = options.max_arm_state_retries;
  CoordinatorNode node(journal, coordinator_config, node_config, outputs);

  // One time base for the whole run. With --sim-time, the simulator's clock, and nothing starts
  // before it ticks: a restarted coordinator that started on the steady clock (thousands of
  // seconds since boot) and then switched to sim time gave its commands deadlines sim time
  // never reached, so a stuck command never timed out. Without it, the steady clock (monotonic
  // across a restart on one machine, so journal times never run backwards).
  std::optional<double> sim_now;
  auto now = [&] { return options.sim_time ? sim_now.value_or(0.0) : wallNow(); };

  t::Publisher<m::Heartbeat> heartbeat(participant, t::topics::heartbeat("coordinator"),
                                       qosOf(t::topics::heartbeat("coordinator")));
  auto heartbeatHandler = [&](c::ArmRole arm) {
    return [&, arm](m::Heartbeat&& beat) {
      // An arm coming back is resynchronised only once its command reader matched, or the
      // recovery command would be lost and the recovery would fail.
      if (node.started() && !node.online(arm) && !outputs.commandsMatched(arm)) return;
      node.onHeartbeat(arm, now(), wallNow(), beat.pid());
    };
  };
  t::Subscriber<m::Heartbeat> grasp_heartbeat(participant, t::topics::heartbeat("grasp_arm"),
                                              qosOf(t::topics::heartbeat("grasp_arm")), queue,
                                              heartbeatHandler(c::ArmRole::kGrasp));
  t::Subscriber<m::Heartbeat> search_heartbeat(participant, t::topics::heartbeat("search_arm"),
                                               qosOf(t::topics::heartbeat("search_arm")), queue,
                                               heartbeatHandler(c::ArmRole::kSearch));
  auto statusHandler = [&](m::ArmStatus&& status) { node.onArmStatus(status, now(), wallNow()); };
  t::Subscriber<m::ArmStatus> grasp_state(participant, t::topics::armState(t::Arm::kGrasp),
                                          qosOf(t::topics::armState(t::Arm::kGrasp)), queue, statusHandler);
  t::Subscriber<m::ArmStatus> search_state(participant, t::topics::armState(t::Arm::kSearch),
                                           qosOf(t::topics::armState(t::Arm::kSearch)), queue, statusHandler);
  auto observationHandler = [&](m::AppleObservations&& message) { node.onObservations(message, now()); };
  t::Subscriber<m::AppleObservations> grasp_obs(participant, t::topics::observations(t::Arm::kGrasp),
                                                qosOf(t::topics::observations(t::Arm::kGrasp)), queue,
                                                observationHandler);
  t::Subscriber<m::AppleObservations> search_obs(participant, t::topics::observations(t::Arm::kSearch),
                                                 qosOf(t::topics::observations(t::Arm::kSearch)), queue,
                                                 observationHandler);
  t::Subscriber<m::PathProposal> proposals(participant, t::topics::pathProposal(), qosOf(t::topics::pathProposal()),
                                           queue, [&](m::PathProposal&& p) { node.onPathProposal(p, now()); });
  t::Subscriber<m::EmergencyStop> estop(participant, t::topics::emergencyStop(), qosOf(t::topics::emergencyStop()),
                                        queue, [&](m::EmergencyStop&& e) { node.onEmergencyStop(e, now()); });
  t::Subscriber<m::SimClock> clock(participant, t::topics::simClock(), qosOf(t::topics::simClock()), queue,
                                   [&](m::SimClock&& message) {
                                     if (!options.sim_time) return;
                                     if (!sim_now) log("using sim time from " + t::topics::simClock());
                                     sim_now = fromStamp(message.stamp());
                                   });

  std::signal(SIGINT, onStopSignal);
  std::signal(SIGTERM, onStopSignal);
  log("domain " + std::to_string(options.domain) + ", grasp arm start " + std::to_string(setup.start.x()) + "," +
      std::to_string(setup.start.y()) + "," + std::to_string(setup.start.z()) + " from " + setup.source);

  const double tick_period_s = 1.0 / options.tick_hz;
  const double heartbeat_period_s = 0.25;
  double next_tick = wallNow();
  double next_heartbeat = next_tick;
  double next_wait_log = next_tick + 5.0;
  std::uint64_t heartbeat_sequence = 0;
  std::string exit_reason = "signal";
  std::optional<double> arms_ready_wall;
  constexpr double kObserverWaitS = 2.0;
  constexpr double kStatusWaitS = 3.0;
  while (stop_requested == 0) {
    queue.waitAndDrain(std::chrono::milliseconds(20));
    const double wall = wallNow();
    if (wall >= next_heartbeat) {
      m::Heartbeat beat;
      beat.stamp(toStamp(now()));
      beat.process_name("coordinator");
      beat.pid(static_cast<std::uint32_t>(getpid()));
      beat.sequence_number(++heartbeat_sequence);
      heartbeat.publish(beat);
      next_heartbeat = wall + heartbeat_period_s;
    }
    if (!node.started()) {
      const bool grasp_ready = node.seen(c::ArmRole::kGrasp) && outputs.commandsMatched(c::ArmRole::kGrasp);
      const bool search_ready = node.seen(c::ArmRole::kSearch) && outputs.commandsMatched(c::ArmRole::kSearch);
      if (grasp_ready && search_ready && !arms_ready_wall) arms_ready_wall = wall;
      // An observer that is already on the bus (the launcher) should see the first states, so
      // give its reader a moment to match; a coordinator nobody watches waits only that moment.
      const bool observers_ready =
          arms_ready_wall && (outputs.observed() || wall - *arms_ready_wall >= kObserverWaitS);
      // Whether an apple is in the Grasp arm's cup decides its first command: wait for its
      // ArmStatus (>= 2 Hz) a little, then assume an empty cup.
      const bool cup_known = node.statusSeen(c::ArmRole::kGrasp) || (arms_ready_wall && wall - *arms_ready_wall >= kStatusWaitS);
      const bool clock_ready = !options.sim_time || sim_now.has_value();
      if (grasp_ready && search_ready && observers_ready && cup_known && clock_ready) {
        log("both arms are up; starting" +
            std::string(recovery.records_replayed > 0 ? " (resuming from the journal)" : ""));
        node.start(setup.start, now(), wall);
      } else if (wall >= next_wait_log) {
        log(std::string("waiting for") + (grasp_ready ? "" : " grasp_arm (heartbeat on " +
                                                                 t::topics::heartbeat("grasp_arm") + ", command reader)") +
            (search_ready ? "" : " search_arm (heartbeat on " + t::topics::heartbeat("search_arm") +
                                     ", command and path-request readers)") +
            (clock_ready ? "" : " the simulator's clock (" + t::topics::simClock() + ", --sim-time)"));
        next_wait_log = wall + 5.0;
      }
      continue;
    }
    if (wall >= next_tick) {
      node.tick(now(), wall);
      next_tick = wall + tick_period_s;
    }
    if (node.finished()) {
      exit_reason = "finished";
      break;
    }
  }
  const c::HarvestProgress& progress = journal.progress();
  log("exit (" + exit_reason + "): " + std::to_string(progress.picked.size()) + " apple(s) picked, " +
      std::to_string(progress.abandoned.size()) + " abandoned, " + std::to_string(progress.unconnected.size()) +
      " blue node(s) the Search arm found no path to, " + std::to_string(journal.graph().nodeCount()) +
      " node(s), " + std::to_string(node.counters().commands_sent) + " command(s) sent; grasp " +
      std::string(c::toString(node.coordinator().graspState())) + ", search " +
      std::string(c::toString(node.coordinator().searchState())));
  if (!options.report_graph.empty()) {
    writeReport(options.report_graph, journal, node);
    log("graph written to " + options.report_graph + "/graph.{json,png}");
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "coharvest_coordinator: holds the apple graph and the harvest FSM, drives the Grasp and Search arms over DDS.\n"
      "Starts once both arms' heartbeats are seen; exits 0 when every reachable apple is picked or given up,\n"
      "or on SIGINT/SIGTERM. The journal makes it crash-safe: restarted on the same file it resumes."};
  Options options;
  app.add_option("--journal", options.journal, "crash-safe journal file (created if missing, resumed if not)")
      ->required();
  app.add_option("--scene", options.scene,
                 "simulator scene YAML: the Grasp arm's base (workspace) and start TCP (FK of initial_q_deg)");
  app.add_option("--grasp-start", options.grasp_start, "the Grasp arm's TCP now, world x,y,z in m (overrides --scene)");
  app.add_option("--grasp-base", options.grasp_base,
                 "the Grasp arm's base origin, world x,y,z in m: centre of its workspace (default: from --scene, else 0,0,0)");
  app.add_option("--domain", options.domain, "DDS domain id")->capture_default_str()->check(CLI::Range(0, 232));
  app.add_option("--profile,--dds-profile", options.profile,
                 "Fast DDS profile XML (default: $COHARVEST_DDS_PROFILE, else the localhost profile)");
  app.add_flag("--sim-time", options.sim_time,
               "take time from the simulator's " + coharvest::transport::topics::simClock() +
                   " and start only once it ticks (the launcher sets it); otherwise the steady clock");
  app.add_option("--heartbeat-timeout-s", options.heartbeat_timeout_s,
                 "an arm silent this long (wall s) is offline")
      ->capture_default_str();
  app.add_option("--tick-hz", options.tick_hz, "how often deadlines and liveness are checked")
      ->capture_default_str()
      ->check(CLI::Range(5.0, 1000.0));
  app.add_option("--settle-s", options.settle_s,
                 "wall s a SCAN result waits for observations published just before it")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--max-rescan-rounds", options.max_rescan_rounds,
                 "rescans per arm when the work runs out, each only while the previous one found a new apple "
                 "(0: off)")
      ->capture_default_str()
      ->check(CLI::Range(0, 100));
  app.add_option("--max-arm-state-retries", options.max_arm_state_retries,
                 "failures from the arm's own state (e.g. 'start invalid') per target that are retried after a "
                 "move to the last green node instead of counting against the apple")
      ->capture_default_str()
      ->check(CLI::Range(0, 100));
  app.add_option("--report-graph", options.report_graph,
                 "directory for the final graph (graph.json, graph.png) and coordinator_summary.json");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kUsageError;
  }
  try {
    return run(options);
  } catch (const CLI::ValidationError& error) {
    std::cerr << "coharvest_coordinator: " << error.what() << "\n";
    return kUsageError;
  } catch (const coharvest::core::InputError& error) {
    std::cerr << "coharvest_coordinator: " << error.what() << "\n";
    return kUsageError;
  } catch (const std::exception& error) {
    std::cerr << "coharvest_coordinator: " << error.what() << "\n";
    return 1;
  }
}
