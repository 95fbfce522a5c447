// coharvest_sim's streaming mode over real Fast DDS: this program is the peer (what an arm
// process would be). One simulator runs for the whole suite on paper_two_apples.yaml; the
// tests run in order and check, by sim-time stamps, what it publishes and how it takes
// commands. Run inside run_isolated.sh (private network namespace and /dev/shm).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <regex>
#include <set>
#include <thread>

#include "child_process.hpp"
#include "command_runner.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/sim/fault_injection.hpp"
#include "coharvest/transport/message_traits.hpp"
#include "coharvest/transport/participant.hpp"
#include "coharvest/transport/publisher.hpp"
#include "coharvest/transport/topics.hpp"

namespace {

namespace m = coharvest_msgs::msg;
namespace t = coharvest::transport;
using coharvest::transport::testing::ChildProcess;
using ::testing::HasSubstr;
using namespace std::chrono_literals;

const std::string kScene = std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/paper_two_apples.yaml";

std::int64_t nanos(const m::Time& time) { return t::fromMessageTime(time).count(); }
double seconds(const m::Time& time) { return static_cast<double>(nanos(time)) * 1e-9; }

/// Polls `condition` every 10 ms until it holds or `timeout` (wall) passes.
template <class Condition>
bool waitFor(Condition condition, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!condition()) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(10ms);
  }
  return true;
}

/// Keeps every sample of a stream topic, taken on the DDS listener thread (the transport
/// Subscriber keeps only the newest sample of a stream, which would undercount a rate).
template <class Message>
class StreamRecorder : public eprosima::fastdds::dds::DataReaderListener {
 public:
  StreamRecorder(t::Participant& participant, const std::string& topic, t::QosClass qos = t::QosClass::kStream)
      : core_(participant.core()) {
    using Traits = t::MessageTraits<Message>;
    const std::string type_name(Traits::kDdsTypeName);
    core_->registerType(type_name, [&type_name] {
      auto* type = new typename Traits::PubSubType();
      type->setName(type_name.c_str());
      return type;
    });
    reader_ = core_->createReader(topic, type_name, qos, this);
  }
  ~StreamRecorder() override { core_->deleteReader(reader_); }
  StreamRecorder(const StreamRecorder&) = delete;
  StreamRecorder& operator=(const StreamRecorder&) = delete;

  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
    Message sample;
    eprosima::fastdds::dds::SampleInfo info;
    while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) {
        std::lock_guard<std::mutex> lock(mutex_);
        samples_.push_back(sample);
      }
    }
  }

  std::vector<Message> samples() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return samples_;
  }
  std::size_t count() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return samples_.size();
  }
  std::optional<Message> latest() const {
    std::lock_guard<std::mutex> lock(mutex_);
    if (samples_.empty()) return std::nullopt;
    return samples_.back();
  }
  /// Frames are large: keep only what the checks read.
  void keepOnly(std::size_t newest) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (samples_.size() > newest) samples_.erase(samples_.begin(), samples_.end() - static_cast<long>(newest));
  }

 private:
  std::shared_ptr<t::detail::ParticipantCore> core_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  mutable std::mutex mutex_;
  std::vector<Message> samples_;
};

/// A frame without its pixels.
struct FrameInfo {
  std::int64_t stamp_ns = 0;
  std::uint64_t sequence_number = 0;
  std::string camera_name;
  std::string frame_id;
  std::size_t bgr_bytes = 0;
  std::size_t depth_values = 0;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::vector<double> joint_positions;
};

class FrameRecorder : public eprosima::fastdds::dds::DataReaderListener {
 public:
  FrameRecorder(t::Participant& participant, const std::string& topic) : core_(participant.core()) {
    using Traits = t::MessageTraits<m::RgbdFrame>;
    const std::string type_name(Traits::kDdsTypeName);
    core_->registerType(type_name, [&type_name] {
      auto* type = new typename Traits::PubSubType();
      type->setName(type_name.c_str());
      return type;
    });
    reader_ = core_->createReader(topic, type_name, t::QosClass::kStream, this);
  }
  ~FrameRecorder() override { core_->deleteReader(reader_); }
  FrameRecorder(const FrameRecorder&) = delete;
  FrameRecorder& operator=(const FrameRecorder&) = delete;

  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
    m::RgbdFrame frame;
    eprosima::fastdds::dds::SampleInfo info;
    while (reader->take_next_sample(&frame, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      FrameInfo f{nanos(frame.stamp()), frame.sequence_number(), frame.camera_name(), frame.frame_id(),
                  frame.bgr8().size(), frame.depth_mm().size(), frame.width(), frame.height(), frame.joint_positions()};
      std::lock_guard<std::mutex> lock(mutex_);
      frames_.push_back(std::move(f));
    }
  }
  std::vector<FrameInfo> frames() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return frames_;
  }

 private:
  std::shared_ptr<t::detail::ParticipantCore> core_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  mutable std::mutex mutex_;
  std::vector<FrameInfo> frames_;
};

m::JointCommand positionCommand(const std::vector<double>& values) {
  m::JointCommand command;
  command.arm(m::ARM_ROLE_GRASP);
  command.mode(m::JOINT_COMMAND_MODE_POSITION);
  command.values(values);
  return command;
}

double maxAbsDiff(const std::vector<double>& a, const std::vector<double>& b) {
  double d = 0.0;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

class SimStream : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim_ = std::make_unique<ChildProcess>(std::vector<std::string>{
        COHARVEST_SIM_BINARY, "--scene", kScene, "--rtf", "1", "--camera-hz", "5", "--domain", "0"});
    // Startup builds the world (ODE, reachability) and the participant: generous on a loaded machine.
    ASSERT_TRUE(sim_->waitForLine("coharvest_sim: streaming", 60s)) << "the simulator did not start";
    t::ParticipantOptions options;
    options.domain_id = 0;
    options.name = "sim_stream_test";
    participant_ = std::make_unique<t::Participant>(options);
    grasp_states_ = std::make_unique<StreamRecorder<m::JointState>>(*participant_, t::topics::jointStates(t::Arm::kGrasp));
    search_states_ =
        std::make_unique<StreamRecorder<m::JointState>>(*participant_, t::topics::jointStates(t::Arm::kSearch));
    truth_ = std::make_unique<StreamRecorder<m::SimGroundTruth>>(*participant_, t::topics::simGroundTruth());
    clock_ = std::make_unique<StreamRecorder<m::SimClock>>(*participant_, t::topics::simClock());
    gripper_ = std::make_unique<StreamRecorder<m::GripperState>>(*participant_, t::topics::gripperState(t::Arm::kGrasp));
    heartbeats_ = std::make_unique<StreamRecorder<m::Heartbeat>>(*participant_, t::topics::heartbeat("sim"),
                                                                 t::QosClass::kHeartbeat);
    frames_ = std::make_unique<FrameRecorder>(*participant_, t::topics::cameraRgbd(t::Arm::kGrasp));
    command_ = std::make_unique<t::Publisher<m::JointCommand>>(*participant_, t::topics::jointCommand(t::Arm::kGrasp),
                                                              t::QosClass::kReliable);
    ASSERT_TRUE(command_->waitForSubscribers(1, 30s)) << "the simulator's joint_command reader never matched";
    ASSERT_TRUE(waitFor([] { return grasp_states_->count() > 10; }, 30s)) << "no joint_states arrived";
    ready_ = true;
  }
  // A fatal failure here skips the test body: no test runs against a simulator that did not start.
  void SetUp() override { ASSERT_TRUE(ready_) << "the suite's simulator or peer did not come up"; }
  static void TearDownTestSuite() {
    frames_.reset();
    heartbeats_.reset();
    grasp_states_.reset();
    search_states_.reset();
    truth_.reset();
    clock_.reset();
    gripper_.reset();
    command_.reset();
    participant_.reset();
    sim_.reset();
  }

  /// The newest grasp joint position, or empty.
  static std::vector<double> graspPosition() {
    const auto latest = grasp_states_->latest();
    return latest ? latest->position() : std::vector<double>{};
  }
  static double graspTime() {
    const auto latest = grasp_states_->latest();
    return latest ? seconds(latest->stamp()) : 0.0;
  }

  static inline bool ready_ = false;
  static std::unique_ptr<ChildProcess> sim_;
  static std::unique_ptr<t::Participant> participant_;
  static std::unique_ptr<StreamRecorder<m::JointState>> grasp_states_;
  static std::unique_ptr<StreamRecorder<m::JointState>> search_states_;
  static std::unique_ptr<StreamRecorder<m::SimGroundTruth>> truth_;
  static std::unique_ptr<StreamRecorder<m::SimClock>> clock_;
  static std::unique_ptr<StreamRecorder<m::GripperState>> gripper_;
  static std::unique_ptr<StreamRecorder<m::Heartbeat>> heartbeats_;
  static std::unique_ptr<FrameRecorder> frames_;
  static std::unique_ptr<t::Publisher<m::JointCommand>> command_;
};

std::unique_ptr<ChildProcess> SimStream::sim_;
std::unique_ptr<t::Participant> SimStream::participant_;
std::unique_ptr<StreamRecorder<m::JointState>> SimStream::grasp_states_;
std::unique_ptr<StreamRecorder<m::JointState>> SimStream::search_states_;
std::unique_ptr<StreamRecorder<m::SimGroundTruth>> SimStream::truth_;
std::unique_ptr<StreamRecorder<m::SimClock>> SimStream::clock_;
std::unique_ptr<StreamRecorder<m::GripperState>> SimStream::gripper_;
std::unique_ptr<StreamRecorder<m::Heartbeat>> SimStream::heartbeats_;
std::unique_ptr<FrameRecorder> SimStream::frames_;
std::unique_ptr<t::Publisher<m::JointCommand>> SimStream::command_;

// (a)
TEST_F(SimStream, JointStatesComeAtAtLeast100HzOfSimTime) {
  const double start = graspTime();
  ASSERT_TRUE(waitFor([start] { return graspTime() >= start + 1.5; }, 60s)) << "sim time does not advance";
  std::map<std::int64_t, int> stamps;
  for (const m::JointState& s : grasp_states_->samples()) {
    const double ts = seconds(s.stamp());
    if (ts > start && ts <= start + 1.0) stamps[nanos(s.stamp())] += 1;
    EXPECT_EQ(s.arm(), m::ARM_ROLE_GRASP);
    EXPECT_EQ(s.position().size(), 6U);
  }
  // 125 Hz published; best effort may lose a few, never enough to fall below 100.
  EXPECT_GE(stamps.size(), 100U);
  EXPECT_LE(stamps.size(), 126U);
  EXPECT_GE(search_states_->count(), 100U);  // the other arm streams too
  EXPECT_GT(gripper_->count(), 10U);
  ASSERT_TRUE(clock_->latest().has_value());
  EXPECT_FALSE(clock_->latest()->paused());
  const std::vector<m::Heartbeat> beats = heartbeats_->samples();
  ASSERT_GE(beats.size(), 2U) << "no heartbeats on rt/sim/heartbeat";
  EXPECT_EQ(beats.back().process_name(), "coharvest_sim");
  EXPECT_EQ(beats.back().pid(), static_cast<std::uint32_t>(sim_->pid()));
  EXPECT_GT(beats.back().sequence_number(), beats.front().sequence_number());
}

// (d)
TEST_F(SimStream, GroundTruthListsTheScenesApples) {
  ASSERT_TRUE(waitFor([] { return truth_->count() > 0; }, 30s));
  const m::SimGroundTruth truth = *truth_->latest();
  ASSERT_EQ(truth.apples().size(), 2U);
  // apples A and B of paper_two_apples.yaml, ids from 1
  const std::array<std::array<double, 4>, 2> expected{{{-0.22, -0.15, 1.40, 0.080}, {-0.18, 0.25, 1.55, 0.078}}};
  for (std::size_t i = 0; i < 2; ++i) {
    const m::GroundTruthApple& a = truth.apples()[i];
    EXPECT_EQ(a.id(), i + 1);
    // Hanging on its stem: within a few mm of where the scene put it.
    EXPECT_NEAR(a.position().x(), expected[i][0], 0.01);
    EXPECT_NEAR(a.position().y(), expected[i][1], 0.01);
    EXPECT_NEAR(a.position().z(), expected[i][2], 0.01);
    EXPECT_NEAR(a.diameter(), expected[i][3], 1e-9);
    EXPECT_EQ(a.state(), m::APPLE_TRUTH_STATE_HANGING);
    EXPECT_FALSE(a.picked());
    EXPECT_FALSE(a.in_bin());
  }
  EXPECT_EQ(truth.grasp_joint_positions().size(), 6U);
  EXPECT_EQ(truth.search_joint_positions().size(), 6U);
  EXPECT_NEAR(truth.grasp_base_pose().position().x(), -0.60, 1e-9);
  EXPECT_NEAR(truth.search_base_pose().position().y(), 0.36, 1e-9);
}

// (e)
TEST_F(SimStream, MalformedAndOutOfLimitCommandsAreRefusedAndTheArmHolds) {
  const std::vector<double> before = graspPosition();
  ASSERT_EQ(before.size(), 6U);
  std::vector<double> five(before.begin(), before.begin() + 5);
  five[2] += 0.5;
  ASSERT_TRUE(command_->publish(positionCommand(five)));
  std::vector<double> beyond = before;
  beyond[2] = 4.0;  // the elbow turns +-pi
  ASSERT_TRUE(command_->publish(positionCommand(beyond)));
  bool refusal_logged = false;
  for (int i = 0; i < 200 && !refusal_logged; ++i) {
    const auto line = sim_->readLine(30s);
    if (!line) break;
    refusal_logged = line->find("refused a JointCommand") != std::string::npos &&
                     line->find("is 4 rad; its limits are") != std::string::npos;
  }
  EXPECT_TRUE(refusal_logged) << "no log line names the joint and its limits";
  const double sent_at = graspTime();
  ASSERT_TRUE(waitFor([sent_at] { return graspTime() >= sent_at + 1.0; }, 60s));
  EXPECT_LT(maxAbsDiff(graspPosition(), before), 2e-3) << "the arm moved on a refused command";
}

// (b), then (c) on the frames taken while it moved.
TEST_F(SimStream, APositionCommandIsReachedWithinTheVelocityLimits) {
  const coharvest::core::RobotModel model =
      coharvest::core::RobotModel::fromUrdfFile(coharvest::core::findDataFile("models/ur5/ur5.urdf"));
  const std::vector<double> start = graspPosition();
  ASSERT_EQ(start.size(), 6U);
  std::vector<double> target = start;
  target[2] += 0.4;  // elbow: draws the wrist back from the tree
  target[5] += 0.8;  // wrist 3: spins the camera
  const double sent_at = graspTime();
  ASSERT_TRUE(command_->publish(positionCommand(target)));
  ASSERT_TRUE(waitFor([&target] { return maxAbsDiff(graspPosition(), target) < 0.01; }, 60s))
      << "joints did not reach the target within 0.01 rad";
  const double reached_at = graspTime();
  // No faster than the limits allow: the time taken, and the measured velocities.
  double min_time = 0.0;
  for (int j = 0; j < 6; ++j) {
    min_time = std::max(min_time, std::abs(target[static_cast<std::size_t>(j)] - start[static_cast<std::size_t>(j)]) /
                                      model.joints()[static_cast<std::size_t>(j)].limits.velocity);
  }
  EXPECT_GE(reached_at - sent_at, min_time - 0.01);
  std::optional<m::JointState> previous;
  for (const m::JointState& s : grasp_states_->samples()) {
    if (seconds(s.stamp()) < sent_at) continue;
    for (int j = 0; j < 6; ++j) {
      const double limit = model.joints()[static_cast<std::size_t>(j)].limits.velocity;
      EXPECT_LE(std::abs(s.velocity()[static_cast<std::size_t>(j)]), limit * 1.05) << "joint " << j;
      if (previous) {
        const double dt = seconds(s.stamp()) - seconds(previous->stamp());
        if (dt > 0.0) {
          const double v = std::abs(s.position()[static_cast<std::size_t>(j)] - previous->position()[static_cast<std::size_t>(j)]) / dt;
          EXPECT_LE(v, limit * 1.05) << "joint " << j << " between stamps";
        }
      }
    }
    previous = s;
  }
}

TEST_F(SimStream, ATrajectoryIsFollowedByItsTimesFromStart) {
  t::Publisher<m::JointTrajectory> trajectories(*participant_, t::topics::jointTrajectory(t::Arm::kGrasp),
                                                t::QosClass::kReliable);
  ASSERT_TRUE(trajectories.waitForSubscribers(1, 30s));
  const std::vector<double> start = graspPosition();
  std::vector<double> middle = start;
  std::vector<double> end = start;
  middle[5] -= 0.3;
  end[5] -= 0.6;  // 0.6 rad in 1.5 s: well under wrist 3's velocity limit
  m::JointTrajectory trajectory;
  trajectory.arm(m::ARM_ROLE_GRASP);
  trajectory.command_id(7);
  m::JointTrajectoryPoint p1;
  p1.positions(middle);
  p1.time_from_start(0.75);
  m::JointTrajectoryPoint p2;
  p2.positions(end);
  p2.time_from_start(1.5);
  trajectory.points({p1, p2});
  const double sent_at = graspTime();
  ASSERT_TRUE(trajectories.publish(trajectory));
  ASSERT_TRUE(waitFor([&end] { return maxAbsDiff(graspPosition(), end) < 0.01; }, 60s));
  // Paced by the trajectory (1.5 s), not by the motors (0.6 rad at 3.14 rad/s: 0.2 s).
  EXPECT_GE(graspTime() - sent_at, 1.4);
  // Half way through the trajectory wrist 3 was near the middle point (the motors lag a little).
  double nearest_gap = 1.0;
  for (const m::JointState& s : grasp_states_->samples()) {
    if (std::abs(seconds(s.stamp()) - (sent_at + 0.75)) < 0.05) {
      nearest_gap = std::min(nearest_gap, std::abs(s.position()[5] - middle[5]));
    }
  }
  EXPECT_LT(nearest_gap, 0.1);
}

TEST_F(SimStream, VacuumOnWithNoAppleAtTheCupHoldsNothing) {
  t::Publisher<m::GripperCommand> gripper(*participant_, t::topics::gripperCommand(t::Arm::kGrasp),
                                          t::QosClass::kReliable);
  ASSERT_TRUE(gripper.waitForSubscribers(1, 30s));
  m::GripperCommand command;
  command.arm(m::ARM_ROLE_GRASP);
  command.vacuum_on(true);
  ASSERT_TRUE(gripper.publish(command));
  ASSERT_TRUE(waitFor([] { return gripper_->latest() && gripper_->latest()->vacuum_on(); }, 30s));
  EXPECT_FALSE(gripper_->latest()->holding());
  command.vacuum_on(false);
  ASSERT_TRUE(gripper.publish(command));
  ASSERT_TRUE(waitFor([] { return gripper_->latest() && !gripper_->latest()->vacuum_on(); }, 30s));
}

// (c)
TEST_F(SimStream, FramesCarryTheJointStateAtTheirStamp) {
  ASSERT_TRUE(waitFor([] { return frames_->frames().size() >= 5; }, 60s)) << "fewer than 5 frames arrived";
  std::map<std::int64_t, std::vector<double>> states;
  for (const m::JointState& s : grasp_states_->samples()) states[nanos(s.stamp())] = s.position();
  const std::vector<FrameInfo> frames = frames_->frames();
  int matched = 0;
  int matched_moving = 0;
  std::uint64_t previous_sequence = 0;
  for (const FrameInfo& f : frames) {
    EXPECT_EQ(f.camera_name, "grasp_wrist");
    EXPECT_EQ(f.frame_id, "camera_color_optical_frame");
    EXPECT_EQ(f.width, 640U);
    EXPECT_EQ(f.height, 480U);
    EXPECT_EQ(f.bgr_bytes, static_cast<std::size_t>(f.width) * f.height * 3);
    EXPECT_EQ(f.depth_values, static_cast<std::size_t>(f.width) * f.height);
    EXPECT_GT(f.sequence_number, previous_sequence);
    previous_sequence = f.sequence_number;
    const auto it = states.find(f.stamp_ns);
    if (it == states.end()) continue;  // that joint state sample was lost (best effort)
    ++matched;
    EXPECT_LT(maxAbsDiff(f.joint_positions, it->second), 1e-9) << "frame " << f.sequence_number;
    const auto before = states.find(f.stamp_ns - 8000000);  // the joint state 8 ms earlier
    if (before != states.end() && maxAbsDiff(before->second, it->second) > 1e-4) ++matched_moving;
  }
  EXPECT_GE(frames.front().sequence_number, 1U);
  EXPECT_GE(matched, 3) << "frames at 5 Hz share every stamp with the 125 Hz joint states";
  EXPECT_GE(matched_moving, 1) << "no frame was checked while the arm moved";
}

TEST_F(SimStream, StopsCleanlyOnSigterm) {
  ::kill(sim_->pid(), SIGTERM);
  bool stopped = false;
  for (int i = 0; i < 500 && !stopped; ++i) {
    const auto line = sim_->readLine(30s);
    if (!line) break;
    stopped = line->find("coharvest_sim: stopped at sim t=") != std::string::npos;
  }
  EXPECT_TRUE(stopped);
}

TEST(SimStreamDuration, StopsAfterTheSimTimeGivenWithExitCodeZero) {
  const auto r = coharvest::test_support::runCommand(std::string(COHARVEST_SIM_BINARY) + " --scene " + kScene +
                                                     " --rtf 0 --camera-hz 0 --duration-s 0.5 --domain 7 2>&1");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("coharvest_sim: stopped at sim t=0.5"));
  EXPECT_THAT(r.output, HasSubstr("2 apples"));
}

// --drop-frames: a dropped frame keeps its sequence_number, so a receiver sees the gap, and
// exactly the frames the seeded decision names are the ones missing. Own simulator, own domain.
TEST(SimStreamFaults, DroppedFramesLeaveTheSequenceGapsTheSeedPredicts) {
  constexpr std::uint64_t kSeed = 3;
  constexpr double kDrop = 0.3;
  ChildProcess sim(std::vector<std::string>{COHARVEST_SIM_BINARY, "--scene", kScene, "--seed", std::to_string(kSeed),
                                            "--rtf", "0", "--camera-hz", "15", "--duration-s", "3", "--paused",
                                            "--drop-frames", "0.3", "--domain", "8"});
  ASSERT_TRUE(sim.waitForLine("coharvest_sim: streaming (paused; SIGUSR1 resumes)", 60s))
      << "the simulator did not start";
  t::ParticipantOptions options;
  options.domain_id = 8;
  options.name = "sim_stream_faults_test";
  t::Participant participant(options);
  FrameRecorder frames(participant, t::topics::cameraRgbd(t::Arm::kGrasp));
  StreamRecorder<m::JointState> states(participant, t::topics::jointStates(t::Arm::kGrasp));
  // Paused, the simulator still sends joint states: once they arrive the peers have met.
  ASSERT_TRUE(waitFor([&states] { return states.count() > 0; }, 30s)) << "no joint_states while paused";
  ::kill(sim.pid(), SIGUSR1);

  std::optional<std::string> summary;
  bool stopped = false;
  for (int i = 0; i < 1000 && !stopped; ++i) {
    const auto line = sim.readLine(120s);
    if (!line) break;
    if (line->find(" s wall, rtf ") != std::string::npos) summary = *line;
    stopped = line->find("coharvest_sim: stopped at sim t=") != std::string::npos;
  }
  ASSERT_TRUE(stopped) << "the simulator did not finish its 3 s";
  ASSERT_TRUE(summary.has_value());
  std::smatch match;
  ASSERT_TRUE(std::regex_search(*summary, match, std::regex(R"(frames (\d+)/(\d+), (\d+) dropped)"))) << *summary;
  const std::uint64_t published = std::stoull(match[1]);
  const std::uint64_t scheduled = std::stoull(match[2]);
  const std::uint64_t dropped = std::stoull(match[3]);
  ASSERT_EQ(scheduled % 2, 0U) << "both cameras tick together";
  const std::uint64_t per_camera = scheduled / 2;
  EXPECT_GE(per_camera, 45U) << "3 s at 15 Hz";

  coharvest::sim::CameraFaults faults;
  faults.drop_frame_probability = kDrop;
  faults.seed = kSeed;
  std::set<std::uint64_t> grasp_drops;
  std::uint64_t expected_drops = 0;
  for (std::uint64_t sequence = 1; sequence <= per_camera; ++sequence) {
    if (coharvest::sim::dropsFrame(faults, 0, sequence)) grasp_drops.insert(sequence);
    expected_drops += coharvest::sim::dropsFrame(faults, 1, sequence) ? 1U : 0U;
  }
  expected_drops += grasp_drops.size();
  EXPECT_EQ(dropped, expected_drops) << *summary;
  EXPECT_EQ(published + dropped, scheduled) << *summary;
  ASSERT_FALSE(grasp_drops.empty()) << "seed " << kSeed << " drops nothing in " << per_camera << " frames";

  const std::vector<FrameInfo> received = frames.frames();
  ASSERT_FALSE(received.empty());
  std::uint64_t previous = 0;
  std::uint64_t gaps_over_drops = 0;
  for (const FrameInfo& f : received) {
    EXPECT_GT(f.sequence_number, previous);
    EXPECT_LE(f.sequence_number, per_camera);
    EXPECT_EQ(grasp_drops.count(f.sequence_number), 0U) << "frame " << f.sequence_number << " was to be dropped";
    for (std::uint64_t missing = previous + 1; missing < f.sequence_number; ++missing) {
      gaps_over_drops += grasp_drops.count(missing);
    }
    previous = f.sequence_number;
  }
  EXPECT_GE(gaps_over_drops, 1U) << "no gap in the received sequence numbers";
  // Best effort over shared memory loses few; half the kept frames is a floor a loaded machine meets.
  EXPECT_GE(received.size() * 2, per_camera - grasp_drops.size());
}

TEST(SimStreamDuration, BadOptionsExitWithCode2) {
  const auto r = coharvest::test_support::runCommand(std::string(COHARVEST_SIM_BINARY) + " --scene " + kScene +
                                                     " --rtf -1 --domain 7 2>&1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("--rtf"));
}

}  // namespace
