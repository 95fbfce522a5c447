// The pure parts of coharvest_sim's streaming loop: trajectories, schedules, pacing.
#include "coharvest/sim/sim_control.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <stdexcept>

#include "coharvest/core/resource_paths.hpp"

namespace coharvest::sim {
namespace {

using ::testing::HasSubstr;

core::JointVector6 all(double value) { return core::JointVector6::Constant(value); }

TrajectoryKnot knot(double t, double value) {
  TrajectoryKnot k;
  k.time_from_start_s = t;
  k.positions = all(value);
  return k;
}

TEST(TrajectoryFollower, MovesLinearlyFromTheStartPositionThroughTheKnotsAndHoldsTheLast) {
  TrajectoryFollower follower;
  EXPECT_FALSE(follower.targetAt(1.0).has_value());
  follower.start(10.0, all(0.0), {knot(1.0, 1.0), knot(3.0, -1.0)});
  ASSERT_TRUE(follower.active());
  EXPECT_TRUE(follower.targetAt(9.0)->isApprox(all(0.0)));  // before the start: where it was
  EXPECT_TRUE(follower.targetAt(10.0)->isApprox(all(0.0)));
  EXPECT_NEAR((*follower.targetAt(10.25))[0], 0.25, 1e-12);
  EXPECT_NEAR((*follower.targetAt(11.0))[3], 1.0, 1e-12);
  EXPECT_NEAR((*follower.targetAt(12.0))[5], 0.0, 1e-12);
  EXPECT_NEAR((*follower.targetAt(12.5))[2], -0.5, 1e-12);
  EXPECT_NEAR((*follower.targetAt(20.0))[1], -1.0, 1e-12);
  EXPECT_FALSE(follower.finishedAt(12.999));
  EXPECT_TRUE(follower.finishedAt(13.0));
  EXPECT_DOUBLE_EQ(follower.endTime(), 13.0);
}

TEST(TrajectoryFollower, FollowsTheCubicThroughKnotsWithVelocities) {
  TrajectoryFollower follower;
  TrajectoryKnot a = knot(0.0, 0.0);
  TrajectoryKnot b = knot(2.0, 1.0);
  a.velocities = all(0.0);
  b.velocities = all(0.0);
  follower.start(0.0, all(0.0), {a, b});
  // Rest-to-rest cubic: half way at the middle, a quarter of the way only after a third.
  EXPECT_NEAR((*follower.targetAt(1.0))[0], 0.5, 1e-12);
  const double s = 0.5 / 2.0;
  EXPECT_NEAR((*follower.targetAt(0.5))[0], 3 * s * s - 2 * s * s * s, 1e-12);
  EXPECT_LT((*follower.targetAt(0.5))[0], 0.25);
}

TEST(TrajectoryFollower, ItsVelocityIsTheSlopeOfItsTargets) {
  TrajectoryFollower follower;
  EXPECT_FALSE(follower.velocityAt(0.0).has_value());
  TrajectoryKnot a = knot(0.5, 0.3);
  TrajectoryKnot b = knot(1.5, 1.0);
  TrajectoryKnot c = knot(2.0, 0.8);  // no velocity: linear from b
  a.velocities = all(0.9);
  b.velocities = all(-0.4);
  follower.start(10.0, all(0.0), {a, b, c});
  EXPECT_TRUE(follower.velocityAt(9.0)->isZero());   // before the start
  EXPECT_TRUE(follower.velocityAt(13.0)->isZero());  // holding the last knot
  // Before the first knot, between the cubic's knots and on the linear piece: the central
  // difference of the targets.
  for (const double t : {10.2, 10.5001, 10.8, 11.2, 11.4999, 11.7, 11.9}) {
    constexpr double h = 1e-6;
    const double slope = ((*follower.targetAt(t + h))[0] - (*follower.targetAt(t - h))[0]) / (2 * h);
    EXPECT_NEAR((*follower.velocityAt(t))[0], slope, 1e-5) << "at t = " << t;
  }
  // The cubic leaves and meets its knots at their velocities.
  EXPECT_NEAR((*follower.velocityAt(10.5 + 1e-9))[2], 0.9, 1e-6);
  EXPECT_NEAR((*follower.velocityAt(11.5 - 1e-9))[4], -0.4, 1e-6);
}

TEST(TrajectoryFollower, AFirstKnotAtTimeZeroIsTheTargetAtOnce) {
  TrajectoryFollower follower;
  follower.start(5.0, all(0.0), {knot(0.0, 0.7)});
  EXPECT_TRUE(follower.targetAt(5.0)->isApprox(all(0.7)));
  EXPECT_TRUE(follower.finishedAt(5.0));
}

TEST(TrajectoryFollower, ANewTrajectoryReplacesTheOldOneAndCancelStops) {
  TrajectoryFollower follower;
  follower.start(0.0, all(0.0), {knot(1.0, 1.0)});
  follower.start(0.5, all(0.2), {knot(1.0, -1.0)});
  EXPECT_NEAR((*follower.targetAt(1.0))[0], 0.5 * 0.2 + 0.5 * -1.0, 1e-12);
  follower.cancel();
  EXPECT_FALSE(follower.active());
  EXPECT_FALSE(follower.targetAt(1.0).has_value());
}

TEST(TrajectoryFollower, RefusesEmptyOrNonIncreasingTimes) {
  TrajectoryFollower follower;
  EXPECT_THROW(follower.start(0.0, all(0.0), {}), std::invalid_argument);
  try {
    follower.start(0.0, all(0.0), {knot(1.0, 0.0), knot(1.0, 0.0)});
    FAIL() << "accepted repeated times";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("points[1].time_from_start is 1 s"));
  }
  EXPECT_THROW(follower.start(0.0, all(0.0), {knot(-0.1, 0.0)}), std::invalid_argument);
  EXPECT_FALSE(follower.active());
}

TEST(FixedRateSchedule, FiresOncePerPeriodAtExactMultiplesWhateverTheStep) {
  FixedRateSchedule schedule(125.0);
  int fired = 0;
  double t = 0.0;
  for (int i = 0; i < 9999; ++i) {  // 10 s of 1 kHz steps less one, accumulated as the world does
    t += 0.001;
    fired += schedule.due(t) ? 1 : 0;
  }
  // Ticks at 0, 8 ms, ..., 9.992 s: t starts after the tick at 0, which the first step takes.
  EXPECT_EQ(fired, 1250);
  EXPECT_EQ(schedule.missed(), 0U);
}

TEST(FixedRateSchedule, FifteenHertzOnAMillisecondStepHasNoDrift) {
  FixedRateSchedule schedule(15.0);
  std::vector<double> times;
  double t = 0.0;
  for (int i = 0; i < 59999; ++i) {  // 60 s less a step
    t += 0.001;
    if (schedule.due(t)) times.push_back(t);
  }
  ASSERT_EQ(times.size(), 900U);
  // Each frame is taken at the first step at or after k / 15 s.
  for (std::size_t k = 1; k < times.size(); ++k) {
    EXPECT_GE(times[k] + 1e-9, static_cast<double>(k) / 15.0);
    EXPECT_LT(times[k], static_cast<double>(k) / 15.0 + 0.001 + 1e-9);
  }
}

TEST(FixedRateSchedule, ALongStepFiresOnceAndCountsTheRestAsMissed) {
  FixedRateSchedule schedule(10.0);
  EXPECT_TRUE(schedule.due(0.0));
  EXPECT_FALSE(schedule.due(0.05));
  EXPECT_TRUE(schedule.due(0.35));  // ticks 0.1, 0.2, 0.3
  EXPECT_EQ(schedule.missed(), 2U);
  EXPECT_NEAR(schedule.nextDue(), 0.4, 1e-12);
  EXPECT_THROW(FixedRateSchedule(0.0), std::invalid_argument);
}

TEST(RealTimePacer, WaitsForTheWallClockAtTheAskedFactor) {
  RealTimePacer pacer(2.0);
  pacer.anchor(10.0, 100.0);
  EXPECT_NEAR(pacer.waitBefore(11.0, 100.0), 0.5, 1e-12);  // 1 sim s at 2x: 0.5 wall s
  EXPECT_NEAR(pacer.waitBefore(11.0, 100.5), 0.0, 1e-12);
  RealTimePacer fastest(0.0);
  EXPECT_EQ(fastest.waitBefore(1e6, 0.0), 0.0);
}

TEST(RealTimePacer, FallingBehindReanchorsInsteadOfRushing) {
  RealTimePacer pacer(1.0, 0.05);
  pacer.anchor(0.0, 0.0);
  EXPECT_EQ(pacer.waitBefore(1.0, 1.2), 0.0);  // 0.2 s late: re-anchored at (1.0, 1.2)
  EXPECT_EQ(pacer.reanchors(), 1U);
  EXPECT_NEAR(pacer.waitBefore(1.1, 1.2), 0.1, 1e-12);  // the asked pace from there on
  EXPECT_THROW(RealTimePacer(-1.0), std::invalid_argument);
}

TEST(RealTimeFactorMeter, ReportsSimSecondsPerWallSecondOverItsWindow) {
  RealTimeFactorMeter meter(2.0);
  EXPECT_EQ(meter.factor(), 0.0);
  for (int i = 0; i <= 100; ++i) {
    const double wall = 0.1 * i;
    // Twice real time for the first 5 s, then half.
    const double sim = wall <= 5.0 ? 2.0 * wall : 10.0 + 0.5 * (wall - 5.0);
    meter.sample(sim, wall);
  }
  EXPECT_NEAR(meter.factor(), 0.5, 1e-9);
}

TEST(JointLimitViolation, NamesTheJointItsValueAndItsLimits) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  EXPECT_TRUE(jointLimitViolation(model, all(0.1), "command").empty());
  core::JointVector6 q = all(0.0);
  q[2] = 4.0;  // the UR5's elbow turns +-pi
  const std::string message = jointLimitViolation(model, q, "command");
  EXPECT_THAT(message, HasSubstr("command: joint '" + model.joints()[2].name + "' is 4 rad; its limits are ["));
}

}  // namespace
}  // namespace coharvest::sim
