// The other process of the multi-process transport tests. Modes:
//   publish-all      publish one sample of every message type on its topic, repeatedly,
//                    once every topic has a subscriber
//   publish-all-now  the same at once, subscribers or not (for readers that come one by one)
//   publish-invalid  publish RgbdFrames with 5 joints (invalid), then valid JointStates
//   heartbeat        publish Heartbeats every 250 ms on rt/liveliness_peer/heartbeat
//   snapshot         publish one GraphSnapshot (transient local), then keep running
// Prints "matched" / "published" / "alive" on stdout when its part is done, then runs until
// killed. Uses $COHARVEST_DDS_PROFILE like any coharvest process.
#include <unistd.h>

#include <chrono>
#include <functional>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "coharvest/transport/publisher.hpp"
#include "exchange_plan.hpp"

namespace t = coharvest::transport;
namespace m = coharvest_msgs::msg;
using namespace std::chrono_literals;

namespace {

[[noreturn]] void runForever() {
  while (true) std::this_thread::sleep_for(1s);
}

void publishAll(t::Participant& participant, bool wait_for_subscribers) {
  std::vector<std::shared_ptr<void>> keep;
  std::vector<std::function<void()>> publish;
  std::vector<std::function<bool()>> matched;
  t::forEachMessageType([&]<class Message>() {
    auto publisher = std::make_shared<t::Publisher<Message>>(participant, t::testing::topicFor<Message>(),
                                                             t::testing::specFor<Message>().qos);
    auto sample = std::make_shared<Message>(t::testing::exchangeSample<Message>(t::testing::kExchangeSeed));
    keep.push_back(publisher);
    publish.push_back([publisher, sample] { publisher->publish(*sample); });
    matched.push_back([publisher] { return publisher->matchedSubscribers() > 0; });
  });
  if (wait_for_subscribers) {
    for (const auto& is_matched : matched) {
      while (!is_matched()) std::this_thread::sleep_for(10ms);
    }
    std::cout << "matched" << std::endl;
  } else {
    std::cout << "publishing" << std::endl;
  }
  // Best-effort topics may lose a sample; repeating costs the reliable ones only duplicates.
  while (true) {
    for (const auto& send : publish) send();
    std::this_thread::sleep_for(200ms);
  }
}

void publishInvalid(t::Participant& participant) {
  t::Publisher<m::RgbdFrame> frames(participant, t::testing::topicFor<m::RgbdFrame>(), t::QosClass::kStream);
  t::Publisher<m::JointState> states(participant, t::testing::topicFor<m::JointState>(), t::QosClass::kStream);
  frames.waitForSubscribers(1, 60s);
  states.waitForSubscribers(1, 60s);
  std::cout << "matched" << std::endl;
  m::RgbdFrame bad = t::testing::SampleFactory(1).rgbdFrame();
  bad.joint_positions().pop_back();
  const m::JointState good = t::testing::SampleFactory(2).jointState();
  while (true) {
    frames.publish(bad);
    states.publish(good);
    std::this_thread::sleep_for(100ms);
  }
}

void heartbeat(t::Participant& participant) {
  t::Publisher<m::Heartbeat> beats(participant, t::topics::heartbeat("liveliness_peer"), t::QosClass::kHeartbeat);
  m::Heartbeat beat;
  beat.process_name("liveliness_peer");
  beat.pid(static_cast<std::uint32_t>(getpid()));
  for (std::uint64_t n = 1;; ++n) {
    beat.sequence_number(n);
    beat.stamp(t::toMessageTime(std::chrono::system_clock::now().time_since_epoch()));
    beats.publish(beat);
    if (n == 1) std::cout << "alive" << std::endl;
    std::this_thread::sleep_for(250ms);
  }
}

void snapshot(t::Participant& participant) {
  t::Publisher<m::GraphSnapshot> graph(participant, t::topics::graphSnapshot(), t::QosClass::kLatched);
  if (!graph.publish(t::testing::exchangeSample<m::GraphSnapshot>(t::testing::kSnapshotSeed))) {
    std::cerr << "transport_peer: publishing the snapshot failed\n";
    std::exit(1);
  }
  std::cout << "published" << std::endl;
  runForever();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: transport_peer publish-all|publish-all-now|publish-invalid|heartbeat|snapshot\n";
    return 2;
  }
  const std::string mode = argv[1];
  t::ParticipantOptions options;
  options.name = "transport_peer." + mode;
  t::Participant participant(options);
  if (mode == "publish-all") publishAll(participant, true);
  if (mode == "publish-all-now") publishAll(participant, false);
  if (mode == "publish-invalid") publishInvalid(participant);
  if (mode == "heartbeat") heartbeat(participant);
  if (mode == "snapshot") snapshot(participant);
  std::cerr << "transport_peer: unknown mode '" << mode << "'\n";
  return 2;
}
