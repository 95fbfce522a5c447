#include "coharvest/sim/fault_injection.hpp"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "coharvest/perception/masked_depth_localizer.hpp"
#include "coharvest/sim/render_geometry.hpp"
#include "coharvest/sim/rgbd_renderer.hpp"

namespace coharvest::sim {
namespace {

constexpr std::uint32_t kAppleA = makeObjectId(ObjectCategory::kApple, 0);
constexpr std::uint32_t kAppleB = makeObjectId(ObjectCategory::kApple, 1);
constexpr std::uint32_t kLeaf = makeObjectId(ObjectCategory::kLeaf, 0);

CameraFaults holes(double probability, std::uint64_t seed = 1) {
  CameraFaults f;
  f.depth_hole_probability = probability;
  f.seed = seed;
  return f;
}

/// A 40 x 30 frame: apple A on the left third, a leaf in the middle, apple B on the right
/// third, all with 800 mm of depth except two pixels of A that already had none.
struct SyntheticFrame {
  static constexpr int kWidth = 40;
  static constexpr int kHeight = 30;
  std::vector<std::uint16_t> depth = std::vector<std::uint16_t>(kWidth * kHeight, 800);
  std::vector<std::uint32_t> ids = std::vector<std::uint32_t>(kWidth * kHeight, 0);
  SyntheticFrame() {
    for (int v = 0; v < kHeight; ++v) {
      for (int u = 0; u < kWidth; ++u) {
        ids[static_cast<std::size_t>(v * kWidth + u)] = u < 13 ? kAppleA : (u < 27 ? kLeaf : kAppleB);
      }
    }
    depth[0] = 0;
    depth[1] = 0;
  }
  [[nodiscard]] std::size_t zeroDepthOf(std::uint32_t id) const {
    std::size_t n = 0;
    for (std::size_t i = 0; i < depth.size(); ++i) n += (ids[i] == id && depth[i] == 0) ? 1U : 0U;
    return n;
  }
  [[nodiscard]] std::size_t pixelsOf(std::uint32_t id) const {
    return static_cast<std::size_t>(std::count(ids.begin(), ids.end(), id));
  }
};

TEST(FaultInjection, HolesAtProbabilityOneZeroMostOfEveryApplesDepthAndNothingElse) {
  SyntheticFrame f;
  const DepthHoleResult r = punchDepthHoles(holes(1.0), f.depth, f.ids, 77);
  EXPECT_EQ(r.apples_seen, 2);
  EXPECT_EQ(r.apples_holed, 2);
  for (const std::uint32_t apple : {kAppleA, kAppleB}) {
    const double share = static_cast<double>(f.zeroDepthOf(apple)) / static_cast<double>(f.pixelsOf(apple));
    EXPECT_GT(share, 0.8) << "apple " << objectIndex(apple);
    EXPECT_LT(share, 0.98) << "a few pixels keep depth, as a real hole leaves specks";
  }
  EXPECT_EQ(f.zeroDepthOf(kLeaf), 0U) << "only apples lose depth";
  // Pixels that had no depth before are not counted as zeroed.
  EXPECT_EQ(r.pixels_zeroed, f.zeroDepthOf(kAppleA) + f.zeroDepthOf(kAppleB) - 2U);
}

TEST(FaultInjection, HolesAtProbabilityZeroLeaveTheFrameAlone) {
  SyntheticFrame f;
  const std::vector<std::uint16_t> before = f.depth;
  const DepthHoleResult r = punchDepthHoles(holes(0.0), f.depth, f.ids, 77);
  EXPECT_EQ(r.apples_holed, 0);
  EXPECT_EQ(r.pixels_zeroed, 0U);
  EXPECT_EQ(f.depth, before);
}

TEST(FaultInjection, HolesAreDecidedPerAppleAndFrameAndReplayWithTheSeed) {
  // Over many frames at P = 0.5 each apple is holed in about half of them, independently.
  int holed_a = 0;
  int holed_b = 0;
  int both = 0;
  constexpr int kFrames = 400;
  for (int frame = 0; frame < kFrames; ++frame) {
    SyntheticFrame f;
    (void)punchDepthHoles(holes(0.5), f.depth, f.ids, static_cast<std::uint64_t>(frame));
    const bool a = f.zeroDepthOf(kAppleA) > f.pixelsOf(kAppleA) / 2;
    const bool b = f.zeroDepthOf(kAppleB) > f.pixelsOf(kAppleB) / 2;
    holed_a += a ? 1 : 0;
    holed_b += b ? 1 : 0;
    both += (a && b) ? 1 : 0;
  }
  // Binomial(400, 0.5): sd 10; +-60 is 6 sd.
  EXPECT_NEAR(holed_a, kFrames / 2, 60);
  EXPECT_NEAR(holed_b, kFrames / 2, 60);
  EXPECT_NEAR(both, kFrames / 4, 50);  // independent apples: about a quarter

  SyntheticFrame first;
  SyntheticFrame again;
  (void)punchDepthHoles(holes(0.5, 9), first.depth, first.ids, 3);
  (void)punchDepthHoles(holes(0.5, 9), again.depth, again.ids, 3);
  EXPECT_EQ(first.depth, again.depth) << "same seed and frame: same holes";
  bool differs = false;
  for (std::uint64_t key = 0; key < 8 && !differs; ++key) {
    SyntheticFrame a;
    SyntheticFrame b;
    (void)punchDepthHoles(holes(1.0, 9), a.depth, a.ids, key);
    (void)punchDepthHoles(holes(1.0, 10), b.depth, b.ids, key);
    differs = a.depth != b.depth;
  }
  EXPECT_TRUE(differs) << "the seed selects which pixels go";
}

TEST(FaultInjection, MismatchedSizesAreRefused) {
  std::vector<std::uint16_t> depth(10, 1);
  std::vector<std::uint32_t> ids(9, kAppleA);
  EXPECT_THROW((void)punchDepthHoles(holes(1.0), depth, ids, 0), std::invalid_argument);
}

TEST(FaultInjection, DropDecisionsHitTheRateAndReplay) {
  CameraFaults faults;
  faults.drop_frame_probability = 0.3;
  faults.seed = 42;
  constexpr int kFrames = 10000;
  int dropped = 0;
  int dropped_both = 0;
  int longest_run = 0;
  int run = 0;
  for (std::uint64_t sequence = 1; sequence <= kFrames; ++sequence) {
    const bool grasp = dropsFrame(faults, 0, sequence);
    const bool search = dropsFrame(faults, 1, sequence);
    EXPECT_EQ(grasp, dropsFrame(faults, 0, sequence)) << "a decision replays";
    dropped += grasp ? 1 : 0;
    dropped_both += (grasp && search) ? 1 : 0;
    run = grasp ? run + 1 : 0;
    longest_run = std::max(longest_run, run);
  }
  // Binomial(10000, 0.3): sd 46; +-250 is over 5 sd.
  EXPECT_NEAR(dropped, 3000, 250);
  EXPECT_NEAR(dropped_both, 900, 150) << "the two cameras drop independently";
  EXPECT_LT(longest_run, 20) << "drops are spread, not one long outage";

  faults.drop_frame_probability = 0.0;
  for (std::uint64_t sequence = 1; sequence <= 1000; ++sequence) {
    ASSERT_FALSE(dropsFrame(faults, 0, sequence));
  }
}

TEST(FaultInjection, OptionsOutsideTheirRangesNameTheOption) {
  const auto message = [](const CameraFaults& f) {
    try {
      f.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CameraFaults f;
  EXPECT_EQ(message(f), "");
  f.drop_frame_probability = 1.0;  // every frame lost is no scenario: refused
  EXPECT_NE(message(f).find("--drop-frames is 1"), std::string::npos) << message(f);
  f.drop_frame_probability = -0.1;
  EXPECT_NE(message(f).find("--drop-frames"), std::string::npos);
  f.drop_frame_probability = 0.3;
  f.depth_hole_probability = 1.0;
  EXPECT_EQ(message(f), "");
  f.depth_hole_probability = 1.5;
  EXPECT_NE(message(f).find("--depth-holes-on-apples is 1.5"), std::string::npos) << message(f);
  f.depth_hole_probability = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(f).find("--depth-holes-on-apples"), std::string::npos);
}

// The point of the fault: on a rendered apple the masked-depth localizer uses depth, and once
// the holes are punched it must fall back to the pinhole model.
TEST(FaultInjection, HoledAppleSendsTheMaskedDepthLocalizerToThePinholeModel) {
  RgbdRenderer renderer;
  const core::D435CameraModel& camera = renderer.camera();
  RenderScene scene;
  scene.ground = false;
  scene.lighting = makeLighting(LightingPreset::kOvercast);
  const Eigen::Vector3d centre(0.02, -0.01, 0.7);  // camera frame = world here
  RenderPrimitive apple = RenderPrimitive::sphere(centre, 0.04);
  apple.object_id = kAppleA;
  apple.material.surface = SurfaceKind::kApple;
  apple.material.albedo = Eigen::Vector3f(0.45F, 0.04F, 0.03F);
  apple.material.secondary = Eigen::Vector3f(0.3F, 0.02F, 0.02F);
  scene.primitives.push_back(apple);
  RenderedFrame frame = renderer.render(scene, {}, Eigen::Isometry3d::Identity(), SensorEffects{}, 5);

  perception::PixelBox box{1e9, 1e9, -1e9, -1e9};
  const int w = frame.intrinsics.width;
  for (std::size_t i = 0; i < frame.object_id.size(); ++i) {
    if (frame.object_id[i] != kAppleA) continue;
    const double u = static_cast<double>(static_cast<int>(i) % w);
    const double v = static_cast<double>(static_cast<int>(i) / w);
    box.x1 = std::min(box.x1, u);
    box.y1 = std::min(box.y1, v);
    box.x2 = std::max(box.x2, u + 1.0);
    box.y2 = std::max(box.y2, v + 1.0);
  }
  ASSERT_GT(box.area(), 100.0) << "the apple is not in view";

  const perception::MaskedDepthLocalizer localizer;
  const auto localize = [&] {
    const cv::Mat bgr(frame.intrinsics.height, w, CV_8UC3, frame.bgr.data());
    const cv::Mat depth(frame.intrinsics.height, w, CV_16UC1, frame.depth.data());
    return localizer.localize(perception::RgbdFrame{bgr, depth, camera, Eigen::Isometry3d::Identity()}, box);
  };
  const perception::AppleLocalization with_depth = localize();
  ASSERT_EQ(with_depth.method, perception::LocalizationMethod::kDepth) << "the intact frame should use depth";
  EXPECT_LT((with_depth.position_world - centre).norm(), 0.01);

  const DepthHoleResult r = punchDepthHoles(holes(1.0), frame.depth, frame.object_id, 5);
  ASSERT_EQ(r.apples_holed, 1);
  const perception::AppleLocalization holed = localize();
  EXPECT_EQ(holed.method, perception::LocalizationMethod::kPinhole);
  // The pinhole model with the nominal 75 mm diameter on an 80 mm apple: range off by ~6 %.
  EXPECT_LT((holed.position_world - centre).norm(), 0.08);
}

}  // namespace
}  // namespace coharvest::sim
