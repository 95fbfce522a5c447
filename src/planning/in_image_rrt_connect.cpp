#include "coharvest/planning/in_image_rrt_connect.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateValidityChecker.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

#include "rrt_connect_internal.hpp"

namespace coharvest::planning {
namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

std::string number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

void requirePositive(double value, std::string_view field) {
  if (!std::isfinite(value) || value <= 0.0) {
    throw std::invalid_argument("InImagePlannerConfig." + std::string(field) + " is " + number(value) +
                                "; it must be a positive number of metres");
  }
}

// The pixel-plus-depth state space. States are stored as (u, v, z), bounded by the image and
// the depth range, but distances and interpolation are those of the back-projected 3-D points:
// the frustum is convex, so a straight 3-D move between two states stays inside the bounds.
class InImageStateSpace : public ob::RealVectorStateSpace {
 public:
  InImageStateSpace(const core::CameraIntrinsics& k, double z_min, double z_max, std::uint32_t seed)
      : ob::RealVectorStateSpace(3), k_(k), seed_(seed) {
    ob::RealVectorBounds bounds(3);
    bounds.setLow(0, 0.0);
    bounds.setHigh(0, k.width - 1.0);
    bounds.setLow(1, 0.0);
    bounds.setHigh(1, k.height - 1.0);
    bounds.setLow(2, z_min);
    bounds.setHigh(2, z_max);
    setBounds(bounds);
    setName("InImage");
  }

  [[nodiscard]] Eigen::Vector3d toPoint(const ob::State* state) const {
    const double* s = state->as<StateType>()->values;
    return {(s[0] - k_.cx) * s[2] / k_.fx, (s[1] - k_.cy) * s[2] / k_.fy, s[2]};
  }
  void fromPoint(const Eigen::Vector3d& p, ob::State* state) const {
    double* s = state->as<StateType>()->values;
    s[0] = k_.fx * p.x() / p.z() + k_.cx;
    s[1] = k_.fy * p.y() / p.z() + k_.cy;
    s[2] = p.z();
  }

  double distance(const ob::State* a, const ob::State* b) const override { return (toPoint(a) - toPoint(b)).norm(); }
  void interpolate(const ob::State* from, const ob::State* to, double t, ob::State* state) const override {
    fromPoint((1.0 - t) * toPoint(from) + t * toPoint(to), state);
  }
  double getMaximumExtent() const override {
    double extent = 0.0;
    std::vector<Eigen::Vector3d> corners;
    for (double u : {bounds_.low[0], bounds_.high[0]}) {
      for (double v : {bounds_.low[1], bounds_.high[1]}) {
        for (double z : {bounds_.low[2], bounds_.high[2]}) {
          corners.emplace_back((u - k_.cx) * z / k_.fx, (v - k_.cy) * z / k_.fy, z);
        }
      }
    }
    for (const auto& a : corners) {
      for (const auto& b : corners) {
        extent = std::max(extent, (a - b).norm());
      }
    }
    return extent;
  }
  ob::StateSamplerPtr allocDefaultStateSampler() const override { return std::make_shared<SeededSampler>(this, seed_); }

 private:
  // Uniform in (u, v, z), as the paper samples the image, with the caller's seed.
  class SeededSampler : public ob::RealVectorStateSampler {
   public:
    SeededSampler(const ob::StateSpace* space, std::uint32_t seed) : ob::RealVectorStateSampler(space) {
      rng_.setLocalSeed(seed);
    }
  };

  core::CameraIntrinsics k_;
  std::uint32_t seed_;
};

class ImageValidityChecker : public ob::StateValidityChecker {
 public:
  ImageValidityChecker(const ob::SpaceInformationPtr& si, const InImageRrtConnect& planner,
                       const InImageStateSpace& space, const ReachabilityPredicate& reachable)
      : ob::StateValidityChecker(si), planner_(planner), space_(space), reachable_(reachable) {}
  bool isValid(const ob::State* state) const override {
    return planner_.check(space_.toPoint(state), reachable_) == StateCheck::kFree;
  }

 private:
  const InImageRrtConnect& planner_;
  const InImageStateSpace& space_;
  const ReachabilityPredicate& reachable_;
};

class ImageMotionValidator : public ob::MotionValidator {
 public:
  ImageMotionValidator(const ob::SpaceInformationPtr& si, const InImageRrtConnect& planner,
                       const InImageStateSpace& space, const ReachabilityPredicate& reachable)
      : ob::MotionValidator(si), planner_(planner), space_(space), reachable_(reachable) {}
  bool checkMotion(const ob::State* a, const ob::State* b) const override {
    const bool free = planner_.motionFree(space_.toPoint(a), space_.toPoint(b), reachable_);
    (free ? valid_ : invalid_) += 1;
    return free;
  }
  bool checkMotion(const ob::State* a, const ob::State* b, std::pair<ob::State*, double>& last_valid) const override {
    // RRT-Connect does not ask for the last valid state; answer it anyway, by stepping.
    const Eigen::Vector3d pa = space_.toPoint(a);
    const Eigen::Vector3d pb = space_.toPoint(b);
    const double length = (pb - pa).norm();
    const int steps = std::max(1, static_cast<int>(std::ceil(length / planner_.config().motion_step_m)));
    double last_t = 0.0;
    for (int i = 1; i <= steps; ++i) {
      const double t = static_cast<double>(i) / steps;
      if (!planner_.motionFree(pa + last_t * (pb - pa), pa + t * (pb - pa), reachable_)) {
        if (last_valid.first != nullptr) {
          space_.fromPoint(pa + last_t * (pb - pa), last_valid.first);
        }
        last_valid.second = last_t;
        invalid_ += 1;
        return false;
      }
      last_t = t;
    }
    valid_ += 1;
    return true;
  }

 private:
  const InImageRrtConnect& planner_;
  const InImageStateSpace& space_;
  const ReachabilityPredicate& reachable_;
};

void quietOmpl() {
  // OMPL logs every solve at Info level; keep warnings and errors only (process-wide setting).
  static std::once_flag once;
  std::call_once(once, [] { ompl::msg::setLogLevel(ompl::msg::LOG_WARN); });
}

}  // namespace

std::string_view toString(StateCheck check) {
  switch (check) {
    case StateCheck::kFree:
      return "free";
    case StateCheck::kOutsideImage:
      return "outside the image";
    case StateCheck::kOutsideDepthRange:
      return "outside the depth range";
    case StateCheck::kUnknown:
      return "unknown (no depth)";
    case StateCheck::kOccupied:
      return "occupied";
    case StateCheck::kGripperBlocked:
      return "blocked for the gripper";
    case StateCheck::kUnreachable:
      return "unreachable by the arm";
  }
  return "?";
}

void InImagePlannerConfig::validate() const {
  if (!std::isfinite(clearance_m) || clearance_m < 0.0) {
    throw std::invalid_argument("InImagePlannerConfig.clearance_m is " + number(clearance_m) +
                                "; it must be a finite number >= 0 (metres)");
  }
  requirePositive(gripper_radius_m, "gripper_radius_m");
  requirePositive(min_depth_m, "min_depth_m");
  requirePositive(range_m, "range_m");
  requirePositive(motion_step_m, "motion_step_m");
  if (!std::isfinite(max_depth_m) || max_depth_m <= min_depth_m) {
    throw std::invalid_argument("InImagePlannerConfig.max_depth_m is " + number(max_depth_m) +
                                "; it must be larger than min_depth_m (" + number(min_depth_m) + ")");
  }
  if (max_iterations == 0) {
    throw std::invalid_argument("InImagePlannerConfig.max_iterations is 0; it must be at least 1");
  }
}

InImageRrtConnect::InImageRrtConnect(const core::CameraIntrinsics& intrinsics, DepthImage depth,
                                     InImagePlannerConfig config)
    : intrinsics_(intrinsics), depth_(std::move(depth)), config_(config) {
  quietOmpl();
  config_.validate();
  depth_.validate("InImageRrtConnect");
  if (intrinsics_.width != depth_.width || intrinsics_.height != depth_.height) {
    throw std::invalid_argument("InImageRrtConnect: depth image is " + std::to_string(depth_.width) + "x" +
                                std::to_string(depth_.height) + " but the intrinsics are for " +
                                std::to_string(intrinsics_.width) + "x" + std::to_string(intrinsics_.height));
  }
  try {
    intrinsics_.validate("InImageRrtConnect intrinsics");
  } catch (const std::runtime_error& error) {
    throw std::invalid_argument(error.what());
  }
  // Levels up to the largest square the gripper can cover (at min_depth_m), capped by the image.
  const int widest = std::min(2 * gripperHalfWidthPx(config_.min_depth_m) + 1, std::min(depth_.width, depth_.height));
  const int w = depth_.width;
  const int h = depth_.height;
  levels_.push_back(depth_.data);
  for (int size = 2; size <= widest; size *= 2) {
    const std::vector<std::uint16_t>& below = levels_.back();
    const int half = size / 2;
    std::vector<std::uint16_t> level(below.size(), 0);
    for (int v = 0; v + size <= h; ++v) {
      const std::uint16_t* row0 = below.data() + static_cast<std::size_t>(v) * w;
      const std::uint16_t* row1 = below.data() + static_cast<std::size_t>(v + half) * w;
      std::uint16_t* out = level.data() + static_cast<std::size_t>(v) * w;
      for (int u = 0; u + size <= w; ++u) {
        out[u] = std::min(std::min(row0[u], row0[u + half]), std::min(row1[u], row1[u + half]));
      }
    }
    levels_.push_back(std::move(level));
  }
}

int InImageRrtConnect::gripperHalfWidthPx(double z) const {
  return static_cast<int>(std::ceil(std::max(intrinsics_.fx, intrinsics_.fy) * config_.gripper_radius_m / z));
}

std::uint16_t InImageRrtConnect::minimumDepth(int u0, int v0, int width, int height) const {
  const int side = std::min(width, height);
  int k = 0;
  while ((2 << k) <= side && k + 1 < static_cast<int>(levels_.size())) {
    ++k;
  }
  const int block = 1 << k;
  const std::vector<std::uint16_t>& level = levels_[static_cast<std::size_t>(k)];
  const int w = depth_.width;
  // Blocks of the largest power of two that fits, stepped (the last one overlapping) so that
  // they cover the rectangle exactly: two per axis for a square, more along a long side.
  std::uint16_t best = 0xffff;
  for (int v = v0;; v = std::min(v + block, v0 + height - block)) {
    for (int u = u0;; u = std::min(u + block, u0 + width - block)) {
      best = std::min(best, level[static_cast<std::size_t>(v) * w + u]);
      if (u == u0 + width - block) {
        break;
      }
    }
    if (v == v0 + height - block) {
      break;
    }
  }
  return best;
}

StateCheck InImageRrtConnect::check(const Eigen::Vector3d& p, const ReachabilityPredicate& reachable) const {
  const double z = p.z();
  if (!p.allFinite() || z < config_.min_depth_m || z > config_.max_depth_m) {
    return StateCheck::kOutsideDepthRange;
  }
  const double u = intrinsics_.fx * p.x() / z + intrinsics_.cx;
  const double v = intrinsics_.fy * p.y() / z + intrinsics_.cy;
  if (!(u >= -0.5 && v >= -0.5 && u < depth_.width - 0.5 && v < depth_.height - 0.5)) {
    return StateCheck::kOutsideImage;
  }
  const int iu = static_cast<int>(std::lround(u));
  const int iv = static_cast<int>(std::lround(v));
  const std::uint16_t centre = depth_.at(iu, iv);
  if (centre == 0) {
    return StateCheck::kUnknown;
  }
  if (z + config_.clearance_m > centre * depth_.depth_scale_m) {
    return StateCheck::kOccupied;
  }
  const int half = gripperHalfWidthPx(z);
  if (iu - half < 0 || iv - half < 0 || iu + half >= depth_.width || iv + half >= depth_.height) {
    return StateCheck::kOutsideImage;
  }
  const std::uint16_t nearest = minimumDepth(iu - half, iv - half, 2 * half + 1, 2 * half + 1);
  if (nearest == 0) {
    return StateCheck::kUnknown;
  }
  if (z + config_.clearance_m > nearest * depth_.depth_scale_m) {
    return StateCheck::kGripperBlocked;
  }
  if (reachable && !reachable(p)) {
    return StateCheck::kUnreachable;
  }
  return StateCheck::kFree;
}

bool InImageRrtConnect::sweptFree(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  // Along a straight 3-D move z is linear, so every point of it lies no deeper than the deeper
  // end and covers no more pixels than the nearer end's square; and its pixel lies on the image
  // segment between the ends. One box around both ends' squares, checked against the deeper
  // end, therefore bounds every state in between: the check is conservative, not sampled.
  const double z_near = std::min(a.z(), b.z());
  const double z_far = std::max(a.z(), b.z());
  if (!a.allFinite() || !b.allFinite() || z_near < config_.min_depth_m || z_far > config_.max_depth_m) {
    return false;
  }
  const double ua = intrinsics_.fx * a.x() / a.z() + intrinsics_.cx;
  const double va = intrinsics_.fy * a.y() / a.z() + intrinsics_.cy;
  const double ub = intrinsics_.fx * b.x() / b.z() + intrinsics_.cx;
  const double vb = intrinsics_.fy * b.y() / b.z() + intrinsics_.cy;
  const int half = gripperHalfWidthPx(z_near);
  const long u0 = std::lround(std::min(ua, ub)) - half;
  const long u1 = std::lround(std::max(ua, ub)) + half;
  const long v0 = std::lround(std::min(va, vb)) - half;
  const long v1 = std::lround(std::max(va, vb)) + half;
  if (u0 < 0 || v0 < 0 || u1 >= depth_.width || v1 >= depth_.height) {
    return false;
  }
  const std::uint16_t nearest = minimumDepth(static_cast<int>(u0), static_cast<int>(v0), static_cast<int>(u1 - u0 + 1),
                                             static_cast<int>(v1 - v0 + 1));
  return nearest != 0 && z_far + config_.clearance_m <= nearest * depth_.depth_scale_m;
}

bool InImageRrtConnect::motionFree(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const ReachabilityPredicate& reachable) const {
  const double length = (b - a).norm();
  const int steps = std::max(1, static_cast<int>(std::ceil(length / config_.motion_step_m)));
  Eigen::Vector3d previous = a;
  if (reachable && !reachable(a)) {
    return false;
  }
  for (int i = 1; i <= steps; ++i) {
    const Eigen::Vector3d next = a + (static_cast<double>(i) / steps) * (b - a);
    if (!sweptFree(previous, next) || (reachable && !reachable(next))) {
      return false;
    }
    previous = next;
  }
  return true;
}

std::string InImageRrtConnect::explain(const Eigen::Vector3d& p, const ReachabilityPredicate& reachable) const {
  const StateCheck result = check(p, reachable);
  std::ostringstream out;
  out << "(" << p.x() << ", " << p.y() << ", " << p.z() << ") m is " << toString(result);
  if (result == StateCheck::kFree || result == StateCheck::kOutsideDepthRange) {
    if (result == StateCheck::kOutsideDepthRange) {
      out << ": depth must lie in [" << config_.min_depth_m << ", " << config_.max_depth_m << "] m";
    }
    return out.str();
  }
  const double u = intrinsics_.fx * p.x() / p.z() + intrinsics_.cx;
  const double v = intrinsics_.fy * p.y() / p.z() + intrinsics_.cy;
  out << " at pixel (" << std::lround(u) << ", " << std::lround(v) << ")";
  const int half = gripperHalfWidthPx(p.z());
  switch (result) {
    case StateCheck::kOutsideImage:
      out << ": it and the gripper's " << 2 * half + 1 << " px square must lie inside the " << depth_.width << "x"
          << depth_.height << " image";
      break;
    case StateCheck::kUnknown:
      out << ": no depth there or under the gripper's " << 2 * half + 1 << " px square; unknown space is never free";
      break;
    case StateCheck::kOccupied:
      out << ": the measured surface is at "
          << depth_.at(static_cast<int>(std::lround(u)), static_cast<int>(std::lround(v))) * depth_.depth_scale_m
          << " m; a free point lies at least " << config_.clearance_m << " m in front of it";
      break;
    case StateCheck::kGripperBlocked:
      out << ": a surface under the gripper's " << 2 * half + 1 << " px square (radius " << config_.gripper_radius_m
          << " m) is nearer than " << p.z() + config_.clearance_m << " m";
      break;
    default:
      break;
  }
  return out.str();
}

InImagePlanResult InImageRrtConnect::plan(const Eigen::Vector3d& start, const Eigen::Vector3d& goal, std::uint32_t seed,
                                          const ReachabilityPredicate& reachable) const {
  InImagePlanResult result;
  if (check(start, reachable) != StateCheck::kFree) {
    result.reason = "start " + explain(start, reachable);
    return result;
  }
  if (check(goal, reachable) != StateCheck::kFree) {
    result.reason = "goal " + explain(goal, reachable);
    return result;
  }
  if (motionFree(start, goal, reachable)) {
    result.found = true;
    result.waypoints_camera = {start, goal};
    return result;
  }

  auto space = std::make_shared<InImageStateSpace>(intrinsics_, config_.min_depth_m, config_.max_depth_m, seed);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(std::make_shared<ImageValidityChecker>(si, *this, *space, reachable));
  si->setMotionValidator(std::make_shared<ImageMotionValidator>(si, *this, *space, reachable));
  si->setup();
  auto problem = std::make_shared<ob::ProblemDefinition>(si);
  ob::ScopedState<> start_state(space);
  ob::ScopedState<> goal_state(space);
  space->fromPoint(start, start_state.get());
  space->fromPoint(goal, goal_state.get());
  problem->setStartAndGoalStates(start_state, goal_state);
  const internal::BudgetedSolve solve = internal::solveRrtConnect(si, problem, config_.range_m, config_.max_iterations);
  result.iterations = solve.iterations;
  if (!solve.solved) {
    result.reason = "no free path found within " + std::to_string(config_.max_iterations) +
                    " RRT-Connect iterations (start and goal are free, but not connected in this image)";
    return result;
  }
  const auto& path = *problem->getSolutionPath()->as<og::PathGeometric>();
  std::vector<Eigen::Vector3d> points;
  for (std::size_t i = 0; i < path.getStateCount(); ++i) {
    points.push_back(space->toPoint(path.getState(i)));
  }
  result.waypoints_camera = internal::shortcutGreedily(
      points, [&](const Eigen::Vector3d& from, const Eigen::Vector3d& to) { return motionFree(from, to, reachable); });
  result.found = true;
  return result;
}

std::vector<Eigen::Vector3d> toWorld(const std::vector<Eigen::Vector3d>& points_camera,
                                     const Eigen::Isometry3d& world_T_camera) {
  std::vector<Eigen::Vector3d> world;
  world.reserve(points_camera.size());
  for (const Eigen::Vector3d& p : points_camera) {
    world.push_back(world_T_camera * p);
  }
  return world;
}

}  // namespace coharvest::planning
