// Runs the real `coharvest plan-joints` as a user would.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "command_runner.hpp"

namespace {

using ::testing::HasSubstr;

using CliRun = coharvest::test_support::CommandResult;

CliRun runCli(const std::string& arguments, bool with_stderr = false) {
  return coharvest::test_support::runCommand(std::string(COHARVEST_CLI) + " " + arguments +
                                             (with_stderr ? " 2>&1" : " 2>/dev/null"));
}

std::filesystem::path writeTemporary(const std::string& name, const std::string& text) {
  const auto path =
      std::filesystem::temp_directory_path() / ("coharvest_plan_joints_" + std::to_string(::getpid()) + "_" + name);
  std::ofstream(path) << text;
  return path;
}

// Low left and low right of the arm; the straight move between them sweeps the tcp through
// "front", at (-0.606, -0.109, 0.121) m in the Base frame (coharvest fk).
const std::string kLeft = "\"1.2 -1.2 1.5 -1.8 -1.5708 0\"";
const std::string kRight = "\"-1.2 -1.2 1.5 -1.8 -1.5708 0\"";
const std::string kFront = "\"0 -1.2 1.5 -1.8 -1.5708 0\"";
const std::string kBoxAtFront = "boxes:\n  - {centre: [-0.606, -0.109, 0.15], size: [0.15, 0.15, 0.3]}\n";

TEST(PlanJointsCli, AFreeMoveIsDirectAndTimed) {
  const CliRun run = runCli("plan-joints --start " + kLeft + " --goal-joints " + kRight + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json out = nlohmann::json::parse(run.output);
  EXPECT_EQ(out.at("planned"), true);
  EXPECT_EQ(out.at("status"), "planned");
  EXPECT_EQ(out.at("method"), "direct");
  const nlohmann::json& waypoints = out.at("waypoints");
  ASSERT_EQ(waypoints.size(), 2u);
  EXPECT_DOUBLE_EQ(waypoints.at(0).at("time_s").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(waypoints.at(1).at("q").at(0).get<double>(), -1.2);
  // 2.4 rad of pan with 3 rad/s^2 ramps never reaches pi rad/s: a triangle of 2 sqrt(2.4 / 3) s.
  EXPECT_NEAR(out.at("duration_s").get<double>(), 2.0 * std::sqrt(2.4 / 3.0), 1e-9);
  EXPECT_DOUBLE_EQ(waypoints.at(1).at("time_s").get<double>(), out.at("duration_s").get<double>());
}

TEST(PlanJointsCli, ABoxInTheWayIsDetouredAndAGoalInsideItRefused) {
  const auto obstacles = writeTemporary("box.yaml", kBoxAtFront);
  const CliRun around = runCli("plan-joints --start " + kLeft + " --goal-joints " + kRight + " --obstacles " +
                               obstacles.string() + " --json");
  const CliRun into =
      runCli("plan-joints --start " + kLeft + " --goal-joints " + kFront + " --obstacles " + obstacles.string());
  std::filesystem::remove(obstacles);
  ASSERT_EQ(around.exit_code, 0) << around.output;
  const nlohmann::json out = nlohmann::json::parse(around.output);
  EXPECT_EQ(out.at("method"), "RRT-Connect");
  EXPECT_GE(out.at("waypoints").size(), 3u);
  double previous = -1.0;
  for (const auto& w : out.at("waypoints")) {  // arrival times rise along the path
    EXPECT_GT(w.at("time_s").get<double>(), previous);
    previous = w.at("time_s").get<double>();
  }
  EXPECT_EQ(into.exit_code, 2);
  EXPECT_THAT(into.output, HasSubstr("refused (goal invalid)"));
  EXPECT_THAT(into.output, HasSubstr("collision with an obstacle: wrist_2_link touches box 0"));
}

TEST(PlanJointsCli, ThePoseGoalIsReachedByIk) {
  const CliRun run = runCli("plan-joints --start " + kLeft +
                            " --goal-position \"-0.606 -0.109 0.3\" --goal-rotation \"0 1 0 1 0 0 0 0 -1\" --json");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json out = nlohmann::json::parse(run.output);
  EXPECT_EQ(out.at("planned"), true);
  // The tcp straight above "front": pan about 0.
  EXPECT_NEAR(out.at("waypoints").back().at("q").at(0).get<double>(), 0.0, 1e-2);
}

TEST(PlanJointsCli, TheOtherArmIsAnObstacleNamedInTheRefusal) {
  // The other arm 1 m away facing this one, both reaching to the front: their forearms meet.
  const CliRun run = runCli("plan-joints --start " + kLeft + " --goal-joints " + kFront + " --other-arm-joints " +
                            kFront + " --other-arm-base \"-1 0 0 180\" --json");
  EXPECT_EQ(run.exit_code, 2);
  const nlohmann::json out = nlohmann::json::parse(run.output);
  EXPECT_EQ(out.at("planned"), false);
  EXPECT_TRUE(out.at("waypoints").empty());
  EXPECT_THAT(out.at("reason").get<std::string>(), HasSubstr("touches the other arm's forearm_link"));
}

TEST(PlanJointsCli, BadInputNamesTheFileTheFieldAndTheFix) {
  const auto bad = writeTemporary("bad.yaml", "boxes: [{centre: [0, 0], size: [1, 1, 1]}]\n");
  const auto typo = writeTemporary("typo.yaml", "boxs: []\n");
  const CliRun field =
      runCli("plan-joints --start " + kLeft + " --goal-joints " + kFront + " --obstacles " + bad.string(), true);
  const CliRun key =
      runCli("plan-joints --start " + kLeft + " --goal-joints " + kFront + " --obstacles " + typo.string(), true);
  std::filesystem::remove(bad);
  std::filesystem::remove(typo);
  EXPECT_EQ(field.exit_code, 1);
  EXPECT_THAT(field.output, HasSubstr("bad.yaml: boxes[0].centre must be a list of 3 numbers [x, y, z]"));
  EXPECT_EQ(key.exit_code, 1);
  EXPECT_THAT(key.output, HasSubstr("typo.yaml: boxs is not a known key (known: boxes, spheres"));

  const CliRun both =
      runCli("plan-joints --start " + kLeft + " --goal-joints " + kFront + " --goal-position \"0 0 1\"", true);
  EXPECT_EQ(both.exit_code, 1);
  EXPECT_THAT(both.output, HasSubstr("give either --goal-joints, or --goal-position with --goal-rotation"));
  const CliRun short_start = runCli("plan-joints --start \"0 0 0\" --goal-joints " + kFront, true);
  EXPECT_EQ(short_start.exit_code, 1);
  EXPECT_THAT(short_start.output, HasSubstr("--start: expected 6 numbers"));
  const CliRun lonely =
      runCli("plan-joints --start " + kLeft + " --goal-joints " + kFront + " --other-arm-joints " + kFront, true);
  EXPECT_EQ(lonely.exit_code, 1);
  EXPECT_THAT(lonely.output, HasSubstr("--other-arm-joints and --other-arm-base go together"));
  const CliRun help = runCli("plan-joints --help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.output, HasSubstr("--other-arm-joints"));
}

}  // namespace
