// The Grasp arm's skills with the wood map on: what its still frames show of the tree's wood
// becomes an obstacle of its next motions.
#include <gtest/gtest.h>

#include <optional>

#include "coharvest/control/arm_skills.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "fake_arm_driver.hpp"

namespace coharvest::control {
namespace {

using testing::FakeArmDriver;
using testing::FakeFramePerception;

using testing::deg;
using testing::kDeg;

/// A frame as FakeArmDriver has it, with its colour and depth painted anew by `paint`.
class FakePaintedFrameDriver : public FakeArmDriver {
 public:
  using FakeArmDriver::FakeArmDriver;
  std::shared_ptr<const CameraFrame> newestFrame() const override {
    const std::shared_ptr<const CameraFrame> plain = FakeArmDriver::newestFrame();
    if (!plain) return plain;
    auto frame = std::make_shared<CameraFrame>(*plain);
    frame->depth_mm = cv::Mat(frame->intrinsics.height, frame->intrinsics.width, CV_16UC1, cv::Scalar(0));
    paint(*frame);
    return frame;
  }

 protected:
  /// `frame.depth_mm` comes all zero (no depth), intrinsics-sized; `bgr` must be set too.
  virtual void paint(CameraFrame& frame) const = 0;
};

/// Every frame shows bark `wall_mm` in front of the camera from image column `first_column`
/// rightwards (all of it by default: a trunk right before the cup); the rest has no depth.
class FakeWoodWallDriver : public FakePaintedFrameDriver {
 public:
  FakeWoodWallDriver(const core::JointVector6& q0, std::uint16_t wall_mm, int first_column = 0)
      : FakePaintedFrameDriver(q0), wall_mm_(wall_mm), first_column_(first_column) {}

 protected:
  void paint(CameraFrame& frame) const override {
    const int w = frame.intrinsics.width;
    frame.bgr = cv::Mat(frame.intrinsics.height, w, CV_8UC3, cv::Scalar(66, 77, 89));
    frame.depth_mm.colRange(std::min(first_column_, w), w).setTo(cv::Scalar(wall_mm_));
  }

 private:
  std::uint16_t wall_mm_;
  int first_column_;
};

ArmConfig graspConfig(bool wood_map) {
  ArmConfig c;
  c.source = "test";
  c.role = ArmRole::kGrasp;
  c.world_T_base = Eigen::Isometry3d::Identity();
  c.world_T_base.translation() = Eigen::Vector3d(-0.60, -0.36, 1.0);
  c.initial_q = deg(-89.2, -113.6, 103.9, 9.7, -179.2, -90.0);
  c.scan_viewpoints = {c.initial_q};
  c.bin_q = deg(65.0, -50.0, 115.0, -155.0, -90.0, 0.0);
  c.wood_map.enabled = wood_map;
  return c;
}

/// The arm's skills on a driver whose frames `Driver` paints (its constructor takes the start
/// joints, then `driver_args`).
template <class Driver>
struct PaintedRig {
  template <class... DriverArgs>
  explicit PaintedRig(ArmConfig config_in, DriverArgs... driver_args)
      : config(std::move(config_in)),
        model(core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"))),
        driver(config.initial_q, driver_args...),
        perception(CameraPoseModel(model, config.world_T_base)),
        source(driver, perception),
        skills(driver, source, model, config, core::CameraIntrinsics{640, 480, 615.0, 615.0, 320.0, 240.0}, {}) {}

  ArmConfig config;
  core::RobotModel model;
  Driver driver;
  FakeFramePerception perception;
  SynchronousPerception source;
  ArmSkills skills;
};

struct WoodRig : PaintedRig<FakeWoodWallDriver> {
  explicit WoodRig(bool wood_map, std::uint16_t wall_mm = 300) : WoodRig(graspConfig(wood_map), wall_mm, 0) {}
  WoodRig(ArmConfig config_in, std::uint16_t wall_mm, int first_column)
      : PaintedRig(std::move(config_in), wall_mm, first_column) {}
};

/// A waypoint 0.3 m ahead of the TCP along the tool axis: through the wall 0.3 m before the camera.
ArmTask intoTheWall(const ArmSkills& skills, const core::JointVector6& q) {
  const Eigen::Isometry3d tcp = skills.poses().worldTTcp(q);
  return ArmTask{2, SkillKind::kMoveAlong, {tcp.translation() + 0.3 * tcp.linear().col(2)}, std::nullopt, 0.0};
}

TEST(ArmSkillsWoodTest, AnApplePulledOffItsStemIsPulledAwayFromTheWoodBesideIt) {
  // Bark 0.3 m before the camera on the right half of its image; the apple 4 cm in front of it,
  // and the straight pull would drag it along the bark.
  WoodRig rig(graspConfig(true), 300, 320);
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  ASSERT_NE(rig.skills.woodMap(), nullptr);
  ASSERT_GT(rig.skills.woodMap()->map().size(), 0U);
  const Eigen::Isometry3d camera = rig.skills.poses().worldTCamera(rig.driver.joints()->position);
  const Eigen::Vector3d along = camera.linear().col(0);  // parallel to the bark, into its half
  const Eigen::Vector3d towards = camera.linear().col(2);  // into the bark
  const Eigen::Vector3d centre = camera.translation() + 0.26 * towards + 0.05 * along;
  const std::vector<Eigen::Vector3d> pulls = rig.skills.pullDirections(along, centre, 0.04, 0.15);
  ASSERT_EQ(pulls.size(), 9U);
  // Away from it: 30 degrees off the straight pull, wholly (0.5) or half down (0.35).
  EXPECT_LT(pulls.front().dot(towards), -0.3) << "first pull " << pulls.front().transpose() << " is not away from the bark";
  EXPECT_GT((pulls.front() - along).norm(), 0.1) << "the straight pull along the bark stayed first";
  for (const Eigen::Vector3d& p : pulls) {
    EXPECT_NEAR(p.norm(), 1.0, 1e-9);
    EXPECT_NEAR(std::acos(std::clamp(p.dot(along), -1.0, 1.0)), p.isApprox(along) ? 0.0 : 30.0 * kDeg, 1e-6);
  }
}

TEST(ArmSkillsWoodTest, WithNoWoodMappedTheApplePullsOffTiltedDownAwayFromTheWoodItHangsFrom) {
  // An apple hangs below its stem's twig, which no wood map holds: pulled straight back towards
  // the arm it slides under that twig, tilted down it leaves it.
  WoodRig plain(false);
  const Eigen::Vector3d centre(0.0, -0.3, 1.4);
  const Eigen::Vector3d level = Eigen::Vector3d(-1.0, -0.2, 0.0).normalized();
  const std::vector<Eigen::Vector3d> pulls = plain.skills.pullDirections(level, centre, 0.04, 0.15);
  ASSERT_EQ(pulls.size(), 9U);
  EXPECT_NEAR(std::acos(std::clamp(pulls[0].dot(level), -1.0, 1.0)), 30.0 * kDeg, 1e-6);
  EXPECT_NEAR(pulls[0].z(), -std::sin(30.0 * kDeg), 1e-9) << "first pull " << pulls[0].transpose() << " is not 30 deg down";
  EXPECT_TRUE(pulls[1].isApprox(level)) << "the straight pull is not second: " << pulls[1].transpose();
  for (std::size_t i = 2; i < pulls.size(); ++i) EXPECT_GT(pulls[i].z(), pulls[0].z() + 0.1) << "pull " << i;
  // Rising, the pull tilted down is still the lower one and goes first.
  const Eigen::Vector3d rising = Eigen::Vector3d(-1.0, 0.0, 0.5).normalized();
  EXPECT_LT(plain.skills.pullDirections(rising, centre, 0.04, 0.15).front().z(), rising.z() - 0.3);
  // A pull straight down (an apple reached from above) is already away from the wood above it.
  const Eigen::Vector3d downwards(0.0, 0.0, -1.0);
  EXPECT_TRUE(plain.skills.pullDirections(downwards, centre, 0.04, 0.15).front().isApprox(downwards));
}

TEST(ArmSkillsWoodTest, AnApplePulledOffItsStemIsNotPulledIntoTheAppleBesideIt) {
  // A neighbour (3 cm radius) hangs 9 cm from the apple (3.5 cm), 60 degrees below the level
  // pull: pulled 30 degrees down, the apple would come within 0.045 m of its centre, inside it;
  // pulled level, 0.078 m (1.3 cm clear).
  WoodRig plain(false);
  const Eigen::Vector3d centre(0.0, -0.3, 1.4);
  const Eigen::Vector3d level = Eigen::Vector3d(-1.0, -0.2, 0.0).normalized();
  const Eigen::Vector3d below = std::cos(60.0 * kDeg) * level - std::sin(60.0 * kDeg) * Eigen::Vector3d::UnitZ();
  const planning::ObstacleSphere neighbour{centre + 0.09 * below, 0.03, "the apple beside it"};
  const std::vector<Eigen::Vector3d> pulls = plain.skills.pullDirections(level, centre, 0.035, 0.15, {neighbour});
  ASSERT_EQ(pulls.size(), 9U);
  EXPECT_TRUE(pulls.front().isApprox(level)) << "first pull " << pulls.front().transpose();
  EXPECT_LT(pulls.back().z(), -0.4) << "the pull 30 degrees down is not the last: " << pulls.back().transpose();
  // Moving away from a neighbour is no reason to pass over a pull: one above the apple, touching
  // it, leaves the pull down first.
  const planning::ObstacleSphere above{centre + Eigen::Vector3d(0.0, 0.0, 0.065), 0.03, "the apple above it"};
  EXPECT_LT(plain.skills.pullDirections(level, centre, 0.035, 0.15, {above}).front().z(), -0.4);
}

TEST(ArmSkillsWoodTest, WhereOnlyAPullBetweenDownAndASideIsClearItGoesFirst) {
  // Something small on every pull but the ones between down and a side: the apple (3 cm) is
  // pulled along one of those, clear of everything, not along the least bad of the others.
  WoodRig plain(false);
  const Eigen::Vector3d centre(0.0, -0.3, 1.4);
  const Eigen::Vector3d level = Eigen::Vector3d(-1.0, -0.2, 0.0).normalized();
  const Eigen::Vector3d side = level.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d up = side.cross(level).normalized();
  const double c = std::cos(30.0 * kDeg);
  const double n = std::sin(30.0 * kDeg);
  std::vector<planning::ObstacleSphere> things{{centre + 0.12 * level, 0.01, "on the straight pull"}};
  for (const Eigen::Vector3d& off : {Eigen::Vector3d(-up), Eigen::Vector3d(up), Eigen::Vector3d(side), Eigen::Vector3d(-side),
                                     Eigen::Vector3d((up + side).normalized()), Eigen::Vector3d((up - side).normalized())}) {
    things.push_back({centre + 0.15 * (c * level + n * off), 0.01, "on a pull"});
  }
  const std::vector<ArmSkills::Pull> pulls = plain.skills.pulls(level, centre, 0.03, 0.15, things);
  ASSERT_EQ(pulls.size(), 9U);
  const ArmSkills::Pull& first = pulls.front();
  EXPECT_NEAR(std::acos(std::clamp(first.direction.dot(level), -1.0, 1.0)), 30.0 * kDeg, 1e-6);
  EXPECT_LT(first.direction.z(), level.z() - 0.2) << first.name << " does not lead down";
  EXPECT_GT(std::abs(first.direction.dot(side)), 0.2) << first.name << " does not lead to a side";
  // Clear of every one of them along the whole pull, as the distance from the segment says.
  for (const planning::ObstacleSphere& t : things) {
    const Eigen::Vector3d end = centre + 0.15 * first.direction;
    const double u = std::clamp((t.centre - centre).dot(end - centre) / (end - centre).squaredNorm(), 0.0, 1.0);
    EXPECT_GT((t.centre - (centre + u * (end - centre))).norm() - 0.03 - t.radius, 0.01) << first.name << " meets " << t.name;
  }
  EXPECT_GE(first.clearance_m, 0.01);
  EXPECT_LT(pulls.back().clearance_m, 0.0);
  std::vector<std::string> names;
  for (const ArmSkills::Pull& p : pulls) names.push_back(p.name);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(std::unique(names.begin(), names.end()), names.end()) << "two pulls share a name in the motion log";
}

/// Frames taken at `at` show a vertical bark strip (a twig) `width_px` wide round the image's
/// middle column at `mm`, leaves and no depth elsewhere; frames taken anywhere else show nothing
/// with depth: the twig stays where the first look put it.
class FakeTwigDriver : public FakePaintedFrameDriver {
 public:
  FakeTwigDriver(const core::JointVector6& q0, std::uint16_t mm, int width_px)
      : FakePaintedFrameDriver(q0), at_(q0), mm_(mm), width_px_(width_px) {}

 protected:
  void paint(CameraFrame& frame) const override {
    const int w = frame.intrinsics.width;
    const int h = frame.intrinsics.height;
    frame.bgr = cv::Mat(h, w, CV_8UC3, cv::Scalar(44, 101, 60));
    if ((frame.joints - at_).cwiseAbs().maxCoeff() < 1e-4) {
      const cv::Rect strip(w / 2 - width_px_ / 2, 0, width_px_, h);
      frame.bgr(strip).setTo(cv::Scalar(66, 77, 89));
      frame.depth_mm(strip).setTo(cv::Scalar(mm_));
    }
  }

 private:
  core::JointVector6 at_;
  std::uint16_t mm_;
  int width_px_;
};

/// 14 px at 0.24 m: a 5.5 mm twig before the camera at the start pose.
struct TwigRig : PaintedRig<FakeTwigDriver> {
  explicit TwigRig(double twig_clearance_m) : PaintedRig(configFor(twig_clearance_m), std::uint16_t{240}, 14) {}
  static ArmConfig configFor(double twig_clearance_m) {
    ArmConfig c = graspConfig(true);
    c.wood_map.voxel_m = 0.01;
    c.wood_map.twig_max_width_m = 0.016;
    c.wood_map.twig_clearance_m = twig_clearance_m;
    return c;
  }
};

TEST(ArmSkillsWoodTest, AnApproachPassesATwigByItsAppleButOtherMovesKeepOffIt) {
  for (const double clearance : {0.25, 0.0}) {
    SCOPED_TRACE("twig_clearance_m " + std::to_string(clearance));
    TwigRig rig(clearance);
    const SkillOutcome scan = rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0});
    ASSERT_TRUE(scan.succeeded()) << scan.reason;
    ASSERT_NE(rig.skills.woodMap(), nullptr);
    const Eigen::Isometry3d camera = rig.skills.poses().worldTCamera(rig.config.initial_q);
    const Eigen::Vector3d ahead = camera.linear().col(2);
    const Eigen::Vector3d on_twig = camera * Eigen::Vector3d(0.0, 0.0, 0.245);
    ASSERT_TRUE(rig.skills.woodMap()->occupied(on_twig));
    EXPECT_TRUE(rig.skills.woodMap()->twig(on_twig));
    // The apple 16 cm behind the twig: outside target_clearance_m, inside twig_clearance_m.
    const Eigen::Vector3d apple = camera.translation() + 0.40 * ahead;
    rig.perception.apples = {apple};
    rig.driver.seals = [&](const core::JointVector6& q) {
      return std::abs((apple - rig.skills.poses().worldTTcp(q).translation()).norm() - 0.04) <= 0.012;
    };
    const SkillOutcome approach = rig.skills.run(ArmTask{3, SkillKind::kApproachAndGrasp, {}, apple, 0.08});
    ASSERT_TRUE(approach.succeeded()) << approach.reason << " | " << rig.skills.motionTimings();
    const std::string timings = rig.skills.motionTimings();
    if (clearance > 0.0) {
      // Straight on, through the twig: the first line, not turned.
      EXPECT_NE(timings.find("twig voxel(s) by the apple left out"), std::string::npos) << timings;
      EXPECT_EQ(timings.find("approached along axis"), std::string::npos) << timings;
    } else {
      // The twig refused the straight line: another axis, with the wrist turned.
      EXPECT_EQ(timings.find("twig voxel(s)"), std::string::npos) << timings;
      EXPECT_NE(timings.find("approached along axis"), std::string::npos) << timings;
    }
    // PLACE has the twig back (its obstacles are rebuilt without leaving it out): only the
    // approach may pass it.
    const SkillOutcome place = rig.skills.run(ArmTask{4, SkillKind::kPlace, {}, std::nullopt, 0.0});
    EXPECT_TRUE(place.succeeded()) << place.reason;
    if (clearance > 0.0) {
      EXPECT_NE(rig.skills.motionTimings().find("wood map "), std::string::npos) << rig.skills.motionTimings();
      EXPECT_EQ(rig.skills.motionTimings().find("twig voxel(s)"), std::string::npos) << rig.skills.motionTimings();
    }
  }
}

TEST(ArmSkillsWoodTest, WoodSeenAtAViewpointBlocksTheMoveThroughIt) {
  WoodRig rig(true);
  const SkillOutcome scan = rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0});
  ASSERT_TRUE(scan.succeeded()) << scan.reason;
  ASSERT_NE(rig.skills.woodMap(), nullptr);
  EXPECT_GT(rig.skills.woodMap()->size(), 20U);
  const std::size_t sent = rig.driver.trajectories.size();
  const SkillOutcome through = rig.skills.run(intoTheWall(rig.skills, rig.config.initial_q));
  EXPECT_FALSE(through.succeeded());
  EXPECT_NE(through.reason.find("touches the tree (wood map, "), std::string::npos) << through.reason;
  EXPECT_EQ(rig.driver.trajectories.size(), sent);  // nothing was sent
}

TEST(ArmSkillsWoodTest, WithoutTheMapTheSameMoveIsPlanned) {
  WoodRig rig(false);
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
  EXPECT_EQ(rig.skills.woodMap(), nullptr);
  const SkillOutcome through = rig.skills.run(intoTheWall(rig.skills, rig.config.initial_q));
  EXPECT_TRUE(through.succeeded()) << through.reason;
}

TEST(ArmSkillsWoodTest, WoodTheForearmStoppedOnUnseenIsMarkedAndTheSameMoveIsNotSentAgain) {
  ArmConfig config = graspConfig(true);
  core::JointVector6 viewpoint = config.initial_q;
  viewpoint[2] += 0.25;
  config.scan_viewpoints = {config.initial_q, viewpoint};
  WoodRig rig(config, 300, 640);  // frames without depth: no camera maps any wood
  // A branch behind the links: the elbow gets no nearer its goal than 0.035 rad (less than
  // twice the arrival tolerance, as the sim's bending branches hold it), the rest of the arm is
  // where the trajectory has it.
  const double branch = viewpoint[2] - 0.035;
  rig.driver.blocks = [&](const core::JointVector6& q) { return q[2] > branch; };
  const SkillOutcome first = rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0});
  const std::size_t blocked = first.reason.find("blocked: the arm stopped");
  ASSERT_NE(blocked, std::string::npos) << first.reason;
  EXPECT_NE(first.reason.find("just ahead of forearm_link marked as wood"), std::string::npos) << first.reason;
  ASSERT_NE(rig.skills.woodMap(), nullptr);
  EXPECT_EQ(rig.skills.woodMap()->size(), 0U);
  EXPECT_GT(rig.skills.feltWood().size(), 10U);
  // It stopped pushing about a second after the trajectory ended, not after the settle timeout.
  const std::size_t after = first.reason.find(" after ", blocked);
  ASSERT_NE(after, std::string::npos) << first.reason;
  const planning::JointTrajectory& sent_first = rig.driver.trajectories.back();
  EXPECT_LT(std::stod(first.reason.substr(after + 7)), sent_first.duration() + 0.5 * rig.config.motion.settle_timeout_s)
      << first.reason;
  // From the start again, the same viewpoint: its goal puts the forearm into what it felt, so
  // no trajectory to it is sent.
  rig.driver.blocks = nullptr;
  rig.driver.holdPosition(rig.config.initial_q);
  rig.driver.waitFor(0.1);
  const std::size_t sent = rig.driver.trajectories.size();
  const SkillOutcome again = rig.skills.run(ArmTask{2, SkillKind::kScan, {}, std::nullopt, 0.0});
  EXPECT_NE(again.reason.find("felt by the links"), std::string::npos) << again.reason;
  for (std::size_t i = sent; i < rig.driver.trajectories.size(); ++i) {
    const planning::JointTrajectory& t = rig.driver.trajectories[i];
    EXPECT_GT((t.sample(t.duration()).position - viewpoint).cwiseAbs().maxCoeff(), 0.03) << again.reason;
  }
}

TEST(ArmSkillsWoodTest, AnArmHeldFarBehindItsTrajectoryIsBlockedButMarksNoWood) {
  ArmConfig config = graspConfig(true);
  core::JointVector6 viewpoint = config.initial_q;
  viewpoint[2] += 0.5;
  config.scan_viewpoints = {config.initial_q, viewpoint};
  WoodRig rig(config, 300, 640);
  // Held a fifth of the way: where the trajectory has the arm when it gives up is far from where
  // it stands, and that error says little about which way the links were pushing.
  const double branch = config.initial_q[2] + 0.1;
  rig.driver.blocks = [&](const core::JointVector6& q) { return q[2] > branch; };
  const SkillOutcome scan = rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0});
  EXPECT_NE(scan.reason.find("blocked: the arm stopped"), std::string::npos) << scan.reason;
  EXPECT_EQ(scan.reason.find("marked as wood"), std::string::npos) << scan.reason;
  EXPECT_TRUE(rig.skills.feltWood().empty());
}

/// A Grasp arm that scanned from its start pose, backed off 0.15 m along the tool and moved
/// back in: its trail leads out, as from an apple in the canopy. `post`: a fixed box in the way.
struct InAndOutRig {
  InAndOutRig(const Eigen::Vector3d& drop, std::optional<Eigen::Vector3d> post, bool holding = true)
      : rig(configFor(drop, post), 0, 0), poses(rig.model, rig.config.world_T_base) {
    EXPECT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kScan, {}, std::nullopt, 0.0}).succeeded());
    EXPECT_TRUE(rig.skills.run(ArmTask{2, SkillKind::kRetreat, {}, std::nullopt, 0.0}).succeeded());
    outside = rig.driver.joints()->position;
    const Eigen::Vector3d in = poses.worldTTcp(rig.config.initial_q).translation();
    EXPECT_TRUE(rig.skills.run(ArmTask{3, SkillKind::kMoveAlong, {in}, std::nullopt, 0.0}).succeeded());
    rig.driver.seals = [holding](const core::JointVector6&) { return holding; };
    rig.driver.setVacuum(true);
  }
  static ArmConfig configFor(const Eigen::Vector3d& drop, std::optional<Eigen::Vector3d> post) {
    ArmConfig c = graspConfig(false);
    c.bin_drop_xyz = drop;
    if (post) c.fixed_boxes.push_back({"a post", *post, Eigen::Vector3d(0.08, 0.08, 0.08)});
    return c;
  }
  WoodRig rig;
  CameraPoseModel poses;
  core::JointVector6 outside;
};

const Eigen::Vector3d kDrop(-0.385, -0.72, 1.20);  // the shipped grasp_arm.yaml's
/// Beside the cup at the "in" pose (TCP (-0.47, -0.145, 1.45)): the straight turn towards the
/// bin from there sweeps the tool through it, the turn from 0.15 m further back does not.
const Eigen::Vector3d kPost(-0.45, -0.30, 1.45);

TEST(ArmSkillsWoodTest, PlaceBacksOutTheWayItCameWhenTheStraightMoveToTheBinIsBlocked) {
  // The cup empty, so that the links alone must clear the post (a held apple needs more room:
  // ArmSkillsTest.PlaceChecksTheHeldApple...); PLACE then reports the apple lost, after the
  // same moves.
  InAndOutRig in(kDrop, kPost, false);
  WoodRig& rig = in.rig;
  const core::JointVector6 left = rig.driver.joints()->position;
  std::optional<Eigen::Vector3d> released_at;
  rig.driver.on_wait = [&](double) {
    if (!released_at && !rig.driver.vacuum_commands.empty() && !rig.driver.vacuum_commands.back()) {
      released_at = in.poses.worldTTcp(rig.driver.joints()->position).translation();
    }
  };
  const std::size_t sent = rig.driver.trajectories.size();
  const SkillOutcome outcome = rig.skills.run(ArmTask{4, SkillKind::kPlace, {}, std::nullopt, 0.0});
  EXPECT_NE(outcome.reason.find("lost on the way to the bin"), std::string::npos) << outcome.reason;
  ASSERT_TRUE(released_at.has_value());
  EXPECT_LT((*released_at - kDrop).norm(), 0.01);
  // Out to where it came from, straight to the bin, straight back, and in again: every move
  // one straight segment, none a detour through space no camera looked at.
  const auto& t = rig.driver.trajectories;
  ASSERT_EQ(t.size(), sent + 4);
  for (std::size_t i = sent; i < t.size(); ++i) EXPECT_EQ(t[i].segments.size(), 1U) << "move " << i - sent;
  EXPECT_LT((t[sent].segments.back().to - in.outside).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((t[sent + 2].segments.back().to - in.outside).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_FALSE(rig.driver.gripper()->holding);
  EXPECT_LT((rig.driver.joints()->position - left).cwiseAbs().maxCoeff(), 0.02);
}

TEST(ArmSkillsWoodTest, APlaceThatBeginsWithTheHeldAppleInMappedWoodClearsWhereTheAppleIsAndGoes) {
  ArmConfig config = graspConfig(true);
  config.bin_drop_xyz = kDrop;
  const CameraPoseModel poses(core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf")), config.world_T_base);
  // An apple the arm did not measure is taken to be 4.25 cm in radius, its skin at the TCP.
  constexpr double kRadius = 0.0425;
  const Eigen::Isometry3d tcp = poses.worldTTcp(config.initial_q);
  const Eigen::Vector3d held = tcp * Eigen::Vector3d(0.0, 0.0, kRadius);
  // Seen from RETREAT's pose (too near for the D435 from the pose itself), bark runs through
  // the middle of where the held apple will hang.
  Eigen::Isometry3d back = Eigen::Isometry3d::Identity();
  back.translation() = -config.grasp.retreat_m * tcp.linear().col(2);
  const Eigen::Vector3d in_camera = (back * poses.worldTCamera(config.initial_q)).inverse() * held;
  WoodRig rig(config, static_cast<std::uint16_t>(std::lround(in_camera.z() * 1000.0)), 0);
  ASSERT_TRUE(rig.skills.run(ArmTask{1, SkillKind::kRetreat, {}, std::nullopt, 0.0}).succeeded());
  const Eigen::Vector3d from = poses.worldTTcp(rig.driver.joints()->position).translation();
  ASSERT_TRUE(rig.skills.run(ArmTask{2, SkillKind::kMoveAlong, {from}, std::nullopt, 0.0}).succeeded());
  ASSERT_TRUE(rig.skills.run(ArmTask{3, SkillKind::kMoveAlong, {tcp.translation()}, std::nullopt, 0.0}).succeeded());
  const WoodMap* map = rig.skills.woodMap();
  ASSERT_NE(map, nullptr);
  const auto inside = [&] {
    const std::vector<Eigen::Vector3d> voxels = map->map().voxelCentres();
    return std::count_if(voxels.begin(), voxels.end(), [&](const Eigen::Vector3d& v) { return (v - held).norm() < kRadius; });
  };
  ASSERT_GT(inside(), 0);
  rig.driver.seals = [](const core::JointVector6&) { return true; };
  rig.driver.setVacuum(true);
  const SkillOutcome outcome = rig.skills.run(ArmTask{4, SkillKind::kPlace, {}, std::nullopt, 0.0});
  EXPECT_EQ(outcome.reason.find("start invalid"), std::string::npos) << outcome.reason;
  EXPECT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_EQ(inside(), 0);
}

TEST(ArmSkillsWoodTest, PlaceGoesStraightToTheBinWhenNothingIsInTheWay) {
  InAndOutRig in(kDrop, std::nullopt);
  const std::size_t sent = in.rig.driver.trajectories.size();
  const SkillOutcome outcome = in.rig.skills.run(ArmTask{4, SkillKind::kPlace, {}, std::nullopt, 0.0});
  ASSERT_TRUE(outcome.succeeded()) << outcome.reason;
  EXPECT_EQ(outcome.reason.find("the way it came"), std::string::npos) << outcome.reason;
  EXPECT_EQ(in.rig.driver.trajectories.size(), sent + 2);
}

TEST(ArmSkillsWoodTest, ADropPointWithoutIkFailsWhereTheArmStands) {
  InAndOutRig in(Eigen::Vector3d(-0.30, -0.30, 1.45), kPost);  // no IK solution within the limits
  const std::size_t sent = in.rig.driver.trajectories.size();
  const SkillOutcome outcome = in.rig.skills.run(ArmTask{4, SkillKind::kPlace, {}, std::nullopt, 0.0});
  EXPECT_FALSE(outcome.succeeded());
  EXPECT_NE(outcome.reason.find("no IK solution"), std::string::npos) << outcome.reason;
  EXPECT_EQ(in.rig.driver.trajectories.size(), sent);  // it did not back out for nothing
  EXPECT_TRUE(in.rig.driver.gripper()->holding);
  EXPECT_TRUE(outcome.holding_apple);  // the coordinator has it placed again
  ASSERT_FALSE(in.rig.driver.vacuum_commands.empty());
  EXPECT_TRUE(in.rig.driver.vacuum_commands.back()) << "the apple is kept in the cup";

  // The same failure with the cup empty switches the vacuum off: a cup left sucking picks up
  // the next apple it brushes.
  InAndOutRig empty(Eigen::Vector3d(-0.30, -0.30, 1.45), kPost, false);
  const SkillOutcome nothing = empty.rig.skills.run(ArmTask{4, SkillKind::kPlace, {}, std::nullopt, 0.0});
  EXPECT_FALSE(nothing.succeeded());
  EXPECT_FALSE(nothing.holding_apple);
  ASSERT_FALSE(empty.rig.driver.vacuum_commands.empty());
  EXPECT_FALSE(empty.rig.driver.vacuum_commands.back());
}

TEST(ArmSkillsWoodTest, AFixedBoxIsNamedWhenItBlocksAMove) {
  const ArmConfig plain = graspConfig(false);
  const WoodRig probe(plain, 0, 0);
  const Eigen::Isometry3d tcp = probe.skills.poses().worldTTcp(plain.initial_q);
  // A post 0.1 m ahead of the cup, on the line of a move 0.15 m along the tool.
  WoodRig rig(InAndOutRig::configFor(kDrop, tcp.translation() + 0.1 * tcp.linear().col(2)), 0, 0);
  const SkillOutcome into = rig.skills.run(
      ArmTask{1, SkillKind::kMoveAlong, {tcp.translation() + 0.15 * tcp.linear().col(2)}, std::nullopt, 0.0});
  EXPECT_FALSE(into.succeeded());
  EXPECT_NE(into.reason.find("touches a post"), std::string::npos) << into.reason;
}

}  // namespace
}  // namespace coharvest::control
