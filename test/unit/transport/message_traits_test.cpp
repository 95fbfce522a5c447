#include "coharvest/transport/message_traits.hpp"

#include <gtest/gtest.h>

#include <set>
#include <stdexcept>
#include <string>

namespace coharvest::transport {
namespace {

namespace m = coharvest_msgs::msg;

TEST(MessageTraitsTest, DdsTypeNamesFollowRos2Convention) {
  EXPECT_EQ(MessageTraits<m::RgbdFrame>::kDdsTypeName, "coharvest_msgs::msg::dds_::RgbdFrame_");
  EXPECT_EQ(MessageTraits<m::GraphSnapshot>::kDdsTypeName, "coharvest_msgs::msg::dds_::GraphSnapshot_");
}

TEST(MessageTraitsTest, EveryTypeHasADistinctNameMatchingItsGeneratedClass) {
  std::set<std::string> names;
  int count = 0;
  forEachMessageType([&]<class Message>() {
    using Traits = MessageTraits<Message>;
    typename Traits::PubSubType generated;
    // fastddsgen names the type after its IDL scope; only the wire name is changed by us.
    EXPECT_EQ(std::string(generated.getName()), "coharvest_msgs::msg::" + std::string(Traits::kName));
    EXPECT_EQ(std::string(Traits::kDdsTypeName), "coharvest_msgs::msg::dds_::" + std::string(Traits::kName) + "_");
    names.insert(std::string(Traits::kName));
    ++count;
  });
  EXPECT_EQ(count, 19);
  EXPECT_EQ(names.size(), 19U);
}

TEST(MessageTraitsTest, TypesHaveNoKeySoEveryWriterIsOneInstance) {
  forEachMessageType([]<class Message>() {
    typename MessageTraits<Message>::PubSubType generated;
    EXPECT_FALSE(generated.m_isGetKeyDefined) << MessageTraits<Message>::kName;
  });
}

TEST(MessageTimeTest, RoundTripsNanoseconds) {
  const std::chrono::nanoseconds t(1'702'000'123'456'789'012LL);
  const m::Time stamp = toMessageTime(t);
  EXPECT_EQ(stamp.sec(), 1'702'000'123);
  EXPECT_EQ(stamp.nanosec(), 456'789'012U);
  EXPECT_EQ(fromMessageTime(stamp), t);
}

TEST(MessageTimeTest, RefusesTimesOutsideTheStampRange) {
  try {
    (void)toMessageTime(std::chrono::nanoseconds(-1));
    FAIL() << "a negative time was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_STREQ(error.what(), "toMessageTime: -1 ns is outside [0, 2^31) s, the range of a message stamp");
  }
  EXPECT_THROW((void)toMessageTime(std::chrono::seconds(1LL << 31)), std::invalid_argument);
}

}  // namespace
}  // namespace coharvest::transport
