// The coharvest_sim executable: flags, errors and dataset mode end to end.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "command_runner.hpp"

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>
#include <sys/wait.h>

namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

using RunResult = coharvest::test_support::CommandResult;

// stdout and stderr together
RunResult runSim(const std::string& arguments) {
  return coharvest::test_support::runCommand(std::string(COHARVEST_SIM_BINARY) + " " + arguments + " 2>&1");
}

const std::string kScenes = std::string(COHARVEST_SOURCE_DIR) + "/sim/scenes/";

TEST(CoharvestSimApp, HelpListsTheModes) {
  const RunResult r = runSim("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("--render-dataset"));
  EXPECT_THAT(r.output, HasSubstr("--snapshot"));
  EXPECT_THAT(r.output, HasSubstr("--seed"));
  EXPECT_THAT(r.output, HasSubstr("--rtf"));
  EXPECT_THAT(r.output, HasSubstr("--camera-hz"));
  EXPECT_THAT(r.output, HasSubstr("--duration-s"));
  EXPECT_THAT(r.output, HasSubstr("--drop-frames"));
  EXPECT_THAT(r.output, HasSubstr("--depth-holes-on-apples"));
}

TEST(CoharvestSimApp, MalformedSceneNamesFileLineAndField) {
  const fs::path bad = fs::temp_directory_path() / "coharvest_sim_app_test_bad.yaml";
  {
    FILE* f = std::fopen(bad.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("name: bad\narms: {}\ntree:\n  apple_count: many\n", f);
    std::fclose(f);
  }
  const RunResult r = runSim("--scene " + bad.string() + " --snapshot " + (fs::temp_directory_path() / "unused").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr(bad.string() + ":4: field 'tree.apple_count' has value 'many'"));
  fs::remove(bad);
}

// Streaming is the default mode; its options are checked before any DDS participant opens, so
// these runs stay off the network.
TEST(CoharvestSimApp, StreamingOptionsOutOfRangeAreUsageErrors) {
  RunResult r = runSim("--scene " + kScenes + "paper_two_apples.yaml --rtf -2");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--rtf is -2"));
  r = runSim("--scene " + kScenes + "paper_two_apples.yaml --camera-hz 5000");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--camera-hz"));
  r = runSim("--scene " + kScenes + "paper_two_apples.yaml --domain 999");
  EXPECT_EQ(r.exit_code, 2);
  r = runSim("--scene " + kScenes + "paper_two_apples.yaml --profile /nonexistent/profile.xml");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--profile '/nonexistent/profile.xml' is neither a shipped profile"));
}

// Also checked before any DDS participant opens.
TEST(CoharvestSimApp, FaultOptionsOutOfRangeAreUsageErrors) {
  RunResult r = runSim("--scene " + kScenes + "paper_two_apples.yaml --drop-frames 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--drop-frames is 1; give the probability"));
  r = runSim("--scene " + kScenes + "paper_two_apples.yaml --depth-holes-on-apples -0.5");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--depth-holes-on-apples is -0.5"));
  r = runSim("--scene " + kScenes + "paper_two_apples.yaml --drop-frames 0.3 --snapshot " +
             (fs::temp_directory_path() / "coharvest_sim_app_test_unused").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("apply to streaming mode only"));
}

TEST(CoharvestSimApp, CountNeedsDatasetMode) {
  const RunResult r = runSim("--scene " + kScenes + "orchard_row.yaml --count 3");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_THAT(r.output, HasSubstr("--count requires --render-dataset"));
}

TEST(CoharvestSimApp, RendersADatasetAndASnapshot) {
  const fs::path dir = fs::temp_directory_path() / "coharvest_sim_app_test_dataset";
  fs::remove_all(dir);
  const RunResult r = runSim("--scene " + kScenes + "paper_two_apples.yaml --seed 4 --render-dataset " + dir.string() +
                    " --count 2 --snapshot " + (dir / "snapshot").string());
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("wrote 2 images"));
  EXPECT_TRUE(fs::is_regular_file(dir / "images" / "000001.png"));
  EXPECT_TRUE(fs::is_regular_file(dir / "depth" / "000001.png"));
  EXPECT_TRUE(fs::is_regular_file(dir / "labels" / "000001.txt"));
  EXPECT_TRUE(fs::is_regular_file(dir / "cameras.json"));
  EXPECT_TRUE(fs::is_regular_file(dir / "snapshot" / "grasp_color.png"));
  EXPECT_TRUE(fs::is_regular_file(dir / "snapshot" / "search_depth.png"));
  fs::remove_all(dir);
}

}  // namespace
