// `coharvest detect`, `localize` and `eval-detector` end to end, on a synthetic frame and a
// one-cell Darknet model built here, so the expected boxes and positions are known.
#include <array>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "darknet_test_support.hpp"
#include "command_runner.hpp"
#include "synthetic_apple_scene.hpp"

namespace coharvest::perception {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

using CliRun = coharvest::test_support::CommandResult;

CliRun run(const std::string& arguments) {
  return coharvest::test_support::runCommand(std::string(COHARVEST_CLI) + " " + arguments + " 2>&1");
}

class PerceptionCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test_support::scratchDirectory();
    // One cell, anchor 8x8 of a 32x32 input: on a 640x480 image (scale 0.05, 4 px of padding on
    // top) the box is x 240..400, y 160..320, score sigmoid(4)^2.
    cfg_ = dir_ / "apple.cfg";
    test_support::writeText(cfg_,
                            "[net]\nwidth=32\nheight=32\nchannels=3\n\n"
                            "[convolutional]\nfilters=6\nsize=32\nstride=32\nactivation=linear\n\n"
                            "[yolo]\nmask=0\nanchors=8,8\nclasses=1\nnum=1\nthresh=0\nnms_threshold=0\n");
    writeDarknetWeights(dir_ / "apple.weights", test_support::defaultHeader(),
                        test_support::oneCellWeights(4.0F, 4.0F));
    // An apple whose silhouette fills that box: R = d sin(half-angle of 80 px at f = 615).
    const core::D435CameraModel camera = core::D435CameraModel::color640x480();
    scene_.diameter_m = 0.075;
    scene_.centre_camera = Eigen::Vector3d(0.0, 0.0, 0.0375 / std::sin(std::atan(80.0 / 615.0)));
    const test_support::RenderedApple rendered = test_support::renderApple(scene_, camera);
    frame_ = dir_ / "frame";
    fs::create_directories(frame_);
    cv::imwrite((frame_ / "color.png").string(), rendered.bgr);
    cv::imwrite((frame_ / "depth.png").string(), rendered.depth);
    // Camera 1 m above the world origin, looking down (optical z = -world z).
    test_support::writeText(frame_ / "camera.json",
                            R"({"width": 640, "height": 480, "fx": 615, "fy": 615, "cx": 320, "cy": 240,
                                "world_T_camera": [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 1], [0, 0, 0, 1]]})");
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path dir_;
  fs::path cfg_;
  fs::path frame_;
  test_support::AppleScene scene_;
};

TEST_F(PerceptionCli, DetectPrintsBoxesAsJsonAndDraws) {
  const CliRun r = run("detect --model " + cfg_.string() + " --json --draw " + (dir_ / "drawn.png").string() + " " +
                       (frame_ / "color.png").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json out = nlohmann::json::parse(r.output);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(out[0]["image"], (frame_ / "color.png").string());
  ASSERT_EQ(out[0]["boxes"].size(), 1U);
  const nlohmann::json& box = out[0]["boxes"][0];
  EXPECT_NEAR(box[0].get<double>(), 240.0, 0.05);
  EXPECT_NEAR(box[1].get<double>(), 160.0, 0.05);
  EXPECT_NEAR(box[2].get<double>(), 400.0, 0.05);
  EXPECT_NEAR(box[3].get<double>(), 320.0, 0.05);
  EXPECT_NEAR(box[4].get<double>(), 0.9820 * 0.9820, 2e-3);
  EXPECT_FALSE(cv::imread((dir_ / "drawn.png").string()).empty());
}

TEST_F(PerceptionCli, LocalizeReportsTheAppleInTheWorld) {
  const CliRun r = run("localize --frame " + frame_.string() + " --model " + cfg_.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json out = nlohmann::json::parse(r.output);
  ASSERT_EQ(out.size(), 1U);
  ASSERT_EQ(out[0]["apples"].size(), 1U);
  const nlohmann::json& apple = out[0]["apples"][0];
  EXPECT_EQ(apple["method"], "depth");
  // World = camera (x, -y, 1 - z).
  const Eigen::Vector3d truth(scene_.centre_camera.x(), -scene_.centre_camera.y(), 1.0 - scene_.centre_camera.z());
  const Eigen::Vector3d position(apple["position"][0].get<double>(), apple["position"][1].get<double>(),
                                 apple["position"][2].get<double>());
  EXPECT_LT((position - truth).norm(), 0.01) << r.output;
  EXPECT_NEAR(apple["diameter"].get<double>(), 0.075, 0.005);
}

TEST_F(PerceptionCli, LocalizeReadsTheSimulatorsDatasetFormat) {
  // coharvest_sim --render-dataset: frames listed under "images", poses as camera_pose_world.
  const fs::path dataset = dir_ / "dataset";
  fs::create_directories(dataset / "images");
  fs::create_directories(dataset / "depth");
  fs::copy_file(frame_ / "color.png", dataset / "images" / "000000.png");
  fs::copy_file(frame_ / "depth.png", dataset / "depth" / "000000.png");
  // The same camera as camera.json (1 m up, looking down): a half turn about world x.
  test_support::writeText(dataset / "cameras.json",
                          R"({"frame": "world: z up", "images": [{"image": "images/000000.png", "depth": "depth/000000.png",
                               "width": 640, "height": 480, "fx": 615, "fy": 615, "cx": 320, "cy": 240,
                               "camera_pose_world": {"position": [0, 0, 1], "quaternion_xyzw": [1, 0, 0, 0]}}]})");
  const CliRun r = run("localize --frame " + dataset.string() + " --model " + cfg_.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json out = nlohmann::json::parse(r.output);
  ASSERT_EQ(out.size(), 1U);
  ASSERT_EQ(out[0]["apples"].size(), 1U);
  const nlohmann::json& apple = out[0]["apples"][0];
  EXPECT_EQ(apple["method"], "depth");
  EXPECT_EQ(apple["pinhole_reason"], "none");
  EXPECT_NEAR(apple["position"][2].get<double>(), 1.0 - scene_.centre_camera.z(), 0.01) << r.output;
}

TEST_F(PerceptionCli, EvalDetectorScoresAgainstLabels) {
  fs::create_directories(dir_ / "images");
  fs::create_directories(dir_ / "labels");
  fs::copy_file(frame_ / "color.png", dir_ / "images" / "a.png");
  // The detector's box exactly, and one apple it misses on a second image.
  test_support::writeText(dir_ / "labels" / "a.txt", "0 0.5 0.5 0.25 0.3333333\n");
  fs::copy_file(frame_ / "color.png", dir_ / "images" / "b.png");
  test_support::writeText(dir_ / "labels" / "b.txt", "0 0.5 0.5 0.25 0.3333333\n0 0.1 0.1 0.05 0.05\n");
  const CliRun r = run("eval-detector --model " + cfg_.string() + " --images " + (dir_ / "images").string() +
                       " --labels " + (dir_ / "labels").string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json m = nlohmann::json::parse(r.output);
  EXPECT_EQ(m["images"], 2);
  EXPECT_EQ(m["ground_truth"], 3);
  EXPECT_EQ(m["true_positives"], 2);
  EXPECT_DOUBLE_EQ(m["precision"].get<double>(), 1.0);
  EXPECT_NEAR(m["recall"].get<double>(), 2.0 / 3.0, 1e-9);
  EXPECT_NEAR(m["map50"].get<double>(), 2.0 / 3.0, 1e-9);
  EXPECT_GT(m["mean_iou"].get<double>(), 0.99);
  EXPECT_GT(m["fps"].get<double>(), 0.0);
}

TEST_F(PerceptionCli, EvalWoodMapCountsVoxelsByTheTrueWoodAndTellsTheTwig) {
  // Leaves at 0.8 m, a twig 10 px wide (8 mm at 0.5 m, f 600) and a branch 40 px wide (33 mm);
  // the true tree holds both as vertical capsules just behind the surfaces seen.
  cv::Mat bgr(480, 640, CV_8UC3, cv::Scalar(44, 101, 60));
  cv::Mat depth(480, 640, CV_16UC1, cv::Scalar(800));
  const auto strip = [&](int first, int width) {
    bgr.colRange(first, first + width).setTo(cv::Scalar(66, 77, 89));
    depth.colRange(first, first + width).setTo(cv::Scalar(500));
  };
  strip(100, 10);
  strip(250, 40);
  const fs::path dataset = dir_ / "wood";
  fs::create_directories(dataset / "images");
  fs::create_directories(dataset / "depth");
  cv::imwrite((dataset / "images" / "000000.png").string(), bgr);
  cv::imwrite((dataset / "depth" / "000000.png").string(), depth);
  test_support::writeText(dataset / "cameras.json",
                          R"({"images": [{"image": "images/000000.png", "depth": "depth/000000.png",
                               "width": 640, "height": 480, "fx": 600, "fy": 600, "cx": 320, "cy": 240,
                               "world_T_camera": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}]})");
  const auto x = [](double u) { return (u - 320.0) / 600.0 * 0.5; };
  std::ostringstream tree;
  tree << R"({"wood": [{"a": [)" << x(105) << ", -0.3, 0.504], \"b\": [" << x(105) << R"(, 0.3, 0.504], "radius": 0.004},)"
       << R"({"a": [)" << x(270) << ", -0.3, 0.517], \"b\": [" << x(270) << R"(, 0.3, 0.517], "radius": 0.017}], "apples": []})";
  test_support::writeText(dir_ / "tree.json", tree.str());
  const CliRun r = run("eval-wood-map --frames " + dataset.string() + " --tree " + (dir_ / "tree.json").string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json out = nlohmann::json::parse(r.output);
  EXPECT_EQ(out["frames"], 1);
  std::map<std::string, std::pair<int, int>> by;
  for (const nlohmann::json& row : out["by_truth"]) by[row["truth"]] = {row["voxels"].get<int>(), row["called_twig"].get<int>()};
  ASSERT_EQ(by.size(), 5U) << r.output;
  const std::pair<int, int> twig = by["r <= 6 mm (fruiting twigs)"];
  const std::pair<int, int> branch = by["r 10-20 mm"];
  EXPECT_GT(twig.first, 20) << r.output;
  EXPECT_EQ(twig.second, twig.first) << r.output;
  EXPECT_GT(branch.first, 60) << r.output;
  EXPECT_EQ(branch.second, 0) << r.output;
  EXPECT_EQ(by["no wood within 3 cm"].first, 0) << r.output;
  EXPECT_EQ(twig.first + branch.first, out["voxels"].get<int>()) << r.output;
  // Without the twig's capsule its voxels are wood nowhere near the truth.
  test_support::writeText(dir_ / "branch_only.json",
                          R"({"wood": [{"a": [)" + std::to_string(x(270)) + ", -0.3, 0.517], \"b\": [" + std::to_string(x(270)) +
                              R"(, 0.3, 0.517], "radius": 0.017}]})");
  const CliRun only = run("eval-wood-map --frames " + dataset.string() + " --tree " + (dir_ / "branch_only.json").string() + " --json");
  ASSERT_EQ(only.exit_code, 0) << only.output;
  EXPECT_EQ(nlohmann::json::parse(only.output)["by_truth"][4]["voxels"].get<int>(), twig.first) << only.output;
  // A missing or wrong tree file is named.
  const CliRun missing = run("eval-wood-map --frames " + dataset.string() + " --tree " + (dir_ / "none.json").string());
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_THAT(missing.output, HasSubstr("none.json' (write one with coharvest_sim --dump-tree FILE)"));
  test_support::writeText(dir_ / "bad.json", R"({"wood": [{"a": [0, 0], "b": [0, 0, 1], "radius": 0.01}]})");
  const CliRun bad = run("eval-wood-map --frames " + dataset.string() + " --tree " + (dir_ / "bad.json").string());
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.output, HasSubstr("wood[0] needs a and b (3 numbers each, m) and radius (m)"));
}

TEST_F(PerceptionCli, BadModelsAndFramesAreExitCodeOneWithTheirNames) {
  const CliRun missing = run("detect --model " + (dir_ / "nope.cfg").string() + " " + (frame_ / "color.png").string());
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_THAT(missing.output, HasSubstr("nope.cfg' does not exist"));
  const CliRun no_frame = run("localize --frame " + dir_.string() + " --model " + cfg_.string());
  EXPECT_EQ(no_frame.exit_code, 1);
  EXPECT_THAT(no_frame.output, HasSubstr("has neither cameras.json"));
  fs::resize_file(dir_ / "apple.weights", 1000);
  const CliRun truncated = run("detect --model " + cfg_.string() + " " + (frame_ / "color.png").string());
  EXPECT_EQ(truncated.exit_code, 1);
  EXPECT_THAT(truncated.output, HasSubstr("have 1000 bytes"));
}

}  // namespace
}  // namespace coharvest::perception
