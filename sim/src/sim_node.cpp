#include "coharvest/sim/sim_node.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <iomanip>
#include <iostream>
#include <mutex>
#include <optional>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "coharvest/sim/fault_injection.hpp"
#include "coharvest/sim/sim_control.hpp"
#include "coharvest/transport/message_queue.hpp"
#include "coharvest/transport/message_validation.hpp"
#include "coharvest/transport/participant.hpp"
#include "coharvest/transport/publisher.hpp"
#include "coharvest/transport/subscriber.hpp"
#include "coharvest/transport/topics.hpp"

namespace coharvest::sim {
namespace {

namespace m = coharvest_msgs::msg;
using transport::QosClass;
using WallClock = std::chrono::steady_clock;

transport::Arm topicArm(ArmRole role) { return role == ArmRole::kGrasp ? transport::Arm::kGrasp : transport::Arm::kSearch; }
m::ArmRole messageArm(ArmRole role) { return role == ArmRole::kGrasp ? m::ARM_ROLE_GRASP : m::ARM_ROLE_SEARCH; }
std::size_t armIndex(ArmRole role) { return role == ArmRole::kGrasp ? 0U : 1U; }

/// Sim seconds as a message stamp, rounded to the nanosecond: every message stamped at one
/// instant carries the same Time, so a frame and a joint state can be matched exactly.
m::Time stampOf(double sim_s) {
  return transport::toMessageTime(std::chrono::nanoseconds(std::llround(std::max(0.0, sim_s) * 1e9)));
}

std::vector<double> toVector(const core::JointVector6& q) { return {q.data(), q.data() + 6}; }

core::JointVector6 toJoints(const std::vector<double>& values) {
  core::JointVector6 q;
  for (int j = 0; j < 6; ++j) {
    q[j] = values[static_cast<std::size_t>(j)];
  }
  return q;
}

m::Pose toPose(const Eigen::Isometry3d& pose) {
  m::Pose out;
  out.position().x(pose.translation().x());
  out.position().y(pose.translation().y());
  out.position().z(pose.translation().z());
  const Eigen::Quaterniond q(pose.linear());
  out.orientation().x(q.x());
  out.orientation().y(q.y());
  out.orientation().z(q.z());
  out.orientation().w(q.w());
  return out;
}

m::AppleTruthState truthState(AppleState state) {
  switch (state) {
    case AppleState::kHanging:
      return m::APPLE_TRUTH_STATE_HANGING;
    case AppleState::kGrasped:
      return m::APPLE_TRUTH_STATE_GRASPED;
    case AppleState::kPicked:
      return m::APPLE_TRUTH_STATE_PICKED;
    case AppleState::kDropped:
      return m::APPLE_TRUTH_STATE_DROPPED;
  }
  return m::APPLE_TRUTH_STATE_HANGING;
}

std::string_view graspStatusName(GraspStatus status) {
  switch (status) {
    case GraspStatus::kGrasped:
      return "grasped";
    case GraspStatus::kNoAppleInTolerance:
      return "no apple within tolerance";
    case GraspStatus::kMisaligned:
      return "misaligned";
    case GraspStatus::kAlreadyHolding:
      return "already holding";
  }
  return "?";
}

std::string fixed(double value, int digits) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(digits) << value;
  return out.str();
}

/// Issue 8's denominator on stderr, with why each apple left out is left out: "no IK" covers the
/// grasp and the pre-grasp pose, "enclosed by wood" the trunk and branches.
void logReachability(const GroundTruth& truth, std::ostream& out) {
  int reachable = 0;
  int no_ik = 0;
  int wood = 0;
  int behind_apples = 0;
  for (const AppleTruth& apple : truth.apples) {
    switch (apple.grasp_reach.blocked_by) {
      case ReachBlock::kNone:
        reachable += apple.reachable_by_grasp_arm ? 1 : 0;
        break;
      case ReachBlock::kNoIk:
      case ReachBlock::kNoPreGraspIk:
        ++no_ik;
        break;
      case ReachBlock::kTrunk:
      case ReachBlock::kBranch:
        ++wood;
        break;
      case ReachBlock::kApple:
        ++behind_apples;
        break;
    }
  }
  std::ostringstream text;
  text << "coharvest_sim: ground truth: " << truth.apples.size() << " apples, " << reachable
       << " reachable by the Grasp arm (" << no_ik << " no IK, " << wood << " enclosed by wood, " << behind_apples
       << " behind other apples)\n";
  for (const AppleTruth& apple : truth.apples) {
    if (!apple.reachable_by_grasp_arm) {
      text << "coharvest_sim: ground truth: apple " << apple.id + 1 << " at (" << fixed(apple.position.x(), 2) << ", "
           << fixed(apple.position.y(), 2) << ", " << fixed(apple.position.z(), 2)
           << ") m not reachable: " << describeReach(apple.grasp_reach) << "\n";
    }
  }
  out << text.str() << std::flush;
}

/// One line per counted collision (an episode per arm link and body, so a stuck arm logs once),
/// and a last word when a run has had so many that more lines would only bury the rest.
class CollisionLog {
 public:
  void logNew(const SimWorld& world, std::ostream& out) {
    const std::vector<CollisionEvent> events = world.collisionsSince(seen_);
    for (const CollisionEvent& event : events) {
      ++seen_;
      if (seen_ <= kMaxLines) {
        out << "coharvest_sim: collision: t=" << fixed(event.time_s, 2) << " s " << armRoleName(event.arm)
            << " arm link " << event.link << " vs " << event.other << "\n";
      } else if (seen_ == kMaxLines + 1) {
        out << "coharvest_sim: collision: " << kMaxLines
            << " logged; further ones are only counted (rt/sim/ground_truth)\n";
      }
    }
    if (!events.empty()) {
      out << std::flush;
    }
  }

 private:
  static constexpr std::size_t kMaxLines = 200;
  std::size_t seen_ = 0;
};

/// One line per apple knocked off its stem or lost by a cup, for telling drops apart.
class AppleLossLog {
 public:
  void logNew(const SimWorld& world, std::ostream& out) {
    const std::vector<AppleLossEvent> events = world.appleLossesSince(seen_);
    for (const AppleLossEvent& e : events) {
      ++seen_;
      out << "coharvest_sim: apple " << e.apple_id + 1 << " " << e.what << ": t=" << fixed(e.time_s, 2) << " s, "
          << fixed(e.force_n, 1) << " N";
      if (e.arm) out << " on the " << armRoleName(*e.arm) << " arm's cup" << (e.stem_intact ? ", stem intact" : ", stem broken");
      if (!e.pressed_against.empty()) out << (e.arm ? ", pressed against " : ", touching ") << e.pressed_against;
      out << "\n";
    }
    if (!events.empty()) out << std::flush;
  }

 private:
  std::size_t seen_ = 0;
};

void checkRate(const char* option, double hz, bool may_be_zero) {
  if (!std::isfinite(hz) || hz < 0.0 || (!may_be_zero && hz == 0.0) || hz > 10000.0) {
    throw std::invalid_argument(std::string(option) + " is " + std::to_string(hz) + " Hz; it must lie in " +
                                (may_be_zero ? "[0" : "(0") + ", 10000] Hz");
  }
}

/// Renders one camera's captured frames on its own thread, with its own renderer, and
/// publishes them: physics and the other streams go on meanwhile, and the two cameras render
/// at once where two cores are free. Frames are rendered in capture order.
class FrameWorker {
 public:
  FrameWorker(const SimWorld& world, core::D435CameraModel camera, transport::Publisher<m::RgbdFrame>& publisher,
              std::size_t camera_index, CameraFaults faults)
      : world_(world),
        renderer_(std::move(camera)),
        publisher_(publisher),
        camera_index_(camera_index),
        faults_(faults),
        thread_([this] { loop(); }) {}
  ~FrameWorker() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closing_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }
  FrameWorker(const FrameWorker&) = delete;
  FrameWorker& operator=(const FrameWorker&) = delete;

  void submit(FrameCapture&& capture) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      jobs_.push_back(std::move(capture));
    }
    wake_.notify_all();
  }

  /// Whether --drop-frames loses the camera's next frame. A lost frame takes its sequence
  /// number (receivers see the gap) but is neither captured, rendered nor published: decided
  /// on the loop's thread before capture, so it costs nothing.
  bool dropsNext() {
    // Only the loop's thread touches next_sequence_.
    if (!dropsFrame(faults_, camera_index_, ++next_sequence_)) {
      return false;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      jobs_.push_back(std::nullopt);
      ++dropped_;
    }
    wake_.notify_all();
    return true;
  }

  /// Blocks until every submitted frame is published.
  void waitIdle() {
    std::unique_lock<std::mutex> lock(mutex_);
    idle_.wait(lock, [this] { return jobs_.empty() && !busy_; });
  }
  /// The same for at most `timeout`; true when idle.
  bool waitIdleFor(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return idle_.wait_for(lock, timeout, [this] { return jobs_.empty() && !busy_; });
  }

  [[nodiscard]] std::uint64_t published() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return published_;
  }
  [[nodiscard]] std::uint64_t dropped() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return dropped_;
  }
  [[nodiscard]] std::uint64_t applesHoled() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return apples_holed_;
  }

 private:
  void loop() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      wake_.wait(lock, [this] { return closing_ || !jobs_.empty(); });
      if (jobs_.empty()) {
        return;  // closing, nothing left
      }
      std::optional<FrameCapture> capture = std::move(jobs_.front());
      jobs_.pop_front();
      if (!capture) {
        ++sequence_;  // a dropped frame: its number is skipped
        if (jobs_.empty()) {
          idle_.notify_all();
        }
        continue;
      }
      busy_ = true;
      lock.unlock();
      RgbdImage image = world_.renderCapture(*capture, renderer_);
      const DepthHoleResult holes =
          punchDepthHoles(faults_, image.frame.depth, image.frame.object_id, capture->frame_seed);
      publish(std::move(image));
      lock.lock();
      busy_ = false;
      ++published_;
      apples_holed_ += static_cast<std::uint64_t>(holes.apples_holed);
      if (jobs_.empty()) {
        idle_.notify_all();
      }
    }
  }

  void publish(RgbdImage&& image) {
    const core::CameraIntrinsics& k = image.frame.intrinsics;
    m::RgbdFrame msg;
    msg.stamp(stampOf(image.stamp_s));
    msg.sequence_number(++sequence_);
    msg.camera_name(std::string(armRoleName(image.arm)) + "_wrist");
    msg.frame_id("camera_color_optical_frame");
    msg.width(static_cast<std::uint32_t>(k.width));
    msg.height(static_cast<std::uint32_t>(k.height));
    msg.intrinsics().fx(k.fx);
    msg.intrinsics().fy(k.fy);
    msg.intrinsics().cx(k.cx);
    msg.intrinsics().cy(k.cy);
    msg.bgr8(std::move(image.frame.bgr));
    msg.depth_mm(std::move(image.frame.depth));
    msg.joint_positions(toVector(image.joint_positions));
    publisher_.publish(msg);
  }

  const SimWorld& world_;
  RgbdRenderer renderer_;
  transport::Publisher<m::RgbdFrame>& publisher_;
  std::size_t camera_index_;
  CameraFaults faults_;
  std::uint64_t sequence_ = 0;       // the worker's: the number of the frame it publishes
  std::uint64_t next_sequence_ = 0;  // the loop's: frames scheduled so far, dropped ones included
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::deque<std::optional<FrameCapture>> jobs_;  // nullopt: a dropped frame
  bool busy_ = false;
  bool closing_ = false;
  std::uint64_t published_ = 0;
  std::uint64_t dropped_ = 0;
  std::uint64_t apples_holed_ = 0;
  std::thread thread_;  // last: starts after the members it uses exist
};

}  // namespace

struct SimNode::Impl {
  struct ArmIo {
    ArmRole role = ArmRole::kGrasp;
    std::unique_ptr<transport::Publisher<m::JointState>> joint_states;
    std::unique_ptr<transport::Publisher<m::GripperState>> gripper_state;
    std::unique_ptr<transport::Publisher<m::RgbdFrame>> camera;
    std::unique_ptr<transport::Subscriber<m::JointCommand>> joint_command;
    std::unique_ptr<transport::Subscriber<m::JointTrajectory>> joint_trajectory;
    std::unique_ptr<transport::Subscriber<m::GripperCommand>> gripper_command;
    TrajectoryFollower trajectory;
    bool vacuum_on = false;
  };

  SimNodeOptions options;
  std::ostream& log;
  core::RobotModel model;
  core::D435CameraModel camera_model;
  SimWorld world;
  transport::MessageQueue queue;
  std::unique_ptr<transport::Participant> participant;
  std::array<ArmIo, 2> arms;
  std::unique_ptr<transport::Publisher<m::SimClock>> clock;
  std::unique_ptr<transport::Publisher<m::SimGroundTruth>> ground_truth;
  std::unique_ptr<transport::Publisher<m::Heartbeat>> heartbeat;
  std::uint64_t heartbeat_sequence = 0;
  RealTimeFactorMeter rtf_meter;
  std::uint64_t joint_states_published = 0;
  CollisionLog collision_log;
  AppleLossLog apple_loss_log;

  Impl(const SceneDescription& scene, const core::RobotModel& model_in, core::D435CameraModel camera,
       SimNodeOptions options_in, std::ostream& log_in)
      : options(std::move(options_in)),
        log(log_in),
        model(model_in),
        camera_model(camera),
        world(scene, model_in, options.world, std::move(camera)) {
    if (!std::isfinite(options.real_time_factor) || options.real_time_factor < 0.0) {
      throw std::invalid_argument("--rtf is " + std::to_string(options.real_time_factor) +
                                  "; give 1 for real time, > 1 faster, 0 as fast as possible");
    }
    checkRate("--camera-hz", options.camera_hz, true);
    checkRate("joint_state_hz", options.joint_state_hz, false);
    checkRate("gripper_state_hz", options.gripper_state_hz, false);
    checkRate("clock_hz", options.clock_hz, false);
    checkRate("ground_truth_hz", options.ground_truth_hz, false);
    checkRate("heartbeat_hz", options.heartbeat_hz, false);
    if (options.camera_hz > options.world.physics_rate_hz) {
      throw std::invalid_argument("--camera-hz " + std::to_string(options.camera_hz) +
                                  " is above the physics rate; give at most " +
                                  std::to_string(options.world.physics_rate_hz) + " Hz");
    }
    if (!std::isfinite(options.duration_s) || options.duration_s < 0.0) {
      throw std::invalid_argument("--duration-s must be >= 0 s (0: run until SIGINT/SIGTERM)");
    }
    options.faults.validate();
    transport::ParticipantOptions participant_options;
    participant_options.profile_file = options.profile_file;
    participant_options.domain_id = options.domain_id;
    participant_options.name = "coharvest_sim";
    participant = std::make_unique<transport::Participant>(participant_options);

    for (const ArmRole role : kArmRoles) {
      ArmIo& io = arms[armIndex(role)];
      io.role = role;
      const transport::Arm arm = topicArm(role);
      io.joint_states = std::make_unique<transport::Publisher<m::JointState>>(
          *participant, transport::topics::jointStates(arm), QosClass::kStream);
      io.gripper_state = std::make_unique<transport::Publisher<m::GripperState>>(
          *participant, transport::topics::gripperState(arm), QosClass::kStream);
      io.camera = std::make_unique<transport::Publisher<m::RgbdFrame>>(*participant, transport::topics::cameraRgbd(arm),
                                                                      QosClass::kStream);
      io.joint_command = std::make_unique<transport::Subscriber<m::JointCommand>>(
          *participant, transport::topics::jointCommand(arm), QosClass::kReliable, queue,
          [this, role](m::JointCommand&& command) { onJointCommand(role, command); });
      io.joint_trajectory = std::make_unique<transport::Subscriber<m::JointTrajectory>>(
          *participant, transport::topics::jointTrajectory(arm), QosClass::kReliable, queue,
          [this, role](m::JointTrajectory&& trajectory) { onJointTrajectory(role, trajectory); });
      io.gripper_command = std::make_unique<transport::Subscriber<m::GripperCommand>>(
          *participant, transport::topics::gripperCommand(arm), QosClass::kReliable, queue,
          [this, role](m::GripperCommand&& command) { onGripperCommand(role, command); });
    }
    clock = std::make_unique<transport::Publisher<m::SimClock>>(*participant, transport::topics::simClock(),
                                                                QosClass::kStream);
    ground_truth = std::make_unique<transport::Publisher<m::SimGroundTruth>>(
        *participant, transport::topics::simGroundTruth(), QosClass::kStream);
    heartbeat = std::make_unique<transport::Publisher<m::Heartbeat>>(*participant, transport::topics::heartbeat("sim"),
                                                                     QosClass::kHeartbeat);
  }

  // ---------------------------------------------------------------- commands (loop thread)
  bool armMatches(ArmRole role, m::ArmRole claimed, const std::string& topic) {
    if (claimed == messageArm(role)) {
      return true;
    }
    log << "coharvest_sim: refused a message on " << topic << ": field 'arm' names the "
        << (claimed == m::ARM_ROLE_GRASP ? "grasp" : "search") << " arm; this topic is the " << armRoleName(role)
        << " arm's" << std::endl;
    return false;
  }

  void onJointCommand(ArmRole role, const m::JointCommand& command) {
    const std::string topic = transport::topics::jointCommand(topicArm(role));
    if (!armMatches(role, command.arm(), topic)) {
      return;
    }
    if (command.mode() != m::JOINT_COMMAND_MODE_POSITION) {
      log << "coharvest_sim: refused a JointCommand on " << topic
          << ": field 'mode' is VELOCITY; the simulator takes POSITION targets (or a JointTrajectory on "
          << transport::topics::jointTrajectory(topicArm(role)) << "); the arm holds" << std::endl;
      return;
    }
    const core::JointVector6 q = toJoints(command.values());
    const std::string violation = jointLimitViolation(model, q, "refused a JointCommand on " + topic + " (field 'values')");
    if (!violation.empty()) {
      log << "coharvest_sim: " << violation << "; the arm holds" << std::endl;
      return;
    }
    ArmIo& io = arms[armIndex(role)];
    io.trajectory.cancel();
    world.setJointTargets(role, q);
  }

  void onJointTrajectory(ArmRole role, const m::JointTrajectory& trajectory) {
    const std::string topic = transport::topics::jointTrajectory(topicArm(role));
    if (!armMatches(role, trajectory.arm(), topic)) {
      return;
    }
    std::vector<TrajectoryKnot> knots;
    for (std::size_t i = 0; i < trajectory.points().size(); ++i) {
      const m::JointTrajectoryPoint& p = trajectory.points()[i];
      TrajectoryKnot knot;
      knot.positions = toJoints(p.positions());
      if (!p.velocities().empty()) {
        knot.velocities = toJoints(p.velocities());
      }
      knot.time_from_start_s = p.time_from_start();
      const std::string violation = jointLimitViolation(
          model, knot.positions, "refused a JointTrajectory on " + topic + " (field 'points[" + std::to_string(i) + "].positions')");
      if (!violation.empty()) {
        log << "coharvest_sim: " << violation << "; the arm keeps what it was doing" << std::endl;
        return;
      }
      knots.push_back(std::move(knot));
    }
    ArmIo& io = arms[armIndex(role)];
    try {
      io.trajectory.start(world.time(), world.jointState(role).position, std::move(knots));
    } catch (const std::invalid_argument& error) {
      log << "coharvest_sim: refused a JointTrajectory on " << topic << ": field " << error.what() << std::endl;
      return;
    }
    log << "coharvest_sim: " << armRoleName(role) << " arm follows trajectory " << trajectory.command_id() << " ("
        << trajectory.points().size() << " points, " << fixed(io.trajectory.endTime() - world.time(), 3)
        << " s) from sim t=" << fixed(world.time(), 3) << std::endl;
  }

  void onGripperCommand(ArmRole role, const m::GripperCommand& command) {
    const std::string topic = transport::topics::gripperCommand(topicArm(role));
    if (!armMatches(role, command.arm(), topic)) {
      return;
    }
    ArmIo& io = arms[armIndex(role)];
    io.vacuum_on = command.vacuum_on();
    if (command.vacuum_on()) {
      const GraspResult result = world.grasp(role);
      log << "coharvest_sim: " << armRoleName(role) << " vacuum on at sim t=" << fixed(world.time(), 3) << ": "
          << graspStatusName(result.status) << " (apple " << result.apple_id + 1 << ", "
          << fixed(result.distance_m * 1000.0, 1) << " mm from its skin, " << fixed(result.angle_rad, 3)
          << " rad off its centre)" << std::endl;
    } else {
      const std::optional<int> held = world.heldApple(role);
      world.release(role);
      log << "coharvest_sim: " << armRoleName(role) << " vacuum off at sim t=" << fixed(world.time(), 3)
          << (held ? ": released apple " + std::to_string(*held + 1) : std::string(": nothing held")) << std::endl;
    }
  }

  // ---------------------------------------------------------------- publications
  void publishJointState(ArmRole role) {
    const JointState state = world.jointState(role);
    m::JointState msg;
    msg.stamp(stampOf(world.time()));
    msg.arm(messageArm(role));
    msg.position(toVector(state.position));
    msg.velocity(toVector(state.velocity));
    arms[armIndex(role)].joint_states->publish(msg);
    ++joint_states_published;
  }

  void publishGripperState(ArmRole role) {
    ArmIo& io = arms[armIndex(role)];
    // A vacuum cup left on seals on whatever apple it is brought onto.
    if (io.vacuum_on && !world.heldApple(role)) {
      const GraspResult result = world.grasp(role);
      if (result.status == GraspStatus::kGrasped) {
        log << "coharvest_sim: " << armRoleName(role) << " cup sealed on apple " << result.apple_id + 1
            << " at sim t=" << fixed(world.time(), 3) << std::endl;
      }
    }
    m::GripperState msg;
    msg.stamp(stampOf(world.time()));
    msg.arm(messageArm(role));
    msg.vacuum_on(io.vacuum_on);
    msg.holding(io.vacuum_on && world.heldApple(role).has_value());
    io.gripper_state->publish(msg);
  }

  void publishClock(bool paused) {
    m::SimClock msg;
    msg.stamp(stampOf(world.time()));
    msg.real_time_factor(paused ? 0.0 : rtf_meter.factor());
    msg.paused(paused);
    clock->publish(msg);
  }

  void publishGroundTruth() {
    const GroundTruth truth = world.groundTruth();
    m::SimGroundTruth msg;
    msg.stamp(stampOf(truth.time_s));
    for (const AppleTruth& apple : truth.apples) {
      m::GroundTruthApple a;
      a.id(static_cast<std::uint64_t>(apple.id) + 1);  // message ids start at 1
      a.position().x(apple.position.x());
      a.position().y(apple.position.y());
      a.position().z(apple.position.z());
      a.diameter(apple.diameter_m);
      a.picked(apple.state != AppleState::kHanging && apple.state != AppleState::kGrasped);
      a.state(truthState(apple.state));
      a.reachable_by_grasp_arm(apple.reachable_by_grasp_arm);
      a.in_bin(apple.in_bin);
      msg.apples().push_back(a);
    }
    msg.search_base_pose(toPose(world.scene().search_arm.world_T_base));
    msg.grasp_base_pose(toPose(world.scene().grasp_arm.world_T_base));
    msg.search_joint_positions(toVector(world.jointState(ArmRole::kSearch).position));
    msg.grasp_joint_positions(toVector(world.jointState(ArmRole::kGrasp).position));
    msg.search_collisions(static_cast<std::uint32_t>(truth.collision_count[armIndex(ArmRole::kSearch)]));
    msg.grasp_collisions(static_cast<std::uint32_t>(truth.collision_count[armIndex(ArmRole::kGrasp)]));
    ground_truth->publish(msg);
  }

  void publishHeartbeat() {
    m::Heartbeat msg;
    msg.stamp(stampOf(world.time()));
    msg.process_name("coharvest_sim");
    msg.pid(static_cast<std::uint32_t>(::getpid()));
    msg.sequence_number(++heartbeat_sequence);
    heartbeat->publish(msg);
  }

  void logStartup() {
    const GroundTruth truth = world.groundTruth();
    std::size_t reachable = 0;
    for (const AppleTruth& apple : truth.apples) {
      reachable += apple.reachable_by_grasp_arm ? 1U : 0U;
    }
    const SceneDescription& scene = world.scene();
    log << "coharvest_sim: scene " << scene.name << " (" << scene.source << "), tree seed " << scene.tree.seed << ", "
        << truth.apples.size() << " apples, " << reachable << " reachable by the Grasp arm\n"
        << "coharvest_sim: physics " << fixed(options.world.physics_rate_hz, 0) << " Hz; joint_states "
        << fixed(options.joint_state_hz, 0) << " Hz, cameras " << fixed(options.camera_hz, 1) << " Hz, gripper_state "
        << fixed(options.gripper_state_hz, 0) << " Hz, clock " << fixed(options.clock_hz, 0) << " Hz, ground_truth "
        << fixed(options.ground_truth_hz, 0) << " Hz (sim time); heartbeat " << fixed(options.heartbeat_hz, 0)
        << " Hz wall; rtf "
        << (options.real_time_factor == 0.0 ? std::string("as fast as possible") : fixed(options.real_time_factor, 2))
        << (options.duration_s > 0.0 ? ", stops at sim t=" + fixed(options.duration_s, 3) + " s" : std::string())
        << "\n"
        << "coharvest_sim: DDS domain " << participant->domainId() << ", profile " << participant->profileFile().string()
        << std::endl;
    logReachability(truth, std::cerr);
  }

  // ---------------------------------------------------------------- the loop
  SimNodeSummary run(const SimNodeControls& controls) {
    logStartup();
    std::array<std::unique_ptr<FrameWorker>, 2> frames;
    for (const ArmRole role : kArmRoles) {
      frames[armIndex(role)] = std::make_unique<FrameWorker>(world, camera_model, *arms[armIndex(role)].camera,
                                                             armIndex(role), options.faults);
    }
    const auto frames_published = [&frames] { return frames[0]->published() + frames[1]->published(); };
    const auto frames_dropped = [&frames] { return frames[0]->dropped() + frames[1]->dropped(); };
    const auto faults_logged = [&](std::uint64_t dropped, std::uint64_t holed) {
      std::string out;
      if (options.faults.dropsAny()) out += ", " + std::to_string(dropped) + " dropped";
      if (options.faults.holesAny()) out += ", " + std::to_string(holed) + " apple depth holes";
      return out;
    };
    FixedRateSchedule joint_state_schedule(options.joint_state_hz);
    FixedRateSchedule gripper_schedule(options.gripper_state_hz);
    FixedRateSchedule clock_schedule(options.clock_hz);
    FixedRateSchedule truth_schedule(options.ground_truth_hz);
    std::optional<FixedRateSchedule> camera_schedule;
    if (options.camera_hz > 0.0) {
      camera_schedule.emplace(options.camera_hz);
    }
    RealTimePacer pacer(options.real_time_factor);
    const auto wall_start = WallClock::now();
    const auto wall_now = [&wall_start] {
      return std::chrono::duration<double>(WallClock::now() - wall_start).count();
    };
    pacer.anchor(world.time(), 0.0);
    double next_heartbeat_wall = 0.0;
    double next_log_wall = options.log_interval_s;
    double next_paused_clock_wall = 0.0;
    const double step = world.physicsStep();
    std::uint64_t truth_changes = world.appleChangeCount();
    std::uint64_t frames_scheduled = 0;
    double render_wait_s = 0.0;
    double sim_at_start = world.time();
    bool paused = options.start_paused;
    log << "coharvest_sim: streaming" << (paused ? " (paused; SIGUSR1 resumes)" : "") << std::endl;

    const auto stop = [&controls] { return controls.stop_requested && controls.stop_requested(); };
    const auto logProgress = [&](double wall) {
      log << "coharvest_sim: sim " << fixed(world.time(), 1) << " s, rtf " << fixed(rtf_meter.factor(), 2)
          << ", frames " << frames_published() << "/" << frames_scheduled
          << faults_logged(frames_dropped(), frames[0]->applesHoled() + frames[1]->applesHoled())
          << (paused ? " (paused)" : "") << std::endl;
      next_log_wall = wall + options.log_interval_s;
    };

    // What falls due at sim time t: every stream, then the camera pair.
    const auto publishDue = [&](double t) {
      if (joint_state_schedule.due(t)) {
        for (const ArmRole role : kArmRoles) {
          publishJointState(role);
        }
      }
      if (gripper_schedule.due(t)) {
        for (const ArmRole role : kArmRoles) {
          publishGripperState(role);
        }
      }
      if (clock_schedule.due(t)) {
        publishClock(false);
      }
      const bool truth_due = truth_schedule.due(t);
      if (truth_due || world.appleChangeCount() != truth_changes) {
        truth_changes = world.appleChangeCount();
        publishGroundTruth();
      }
      if (camera_schedule && camera_schedule->due(t)) {
        // The previous pair must be out before this one is captured: sim time waits for the
        // renderer rather than skipping frames.
        const auto wait_start = WallClock::now();
        for (auto& worker : frames) {
          // In slices, so that a slow frame does not stop the heartbeat (its deadline is 0.5 s).
          while (!worker->waitIdleFor(std::chrono::milliseconds(50))) {
            if (wall_now() >= next_heartbeat_wall) {
              publishHeartbeat();
              next_heartbeat_wall = wall_now() + 1.0 / options.heartbeat_hz;
            }
          }
        }
        render_wait_s += std::chrono::duration<double>(WallClock::now() - wait_start).count();
        for (const ArmRole role : kArmRoles) {
          FrameWorker& worker = *frames[armIndex(role)];
          if (!worker.dropsNext()) {
            worker.submit(world.captureFrame(role));
          }
          ++frames_scheduled;
        }
      }
    };

    // The state at the start (tick 0 of every schedule) goes out before the first step.
    publishDue(world.time());
    while (!stop()) {
      if (options.duration_s > 0.0 && world.time() + 0.5 * step >= sim_at_start + options.duration_s) {
        break;
      }
      queue.drain();
      double wall = wall_now();
      if (wall >= next_heartbeat_wall) {
        publishHeartbeat();
        next_heartbeat_wall = wall + 1.0 / options.heartbeat_hz;
      }
      if (wall >= next_log_wall) {
        logProgress(wall);
      }
      if (controls.toggle_requested && controls.toggle_requested()) {
        paused = !paused;
        log << "coharvest_sim: " << (paused ? "paused" : "resumed") << " at sim t=" << fixed(world.time(), 3)
            << std::endl;
        pacer.anchor(world.time(), wall);
      }
      if (paused) {
        // Time stands still; the clock says so and the arms' states stay visible.
        if (wall >= next_paused_clock_wall) {
          publishClock(true);
          for (const ArmRole role : kArmRoles) {
            publishJointState(role);
          }
          next_paused_clock_wall = wall + 1.0 / options.clock_hz;
        }
        queue.waitAndDrain(std::chrono::milliseconds(10));
        continue;
      }
      const double wait = pacer.waitBefore(world.time() + step, wall);
      if (wait > 0.0) {
        if (wait > 0.002) {
          // Long enough to be worth listening for commands meanwhile.
          queue.waitAndDrain(std::chrono::milliseconds(static_cast<long>(wait * 1000.0 * 0.5)));
          continue;
        }
        std::this_thread::sleep_for(std::chrono::duration<double>(wait));
      }
      for (ArmIo& io : arms) {
        if (const std::optional<core::JointVector6> target = io.trajectory.targetAt(world.time() + step)) {
          // The knots are inside the limits, but a cubic between them may overshoot.
          const std::string violation = jointLimitViolation(model, *target, "trajectory target");
          if (!violation.empty()) {
            log << "coharvest_sim: " << armRoleName(io.role) << " arm stops its trajectory at sim t="
                << fixed(world.time(), 3) << ": " << violation << std::endl;
            io.trajectory.cancel();
            continue;
          }
          world.setJointTargets(io.role, *target, io.trajectory.velocityAt(world.time() + step).value_or(core::JointVector6::Zero()));
          if (io.trajectory.finishedAt(world.time() + step)) {
            io.trajectory.cancel();
          }
        }
      }
      world.step(step);
      collision_log.logNew(world, std::cerr);
      apple_loss_log.logNew(world, std::cerr);
      const double t = world.time();
      rtf_meter.sample(t, wall_now());
      publishDue(t);
    }
    for (auto& worker : frames) {
      worker->waitIdle();
    }
    publishClock(false);
    publishGroundTruth();
    SimNodeSummary summary;
    summary.sim_time_s = world.time() - sim_at_start;
    summary.wall_time_s = wall_now();
    summary.frames_scheduled = frames_scheduled;
    summary.frames_published = frames_published();
    summary.frames_dropped = frames_dropped();
    summary.apples_holed = frames[0]->applesHoled() + frames[1]->applesHoled();
    summary.joint_states_published = joint_states_published;
    summary.render_wait_s = render_wait_s;
    log << "coharvest_sim: sim " << fixed(world.time(), 1) << " s in " << fixed(summary.wall_time_s, 1)
        << " s wall, rtf " << fixed(summary.realTimeFactor(), 2) << ", frames " << summary.frames_published << "/"
        << summary.frames_scheduled << faults_logged(summary.frames_dropped, summary.apples_holed) << ", render wait "
        << fixed(render_wait_s, 1) << " s" << std::endl;
    return summary;
  }
};

SimNode::SimNode(const SceneDescription& scene, const core::RobotModel& model, core::D435CameraModel camera,
                 SimNodeOptions options, std::ostream& log)
    : impl_(std::make_unique<Impl>(scene, model, std::move(camera), std::move(options), log)) {}

SimNode::~SimNode() = default;

SimNodeSummary SimNode::run(const SimNodeControls& controls) { return impl_->run(controls); }

const SimWorld& SimNode::world() const { return impl_->world; }

}  // namespace coharvest::sim
