#include "coharvest/drivers/sim_arm_driver.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "coharvest/transport/message_traits.hpp"
#include "coharvest/transport/topics.hpp"

namespace coharvest::drivers {
namespace {

namespace m = coharvest_msgs::msg;
using transport::QosClass;

/// Sampling step of the trajectories sent to the simulator. It follows a cubic Hermite curve
/// through knots that carry velocities, which reproduces a trapezoidal profile closely at 20 ms.
constexpr double kKnotStepS = 0.02;

double seconds(const m::Time& t) { return static_cast<double>(t.sec()) + 1e-9 * static_cast<double>(t.nanosec()); }

m::Time stampOf(double s) {
  return transport::toMessageTime(std::chrono::nanoseconds(std::llround(std::max(0.0, s) * 1e9)));
}

transport::Arm topicArm(control::ArmRole role) {
  return role == control::ArmRole::kGrasp ? transport::Arm::kGrasp : transport::Arm::kSearch;
}
m::ArmRole messageArm(control::ArmRole role) {
  return role == control::ArmRole::kGrasp ? m::ARM_ROLE_GRASP : m::ARM_ROLE_SEARCH;
}

core::JointVector6 toJoints(const std::vector<double>& v) {
  core::JointVector6 q = core::JointVector6::Zero();
  for (std::size_t i = 0; i < 6 && i < v.size(); ++i) q[static_cast<int>(i)] = v[i];
  return q;
}

std::vector<double> toVector(const core::JointVector6& q) { return {q.data(), q.data() + 6}; }

}  // namespace

struct SimArmDriver::Io {
  std::unique_ptr<transport::Subscriber<m::JointState>> joint_states;
  std::unique_ptr<transport::Subscriber<m::RgbdFrame>> camera;
  std::unique_ptr<transport::Subscriber<m::GripperState>> gripper_state;
  std::unique_ptr<transport::Subscriber<m::SimClock>> clock;
  std::unique_ptr<transport::Subscriber<m::JointState>> other_joint_states;
  std::unique_ptr<transport::Subscriber<m::JointTrajectory>> other_trajectory;
  std::unique_ptr<transport::Publisher<m::JointTrajectory>> trajectory;
  std::unique_ptr<transport::Publisher<m::JointCommand>> joint_command;
  std::unique_ptr<transport::Publisher<m::GripperCommand>> gripper_command;
};

SimArmDriver::SimArmDriver(transport::Participant& participant, control::ArmRole role)
    : role_(role), io_(std::make_unique<Io>()) {
  const transport::Arm arm = topicArm(role);
  const m::ArmRole mine = messageArm(role);
  io_->joint_states = std::make_unique<transport::Subscriber<m::JointState>>(
      participant, transport::topics::jointStates(arm), QosClass::kStream, queue_, [this, mine](m::JointState&& s) {
        if (s.arm() != mine) return;
        control::JointReading r;
        r.stamp_s = seconds(s.stamp());
        r.position = toJoints(s.position());
        r.velocity_known = s.velocity().size() == 6;
        if (r.velocity_known) r.velocity = toJoints(s.velocity());
        std::lock_guard<std::mutex> lock(mutex_);
        joints_ = r;
        clock_s_ = std::max(clock_s_, r.stamp_s);
      });
  io_->camera = std::make_unique<transport::Subscriber<m::RgbdFrame>>(
      participant, transport::topics::cameraRgbd(arm), QosClass::kStream, queue_, [this](m::RgbdFrame&& f) {
        auto frame = std::make_shared<control::CameraFrame>();
        frame->stamp_s = seconds(f.stamp());
        frame->sequence = f.sequence_number();
        frame->camera_name = f.camera_name();
        const int w = static_cast<int>(f.width());
        const int h = static_cast<int>(f.height());
        frame->intrinsics = core::CameraIntrinsics{w, h, f.intrinsics().fx(), f.intrinsics().fy(),
                                                   f.intrinsics().cx(), f.intrinsics().cy()};
        // Validation (in the Subscriber) already checked the buffer sizes against width x height.
        frame->bgr = cv::Mat(h, w, CV_8UC3);
        std::memcpy(frame->bgr.data, f.bgr8().data(), f.bgr8().size());
        frame->depth_mm = cv::Mat(h, w, CV_16UC1);
        std::memcpy(frame->depth_mm.data, f.depth_mm().data(), f.depth_mm().size() * sizeof(std::uint16_t));
        frame->joints = toJoints(f.joint_positions());
        ++frames_received_;
        std::lock_guard<std::mutex> lock(mutex_);
        frame_ = std::move(frame);
      });
  io_->gripper_state = std::make_unique<transport::Subscriber<m::GripperState>>(
      participant, transport::topics::gripperState(arm), QosClass::kStream, queue_, [this, mine](m::GripperState&& g) {
        if (g.arm() != mine) return;
        std::lock_guard<std::mutex> lock(mutex_);
        gripper_ = control::GripperReading{seconds(g.stamp()), g.vacuum_on(), g.holding()};
      });
  io_->clock = std::make_unique<transport::Subscriber<m::SimClock>>(
      participant, transport::topics::simClock(), QosClass::kStream, queue_, [this](m::SimClock&& c) {
        std::lock_guard<std::mutex> lock(mutex_);
        clock_s_ = std::max(clock_s_, seconds(c.stamp()));
        clock_seen_ = true;
      });
  const control::ArmRole other_role = role == control::ArmRole::kGrasp ? control::ArmRole::kSearch : control::ArmRole::kGrasp;
  const transport::Arm other = topicArm(other_role);
  const m::ArmRole theirs = messageArm(other_role);
  io_->other_joint_states = std::make_unique<transport::Subscriber<m::JointState>>(
      participant, transport::topics::jointStates(other), QosClass::kStream, queue_, [this, theirs](m::JointState&& s) {
        if (s.arm() != theirs || s.position().size() != 6) return;
        control::JointReading r;
        r.stamp_s = seconds(s.stamp());
        r.position = toJoints(s.position());
        std::lock_guard<std::mutex> lock(mutex_);
        other_joints_ = r;
      });
  io_->other_trajectory = std::make_unique<transport::Subscriber<m::JointTrajectory>>(
      participant, transport::topics::jointTrajectory(other), QosClass::kReliable, queue_,
      [this, theirs](m::JointTrajectory&& t) {
        if (t.arm() != theirs) return;
        std::vector<std::pair<double, core::JointVector6>> knots;
        knots.reserve(t.points().size());
        for (const m::JointTrajectoryPoint& p : t.points()) {
          if (p.positions().size() == 6) knots.emplace_back(p.time_from_start(), toJoints(p.positions()));
        }
        std::lock_guard<std::mutex> lock(mutex_);
        // Like the simulator, a new trajectory replaces the one still running.
        other_trajectory_start_s_ = seconds(t.stamp());
        other_trajectory_ = std::move(knots);
      });
  io_->trajectory = std::make_unique<transport::Publisher<m::JointTrajectory>>(
      participant, transport::topics::jointTrajectory(arm), QosClass::kReliable);
  io_->joint_command = std::make_unique<transport::Publisher<m::JointCommand>>(
      participant, transport::topics::jointCommand(arm), QosClass::kReliable);
  io_->gripper_command = std::make_unique<transport::Publisher<m::GripperCommand>>(
      participant, transport::topics::gripperCommand(arm), QosClass::kReliable);
  pump_ = std::thread([this] {
    while (running_.load()) queue_.waitAndDrain(std::chrono::milliseconds(50));
  });
}

SimArmDriver::~SimArmDriver() {
  running_.store(false);
  queue_.close();
  if (pump_.joinable()) pump_.join();
  io_.reset();
}

std::optional<control::JointReading> SimArmDriver::joints() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return joints_;
}

std::shared_ptr<const control::CameraFrame> SimArmDriver::newestFrame() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return frame_;
}

std::optional<control::GripperReading> SimArmDriver::gripper() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return gripper_;
}

std::optional<control::OtherArmReading> SimArmDriver::otherArm() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!other_joints_) return std::nullopt;
  control::OtherArmReading r;
  r.stamp_s = other_joints_->stamp_s;
  r.current = other_joints_->position;
  for (const auto& [t, q] : other_trajectory_) {
    if (other_trajectory_start_s_ + t > clock_s_) r.remaining.push_back(q);
  }
  if (!other_trajectory_.empty()) r.trajectory_start_s = other_trajectory_start_s_;
  return r;
}

double SimArmDriver::now() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return clock_s_;
}

void SimArmDriver::executeTrajectory(const planning::JointTrajectory& trajectory, std::uint64_t command_id) {
  m::JointTrajectory msg;
  msg.stamp(stampOf(now()));
  msg.arm(messageArm(role_));
  msg.command_id(command_id);
  const double duration = trajectory.duration();
  const int steps = std::max(1, static_cast<int>(std::ceil(duration / kKnotStepS)));
  for (int i = 1; i <= steps; ++i) {
    const double t = std::min(duration, i * kKnotStepS);
    const planning::JointTrajectorySample s = trajectory.sample(t);
    m::JointTrajectoryPoint p;
    p.positions(toVector(s.position));
    p.velocities(toVector(i == steps ? core::JointVector6::Zero() : s.velocity));
    p.time_from_start(t);
    msg.points().push_back(std::move(p));
  }
  io_->trajectory->publish(msg);
}

void SimArmDriver::holdPosition(const core::JointVector6& q) {
  m::JointCommand msg;
  msg.stamp(stampOf(now()));
  msg.arm(messageArm(role_));
  msg.mode(m::JOINT_COMMAND_MODE_POSITION);
  msg.values(toVector(q));
  io_->joint_command->publish(msg);
}

void SimArmDriver::setVacuum(bool on) {
  m::GripperCommand msg;
  msg.stamp(stampOf(now()));
  msg.arm(messageArm(role_));
  msg.vacuum_on(on);
  io_->gripper_command->publish(msg);
}

void SimArmDriver::waitFor(double wait_s) {
  const double until = now() + wait_s;
  // A paused simulator stops its clock: return after a wall-clock bound anyway, so the caller's
  // loop gets to check for an abort.
  const auto wall_until = std::chrono::steady_clock::now() + std::chrono::duration<double>(std::max(0.2, 10.0 * wait_s));
  while (now() < until && std::chrono::steady_clock::now() < wall_until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

bool SimArmDriver::waitUntilConnected(std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (joints_ && (clock_seen_ || clock_s_ > 0.0)) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

}  // namespace coharvest::drivers
