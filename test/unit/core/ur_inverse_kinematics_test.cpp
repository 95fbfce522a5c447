#include "coharvest/core/ur_inverse_kinematics.hpp"

#include <fstream>
#include <numbers>
#include <random>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "ur5_test_support.hpp"

namespace coharvest::core {
namespace {

using ::testing::HasSubstr;
using testing::replaceOnce;
using testing::shippedUr5;
using testing::shippedUrdfText;

constexpr double kPi = std::numbers::pi;
constexpr double kPositionTolerance = 1e-6;  // m
constexpr double kRotationTolerance = 1e-6;  // Frobenius norm of the rotation difference

double angularDistance(const JointVector6& a, const JointVector6& b) {
  double sum = 0.0;
  for (int i = 0; i < 6; ++i) {
    const double d = wrapToPi(a[i] - b[i]);
    sum += d * d;
  }
  return std::sqrt(sum);
}

JointVector6 randomJoints(std::mt19937& generator, double range = kPi) {
  std::uniform_real_distribution<double> angle(-range, range);
  JointVector6 q;
  for (int j = 0; j < 6; ++j) {
    q[j] = angle(generator);
  }
  return q;
}

// Every solution must reproduce the target through the URDF's own forward kinematics (not the
// solver's DH model), so an error in the identification cannot hide.
void expectAllSolutionsReach(const RobotModel& model, const UrInverseKinematics& solver, const JointVector6& q,
                             const std::string& tip, bool expect_original) {
  const Eigen::Isometry3d target = model.pose(q, tip, "base");
  const std::vector<JointVector6> solutions = solver.solveAll(target, q[5]);
  ASSERT_FALSE(solutions.empty()) << "no solution for a pose reached by q = " << q.transpose();
  EXPECT_LE(solutions.size(), 8U);
  bool found_original = false;
  for (const JointVector6& solution : solutions) {
    const Eigen::Isometry3d reached = model.pose(solution, tip, "base");
    EXPECT_LT((reached.translation() - target.translation()).norm(), kPositionTolerance)
        << "q = " << q.transpose() << " solution = " << solution.transpose();
    EXPECT_LT((reached.linear() - target.linear()).norm(), kRotationTolerance)
        << "q = " << q.transpose() << " solution = " << solution.transpose();
    found_original = found_original || angularDistance(solution, q) < 1e-6;
  }
  if (expect_original) {
    EXPECT_TRUE(found_original) << "the configuration itself is not among the solutions: q = " << q.transpose();
  }
}

TEST(UrInverseKinematics, IdentifiesUniversalRobotsDhTable) {
  const UrInverseKinematics solver(shippedUr5());
  const UrDhParameters& dh = solver.dh();
  EXPECT_NEAR(dh.d1, 0.089159, 1e-12);
  EXPECT_NEAR(dh.a2, -0.42500, 1e-12);
  EXPECT_NEAR(dh.a3, -0.39225, 1e-12);
  EXPECT_NEAR(dh.d4, 0.10915, 1e-12);
  EXPECT_NEAR(dh.d5, 0.09465, 1e-12);
  EXPECT_NEAR(dh.d6, 0.0823, 1e-12);
}

TEST(UrInverseKinematics, ForwardOfTheIdentifiedModelMatchesUrDh) {
  const UrInverseKinematics solver(shippedUr5());
  std::mt19937 generator(3);
  for (int trial = 0; trial < 20; ++trial) {
    const JointVector6 q = randomJoints(generator, 2.0 * kPi);
    EXPECT_TRUE(solver.forward(q).isApprox(testing::universalRobotsDhForward(q), 1e-12));
  }
}

TEST(UrInverseKinematics, RoundTripsTenThousandRandomPoses) {
  const RobotModel& model = shippedUr5();
  const UrInverseKinematics solver(model);
  std::mt19937 generator(20240613);
  for (int trial = 0; trial < 10000; ++trial) {
    const JointVector6 q = randomJoints(generator);
    // Away from the wrist singularity the original configuration must come back exactly.
    const bool regular = std::abs(std::sin(q[4])) > 1e-3;
    expectAllSolutionsReach(model, solver, q, "tool0", regular);
    if (::testing::Test::HasFailure()) {
      break;  // one bad pose is enough to read; ten thousand are not
    }
  }
}

TEST(UrInverseKinematics, RoundTripsNearTheWristSingularity) {
  const RobotModel& model = shippedUr5();
  const UrInverseKinematics solver(model);
  std::mt19937 generator(5);
  for (const double q5 : {0.0, 1e-12, -1e-9, 1e-7, -1e-5, 1e-3, kPi, kPi - 1e-8, -kPi + 1e-6}) {
    for (int trial = 0; trial < 50; ++trial) {
      JointVector6 q = randomJoints(generator);
      q[4] = q5;
      expectAllSolutionsReach(model, solver, q, "tool0", false);
    }
  }
}

TEST(UrInverseKinematics, RoundTripsNearTheShoulderSingularity) {
  // q2 = -pi/2, q3 = 0, q4 = pi/2 puts the wrist centre at radius d4 from joint 1's axis, where
  // the two shoulder solutions merge.
  const RobotModel& model = shippedUr5();
  const UrInverseKinematics solver(model);
  std::mt19937 generator(9);
  for (const double offset : {0.0, 1e-10, -1e-7, 1e-5, -1e-3}) {
    for (int trial = 0; trial < 50; ++trial) {
      JointVector6 q = randomJoints(generator);
      q[1] = -kPi / 2 + offset;
      q[2] = 0.0;
      q[3] = kPi / 2 - offset;
      expectAllSolutionsReach(model, solver, q, "tool0", false);
    }
  }
}

TEST(UrInverseKinematics, RoundTripsNearTheElbowSingularity) {
  const RobotModel& model = shippedUr5();
  const UrInverseKinematics solver(model);
  std::mt19937 generator(13);
  for (const double q3 : {0.0, 1e-9, -1e-6, 1e-3}) {
    for (int trial = 0; trial < 50; ++trial) {
      JointVector6 q = randomJoints(generator);
      q[2] = q3;
      expectAllSolutionsReach(model, solver, q, "tool0", false);
    }
  }
}

TEST(UrInverseKinematics, SolvesForFramesBeyondTheFlange) {
  const RobotModel& model = shippedUr5();
  for (const char* tip : {"tcp", "flange", "camera_color_optical_frame"}) {
    const UrInverseKinematics solver(model, "base", tip);
    std::mt19937 generator(17);
    for (int trial = 0; trial < 300; ++trial) {
      const JointVector6 q = randomJoints(generator);
      expectAllSolutionsReach(model, solver, q, tip, std::abs(std::sin(q[4])) > 1e-3);
    }
  }
}

TEST(UrInverseKinematics, NearestReturnsTheConfigurationItCameFrom) {
  const RobotModel& model = shippedUr5();
  const UrInverseKinematics solver(model);
  std::mt19937 generator(19);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (int trial = 0; trial < 500; ++trial) {
    JointVector6 q = randomJoints(generator, 2.0 * kPi);
    q[2] = std::clamp(q[2], -kPi + 0.05, kPi - 0.05);
    if (std::abs(std::sin(q[4])) < 0.05) {
      continue;
    }
    JointVector6 near = q;
    for (int j = 0; j < 6; ++j) {
      near[j] += noise(generator);
    }
    const std::optional<JointVector6> nearest = solver.nearest(model.pose(q, "tool0", "base"), near);
    ASSERT_TRUE(nearest.has_value());
    // Not just equal modulo 2 pi: the same whole turn as the arm is in.
    EXPECT_LT((*nearest - q).norm(), 1e-6) << "q = " << q.transpose() << " got " << nearest->transpose();
  }
}

TEST(UrInverseKinematics, SolveNearIsSortedAndInsideLimits) {
  const RobotModel& model = shippedUr5();
  const UrInverseKinematics solver(model);
  std::mt19937 generator(23);
  for (int trial = 0; trial < 200; ++trial) {
    const JointVector6 q = randomJoints(generator);
    const JointVector6 near = randomJoints(generator, 2.0 * kPi);
    const std::vector<JointVector6> solutions = solver.solveNear(model.pose(q, "tool0", "base"), near);
    ASSERT_FALSE(solutions.empty());
    for (std::size_t i = 0; i < solutions.size(); ++i) {
      EXPECT_TRUE(model.withinLimits(solutions[i]));
      if (i > 0) {
        EXPECT_LE((solutions[i - 1] - near).norm(), (solutions[i] - near).norm() + 1e-12);
      }
    }
  }
}

TEST(UrInverseKinematics, ASolutionAHairPastALimitIsPutOnTheLimitNotPast) {
  // wrist_3 a rounding error beyond -2 pi: the solution nearest it is within the limits exactly
  // (no tolerance), which is what a controller checks.
  const RobotModel& model = shippedUr5();
  const UrInverseKinematics solver(model);
  const double lower = model.joints()[5].limits.lower;
  int at_limit = 0;
  for (int k = 1; k <= 20; ++k) {
    JointVector6 q;
    q << 0.3, -1.2, 1.5, -1.8, -1.5708, lower - 4e-14 * k;
    const std::vector<JointVector6> solutions = solver.solveNear(model.pose(q, "tool0", "base"), q);
    ASSERT_FALSE(solutions.empty());
    EXPECT_LT((solutions.front() - q).norm(), 1e-6);
    for (const JointVector6& s : solutions) {
      for (int j = 0; j < 6; ++j) {
        EXPECT_GE(s[j], model.joints()[static_cast<std::size_t>(j)].limits.lower) << "joint " << j << ", k " << k;
        EXPECT_LE(s[j], model.joints()[static_cast<std::size_t>(j)].limits.upper) << "joint " << j << ", k " << k;
      }
    }
    at_limit += solutions.front()[5] == lower ? 1 : 0;
  }
  EXPECT_GT(at_limit, 0) << "no solution came out at the limit: the test proves nothing";
}

TEST(UrInverseKinematics, FiltersSolutionsByJointLimits) {
  // Restrict shoulder_lift to [-pi, 0] (arm above the shoulder only): every solution with
  // q2 in (0, pi) has no equivalent inside the limit and must disappear.
  const std::string xml =
      replaceOnce(shippedUrdfText(),
                  "<origin xyz=\"0 0 0\" rpy=\"1.5707963267948966 0 0\"/>\n    <axis xyz=\"0 0 1\"/>\n    <limit "
                  "lower=\"-6.283185307179586\" upper=\"6.283185307179586\"",
                  "<origin xyz=\"0 0 0\" rpy=\"1.5707963267948966 0 0\"/>\n    <axis xyz=\"0 0 1\"/>\n    <limit "
                  "lower=\"-3.141592653589793\" upper=\"0\"");
  const RobotModel model = RobotModel::fromUrdfString(xml, "shoulder_limited.urdf");
  ASSERT_DOUBLE_EQ(model.joints()[1].limits.upper, 0.0);
  const UrInverseKinematics solver(model);
  std::mt19937 generator(29);
  int filtered_somewhere = 0;
  for (int trial = 0; trial < 300; ++trial) {
    JointVector6 q = randomJoints(generator);
    q[1] = -std::abs(q[1]);
    const Eigen::Isometry3d target = model.pose(q, "tool0", "base");
    const std::vector<JointVector6> all = solver.solveAll(target, q[5]);
    const std::vector<JointVector6> within = solver.solveNear(target, JointVector6::Zero());
    const auto allowed = static_cast<std::size_t>(std::count_if(
        all.begin(), all.end(), [](const JointVector6& s) { return s[1] <= 0.0 || s[1] >= kPi - 1e-12; }));
    EXPECT_EQ(within.size(), allowed);
    for (const JointVector6& s : within) {
      EXPECT_LE(s[1], 0.0);
      EXPECT_GE(s[1], -kPi);
    }
    filtered_somewhere += static_cast<int>(all.size() - within.size());
  }
  EXPECT_GT(filtered_somewhere, 0) << "the limit never removed a solution: the test proves nothing";
}

TEST(UrInverseKinematics, UsesWholeTurnsInsideTheLimits) {
  const RobotModel& model = shippedUr5();
  const UrInverseKinematics solver(model);
  JointVector6 q;
  q << 5.5, -1.0, 1.2, -5.0, 1.0, 4.0;  // legal on a UR5: base and wrists turn +-2 pi
  const std::optional<JointVector6> nearest = solver.nearest(model.pose(q, "tool0", "base"), q);
  ASSERT_TRUE(nearest.has_value());
  EXPECT_LT((*nearest - q).norm(), 1e-6);
}

TEST(UrInverseKinematics, OutOfReachGivesNoSolution) {
  const UrInverseKinematics solver(shippedUr5());
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() << 1.5, 0.3, 0.2;
  EXPECT_TRUE(solver.solveAll(far).empty());
  EXPECT_TRUE(solver.solveNear(far, JointVector6::Zero()).empty());
  EXPECT_FALSE(solver.nearest(far, JointVector6::Zero()).has_value());
  // Inside the column of radius d4 around joint 1 no shoulder angle can place the wrist.
  Eigen::Isometry3d column = Eigen::Isometry3d::Identity();
  column.translation() << 0.0, 0.0, 0.4;
  column.linear() = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const UrInverseKinematics tcp_solver(shippedUr5(), "base", "tool0");
  for (const JointVector6& s : tcp_solver.solveAll(column)) {
    ADD_FAILURE() << "unexpected solution " << s.transpose();
  }
  Eigen::Isometry3d nan_pose = Eigen::Isometry3d::Identity();
  nan_pose.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(solver.solveAll(nan_pose).empty());
}

TEST(UrInverseKinematics, HandlesOtherUrDimensionsFromTheUrdf) {
  // UR10 (CB3) lengths: a2 -0.612, a3 -0.5723, d1 0.1273, d4 0.163941, d5 0.1157, d6 0.0922.
  std::string xml = shippedUrdfText();
  xml = replaceOnce(xml, "<origin xyz=\"0 0 0.089159\" rpy=\"0 0 0\"/>", "<origin xyz=\"0 0 0.1273\" rpy=\"0 0 0\"/>");
  xml = replaceOnce(xml, "<origin xyz=\"-0.425 0 0\" rpy=\"0 0 0\"/>", "<origin xyz=\"-0.612 0 0\" rpy=\"0 0 0\"/>");
  xml = replaceOnce(xml, "<origin xyz=\"-0.39225 0 0.10915\" rpy=\"0 0 0\"/>",
                    "<origin xyz=\"-0.5723 0 0.163941\" rpy=\"0 0 0\"/>");
  xml = replaceOnce(xml, "<origin xyz=\"0 -0.09465 0\"", "<origin xyz=\"0 -0.1157 0\"");
  xml = replaceOnce(xml, "<origin xyz=\"0 0.0823 0\"", "<origin xyz=\"0 0.0922 0\"");
  const RobotModel model = RobotModel::fromUrdfString(xml, "ur10_like.urdf");
  const UrInverseKinematics solver(model);
  EXPECT_NEAR(solver.dh().a2, -0.612, 1e-12);
  EXPECT_NEAR(solver.dh().a3, -0.5723, 1e-12);
  EXPECT_NEAR(solver.dh().d1, 0.1273, 1e-12);
  EXPECT_NEAR(solver.dh().d4, 0.163941, 1e-12);
  EXPECT_NEAR(solver.dh().d5, 0.1157, 1e-12);
  EXPECT_NEAR(solver.dh().d6, 0.0922, 1e-12);
  std::mt19937 generator(31);
  for (int trial = 0; trial < 200; ++trial) {
    const JointVector6 q = randomJoints(generator);
    expectAllSolutionsReach(model, solver, q, "tool0", std::abs(std::sin(q[4])) > 1e-3);
  }
}

TEST(UrInverseKinematics, RejectsANonUrArmWithTheReason) {
  const std::string xml = replaceOnce(
      shippedUrdfText(), "<origin xyz=\"0 -0.09465 0\" rpy=\"1.5707963267948966 0 0\"/>\n    <axis xyz=\"0 0 1\"/>",
      "<origin xyz=\"0 -0.09465 0\" rpy=\"1.5707963267948966 0 0\"/>\n    <axis xyz=\"1 0 0\"/>");
  const RobotModel model = RobotModel::fromUrdfString(xml, "odd_wrist.urdf");
  try {
    const UrInverseKinematics solver(model);
    FAIL() << "a wrist_2 axis along x is not UR geometry";
  } catch (const InputError& error) {
    EXPECT_THAT(error.what(), HasSubstr("odd_wrist.urdf"));
    EXPECT_THAT(error.what(), HasSubstr("'wrist_2_joint'"));
    EXPECT_THAT(error.what(), HasSubstr("Universal Robots"));
  }
}

TEST(UrInverseKinematics, RejectsFramesThatDoNotFitTheChain) {
  try {
    const UrInverseKinematics solver(shippedUr5(), "base", "forearm_link");
    FAIL() << "forearm_link is not moved by all six joints";
  } catch (const InputError& error) {
    EXPECT_THAT(error.what(), HasSubstr("'forearm_link'"));
  }
  try {
    const UrInverseKinematics solver(shippedUr5(), "shoulder_link", "tool0");
    FAIL() << "shoulder_link moves with joint 1";
  } catch (const InputError& error) {
    EXPECT_THAT(error.what(), HasSubstr("'shoulder_link'"));
  }
  EXPECT_THROW(UrInverseKinematics(shippedUr5(), "base", "no_such_frame"), InputError);
}

TEST(WrapToPi, MapsIntoTheHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrapToPi(0.0), 0.0);
  EXPECT_DOUBLE_EQ(wrapToPi(kPi), kPi);
  EXPECT_DOUBLE_EQ(wrapToPi(-kPi), kPi);
  EXPECT_NEAR(wrapToPi(3.0 * kPi / 2.0), -kPi / 2.0, 1e-15);
  EXPECT_NEAR(wrapToPi(-5.0 * kPi / 2.0), -kPi / 2.0, 1e-15);
}

}  // namespace
}  // namespace coharvest::core
