#include "coharvest/planning/heuristic_positioning.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <sstream>
#include <stdexcept>

namespace coharvest::planning {

namespace {

std::string fieldError(std::string_view field, double value, std::string_view range) {
  std::ostringstream out;
  out << "HeuristicPositioningConfig." << field << " = " << value << " is invalid: it must be " << range;
  return out.str();
}

/// Is the sight line a -> b clear of the known obstacles by `clearance`?
bool sightLineClear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const WorldObstacles& obstacles,
                    double clearance) {
  for (const ObstacleSphere& sphere : obstacles.spheres) {
    if (distanceToSegment(sphere.centre, a, b) < sphere.radius + clearance) return false;
  }
  if (!obstacles.boxes.empty()) {
    // Samples no farther apart than the clearance, each tested against the box grown by the
    // clearance: a box corner can cut between two samples by at most that much.
    const double length = (b - a).norm();
    const int samples = std::max(2, static_cast<int>(std::ceil(length / clearance)) + 1);
    for (const ObstacleBox& box : obstacles.boxes) {
      const Eigen::Isometry3d box_T_world = box.world_T_box.inverse();
      const Eigen::Vector3d half = 0.5 * box.size + Eigen::Vector3d::Constant(clearance);
      for (int i = 0; i < samples; ++i) {
        const Eigen::Vector3d p = box_T_world * (a + (b - a) * (static_cast<double>(i) / (samples - 1)));
        if ((p.cwiseAbs() - half).maxCoeff() <= 0.0) return false;
      }
    }
  }
  if (!obstacles.occupied_points.empty()) {
    const Eigen::Vector3d lo = a.cwiseMin(b) - Eigen::Vector3d::Constant(clearance);
    const Eigen::Vector3d hi = a.cwiseMax(b) + Eigen::Vector3d::Constant(clearance);
    for (const Eigen::Vector3d& p : obstacles.occupied_points) {
      if ((p - lo).minCoeff() < 0.0 || (hi - p).minCoeff() < 0.0) continue;
      if (distanceToSegment(p, a, b) < clearance) return false;
    }
  }
  return true;
}

}  // namespace

double distanceToSegment(const Eigen::Vector3d& point, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double length2 = ab.squaredNorm();
  const double t = length2 > 0.0 ? std::clamp((point - a).dot(ab) / length2, 0.0, 1.0) : 0.0;
  return (a + t * ab - point).norm();
}

void HeuristicPositioningConfig::validate() const {
  if (!(preferred_min_distance_m > 0.0 && preferred_max_distance_m > preferred_min_distance_m)) {
    throw std::invalid_argument(fieldError("preferred_min_distance_m", preferred_min_distance_m,
                                           "positive and below preferred_max_distance_m"));
  }
  if (!(distance_falloff_m > 0.0)) {
    throw std::invalid_argument(fieldError("distance_falloff_m", distance_falloff_m, "positive (m)"));
  }
  if (!(min_depth_m > 0.0 && max_depth_m > min_depth_m)) {
    throw std::invalid_argument(fieldError("min_depth_m", min_depth_m, "positive and below max_depth_m"));
  }
  if (!(image_margin_px >= 0.0)) {
    throw std::invalid_argument(fieldError("image_margin_px", image_margin_px, "at least 0 px"));
  }
  if (!(ray_clearance_m > 0.0 && ray_clearance_m <= 0.5)) {
    throw std::invalid_argument(fieldError("ray_clearance_m", ray_clearance_m, "in (0, 0.5] m"));
  }
  if (!(node_radius_m >= 0.0 && node_radius_m <= 0.5)) {
    throw std::invalid_argument(fieldError("node_radius_m", node_radius_m, "in [0, 0.5] m"));
  }
  if (standoffs_m.empty()) throw std::invalid_argument("HeuristicPositioningConfig.standoffs_m must not be empty");
  for (const double s : standoffs_m) {
    if (!(s > 0.0 && s <= 5.0)) throw std::invalid_argument(fieldError("standoffs_m[...]", s, "in (0, 5] m"));
  }
  if (roll_steps < 1 || roll_steps > 360) {
    throw std::invalid_argument(fieldError("roll_steps", roll_steps, "in [1, 360]"));
  }
  if (tilts_rad.empty()) throw std::invalid_argument("HeuristicPositioningConfig.tilts_rad must not be empty");
  for (const double t : tilts_rad) {
    if (!(std::abs(t) < 1.4)) throw std::invalid_argument(fieldError("tilts_rad[...]", t, "in (-1.4, 1.4) rad"));
  }
  for (const double w : {weight_centre, weight_distance, weight_perpendicular, weight_motion}) {
    if (!(w >= 0.0 && std::isfinite(w))) throw std::invalid_argument(fieldError("weight_*", w, "finite and >= 0"));
  }
  if (!(weight_centre + weight_distance + weight_perpendicular + weight_motion > 0.0)) {
    throw std::invalid_argument("HeuristicPositioningConfig: the weights sum to 0; at least one must be positive");
  }
  if (max_candidates == 0) throw std::invalid_argument(fieldError("max_candidates", 0, "at least 1"));
}

HeuristicPositioning::HeuristicPositioning(const core::RobotModel& search_arm, const Eigen::Isometry3d& world_T_root,
                                           const core::CameraIntrinsics& intrinsics, HeuristicPositioningConfig config)
    : model_(search_arm),
      world_T_ik_base_(world_T_root * search_arm.pose(Eigen::VectorXd::Zero(search_arm.dof()), "base")),
      intrinsics_(intrinsics),
      config_((config.validate(), std::move(config))),
      ik_(model_, "base", "camera_color_optical_frame") {
  intrinsics_.validate("HeuristicPositioning intrinsics");
}

PositioningResult HeuristicPositioning::rank(const Eigen::Vector3d& blue_world,
                                             const std::vector<Eigen::Vector3d>& green_world,
                                             const core::JointVector6& search_arm_current,
                                             const WorldObstacles& obstacles,
                                             const ArmCollisionChecker* checker) const {
  PositioningResult result;
  if (green_world.empty()) {
    result.reason = "no green node to connect the blue node to";
    return result;
  }
  const Eigen::Isometry3d ik_base_T_world = world_T_ik_base_.inverse();
  const double half_w = 0.5 * intrinsics_.width;
  const double half_h = 0.5 * intrinsics_.height;
  const double clearance = config_.ray_clearance_m;
  const double end_gap = config_.node_radius_m + clearance;

  // Projects a world point; nullopt when it is outside the image margin or the depth range.
  struct Seen {
    Eigen::Vector2d pixel;
    double depth;
  };
  const auto see = [&](const Eigen::Isometry3d& camera_T_world, const Eigen::Vector3d& p) -> std::optional<Seen> {
    const Eigen::Vector3d c = camera_T_world * p;
    if (!(c.z() >= config_.min_depth_m && c.z() <= config_.max_depth_m)) return std::nullopt;
    const Eigen::Vector2d px(intrinsics_.fx * c.x() / c.z() + intrinsics_.cx, intrinsics_.fy * c.y() / c.z() + intrinsics_.cy);
    const double m = config_.image_margin_px;
    if (px.x() < m || px.y() < m || px.x() > intrinsics_.width - 1 - m || px.y() > intrinsics_.height - 1 - m) {
      return std::nullopt;
    }
    return Seen{px, c.z()};
  };
  // The sight line camera -> node, stopped short of the node's own surface.
  const auto lineClear = [&](const Eigen::Vector3d& camera, const Eigen::Vector3d& node, const Eigen::Vector3d& other) {
    const double length = (node - camera).norm();
    if (length <= end_gap) return true;
    const Eigen::Vector3d end = camera + (node - camera) * ((length - end_gap) / length);
    if (distanceToSegment(other, camera, end) < config_.node_radius_m + clearance) return false;
    return sightLineClear(camera, end, obstacles, clearance);
  };

  for (std::size_t gi = 0; gi < green_world.size(); ++gi) {
    const Eigen::Vector3d& green = green_world[gi];
    const Eigen::Vector3d segment = green - blue_world;
    if (segment.norm() < 1e-6) continue;  // the same point: nothing to connect
    const Eigen::Vector3d along = segment.normalized();
    const Eigen::Vector3d middle = 0.5 * (blue_world + green);
    // Two unit vectors perpendicular to the segment span the viewing directions around it.
    const Eigen::Vector3d helper =
        std::abs(along.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
    const Eigen::Vector3d e1 = along.cross(helper).normalized();
    const Eigen::Vector3d e2 = along.cross(e1);
    for (int r = 0; r < config_.roll_steps; ++r) {
      const double roll = 2.0 * std::numbers::pi * r / config_.roll_steps;
      const Eigen::Vector3d around = std::cos(roll) * e1 + std::sin(roll) * e2;
      for (const double tilt : config_.tilts_rad) {
        const Eigen::Vector3d view = (std::cos(tilt) * around + std::sin(tilt) * along).normalized();
        for (const double standoff : config_.standoffs_m) {
          for (const double flip : {1.0, -1.0}) {  // image x along or against the segment
            ++result.considered;
            const Eigen::Vector3d camera = middle - standoff * view;
            Eigen::Matrix3d axes;
            const Eigen::Vector3d x = (flip * (along - along.dot(view) * view)).normalized();
            axes.col(2) = view;                 // optical z: forward
            axes.col(0) = x;                    // optical x: right
            axes.col(1) = view.cross(x);        // optical y: down
            Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
            world_T_camera.linear() = axes;
            world_T_camera.translation() = camera;
            const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
            const std::optional<Seen> blue_seen = see(camera_T_world, blue_world);
            const std::optional<Seen> green_seen = see(camera_T_world, green);
            if (!blue_seen || !green_seen) {
              ++result.not_visible;
              continue;
            }
            if (!lineClear(camera, blue_world, green) || !lineClear(camera, green, blue_world)) {
              ++result.occluded;
              continue;
            }
            std::optional<core::JointVector6> joints;
            for (const core::JointVector6& q : ik_.solveNear(ik_base_T_world * world_T_camera, search_arm_current)) {
              if (checker == nullptr || checker->check(q) == StateValidity::kValid) {
                joints = q;
                break;
              }
            }
            if (!joints) {
              ++result.unreachable;
              continue;
            }
            // Ranking terms, each in [0, 1].
            const auto offCentre = [&](const Eigen::Vector2d& px) {
              return std::max(std::abs(px.x() - intrinsics_.cx) / half_w, std::abs(px.y() - intrinsics_.cy) / half_h);
            };
            const double centre =
                std::clamp(1.0 - std::max(offCentre(blue_seen->pixel), offCentre(green_seen->pixel)), 0.0, 1.0);
            const auto inRange = [&](double d) {
              const double outside = std::max({0.0, config_.preferred_min_distance_m - d, d - config_.preferred_max_distance_m});
              return std::clamp(1.0 - outside / config_.distance_falloff_m, 0.0, 1.0);
            };
            const double blue_distance = (blue_world - camera).norm();
            const double green_distance = (green - camera).norm();
            const double distance = std::min(inRange(blue_distance), inRange(green_distance));
            const bool preferred = std::max(blue_distance, green_distance) <= config_.preferred_max_distance_m;
            const double perpendicular = 1.0 - std::abs(view.dot(along));
            const double motion = std::exp(-(*joints - search_arm_current).norm() / std::numbers::pi);
            const double weights = config_.weight_centre + config_.weight_distance + config_.weight_perpendicular +
                                   config_.weight_motion;
            PositioningCandidate candidate;
            candidate.world_T_camera = world_T_camera;
            candidate.search_arm_joints = *joints;
            candidate.green_index = gi;
            candidate.preferred_distance = preferred;
            candidate.score = (config_.weight_centre * centre + config_.weight_distance * distance +
                               config_.weight_perpendicular * perpendicular + config_.weight_motion * motion) /
                              weights;
            candidate.blue_pixel = blue_seen->pixel;
            candidate.green_pixel = green_seen->pixel;
            candidate.blue_depth_m = blue_seen->depth;
            candidate.green_depth_m = green_seen->depth;
            result.candidates.push_back(candidate);
          }
        }
      }
    }
  }
  // Views from within the preferred distances first: from further back the nodes sit nearer
  // the image centre and would outscore them, but they are smaller and their depth coarser.
  // Stable, so equal keys keep the generation order and the answer is reproducible.
  std::stable_sort(result.candidates.begin(), result.candidates.end(),
                   [](const PositioningCandidate& a, const PositioningCandidate& b) {
                     if (a.preferred_distance != b.preferred_distance) return a.preferred_distance;
                     return a.score > b.score;
                   });
  if (result.candidates.size() > config_.max_candidates) result.candidates.resize(config_.max_candidates);
  if (result.candidates.empty()) {
    std::ostringstream out;
    out << "no camera pose sees both nodes and is reachable: of " << result.considered << " candidates, "
        << result.not_visible << " do not see both nodes in the image and depth range, " << result.occluded
        << " have a blocked sight line, " << result.unreachable << " are out of the Search arm's reach";
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& green : green_world) nearest = std::min(nearest, (green - blue_world).norm());
    out.precision(2);
    out << std::fixed << " (the nearest of the " << green_world.size() << " green nodes is " << nearest
        << " m from the blue one)";
    result.reason = out.str();
  }
  return result;
}

}  // namespace coharvest::planning
