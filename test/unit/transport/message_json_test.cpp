#include "coharvest/transport/message_json.hpp"

#include <string>

#include <gtest/gtest.h>

#include "message_samples.hpp"

namespace coharvest::transport {
namespace {

namespace m = coharvest_msgs::msg;
using Json = nlohmann::ordered_json;

TEST(MessageJsonTest, CameraFrameIsSummarizedNotDumped) {
  m::RgbdFrame frame = testing::SampleFactory(3).rgbdFrame(64, 48);
  frame.depth_mm()[0] = 0;  // no return
  frame.depth_mm()[1] = 250;
  frame.depth_mm()[2] = 9000;
  const Json json = toJson(frame);
  EXPECT_EQ(json["width"], 64);
  EXPECT_EQ(json["height"], 48);
  EXPECT_EQ(json["sequence_number"], frame.sequence_number());
  EXPECT_EQ(json["stamp"]["sec"], frame.stamp().sec());
  EXPECT_EQ(json["stamp"]["nanosec"], frame.stamp().nanosec());
  EXPECT_EQ(json["intrinsics"]["fx"], frame.intrinsics().fx());
  EXPECT_EQ(json["bgr8"], Json({{"bytes", 64 * 48 * 3}}));
  EXPECT_EQ(json["depth_mm"]["values"], 64 * 48);
  EXPECT_EQ(json["depth_mm"]["valid"], 64 * 48 - 1);
  EXPECT_EQ(json["depth_mm"]["min_mm"], 250);
  EXPECT_EQ(json["depth_mm"]["max_mm"], 9000);
  EXPECT_EQ(json["joint_positions"].get<std::vector<double>>(), frame.joint_positions());
  // 9216 bytes of pixels would make this thousands of characters long.
  EXPECT_LT(json.dump().size(), 700u);
}

TEST(MessageJsonTest, DepthRangeIsLeftOutWhenNoPixelHasAReturn) {
  m::RgbdFrame frame = testing::SampleFactory(4).rgbdFrame(4, 2);
  frame.depth_mm().assign(8, 0);
  const Json json = toJson(frame);
  EXPECT_EQ(json["depth_mm"], Json({{"values", 8}, {"valid", 0}}));
}

TEST(MessageJsonTest, EveryTypeShowsItsStampFirst) {
  int count = 0;
  forEachMessageType([&]<class Message>() {
    const Message message = testing::SampleFactory(11).make<Message>();
    const Json json = toJson(message);
    ASSERT_TRUE(json.is_object()) << MessageTraits<Message>::kName;
    EXPECT_EQ(json.begin().key(), "stamp") << MessageTraits<Message>::kName;
    EXPECT_EQ(json["stamp"]["sec"], message.stamp().sec()) << MessageTraits<Message>::kName;
    EXPECT_EQ(json["stamp"]["nanosec"], message.stamp().nanosec()) << MessageTraits<Message>::kName;
    ++count;
  });
  EXPECT_EQ(count, 19);
}

TEST(MessageJsonTest, NestedSequencesKeepEveryElementAndValue) {
  const m::GraphSnapshot graph = testing::SampleFactory(5).graphSnapshot();
  ASSERT_GE(graph.nodes().size(), 2u);
  ASSERT_GE(graph.edges().size(), 1u);
  const Json json = toJson(graph);
  ASSERT_EQ(json["nodes"].size(), graph.nodes().size());
  ASSERT_EQ(json["edges"].size(), graph.edges().size());
  const m::GraphNode& node = graph.nodes()[1];
  EXPECT_EQ(json["nodes"][1]["id"], node.id());
  EXPECT_EQ(json["nodes"][1]["position"]["x"], node.position().x());
  EXPECT_EQ(json["nodes"][1]["position"]["z"], node.position().z());
  EXPECT_EQ(json["nodes"][1]["estimated_diameter"], node.estimated_diameter());
  EXPECT_EQ(json["edges"][0]["from_id"], graph.edges()[0].from_id());
  EXPECT_EQ(json["edges"][0]["weight"], graph.edges()[0].weight());
  EXPECT_EQ(json["revision"], graph.revision());
}

TEST(MessageJsonTest, SinglePrecisionFieldsKeepTheirValue) {
  const m::Detections detections = testing::SampleFactory(6).detections();
  const Json json = toJson(detections);
  ASSERT_EQ(json["detections"].size(), detections.detections().size());
  const m::Detection& box = detections.detections()[2];
  EXPECT_EQ(json["detections"][2]["score"].get<float>(), box.score());
  EXPECT_EQ(json["detections"][2]["x_max"].get<float>(), box.x_max());
  // Parsing the printed text gives back the same value (what `topic echo --json` relies on).
  EXPECT_EQ(Json::parse(json.dump())["detections"][2]["y_min"].get<float>(), box.y_min());
}

TEST(MessageJsonTest, EnumsPrintTheirIdlNameAndUnknownValuesTheirNumber) {
  m::ArmStatus status = testing::SampleFactory(7).armStatus();
  status.arm(m::ARM_ROLE_GRASP);
  status.state(m::ARM_STATE_FAULT);
  status.result(m::COMMAND_RESULT_ABORTED);
  Json json = toJson(status);
  EXPECT_EQ(json["arm"], "ARM_ROLE_GRASP");
  EXPECT_EQ(json["state"], "ARM_STATE_FAULT");
  EXPECT_EQ(json["result"], "COMMAND_RESULT_ABORTED");
  EXPECT_EQ(json["error_text"], status.error_text());

  status.state(static_cast<m::ArmState>(9));
  json = toJson(status);
  EXPECT_EQ(json["state"], 9);

  m::AppleObservations observations = testing::SampleFactory(8).appleObservations();
  json = toJson(observations);
  EXPECT_EQ(json["observing_arm"], "ARM_ROLE_SEARCH");
  EXPECT_EQ(json["apples"][0]["method"], "LOCALIZATION_METHOD_DEPTH");
  EXPECT_EQ(json["apples"][1]["method"], "LOCALIZATION_METHOD_PINHOLE");
}

TEST(MessageJsonTest, YamlNestsMappingsAndListsAndQuotesStrings) {
  const Json value = Json::parse(R"({
    "stamp": {"sec": 12, "nanosec": 5},
    "name": "a \"b\"",
    "joints": [0.5, -1.25],
    "empty": [],
    "none": {},
    "items": [{"id": 1, "at": {"x": 2.5}}, {"id": 2, "at": {"x": 3}}],
    "flag": true
  })");
  EXPECT_EQ(toYaml(value),
            "stamp:\n"
            "  sec: 12\n"
            "  nanosec: 5\n"
            "name: \"a \\\"b\\\"\"\n"
            "joints: [0.5, -1.25]\n"
            "empty: []\n"
            "none: {}\n"
            "items:\n"
            "  - id: 1\n"
            "    at:\n"
            "      x: 2.5\n"
            "  - id: 2\n"
            "    at:\n"
            "      x: 3\n"
            "flag: true\n");
}

TEST(MessageJsonTest, YamlOfARealMessageHasOneLinePerScalarField) {
  const m::Heartbeat beat = testing::SampleFactory(9).heartbeat();
  const std::string yaml = toYaml(toJson(beat));
  EXPECT_NE(yaml.find("process_name: \"" + beat.process_name() + "\"\n"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("pid: " + std::to_string(beat.pid()) + "\n"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("  sec: " + std::to_string(beat.stamp().sec()) + "\n"), std::string::npos) << yaml;
}

}  // namespace
}  // namespace coharvest::transport
