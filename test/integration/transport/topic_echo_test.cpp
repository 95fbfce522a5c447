// `coharvest topic echo` against a live publisher (transport_peer publish-all-now): for every
// message type, what the tool prints is exactly the sample the peer sent. Runs inside
// run_isolated.sh.
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "coharvest/transport/message_json.hpp"

#include "child_process.hpp"
#include "exchange_plan.hpp"

namespace coharvest::transport {
namespace {

using namespace std::chrono_literals;
using testing::ChildProcess;
using Json = nlohmann::ordered_json;

// A hang guard only. The echoes start one at a time, each meeting the peer alone: an echo per
// message type started at once (20 participants) once left the JointState echo deaf for 120 s
// on CI's loaded 2-core machine, the peer's writer matched to it and its reader not matched
// back (most likely a Fast DDS discovery stall among many participants starting together; a
// harvest run has five).
constexpr auto kPatience = 120s;

std::unique_ptr<ChildProcess> startEcho(const std::string& topic, const std::vector<std::string>& extra) {
  std::vector<std::string> argv{COHARVEST_CLI, "topic", "echo", topic, "--count", "1", "--duration", "120"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return std::make_unique<ChildProcess>(argv);
}

TEST(TopicEchoTest, PrintsEveryMessageTypeExactlyAsPublished) {
  ChildProcess peer({COHARVEST_TRANSPORT_PEER, "publish-all-now"});
  ASSERT_TRUE(peer.waitForLine("publishing", kPatience));
  int types = 0;
  int checked = 0;
  forEachMessageType([&]<class Message>() {
    ++types;
    const std::string name(MessageTraits<Message>::kName);
    const auto echo = startEcho(testing::topicFor<Message>(), {"--json"});
    const auto line = echo->readLine(kPatience);
    if (!line.has_value()) {
      ADD_FAILURE() << name << ": echo printed nothing";
      return;
    }
    EXPECT_EQ(Json::parse(*line), toJson(testing::exchangeSample<Message>(testing::kExchangeSeed))) << name;
    // --count 1: nothing after the first message, and the tool exits (closes its output).
    EXPECT_FALSE(echo->readLine(kPatience).has_value()) << name;
    ++checked;
  });
  EXPECT_EQ(checked, types) << "of " << types << " message types";
}

TEST(TopicEchoTest, YamlOutputEndsEachMessageWithASeparator) {
  namespace m = coharvest_msgs::msg;
  ChildProcess peer({COHARVEST_TRANSPORT_PEER, "publish-all-now"});
  ASSERT_TRUE(peer.waitForLine("publishing", kPatience));
  auto echo = startEcho(testing::topicFor<m::ArmStatus>(), {});
  std::string yaml;
  while (true) {
    const auto line = echo->readLine(kPatience);
    ASSERT_TRUE(line.has_value()) << "no separator after: " << yaml;
    if (*line == "---") break;
    yaml += *line + "\n";
  }
  EXPECT_EQ(yaml, toYaml(toJson(testing::exchangeSample<m::ArmStatus>(testing::kExchangeSeed))));
}

TEST(TopicEchoTest, MissingMessagesWithinTheDurationIsAnErrorNamingTheTopic) {
  const std::string command = std::string(COHARVEST_CLI) +
                              " topic echo rt/coordinator/fsm_state --count 2 --duration 1 > /dev/null 2> echo_err.txt";
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  std::ifstream err("echo_err.txt");
  std::stringstream text;
  text << err.rdbuf();
  EXPECT_NE(text.str().find("received 0 of 2 message(s) on rt/coordinator/fsm_state within 1 s"), std::string::npos)
      << text.str();
}

TEST(TopicEchoTest, UnknownTopicIsRefusedWithTheKnownOnes) {
  const std::string command = std::string(COHARVEST_CLI) + " topic echo rt/nope --count 1 > /dev/null 2> echo_err.txt";
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_NE(WEXITSTATUS(status), 0);
  std::ifstream err("echo_err.txt");
  std::stringstream text;
  text << err.rdbuf();
  EXPECT_NE(text.str().find("topic 'rt/nope' is not a coharvest topic"), std::string::npos) << text.str();
  EXPECT_NE(text.str().find("rt/{arm}/camera/rgbd"), std::string::npos) << text.str();
}

}  // namespace
}  // namespace coharvest::transport
