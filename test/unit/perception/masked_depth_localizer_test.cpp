#include "coharvest/perception/masked_depth_localizer.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "coharvest/core/resource_paths.hpp"

#include "synthetic_apple_scene.hpp"

namespace coharvest::perception {
namespace {

using test_support::AppleScene;
using test_support::Lighting;
using test_support::renderApple;
using test_support::RenderedApple;
using test_support::Variety;
using ::testing::HasSubstr;

struct ErrorStats {
  std::vector<double> errors;
  std::vector<double> relative_range_errors;
  int depth_results = 0;
  int no_depth_results = 0;  ///< pinhole for want of depth (not for depth that fits no apple)

  [[nodiscard]] double quantile(double q) const {
    std::vector<double> sorted = errors;
    std::sort(sorted.begin(), sorted.end());
    const auto index = static_cast<std::size_t>(std::ceil(q * static_cast<double>(sorted.size())) - 1.0);
    return sorted[std::min(index, sorted.size() - 1)];
  }
};

// A random apple 0.4-1.0 m in front of the camera, inside the image, 65-90 mm across.
AppleScene randomScene(std::mt19937& rng, std::uint32_t seed) {
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  std::uniform_real_distribution<double> depth(0.4, 1.0);
  std::uniform_real_distribution<double> diameter(0.065, 0.09);
  std::uniform_real_distribution<double> u(90.0, 550.0);
  std::uniform_real_distribution<double> v(80.0, 400.0);
  AppleScene scene;
  const double z = depth(rng);
  scene.centre_camera = camera.backProject(u(rng), v(rng), z);
  scene.diameter_m = diameter(rng);
  scene.background_depth_m = z + 0.6 + depth(rng);
  scene.seed = seed;
  return scene;
}

ErrorStats run(const std::vector<AppleScene>& scenes, const std::optional<double>& prior_scale = std::nullopt,
               bool prior_is_nominal = false) {
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  const MaskedDepthLocalizer localizer;
  ErrorStats stats;
  for (const AppleScene& scene : scenes) {
    const RenderedApple rendered = renderApple(scene, camera);
    EXPECT_TRUE(rendered.in_view);
    const RgbdFrame frame{rendered.bgr, rendered.depth, camera, Eigen::Isometry3d::Identity()};
    std::optional<double> prior;
    if (prior_scale) {
      prior = *prior_scale * scene.diameter_m;
    }
    if (prior_is_nominal) {
      prior.reset();
    }
    const AppleLocalization result = localizer.localize(frame, rendered.box, prior);
    stats.errors.push_back((result.position_camera - scene.centre_camera).norm());
    stats.relative_range_errors.push_back(std::abs(result.position_camera.norm() - scene.centre_camera.norm()) /
                                          scene.centre_camera.norm());
    stats.depth_results += result.method == LocalizationMethod::kDepth ? 1 : 0;
    stats.no_depth_results += result.pinhole_reason == PinholeReason::kNoDepth ? 1 : 0;
  }
  return stats;
}

TEST(MaskedDepthLocalizer, NoiseFreeDepthGivesTheCentreToTheMillimetre) {
  std::mt19937 rng(11);
  std::vector<AppleScene> scenes;
  for (std::uint32_t i = 0; i < 12; ++i) {
    AppleScene scene = randomScene(rng, 100 + i);
    scene.depth_noise = false;
    scenes.push_back(scene);
  }
  const ErrorStats stats = run(scenes);
  EXPECT_EQ(stats.depth_results, 12);
  // 1 mm depth quantization and pixel-quantized boxes are all that is left. Pushing by a flat
  // radius instead of the sphere's depth behind each pixel would be 0.3 R = 10-14 mm short.
  EXPECT_LT(stats.quantile(0.5), 2.0e-3);
  EXPECT_LT(stats.quantile(1.0), 4.0e-3);
}

TEST(MaskedDepthLocalizer, MeetsTheErrorTargetsWithD435NoiseForEveryVarietyAndLighting) {
  std::mt19937 rng(2024);
  std::vector<AppleScene> scenes;
  std::uint32_t seed = 1;
  for (const Variety variety : {Variety::kRed, Variety::kYellow, Variety::kGreen}) {
    for (const Lighting lighting : {Lighting::kOvercast, Lighting::kHarsh, Lighting::kBacklit, Lighting::kDusk}) {
      for (int i = 0; i < 4; ++i) {
        AppleScene scene = randomScene(rng, seed++);
        scene.variety = variety;
        scene.lighting = lighting;
        scenes.push_back(scene);
      }
    }
  }
  const ErrorStats stats = run(scenes);
  EXPECT_EQ(stats.depth_results, static_cast<int>(scenes.size()));
  // docs/DESIGN.md: median <= 10 mm, p95 <= 25 mm at 0.4-1.0 m with D435-like noise.
  EXPECT_LE(stats.quantile(0.5), 0.010);
  EXPECT_LE(stats.quantile(0.95), 0.025);
  std::cout << "[ figures  ] depth method, " << scenes.size() << " apples: median " << 1e3 * stats.quantile(0.5)
            << " mm, p95 " << 1e3 * stats.quantile(0.95) << " mm, max " << 1e3 * stats.quantile(1.0) << " mm\n";
}

TEST(MaskedDepthLocalizer, ALeafPartlyCoveringTheAppleDoesNotPullItForward) {
  std::mt19937 rng(77);
  std::vector<AppleScene> scenes;
  std::uniform_real_distribution<double> gap(0.01, 0.06);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (std::uint32_t i = 0; i < 24; ++i) {
    AppleScene scene = randomScene(rng, 300 + i);
    scene.variety = static_cast<Variety>(i % 3);
    scene.leaf_gap_m = gap(rng);
    // From one side, hiding 15-40 % of the apple but not its centre.
    const double side = unit(rng) < 0.5 ? -1.0 : 1.0;
    scene.leaf_offset = Eigen::Vector2d(side * (1.0 + 0.2 * unit(rng)), 0.6 * (unit(rng) - 0.5));
    scene.leaf_size = Eigen::Vector2d(0.6 + 0.2 * unit(rng), 0.4 + 0.1 * unit(rng));
    scenes.push_back(scene);
  }
  const ErrorStats stats = run(scenes);
  EXPECT_EQ(stats.depth_results, 24);
  EXPECT_LE(stats.quantile(0.5), 0.010);
  EXPECT_LE(stats.quantile(0.95), 0.025);
  std::cout << "[ figures  ] with a leaf partly in front, 24 apples: median " << 1e3 * stats.quantile(0.5)
            << " mm, p95 " << 1e3 * stats.quantile(0.95) << " mm\n";
}

TEST(MaskedDepthLocalizer, ALeafHidingTheCentreGivesNoConfidentWrongDepth) {
  // The leaf covers the box centre, where the apple's colour is learned: the colour mask may take
  // the leaf for the apple. Then the flat leaf must not be reported as an apple by depth.
  std::mt19937 rng(78);
  std::vector<AppleScene> scenes;
  std::uniform_real_distribution<double> gap(0.01, 0.06);
  for (std::uint32_t i = 0; i < 12; ++i) {
    AppleScene scene = randomScene(rng, 400 + i);
    scene.variety = static_cast<Variety>(i % 3);
    scene.leaf_gap_m = gap(rng);
    scene.leaf_offset = Eigen::Vector2d(0.3, 0.0);
    scene.leaf_size = Eigen::Vector2d(1.0, 0.6);
    scenes.push_back(scene);
  }
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  const MaskedDepthLocalizer localizer;
  for (const AppleScene& scene : scenes) {
    const RenderedApple rendered = renderApple(scene, camera);
    const AppleLocalization result =
        localizer.localize(RgbdFrame{rendered.bgr, rendered.depth, camera, {}}, rendered.box);
    if (result.method == LocalizationMethod::kDepth) {
      EXPECT_LT((result.position_camera - scene.centre_camera).norm(), 0.025) << "seed " << scene.seed;
    }
  }
}

// Pinhole fallback: z = f D / w. Boxes are whole pixels, so |dw| <= 1 px on a box of w >= 40 px
// (a 65 mm apple at 1 m with f = 615 px) gives <= 2.5 % range error with the true diameter;
// the lateral error is much smaller. Bound: 3 % of the range.
TEST(MaskedDepthLocalizer, DepthHolesForceThePinholeFallbackWithinItsBound) {
  std::mt19937 rng(5);
  std::vector<AppleScene> scenes;
  for (std::uint32_t i = 0; i < 16; ++i) {
    AppleScene scene = randomScene(rng, 500 + i);
    scene.depth_hole_fraction = 0.97;  // the D435 found almost no texture on the fruit
    scenes.push_back(scene);
  }
  const ErrorStats with_prior = run(scenes, 1.0);
  EXPECT_EQ(with_prior.depth_results, 0);
  EXPECT_EQ(with_prior.no_depth_results, 16);  // holes, not a leaf: still published by the arms
  for (const double e : with_prior.relative_range_errors) {
    EXPECT_LT(e, 0.03);
  }
  // With the nominal 75 mm instead, the range is off by about D_true / 75 mm - 1 (up to -13 %..+20 %).
  const ErrorStats nominal = run(scenes, std::nullopt, true);
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const double expected = std::abs(0.075 / scenes[i].diameter_m - 1.0);
    EXPECT_LT(std::abs(nominal.relative_range_errors[i] - expected), 0.03);
  }
  std::cout << "[ figures  ] pinhole with the true diameter, 16 apples: median " << 1e3 * with_prior.quantile(0.5)
            << " mm, max " << 1e3 * with_prior.quantile(1.0) << " mm; with the nominal 75 mm: median "
            << 1e3 * nominal.quantile(0.5) << " mm, max " << 1e3 * nominal.quantile(1.0) << " mm\n";
}

TEST(MaskedDepthLocalizer, ScatteredDepthIsRejectedForThePinhole) {
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  AppleScene scene;
  scene.centre_camera = Eigen::Vector3d(0.05, 0.02, 0.8);
  RenderedApple rendered = renderApple(scene, camera);
  // Depth over the apple from a broken stereo match: uniform garbage between 0.3 and 2 m.
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> garbage(300, 2000);
  for (int v = 0; v < rendered.depth.rows; ++v) {
    for (int u = 0; u < rendered.depth.cols; ++u) {
      if (rendered.apple_visible.at<uchar>(v, u) != 0) {
        rendered.depth.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(garbage(rng));
      }
    }
  }
  const MaskedDepthLocalizer localizer;
  const RgbdFrame frame{rendered.bgr, rendered.depth, camera, Eigen::Isometry3d::Identity()};
  const AppleLocalization result = localizer.localize(frame, rendered.box);
  EXPECT_EQ(result.method, LocalizationMethod::kPinhole);
  // Depth there is plenty, but no apple's: the arm does not publish such a sighting by default.
  EXPECT_EQ(result.pinhole_reason, PinholeReason::kInconsistentDepth);
  EXPECT_DOUBLE_EQ(result.diameter_m, 0.075);
  EXPECT_LT(result.confidence, 0.3);
}

TEST(MaskedDepthLocalizer, ReportsDiameterAndRanksDepthAbovePinhole) {
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  AppleScene scene;
  scene.centre_camera = Eigen::Vector3d(-0.04, 0.03, 0.6);
  scene.diameter_m = 0.085;
  const RenderedApple rendered = renderApple(scene, camera);
  const MaskedDepthLocalizer localizer;
  const AppleLocalization depth = localizer.localize(RgbdFrame{rendered.bgr, rendered.depth, camera, {}}, rendered.box);
  ASSERT_EQ(depth.method, LocalizationMethod::kDepth);
  EXPECT_EQ(depth.pinhole_reason, PinholeReason::kNone);
  EXPECT_NEAR(depth.diameter_m, 0.085, 0.004);  // one box pixel is 1 mm at 0.6 m
  EXPECT_GT(depth.depth_pixels, 1000);
  const AppleLocalization colour_only =
      localizer.localize(RgbdFrame{rendered.bgr, cv::Mat(), camera, {}}, rendered.box, 0.085);
  EXPECT_EQ(colour_only.method, LocalizationMethod::kPinhole);
  EXPECT_EQ(colour_only.pinhole_reason, PinholeReason::kNoDepth);
  EXPECT_STREQ(toString(colour_only.pinhole_reason), "no_depth");
  EXPECT_GT(depth.confidence, colour_only.confidence);
  EXPECT_STREQ(toString(depth.method), "depth");
  EXPECT_STREQ(toString(colour_only.method), "pinhole");
}

TEST(MaskedDepthLocalizer, PlacesTheAppleInTheWorldThroughTheArmsForwardKinematics) {
  const core::RobotModel ur5 = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  Eigen::VectorXd q(6);
  q << 0.3, -1.2, 1.5, -1.9, -1.57, 0.4;
  Eigen::Isometry3d world_T_base = Eigen::Isometry3d::Identity();
  world_T_base.translation() = Eigen::Vector3d(-0.6, -0.36, 1.0);
  world_T_base.rotate(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()));
  const Eigen::Isometry3d world_T_camera = cameraPoseInWorld(ur5, q, world_T_base);
  // The same pose by walking the chain by hand: base -> camera_color_optical_frame.
  const Eigen::Isometry3d by_links = world_T_base * ur5.pose(q, "camera_color_optical_frame", "base");
  EXPECT_TRUE(world_T_camera.isApprox(by_links, 1e-12));

  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  AppleScene scene;
  scene.centre_camera = Eigen::Vector3d(0.03, -0.02, 0.55);
  const Eigen::Vector3d apple_world = world_T_camera * scene.centre_camera;
  const RenderedApple rendered = renderApple(scene, camera);
  const MaskedDepthLocalizer localizer;
  const AppleLocalization result =
      localizer.localize(RgbdFrame{rendered.bgr, rendered.depth, camera, world_T_camera}, rendered.box);
  ASSERT_EQ(result.method, LocalizationMethod::kDepth);
  EXPECT_LT((result.position_world - apple_world).norm(), 0.01);
  EXPECT_TRUE(result.position_world.isApprox(world_T_camera * result.position_camera, 1e-12));
}

TEST(SphereBoxGeometry, RecoversAnOffAxisSphereFromItsTangentBox) {
  // A sphere far off-axis, boxed exactly by its tangent planes (computed here independently,
  // from the sphere's projection sampled densely).
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  const core::CameraIntrinsics& k = camera.intrinsics();
  const Eigen::Vector3d centre(0.25, -0.15, 0.6);
  const double radius = 0.04;
  double x1 = 1e9, x2 = -1e9, y1 = 1e9, y2 = -1e9;
  for (double a = 0.0; a < 2.0 * std::numbers::pi; a += 4e-3) {
    for (double b = 0.0; b < std::numbers::pi; b += 4e-3) {
      const Eigen::Vector3d p =
          centre + radius * Eigen::Vector3d(std::sin(b) * std::cos(a), std::sin(b) * std::sin(a), std::cos(b));
      const Eigen::Vector2d pixel = *camera.project(p);
      x1 = std::min(x1, pixel.x() + 0.5);  // PixelBox coordinates
      x2 = std::max(x2, pixel.x() + 0.5);
      y1 = std::min(y1, pixel.y() + 0.5);
      y2 = std::max(y2, pixel.y() + 0.5);
    }
  }
  const SphereBoxGeometry g = sphereBoxGeometry(PixelBox{x1, y1, x2, y2}, k);
  EXPECT_TRUE(g.x_valid);
  EXPECT_TRUE(g.y_valid);
  EXPECT_NEAR(g.radiusFor(centre), radius, 2e-5);
  const Eigen::Vector3d recovered = g.centreFor(radius, Eigen::Vector3d::UnitZ());
  EXPECT_LT((recovered - centre).norm(), 2e-4);
  // The naive rule D = max(w, h) z / f is several per cent off this far from the axis.
  EXPECT_GT(std::abs(std::max(x2 - x1, y2 - y1) * centre.z() / k.fx - 2.0 * radius), 0.03 * 2.0 * radius);
}

TEST(SphereBoxGeometry, IgnoresSidesCutByTheBorder) {
  const core::CameraIntrinsics k = core::D435CameraModel::color640x480().intrinsics();
  const SphereBoxGeometry cut_left = sphereBoxGeometry(PixelBox{0, 100, 30, 160}, k);
  EXPECT_FALSE(cut_left.x_valid);
  EXPECT_TRUE(cut_left.y_valid);
  const Eigen::Vector3d direction(-0.5, 0.0, 1.0);
  const Eigen::Vector3d c = cut_left.centreFor(0.04, direction);
  EXPECT_NEAR(c.x() / c.z(), -0.5, 1e-12);  // x direction from the fallback ray
  EXPECT_NEAR(cut_left.radiusFor(c), 0.04, 1e-9);
  EXPECT_FALSE(sphereBoxGeometry(PixelBox{100, 440, 160, 480}, k).y_valid);
}

TEST(MaskedDepthLocalizer, RejectsFramesThatDoNotMatchTheCamera) {
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  const MaskedDepthLocalizer localizer;
  const RgbdFrame small{cv::Mat(240, 320, CV_8UC3, cv::Scalar::all(0)), cv::Mat(), camera, {}};
  try {
    (void)localizer.localize(small, PixelBox{10, 10, 50, 50});
    FAIL() << "expected invalid_argument";
  } catch (const std::invalid_argument& error) {
    EXPECT_THAT(error.what(), HasSubstr("CV_8UC3 of the camera's 640x480; it is 320x240"));
  }
  const RgbdFrame float_depth{cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0)), cv::Mat(480, 640, CV_32F), camera, {}};
  EXPECT_THROW((void)localizer.localize(float_depth, PixelBox{10, 10, 50, 50}), std::invalid_argument);
  MaskedDepthLocalizerConfig config;
  config.nominal_diameter_m = 0.2;
  try {
    MaskedDepthLocalizer bad(config);
    FAIL() << "expected invalid_argument";
  } catch (const std::invalid_argument& error) {
    EXPECT_THAT(error.what(), HasSubstr("nominal_diameter_m is 0.2"));
  }
}

}  // namespace
}  // namespace coharvest::perception
