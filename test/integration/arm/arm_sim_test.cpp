// coharvest_sim + coharvest_arm --role grasp as separate processes over real Fast DDS; this
// program plays the coordinator: it sends ArmCommands and checks what the arm reports. The
// tests run in order on one simulator and one arm process. Run inside run_isolated.sh.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "coharvest/transport/message_queue.hpp"
#include "coharvest/transport/message_traits.hpp"
#include "coharvest/transport/participant.hpp"
#include "coharvest/transport/publisher.hpp"
#include "coharvest/transport/subscriber.hpp"
#include "coharvest/transport/topics.hpp"

namespace {

namespace m = coharvest_msgs::msg;
namespace t = coharvest::transport;
using coharvest::transport::testing::ChildProcess;
using namespace std::chrono_literals;

const std::string kScene = std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/paper_two_apples.yaml";
const std::string kConfig = std::string(COHARVEST_SOURCE_DIR) + "/deploy/config/grasp_arm.yaml";
const std::string kSearchConfig = std::string(COHARVEST_SOURCE_DIR) + "/deploy/config/search_arm.yaml";
// Apple B: hidden from the Grasp arm by leaves, seen by the Search arm.
constexpr double kAppleB[3] = {-0.18, 0.25, 1.55};
// Apple A of paper_two_apples.yaml: open in front of the Grasp arm.
constexpr double kAppleA[3] = {-0.22, -0.15, 1.40};

double distanceTo(const m::Point& p, const double (&q)[3]) {
  return std::sqrt(std::pow(p.x() - q[0], 2) + std::pow(p.y() - q[1], 2) + std::pow(p.z() - q[2], 2));
}
double distanceToA(const m::Point& p) { return distanceTo(p, kAppleA); }

m::Point pointOf(double x, double y, double z) {
  m::Point p;
  p.x(x);
  p.y(y);
  p.z(z);
  return p;
}

class ArmSim : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim_ = std::make_unique<ChildProcess>(std::vector<std::string>{
        COHARVEST_SIM_BINARY, "--scene", kScene, "--rtf", "1", "--camera-hz", "10", "--domain", "0"});
    // Startup builds the ODE world and the renderer: generous on a loaded 2-core machine.
    ASSERT_TRUE(sim_->waitForLine("coharvest_sim: streaming", 120s)) << "the simulator did not start";
    arm_ = std::make_unique<ChildProcess>(std::vector<std::string>{
        COHARVEST_ARM_BINARY, "--role", "grasp", "--config", kConfig, "--scene", kScene, "--domain", "0"});
    search_arm_ = std::make_unique<ChildProcess>(std::vector<std::string>{
        COHARVEST_ARM_BINARY, "--role", "search", "--config", kSearchConfig, "--scene", kScene, "--domain", "0"});
    t::ParticipantOptions options;
    options.name = "arm_sim_test";
    participant_ = std::make_unique<t::Participant>(options);
    queue_ = std::make_unique<t::MessageQueue>();
    command_ = std::make_unique<t::Publisher<m::ArmCommand>>(*participant_, t::topics::armCommand(t::Arm::kGrasp),
                                                             t::QosClass::kReliable);
    state_ = std::make_unique<t::Subscriber<m::ArmStatus>>(
        *participant_, t::topics::armState(t::Arm::kGrasp), t::QosClass::kReliable, *queue_,
        [](m::ArmStatus&& s) { statuses_.push_back(std::move(s)); });
    truth_ = std::make_unique<t::Subscriber<m::SimGroundTruth>>(
        *participant_, t::topics::simGroundTruth(), t::QosClass::kStream, *queue_,
        [](m::SimGroundTruth&& g) { latest_truth_ = std::move(g); });
    observations_ = std::make_unique<t::Subscriber<m::AppleObservations>>(
        *participant_, t::topics::observations(t::Arm::kGrasp), t::QosClass::kReliable, *queue_,
        [](m::AppleObservations&& o) { observed_.push_back(std::move(o)); });
    search_command_ = std::make_unique<t::Publisher<m::ArmCommand>>(
        *participant_, t::topics::armCommand(t::Arm::kSearch), t::QosClass::kReliable);
    estop_ = std::make_unique<t::Publisher<m::EmergencyStop>>(*participant_, t::topics::emergencyStop(),
                                                             t::QosClass::kReliable);
    path_request_ = std::make_unique<t::Publisher<m::PathRequest>>(*participant_, t::topics::pathRequest(),
                                                                   t::QosClass::kReliable);
    search_state_ = std::make_unique<t::Subscriber<m::ArmStatus>>(
        *participant_, t::topics::armState(t::Arm::kSearch), t::QosClass::kReliable, *queue_,
        [](m::ArmStatus&& s) { search_statuses_.push_back(std::move(s)); });
    search_observations_ = std::make_unique<t::Subscriber<m::AppleObservations>>(
        *participant_, t::topics::observations(t::Arm::kSearch), t::QosClass::kReliable, *queue_,
        [](m::AppleObservations&& o) { search_observed_.push_back(std::move(o)); });
    proposals_ = std::make_unique<t::Subscriber<m::PathProposal>>(
        *participant_, t::topics::pathProposal(), t::QosClass::kReliable, *queue_,
        [](m::PathProposal&& p) { proposals_seen_.push_back(std::move(p)); });
    // The arm reports its state at >= 2 Hz once it runs: the first report means it is up.
    ASSERT_TRUE(drainUntil([] { return !statuses_.empty(); }, 180s)) << "coharvest_arm never reported its state";
    ASSERT_TRUE(command_->waitForSubscribers(1, 60s));
    ASSERT_TRUE(drainUntil([] { return !search_statuses_.empty(); }, 180s)) << "the Search arm never reported";
    ASSERT_TRUE(search_command_->waitForSubscribers(1, 60s));
    ASSERT_TRUE(path_request_->waitForSubscribers(1, 60s));
  }
  static void TearDownTestSuite() {
    proposals_.reset();
    search_observations_.reset();
    search_state_.reset();
    path_request_.reset();
    estop_.reset();
    search_command_.reset();
    observations_.reset();
    truth_.reset();
    state_.reset();
    command_.reset();
    participant_.reset();
    if (search_arm_) search_arm_->kill(SIGTERM);
    if (arm_) arm_->kill(SIGTERM);
    if (sim_) sim_->kill(SIGTERM);
    search_arm_.reset();
    arm_.reset();
    sim_.reset();
  }

  template <class Condition>
  static bool drainUntil(Condition condition, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!condition()) {
      if (std::chrono::steady_clock::now() >= deadline) return false;
      queue_->waitAndDrain(50ms);
    }
    return true;
  }

  /// The final status (not RUNNING) of command `id`, waiting at most `timeout`.
  static std::optional<m::ArmStatus> finalStatus(std::uint64_t id, std::chrono::milliseconds timeout,
                                                 const std::vector<m::ArmStatus>* of = nullptr) {
    if (of == nullptr) of = &statuses_;
    std::optional<m::ArmStatus> found;
    drainUntil(
        [&] {
          for (const m::ArmStatus& s : *of) {
            if (s.active_command_id() == id && s.result() != m::COMMAND_RESULT_RUNNING &&
                s.result() != m::COMMAND_RESULT_NONE) {
              found = s;
              return true;
            }
          }
          return false;
        },
        timeout);
    return found;
  }

  static void send(std::uint64_t id, m::ArmCommandType type, std::vector<m::Point> waypoints = {}) {
    m::ArmCommand c;
    c.command_id(id);
    c.arm(m::ARM_ROLE_GRASP);
    c.type(type);
    c.waypoints(std::move(waypoints));
    m::Point target;
    target.x(kAppleA[0]);
    target.y(kAppleA[1]);
    target.z(kAppleA[2]);
    c.target(target);
    c.target_diameter(0.08);
    ASSERT_TRUE(command_->publish(c));
  }

  static std::unique_ptr<ChildProcess> sim_;
  static std::unique_ptr<ChildProcess> arm_;
  static std::unique_ptr<ChildProcess> search_arm_;
  static std::unique_ptr<t::Publisher<m::ArmCommand>> search_command_;
  static std::unique_ptr<t::Publisher<m::PathRequest>> path_request_;
  static std::unique_ptr<t::Publisher<m::EmergencyStop>> estop_;
  static std::unique_ptr<t::Subscriber<m::ArmStatus>> search_state_;
  static std::unique_ptr<t::Subscriber<m::AppleObservations>> search_observations_;
  static std::unique_ptr<t::Subscriber<m::PathProposal>> proposals_;
  static std::vector<m::ArmStatus> search_statuses_;
  static std::vector<m::AppleObservations> search_observed_;
  static std::vector<m::PathProposal> proposals_seen_;
  static std::unique_ptr<t::Participant> participant_;
  static std::unique_ptr<t::MessageQueue> queue_;
  static std::unique_ptr<t::Publisher<m::ArmCommand>> command_;
  static std::unique_ptr<t::Subscriber<m::ArmStatus>> state_;
  static std::unique_ptr<t::Subscriber<m::AppleObservations>> observations_;
  static std::unique_ptr<t::Subscriber<m::SimGroundTruth>> truth_;
  static std::optional<m::SimGroundTruth> latest_truth_;
  static std::vector<m::ArmStatus> statuses_;
  static std::vector<m::AppleObservations> observed_;
};

std::unique_ptr<ChildProcess> ArmSim::sim_;
std::unique_ptr<ChildProcess> ArmSim::arm_;
std::unique_ptr<ChildProcess> ArmSim::search_arm_;
std::unique_ptr<t::Publisher<m::ArmCommand>> ArmSim::search_command_;
std::unique_ptr<t::Publisher<m::PathRequest>> ArmSim::path_request_;
std::unique_ptr<t::Publisher<m::EmergencyStop>> ArmSim::estop_;
std::unique_ptr<t::Subscriber<m::ArmStatus>> ArmSim::search_state_;
std::unique_ptr<t::Subscriber<m::AppleObservations>> ArmSim::search_observations_;
std::unique_ptr<t::Subscriber<m::PathProposal>> ArmSim::proposals_;
std::vector<m::ArmStatus> ArmSim::search_statuses_;
std::vector<m::AppleObservations> ArmSim::search_observed_;
std::vector<m::PathProposal> ArmSim::proposals_seen_;
std::unique_ptr<t::Participant> ArmSim::participant_;
std::unique_ptr<t::MessageQueue> ArmSim::queue_;
std::unique_ptr<t::Publisher<m::ArmCommand>> ArmSim::command_;
std::unique_ptr<t::Subscriber<m::ArmStatus>> ArmSim::state_;
std::unique_ptr<t::Subscriber<m::AppleObservations>> ArmSim::observations_;
std::unique_ptr<t::Subscriber<m::SimGroundTruth>> ArmSim::truth_;
std::optional<m::SimGroundTruth> ArmSim::latest_truth_;
std::vector<m::ArmStatus> ArmSim::statuses_;
std::vector<m::AppleObservations> ArmSim::observed_;

TEST_F(ArmSim, SearchArmScanSeesAppleBAndConnectsItToAGreenNode) {
  m::ArmCommand scan;
  scan.command_id(100);
  scan.arm(m::ARM_ROLE_SEARCH);
  scan.type(m::ARM_COMMAND_TYPE_SCAN);
  ASSERT_TRUE(search_command_->publish(scan));
  const std::optional<m::ArmStatus> scanned = finalStatus(100, 300s, &search_statuses_);
  ASSERT_TRUE(scanned.has_value()) << "no final status for the Search arm's SCAN";
  EXPECT_EQ(scanned->result(), m::COMMAND_RESULT_SUCCEEDED) << scanned->error_text();
  double nearest = 1e9;
  for (const m::AppleObservations& o : search_observed_) {
    EXPECT_EQ(o.observing_arm(), m::ARM_ROLE_SEARCH);
    for (const m::AppleObservation& a : o.apples()) nearest = std::min(nearest, distanceTo(a.position(), kAppleB));
  }
  EXPECT_LT(nearest, 0.05) << "the Search arm saw nothing within 5 cm of apple B";

  // Green node 1: a point in front of the Grasp arm's start, 0.1 m towards B (free space).
  m::PathRequest request;
  request.request_id(101);
  request.apple_node_id(7);
  request.apple_position(pointOf(kAppleB[0], kAppleB[1], kAppleB[2]));
  request.subgraph_node_ids({1});
  request.subgraph_positions({pointOf(-0.40, -0.05, 1.45)});
  ASSERT_TRUE(path_request_->publish(request));
  const std::optional<m::ArmStatus> connected = finalStatus(101, 300s, &search_statuses_);
  ASSERT_TRUE(connected.has_value()) << "no final status for the path request";
  ASSERT_TRUE(drainUntil([] { return !proposals_seen_.empty(); }, 30s)) << "no PathProposal";
  const m::PathProposal& proposal = proposals_seen_.back();
  EXPECT_EQ(proposal.request_id(), 101U);
  EXPECT_EQ(proposal.apple_node_id(), 7U);
  EXPECT_EQ(connected->result(), m::COMMAND_RESULT_SUCCEEDED) << connected->error_text();
  ASSERT_TRUE(proposal.found()) << connected->error_text();
  EXPECT_EQ(proposal.start_node_id(), 1U);
  ASSERT_FALSE(proposal.waypoints().empty());
  // From the green node towards the apple: it ends nearer B than it starts.
  EXPECT_LT(distanceTo(proposal.waypoints().back(), kAppleB), distanceTo(proposal.waypoints().front(), kAppleB));
}

TEST_F(ArmSim, ScanRegistersAppleANearItsTruePosition) {
  observed_.clear();
  send(1, m::ARM_COMMAND_TYPE_SCAN);
  // Four viewpoints at half speed take ~20 s of sim time; the sim may run slower than real time.
  const std::optional<m::ArmStatus> status = finalStatus(1, 300s);
  ASSERT_TRUE(status.has_value()) << "no final status for the SCAN";
  EXPECT_EQ(status->result(), m::COMMAND_RESULT_SUCCEEDED) << status->error_text();
  EXPECT_TRUE(status->has_reached_location());
  ASSERT_FALSE(observed_.empty());
  double nearest = 1e9;
  for (const m::AppleObservations& o : observed_) {
    EXPECT_TRUE(o.at_viewpoint());
    EXPECT_EQ(o.observing_arm(), m::ARM_ROLE_GRASP);
    for (const m::AppleObservation& a : o.apples()) nearest = std::min(nearest, distanceToA(a.position()));
  }
  EXPECT_LT(nearest, 0.05) << "no observation within 5 cm of apple A";
}

TEST_F(ArmSim, ApproachGraspsAppleAAndPlaceReleasesItOverTheBin) {
  send(10, m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP);
  const std::optional<m::ArmStatus> grasped = finalStatus(10, 600s);
  ASSERT_TRUE(grasped.has_value()) << "no final status for APPROACH_AND_GRASP";
  ASSERT_EQ(grasped->result(), m::COMMAND_RESULT_SUCCEEDED) << grasped->error_text();
  EXPECT_TRUE(grasped->holding_apple());
  send(11, m::ARM_COMMAND_TYPE_PLACE);
  // PLACE turns the arm ~90 deg to the bin drop point and back: ~10 s wall when the machine is quiet.
  const std::optional<m::ArmStatus> placed = finalStatus(11, 600s);
  ASSERT_TRUE(placed.has_value()) << "no final status for PLACE";
  EXPECT_EQ(placed->result(), m::COMMAND_RESULT_SUCCEEDED) << placed->error_text();
  EXPECT_FALSE(placed->holding_apple());
  // The simulator's ground truth: apple A landed in the bin.
  const bool in_bin = drainUntil(
      [] {
        if (!latest_truth_) return false;
        for (const m::GroundTruthApple& a : latest_truth_->apples()) {
          if (a.in_bin()) return true;
        }
        return false;
      },
      60s);
  EXPECT_TRUE(in_bin) << "no apple in the bin according to rt/sim/ground_truth";
  if (latest_truth_) std::cout << "grasp arm collisions so far: " << latest_truth_->grasp_collisions() << std::endl;
  // Apple A is gone from its place: VERIFY_EMPTY from the node the arm returned to.
  send(12, m::ARM_COMMAND_TYPE_VERIFY_EMPTY);
  const std::optional<m::ArmStatus> verified = finalStatus(12, 120s);
  ASSERT_TRUE(verified.has_value());
  EXPECT_EQ(verified->result(), m::COMMAND_RESULT_SUCCEEDED) << verified->error_text();
  EXPECT_TRUE(verified->target_absent());
}

TEST_F(ArmSim, MoveToAnUnreachableWaypointFailsWithAReason) {
  m::Point far;
  far.x(2.0);
  far.y(2.0);
  far.z(1.0);
  send(2, m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS, {far});
  const std::optional<m::ArmStatus> status = finalStatus(2, 120s);
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(status->result(), m::COMMAND_RESULT_FAILED);
  EXPECT_NE(status->error_text().find("waypoint 1/1"), std::string::npos) << status->error_text();
}

TEST_F(ArmSim, StopAbortsARunningScan) {
  send(3, m::ARM_COMMAND_TYPE_SCAN);
  ASSERT_TRUE(drainUntil(
      [] {
        for (const m::ArmStatus& s : statuses_) {
          if (s.active_command_id() == 3 && s.result() == m::COMMAND_RESULT_RUNNING) return true;
        }
        return false;
      },
      60s));
  send(4, m::ARM_COMMAND_TYPE_STOP);
  const std::optional<m::ArmStatus> stopped = finalStatus(3, 60s);
  ASSERT_TRUE(stopped.has_value());
  EXPECT_EQ(stopped->result(), m::COMMAND_RESULT_ABORTED);
  const std::optional<m::ArmStatus> stop = finalStatus(4, 60s);
  ASSERT_TRUE(stop.has_value());
  EXPECT_EQ(stop->result(), m::COMMAND_RESULT_SUCCEEDED);
}

TEST_F(ArmSim, EmergencyStopAbortsAndRefusesCommandsUntilReleased) {
  ASSERT_TRUE(estop_->waitForSubscribers(2, 60s));  // both arms listen on rt/estop
  send(20, m::ARM_COMMAND_TYPE_SCAN);
  ASSERT_TRUE(drainUntil(
      [] {
        for (const m::ArmStatus& s : statuses_) {
          if (s.active_command_id() == 20 && s.result() == m::COMMAND_RESULT_RUNNING) return true;
        }
        return false;
      },
      60s));
  m::EmergencyStop stop;
  stop.engaged(true);
  stop.source("arm_sim_test");
  stop.reason("test");
  ASSERT_TRUE(estop_->publish(stop));
  const std::optional<m::ArmStatus> aborted = finalStatus(20, 60s);
  ASSERT_TRUE(aborted.has_value());
  EXPECT_EQ(aborted->result(), m::COMMAND_RESULT_ABORTED);
  send(21, m::ARM_COMMAND_TYPE_SCAN);
  const std::optional<m::ArmStatus> refused = finalStatus(21, 60s);
  ASSERT_TRUE(refused.has_value());
  EXPECT_EQ(refused->result(), m::COMMAND_RESULT_FAILED);
  EXPECT_NE(refused->error_text().find("emergency stop"), std::string::npos) << refused->error_text();
  stop.engaged(false);
  ASSERT_TRUE(estop_->publish(stop));
  // Released: commands run again (RETREAT is short). The release and a command travel on
  // different topics, so a command may still overtake it: retry with a new id.
  std::optional<m::ArmStatus> resumed;
  for (std::uint64_t id = 22; id < 32; ++id) {
    send(id, m::ARM_COMMAND_TYPE_RETREAT);
    resumed = finalStatus(id, 120s);
    ASSERT_TRUE(resumed.has_value()) << "no final status for RETREAT " << id;
    if (resumed->error_text().find("emergency stop") == std::string::npos) break;
  }
  EXPECT_EQ(resumed->result(), m::COMMAND_RESULT_SUCCEEDED) << resumed->error_text();
}

}  // namespace
