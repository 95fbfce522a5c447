#include "arm_node.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>
#include <variant>

#include <opencv2/imgcodecs.hpp>

#include "coharvest/control/arm_skills.hpp"
#include "coharvest/control/frame_perception.hpp"
#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/errors.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/drivers/sim_arm_driver.hpp"
#include "coharvest/perception/yolo_detector.hpp"
#include "coharvest/transport/message_traits.hpp"
#include "coharvest/transport/participant.hpp"
#include "coharvest/transport/publisher.hpp"
#include "coharvest/transport/subscriber.hpp"
#include "coharvest/transport/topics.hpp"

namespace coharvest::apps {
namespace {

namespace fs = std::filesystem;
namespace m = coharvest_msgs::msg;
using control::ArmRole;
using transport::QosClass;

m::Time stampOf(double s) {
  return transport::toMessageTime(std::chrono::nanoseconds(std::llround(std::max(0.0, s) * 1e9)));
}

m::Point point(const Eigen::Vector3d& p) {
  m::Point out;
  out.x(p.x());
  out.y(p.y());
  out.z(p.z());
  return out;
}

Eigen::Vector3d vec(const m::Point& p) { return {p.x(), p.y(), p.z()}; }

/// A path from the config: absolute as given, else the shipped file (core::findDataFile), else
/// relative to the config file's folder.
fs::path resolve(const control::ArmConfig& config, const fs::path& path, const std::string& field) {
  std::error_code error;
  if (path.is_absolute()) {
    if (fs::exists(path, error)) return path;
  } else {
    try {
      return core::findDataFile(path.string());
    } catch (const core::InputError&) {
      const fs::path beside = fs::path(config.source).parent_path() / path;
      if (fs::exists(beside, error)) return beside;
    }
  }
  throw core::InputError(config.source + ": field '" + field + "' names '" + path.string() +
                         "', which does not exist (nor under the data path: $COHARVEST_DATA_DIR, the install "
                         "tree, the source tree); fix the path");
}

std::optional<control::SkillKind> skillOf(m::ArmCommandType type) {
  switch (type) {
    case m::ARM_COMMAND_TYPE_SCAN: return control::SkillKind::kScan;
    case m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS: return control::SkillKind::kMoveAlong;
    case m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP: return control::SkillKind::kApproachAndGrasp;
    case m::ARM_COMMAND_TYPE_PLACE: return control::SkillKind::kPlace;
    case m::ARM_COMMAND_TYPE_STOP: return control::SkillKind::kStop;
    case m::ARM_COMMAND_TYPE_VERIFY_EMPTY: return control::SkillKind::kVerifyEmpty;
    case m::ARM_COMMAND_TYPE_RETREAT: return control::SkillKind::kRetreat;
    default: return std::nullopt;
  }
}

m::CommandResult resultOf(control::SkillResult r) {
  switch (r) {
    case control::SkillResult::kSucceeded: return m::COMMAND_RESULT_SUCCEEDED;
    case control::SkillResult::kFailed: return m::COMMAND_RESULT_FAILED;
    case control::SkillResult::kAborted: return m::COMMAND_RESULT_ABORTED;
  }
  return m::COMMAND_RESULT_FAILED;
}

}  // namespace

struct ArmNode::Impl {
  using Task = std::variant<control::ArmTask, control::ConnectTask>;

  explicit Impl(ArmNodeOptions options_in)
      : options(std::move(options_in)),
        config(options.config),
        role(config.role),
        arm(role == ArmRole::kGrasp ? transport::Arm::kGrasp : transport::Arm::kSearch),
        message_arm(role == ArmRole::kGrasp ? m::ARM_ROLE_GRASP : m::ARM_ROLE_SEARCH),
        process(role == ArmRole::kGrasp ? "grasp_arm" : "search_arm"),
        model(core::RobotModel::fromUrdfFile(resolve(config, config.urdf, "urdf"))),
        camera(core::D435CameraModel::fromYamlFile(resolve(config, config.camera_intrinsics, "camera_intrinsics"))),
        perception(makeDetector(), perception::MaskedDepthLocalizerConfig{},
                   control::CameraPoseModel(model, config.world_T_base), camera.parameters()),
        participant(participantOptions()),
        driver(participant, role),
        inference(driver, perception, [this](const control::PerceivedFrame& f) { publishDetections(f); }),
        skills(driver, inference, model, config, camera.parameters().color,
               [this](const control::ViewpointObservation& v) { publishObservation(v); }) {
    detections_pub = std::make_unique<transport::Publisher<m::Detections>>(participant, transport::topics::detections(arm),
                                                                          QosClass::kReliable);
    observations_pub = std::make_unique<transport::Publisher<m::AppleObservations>>(
        participant, transport::topics::observations(arm), QosClass::kReliable);
    state_pub = std::make_unique<transport::Publisher<m::ArmStatus>>(participant, transport::topics::armState(arm),
                                                                    QosClass::kReliable);
    heartbeat_pub = std::make_unique<transport::Publisher<m::Heartbeat>>(
        participant, transport::topics::heartbeat(process), QosClass::kHeartbeat);
    command_sub = std::make_unique<transport::Subscriber<m::ArmCommand>>(
        participant, transport::topics::armCommand(arm), QosClass::kReliable, queue,
        [this](m::ArmCommand&& c) { onCommand(c); });
    estop_sub = std::make_unique<transport::Subscriber<m::EmergencyStop>>(
        participant, transport::topics::emergencyStop(), QosClass::kReliable, queue,
        [this](m::EmergencyStop&& e) { onEmergencyStop(e); });
    if (config.grasp.known_apple_share > 0.0) {
      // The graph is the system's memory of where apples hang: every move keeps out of them,
      // not only the approach's (its camera sees the few round its target).
      graph_sub = std::make_unique<transport::Subscriber<m::GraphSnapshot>>(
          participant, transport::topics::graphSnapshot(), QosClass::kLatched, queue,
          [this](m::GraphSnapshot&& g) { onGraph(g); });
    }
    if (!options.connect_picture_dir.empty()) enableConnectPictures(options.connect_picture_dir);
    if (role == ArmRole::kSearch) {
      proposal_pub = std::make_unique<transport::Publisher<m::PathProposal>>(participant, transport::topics::pathProposal(),
                                                                            QosClass::kReliable);
      request_sub = std::make_unique<transport::Subscriber<m::PathRequest>>(
          participant, transport::topics::pathRequest(), QosClass::kReliable, queue,
          [this](m::PathRequest&& r) { onPathRequest(r); });
    }
  }

  std::unique_ptr<perception::YoloDetector> makeDetector() {
    perception::YoloDetectorConfig d;
    d.model = resolve(config, config.detector.model, "detector.model");
    if (!config.detector.weights.empty()) d.weights = resolve(config, config.detector.weights, "detector.weights");
    d.confidence_threshold = static_cast<float>(config.detector.confidence);
    d.nms_iou_threshold = static_cast<float>(config.detector.nms);
    d.threads = config.detector.threads;
    d.letterbox.input_width = config.detector.input_size;
    d.letterbox.input_height = config.detector.input_size;
    try {
      auto detector = std::make_unique<perception::YoloDetector>(d);
      // The driver (and its clock for log lines) does not exist yet here.
      for (const std::string& w : detector->warnings()) std::cerr << "coharvest_arm: detector warning: " << w << "\n";
      return detector;
    } catch (const core::InputError& e) {
      throw core::InputError(config.source + ": field 'detector.model': " + e.what());
    }
  }

  transport::ParticipantOptions participantOptions() const {
    transport::ParticipantOptions p;
    p.profile_file = transport::resolveProfileFileFromEnvironment(options.dds_profile);
    p.domain_id = options.domain_id;
    p.name = std::string("coharvest_arm.") + control::toString(role);
    return p;
  }

  // Pictures of the In-Image RRT-Connect attempts, written as they come; a report without them
  // beats an arm that stops for one, so a failure to write only ends the pictures.
  void enableConnectPictures(const std::filesystem::path& dir) {
    std::error_code error;
    std::filesystem::create_directories(dir, error);
    if (error) {
      throw core::InputError("--connect-pictures: cannot create '" + dir.string() + "': " + error.message() +
                             "; pass a writable directory");
    }
    skills.setConnectPictureSink([this, dir](const std::string& name, const cv::Mat& picture) {
      constexpr int kMaxPictures = 60;  // ~300 kB each: bounds a long run's report
      if (connect_pictures_written >= kMaxPictures) return;
      const std::filesystem::path file = dir / (name + ".png");
      if (!cv::imwrite(file.string(), picture)) {
        log("cannot write " + file.string() + "; no more connect pictures this run");
        connect_pictures_written = kMaxPictures;
        return;
      }
      ++connect_pictures_written;
    });
  }

  void log(const std::string& line) {
    std::lock_guard<std::mutex> lock(log_mutex);
    std::cerr << "coharvest_arm[" << control::toString(role) << "] t=" << std::fixed << std::setprecision(3)
              << driver.now() << " " << line << std::endl;
  }

  // ------------------------------------------------------------------ publishing (any thread)
  void publishDetections(const control::PerceivedFrame& f) {
    m::Detections msg;
    msg.stamp(stampOf(f.stamp_s));
    msg.frame_sequence(f.sequence);
    msg.camera_name(f.camera_name.empty() ? std::string(control::toString(role)) + "_wrist" : f.camera_name);
    msg.image_width(static_cast<std::uint32_t>(std::max(1, f.image_width)));
    msg.image_height(static_cast<std::uint32_t>(std::max(1, f.image_height)));
    for (const control::LocatedApple& a : f.apples) {
      const perception::PixelBox b = a.detection.box.clipped(f.image_width, f.image_height);
      m::Detection d;
      d.x_min(static_cast<float>(b.x1));
      d.y_min(static_cast<float>(b.y1));
      d.x_max(static_cast<float>(b.x2));
      d.y_max(static_cast<float>(b.y2));
      d.score(std::clamp(a.detection.score, 0.0F, 1.0F));
      d.class_id(static_cast<std::uint32_t>(std::max(0, a.detection.class_id)));
      msg.detections().push_back(d);
    }
    detections_pub->publish(msg);
  }

  void publishObservation(const control::ViewpointObservation& v) {
    m::AppleObservations msg;
    msg.stamp(stampOf(v.frame.stamp_s));
    msg.frame_sequence(v.frame.sequence);
    msg.observing_arm(message_arm);
    m::Pose pose;
    pose.position(point(v.frame.world_T_camera.translation()));
    const Eigen::Quaterniond q(v.frame.world_T_camera.linear());
    pose.orientation().x(q.x());
    pose.orientation().y(q.y());
    pose.orientation().z(q.z());
    pose.orientation().w(q.w());
    msg.camera_pose(pose);
    std::size_t filtered = 0;
    std::ostringstream scores;
    for (const control::LocatedApple& a : v.frame.apples) {
      if (!(a.diameter_m > 0.0) || !a.position_world.allFinite()) continue;
      const double range = (a.position_world - v.frame.world_T_camera.translation()).norm();
      if ((config.detector.max_range_m > 0.0 && range > config.detector.max_range_m) ||
          a.detection.score < config.detector.min_observation_score) {
        ++filtered;
        continue;
      }
      scores << " " << std::setprecision(2) << a.detection.score << "/d" << std::setprecision(3) << a.diameter_m;
      m::AppleObservation o;
      o.position(point(a.position_world));
      o.diameter(a.diameter_m);
      o.confidence(static_cast<float>(std::clamp(a.confidence, 0.0, 1.0)));
      o.method(a.method == perception::LocalizationMethod::kDepth ? m::LOCALIZATION_METHOD_DEPTH
                                                                  : m::LOCALIZATION_METHOD_PINHOLE);
      msg.apples().push_back(o);
    }
    msg.at_viewpoint(v.at_viewpoint);
    msg.viewpoint_position(point(v.viewpoint_position));
    observations_pub->publish(msg);
    std::ostringstream s;
    s << "observations of frame " << v.frame.sequence << ": " << msg.apples().size() << " apple(s) at viewpoint ("
      << std::setprecision(3) << v.viewpoint_position.x() << ", " << v.viewpoint_position.y() << ", "
      << v.viewpoint_position.z() << ")";
    for (const auto& a : msg.apples()) {
      s << " [" << a.position().x() << ", " << a.position().y() << ", " << a.position().z() << "]";
    }
    s << " score/diameter" << scores.str();
    if (filtered > 0) s << "; " << filtered << " left out (beyond detector.max_range_m or below min_observation_score)";
    if (v.occluded_left_out > 0) {
      s << "; " << v.occluded_left_out << " partly hidden left out (depth fits no apple, pinhole range unreliable; "
        << "detector.publish_occluded_pinhole)";
    }
    if (v.off_tree_left_out > 0) {
      s << "; " << v.off_tree_left_out << " left out in or on the harvest bin (fixed_boxes) or on the ground";
    }
    log(s.str());
  }

  struct Status {
    m::ArmState state = m::ARM_STATE_IDLE;
    std::uint64_t id = 0;
    m::CommandResult result = m::COMMAND_RESULT_NONE;
    std::string error;
    bool target_absent = false;
    std::optional<Eigen::Vector3d> reached;
  };

  void publishStatus(const Status& s) {
    m::ArmStatus msg;
    msg.stamp(stampOf(driver.now()));
    msg.arm(message_arm);
    msg.state(s.state);
    msg.active_command_id(s.id);
    msg.result(s.result);
    msg.error_text(s.error);
    msg.target_absent(s.target_absent);
    msg.has_reached_location(s.reached.has_value());
    if (s.reached) msg.reached_location(point(*s.reached));
    const auto g = driver.gripper();
    msg.holding_apple(g && g->holding);
    state_pub->publish(msg);
  }

  void setStatus(Status s) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      status = s;
    }
    publishStatus(s);
  }

  // ------------------------------------------------------------------ inputs (main thread)
  void onGraph(const m::GraphSnapshot& g) {
    std::vector<control::KnownApple> apples;
    for (const m::GraphNode& n : g.nodes()) {
      if (n.type() != m::GRAPH_NODE_TYPE_RED_APPLE && n.type() != m::GRAPH_NODE_TYPE_BLUE_APPLE) continue;
      apples.push_back({vec(n.position()), n.estimated_diameter()});
    }
    if (!graph_taken) {
      log("took the coordinator's graph (revision " + std::to_string(g.revision()) + ", " + std::to_string(apples.size()) +
          " apple(s)): its apples are obstacles of every move, but within grasp.known_apple_clearance_m of the apple "
          "approached or held; each motion's entry says how many");
      graph_taken = true;
    }
    skills.setKnownApples(std::move(apples));
  }

  void onCommand(const m::ArmCommand& c) {
    if (c.arm() != message_arm) {
      log("ignored command " + std::to_string(c.command_id()) + ": addressed to the other arm");
      return;
    }
    const std::optional<control::SkillKind> kind = skillOf(c.type());
    if (!kind) return;  // validation refuses unknown types already
    if (takenBefore(c.command_id(), "command")) return;
    if (estop_engaged.load()) {
      log("refused command " + std::to_string(c.command_id()) + ": emergency stop engaged");
      setStatus(Status{m::ARM_STATE_IDLE, c.command_id(), m::COMMAND_RESULT_FAILED,
                       "emergency stop engaged; commands are refused until it is released", false, std::nullopt});
      return;
    }
    control::ArmTask task;
    task.id = c.command_id();
    task.kind = *kind;
    for (const m::Point& p : c.waypoints()) task.waypoints.push_back(vec(p));
    const Eigen::Vector3d target = vec(c.target());
    if (target.norm() > 0.0) task.target = target;
    task.target_diameter_m = c.target_diameter();
    if (*kind == control::SkillKind::kStop) {
      preempt("STOP command " + std::to_string(task.id));
      driver.holdPosition(currentJoints());
      // STOP is answered at once: the arm holds now, whatever was running ends ABORTED.
      log("command " + std::to_string(task.id) + " STOP: holding position");
      setStatus(Status{m::ARM_STATE_IDLE, task.id, m::COMMAND_RESULT_SUCCEEDED, "", false, std::nullopt});
      return;
    }
    enqueue(task, "command " + std::to_string(task.id));
  }

  /// The coordinator sends a command again while no ArmStatus has named it: the first one may
  /// never have arrived, or the status that named it may not have yet. An id is taken once (a
  /// second SCAN would abort the first and start over); the status, repeated at status_hz,
  /// answers for it.
  bool takenBefore(std::uint64_t id, const char* what) {
    if (id != 0 && id == last_taken_id) {
      log(std::string(what) + " " + std::to_string(id) + " arrived again: already taken");
      return true;
    }
    last_taken_id = id;
    return false;
  }

  void onPathRequest(const m::PathRequest& r) {
    if (takenBefore(r.request_id(), "path request")) return;
    if (estop_engaged.load()) {
      setStatus(Status{m::ARM_STATE_IDLE, r.request_id(), m::COMMAND_RESULT_FAILED,
                       "emergency stop engaged; commands are refused until it is released", false, std::nullopt});
      return;
    }
    control::ConnectTask t;
    t.id = r.request_id();
    t.apple_node_id = r.apple_node_id();
    t.apple_position = vec(r.apple_position());
    t.green_ids.assign(r.subgraph_node_ids().begin(), r.subgraph_node_ids().end());
    for (const m::Point& p : r.subgraph_positions()) t.green_positions.push_back(vec(p));
    enqueue(t, "path request " + std::to_string(t.id));
  }

  void onEmergencyStop(const m::EmergencyStop& e) {
    if (e.engaged()) {
      if (!estop_engaged.exchange(true)) {
        log("EMERGENCY STOP engaged by '" + e.source() + "': " + e.reason());
      }
      preempt("emergency stop");
      // Vacuum stays as it is: dropping a held apple is not a safe stop.
      driver.holdPosition(currentJoints());
    } else if (estop_engaged.exchange(false)) {
      log("emergency stop released by '" + e.source() + "'");
    }
  }

  core::JointVector6 currentJoints() const {
    const auto j = driver.joints();
    return j ? j->position : config.initial_q;
  }

  /// Aborts the running command and drops the pending one (a newer command, STOP, or e-stop).
  void preempt(const std::string& why) {
    std::lock_guard<std::mutex> lock(mutex);
    if (pending) {
      const std::uint64_t id = std::visit([](const auto& t) { return t.id; }, *pending);
      pending.reset();
      log("dropped pending " + std::to_string(id) + " (" + why + ")");
    }
    if (active_id != 0) {
      skills.requestAbort();
      log("aborting " + std::to_string(active_id) + " (" + why + ")");
    }
  }

  void enqueue(Task task, const std::string& what) {
    std::lock_guard<std::mutex> lock(mutex);
    if (active_id != 0) {
      skills.requestAbort();
      log("aborting " + std::to_string(active_id) + " (superseded by " + what + ")");
    }
    pending = std::move(task);
    wake.notify_all();
  }

  // ------------------------------------------------------------------ control thread
  void controlLoop() {
    while (!stopping.load()) {
      Task task;
      {
        std::unique_lock<std::mutex> lock(mutex);
        wake.wait_for(lock, std::chrono::milliseconds(100), [this] { return pending.has_value() || stopping.load(); });
        if (!pending) continue;
        task = std::move(*pending);
        pending.reset();
        // Cleared under the same lock that preempt() aborts under, so no abort meant for this
        // command can be lost and none meant for the previous one leaks into it.
        skills.clearAbort();
        active_id = std::visit([](const auto& t) { return t.id; }, task);
      }
      if (const auto* t = std::get_if<control::ArmTask>(&task)) {
        runCommand(*t);
      } else {
        runConnect(std::get<control::ConnectTask>(task));
      }
      std::lock_guard<std::mutex> lock(mutex);
      active_id = 0;
    }
  }

  void runCommand(const control::ArmTask& task) {
    const auto start = std::chrono::steady_clock::now();
    const double start_sim = driver.now();
    log("command " + std::to_string(task.id) + " " + control::toString(task.kind) + " started");
    setStatus(Status{m::ARM_STATE_EXECUTING, task.id, m::COMMAND_RESULT_RUNNING, "", false, std::nullopt});
    control::SkillOutcome outcome;
    try {
      outcome = skills.run(task);
    } catch (const std::exception& e) {
      outcome.result = control::SkillResult::kFailed;
      outcome.reason = std::string("internal error: ") + e.what();
    }
    finish(task.id, control::toString(task.kind), outcome, start, start_sim);
  }

  void runConnect(const control::ConnectTask& task) {
    const auto start = std::chrono::steady_clock::now();
    const double start_sim = driver.now();
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& g : task.green_positions) nearest = std::min(nearest, (g - task.apple_position).norm());
    std::ostringstream where;
    where << std::fixed << std::setprecision(3) << " at (" << task.apple_position.x() << ", " << task.apple_position.y()
          << ", " << task.apple_position.z() << ") started (" << task.green_ids.size() << " green node(s)";
    if (std::isfinite(nearest)) where << ", the nearest " << std::setprecision(2) << nearest << " m away";
    where << ")";
    log("path request " + std::to_string(task.id) + " for apple node " + std::to_string(task.apple_node_id) + where.str());
    setStatus(Status{m::ARM_STATE_EXECUTING, task.id, m::COMMAND_RESULT_RUNNING, "", false, std::nullopt});
    control::PathProposalResult proposal;
    control::SkillOutcome outcome;
    try {
      outcome = skills.connect(task, proposal);
    } catch (const std::exception& e) {
      outcome.result = control::SkillResult::kFailed;
      outcome.reason = std::string("internal error: ") + e.what();
      proposal = control::PathProposalResult{};
    }
    if (outcome.result != control::SkillResult::kAborted) {
      m::PathProposal msg;
      msg.stamp(stampOf(driver.now()));
      msg.request_id(task.id);
      msg.apple_node_id(task.apple_node_id);
      msg.found(proposal.found && outcome.succeeded());
      if (msg.found()) {
        msg.start_node_id(proposal.start_node_id);
        for (const Eigen::Vector3d& p : proposal.waypoints_world) msg.waypoints().push_back(point(p));
      }
      proposal_pub->publish(msg);
    }
    finish(task.id, "CONNECT", outcome, start, start_sim);
  }

  void finish(std::uint64_t id, const std::string& kind, const control::SkillOutcome& outcome,
              std::chrono::steady_clock::time_point start, double start_sim) {
    Status s;
    s.state = m::ARM_STATE_IDLE;
    s.id = id;
    s.result = resultOf(outcome.result);
    if (outcome.result != control::SkillResult::kSucceeded) {
      s.error = outcome.reason.empty() ? std::string("no reason given") : outcome.reason;
    }
    s.target_absent = outcome.target_absent;
    s.reached = outcome.reached_location;
    {
      // Idle before the report goes out: a command sent in answer to it must not abort this one.
      std::lock_guard<std::mutex> lock(mutex);
      active_id = 0;
    }
    setStatus(s);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::ostringstream line;
    line << "command " << id << " " << kind << " ended " << control::toString(outcome.result) << " after "
         << std::setprecision(2) << std::fixed << driver.now() - start_sim << " s sim (" << wall << " s wall): " << outcome.reason
         << (outcome.target_absent ? " [target absent]" : "") << (outcome.holding_apple ? " [holding]" : "");
    if (!skills.motionTimings().empty()) line << " | motions planned/took: " << skills.motionTimings();
    if (!skills.recoveries().empty()) line << " | RECOVERED from an invalid start: " << skills.recoveries();
    log(line.str());
  }

  int run(const std::atomic<bool>& stop) {
    log("waiting for the simulator's joint states (domain " + std::to_string(options.domain_id) + ")");
    while (!driver.waitUntilConnected(std::chrono::milliseconds(200))) {
      if (stop.load()) return 0;
      if (std::chrono::steady_clock::now() - created > std::chrono::duration<double>(options.connect_timeout_s)) {
        std::cerr << "coharvest_arm: no joint states on " << transport::topics::jointStates(arm) << " within "
                  << options.connect_timeout_s << " s; is coharvest_sim streaming on domain " << options.domain_id
                  << "?\n";
        return 1;
      }
    }
    log("connected; " + std::to_string(config.scan_viewpoints.size()) + " scan viewpoint(s)" +
        (config.scan_views ? " and " + std::to_string(config.scan_views->targets.size()) + " scan view(s)" : "") +
        (config.wood_map.enabled ? ", wood map on" : ""));
    inference.start();
    std::thread control_thread([this] { controlLoop(); });
    const auto heartbeat_period = std::chrono::duration<double>(1.0 / config.heartbeat_hz);
    const auto status_period = std::chrono::duration<double>(1.0 / config.status_hz);
    auto next_heartbeat = std::chrono::steady_clock::now();
    auto next_status = next_heartbeat;
    auto next_stats = next_heartbeat + std::chrono::seconds(10);
    std::uint64_t beat = 0;
    while (!stop.load()) {
      queue.waitAndDrain(std::chrono::milliseconds(20));
      const auto now = std::chrono::steady_clock::now();
      if (now >= next_heartbeat) {
        m::Heartbeat hb;
        hb.stamp(stampOf(driver.now()));
        hb.process_name(process);
        hb.pid(static_cast<std::uint32_t>(::getpid()));
        hb.sequence_number(++beat);
        heartbeat_pub->publish(hb);
        next_heartbeat += std::chrono::duration_cast<std::chrono::steady_clock::duration>(heartbeat_period);
        if (next_heartbeat < now) next_heartbeat = now;
      }
      if (now >= next_status) {
        Status s;
        {
          std::lock_guard<std::mutex> lock(mutex);
          s = status;
        }
        publishStatus(s);
        next_status = now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(status_period);
      }
      if (now >= next_stats) {
        log("perception: " + std::to_string(inference.processedFrames()) + " frame(s) processed, " +
            std::to_string(inference.droppedFrames()) + " stale frame(s) dropped, " +
            std::to_string(inference.failedFrames()) + " failed");
        next_stats = now + std::chrono::seconds(10);
      }
    }
    log("stopping");
    stopping.store(true);
    preempt("shutdown");
    wake.notify_all();
    control_thread.join();
    inference.stop();
    return 0;
  }

  ArmNodeOptions options;
  control::ArmConfig config;
  ArmRole role;
  transport::Arm arm;
  m::ArmRole message_arm;
  std::string process;
  std::mutex log_mutex;
  core::RobotModel model;
  core::D435CameraModel camera;
  control::YoloFramePerception perception;
  transport::Participant participant;
  drivers::SimArmDriver driver;
  control::InferenceWorker inference;
  control::ArmSkills skills;
  int connect_pictures_written = 0;
  transport::MessageQueue queue;
  std::unique_ptr<transport::Publisher<m::Detections>> detections_pub;
  std::unique_ptr<transport::Publisher<m::AppleObservations>> observations_pub;
  std::unique_ptr<transport::Publisher<m::ArmStatus>> state_pub;
  std::unique_ptr<transport::Publisher<m::Heartbeat>> heartbeat_pub;
  std::unique_ptr<transport::Publisher<m::PathProposal>> proposal_pub;
  std::unique_ptr<transport::Subscriber<m::ArmCommand>> command_sub;
  std::uint64_t last_taken_id = 0;  ///< main thread only (onCommand, onPathRequest)
  std::unique_ptr<transport::Subscriber<m::EmergencyStop>> estop_sub;
  std::unique_ptr<transport::Subscriber<m::PathRequest>> request_sub;
  std::unique_ptr<transport::Subscriber<m::GraphSnapshot>> graph_sub;  ///< grasp.known_apple_share > 0
  bool graph_taken = false;  ///< main thread: a graph snapshot has come (logged once)

  std::mutex mutex;
  std::condition_variable wake;
  std::optional<Task> pending;
  std::uint64_t active_id = 0;
  Status status;
  std::atomic<bool> estop_engaged{false};
  std::atomic<bool> stopping{false};
  std::chrono::steady_clock::time_point created = std::chrono::steady_clock::now();
};

ArmNode::ArmNode(ArmNodeOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}
ArmNode::~ArmNode() = default;
int ArmNode::run(const std::atomic<bool>& stop) { return impl_->run(stop); }

}  // namespace coharvest::apps
