#include "coharvest/transport/participant.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "coharvest/core/errors.hpp"

namespace coharvest::transport {
namespace {

namespace fs = std::filesystem;
using eprosima::fastrtps::BEST_EFFORT_RELIABILITY_QOS;
using eprosima::fastrtps::KEEP_LAST_HISTORY_QOS;
using eprosima::fastrtps::MANUAL_BY_TOPIC_LIVELINESS_QOS;
using eprosima::fastrtps::RELIABLE_RELIABILITY_QOS;
using eprosima::fastrtps::TRANSIENT_LOCAL_DURABILITY_QOS;
using eprosima::fastrtps::VOLATILE_DURABILITY_QOS;

const fs::path kSource = COHARVEST_SOURCE_DIR;

TEST(ResolveProfileFileTest, FlagWinsOverEnvironmentAndDefault) {
  const fs::path field = kSource / kFieldProfile;
  const fs::path server = kSource / kDiscoveryServerProfile;
  EXPECT_EQ(resolveProfileFile(field.string(), server.string()), field);
  EXPECT_EQ(resolveProfileFile("", server.string()), server);
  EXPECT_EQ(resolveProfileFile("", "").filename(), "localhost.xml");
  EXPECT_TRUE(fs::is_regular_file(resolveProfileFile("", "")));
}

TEST(ResolveProfileFileTest, MissingFlagFileNamesTheFlag) {
  try {
    (void)resolveProfileFile("/nonexistent/dds.xml", "");
    FAIL() << "a missing file was accepted";
  } catch (const core::InputError& error) {
    EXPECT_STREQ(error.what(),
                 "--dds-profile: DDS profile file '/nonexistent/dds.xml' does not exist; pass an XML file such as "
                 "third_party_configs/fastdds/localhost.xml");
  }
}

TEST(ResolveProfileFileTest, MissingEnvironmentFileNamesTheVariable) {
  try {
    (void)resolveProfileFile("", "/nonexistent/env.xml");
    FAIL() << "a missing file was accepted";
  } catch (const core::InputError& error) {
    EXPECT_STREQ(error.what(),
                 "COHARVEST_DDS_PROFILE: DDS profile file '/nonexistent/env.xml' does not exist; set it to an XML "
                 "file such as third_party_configs/fastdds/localhost.xml or unset it for the localhost default");
  }
}

TEST(ShippedQosTest, StreamIsBestEffortKeepLastOne) {
  const auto writer = detail::writerAttributes(QosClass::kStream);
  const auto reader = detail::readerAttributes(QosClass::kStream);
  EXPECT_EQ(writer.qos.m_reliability.kind, BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(reader.qos.m_reliability.kind, BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(writer.topic.historyQos.kind, KEEP_LAST_HISTORY_QOS);
  EXPECT_EQ(writer.topic.historyQos.depth, 1);
  EXPECT_EQ(reader.topic.historyQos.depth, 1);
  EXPECT_EQ(writer.historyMemoryPolicy, eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE);
}

TEST(ShippedQosTest, ReliableClassIsReliableAndVolatile) {
  const auto writer = detail::writerAttributes(QosClass::kReliable);
  const auto reader = detail::readerAttributes(QosClass::kReliable);
  EXPECT_EQ(writer.qos.m_reliability.kind, RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(reader.qos.m_reliability.kind, RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(writer.qos.m_durability.kind, VOLATILE_DURABILITY_QOS);
  EXPECT_GE(writer.topic.historyQos.depth, 10);
}

TEST(ShippedQosTest, LatchedClassIsTransientLocalOnBothSides) {
  const auto writer = detail::writerAttributes(QosClass::kLatched);
  const auto reader = detail::readerAttributes(QosClass::kLatched);
  EXPECT_EQ(writer.qos.m_durability.kind, TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_EQ(reader.qos.m_durability.kind, TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_EQ(writer.qos.m_reliability.kind, RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(writer.topic.historyQos.depth, 1);
}

TEST(ShippedQosTest, HeartbeatHasLivelinessAndDeadlineTheReaderAccepts) {
  const auto writer = detail::writerAttributes(QosClass::kHeartbeat);
  const auto reader = detail::readerAttributes(QosClass::kHeartbeat);
  EXPECT_EQ(writer.qos.m_liveliness.kind, MANUAL_BY_TOPIC_LIVELINESS_QOS);
  EXPECT_EQ(writer.qos.m_liveliness.lease_duration.seconds, 1);
  // DDS matching: offered lease <= requested lease, offered deadline <= requested deadline.
  EXPECT_LE(writer.qos.m_liveliness.lease_duration.to_ns(), reader.qos.m_liveliness.lease_duration.to_ns());
  EXPECT_LE(writer.qos.m_deadline.period.to_ns(), reader.qos.m_deadline.period.to_ns());
  EXPECT_LT(writer.qos.m_deadline.period.to_ns(), writer.qos.m_liveliness.lease_duration.to_ns());
  EXPECT_LE(reader.qos.m_liveliness.kind, writer.qos.m_liveliness.kind);
}

TEST(ParticipantOptionsTest, DomainIdOutsideRangeIsRefusedNamingTheRange) {
  ParticipantOptions options;
  options.domain_id = 233;
  try {
    Participant participant(options);
    FAIL() << "domain 233 was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_STREQ(error.what(), "DDS domain id 233 is outside [0, 232]");
  }
}

TEST(ParticipantIdOverrideTest, EmptyMeansAutomaticAndAnIdInRangeIsTaken) {
  EXPECT_EQ(parseParticipantIdOverride(""), -1);
  EXPECT_EQ(parseParticipantIdOverride("0"), 0);
  EXPECT_EQ(parseParticipantIdOverride("23"), 23);
  EXPECT_EQ(parseParticipantIdOverride(std::to_string(kMaxParticipantId)), kMaxParticipantId);
}

TEST(ParticipantIdOverrideTest, AnythingElseIsRefusedNamingTheVariableAndTheRange) {
  for (const std::string bad : {"-1", "120", "7a", " 7", "seven", "1.5"}) {
    try {
      (void)parseParticipantIdOverride(bad);
      ADD_FAILURE() << "'" << bad << "' was accepted";
    } catch (const core::InputError& error) {
      const std::string what = error.what();
      EXPECT_NE(what.find(std::string(kDdsParticipantIdEnv) + "='" + bad + "'"), std::string::npos) << what;
      EXPECT_NE(what.find("[0, 119]"), std::string::npos) << what;
    }
  }
}

TEST(ParticipantOptionsTest, ParticipantIdOutsideRangeIsRefusedNamingTheRange) {
  ParticipantOptions options;
  options.participant_id = 120;
  try {
    Participant participant(options);
    FAIL() << "participant id 120 was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_STREQ(error.what(), "DDS participant id 120 is outside [0, 119]");
  }
}

}  // namespace
}  // namespace coharvest::transport
