// coharvest_launch's plan of children and its run report, from plain values (no processes,
// no DDS): what each child is told, and the figures the report derives from ground truth.
#include <algorithm>
#include <filesystem>
#include <fstream>

#include <Eigen/Core>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "coharvest/core/errors.hpp"
#include "launch_plan.hpp"
#include "run_report.hpp"

namespace coharvest::apps::launch {
namespace {

namespace fs = std::filesystem;

class LaunchPlanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("coharvest_launch_plan_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "bin");
    fs::create_directories(dir_ / "config");
    for (const char* name : {"coharvest_sim", "coharvest_arm", "coharvest_coordinator", "coharvest_record"}) {
      std::ofstream(dir_ / "bin" / name) << "";
    }
    for (const char* name : {"grasp_arm.yaml", "search_arm.yaml"}) std::ofstream(dir_ / "config" / name) << "";
    options_.scene = "scene.yaml";
    options_.report_dir = dir_ / "run";
    options_.bin_dir = dir_ / "bin";
    options_.config_dir = dir_ / "config";
    options_.rtf = 2.5;
  }
  void TearDown() override { fs::remove_all(dir_); }

  static const ChildSpec& find(const std::vector<ChildSpec>& children, const std::string& name) {
    for (const ChildSpec& c : children) {
      if (c.name == name) return c;
    }
    throw std::runtime_error("no child " + name);
  }
  static std::string after(const ChildSpec& child, const std::string& flag) {
    for (std::size_t i = 0; i + 1 < child.argv.size(); ++i) {
      if (child.argv[i] == flag) return child.argv[i + 1];
    }
    return "(missing)";
  }

  fs::path dir_;
  LaunchOptions options_;
};

TEST(LaunchDomain, DerivedDomainsAreValidNonZeroAndDifferForNeighbouringPids) {
  for (long pid : {1L, 231L, 232L, 4194304L, 12345L}) {
    const int d = domainForPid(pid);
    EXPECT_GE(d, 1);
    EXPECT_LE(d, 232);
  }
  EXPECT_NE(domainForPid(1000), domainForPid(1001));
}

TEST_F(LaunchPlanTest, EveryChildGetsTheSceneAndTheDomain) {
  options_.seed = 7;
  const std::vector<ChildSpec> children = planChildren(options_, 42);
  ASSERT_EQ(children.size(), 4U);
  EXPECT_EQ(children[0].name, "sim");
  EXPECT_EQ(children[3].name, "coordinator");
  for (const ChildSpec& c : children) {
    EXPECT_EQ(after(c, "--domain"), "42") << c.name;
    EXPECT_EQ(after(c, "--scene"), "scene.yaml") << c.name;
    EXPECT_EQ(c.log, options_.report_dir / "logs" / (c.name + ".log"));
    EXPECT_EQ(c.ends_run, c.name == "coordinator") << c.name;
  }
  const ChildSpec& sim = find(children, "sim");
  EXPECT_EQ(sim.argv[0], (dir_ / "bin" / "coharvest_sim").string());
  EXPECT_EQ(after(sim, "--seed"), "7");
  EXPECT_EQ(after(sim, "--rtf"), "2.5");
  const ChildSpec& grasp = find(children, "grasp_arm");
  EXPECT_EQ(after(grasp, "--role"), "grasp");
  EXPECT_EQ(after(grasp, "--config"), (dir_ / "config" / "grasp_arm.yaml").string());
  EXPECT_EQ(after(find(children, "search_arm"), "--role"), "search");
  // The Search arm draws its In-Image RRT-Connect attempts into the report; the Grasp arm makes none.
  EXPECT_EQ(after(find(children, "search_arm"), "--connect-pictures"), (options_.report_dir / "connect").string());
  EXPECT_EQ(std::find(grasp.argv.begin(), grasp.argv.end(), "--connect-pictures"), grasp.argv.end());
  const ChildSpec& coordinator = find(children, "coordinator");
  EXPECT_EQ(after(coordinator, "--journal"), (options_.report_dir / "coordinator.journal").string());
  EXPECT_EQ(after(coordinator, "--report-graph"), options_.report_dir.string());
  // Deadlines in sim time from the first command on, also after a restart (see coordinator main.cpp).
  EXPECT_NE(std::find(coordinator.argv.begin(), coordinator.argv.end(), "--sim-time"), coordinator.argv.end());
}

TEST_F(LaunchPlanTest, AnArmConfigNamedForTheSceneIsPreferredOverTheGeneralOne) {
  std::ofstream(dir_ / "config" / "grasp_arm_scene.yaml") << "";  // options_.scene is scene.yaml
  const std::vector<ChildSpec> children = planChildren(options_, 3);
  EXPECT_EQ(after(find(children, "grasp_arm"), "--config"), (dir_ / "config" / "grasp_arm_scene.yaml").string());
  // The Search arm has none for this scene: the general one.
  EXPECT_EQ(after(find(children, "search_arm"), "--config"), (dir_ / "config" / "search_arm.yaml").string());
}

TEST_F(LaunchPlanTest, RecorderStartsFirstAndSeedIsOptional) {
  options_.record = true;
  const std::vector<ChildSpec> children = planChildren(options_, 3);
  ASSERT_EQ(children.size(), 5U);
  EXPECT_EQ(children[0].name, "recorder");
  EXPECT_EQ(after(children[0], "--out"), (options_.report_dir / "run.lcm").string());
  EXPECT_EQ(after(find(children, "sim"), "--seed"), "(missing)");
}

TEST_F(LaunchPlanTest, SimArgsAreAppendedToTheSimulatorOnlyInOrder) {
  options_.sim_args = {"--drop-frames", "0.3", "--depth-holes-on-apples", "1"};
  const std::vector<ChildSpec> children = planChildren(options_, 5);
  const ChildSpec& sim = find(children, "sim");
  ASSERT_GE(sim.argv.size(), 4U);
  const std::vector<std::string> tail(sim.argv.end() - 4, sim.argv.end());
  EXPECT_EQ(tail, options_.sim_args);
  EXPECT_EQ(after(sim, "--domain"), "5");  // the launcher's own flags are still there
  for (const ChildSpec& c : children) {
    if (c.name == "sim") continue;
    EXPECT_EQ(std::find(c.argv.begin(), c.argv.end(), "--drop-frames"), c.argv.end()) << c.name;
  }
}

TEST_F(LaunchPlanTest, MissingBinaryOrConfigIsNamed) {
  fs::remove(dir_ / "bin" / "coharvest_arm");
  try {
    (void)planChildren(options_, 3);
    FAIL() << "expected an InputError";
  } catch (const core::InputError& error) {
    EXPECT_NE(std::string(error.what()).find((dir_ / "bin" / "coharvest_arm").string()), std::string::npos);
    EXPECT_NE(std::string(error.what()).find("--bin-dir"), std::string::npos);
  }
  std::ofstream(dir_ / "bin" / "coharvest_arm") << "";
  fs::remove(dir_ / "config" / "search_arm.yaml");
  EXPECT_THROW((void)planChildren(options_, 3), core::InputError);
}

m::Time at(double s) {
  m::Time t;
  t.sec(static_cast<std::int32_t>(s));
  t.nanosec(static_cast<std::uint32_t>((s - static_cast<std::int32_t>(s)) * 1e9));
  return t;
}

m::SimGroundTruth truth(double time_s, const std::vector<std::tuple<std::uint64_t, bool, bool, m::AppleTruthState>>& apples) {
  m::SimGroundTruth g;
  g.stamp(at(time_s));
  for (const auto& [id, reachable, in_bin, state] : apples) {
    m::GroundTruthApple a;
    a.id(id);
    a.diameter(0.08);
    a.reachable_by_grasp_arm(reachable);
    a.in_bin(in_bin);
    a.state(state);
    a.picked(state != m::APPLE_TRUTH_STATE_HANGING);
    g.apples().push_back(a);
  }
  return g;
}

m::FsmState fsm(double time_s, const std::string& state) {
  m::FsmState s;
  s.stamp(at(time_s));
  s.state(state);
  return s;
}

TEST(RunMonitor, CountsPicksCyclesDropsAndFalsePicksFromTheBus) {
  RunMonitor monitor;
  constexpr auto kH = m::APPLE_TRUTH_STATE_HANGING;
  constexpr auto kD = m::APPLE_TRUTH_STATE_DROPPED;
  monitor.onFsmState(fsm(2.0, "grasp:SCANNING"));
  monitor.onFsmState(fsm(2.0, "search:SCANNING"));
  monitor.onGroundTruth(truth(3.0, {{1, true, false, kH}, {2, true, false, kH}, {3, false, false, kH}}));
  EXPECT_EQ(monitor.applesTotal(), 3);
  EXPECT_EQ(monitor.applesReachable(), 2);
  EXPECT_EQ(monitor.applesPicked(), 0);
  monitor.onGroundTruth(truth(8.0, {{1, true, true, kD}, {2, true, false, kH}, {3, false, false, kH}}));
  monitor.onGroundTruth(truth(8.2, {{1, true, true, kD}, {2, true, false, kH}, {3, false, false, kH}}));
  monitor.onGroundTruth(truth(13.0, {{1, true, true, kD}, {2, true, true, kD}, {3, false, false, kD}}));
  EXPECT_EQ(monitor.applesPicked(), 2);
  EXPECT_EQ(monitor.applesDropped(), 1);  // apple 3 fell, not into the bin
  ASSERT_EQ(monitor.cycleTimes().size(), 2U);
  EXPECT_NEAR(monitor.cycleTimes()[0], 6.0, 1e-9);  // from the coordinator's first state
  EXPECT_NEAR(monitor.cycleTimes()[1], 5.0, 1e-9);

  m::ArmCommand grasp;
  grasp.command_id(9);
  grasp.type(m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP);
  monitor.onGraspCommand(grasp);
  m::ArmStatus done;
  done.active_command_id(9);
  done.result(m::COMMAND_RESULT_SUCCEEDED);
  done.holding_apple(false);
  monitor.onGraspStatus(done);
  monitor.onGraspStatus(done);  // repeated status: one grasp, one false pick
  EXPECT_EQ(monitor.falsePicks(), 1);

  monitor.onFsmState(fsm(4.0, "grasp:APPROACHING"));
  EXPECT_EQ(monitor.currentStates(), "grasp:APPROACHING search:SCANNING");
  ASSERT_EQ(monitor.timeline().size(), 3U);

  RunMonitor::Meta meta;
  meta.scene = "s.yaml";
  meta.exit_reason = "finished";
  meta.wall_time_s = 5.5;
  const nlohmann::ordered_json j = monitor.toJson(meta);
  for (const char* key : {"scene", "seed", "apples_total", "apples_reachable", "apples_picked", "apples_dropped",
                          "false_picks", "cycle_times_s", "mean_cycle_s", "sim_time_s", "wall_time_s", "collisions",
                          "exit_reason"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_NEAR(j["mean_cycle_s"].get<double>(), 5.5, 1e-9);
  EXPECT_NEAR(j["sim_time_s"].get<double>(), 13.0, 1e-9);
  EXPECT_EQ(j["apples_picked"].get<int>(), 2);
}

TEST(RunMonitor, AnAppleTheSimCountsUnreachableIsInTheBinButNotInThePickRate) {
  RunMonitor monitor;
  constexpr auto kH = m::APPLE_TRUTH_STATE_HANGING;
  constexpr auto kD = m::APPLE_TRUTH_STATE_DROPPED;
  monitor.onFsmState(fsm(1.0, "grasp:SCANNING"));
  monitor.onGroundTruth(truth(2.0, {{1, true, false, kH}, {2, true, false, kH}, {3, false, false, kH}}));
  monitor.onGroundTruth(truth(9.0, {{1, true, true, kD}, {2, true, false, kH}, {3, false, true, kD}}));
  EXPECT_EQ(monitor.applesPicked(), 2);
  EXPECT_EQ(monitor.reachableApplesPicked(), 1);
  const nlohmann::ordered_json j = monitor.toJson(RunMonitor::Meta{});
  EXPECT_EQ(j["apples_picked"].get<int>(), 2);
  EXPECT_EQ(j["apples_picked_reachable"].get<int>(), 1);
  EXPECT_NEAR(j["pick_rate_of_reachable"].get<double>(), 0.5, 1e-9) << "1 of the 2 reachable apples, not 2 of 2";
  EXPECT_NE(monitor.progressLine(10.0).find("picked 1/2 reachable +1 other(s)"), std::string::npos) << monitor.progressLine(10.0);
}

TEST(RunReport, TimelinePngAndHtmlAreWritten) {
  const fs::path dir = fs::temp_directory_path() / "coharvest_launch_report_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::vector<FsmSegment> timeline{{"grasp", "SCANNING", 0.0}, {"search", "SCANNING", 0.0},
                                         {"grasp", "APPROACHING", 4.0}, {"grasp", "FINISHED", 9.0}};
  writeTimelinePng(timeline, 10.0, dir / "timeline.png");
  const cv::Mat image = cv::imread((dir / "timeline.png").string());
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 1000);
  nlohmann::ordered_json report;
  report["scene"] = "paper <two> apples";
  report["apples_picked"] = 2;
  writeReportHtml(report, dir);
  std::ifstream in(dir / "report.html");
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(html.find("apples_picked"), std::string::npos);
  EXPECT_NE(html.find("paper &lt;two&gt; apples"), std::string::npos);
  EXPECT_NE(html.find("<img src=\"timeline.png\""), std::string::npos);
  EXPECT_EQ(html.find("graph.png"), std::string::npos);  // not there, not linked
  EXPECT_EQ(html.find("In-Image RRT-Connect"), std::string::npos);  // no connect pictures, no section

  // Connect pictures are shown in the order the Search arm made them (request 9 before 10).
  fs::create_directories(dir / "connect");
  for (const char* name : {"connect_10_1.png", "connect_9_2.png", "connect_9_1.png"}) {
    cv::imwrite((dir / "connect" / name).string(), image);
  }
  writeReportHtml(report, dir);
  std::ifstream again(dir / "report.html");
  const std::string with((std::istreambuf_iterator<char>(again)), std::istreambuf_iterator<char>());
  const std::size_t first = with.find("<img src=\"connect/connect_9_1.png\"");
  const std::size_t second = with.find("<img src=\"connect/connect_9_2.png\"");
  const std::size_t third = with.find("<img src=\"connect/connect_10_1.png\"");
  ASSERT_NE(first, std::string::npos) << with;
  ASSERT_NE(second, std::string::npos);
  ASSERT_NE(third, std::string::npos);
  EXPECT_LT(first, second);
  EXPECT_LT(second, third);
  fs::remove_all(dir);
}

m::GroundTruthApple hanging(std::uint64_t id, double x, double y, double z, bool reachable,
                            m::AppleTruthState state = m::APPLE_TRUTH_STATE_HANGING) {
  m::GroundTruthApple a;
  a.id(id);
  a.position().x(x);
  a.position().y(y);
  a.position().z(z);
  a.diameter(0.08);
  a.reachable_by_grasp_arm(reachable);
  a.state(state);
  a.picked(state != m::APPLE_TRUTH_STATE_HANGING);
  return a;
}

m::SimClock clockAt(double s) {
  m::SimClock c;
  c.stamp(at(s));
  return c;
}

m::AppleObservations observed(m::ArmRole arm, double stamp_s, const std::vector<Eigen::Vector3d>& apples) {
  m::AppleObservations o;
  o.stamp(at(stamp_s));
  o.observing_arm(arm);
  for (const Eigen::Vector3d& p : apples) {
    m::AppleObservation a;
    a.position().x(p.x());
    a.position().y(p.y());
    a.position().z(p.z());
    a.diameter(0.08);
    o.apples().push_back(a);
  }
  return o;
}

TEST(RunMonitor, DetectionPrecisionRecallAndLocalizationErrorAgainstGroundTruth) {
  RunMonitor monitor;
  monitor.onFsmState(fsm(0.0, "grasp:SCANNING"));
  m::SimGroundTruth g;
  g.stamp(at(1.0));
  g.apples().push_back(hanging(1, 1.0, 0.0, 1.0, true));
  g.apples().push_back(hanging(2, 2.0, 0.0, 1.0, true));
  g.apples().push_back(hanging(3, 3.0, 0.0, 1.0, false));
  monitor.onGroundTruth(g);
  monitor.onClock(clockAt(2.0));
  monitor.onObservations(observed(m::ARM_ROLE_GRASP, 1.9, {{1.01, 0.0, 1.0}, {5.0, 5.0, 5.0}}));
  monitor.onObservations(observed(m::ARM_ROLE_SEARCH, 1.5, {{2.0, 0.03, 1.0}, {3.0, 0.0, 1.02}}));
  // Apple 1 is grasped and moves with the cup: it is still judged where it hung.
  g.stamp(at(3.0));
  g.apples()[0] = hanging(1, 0.0, 0.0, 0.0, true, m::APPLE_TRUTH_STATE_GRASPED);
  monitor.onGroundTruth(g);
  monitor.onClock(clockAt(4.0));
  monitor.onObservations(observed(m::ARM_ROLE_GRASP, 3.7, {{1.0, 0.0, 1.0}}));
  // Just outside the match radius: a false positive.
  monitor.onObservations(observed(m::ARM_ROLE_GRASP, 3.8, {{2.0, 0.0, 1.0 + kDetectionMatchRadiusM + 0.001}}));
  monitor.onFsmState(fsm(4.0, "grasp:APPROACHING"));

  const nlohmann::ordered_json j = monitor.toJson({});
  EXPECT_EQ(j["observations_total"].get<int>(), 6);
  EXPECT_EQ(j["observations_true_positive"].get<int>(), 4);
  EXPECT_NEAR(j["detection_precision"].get<double>(), 4.0 / 6.0, 1e-12);
  EXPECT_EQ(j["apples_observed"].get<int>(), 3);
  EXPECT_EQ(j["apples_reachable_observed"].get<int>(), 2) << "apple 3 is not reachable";
  EXPECT_NEAR(j["detection_recall_of_reachable"].get<double>(), 1.0, 1e-12);
  // Errors 0, 0.01, 0.02, 0.03: nearest-rank p50 is the 2nd, p90 the 4th.
  EXPECT_NEAR(j["localization_error_p50_m"].get<double>(), 0.01, 1e-9);
  EXPECT_NEAR(j["localization_error_p90_m"].get<double>(), 0.03, 1e-9);
  EXPECT_NEAR(j["localization_error_max_m"].get<double>(), 0.03, 1e-9);
  EXPECT_EQ(j["detection_per_arm"]["grasp"]["observations"].get<int>(), 4);
  EXPECT_EQ(j["detection_per_arm"]["grasp"]["true_positive"].get<int>(), 2);
  EXPECT_NEAR(j["detection_per_arm"]["search"]["recall_of_reachable"].get<double>(), 0.5, 1e-12);
  const auto& latency = j["perception_latency_sim_s"]["frame_to_observations_received_grasp"];
  EXPECT_EQ(latency["count"].get<int>(), 3);
  EXPECT_NEAR(latency["max"].get<double>(), 0.3, 1e-6);
  EXPECT_NEAR(j["perception_latency_sim_s"]["frame_to_observations_received_search"]["p50"].get<double>(), 0.5, 1e-6);
  EXPECT_NEAR(j["fsm_state_durations_sim_s"]["grasp:SCANNING"]["max"].get<double>(), 4.0, 1e-9);
  EXPECT_FALSE(j["fsm_state_durations_sim_s"].contains("grasp:APPROACHING")) << "still open: no duration yet";
}

TEST(RunMonitor, NoObservationsGiveNullRatesNotNaN) {
  RunMonitor monitor;
  const nlohmann::ordered_json j = monitor.toJson({});
  EXPECT_TRUE(j["detection_precision"].is_null());
  EXPECT_TRUE(j["detection_recall_of_reachable"].is_null());
  EXPECT_TRUE(j["localization_error_p50_m"].is_null());
  EXPECT_EQ(j["camera_snapshots"].size(), 0U);
}

m::RgbdFrame frameOf(std::uint64_t sequence, double stamp_s) {
  m::RgbdFrame f;
  f.stamp(at(stamp_s));
  f.sequence_number(sequence);
  f.width(160);
  f.height(120);
  f.bgr8().assign(160U * 120U * 3U, static_cast<std::uint8_t>(sequence * 10U));
  return f;
}

m::Detections boxesFor(std::uint64_t sequence) {
  m::Detections d;
  d.frame_sequence(sequence);
  d.image_width(160);
  d.image_height(120);
  m::Detection box;
  box.x_min(20);
  box.y_min(30);
  box.x_max(60);
  box.y_max(80);
  box.score(0.9F);
  d.detections().push_back(box);
  return d;
}

TEST(RunMonitor, CameraSnapshotsAtScanAndApproachStartsWithBoxesDrawn) {
  const fs::path dir = fs::temp_directory_path() / "coharvest_launch_snapshot_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  RunMonitor monitor;
  monitor.enableSnapshots(dir, 2);
  monitor.onFrame("grasp", frameOf(4, 0.5));
  monitor.onDetections("grasp", boxesFor(4));
  EXPECT_TRUE(monitor.snapshots().empty()) << "no key moment yet";
  monitor.onFsmState(fsm(1.0, "grasp:SCANNING"));
  monitor.onFrame("grasp", frameOf(5, 1.1));
  monitor.onDetections("grasp", boxesFor(5));
  ASSERT_EQ(monitor.snapshots().size(), 1U);
  EXPECT_EQ(monitor.snapshots()[0].moment, "scan_start");
  monitor.onFrame("grasp", frameOf(6, 1.2));
  monitor.onDetections("grasp", boxesFor(6));
  EXPECT_EQ(monitor.snapshots().size(), 1U) << "one picture per moment";
  // Detections may arrive before their frame.
  monitor.onFsmState(fsm(2.0, "grasp:APPROACHING"));
  monitor.onDetections("grasp", boxesFor(7));
  monitor.onFrame("grasp", frameOf(7, 2.1));
  ASSERT_EQ(monitor.snapshots().size(), 2U);
  EXPECT_EQ(monitor.snapshots()[1].moment, "approach_start");
  monitor.onFsmState(fsm(3.0, "search:SCANNING"));
  monitor.onFrame("search", frameOf(8, 3.1));
  monitor.onDetections("search", boxesFor(8));
  EXPECT_EQ(monitor.snapshots().size(), 2U) << "at most the configured number";

  const cv::Mat image = cv::imread((dir / monitor.snapshots()[0].file).string());
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 160);
  const cv::Vec3b edge = image.at<cv::Vec3b>(55, 20);  // on the box's left edge
  const cv::Vec3b inside = image.at<cv::Vec3b>(55, 40);
  EXPECT_NE(edge, inside) << "the detection box is drawn";
  EXPECT_EQ(inside, cv::Vec3b(50, 50, 50)) << "the frame itself is kept";

  const nlohmann::ordered_json j = monitor.toJson({});
  ASSERT_EQ(j["camera_snapshots"].size(), 2U);
  writeReportHtml(j, dir);
  std::ifstream in(dir / "report.html");
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(html.find("<img src=\"" + monitor.snapshots()[1].file + "\""), std::string::npos);
  fs::remove_all(dir);
}

TEST(RunReport, SummaryGivesTheHarvestFiguresTheEndAndWhereTheReportIs) {
  RunMonitor monitor;
  monitor.onClock(clockAt(0.0));
  monitor.onGroundTruth([] {
    m::SimGroundTruth truth;
    truth.apples().push_back(hanging(1, 0.1, 0.0, 1.5, true));
    truth.apples().push_back(hanging(2, 0.2, 0.0, 1.5, true));
    truth.apples().push_back(hanging(3, 0.3, 0.0, 1.5, false));
    return truth;
  }());
  monitor.onClock(clockAt(40.0));
  m::SimGroundTruth later;
  later.stamp(at(40.0));
  later.apples().push_back(hanging(1, 0.1, 0.0, 1.5, true, m::APPLE_TRUTH_STATE_PICKED));
  later.apples().back().in_bin(true);
  later.apples().push_back(hanging(2, 0.2, 0.0, 1.5, true));
  later.apples().push_back(hanging(3, 0.3, 0.0, 1.5, false));
  later.grasp_collisions(1);
  monitor.onGroundTruth(later);
  RunMonitor::Meta meta;
  meta.wall_time_s = 80.0;
  meta.exit_reason = "timeout";
  meta.crashes = {"grasp_arm: killed by signal 9 (Killed)"};
  const std::string summary = runSummary(monitor.toJson(meta), "/runs/r1");
  EXPECT_NE(summary.find("1 picked of 2 reachable (50 %), 1 in the bin, 3 on the tree"), std::string::npos) << summary;
  EXPECT_NE(summary.find("collisions: 1 (Search arm 0, Grasp arm 1)"), std::string::npos) << summary;
  EXPECT_NE(summary.find("sim 40.0 s, wall 80.0 s (real-time factor 0.50)"), std::string::npos) << summary;
  EXPECT_NE(summary.find("timeout: the sim-time limit"), std::string::npos) << summary;
  EXPECT_NE(summary.find("grasp_arm: killed by signal 9"), std::string::npos) << summary;
  EXPECT_NE(summary.find("/runs/r1/report.html"), std::string::npos) << summary;
  EXPECT_NE(summary.find("mean cycle 40.0 s per apple"), std::string::npos) << summary;
  // A figure the report does not have (no coordinator summary here) is not shown as 0.
  EXPECT_NE(summary.find("? via the Search arm's path"), std::string::npos) << summary;
}

}  // namespace
}  // namespace coharvest::apps::launch
