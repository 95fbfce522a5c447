#include "coharvest/core/ur_inverse_kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

namespace coharvest::core {
namespace {

constexpr double kPi = std::numbers::pi;
// Geometry checks on the URDF (metres / unit-vector dot products).
constexpr double kGeometryTolerance = 1e-6;
// How far the identified DH model may differ from the URDF's own forward kinematics.
constexpr double kModelAgreementTolerance = 1e-7;
// acos/asin arguments this far past +-1 are rounding, not unreachable poses.
constexpr double kClampTolerance = 1e-9;
// |sin q5| below this is the wrist singularity: q6 and q4 rotate about the same line.
constexpr double kWristSingularSin = 1e-10;

// UR's DH twist angles are +-pi/2 or 0: store cos/sin exactly instead of computing 6e-17.
constexpr std::array<double, 6> kCosAlpha{0.0, 1.0, 1.0, 0.0, 0.0, 1.0};
constexpr std::array<double, 6> kSinAlpha{1.0, 0.0, 0.0, 1.0, -1.0, 0.0};

std::string formatVector(const Eigen::Vector3d& v) {
  std::ostringstream out;
  out.precision(6);
  out << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return out.str();
}

bool clampUnit(double& value) {
  if (value > 1.0 + kClampTolerance || value < -1.0 - kClampTolerance) {
    return false;
  }
  value = std::clamp(value, -1.0, 1.0);
  return true;
}

double angularDistance(const JointVector6& a, const JointVector6& b) {
  double sum = 0.0;
  for (int i = 0; i < 6; ++i) {
    const double d = wrapToPi(a[i] - b[i]);
    sum += d * d;
  }
  return std::sqrt(sum);
}

// A_i = Rz(theta) Tz(d_i) Tx(a_i) Rx(alpha_i) for UR link i (0-based).
Eigen::Isometry3d dhLink(const UrDhParameters& dh, std::size_t i, double theta) {
  const std::array<double, 6> a{0.0, dh.a2, dh.a3, 0.0, 0.0, 0.0};
  const std::array<double, 6> d{dh.d1, 0.0, 0.0, dh.d4, dh.d5, dh.d6};
  const double c = std::cos(theta);
  const double s = std::sin(theta);
  Eigen::Isometry3d link;
  link.matrix() << c, -s * kCosAlpha[i], s * kSinAlpha[i], a[i] * c,  //
      s, c * kCosAlpha[i], -c * kSinAlpha[i], a[i] * s,               //
      0.0, kSinAlpha[i], kCosAlpha[i], d[i],                          //
      0.0, 0.0, 0.0, 1.0;
  return link;
}

}  // namespace

double wrapToPi(double angle) {
  double wrapped = std::remainder(angle, 2.0 * kPi);
  if (wrapped <= -kPi) {
    wrapped += 2.0 * kPi;
  }
  return wrapped;
}

UrInverseKinematics::UrInverseKinematics(const RobotModel& model, std::string_view base_frame,
                                         std::string_view tip_frame)
    : base_frame_(base_frame), tip_frame_(tip_frame) {
  const std::string where = "URDF '" + model.source() + "'";
  if (model.dof() != 6) {
    throw InputError(where + " has " + std::to_string(model.dof()) +
                     " actuated joints; the UR inverse kinematics needs exactly 6");
  }
  const int base_index = model.linkIndex(base_frame);
  const int tip_index = model.linkIndex(tip_frame);

  // Every joint must move the tip, in order, and none may move the base frame.
  std::vector<int> tip_joints;
  for (int i = tip_index; i >= 0; i = model.links()[static_cast<std::size_t>(i)].parent) {
    const int joint = model.links()[static_cast<std::size_t>(i)].joint;
    if (joint >= 0) {
      tip_joints.insert(tip_joints.begin(), joint);
    }
  }
  if (tip_joints != std::vector<int>{0, 1, 2, 3, 4, 5}) {
    throw InputError(where + ": frame '" + std::string(tip_frame) +
                     "' is not moved by all six joints in order; pick a frame on the last link (e.g. tool0)");
  }
  for (int i = base_index; i >= 0; i = model.links()[static_cast<std::size_t>(i)].parent) {
    if (model.links()[static_cast<std::size_t>(i)].joint >= 0) {
      throw InputError(where + ": base frame '" + std::string(base_frame) +
                       "' moves with a joint; pass the fixed controller base frame (e.g. base)");
    }
  }

  // Joint axes and points on them at q = 0, in the base frame (DH frame 0).
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(6);
  const std::vector<Eigen::Isometry3d> poses = model.linkPoses(zero);
  const Eigen::Isometry3d base_inverse = poses[static_cast<std::size_t>(base_index)].inverse(Eigen::Isometry);
  std::array<Eigen::Vector3d, 6> axis;
  std::array<Eigen::Vector3d, 6> point;
  for (std::size_t j = 0; j < 6; ++j) {
    const RevoluteJoint& joint = model.joints()[j];
    const Eigen::Isometry3d child = base_inverse * poses[static_cast<std::size_t>(joint.child_link)];
    axis[j] = child.linear() * joint.axis;
    point[j] = child.translation();
  }
  // At q = 0 a UR arm is stretched out along -x of its Base frame; these are its DH z axes.
  const std::array<Eigen::Vector3d, 6> expected{Eigen::Vector3d::UnitZ(),  -Eigen::Vector3d::UnitY(),
                                                -Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitY(),
                                                -Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitY()};
  for (std::size_t j = 0; j < 6; ++j) {
    const double c = axis[j].dot(expected[j]);
    if (std::abs(c) < 1.0 - kGeometryTolerance) {
      throw InputError(where + ": joint '" + model.joints()[j].name + "' axis at q = 0 is " + formatVector(axis[j]) +
                       " in frame '" + std::string(base_frame) + "', but a UR arm has it along +-" +
                       formatVector(expected[j]) + "; this solver handles Universal Robots geometry only");
    }
    sign_[j] = c > 0.0 ? 1.0 : -1.0;
  }
  if (std::hypot(point[0].x(), point[0].y()) > kGeometryTolerance) {
    throw InputError(where + ": joint '" + model.joints()[0].name + "' axis does not pass through the origin of '" +
                     std::string(base_frame) + "'; pass the controller base frame");
  }

  dh_.d1 = point[1].z();
  dh_.a2 = point[2].x() - point[1].x();
  dh_.a3 = point[3].x() - point[2].x();
  dh_.d4 = -point[4].y();
  dh_.d5 = dh_.d1 - point[5].z();
  // Where along the last axis the DH flange sits is a convention; put it at the last link's
  // origin and let flange_T_tip_ carry the rest.
  dh_.d6 = -point[5].y() - dh_.d4;

  flange_T_tip_ = dhForward(JointVector6::Zero()).inverse(Eigen::Isometry) *
                  (base_inverse * poses[static_cast<std::size_t>(tip_index)]);
  tip_T_flange_ = flange_T_tip_.inverse(Eigen::Isometry);
  for (std::size_t j = 0; j < 6; ++j) {
    limits_[j] = model.joints()[j].limits;
  }

  // The identified model must reproduce the URDF everywhere, not only at q = 0.
  std::mt19937 generator(20190611);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  for (int trial = 0; trial < 64; ++trial) {
    JointVector6 q;
    for (int j = 0; j < 6; ++j) {
      q[j] = angle(generator);
    }
    const Eigen::Isometry3d expected_pose = model.pose(q, tip_index, base_index);
    const Eigen::Isometry3d actual_pose = forward(q);
    const double position_error = (expected_pose.translation() - actual_pose.translation()).norm();
    const double rotation_error = (expected_pose.linear() - actual_pose.linear()).norm();
    if (position_error > kModelAgreementTolerance || rotation_error > kModelAgreementTolerance) {
      std::ostringstream message;
      message << where << " does not have Universal Robots geometry: the DH model identified from it "
              << "differs from its forward kinematics by " << position_error << " m / " << rotation_error
              << " in rotation at q = [" << q.transpose() << "]";
      throw InputError(message.str());
    }
  }
}

Eigen::Isometry3d UrInverseKinematics::dhForward(const JointVector6& theta) const {
  Eigen::Isometry3d result = Eigen::Isometry3d::Identity();
  for (std::size_t i = 0; i < 6; ++i) {
    result = result * dhLink(dh_, i, theta[static_cast<Eigen::Index>(i)]);
  }
  return result;
}

Eigen::Isometry3d UrInverseKinematics::forward(const JointVector6& q) const {
  JointVector6 theta;
  for (int j = 0; j < 6; ++j) {
    theta[j] = sign_[static_cast<std::size_t>(j)] * q[j];
  }
  return dhForward(theta) * flange_T_tip_;
}

std::vector<JointVector6> UrInverseKinematics::solveAll(const Eigen::Isometry3d& base_T_tip, double q6_hint) const {
  std::vector<JointVector6> solutions;
  if (!base_T_tip.matrix().allFinite()) {
    return solutions;
  }
  const Eigen::Isometry3d target = base_T_tip * tip_T_flange_;  // DH frame 6 in DH frame 0
  const Eigen::Matrix3d& r = target.linear();
  const Eigen::Vector3d& p = target.translation();
  const double a2 = dh_.a2;
  const double a3 = dh_.a3;
  const double d4 = dh_.d4;
  const double d6 = dh_.d6;

  // Wrist centre (origin of DH frame 5): back off from the flange along its z axis.
  const Eigen::Vector3d wrist = p - d6 * r.col(2);
  const double radius = std::hypot(wrist.x(), wrist.y());
  if (radius < 1e-12) {
    return solutions;
  }
  double shoulder_ratio = d4 / radius;
  if (!clampUnit(shoulder_ratio)) {
    return solutions;  // wrist centre inside the cylinder of radius d4 about joint 1
  }
  const double phi = std::atan2(wrist.y(), wrist.x());
  const double shoulder_offset = std::asin(shoulder_ratio);
  const double theta6_hint = sign_[5] * q6_hint;

  auto dhLinkInverse = [this](std::size_t i, double theta) { return dhLink(dh_, i, theta).inverse(Eigen::Isometry); };

  for (const double theta1 : {phi + shoulder_offset, phi + kPi - shoulder_offset}) {
    const double s1 = std::sin(theta1);
    const double c1 = std::cos(theta1);
    // Joint 5 from the rotation alone: z1 seen from frame 6 is (c6 s5, -s6 s5, c5), so
    // atan2 of its components stays accurate next to the wrist singularity, where acos of a
    // value near +-1 would lose half the digits.
    const double z1_on_x6 = r(0, 0) * s1 - r(1, 0) * c1;
    const double z1_on_y6 = r(0, 1) * s1 - r(1, 1) * c1;
    const double c5 = r(0, 2) * s1 - r(1, 2) * c1;
    const double s5_magnitude = std::hypot(z1_on_x6, z1_on_y6);
    for (const double branch : {1.0, -1.0}) {
      const double theta5 = std::atan2(branch * s5_magnitude, c5);
      double theta6 = theta6_hint;
      if (s5_magnitude > kWristSingularSin) {
        theta6 = std::atan2(-branch * z1_on_y6, branch * z1_on_x6);
      } else if (branch < 0.0) {
        continue;  // both branches are the same configuration here
      }
      // Frames 1..4 form a planar 3R chain: A2 A3 A4 = A1^-1 T06 A6^-1 A5^-1.
      const Eigen::Isometry3d t14 =
          dhLinkInverse(0, theta1) * target * dhLinkInverse(5, theta6) * dhLinkInverse(4, theta5);
      const double px = t14(0, 3);
      const double py = t14(1, 3);
      double c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
      if (!clampUnit(c3)) {
        continue;
      }
      const double acos3 = std::acos(c3);
      for (const double theta3 : {acos3, -acos3}) {
        const double theta2 = std::atan2(py, px) - std::atan2(a3 * std::sin(theta3), a2 + a3 * std::cos(theta3));
        const double theta4 = std::atan2(t14(1, 0), t14(0, 0)) - theta2 - theta3;
        JointVector6 q;
        q << theta1, theta2, theta3, theta4, theta5, theta6;
        for (int j = 0; j < 6; ++j) {
          q[j] = wrapToPi(sign_[static_cast<std::size_t>(j)] * q[j]);
        }
        const bool duplicate = std::any_of(solutions.begin(), solutions.end(),
                                           [&](const JointVector6& other) { return angularDistance(other, q) < 1e-9; });
        if (!duplicate) {
          solutions.push_back(q);
        }
      }
    }
  }
  return solutions;
}

std::vector<JointVector6> UrInverseKinematics::solveNear(const Eigen::Isometry3d& base_T_tip,
                                                         const JointVector6& near) const {
  std::vector<std::pair<double, JointVector6>> ranked;
  if (!near.allFinite()) {
    return {};
  }
  for (const JointVector6& solution : solveAll(base_T_tip, near[5])) {
    JointVector6 shifted;
    bool fits = true;
    for (int j = 0; j < 6 && fits; ++j) {
      const JointLimits& limits = limits_[static_cast<std::size_t>(j)];
      // The whole-turn equivalent nearest to `near`, then its neighbours if that breaks a limit.
      const double base_value = solution[j] + 2.0 * kPi * std::round((near[j] - solution[j]) / (2.0 * kPi));
      double best = std::numeric_limits<double>::quiet_NaN();
      for (const double candidate : {base_value, base_value - 2.0 * kPi, base_value + 2.0 * kPi}) {
        if (candidate >= limits.lower - 1e-12 && candidate <= limits.upper + 1e-12 &&
            (std::isnan(best) || std::abs(candidate - near[j]) < std::abs(best - near[j]))) {
          best = candidate;
        }
      }
      fits = !std::isnan(best);
      // Onto the limit itself when rounding put it a hair past: a controller (the sim's is
      // strict) refuses a trajectory with any point beyond a limit, by however little.
      shifted[j] = fits ? std::clamp(best, limits.lower, limits.upper) : best;
    }
    if (fits) {
      ranked.emplace_back((shifted - near).norm(), shifted);
    }
  }
  std::stable_sort(ranked.begin(), ranked.end(),
                   [](const auto& left, const auto& right) { return left.first < right.first; });
  std::vector<JointVector6> result;
  result.reserve(ranked.size());
  for (auto& [distance, q] : ranked) {
    result.push_back(q);
  }
  return result;
}

std::optional<JointVector6> UrInverseKinematics::nearest(const Eigen::Isometry3d& base_T_tip,
                                                         const JointVector6& near) const {
  std::vector<JointVector6> solutions = solveNear(base_T_tip, near);
  if (solutions.empty()) {
    return std::nullopt;
  }
  return solutions.front();
}

}  // namespace coharvest::core
