#include "coharvest/planning/in_image_rrt_connect.hpp"

#include <fstream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"
#include "coharvest/reporting/depth_png.hpp"

namespace coharvest::planning {
namespace {

using ::testing::HasSubstr;

const core::CameraIntrinsics kSmall{160, 120, 150.0, 150.0, 80.0, 60.0};

DepthImage flat(const core::CameraIntrinsics& k, std::uint16_t mm) {
  DepthImage image;
  image.width = k.width;
  image.height = k.height;
  image.data.assign(static_cast<std::size_t>(k.width) * k.height, mm);
  return image;
}

Eigen::Vector3d pointAt(const core::CameraIntrinsics& k, double u, double v, double z) {
  return {(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z};
}

template <typename F>
std::string messageOf(F&& f) {
  try {
    f();
  } catch (const std::exception& error) {
    return error.what();
  }
  return "no exception";
}

TEST(InImageRrtConnect, RejectsBadConfigAndMismatchedImage) {
  InImagePlannerConfig config;
  config.clearance_m = -0.1;
  EXPECT_THAT(messageOf([&] { InImageRrtConnect planner(kSmall, flat(kSmall, 1000), config); }),
              HasSubstr("InImagePlannerConfig.clearance_m is -0.1; it must be a finite number >= 0"));
  config = {};
  config.max_depth_m = 0.1;
  EXPECT_THAT(messageOf([&] { InImageRrtConnect planner(kSmall, flat(kSmall, 1000), config); }),
              HasSubstr("max_depth_m is 0.1; it must be larger than min_depth_m (0.175)"));
  const core::CameraIntrinsics other{320, 240, 300.0, 300.0, 160.0, 120.0};
  EXPECT_THAT(messageOf([&] { InImageRrtConnect planner(other, flat(kSmall, 1000)); }),
              HasSubstr("depth image is 160x120 but the intrinsics are for 320x240"));
}

TEST(InImageRrtConnect, StateChecksFollowTheDepthAtThePixelAndUnderTheGripper) {
  DepthImage image = flat(kSmall, 1000);
  image.data[60 * 160 + 40] = 0;     // one unknown pixel at (40, 60)
  image.data[30 * 160 + 120] = 400;  // one near surface point at (120, 30)
  const InImageRrtConnect planner(kSmall, image);
  // Gripper half width at 0.6 m: ceil(150 * 0.04 / 0.6) = 10 px.
  EXPECT_EQ(planner.check(pointAt(kSmall, 80, 60, 0.6)), StateCheck::kFree);
  EXPECT_EQ(planner.check(pointAt(kSmall, 80, 60, 0.96)), StateCheck::kOccupied);  // within the clearance
  EXPECT_EQ(planner.check(pointAt(kSmall, 80, 60, 1.2)), StateCheck::kOccupied);   // behind the surface
  EXPECT_EQ(planner.check(pointAt(kSmall, 40, 60, 0.6)), StateCheck::kUnknown);
  EXPECT_EQ(planner.check(pointAt(kSmall, 49, 60, 0.6)), StateCheck::kUnknown);  // unknown under the gripper
  EXPECT_EQ(planner.check(pointAt(kSmall, 51, 60, 0.6)), StateCheck::kFree);     // just clear of it
  EXPECT_EQ(planner.check(pointAt(kSmall, 112, 36, 0.6)), StateCheck::kGripperBlocked);
  EXPECT_EQ(planner.check(pointAt(kSmall, 112, 36, 0.3)), StateCheck::kFree);  // in front of it
  EXPECT_EQ(planner.check(pointAt(kSmall, 5, 60, 0.6)), StateCheck::kOutsideImage);
  EXPECT_EQ(planner.check(pointAt(kSmall, 80, 60, 0.1)), StateCheck::kOutsideDepthRange);
  EXPECT_EQ(planner.check(pointAt(kSmall, 80, 60, 0.6), [](const Eigen::Vector3d&) { return false; }),
            StateCheck::kUnreachable);
}

// The sparse-table minimum must agree with a brute-force scan of the gripper's square.
TEST(InImageRrtConnect, StateChecksAgreeWithABruteForceScanOnARandomImage) {
  std::mt19937 random(7);
  // 8 x 8 px blocks of random depth, a few without depth: varied enough that every level of the
  // table matters, smooth enough that many gripper squares are free.
  std::uniform_int_distribution<int> depth_mm(600, 1500);
  std::bernoulli_distribution hole(0.01);
  DepthImage image = flat(kSmall, 0);
  for (int by = 0; by < 120; by += 8) {
    for (int bx = 0; bx < 160; bx += 8) {
      const std::uint16_t value = hole(random) ? 0 : static_cast<std::uint16_t>(depth_mm(random));
      for (int y = by; y < by + 8; ++y) {
        for (int x = bx; x < bx + 8; ++x) {
          image.data[static_cast<std::size_t>(y) * 160 + x] = value;
        }
      }
    }
  }
  // A few single pixels too, so block-aligned answers cannot hide an off-by-one.
  for (int i = 0; i < 40; ++i) {
    image.data[static_cast<std::size_t>(random() % image.data.size())] =
        static_cast<std::uint16_t>(depth_mm(random) / 2);
  }
  InImagePlannerConfig config;
  config.clearance_m = 0.0;
  const InImageRrtConnect planner(kSmall, image, config);
  std::uniform_real_distribution<double> u_of(0.0, 159.0);
  std::uniform_real_distribution<double> v_of(0.0, 119.0);
  std::uniform_real_distribution<double> z_of(0.18, 0.9);
  int free = 0;
  for (int i = 0; i < 4000; ++i) {
    const double u = u_of(random);
    const double v = v_of(random);
    const double z = z_of(random);
    const int iu = static_cast<int>(std::lround(u));
    const int iv = static_cast<int>(std::lround(v));
    const int half = static_cast<int>(std::ceil(150.0 * 0.04 / z));
    StateCheck expected = StateCheck::kFree;
    if (image.at(iu, iv) == 0) {
      expected = StateCheck::kUnknown;
    } else if (z > image.at(iu, iv) * 0.001) {
      expected = StateCheck::kOccupied;
    } else if (iu - half < 0 || iv - half < 0 || iu + half >= 160 || iv + half >= 120) {
      expected = StateCheck::kOutsideImage;
    } else {
      int nearest = 65535;
      for (int y = iv - half; y <= iv + half; ++y) {
        for (int x = iu - half; x <= iu + half; ++x) {
          nearest = std::min<int>(nearest, image.at(x, y));
        }
      }
      expected = nearest == 0          ? StateCheck::kUnknown
                 : z > nearest * 0.001 ? StateCheck::kGripperBlocked
                                       : StateCheck::kFree;
    }
    ASSERT_EQ(planner.check(pointAt(kSmall, u, v, z)), expected) << "u " << u << " v " << v << " z " << z;
    free += expected == StateCheck::kFree ? 1 : 0;
  }
  EXPECT_GT(free, 100);  // the comparison covered free states too
}

TEST(InImageRrtConnect, AnInvalidStartOrGoalIsNotFoundWithTheReason) {
  DepthImage image = flat(kSmall, 1000);
  for (int v = 0; v < 120; ++v) {
    for (int u = 100; u < 160; ++u) {
      image.data[static_cast<std::size_t>(v) * 160 + u] = 0;
    }
  }
  const InImageRrtConnect planner(kSmall, image);
  const InImagePlanResult unknown = planner.plan(pointAt(kSmall, 120, 60, 0.6), pointAt(kSmall, 50, 60, 0.6));
  EXPECT_FALSE(unknown.found);
  EXPECT_THAT(unknown.reason, HasSubstr("start "));
  EXPECT_THAT(unknown.reason, HasSubstr("is unknown (no depth) at pixel (120, 60)"));
  const InImagePlanResult occupied = planner.plan(pointAt(kSmall, 50, 60, 0.6), pointAt(kSmall, 50, 60, 1.1));
  EXPECT_FALSE(occupied.found);
  EXPECT_THAT(occupied.reason, HasSubstr("goal "));
  EXPECT_THAT(occupied.reason, HasSubstr("is occupied at pixel (50, 60): the measured surface is at 1 m"));
}

TEST(InImageRrtConnect, AFreeStraightLineIsTheWholePath) {
  const InImageRrtConnect planner(kSmall, flat(kSmall, 1500));
  const InImagePlanResult result = planner.plan(pointAt(kSmall, 50, 60, 0.6), pointAt(kSmall, 100, 50, 0.8));
  ASSERT_TRUE(result.found) << result.reason;
  EXPECT_EQ(result.waypoints_camera.size(), 2u);
  EXPECT_EQ(result.iterations, 0u);
}

// ---- the shipped depth-image cases -------------------------------------------------------

struct ShippedCase {
  std::string name;
  core::CameraIntrinsics intrinsics;
  DepthImage depth;
  InImagePlannerConfig config;
  Eigen::Vector3d start;
  Eigen::Vector3d goal;
  bool expected_found = false;
};

std::string dataPath(const std::string& name) {
  return std::string(COHARVEST_SOURCE_DIR) + "/test/data/planning/" + name;
}

ShippedCase loadCase(const std::string& name) {
  std::ifstream in(dataPath(name + ".json"));
  const nlohmann::json spec = nlohmann::json::parse(in);
  std::ifstream k_in(dataPath(spec.at("intrinsics").get<std::string>()));
  const nlohmann::json k = nlohmann::json::parse(k_in);
  ShippedCase c;
  c.name = name;
  c.intrinsics = {k.at("width").get<int>(), k.at("height").get<int>(), k.at("fx").get<double>(),
                  k.at("fy").get<double>(), k.at("cx").get<double>(),  k.at("cy").get<double>()};
  c.depth = reporting::readDepthPng(dataPath(spec.at("depth").get<std::string>()));
  c.config.clearance_m = spec.at("clearance_m").get<double>();
  c.config.gripper_radius_m = spec.at("gripper_radius_m").get<double>();
  const auto vector = [](const nlohmann::json& a) {
    return Eigen::Vector3d(a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>());
  };
  c.start = vector(spec.at("start"));
  c.goal = vector(spec.at("goal"));
  c.expected_found = spec.at("expected") == "found";
  return c;
}

// Re-checks a path far more densely (1 mm) than the planner did, and looks at the raw pixel
// under every point: never a pixel without depth.
void expectPathFree(const InImageRrtConnect& planner, const ShippedCase& c, const std::vector<Eigen::Vector3d>& path) {
  ASSERT_GE(path.size(), 2u);
  EXPECT_LT((path.front() - c.start).norm(), 1e-9);
  EXPECT_LT((path.back() - c.goal).norm(), 1e-9);
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const int steps = static_cast<int>(std::ceil((path[i + 1] - path[i]).norm() / 0.001));
    for (int s = 0; s <= steps; ++s) {
      const Eigen::Vector3d p = path[i] + (static_cast<double>(s) / steps) * (path[i + 1] - path[i]);
      ASSERT_EQ(planner.check(p), StateCheck::kFree) << c.name << " segment " << i << ": " << planner.explain(p);
      const int u = static_cast<int>(std::lround(c.intrinsics.fx * p.x() / p.z() + c.intrinsics.cx));
      const int v = static_cast<int>(std::lround(c.intrinsics.fy * p.y() / p.z() + c.intrinsics.cy));
      ASSERT_NE(c.depth.at(u, v), 0) << c.name << ": crosses an unknown pixel";
    }
  }
}

class ShippedCases : public ::testing::TestWithParam<std::string> {};

TEST_P(ShippedCases, KnownAnswerForEverySeed) {
  const ShippedCase c = loadCase(GetParam());
  const InImageRrtConnect planner(c.intrinsics, c.depth, c.config);
  for (std::uint32_t seed = 1; seed <= 5; ++seed) {
    const InImagePlanResult result = planner.plan(c.start, c.goal, seed);
    ASSERT_EQ(result.found, c.expected_found) << c.name << " seed " << seed << ": " << result.reason;
    if (result.found) {
      expectPathFree(planner, c, result.waypoints_camera);
    } else {
      EXPECT_THAT(result.reason, HasSubstr("no free path found"));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(InImageRrtConnect, ShippedCases,
                         ::testing::Values("free_open", "free_in_front_of_branch", "free_below_unknown_band",
                                           "free_wide_hole", "blocked_unknown_ring", "blocked_narrow_hole"));

TEST(InImageRrtConnect, TheSameSeedGivesTheSamePath) {
  const ShippedCase c = loadCase("free_below_unknown_band");
  const InImageRrtConnect planner(c.intrinsics, c.depth, c.config);
  const InImagePlanResult a = planner.plan(c.start, c.goal, 11);
  const InImagePlanResult b = planner.plan(c.start, c.goal, 11);
  ASSERT_TRUE(a.found) << a.reason;
  ASSERT_EQ(a.waypoints_camera.size(), b.waypoints_camera.size());
  for (std::size_t i = 0; i < a.waypoints_camera.size(); ++i) {
    EXPECT_EQ(a.waypoints_camera[i], b.waypoints_camera[i]);
  }
  EXPECT_GT(a.waypoints_camera.size(), 2u);  // it had to go around the band
}

// The Grasp arm must reach every waypoint: with its IK as the reachability predicate, each
// returned waypoint has an IK solution within limits.
TEST(InImageRrtConnect, EveryWaypointIsReachableByTheGraspArm) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const core::UrInverseKinematics ik(model, "base", "tcp");
  // The Search camera 0.1 m behind and 0.3 m above the Grasp arm's base, looking along base +x.
  Eigen::Isometry3d base_T_camera = Eigen::Isometry3d::Identity();
  base_T_camera.linear().col(0) = Eigen::Vector3d(0, -1, 0);
  base_T_camera.linear().col(1) = Eigen::Vector3d(0, 0, -1);
  base_T_camera.linear().col(2) = Eigen::Vector3d(1, 0, 0);
  base_T_camera.translation() = Eigen::Vector3d(-0.1, 0.0, 0.3);
  const core::JointVector6 home = (core::JointVector6() << 0.0, -1.57, 1.57, -1.57, -1.57, 0.0).finished();
  auto tcpPose = [&](const Eigen::Vector3d& point_camera) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = base_T_camera.linear();  // approach along the camera's view direction
    pose.translation() = base_T_camera * point_camera;
    return pose;
  };
  const ReachabilityPredicate reachable = [&](const Eigen::Vector3d& p) {
    return ik.nearest(tcpPose(p), home).has_value();
  };
  const ShippedCase c = loadCase("free_in_front_of_branch");
  const InImageRrtConnect planner(c.intrinsics, c.depth, c.config);
  const InImagePlanResult result = planner.plan(c.start, c.goal, 3, reachable);
  ASSERT_TRUE(result.found) << result.reason;
  for (const Eigen::Vector3d& p : result.waypoints_camera) {
    EXPECT_TRUE(ik.nearest(tcpPose(p), home).has_value()) << p.transpose();
  }
  const std::vector<Eigen::Vector3d> world = toWorld(result.waypoints_camera, base_T_camera);
  EXPECT_NEAR(world.front().x(), c.start.z() - 0.1, 1e-12);

  // A goal beyond the UR5's reach (1.4 m ahead) is refused with that reason.
  const Eigen::Vector3d far_goal(0.0, -0.25, 1.4);
  const InImagePlanResult far = planner.plan(c.start, far_goal, 3, reachable);
  EXPECT_FALSE(far.found);
  EXPECT_THAT(far.reason, HasSubstr("goal (0, -0.25, 1.4) m is unreachable by the arm"));
}

}  // namespace
}  // namespace coharvest::planning
