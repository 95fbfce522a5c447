// The discovery-server profile (third_party_configs/fastdds/discovery_server.xml) against a
// real Fast DDS discovery server (`fast-discovery-server`, what `fastdds discovery` runs):
// this process and transport_peer are both CLIENTs and must meet only through the server.
// Run by ctest with $COHARVEST_DDS_PROFILE set to that profile inside run_isolated.sh, so the
// server's fixed port 11811 on 127.0.0.1 is private to this run.
#include <chrono>
#include <iostream>
#include <string>

#include <gtest/gtest.h>

#include "coharvest/transport/subscriber.hpp"

#include "child_process.hpp"

namespace coharvest::transport {
namespace {

namespace m = coharvest_msgs::msg;
using namespace std::chrono_literals;
using testing::ChildProcess;

constexpr auto kHangGuard = 60s;
// How long two clients are left alone without a server. Multicast (SIMPLE) discovery on the
// namespace's loopback matches in well under a second, and the profile announces every 2 s,
// so a profile that fell back to multicast would be caught several times over.
constexpr auto kAbsenceWindow = 8s;

template <class Done>
bool drainUntil(MessageQueue& queue, Done done, std::chrono::steady_clock::duration guard) {
  const auto deadline = std::chrono::steady_clock::now() + guard;
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    queue.waitAndDrain(50ms);
  }
  return true;
}

TEST(DiscoveryServerTest, ClientsMeetThroughTheServerAndNotWithoutIt) {
  const std::string profile = resolveProfileFileFromEnvironment("").filename().string();
  ASSERT_EQ(profile, "discovery_server.xml") << "ctest sets COHARVEST_DDS_PROFILE to the discovery-server profile";

  MessageQueue queue;
  int heartbeats = 0;
  ParticipantOptions options;
  options.name = "discovery_server_test";
  Participant participant(options);
  Subscriber<m::Heartbeat> beats(participant, topics::heartbeat("liveliness_peer"), QosClass::kHeartbeat, queue,
                                 [&](m::Heartbeat&&) { ++heartbeats; });

  ChildProcess peer({COHARVEST_TRANSPORT_PEER, "heartbeat"});
  ASSERT_TRUE(peer.waitForLine("alive", kHangGuard)) << "transport_peer never started publishing";

  // No server yet: neither multicast nor a direct unicast path may introduce the two clients.
  drainUntil(
      queue, [&] { return heartbeats > 0 || beats.matchedPublishers() > 0; }, kAbsenceWindow);
  EXPECT_EQ(beats.matchedPublishers(), 0) << "the clients matched without a discovery server";
  EXPECT_EQ(heartbeats, 0) << "heartbeats arrived without a discovery server";

  // The address and port the profile names; -i 0 gives the GUID prefix it names.
  const auto server_started = std::chrono::steady_clock::now();
  ChildProcess server({COHARVEST_DISCOVERY_SERVER, "-i", "0", "-l", "127.0.0.1", "-p", "11811"});
  ASSERT_TRUE(server.waitForLine("### Server is running ###", kHangGuard))
      << COHARVEST_DISCOVERY_SERVER << " did not start";
  ASSERT_TRUE(drainUntil(
      queue, [&] { return heartbeats >= 3; }, kHangGuard))
      << "the clients never met through the server: " << heartbeats << " heartbeats, " << beats.matchedPublishers()
      << " matched publishers";
  EXPECT_EQ(beats.matchedPublishers(), 1);
  std::cout << "[ measure  ] clients matched through the server "
            << std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - server_started)
                   .count()
            << " ms after it was started" << std::endl;
}

}  // namespace
}  // namespace coharvest::transport
