// fake_arms: both arm processes as a test double for coharvest_coordinator, over real DDS. The
// world is the seed paper's two-apple case reduced to points: the Grasp arm sees an apple
// within kGraspSightM of its TCP (A from its start, B only from near B), the Search arm sees
// every hanging apple, and a path request is answered with two waypoints on the straight line
// towards the apple. Every command takes --work-s seconds. What happens is appended, one line
// per event, to --events FILE (PICK <apple>, COMMAND <arm> <type> <id>, ...), so the test can
// check that each apple reached the bin exactly once.
#include <unistd.h>

#include <array>
#include <chrono>
#include <csignal>
#include <cstring>
#include <deque>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "coharvest/transport/message_queue.hpp"
#include "coharvest/transport/publisher.hpp"
#include "coharvest/transport/subscriber.hpp"

namespace t = coharvest::transport;
namespace m = coharvest_msgs::msg;

namespace {

volatile std::sig_atomic_t stop_requested = 0;
extern "C" void onStop(int) { stop_requested = 1; }

constexpr double kGraspSightM = 0.30;
constexpr double kGraspToleranceM = 0.05;
const std::array<const char*, 2> kNames{"A", "B"};
const std::array<Eigen::Vector3d, 2> kApples{Eigen::Vector3d(0.10, 0.60, 0.60), Eigen::Vector3d(-0.25, 0.60, 0.45)};

double wallNow() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

m::Point point(const Eigen::Vector3d& v) {
  m::Point p;
  p.x(v.x());
  p.y(v.y());
  p.z(v.z());
  return p;
}
Eigen::Vector3d vec(const m::Point& p) { return {p.x(), p.y(), p.z()}; }

m::Time stamp() {
  return t::toMessageTime(std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::steady_clock::now().time_since_epoch()));
}

const char* typeName(m::ArmCommandType type) {
  switch (type) {
    case m::ARM_COMMAND_TYPE_SCAN:
      return "SCAN";
    case m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS:
      return "MOVE_ALONG_WAYPOINTS";
    case m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP:
      return "APPROACH_AND_GRASP";
    case m::ARM_COMMAND_TYPE_PLACE:
      return "PLACE";
    case m::ARM_COMMAND_TYPE_STOP:
      return "STOP";
    case m::ARM_COMMAND_TYPE_VERIFY_EMPTY:
      return "VERIFY_EMPTY";
    case m::ARM_COMMAND_TYPE_RETREAT:
      return "RETREAT";
    default:
      return "UNSPECIFIED";
  }
}

class FakeArms {
 public:
  FakeArms(t::Participant& participant, t::MessageQueue& queue, std::ofstream& events, double work_s,
           Eigen::Vector3d grasp_home)
      : events_(events),
        work_s_(work_s),
        grasp_pos_(grasp_home),
        grasp_beat_(participant, t::topics::heartbeat("grasp_arm"), t::QosClass::kHeartbeat),
        search_beat_(participant, t::topics::heartbeat("search_arm"), t::QosClass::kHeartbeat),
        grasp_status_(participant, t::topics::armState(t::Arm::kGrasp), t::QosClass::kReliable),
        search_status_(participant, t::topics::armState(t::Arm::kSearch), t::QosClass::kReliable),
        grasp_obs_(participant, t::topics::observations(t::Arm::kGrasp), t::QosClass::kReliable),
        search_obs_(participant, t::topics::observations(t::Arm::kSearch), t::QosClass::kReliable),
        proposal_(participant, t::topics::pathProposal(), t::QosClass::kReliable),
        grasp_cmd_(participant, t::topics::armCommand(t::Arm::kGrasp), t::QosClass::kReliable, queue,
                   [this](m::ArmCommand&& c) { enqueue(std::move(c), std::nullopt); }),
        search_cmd_(participant, t::topics::armCommand(t::Arm::kSearch), t::QosClass::kReliable, queue,
                    [this](m::ArmCommand&& c) { enqueue(std::move(c), std::nullopt); }),
        path_req_(participant, t::topics::pathRequest(), t::QosClass::kReliable, queue,
                  [this](m::PathRequest&& r) { enqueue(std::nullopt, std::move(r)); }) {}

  void step(double wall) {
    if (wall >= next_beat_) {
      next_beat_ = wall + 0.25;
      for (auto* beat : {&grasp_beat_, &search_beat_}) {
        m::Heartbeat hb;
        hb.stamp(stamp());
        hb.process_name(beat == &grasp_beat_ ? "grasp_arm" : "search_arm");
        hb.pid(static_cast<std::uint32_t>(getpid()));
        hb.sequence_number(++beats_);
        beat->publish(hb);
      }
    }
    while (!pending_.empty() && pending_.front().due <= wall) {
      Pending next = std::move(pending_.front());
      pending_.pop_front();
      if (next.command) execute(*next.command);
      if (next.request) answer(*next.request);
    }
    // Arms repeat their last status at >= 2 Hz; the coordinator must not act on repeats.
    if (wall >= next_repeat_) {
      next_repeat_ = wall + 0.5;
      if (last_grasp_) grasp_status_.publish(*last_grasp_);
      if (last_search_) search_status_.publish(*last_search_);
    }
  }

  void summary() {
    events_ << "SUMMARY picks A=" << picks_[0] << " B=" << picks_[1] << std::endl;
  }

 private:
  struct Pending {
    double due;
    std::optional<m::ArmCommand> command;
    std::optional<m::PathRequest> request;
  };

  void enqueue(std::optional<m::ArmCommand> command, std::optional<m::PathRequest> request) {
    if (command) {
      events_ << "COMMAND " << (command->arm() == m::ARM_ROLE_GRASP ? "grasp " : "search ")
              << typeName(command->type()) << " " << command->command_id() << std::endl;
    }
    if (request) events_ << "PATH_REQUEST " << request->request_id() << std::endl;
    pending_.push_back({wallNow() + work_s_, std::move(command), std::move(request)});
  }

  bool hanging(std::size_t i) const { return !in_bin_[i] && holding_ != static_cast<int>(i); }

  m::AppleObservations observations(m::ArmRole arm) const {
    m::AppleObservations o;
    o.stamp(stamp());
    o.observing_arm(arm);
    m::Pose pose;
    m::Quaternion q;
    q.w(1.0);
    pose.orientation(q);
    pose.position(point(grasp_pos_));
    o.camera_pose(pose);
    for (std::size_t i = 0; i < kApples.size(); ++i) {
      if (!hanging(i)) continue;
      if (arm == m::ARM_ROLE_GRASP && (kApples[i] - grasp_pos_).norm() > kGraspSightM) continue;
      m::AppleObservation a;
      a.position(point(kApples[i]));
      a.diameter(0.08);
      a.confidence(0.9F);
      a.method(m::LOCALIZATION_METHOD_DEPTH);
      o.apples().push_back(a);
    }
    if (arm == m::ARM_ROLE_GRASP) {
      o.at_viewpoint(true);
      o.viewpoint_position(point(grasp_pos_));
    }
    return o;
  }

  // The apple within tolerance of `where`, if any, regardless of state.
  std::optional<std::size_t> appleAt(const Eigen::Vector3d& where) const {
    for (std::size_t i = 0; i < kApples.size(); ++i) {
      if ((kApples[i] - where).norm() <= kGraspToleranceM) return i;
    }
    return std::nullopt;
  }

  void finish(const m::ArmCommand& command, bool ok, const std::string& error, bool target_absent = false) {
    m::ArmStatus s;
    s.stamp(stamp());
    s.arm(command.arm());
    s.state(m::ARM_STATE_IDLE);
    s.active_command_id(command.command_id());
    s.result(ok ? m::COMMAND_RESULT_SUCCEEDED : m::COMMAND_RESULT_FAILED);
    s.error_text(error);
    s.target_absent(target_absent);
    if (command.arm() == m::ARM_ROLE_GRASP) {
      s.has_reached_location(true);
      s.reached_location(point(grasp_pos_));
      s.holding_apple(holding_ >= 0);
      grasp_status_.publish(s);
      last_grasp_ = s;
    } else {
      search_status_.publish(s);
      last_search_ = s;
    }
  }

  void execute(const m::ArmCommand& command) {
    const bool grasp = command.arm() == m::ARM_ROLE_GRASP;
    if (!grasp) {
      if (command.type() == m::ARM_COMMAND_TYPE_SCAN) search_obs_.publish(observations(m::ARM_ROLE_SEARCH));
      finish(command, true, "");
      return;
    }
    switch (command.type()) {
      case m::ARM_COMMAND_TYPE_SCAN:
        grasp_obs_.publish(observations(m::ARM_ROLE_GRASP));
        finish(command, true, "");
        return;
      case m::ARM_COMMAND_TYPE_MOVE_ALONG_WAYPOINTS:
        grasp_pos_ = vec(command.waypoints().back());
        finish(command, true, "");
        return;
      case m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP: {
        const auto apple = appleAt(vec(command.target()));
        if (!apple || !hanging(*apple)) {
          events_ << "APPROACH_EMPTY " << (apple ? kNames[*apple] : "?") << std::endl;
          finish(command, false, "no apple at the target", true);
          return;
        }
        holding_ = static_cast<int>(*apple);
        place_return_ = kApples[*apple];
        grasp_pos_ = kApples[*apple];
        events_ << "GRASP " << kNames[*apple] << std::endl;
        finish(command, true, "");
        return;
      }
      case m::ARM_COMMAND_TYPE_VERIFY_EMPTY: {
        const auto apple = appleAt(vec(command.target()));
        if (apple && hanging(*apple)) {
          finish(command, false, "an apple is still there");
        } else {
          finish(command, true, "", true);
        }
        return;
      }
      case m::ARM_COMMAND_TYPE_PLACE:
        if (holding_ >= 0) {
          const auto i = static_cast<std::size_t>(holding_);
          in_bin_[i] = true;
          ++picks_[i];
          holding_ = -1;
          events_ << "PICK " << kNames[i] << std::endl;
        }
        grasp_pos_ = place_return_;  // back at the node it left
        finish(command, true, "");
        return;
      default:
        finish(command, true, "");
        return;
    }
  }

  void answer(const m::PathRequest& request) {
    const Eigen::Vector3d apple = vec(request.apple_position());
    std::size_t best = 0;
    for (std::size_t i = 1; i < request.subgraph_positions().size(); ++i) {
      if ((vec(request.subgraph_positions()[i]) - apple).norm() < (vec(request.subgraph_positions()[best]) - apple).norm())
        best = i;
    }
    m::PathProposal p;
    p.stamp(stamp());
    p.request_id(request.request_id());
    p.apple_node_id(request.apple_node_id());
    p.found(!request.subgraph_positions().empty());
    if (p.found()) {
      const Eigen::Vector3d start = vec(request.subgraph_positions()[best]);
      p.start_node_id(request.subgraph_node_ids()[best]);
      p.waypoints().push_back(point(start + 0.5 * (apple - start)));
      p.waypoints().push_back(point(start + 0.8 * (apple - start)));
    }
    proposal_.publish(p);
    events_ << "PATH_PROPOSAL " << request.request_id() << (p.found() ? " found" : " none") << std::endl;
    m::ArmCommand as_command;
    as_command.arm(m::ARM_ROLE_SEARCH);
    as_command.command_id(request.request_id());
    finish(as_command, p.found(), p.found() ? "" : "no path");
  }

  std::ofstream& events_;
  double work_s_;
  Eigen::Vector3d grasp_pos_;
  Eigen::Vector3d place_return_ = Eigen::Vector3d::Zero();
  int holding_ = -1;
  std::array<bool, 2> in_bin_{false, false};
  std::array<int, 2> picks_{0, 0};
  std::deque<Pending> pending_;
  double next_beat_ = 0.0;
  double next_repeat_ = 0.0;
  std::uint64_t beats_ = 0;
  std::optional<m::ArmStatus> last_grasp_;
  std::optional<m::ArmStatus> last_search_;
  t::Publisher<m::Heartbeat> grasp_beat_;
  t::Publisher<m::Heartbeat> search_beat_;
  t::Publisher<m::ArmStatus> grasp_status_;
  t::Publisher<m::ArmStatus> search_status_;
  t::Publisher<m::AppleObservations> grasp_obs_;
  t::Publisher<m::AppleObservations> search_obs_;
  t::Publisher<m::PathProposal> proposal_;
  t::Subscriber<m::ArmCommand> grasp_cmd_;
  t::Subscriber<m::ArmCommand> search_cmd_;
  t::Subscriber<m::PathRequest> path_req_;
};

}  // namespace

int main(int argc, char** argv) {
  std::string events_path;
  double work_s = 0.2;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--events") == 0) events_path = argv[i + 1];
    if (std::strcmp(argv[i], "--work-s") == 0) work_s = std::stod(argv[i + 1]);
  }
  if (events_path.empty()) {
    std::cerr << "usage: fake_arms --events FILE [--work-s S]\n";
    return 2;
  }
  std::ofstream events(events_path, std::ios::app);
  std::signal(SIGINT, onStop);
  std::signal(SIGTERM, onStop);
  t::ParticipantOptions options;
  options.name = "fake_arms";
  t::Participant participant(options);
  t::MessageQueue queue;
  FakeArms arms(participant, queue, events, work_s, Eigen::Vector3d(0.0, 0.40, 0.50));
  events << "READY" << std::endl;
  while (stop_requested == 0) {
    queue.waitAndDrain(std::chrono::milliseconds(10));
    arms.step(wallNow());
  }
  arms.summary();
  return 0;
}
