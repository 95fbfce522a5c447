#include "coharvest/control/wood_map.hpp"

#include <algorithm>
#include <functional>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "coharvest/core/resource_paths.hpp"

namespace coharvest::control {
namespace {

using ::testing::HasSubstr;

// sRGB colours as the simulator renders them: bark (linear albedo 0.10, 0.075, 0.055), a leaf's
// upper side, a red apple.
const cv::Vec3b kBark(66, 77, 89);  // b, g, r
const cv::Vec3b kLeaf(44, 101, 60);
const cv::Vec3b kApple(30, 40, 180);

core::CameraIntrinsics intrinsics() {
  core::CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = 600.0;
  k.fy = 600.0;
  k.cx = 319.5;
  k.cy = 239.5;
  return k;
}

/// Green leaves at 0.8 m everywhere, a vertical brown bar (columns 300-339) at 0.6 m, a red apple
/// (a disc of radius 40 px round (200, 240)) at 0.5 m, and a bark-coloured stem just above the
/// apple, outside its tight box but inside the box grown by 10 %.
struct SyntheticFrame {
  cv::Mat bgr{480, 640, CV_8UC3, cv::Scalar(kLeaf[0], kLeaf[1], kLeaf[2])};
  cv::Mat depth{480, 640, CV_16UC1, cv::Scalar(800)};
  perception::PixelBox apple_box{160.0, 200.0, 240.0, 280.0};
  double bar_depth_m = 0.6;

  explicit SyntheticFrame(std::uint16_t bar_mm = 600) {
    bar_depth_m = 0.001 * bar_mm;
    bgr.colRange(300, 340).setTo(cv::Scalar(kBark[0], kBark[1], kBark[2]));
    depth.colRange(300, 340).setTo(cv::Scalar(bar_mm));
    cv::Mat disc(480, 640, CV_8UC1, cv::Scalar(0));
    for (int v = 200; v < 280; ++v) {
      for (int u = 160; u < 240; ++u) {
        if ((u - 200) * (u - 200) + (v - 240) * (v - 240) <= 40 * 40) {
          bgr.at<cv::Vec3b>(v, u) = kApple;
          depth.at<std::uint16_t>(v, u) = 500;
        }
      }
    }
    bgr(cv::Rect(196, 193, 8, 7)).setTo(cv::Scalar(kBark[0], kBark[1], kBark[2]));
    depth(cv::Rect(196, 193, 8, 7)).setTo(cv::Scalar(500));
  }
};

TEST(WoodColourRule, TellsBarkFromLeavesFruitArmsAndSky) {
  const WoodColourRule rule;
  const auto wood = [&](int r, int g, int b) {
    return rule.isWood(static_cast<std::uint8_t>(b), static_cast<std::uint8_t>(g), static_cast<std::uint8_t>(r));
  };
  EXPECT_TRUE(wood(89, 77, 66));    // sim bark, lit
  EXPECT_TRUE(wood(120, 98, 80));   // brown bark in sun
  EXPECT_TRUE(wood(25, 22, 18));    // bark in the crown's shadow
  EXPECT_FALSE(wood(60, 101, 44));  // leaf, upper side
  EXPECT_FALSE(wood(93, 121, 84));  // leaf, underside
  EXPECT_FALSE(wood(15, 25, 12));   // leaf in shadow
  EXPECT_FALSE(wood(180, 40, 30));  // red apple
  EXPECT_FALSE(wood(203, 173, 72)); // red-yellow apple
  EXPECT_FALSE(wood(150, 170, 60)); // yellow-green apple
  EXPECT_FALSE(wood(180, 182, 186));  // the arms' grey
  EXPECT_FALSE(wood(200, 220, 250));  // sky
  EXPECT_FALSE(wood(2, 2, 2));        // black: no colour to tell

  const cv::Mat mask = woodColourMask(SyntheticFrame().bgr, rule);
  EXPECT_EQ(mask.at<std::uint8_t>(100, 320), 255);
  EXPECT_EQ(mask.at<std::uint8_t>(100, 100), 0);
  EXPECT_EQ(mask.at<std::uint8_t>(240, 200), 0);
}

TEST(WoodColour, FoliageIsPushedBackAndNothingElse) {
  const FoliageColourRule rule;
  const auto foliage = [&](int r, int g, int b) {
    return rule.isFoliage(static_cast<std::uint8_t>(b), static_cast<std::uint8_t>(g), static_cast<std::uint8_t>(r));
  };
  EXPECT_TRUE(foliage(60, 101, 44));    // leaf, upper side
  EXPECT_TRUE(foliage(93, 121, 84));    // leaf, underside
  EXPECT_TRUE(foliage(15, 25, 12));     // leaf in shadow
  EXPECT_TRUE(foliage(60, 64, 42));     // olive: a leaf edge-on or in its own shade
  EXPECT_FALSE(foliage(130, 136, 90));  // the same hue, lit: a yellow-green apple's shaded side
  EXPECT_FALSE(foliage(50, 45, 40));    // bark in shade
  EXPECT_FALSE(foliage(150, 170, 60));  // yellow-green apple
  EXPECT_FALSE(foliage(180, 40, 30));   // red apple
  EXPECT_FALSE(foliage(89, 77, 66));    // bark
  EXPECT_FALSE(foliage(180, 182, 186)); // the arms' grey
  EXPECT_FALSE(foliage(0, 0, 0));

  // A leaf, a leaf without depth, bark and a yellow-green apple, all 0.6 m away but the second.
  cv::Mat bgr(1, 4, CV_8UC3);
  bgr.at<cv::Vec3b>(0, 0) = {44, 101, 60};
  bgr.at<cv::Vec3b>(0, 1) = {44, 101, 60};
  bgr.at<cv::Vec3b>(0, 2) = {66, 77, 89};
  bgr.at<cv::Vec3b>(0, 3) = {60, 170, 150};
  cv::Mat depth(1, 4, CV_16UC1, cv::Scalar(600));
  depth.at<std::uint16_t>(0, 1) = 0;
  EXPECT_EQ(pushBackFoliage(depth, bgr, 0.15), 1);
  EXPECT_EQ(depth.at<std::uint16_t>(0, 0), 750);
  EXPECT_EQ(depth.at<std::uint16_t>(0, 1), 0);  // unknown stays unknown
  EXPECT_EQ(depth.at<std::uint16_t>(0, 2), 600);
  EXPECT_EQ(depth.at<std::uint16_t>(0, 3), 600);
  cv::Mat small(1, 2, CV_16UC1, cv::Scalar(600));
  try {
    (void)pushBackFoliage(small, bgr, 0.15);
    ADD_FAILURE() << "a depth image of another size was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("4x1 colour, 2x1 depth"), std::string::npos) << e.what();
  }
}

TEST(WoodMap, InsertsOnlyTheBarsVoxels) {
  WoodMap map;
  const SyntheticFrame f;
  const WoodInsertion added = map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {f.apple_box});
  ASSERT_GT(added.new_voxels, 10U);
  EXPECT_EQ(added.new_voxels, map.size());
  EXPECT_GT(added.apple_pixels, 0U);  // the stem inside the grown box
  // The bar spans x = (300 - 319.5) / 600 * 0.6 .. (339 - 319.5) / 600 * 0.6 at z = 0.6.
  const double x_low = (300 - 319.5) / 600.0 * f.bar_depth_m;
  const double x_high = (339 - 319.5) / 600.0 * f.bar_depth_m;
  for (const Eigen::Vector3d& c : map.map().voxelCentres()) {
    EXPECT_NEAR(c.z(), f.bar_depth_m, 0.02) << c.transpose();
    EXPECT_GE(c.x(), x_low - 0.02) << c.transpose();
    EXPECT_LE(c.x(), x_high + 0.02) << c.transpose();
  }
  EXPECT_TRUE(map.occupied(Eigen::Vector3d(0.0, 0.0, 0.6)));
  EXPECT_FALSE(map.occupied(Eigen::Vector3d(-0.2, 0.0, 0.8)));  // leaves
  EXPECT_FALSE(map.occupied(Eigen::Vector3d(-0.12, 0.0, 0.5)));  // the apple

  // Without the apple's box its stem is taken for wood: the box is what keeps it out.
  WoodMap unboxed;
  (void)unboxed.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {});
  const Eigen::Vector3d stem((200 - 319.5) / 600.0 * 0.5, (196 - 239.5) / 600.0 * 0.5, 0.5);
  EXPECT_TRUE(unboxed.occupied(stem));
  EXPECT_FALSE(map.occupied(stem));
  EXPECT_GT(unboxed.size(), map.size());
}

TEST(WoodMap, AStrayWoodColouredPixelMakesNoVoxel) {
  // One bark-coloured pixel among the leaves (a sunlit leaf edge): one reading, not a surface.
  SyntheticFrame f;
  f.bgr.at<cv::Vec3b>(100, 100) = kBark;
  const Eigen::Vector3d stray((100 - 319.5) / 600.0 * 0.8, (100 - 239.5) / 600.0 * 0.8, 0.8);
  WoodMap map;
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {f.apple_box});
  EXPECT_FALSE(map.occupied(stray));
  EXPECT_TRUE(map.occupied(Eigen::Vector3d(0.0, 0.0, 0.6)));
  WoodMapConfig every_reading;
  every_reading.min_frame_hits = 1;
  WoodMap credulous(every_reading);
  (void)credulous.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {f.apple_box});
  EXPECT_TRUE(credulous.occupied(stray));
}

TEST(WoodMap, MovesTheFrameIntoTheWorldAndKeepsRangeLimits) {
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  world_T_camera.translation() = Eigen::Vector3d(1.0, 2.0, 3.0);
  WoodMap map;
  const SyntheticFrame f;
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), world_T_camera, {f.apple_box});
  EXPECT_TRUE(map.occupied(Eigen::Vector3d(1.0, 2.0, 3.6)));
  EXPECT_FALSE(map.occupied(Eigen::Vector3d(0.0, 0.0, 0.6)));

  WoodMap out_of_range;
  const SyntheticFrame far(1500);  // beyond max_depth_m = 1.2
  const WoodInsertion added =
      out_of_range.insertFrame(far.bgr, far.depth, intrinsics(), Eigen::Isometry3d::Identity(), {far.apple_box});
  EXPECT_EQ(out_of_range.size(), 0U);
  EXPECT_EQ(added.new_voxels, 0U);
  EXPECT_EQ(out_of_range.revision(), 0U);
}

TEST(WoodMap, TheApproachedApplesSurroundingsAreNoObstacle) {
  WoodMap map;
  const SyntheticFrame f;
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {f.apple_box});
  const Eigen::Vector3d target(0.0, 0.0, 0.6);  // an apple hanging on the bar
  planning::WorldObstacles all;
  planning::WorldObstacles cleared;
  EXPECT_EQ(map.addTo(all, std::nullopt), map.size());
  const std::size_t kept = map.addTo(cleared, target);
  EXPECT_LT(kept, map.size());
  EXPECT_GT(kept, 0U);
  EXPECT_EQ(cleared.occupied_points.size(), kept);
  EXPECT_DOUBLE_EQ(cleared.octree_resolution_m, map.config().voxel_size_m);
  bool near_in_all = false;
  for (const Eigen::Vector3d& p : all.occupied_points) near_in_all = near_in_all || (p - target).norm() < 0.06;
  EXPECT_TRUE(near_in_all);
  for (const Eigen::Vector3d& p : cleared.occupied_points) EXPECT_GT((p - target).norm(), 0.06) << p.transpose();
}

/// Leaves at 0.8 m with vertical bark strips drawn on: `width_px` columns from `first`, at `mm`.
struct StripFrame {
  cv::Mat bgr{480, 640, CV_8UC3, cv::Scalar(kLeaf[0], kLeaf[1], kLeaf[2])};
  cv::Mat depth{480, 640, CV_16UC1, cv::Scalar(800)};
  void strip(int first, int width_px, std::uint16_t mm, int top = 0, int bottom = 480) {
    const cv::Rect r(first, top, width_px, bottom - top);
    bgr(r).setTo(cv::Scalar(kBark[0], kBark[1], kBark[2]));
    depth(r).setTo(cv::Scalar(mm));
  }
  /// Where column `u` (its centre) lies at depth `z_m`, in the camera frame (world here).
  static double x(double u, double z_m) { return (u + 0.5 - 320.0) / 600.0 * z_m; }
};

WoodMapConfig twigConfig() {
  WoodMapConfig c;
  c.voxel_size_m = 0.01;  // as grasp_arm_orchard_row.yaml
  c.twig_max_width_m = 0.016;
  c.twig_clearance_m = 0.25;
  return c;
}

/// The map's voxels with centres within `x_from`..`x_to` (camera x), as twig or not.
std::pair<int, int> twigsAndOthers(const WoodMap& map, double x_from, double x_to) {
  std::pair<int, int> n{0, 0};
  for (const Eigen::Vector3d& c : map.map().voxelCentres()) {
    if (c.x() < x_from || c.x() > x_to) continue;
    (map.twig(c) ? n.first : n.second) += 1;
  }
  return n;
}

TEST(WoodMap, ATwigIsToldFromABranchAndFromTheTrunk) {
  // At 0.5 m and fx 600 a pixel is 0.83 mm: a twig 10 px wide (8 mm), a branch 40 px (33 mm), the
  // trunk 140 px (117 mm).
  StripFrame f;
  f.strip(100, 10, 500);
  f.strip(250, 40, 500);
  f.strip(420, 140, 500);
  WoodMap map(twigConfig());
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {});
  const double z = 0.5;
  const std::pair<int, int> twig = twigsAndOthers(map, StripFrame::x(100, z) - 0.01, StripFrame::x(109, z) + 0.01);
  const std::pair<int, int> branch = twigsAndOthers(map, StripFrame::x(250, z) - 0.01, StripFrame::x(289, z) + 0.01);
  const std::pair<int, int> trunk = twigsAndOthers(map, StripFrame::x(420, z) - 0.01, StripFrame::x(559, z) + 0.01);
  EXPECT_GT(twig.first, 20);
  EXPECT_EQ(twig.second, 0);
  EXPECT_EQ(branch.first, 0);
  EXPECT_GT(branch.second, 60);
  EXPECT_EQ(trunk.first, 0);
  EXPECT_GT(trunk.second, 200);
  // How wide each looked: the twig's 10 px are 8.3 mm (a pixel more at its ridge), the branch's
  // middle 33 mm.
  const std::optional<double> twig_width = map.visibleWidth(Eigen::Vector3d(StripFrame::x(104.5, z), 0.0, z));
  ASSERT_TRUE(twig_width.has_value());
  EXPECT_NEAR(*twig_width, 0.0092, 0.0015);
  const std::optional<double> branch_width = map.visibleWidth(Eigen::Vector3d(StripFrame::x(269.5, z), 0.0, z));
  ASSERT_TRUE(branch_width.has_value());
  EXPECT_NEAR(*branch_width, 0.034, 0.003);
  // Not told at all by default.
  WoodMap plain;
  (void)plain.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {});
  EXPECT_FALSE(plain.visibleWidth(Eigen::Vector3d(StripFrame::x(104.5, z), 0.0, z)).has_value());
  for (const Eigen::Vector3d& c : plain.map().voxelCentres()) EXPECT_FALSE(plain.twig(c)) << c.transpose();
}

TEST(WoodMap, ATwigBeforeTheTrunkIsCutOffItByDepthAndTheTrunkBehindLeavesIsNoTwig) {
  // The twig at 0.45 m across the trunk's face at 0.6 m: one bark-coloured region, two depths.
  StripFrame f;
  f.strip(300, 150, 600);
  f.strip(370, 10, 450);
  // Leaves across the trunk every 12 rows leave it 8 px strips: each as narrow as a twig, together
  // a surface.
  f.strip(60, 150, 600);
  for (int v = 0; v < 480; v += 12) {
    f.bgr(cv::Rect(60, v, 150, 4)).setTo(cv::Scalar(kLeaf[0], kLeaf[1], kLeaf[2]));
    f.depth(cv::Rect(60, v, 150, 4)).setTo(cv::Scalar(580));
  }
  WoodMap map(twigConfig());
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {});
  int twig_voxels = 0;
  int behind = 0;
  for (const Eigen::Vector3d& c : map.map().voxelCentres()) {
    if (c.z() < 0.5) {
      EXPECT_TRUE(map.twig(c)) << "the twig's voxel " << c.transpose() << " width " << map.visibleWidth(c).value_or(-1.0);
      ++twig_voxels;
    } else {
      EXPECT_FALSE(map.twig(c)) << "the trunk's voxel " << c.transpose() << " width " << map.visibleWidth(c).value_or(-1.0);
      ++behind;
    }
  }
  EXPECT_GT(twig_voxels, 15);
  EXPECT_GT(behind, 300);
  // The striped trunk's strips did look narrow: the line test is what keeps them wood.
  const std::optional<double> strip = map.visibleWidth(Eigen::Vector3d(StripFrame::x(135, 0.6), (6 - 239.5) / 600.0 * 0.6, 0.6));
  ASSERT_TRUE(strip.has_value());
  EXPECT_LT(*strip, 0.016);
}

TEST(WoodMap, TwigsNearTheAppleApproachedAreLeftOutAndTheRestStays) {
  StripFrame f;
  f.strip(100, 10, 500);  // a twig at x = -0.18 m
  f.strip(300, 10, 500);  // one at x = -0.01 m
  f.strip(420, 40, 500);  // a branch at x = +0.1 m
  WoodMap map(twigConfig());
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {});
  const Eigen::Vector3d apple(0.05, 0.0, 0.55);  // 6 cm from the near twig, 23 cm from the far one
  planning::WorldObstacles all;
  planning::WorldObstacles approach;
  std::size_t left_out = 0;
  const std::size_t everything = map.addTo(all, std::nullopt);
  const std::size_t kept = map.addTo(approach, std::nullopt, apple, &left_out);
  EXPECT_EQ(everything, map.size());
  EXPECT_GT(left_out, 30U);
  EXPECT_EQ(kept + left_out, everything);
  bool branch_kept = false;
  for (const Eigen::Vector3d& p : approach.occupied_points) {
    EXPECT_FALSE((p - apple).norm() <= 0.25 && map.twig(p)) << p.transpose();
    branch_kept = branch_kept || p.x() > 0.08;
  }
  EXPECT_TRUE(branch_kept);
  // The far twig's top and bottom lie beyond 0.25 m of the apple: still obstacles.
  EXPECT_TRUE(std::any_of(approach.occupied_points.begin(), approach.occupied_points.end(),
                          [&](const Eigen::Vector3d& p) { return p.x() < -0.15 && map.twig(p); }));
}

TEST(WoodMap, CarvingRemovesOnlyWhatTheArmOverlaps) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  WoodMap map;
  const SyntheticFrame f;
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {f.apple_box});
  const std::size_t before = map.size();
  const std::uint64_t revision = map.revision();
  // The arm upright with its root on the bar near the bar's lower end: its base and shoulder
  // stand where some of the bar's voxels are, the rest of it rises clear of the bar.
  const Eigen::Vector3d on_root(0.0, 0.2, 0.6);
  const Eigen::Vector3d far(0.0, -0.2, 0.6);
  ASSERT_TRUE(map.occupied(on_root));
  ASSERT_TRUE(map.occupied(far));
  Eigen::Isometry3d world_T_root = Eigen::Isometry3d::Identity();
  world_T_root.translation() = on_root;
  Eigen::VectorXd q(6);
  q << 0.0, -1.5708, 0.0, -1.5708, 0.0, 0.0;
  const std::size_t removed = map.carveArm(model, world_T_root, q, 0.02);
  EXPECT_GT(removed, 0U);
  EXPECT_LT(removed, before);
  EXPECT_EQ(map.size(), before - removed);
  EXPECT_NE(map.revision(), revision);
  EXPECT_FALSE(map.occupied(on_root));
  EXPECT_TRUE(map.occupied(far));
  EXPECT_EQ(map.carveArm(model, world_T_root, q, 0.02), 0U);  // nothing left there
}

TEST(WoodMap, CarvingABallRemovesTheVoxelsWhoseCentresLieInIt) {
  WoodMap map;
  const SyntheticFrame f;
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {f.apple_box});
  const Eigen::Vector3d on_bar(0.0, 0.2, 0.6);
  ASSERT_TRUE(map.occupied(on_bar));
  const std::vector<Eigen::Vector3d> all = map.map().voxelCentres();
  const auto within = [&](double r) {
    return static_cast<std::size_t>(std::count_if(all.begin(), all.end(), [&](const Eigen::Vector3d& v) { return (v - on_bar).norm() <= r; }));
  };
  ASSERT_GT(within(0.05), 0U);
  ASSERT_LT(within(0.05), all.size());
  const std::uint64_t revision = map.revision();
  EXPECT_EQ(map.carveBall(on_bar, 0.05), within(0.05));
  EXPECT_EQ(map.size(), all.size() - within(0.05));
  EXPECT_FALSE(map.occupied(on_bar));
  EXPECT_NE(map.revision(), revision);
  for (const Eigen::Vector3d& v : map.map().voxelCentres()) EXPECT_GT((v - on_bar).norm(), 0.05);
  EXPECT_EQ(map.carveBall(on_bar, 0.05), 0U);
}

TEST(WoodMap, CarvingASweepRemovesWhatTheLinksPassedThroughOnTheWay) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  WoodMap map;
  const SyntheticFrame f;
  (void)map.insertFrame(f.bgr, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {f.apple_box});
  // The bar runs along y at x = 0, 0.6 m deep; the arm's root stands on its upper end, the arm
  // stretched out level just above the bar. Panned from pointing one way across the bar to the
  // other, the arm lies along the bar half-way.
  Eigen::Isometry3d world_T_root = Eigen::Isometry3d::Identity();
  world_T_root.translation() = Eigen::Vector3d(0.0, 0.2, 0.53);
  Eigen::VectorXd across(6), back_across(6), along(6);
  across << 0.0, 0.0, 0.0, 0.0, 0.0, 0.0;
  back_across << -3.1416, 0.0, 0.0, 0.0, 0.0, 0.0;
  along << -1.5708, 0.0, 0.0, 0.0, 0.0, 0.0;
  const auto carved = [&](const std::function<void(WoodMap&)>& carve) {
    WoodMap copy = map;
    carve(copy);
    return copy;
  };
  const WoodMap ends = carved([&](WoodMap& m) {
    (void)m.carveArm(model, world_T_root, across, 0.02);
    (void)m.carveArm(model, world_T_root, back_across, 0.02);
  });
  const WoodMap middle = carved([&](WoodMap& m) { (void)m.carveArm(model, world_T_root, along, 0.02); });
  WoodMap swept = map;
  const std::size_t removed = swept.carveSweep(model, world_T_root, {across, back_across}, 0.02, 0.05);
  EXPECT_EQ(swept.size(), map.size() - removed);
  // Some of the bar only the arm half-way passed through: the sweep removes it, the ends do not.
  std::size_t only_mid_way = 0;
  for (const Eigen::Vector3d& v : map.map().voxelCentres()) {
    if (!middle.occupied(v) && ends.occupied(v)) {
      ++only_mid_way;
      EXPECT_FALSE(swept.occupied(v)) << v.transpose();
    }
    if (!ends.occupied(v)) {
      EXPECT_FALSE(swept.occupied(v)) << v.transpose();
    }
  }
  EXPECT_GT(only_mid_way, 5U);
  EXPECT_THAT([&] { (void)swept.carveSweep(model, world_T_root, {across, along}, 0.02, 0.0); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("max_step_rad = 0")));
}

TEST(WoodMap, BadInputIsRefusedNamingIt) {
  WoodMapConfig config;
  config.voxel_size_m = 0.0;
  EXPECT_THAT([&] { (void)WoodMap(config); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("WoodMapConfig.voxel_size_m = 0 is invalid")));
  config = {};
  config.colour.max_saturation = 0.05;  // below min_saturation
  EXPECT_THAT([&] { (void)WoodMap(config); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("WoodColourRule.max_saturation")));
  WoodMap map;
  const SyntheticFrame f;
  const cv::Mat small(10, 10, CV_8UC3);
  EXPECT_THAT([&] { (void)map.insertFrame(small, f.depth, intrinsics(), Eigen::Isometry3d::Identity(), {}); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("must be CV_8UC3 and CV_16UC1")));
}

TEST(StallContact, TheLinksTheMostDistalShortJointMovesMarkWhatLiesJustAheadOfThem) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  Eigen::Isometry3d world_T_root = Eigen::Isometry3d::Identity();
  world_T_root.translation() = Eigen::Vector3d(-0.6, -0.36, 1.0);
  Eigen::VectorXd stalled(6), commanded(6);
  stalled << 0.3, -1.2, 1.4, -1.6, -1.57, 0.0;
  // The elbow 0.06 rad short and the shoulder a little: the forearm met something; the wrist
  // joints reached their goals, so nothing holds a link beyond it.
  commanded = stalled;
  commanded[1] -= 0.03;
  commanded[2] += 0.06;
  constexpr double kVoxel = 0.02;
  const StallContact c = stallContact(model, world_T_root, stalled, commanded, 0.04, kVoxel, kVoxel);
  EXPECT_EQ(c.joint, 2);
  EXPECT_EQ(c.links, std::vector<std::string>{"forearm_link"});
  ASSERT_GT(c.voxels.size(), 10U);
  const int forearm = model.linkIndex("forearm_link");
  const Eigen::Vector3d elbow = world_T_root * model.linkPoses(stalled)[forearm].translation();
  // Every voxel is one the forearm passes through from where it stopped to a little past its
  // goal, and they lie on the side it was going to.
  const Eigen::VectorXd error = commanded - stalled;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& v : c.voxels) {
    bool swept = false;
    for (int n = 0; n <= 40 && !swept; ++n) swept = nearArm(model, world_T_root, stalled + error * (2.0 * n / 40), v, 0.5 * kVoxel);
    EXPECT_TRUE(swept) << v.transpose();
    mean += v / static_cast<double>(c.voxels.size());
  }
  const Eigen::Vector3d tip_from = world_T_root * model.linkPoses(stalled)[model.linkIndex("wrist_1_link")].translation();
  const Eigen::Vector3d tip_to = world_T_root * model.linkPoses(commanded)[model.linkIndex("wrist_1_link")].translation();
  ASSERT_GT((tip_to - tip_from).norm(), 0.01);
  EXPECT_GT((mean - 0.5 * (elbow + tip_from)).dot((tip_to - tip_from).normalized()), 0.0);
  // Most of them lie outside the arm where it stands: what the forearm had not reached yet.
  const auto outside_now = static_cast<std::size_t>(std::count_if(c.voxels.begin(), c.voxels.end(), [&](const Eigen::Vector3d& v) {
    return !nearArm(model, world_T_root, stalled, v, 0.0);
  }));
  EXPECT_GT(outside_now, c.voxels.size() / 3);
  // Stopped at the start of a long move: what stopped it is there, not along the rest of the way.
  Eigen::VectorXd far = stalled;
  far[2] += 1.0;
  const StallContact early = stallContact(model, world_T_root, stalled, far, 0.04, kVoxel, kVoxel);
  EXPECT_EQ(early.joint, 2);
  ASSERT_FALSE(early.voxels.empty());
  for (const Eigen::Vector3d& v : early.voxels) EXPECT_TRUE(nearArm(model, world_T_root, stalled, v, 2.0 * kVoxel + kVoxel)) << v.transpose();
}

TEST(StallContact, AStopAtTheWristMarksAheadOfTheCupAndNoStopMarksNothing) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const Eigen::Isometry3d world_T_root = Eigen::Isometry3d::Identity();
  Eigen::VectorXd stalled(6);
  stalled << 0.3, -1.2, 1.4, -1.6, -1.57, 0.0;
  Eigen::VectorXd wrist = stalled;
  wrist[5] += 0.3;
  wrist[0] += 0.01;  // within the short tolerance: reached
  const StallContact at_wrist = stallContact(model, world_T_root, stalled, wrist, 0.04, 0.02, 0.02);
  EXPECT_EQ(at_wrist.joint, 5);
  EXPECT_NE(std::find(at_wrist.links.begin(), at_wrist.links.end(), "gripper_link"), at_wrist.links.end());
  EXPECT_EQ(std::find(at_wrist.links.begin(), at_wrist.links.end(), "forearm_link"), at_wrist.links.end());
  EXPECT_FALSE(at_wrist.voxels.empty());
  Eigen::VectorXd close = stalled;
  close[2] += 0.03;  // within 0.04 of the goal: it arrived, as far as a stall goes
  const StallContact none = stallContact(model, world_T_root, stalled, close, 0.04, 0.02, 0.02);
  EXPECT_EQ(none.joint, -1);
  EXPECT_TRUE(none.links.empty());
  EXPECT_TRUE(none.voxels.empty());
  EXPECT_THAT([&] { (void)stallContact(model, world_T_root, stalled, wrist, 0.04, 0.0, 0.02); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("voxel_m = 0")));
  EXPECT_THAT([&] { (void)stallContact(model, world_T_root, stalled, Eigen::VectorXd::Zero(5), 0.04, 0.02, 0.02); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("6 joints")));
}

TEST(StallContact, NearArmIsTrueOnTheLinksAndFalseAwayFromThem) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  Eigen::Isometry3d world_T_root = Eigen::Isometry3d::Identity();
  world_T_root.translation() = Eigen::Vector3d(1.0, 2.0, 0.5);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(6);
  const Eigen::Vector3d on_forearm = world_T_root * model.linkPoses(q)[model.linkIndex("forearm_link")].translation();
  EXPECT_TRUE(nearArm(model, world_T_root, q, on_forearm, 0.0));
  const Eigen::Vector3d above = on_forearm + Eigen::Vector3d(0.0, 0.0, 0.5);
  EXPECT_FALSE(nearArm(model, world_T_root, q, above, 0.05));
  EXPECT_TRUE(nearArm(model, world_T_root, q, above, 0.5));
}

TEST(SkyColour, SkyWithoutDepthReadsFarAndNothingElseMoves) {
  const SkyColourRule rule;
  const auto sky = [&](int r, int g, int b) {
    return rule.isSky(static_cast<std::uint8_t>(b), static_cast<std::uint8_t>(g), static_cast<std::uint8_t>(r));
  };
  EXPECT_TRUE(sky(240, 243, 245));    // overcast sky as the simulator renders it
  EXPECT_TRUE(sky(124, 158, 206));    // clear sky, zenith
  EXPECT_TRUE(sky(194, 212, 233));    // clear sky, horizon
  EXPECT_FALSE(sky(180, 182, 186));   // the arms' grey
  EXPECT_FALSE(sky(62, 63, 65));      // an arm link in shade
  EXPECT_FALSE(sky(60, 101, 44));     // leaf
  EXPECT_FALSE(sky(89, 77, 66));      // bark
  EXPECT_FALSE(sky(230, 210, 60));    // sunlit yellow apple
  EXPECT_FALSE(sky(200, 60, 50));     // red apple

  // Sky without depth, sky with depth (a filled halo), an arm without depth, a leaf.
  cv::Mat bgr(1, 4, CV_8UC3);
  bgr.at<cv::Vec3b>(0, 0) = {245, 243, 240};
  bgr.at<cv::Vec3b>(0, 1) = {245, 243, 240};
  bgr.at<cv::Vec3b>(0, 2) = {65, 63, 62};
  bgr.at<cv::Vec3b>(0, 3) = {44, 101, 60};
  cv::Mat depth(1, 4, CV_16UC1, cv::Scalar(0));
  depth.at<std::uint16_t>(0, 1) = 700;
  depth.at<std::uint16_t>(0, 3) = 600;
  EXPECT_EQ(markSkyFar(depth, bgr, 10.0), 1);
  EXPECT_EQ(depth.at<std::uint16_t>(0, 0), 10000);
  EXPECT_EQ(depth.at<std::uint16_t>(0, 1), 700);  // measured depth wins
  EXPECT_EQ(depth.at<std::uint16_t>(0, 2), 0);    // no depth, not sky: stays unknown
  EXPECT_EQ(depth.at<std::uint16_t>(0, 3), 600);
  EXPECT_THROW((void)markSkyFar(depth, bgr, 0.0), std::invalid_argument);
  EXPECT_THROW((void)markSkyFar(depth, bgr, 70.0), std::invalid_argument);
  cv::Mat small(1, 2, CV_16UC1, cv::Scalar(0));
  EXPECT_THROW((void)markSkyFar(small, bgr, 10.0), std::invalid_argument);
}

TEST(TargetApple, ItsOwnSkinReadsBehindItsFrontSurfaceLeavesBeforeItAndWhatLiesOutsideStay) {
  // The apple 0.70 m ahead on the optical axis, nominal radius 0.04 m: its disc has a radius of
  // 34 px round the principal point, its nominal front is at 0.66 m.
  const Eigen::Vector3d apple(0.0, 0.0, 0.70);
  cv::Mat depth(480, 640, CV_16UC1, cv::Scalar(1000));  // background at 1 m
  depth.at<std::uint16_t>(240, 320) = 652;   // skin of a larger apple, 8 mm before the nominal front
  depth.at<std::uint16_t>(240, 310) = 665;   // skin beside the nearest point
  depth.at<std::uint16_t>(240, 330) = 600;   // a leaf 6 cm before the apple
  depth.at<std::uint16_t>(250, 320) = 0;     // a hole
  depth.at<std::uint16_t>(240, 280) = 655;   // off the disc (40 px from its centre)
  EXPECT_EQ(pushBackTargetApple(depth, intrinsics(), apple, 0.04, 0.02, 0.01), 2);
  EXPECT_EQ(depth.at<std::uint16_t>(240, 320), 670);
  EXPECT_EQ(depth.at<std::uint16_t>(240, 310), 670);
  EXPECT_EQ(depth.at<std::uint16_t>(240, 330), 600);   // an obstacle in front of the apple stays one
  EXPECT_EQ(depth.at<std::uint16_t>(250, 320), 0);     // unknown stays unknown
  EXPECT_EQ(depth.at<std::uint16_t>(240, 280), 655);   // not the apple's
  EXPECT_EQ(depth.at<std::uint16_t>(245, 325), 1000);  // behind it: farther already
  EXPECT_THROW((void)pushBackTargetApple(depth, intrinsics(), apple, 0.04, -0.01, 0.01), std::invalid_argument);
  cv::Mat bgr(4, 4, CV_8UC3);
  EXPECT_THROW((void)pushBackTargetApple(bgr, intrinsics(), apple, 0.04, 0.02, 0.01), std::invalid_argument);

  // Its holes read as its front surface (range minus radius on the axis).
  EXPECT_GT(fillTargetAppleHoles(depth, intrinsics(), apple, 0.04), 0);
  EXPECT_EQ(depth.at<std::uint16_t>(250, 320), 660);
}

}  // namespace
}  // namespace coharvest::control
