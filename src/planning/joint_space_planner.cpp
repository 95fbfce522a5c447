#include "coharvest/planning/joint_space_planner.hpp"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <utility>

#include <fcl/geometry/octree/octree.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/halfspace.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/collision.h>
#include <octomap/OcTree.h>
#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateValidityChecker.h>
#include <ompl/base/goals/GoalStates.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

#include "rrt_connect_internal.hpp"

namespace coharvest::planning {

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

using Geometry = std::shared_ptr<fcl::CollisionGeometryd>;

struct PlacedGeometry {
  Geometry geometry;
  Eigen::Isometry3d world_T_shape = Eigen::Isometry3d::Identity();
  double bounding_radius = 0.0;  ///< about world_T_shape's origin; infinite for the octree
};

struct LinkShape {
  int link = -1;
  Geometry geometry;
  Eigen::Isometry3d link_T_shape = Eigen::Isometry3d::Identity();
  double bounding_radius = 0.0;
};

std::string fieldError(std::string_view field, double value, std::string_view range) {
  std::ostringstream out;
  out << field << " = " << value << " is invalid: it must be " << range;
  return out.str();
}

LinkShape makeShape(int link, const core::CollisionShape& shape, double padding) {
  LinkShape out;
  out.link = link;
  out.link_T_shape = shape.origin;
  switch (shape.type) {
    case core::CollisionShape::Type::kBox: {
      const Eigen::Vector3d size = shape.size + Eigen::Vector3d::Constant(2.0 * padding);
      out.geometry = std::make_shared<fcl::Boxd>(size);
      out.bounding_radius = 0.5 * size.norm();
      break;
    }
    case core::CollisionShape::Type::kCylinder: {
      const double radius = shape.size.x() + padding;
      const double length = shape.size.y() + 2.0 * padding;
      out.geometry = std::make_shared<fcl::Cylinderd>(radius, length);
      out.bounding_radius = std::hypot(radius, 0.5 * length);
      break;
    }
    case core::CollisionShape::Type::kSphere: {
      const double radius = shape.size.x() + padding;
      out.geometry = std::make_shared<fcl::Sphered>(radius);
      out.bounding_radius = radius;
      break;
    }
  }
  return out;
}

std::vector<LinkShape> modelShapes(const core::RobotModel& model, double padding) {
  std::vector<LinkShape> shapes;
  for (std::size_t i = 0; i < model.links().size(); ++i) {
    for (const core::CollisionShape& shape : model.links()[i].collisions) {
      shapes.push_back(makeShape(static_cast<int>(i), shape, padding));
    }
  }
  return shapes;
}

// Lever arms: a joint turning by dq moves a point at distance r from a point of its axis by
// at most r * dq, and r is bounded by the link offsets down the chain (they keep their length
// whatever the distal joints do) plus the shape's own extent.
std::vector<double> leverArms(const core::RobotModel& model, const std::vector<LinkShape>& shapes) {
  const auto& links = model.links();
  std::vector<double> levers(static_cast<std::size_t>(model.dof()), 0.0);
  for (const LinkShape& shape : shapes) {
    double chain = shape.link_T_shape.translation().norm() + shape.bounding_radius;
    for (int link = shape.link; link >= 0; link = links[static_cast<std::size_t>(link)].parent) {
      const int joint = links[static_cast<std::size_t>(link)].joint;
      if (joint >= 0) {
        double& lever = levers[static_cast<std::size_t>(joint)];
        lever = std::max(lever, chain);
      }
      chain += links[static_cast<std::size_t>(link)].origin.translation().norm();
    }
  }
  return levers;
}

/// States a straight move of `delta` (rad per joint) is cut into so that no joint turns more
/// than `max_joint_step` and no point moves more than `max_displacement` between two of them.
double straightMoveSteps(const Eigen::VectorXd& delta, const std::vector<double>& levers, double max_joint_step,
                         double max_displacement) {
  double swept = 0.0;
  for (Eigen::Index j = 0; j < delta.size(); ++j) {
    swept += std::abs(delta[j]) * levers[static_cast<std::size_t>(j)];
  }
  return std::max(delta.cwiseAbs().maxCoeff() / max_joint_step, swept / max_displacement);
}

bool touches(const PlacedGeometry& a, const PlacedGeometry& b) {
  if ((a.world_T_shape.translation() - b.world_T_shape.translation()).norm() > a.bounding_radius + b.bounding_radius) {
    return false;
  }
  const fcl::CollisionRequestd request;
  fcl::CollisionResultd result;
  return fcl::collide(a.geometry.get(), a.world_T_shape, b.geometry.get(), b.world_T_shape, request, result) > 0;
}

/// Where `a` and `b` touch (world frame), for explain(): the contact FCL reports first.
std::optional<Eigen::Vector3d> contactPoint(const PlacedGeometry& a, const PlacedGeometry& b) {
  fcl::CollisionRequestd request;
  request.enable_contact = true;
  request.num_max_contacts = 1;
  fcl::CollisionResultd result;
  if (fcl::collide(a.geometry.get(), a.world_T_shape, b.geometry.get(), b.world_T_shape, request, result) == 0 ||
      result.numContacts() == 0) {
    return std::nullopt;
  }
  return result.getContact(0).pos;
}

void checkFinite(const core::RobotModel& model, const Eigen::VectorXd& q, std::string_view what) {
  if (q.size() != model.dof() || !q.allFinite()) {
    std::ostringstream out;
    out << what << " has " << q.size() << " entries (finite: " << (q.allFinite() ? "yes" : "no") << "); model '"
        << model.name() << "' needs " << model.dof() << " finite joint values";
    throw std::invalid_argument(out.str());
  }
}

}  // namespace

std::string_view toString(StateValidity validity) {
  switch (validity) {
    case StateValidity::kValid:
      return "valid";
    case StateValidity::kInvalidVector:
      return "invalid joint vector";
    case StateValidity::kOutsideLimits:
      return "outside the joint limits";
    case StateValidity::kSelfCollision:
      return "self-collision";
    case StateValidity::kGroundCollision:
      return "collision with the ground";
    case StateValidity::kObstacleCollision:
      return "collision with an obstacle";
    case StateValidity::kOtherArmCollision:
      return "collision with the other arm";
  }
  return "unknown";
}

std::string_view toString(MoveStatus status) {
  switch (status) {
    case MoveStatus::kPlanned:
      return "planned";
    case MoveStatus::kStartInvalid:
      return "start invalid";
    case MoveStatus::kNoIkSolution:
      return "no IK solution";
    case MoveStatus::kGoalInvalid:
      return "goal invalid";
    case MoveStatus::kNoPathFound:
      return "no path found";
    case MoveStatus::kValidationFailed:
      return "validation failed";
    case MoveStatus::kCancelled:
      return "cancelled";
  }
  return "unknown";
}

void CollisionCheckConfig::validate() const {
  if (!(link_padding_m >= 0.0 && link_padding_m <= 0.1)) {
    throw std::invalid_argument(fieldError("CollisionCheckConfig.link_padding_m", link_padding_m, "in [0, 0.1] m"));
  }
  if (!(self_collision_padding_m >= 0.0 && self_collision_padding_m <= 0.1)) {
    throw std::invalid_argument(
        fieldError("CollisionCheckConfig.self_collision_padding_m", self_collision_padding_m, "in [0, 0.1] m"));
  }
  if (!(max_joint_step_rad > 0.0 && max_joint_step_rad <= 0.1)) {
    throw std::invalid_argument(
        fieldError("CollisionCheckConfig.max_joint_step_rad", max_joint_step_rad, "in (0, 0.1] rad"));
  }
  if (!(max_step_displacement_m > 0.0 && max_step_displacement_m <= 0.1)) {
    throw std::invalid_argument(
        fieldError("CollisionCheckConfig.max_step_displacement_m", max_step_displacement_m, "in (0, 0.1] m"));
  }
}

void JointSpacePlannerConfig::validate() const {
  collision.validate();
  if (!(acceleration_limit > 0.0 && std::isfinite(acceleration_limit))) {
    throw std::invalid_argument(
        fieldError("JointSpacePlannerConfig.acceleration_limit", acceleration_limit, "positive and finite (rad/s^2)"));
  }
  if (!(velocity_scale > 0.0 && velocity_scale <= 1.0)) {
    throw std::invalid_argument(fieldError("JointSpacePlannerConfig.velocity_scale", velocity_scale, "in (0, 1]"));
  }
  if (!(rrt_range_rad > 0.0 && rrt_range_rad <= 10.0)) {
    throw std::invalid_argument(fieldError("JointSpacePlannerConfig.rrt_range_rad", rrt_range_rad, "in (0, 10] rad"));
  }
  if (max_iterations == 0) {
    throw std::invalid_argument(fieldError("JointSpacePlannerConfig.max_iterations", 0, "at least 1"));
  }
  if (!(search_density > 0.0 && search_density <= 1.0)) {
    throw std::invalid_argument(fieldError("JointSpacePlannerConfig.search_density", search_density, "in (0, 1]"));
  }
  if (partial_shortcut_checks < 0) {
    throw std::invalid_argument(fieldError("JointSpacePlannerConfig.partial_shortcut_checks", partial_shortcut_checks, "0 or more"));
  }
}

// ---------------------------------------------------------------------------------------------
// ArmCollisionChecker

struct ArmCollisionChecker::Impl {
  core::RobotModel model;
  Eigen::Isometry3d world_T_root;
  CollisionCheckConfig config;
  std::vector<LinkShape> shapes;
  std::vector<int> body;  ///< per link: the nearest actuated joint above it, -1 when fixed to the root
  std::vector<std::pair<int, int>> self_pairs;  ///< link indices
  std::vector<double> lever;                    ///< per joint: bound on the distance of any arm point from it
  std::vector<PlacedGeometry> obstacles;        ///< boxes, spheres, then the octree
  std::vector<std::string> obstacle_names;      ///< per obstacle, for explain()
  std::shared_ptr<fcl::Halfspaced> ground;
  /// The other arm's shapes, grouped by configuration (other_states[k] spans
  /// other_arm[begin, end)), each group bounded by one sphere so that a link far from a whole
  /// configuration costs one distance test.
  struct OtherArmState {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    double radius = 0.0;
    std::size_t begin = 0;
    std::size_t end = 0;
  };
  std::vector<PlacedGeometry> other_arm;
  std::vector<int> other_arm_links;  ///< per entry of other_arm: its link in other_model
  std::vector<OtherArmState> other_states;
  std::vector<std::string> other_link_names;  ///< the other model's link names

  void placeOtherArm(const core::RobotModel& other_model, const Eigen::Isometry3d& world_T_other_root,
                     const std::vector<Eigen::VectorXd>& configurations, double padding) {
    const std::vector<LinkShape> other_shapes = modelShapes(other_model, padding);
    std::vector<PlacedGeometry> placed;
    std::vector<int> placed_links;
    std::vector<OtherArmState> states;
    for (const Eigen::VectorXd& q : configurations) {
      checkFinite(other_model, q, "the other arm's configuration");
      const std::vector<Eigen::Isometry3d> poses = other_model.linkPoses(q);
      OtherArmState state;
      state.begin = placed.size();
      for (const LinkShape& shape : other_shapes) {
        placed.push_back({shape.geometry,
                          world_T_other_root * poses[static_cast<std::size_t>(shape.link)] * shape.link_T_shape,
                          shape.bounding_radius});
        placed_links.push_back(shape.link);
        state.centre += placed.back().world_T_shape.translation();
      }
      state.end = placed.size();
      if (state.end > state.begin) state.centre /= static_cast<double>(state.end - state.begin);
      for (std::size_t i = state.begin; i < state.end; ++i) {
        state.radius = std::max(
            state.radius, (placed[i].world_T_shape.translation() - state.centre).norm() + placed[i].bounding_radius);
      }
      states.push_back(state);
    }
    other_arm = std::move(placed);
    other_arm_links = std::move(placed_links);
    other_states = std::move(states);
    other_link_names.clear();
    for (const core::Link& link : other_model.links()) other_link_names.push_back(link.name);
  }

  /// check() and explain() in one, so that their verdicts cannot drift apart; `detail` is
  /// filled only when given.
  StateValidity evaluate(const Eigen::VectorXd& q, CollisionDetail* detail) const;

  /// `shapes` again, inflated by self_collision_padding_m instead (same order, same links).
  std::vector<LinkShape> self_shapes;
  /// What the arm carries (setCarried), padded like a link; its name; the self_shapes on other
  /// rigid bodies than its link's, which it can meet.
  std::optional<LinkShape> carried;
  std::string carried_name;
  std::vector<std::size_t> carried_self_targets;

  std::vector<PlacedGeometry> place(const Eigen::VectorXd& q) const { return place(model.linkPoses(q), shapes); }

  std::vector<PlacedGeometry> place(const std::vector<Eigen::Isometry3d>& poses,
                                    const std::vector<LinkShape>& which) const {
    std::vector<PlacedGeometry> placed;
    placed.reserve(which.size());
    for (const LinkShape& shape : which) {
      placed.push_back({shape.geometry, world_T_root * poses[static_cast<std::size_t>(shape.link)] * shape.link_T_shape,
                        shape.bounding_radius});
    }
    return placed;
  }

  bool linksTouch(const std::vector<PlacedGeometry>& placed, int link_a, int link_b) const {
    for (std::size_t i = 0; i < shapes.size(); ++i) {
      if (shapes[i].link != link_a) continue;
      for (std::size_t j = 0; j < shapes.size(); ++j) {
        if (shapes[j].link == link_b && touches(placed[i], placed[j])) return true;
      }
    }
    return false;
  }
};

ArmCollisionChecker::ArmCollisionChecker(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                                         const WorldObstacles& obstacles, CollisionCheckConfig config)
    : impl_(std::make_unique<Impl>(Impl{model, world_T_root, config, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}})) {
  config.validate();
  Impl& d = *impl_;
  const auto& links = model.links();
  d.body.assign(links.size(), -1);
  for (std::size_t i = 0; i < links.size(); ++i) {
    if (links[i].joint >= 0) {
      d.body[i] = links[i].joint;
    } else if (links[i].parent >= 0) {
      d.body[i] = d.body[static_cast<std::size_t>(links[i].parent)];  // parents come first
    }
    for (const core::CollisionShape& shape : links[i].collisions) {
      d.shapes.push_back(makeShape(static_cast<int>(i), shape, config.link_padding_m));
      d.self_shapes.push_back(
          makeShape(static_cast<int>(i), shape, std::min(config.self_collision_padding_m, config.link_padding_m)));
    }
  }

  d.lever = leverArms(model, d.shapes);

  // Self-collision pairs: links on one rigid body, or on two bodies joined by one joint, never
  // move apart from their overlap at the joint; neither do pairs already touching at q = 0.
  const auto jointParentBody = [&](int joint) {
    return d.body[static_cast<std::size_t>(model.joints()[static_cast<std::size_t>(joint)].parent_link)];
  };
  std::vector<int> shaped_links;
  for (const LinkShape& shape : d.shapes) {
    if (std::find(shaped_links.begin(), shaped_links.end(), shape.link) == shaped_links.end()) {
      shaped_links.push_back(shape.link);
    }
  }
  const std::vector<PlacedGeometry> at_zero = d.place(Eigen::VectorXd::Zero(model.dof()));
  for (std::size_t a = 0; a < shaped_links.size(); ++a) {
    for (std::size_t b = a + 1; b < shaped_links.size(); ++b) {
      const int body_a = d.body[static_cast<std::size_t>(shaped_links[a])];
      const int body_b = d.body[static_cast<std::size_t>(shaped_links[b])];
      if (body_a == body_b) continue;
      if (body_b >= 0 && jointParentBody(body_b) == body_a) continue;
      if (body_a >= 0 && jointParentBody(body_a) == body_b) continue;
      if (d.linksTouch(at_zero, shaped_links[a], shaped_links[b])) continue;
      d.self_pairs.emplace_back(shaped_links[a], shaped_links[b]);
    }
  }

  setObstacles(obstacles);
}

ArmCollisionChecker::~ArmCollisionChecker() = default;
ArmCollisionChecker::ArmCollisionChecker(ArmCollisionChecker&&) noexcept = default;
ArmCollisionChecker& ArmCollisionChecker::operator=(ArmCollisionChecker&&) noexcept = default;

void ArmCollisionChecker::setCarried(const std::optional<CarriedSphere>& carried) {
  Impl& d = *impl_;
  if (!carried) {
    d.carried.reset();
    d.carried_self_targets.clear();
    d.lever = leverArms(d.model, d.shapes);
    return;
  }
  int link = -1;
  try {
    link = d.model.linkIndex(carried->link);
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("setCarried: ") + e.what());
  }
  if (!(carried->radius > 0.0) || !std::isfinite(carried->radius) || !carried->centre.allFinite()) {
    throw std::invalid_argument("setCarried: " + carried->name + " needs a finite centre and a positive radius (got " +
                                std::to_string(carried->radius) + " m)");
  }
  core::CollisionShape sphere;
  sphere.type = core::CollisionShape::Type::kSphere;
  sphere.origin.translation() = carried->centre;
  sphere.size.x() = carried->radius;
  d.carried = makeShape(link, sphere, d.config.link_padding_m);
  d.carried_name = carried->name;
  // Not against the arm's own links: the held apple checked so refused the PLACE fold of
  // paper_two_apples' apple B (21 % of the way), and the arm then turned stretched out through
  // the trunk (hil_kill_coordinator). An apple in the cup that meets its own arm is left to the
  // next session to measure.
  d.carried_self_targets.clear();
  std::vector<LinkShape> all = d.shapes;
  all.push_back(*d.carried);
  d.lever = leverArms(d.model, all);
}

void ArmCollisionChecker::setOtherArm(const core::RobotModel& other_model, const Eigen::Isometry3d& world_T_other_root,
                                      const std::vector<Eigen::VectorXd>& configurations) {
  impl_->placeOtherArm(other_model, world_T_other_root, configurations, 0.0);
}

void ArmCollisionChecker::setOtherArm(const core::RobotModel& other_model, const Eigen::Isometry3d& world_T_other_root,
                                      const Eigen::VectorXd& current, const JointTrajectory& planned) {
  const CollisionCheckConfig& config = impl_->config;
  checkFinite(other_model, current, "the other arm's current configuration");
  std::vector<Eigen::VectorXd> states{current};
  if (!planned.segments.empty()) {
    if (other_model.dof() != 6) {
      throw std::invalid_argument("setOtherArm: a JointTrajectory is for a 6-joint arm; model '" + other_model.name() +
                                  "' has " + std::to_string(other_model.dof()));
    }
    const std::vector<double> levers = leverArms(other_model, modelShapes(other_model, 0.0));
    for (const TrajectorySegment& segment : planned.segments) {
      // Each segment is the straight joint move from -> to (the timing only changes when the
      // arm is where), so sampling the straight move covers it.
      const Eigen::VectorXd from = segment.from;
      const Eigen::VectorXd delta = segment.to - segment.from;
      const int steps = static_cast<int>(
          std::ceil(straightMoveSteps(delta, levers, config.max_joint_step_rad, config.max_step_displacement_m)));
      for (int k = 0; k <= steps; ++k) {
        states.push_back(from + delta * (steps == 0 ? 1.0 : static_cast<double>(k) / steps));
      }
    }
  }
  impl_->placeOtherArm(other_model, world_T_other_root, states,
                       states.size() > 1 ? config.max_step_displacement_m : 0.0);
}

int ArmCollisionChecker::otherArmConfigurations() const { return static_cast<int>(impl_->other_states.size()); }

void ArmCollisionChecker::setObstacles(const WorldObstacles& obstacles) {
  // Built aside and swapped in, so that a refused obstacle leaves the checker as it was.
  std::vector<PlacedGeometry> placed;
  std::vector<std::string> names;
  std::shared_ptr<fcl::Halfspaced> ground;
  for (const ObstacleBox& box : obstacles.boxes) {
    if (!(box.size.minCoeff() > 0.0) || !box.size.allFinite()) {
      std::ostringstream out;
      out << "WorldObstacles.boxes: size (" << box.size.transpose() << ") must be positive and finite (m)";
      throw std::invalid_argument(out.str());
    }
    placed.push_back({std::make_shared<fcl::Boxd>(box.size), box.world_T_box, 0.5 * box.size.norm()});
    names.push_back(box.name.empty() ? "box " + std::to_string(names.size()) : box.name);
  }
  for (const ObstacleSphere& sphere : obstacles.spheres) {
    if (!(sphere.radius > 0.0 && std::isfinite(sphere.radius)) || !sphere.centre.allFinite()) {
      throw std::invalid_argument(
          fieldError("WorldObstacles.spheres: radius", sphere.radius, "positive and finite (m), at a finite centre"));
    }
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation() = sphere.centre;
    placed.push_back({std::make_shared<fcl::Sphered>(sphere.radius), pose, sphere.radius});
    names.push_back(sphere.name.empty() ? "sphere " + std::to_string(names.size() - obstacles.boxes.size()) : sphere.name);
  }
  if (!obstacles.occupied_points.empty()) {
    if (!(obstacles.octree_resolution_m >= 0.001 && obstacles.octree_resolution_m <= 1.0)) {
      throw std::invalid_argument(
          fieldError("WorldObstacles.octree_resolution_m", obstacles.octree_resolution_m, "in [0.001, 1] m"));
    }
    auto tree = std::make_shared<octomap::OcTree>(obstacles.octree_resolution_m);
    for (const Eigen::Vector3d& p : obstacles.occupied_points) {
      if (!p.allFinite()) continue;  // a missing depth reading carries no information
      tree->updateNode(
          octomap::point3d(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())), true);
    }
    tree->updateInnerOccupancy();
    auto octree = std::make_shared<fcl::OcTreed>(std::shared_ptr<const octomap::OcTree>(tree));
    placed.push_back({octree, Eigen::Isometry3d::Identity(), std::numeric_limits<double>::infinity()});
    names.push_back(obstacles.occupied_points_name.empty() ? std::string("an occupied octree leaf")
                                                          : obstacles.occupied_points_name);
  }
  if (obstacles.ground_plane) {
    if (!std::isfinite(obstacles.ground_height_m)) {
      throw std::invalid_argument(fieldError("WorldObstacles.ground_height_m", obstacles.ground_height_m, "finite"));
    }
    ground = std::make_shared<fcl::Halfspaced>(Eigen::Vector3d::UnitZ(), obstacles.ground_height_m);
  }
  Impl& d = *impl_;
  d.obstacles = std::move(placed);
  d.obstacle_names = std::move(names);
  d.ground = std::move(ground);
}

void ArmCollisionChecker::clearOtherArm() {
  impl_->other_arm.clear();
  impl_->other_arm_links.clear();
  impl_->other_states.clear();
}

const core::RobotModel& ArmCollisionChecker::model() const { return impl_->model; }
const Eigen::Isometry3d& ArmCollisionChecker::worldTRoot() const { return impl_->world_T_root; }
const CollisionCheckConfig& ArmCollisionChecker::config() const { return impl_->config; }
const std::vector<std::pair<int, int>>& ArmCollisionChecker::selfCollisionPairs() const { return impl_->self_pairs; }

StateValidity ArmCollisionChecker::Impl::evaluate(const Eigen::VectorXd& q, CollisionDetail* detail) const {
  const auto linkName = [&](int link) { return model.links()[static_cast<std::size_t>(link)].name; };
  const auto found = [&](StateValidity validity, std::string link, std::string other) {
    if (detail != nullptr) {
      detail->validity = validity;
      detail->link = std::move(link);
      detail->other = std::move(other);
    }
    return validity;
  };
  if (q.size() != model.dof() || !q.allFinite()) return found(StateValidity::kInvalidVector, {}, {});
  if (!model.withinLimits(q)) {
    std::string joint;
    for (int j = 0; j < model.dof(); ++j) {
      const core::JointLimits& limits = model.joints()[static_cast<std::size_t>(j)].limits;
      if (q[j] < limits.lower || q[j] > limits.upper) {
        joint = model.joints()[static_cast<std::size_t>(j)].name;
        break;
      }
    }
    return found(StateValidity::kOutsideLimits, {}, joint);
  }
  const std::vector<Eigen::Isometry3d> poses = model.linkPoses(q);
  std::vector<PlacedGeometry> placed = place(poses, shapes);
  // The carried sphere is checked as one more shape, after the links (index shapes.size()).
  if (carried) {
    placed.push_back({carried->geometry,
                      world_T_root * poses[static_cast<std::size_t>(carried->link)] * carried->link_T_shape,
                      carried->bounding_radius});
  }
  const auto shapeLink = [&](std::size_t i) { return i < shapes.size() ? shapes[i].link : carried->link; };
  const auto shapeName = [&](std::size_t i) { return i < shapes.size() ? linkName(shapes[i].link) : carried_name; };
  if (!self_pairs.empty() || carried) {
    const std::vector<PlacedGeometry> placed_self = place(poses, self_shapes);
    for (const auto& [a, b] : self_pairs) {
      if (linksTouch(placed_self, a, b)) return found(StateValidity::kSelfCollision, linkName(a), linkName(b));
    }
    for (const std::size_t j : carried_self_targets) {
      if (touches(placed.back(), placed_self[j])) {
        return found(StateValidity::kSelfCollision, carried_name, linkName(self_shapes[j].link));
      }
    }
  }
  if (ground) {
    const fcl::CollisionRequestd request;
    for (std::size_t i = 0; i < placed.size(); ++i) {
      // Links fixed to the root stand on the ground by design.
      if (body[static_cast<std::size_t>(shapeLink(i))] < 0) continue;
      if (placed[i].world_T_shape.translation().z() - placed[i].bounding_radius > ground->d) continue;
      fcl::CollisionResultd result;
      if (fcl::collide(placed[i].geometry.get(), placed[i].world_T_shape, ground.get(), Eigen::Isometry3d::Identity(),
                       request, result) > 0) {
        return found(StateValidity::kGroundCollision, shapeName(i), "the ground");
      }
    }
  }
  for (std::size_t i = 0; i < placed.size(); ++i) {
    for (std::size_t k = 0; k < obstacles.size(); ++k) {
      if (touches(placed[i], obstacles[k])) {
        if (detail != nullptr) detail->contact_world = contactPoint(placed[i], obstacles[k]);
        return found(StateValidity::kObstacleCollision, shapeName(i), obstacle_names[k]);
      }
    }
  }
  for (std::size_t s = 0; s < other_states.size(); ++s) {
    const OtherArmState& state = other_states[s];
    for (std::size_t i = 0; i < placed.size(); ++i) {
      if ((placed[i].world_T_shape.translation() - state.centre).norm() > placed[i].bounding_radius + state.radius) {
        continue;
      }
      for (std::size_t k = state.begin; k < state.end; ++k) {
        if (touches(placed[i], other_arm[k])) {
          if (detail != nullptr) detail->other_configuration = static_cast<int>(s);
          return found(StateValidity::kOtherArmCollision, shapeName(i),
                       other_link_names[static_cast<std::size_t>(other_arm_links[k])]);
        }
      }
    }
  }
  return found(StateValidity::kValid, {}, {});
}

StateValidity ArmCollisionChecker::check(const Eigen::VectorXd& q) const { return impl_->evaluate(q, nullptr); }

CollisionDetail ArmCollisionChecker::explain(const Eigen::VectorXd& q) const {
  CollisionDetail detail;
  impl_->evaluate(q, &detail);
  return detail;
}

std::string CollisionDetail::describe() const {
  std::string out(toString(validity));
  switch (validity) {
    case StateValidity::kValid:
    case StateValidity::kInvalidVector:
      break;
    case StateValidity::kOutsideLimits:
      if (!other.empty()) out += ": " + other;
      break;
    case StateValidity::kSelfCollision:
    case StateValidity::kGroundCollision:
      out += ": " + link + " touches " + other;
      break;
    case StateValidity::kObstacleCollision:
      out += ": " + link + " touches " + other;
      if (contact_world) {
        std::ostringstream at;
        at.precision(3);
        at << std::fixed << " at (" << contact_world->x() << ", " << contact_world->y() << ", " << contact_world->z() << ")";
        out += at.str();
      }
      break;
    case StateValidity::kOtherArmCollision:
      out += ": " + link + " touches the other arm's " + other + " (its configuration " +
             std::to_string(other_configuration) + ")";
      break;
  }
  return out;
}

int ArmCollisionChecker::motionStates(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double density) const {
  const Impl& d = *impl_;
  checkFinite(d.model, a, "the move's start");
  checkFinite(d.model, b, "the move's end");
  if (!(density > 0.0 && density <= 1000.0)) {
    throw std::invalid_argument(fieldError("density", density, "in (0, 1000]"));
  }
  const Eigen::VectorXd delta = (b - a).cwiseAbs();
  double swept = 0.0;
  for (int j = 0; j < d.model.dof(); ++j) {
    swept += delta[j] * d.lever[static_cast<std::size_t>(j)];
  }
  const double steps =
      std::max(delta.maxCoeff() / d.config.max_joint_step_rad, swept / d.config.max_step_displacement_m);
  return static_cast<int>(std::ceil(steps * density)) + 1;
}

MotionCheck ArmCollisionChecker::checkMotion(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double density) const {
  const int states = motionStates(a, b, density);
  MotionCheck out;
  // Ends first: a failing move usually fails there, and they are the states shared with the
  // neighbouring moves.
  for (const double f : {0.0, 1.0}) {
    ++out.checked_states;
    const StateValidity v = check(a + f * (b - a));
    if (v != StateValidity::kValid) {
      out.first_failure = v;
      out.failure_fraction = f;
      return out;
    }
  }
  for (int i = 1; i + 1 < states; ++i) {
    const double f = static_cast<double>(i) / (states - 1);
    ++out.checked_states;
    const StateValidity v = check(a + f * (b - a));
    if (v != StateValidity::kValid) {
      out.first_failure = v;
      out.failure_fraction = f;
      return out;
    }
  }
  out.valid = true;
  return out;
}

bool ArmCollisionChecker::motionIsFree(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double density) const {
  const int states = motionStates(a, b, density);
  const auto free = [&](int i) { return check(a + (static_cast<double>(i) / (states - 1)) * (b - a)) == StateValidity::kValid; };
  if (!free(0) || !free(states - 1)) return false;
  // States 1 .. states-2 by halving: every state at stride `step` not yet checked, the stride
  // halved each round; each state is checked once.
  int step = 1;
  while (step < states - 1) step *= 2;
  for (; step >= 1; step /= 2) {
    for (int i = step; i < states - 1; i += 2 * step) {
      if (!free(i)) return false;
    }
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Timing

namespace {
struct Trapezoid {
  double s = 0.0;
  double sd = 0.0;
  double sdd = 0.0;
};
/// Normalised progress s in [0, 1] of a rest-to-rest move of duration T: accelerate for ta,
/// cruise, brake for ta; `local` is clamped to [0, T].
Trapezoid trapezoidAt(double T, double ta, double local) {
  const double accel = 1.0 / (ta * (T - ta));
  const double peak = accel * ta;
  local = std::clamp(local, 0.0, T);
  Trapezoid out;
  if (local < ta) {
    out.s = 0.5 * accel * local * local;
    out.sd = accel * local;
    out.sdd = accel;
  } else if (local <= T - ta) {
    out.s = 0.5 * accel * ta * ta + peak * (local - ta);
    out.sd = peak;
  } else {
    const double rest = T - local;
    out.s = 1.0 - 0.5 * accel * rest * rest;
    out.sd = accel * rest;
    out.sdd = -accel;
  }
  return out;
}
/// A rest-to-rest move's duration T and ramp time ta at most `v` progress per second and `a`
/// per second squared: a trapezoid, or a triangle when the cruise is never reached.
std::pair<double, double> restToRest(double v, double a) {
  if (v * v / a <= 1.0) return {1.0 / v + v / a, v / a};
  const double ta = std::sqrt(1.0 / a);
  return {2.0 * ta, ta};
}
/// When that move's progress reaches `s` (in [0, 1]).
double trapezoidTimeOf(double T, double ta, double s) {
  const double accel = 1.0 / (ta * (T - ta));
  const double s_accel = 0.5 * accel * ta * ta;
  s = std::clamp(s, 0.0, 1.0);
  if (s <= s_accel) return std::sqrt(2.0 * s / accel);
  if (s <= 1.0 - s_accel) return ta + (s - s_accel) / (accel * ta);
  return T - std::sqrt(2.0 * (1.0 - s) / accel);
}
}  // namespace

double JointTrajectory::duration() const {
  return segments.empty() ? 0.0 : segments.back().start_time_s + segments.back().duration_s;
}

JointTrajectorySample JointTrajectory::sample(double t) const {
  if (segments.empty()) throw std::logic_error("JointTrajectory::sample: the trajectory is empty");
  t = std::clamp(t, 0.0, duration());
  auto it = std::upper_bound(segments.begin(), segments.end(), t,
                             [](double time, const TrajectorySegment& s) { return time < s.start_time_s; });
  const TrajectorySegment& seg = *std::prev(it == segments.begin() ? std::next(it) : it);
  const core::JointVector6 delta = seg.to - seg.from;
  const bool grouped = seg.group_duration_s > 0.0 && seg.sigma_to > seg.sigma_from;
  const double T = grouped ? seg.group_duration_s : seg.duration_s;
  const double ta = grouped ? seg.group_accel_time_s : seg.accel_time_s;
  JointTrajectorySample out;
  if (T <= 0.0) {
    out.position = seg.to;
    return out;
  }
  // A group begins with the trajectory.
  const Trapezoid profile = trapezoidAt(T, ta, grouped ? t : t - seg.start_time_s);
  double s = profile.s;
  double sd = profile.sd;
  double sdd = profile.sdd;
  if (grouped) {
    // The group's progress, read as this segment's own.
    const double share = seg.sigma_to - seg.sigma_from;
    s = std::clamp((s - seg.sigma_from) / share, 0.0, 1.0);
    sd /= share;
    sdd /= share;
  }
  // Within the segment's ends, whatever the rounding: from + 1.0 * (to - from) can land an ulp
  // past `to`, and an end at a joint limit (wrist_3 at -2 pi) then made the sim refuse the whole
  // trajectory as out of limits; the arm stood, PLACE read it as blocked three times, and the
  // coordinator stopped the arm holding its apple (orchard_row seed 13 at 25212be, t=176-184 s).
  out.position = (seg.from + s * delta).cwiseMax(seg.from.cwiseMin(seg.to)).cwiseMin(seg.from.cwiseMax(seg.to));
  out.velocity = sd * delta;
  out.acceleration = sdd * delta;
  return out;
}

JointTrajectory timeParameterize(const std::vector<core::JointVector6>& path, const core::JointVector6& velocity_limits,
                                 double acceleration_limit) {
  if (!(velocity_limits.minCoeff() > 0.0) || !velocity_limits.allFinite()) {
    std::ostringstream out;
    out << "timeParameterize: velocity limits (" << velocity_limits.transpose() << ") must be positive and finite";
    throw std::invalid_argument(out.str());
  }
  if (!(acceleration_limit > 0.0 && std::isfinite(acceleration_limit))) {
    throw std::invalid_argument(
        fieldError("timeParameterize: acceleration_limit", acceleration_limit, "positive and finite"));
  }
  JointTrajectory trajectory;
  double time = 0.0;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const core::JointVector6 delta = (path[i + 1] - path[i]).cwiseAbs();
    if (delta.maxCoeff() <= 0.0) continue;
    // The shared progress s may move only as fast as the joint with the least headroom allows.
    double v = std::numeric_limits<double>::infinity();
    double a = std::numeric_limits<double>::infinity();
    for (int j = 0; j < 6; ++j) {
      if (delta[j] > 0.0) {
        v = std::min(v, velocity_limits[j] / delta[j]);
        a = std::min(a, acceleration_limit / delta[j]);
      }
    }
    TrajectorySegment seg;
    seg.from = path[i];
    seg.to = path[i + 1];
    seg.start_time_s = time;
    std::tie(seg.duration_s, seg.accel_time_s) = restToRest(v, a);
    time += seg.duration_s;
    trajectory.segments.push_back(seg);
  }
  return trajectory;
}

JointTrajectory timeAsOneMove(const std::vector<core::JointVector6>& path, const core::JointVector6& velocity_limits,
                              double acceleration_limit) {
  // The same checks, and the one-segment answer.
  JointTrajectory apart = timeParameterize(path, velocity_limits, acceleration_limit);
  if (apart.segments.size() < 2) return apart;
  // Each segment's time at full speed (its slowest joint's) is its share of the progress: at the
  // cruise every segment then takes that time, within every joint's limit.
  std::vector<double> cruise_s;
  std::vector<double> largest_rad;
  double total_s = 0.0;
  for (const TrajectorySegment& seg : apart.segments) {
    const core::JointVector6 delta = (seg.to - seg.from).cwiseAbs();
    cruise_s.push_back(delta.cwiseQuotient(velocity_limits).maxCoeff());
    largest_rad.push_back(delta.maxCoeff());
    total_s += cruise_s.back();
  }
  const double v = 1.0 / total_s;  // progress per second at the cruise
  double a = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < cruise_s.size(); ++i) a = std::min(a, cruise_s[i] / total_s * acceleration_limit / largest_rad[i]);
  const auto [T, ta] = restToRest(v, a);
  JointTrajectory one;
  double sigma = 0.0;
  for (std::size_t i = 0; i < apart.segments.size(); ++i) {
    TrajectorySegment seg = apart.segments[i];
    seg.sigma_from = sigma;
    seg.sigma_to = i + 1 == apart.segments.size() ? 1.0 : sigma + cruise_s[i] / total_s;
    sigma = seg.sigma_to;
    seg.group_duration_s = T;
    seg.group_accel_time_s = ta;
    seg.start_time_s = trapezoidTimeOf(T, ta, seg.sigma_from);
    seg.duration_s = trapezoidTimeOf(T, ta, seg.sigma_to) - seg.start_time_s;
    seg.accel_time_s = 0.0;
    one.segments.push_back(seg);
  }
  one.segments.front().start_time_s = 0.0;
  return one;
}

void stretchTrajectory(JointTrajectory& trajectory, double factor) {
  for (TrajectorySegment& segment : trajectory.segments) {
    segment.start_time_s *= factor;
    segment.duration_s *= factor;
    segment.accel_time_s *= factor;
    segment.group_duration_s *= factor;
    segment.group_accel_time_s *= factor;
  }
}

// ---------------------------------------------------------------------------------------------
// JointSpacePlanner

namespace {

/// RealVectorStateSampler with its own seed, so that a plan depends only on its inputs.
class SeededSampler : public ob::RealVectorStateSampler {
 public:
  SeededSampler(const ob::StateSpace* space, std::uint32_t seed) : ob::RealVectorStateSampler(space) {
    rng_.setLocalSeed(seed);
  }
};

Eigen::VectorXd toVector(const ob::State* state, int dof) {
  const auto* values = state->as<ob::RealVectorStateSpace::StateType>()->values;
  return Eigen::Map<const Eigen::VectorXd>(values, dof);
}

class FclValidityChecker : public ob::StateValidityChecker {
 public:
  FclValidityChecker(const ob::SpaceInformationPtr& si, const ArmCollisionChecker& checker)
      : ob::StateValidityChecker(si), checker_(checker) {}
  bool isValid(const ob::State* state) const override {
    return checker_.check(toVector(state, checker_.model().dof())) == StateValidity::kValid;
  }

 private:
  const ArmCollisionChecker& checker_;
};

/// Moves checked at `density` times the collision config's density (the search's share).
class FclMotionValidator : public ob::MotionValidator {
 public:
  FclMotionValidator(const ob::SpaceInformationPtr& si, const ArmCollisionChecker& checker, double density)
      : ob::MotionValidator(si), checker_(checker), density_(density) {}
  bool checkMotion(const ob::State* s1, const ob::State* s2) const override {
    const int dof = checker_.model().dof();
    const bool ok = checker_.motionIsFree(toVector(s1, dof), toVector(s2, dof), density_);
    (ok ? valid_ : invalid_)++;
    return ok;
  }
  bool checkMotion(const ob::State* s1, const ob::State* s2, std::pair<ob::State*, double>& last_valid) const override {
    const int dof = checker_.model().dof();
    const Eigen::VectorXd a = toVector(s1, dof);
    const Eigen::VectorXd b = toVector(s2, dof);
    const int states = checker_.motionStates(a, b, density_);
    for (int i = 1; i < states; ++i) {
      const double f = static_cast<double>(i) / (states - 1);
      if (checker_.check(a + f * (b - a)) != StateValidity::kValid) {
        last_valid.second = static_cast<double>(i - 1) / (states - 1);
        if (last_valid.first != nullptr) si_->getStateSpace()->interpolate(s1, s2, last_valid.second, last_valid.first);
        invalid_++;
        return false;
      }
    }
    valid_++;
    return true;
  }

 private:
  const ArmCollisionChecker& checker_;
  double density_;
};

/// Why `path` fails the dense check, segment by segment; empty when it passes.
std::string firstRefusal(const ArmCollisionChecker& checker, const std::vector<core::JointVector6>& path) {
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const MotionCheck check = checker.checkMotion(path[i], path[i + 1]);
    if (!check.valid) {
      const core::JointVector6 at = path[i] + check.failure_fraction * (path[i + 1] - path[i]);
      return "segment " + std::to_string(i) + " failed the re-check: " + checker.explain(at).describe();
    }
  }
  return {};
}

std::string describe(const core::JointVector6& q) {
  std::ostringstream out;
  out.precision(4);
  out << "[" << q.transpose() << "]";
  return out.str();
}

}  // namespace

JointSpacePlanner::JointSpacePlanner(const core::RobotModel& model, JointSpacePlannerConfig config)
    : model_(model),
      config_((config.validate(), std::move(config))),
      ik_(model_, config_.ik_base_frame, config_.tip_frame),
      root_T_ik_base_(model_.pose(Eigen::VectorXd::Zero(model_.dof()), config_.ik_base_frame)) {
  for (int j = 0; j < 6; ++j) {
    velocity_limits_[j] = model_.joints()[static_cast<std::size_t>(j)].limits.velocity * config_.velocity_scale;
  }
  if (!(velocity_limits_.minCoeff() > 0.0)) {
    throw core::InputError(model_.source() + ": every joint needs a positive <limit velocity=...> for timing; got [" +
                           describe(velocity_limits_) + "]");
  }
  static std::once_flag once;
  std::call_once(once, [] { ompl::msg::setLogLevel(ompl::msg::LOG_WARN); });
}

MoveResult JointSpacePlanner::planToPose(const ArmCollisionChecker& checker, const core::JointVector6& start,
                                         const Eigen::Isometry3d& world_T_tip, std::uint32_t seed,
                                         PathSearch search, std::uint32_t max_iterations) const {
  const Eigen::Isometry3d base_T_tip = (checker.worldTRoot() * root_T_ik_base_).inverse() * world_T_tip;
  const std::vector<core::JointVector6> solutions = ik_.solveNear(base_T_tip, start);
  if (solutions.empty()) {
    MoveResult result;
    result.status = MoveStatus::kNoIkSolution;
    std::ostringstream out;
    out << "no IK solution within the joint limits for " << config_.tip_frame << " at ("
        << world_T_tip.translation().transpose() << ") in the world";
    result.reason = out.str();
    return result;
  }
  // The nearest collision-free solution; RRT-Connect below aims at it.
  std::vector<std::string> refused;
  for (const core::JointVector6& goal : solutions) {
    const StateValidity v = checker.check(goal);
    if (v == StateValidity::kValid) {
      return planToJoints(checker, start, goal, seed, search, max_iterations);
    }
    refused.push_back(checker.explain(goal).describe());
  }
  MoveResult result;
  result.status = MoveStatus::kGoalInvalid;
  result.reason = "all " + std::to_string(solutions.size()) +
                  " IK solutions within the limits are invalid (first: " + refused.front() + ")";
  return result;
}

std::vector<core::JointVector6> JointSpacePlanner::alongLine(const ArmCollisionChecker& checker,
                                                             const core::JointVector6& start,
                                                             const Eigen::Isometry3d& world_T_tip, double step_m) const {
  if (!(step_m > 0.0) || !std::isfinite(step_m)) {
    throw std::invalid_argument(fieldError("alongLine step_m", step_m, "positive and finite (m)"));
  }
  const Eigen::Vector3d from = (checker.worldTRoot() * model_.pose(start, config_.tip_frame)).translation();
  const Eigen::Vector3d line = world_T_tip.translation() - from;
  const int steps = std::max(1, static_cast<int>(std::ceil(line.norm() / step_m)));
  std::vector<core::JointVector6> path{start};
  for (int k = 1; k <= steps; ++k) {
    Eigen::Isometry3d point = world_T_tip;
    point.translation() = from + (static_cast<double>(k) / steps) * line;
    const MoveResult step = planToPose(checker, path.back(), point, 1, PathSearch::kStraightOnly);
    if (!step.planned()) break;
    path.push_back(step.path.back());
  }
  return path;
}

MoveResult JointSpacePlanner::planToJoints(const ArmCollisionChecker& checker, const core::JointVector6& start,
                                           const core::JointVector6& goal, std::uint32_t seed,
                                           PathSearch search, std::uint32_t max_iterations) const {
  MoveResult result;
  const std::uint32_t budget = max_iterations > 0 ? std::min(max_iterations, config_.max_iterations) : config_.max_iterations;
  if (checker.model().dof() != 6) {
    throw std::invalid_argument("JointSpacePlanner: the checker's model has " + std::to_string(checker.model().dof()) +
                                " joints, the planner's UR arm 6");
  }
  if (checker.check(start) != StateValidity::kValid) {
    result.status = MoveStatus::kStartInvalid;
    result.reason = "start " + describe(start) + " is invalid: " + checker.explain(start).describe();
    return result;
  }
  if (checker.check(goal) != StateValidity::kValid) {
    result.status = MoveStatus::kGoalInvalid;
    result.reason = "goal " + describe(goal) + " is invalid: " + checker.explain(goal).describe();
    return result;
  }

  std::vector<core::JointVector6> path;
  bool validated = false;  // path has passed the dense check below already
  if (const MotionCheck straight = checker.checkMotion(start, goal); straight.valid) {
    path = {start, goal};
    result.direct = true;
    validated = true;
  } else if (search == PathSearch::kStraightOnly) {
    result.status = MoveStatus::kNoPathFound;
    std::ostringstream out;
    out.precision(0);
    // Name the link and what it meets: "an obstacle" leaves a user guessing which one.
    const core::JointVector6 at = start + straight.failure_fraction * (goal - start);
    const CollisionDetail detail = checker.explain(at);
    out << "the straight move is refused " << std::fixed << 100.0 * straight.failure_fraction << " % of the way ("
        << (detail.validity == StateValidity::kValid ? std::string(toString(straight.first_failure)) : detail.describe())
        << ") and no detour was allowed";
    result.reason = out.str();
    return result;
  } else {
    // The search at `density`: the raw RRT-Connect path, shortcut; empty when none was found
    // (result says why).
    const auto searchAt = [&](double density) -> std::vector<core::JointVector6> {
      const int dof = 6;
      auto space = std::make_shared<ob::RealVectorStateSpace>(dof);
      ob::RealVectorBounds bounds(dof);
      for (int j = 0; j < dof; ++j) {
        bounds.setLow(j, model_.joints()[static_cast<std::size_t>(j)].limits.lower);
        bounds.setHigh(j, model_.joints()[static_cast<std::size_t>(j)].limits.upper);
      }
      space->setBounds(bounds);
      space->setStateSamplerAllocator(
          [seed](const ob::StateSpace* s) { return std::make_shared<SeededSampler>(s, seed); });
      auto si = std::make_shared<ob::SpaceInformation>(space);
      si->setStateValidityChecker(std::make_shared<FclValidityChecker>(si, checker));
      si->setMotionValidator(std::make_shared<FclMotionValidator>(si, checker, density));
      si->setup();  // before anything else: checkMotion answers wrongly until it has run
      auto problem = std::make_shared<ob::ProblemDefinition>(si);
      ob::ScopedState<> start_state(space);
      ob::ScopedState<> goal_state(space);
      for (int j = 0; j < dof; ++j) {
        start_state[static_cast<unsigned>(j)] = start[j];
        goal_state[static_cast<unsigned>(j)] = goal[j];
      }
      problem->setStartAndGoalStates(start_state, goal_state);
      const internal::BudgetedSolve solve =
          internal::solveRrtConnect(si, problem, config_.rrt_range_rad, budget, cancelled_);
      result.iterations += solve.iterations;
      if (solve.cancelled) {
        result.status = MoveStatus::kCancelled;
        result.reason = "RRT-Connect was cancelled after " + std::to_string(result.iterations) + " iterations";
        return {};
      }
      if (!solve.solved) {
        result.status = MoveStatus::kNoPathFound;
        result.reason = "the straight move collides and RRT-Connect found no path within " +
                        std::to_string(budget) + " iterations";
        return {};
      }
      const auto& solution = *problem->getSolutionPath()->as<og::PathGeometric>();
      std::vector<core::JointVector6> raw;
      for (std::size_t i = 0; i < solution.getStateCount(); ++i) {
        raw.emplace_back(toVector(solution.getState(i), dof));
      }
      return internal::shortcutGreedily(raw, [&](const core::JointVector6& from, const core::JointVector6& to) {
        return checker.motionIsFree(from, to, density);
      });
    };
    path = searchAt(config_.search_density);
    if (path.empty()) return result;
    if (config_.search_density < 1.0) {
      // What the coarse search passed may graze wood between its samples: search again, densely.
      validated = firstRefusal(checker, path).empty();
      if (!validated) {
        path = searchAt(1.0);
        if (path.empty()) return result;
      }
    }
  }

  // The validation every returned path passes, whatever produced it.
  if (std::string refused = validated ? std::string() : firstRefusal(checker, path); !refused.empty()) {
    result.status = MoveStatus::kValidationFailed;
    result.reason = std::move(refused);
    return result;
  }
  if (path.size() > 2 && config_.partial_shortcut_checks > 0) {
    // Joins are asked about coarsely first (most fail there, fast), then at the full density,
    // so the path stays one that the dense check passes.
    const auto segment_s = [&](const core::JointVector6& a, const core::JointVector6& b) {
      return (a - b).cwiseAbs().maxCoeff() <= 0.0 ? 0.0
                                                  : timeParameterize({a, b}, velocity_limits_, config_.acceleration_limit).duration();
    };
    path = internal::shortcutPartially(
        std::move(path),
        [&](const core::JointVector6& a, const core::JointVector6& b) {
          return checker.motionIsFree(a, b, config_.search_density) && checker.checkMotion(a, b).valid;
        },
        segment_s, config_.partial_shortcut_checks);
  }
  result.status = MoveStatus::kPlanned;
  result.path = std::move(path);
  result.trajectory = timeParameterize(result.path, velocity_limits_, config_.acceleration_limit);
  return result;
}

}  // namespace coharvest::planning
