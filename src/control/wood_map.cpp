#include "coharvest/control/wood_map.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

namespace coharvest::control {
namespace {

/// Voxel indices are packed 21 bits per axis: +-2^20 voxels of 2 cm is +-20 km.
constexpr double kIndexLimit = 1048576.0;

std::string fieldError(std::string_view field, double value, std::string_view range) {
  std::ostringstream out;
  out << field << " = " << value << " is invalid: it must be " << range;
  return out.str();
}

void requireIn(std::string_view field, double value, double low, double high) {
  if (!(value >= low && value <= high)) {
    std::ostringstream range;
    range << "in [" << low << ", " << high << "]";
    throw std::invalid_argument(fieldError(field, value, range.str()));
  }
}

planning::OccupancyMapConfig occupancyConfig(const WoodMapConfig& config) {
  config.validate();
  planning::OccupancyMapConfig c;
  c.voxel_size_m = config.voxel_size_m;
  c.max_voxels = config.max_voxels;
  c.min_depth_m = config.min_depth_m;
  c.max_depth_m = config.max_depth_m;
  c.pixel_stride = config.pixel_stride;
  return c;
}

/// `p` (world) lies inside `shape` placed at `world_T_link`, the shape grown by `margin`.
bool insideShape(const core::CollisionShape& shape, const Eigen::Isometry3d& world_T_shape, const Eigen::Vector3d& p,
                 double margin) {
  const Eigen::Vector3d local = world_T_shape.inverse(Eigen::Isometry) * p;
  switch (shape.type) {
    case core::CollisionShape::Type::kBox:
      return (local.cwiseAbs() - (0.5 * shape.size + Eigen::Vector3d::Constant(margin))).maxCoeff() <= 0.0;
    case core::CollisionShape::Type::kCylinder:
      return std::hypot(local.x(), local.y()) <= shape.size.x() + margin &&
             std::abs(local.z()) <= 0.5 * shape.size.y() + margin;
    case core::CollisionShape::Type::kSphere:
      return local.norm() <= shape.size.x() + margin;
  }
  return false;
}

/// The key of the voxel with integer `index` (each axis within +-kIndexLimit).
std::uint64_t voxelKey(const Eigen::Vector3d& index) {
  return (static_cast<std::uint64_t>(index.x() + kIndexLimit) << 42U) |
         (static_cast<std::uint64_t>(index.y() + kIndexLimit) << 21U) | static_cast<std::uint64_t>(index.z() + kIndexLimit);
}

/// Radius about the shape's origin that holds all of it.
double shapeReach(const core::CollisionShape& shape) {
  switch (shape.type) {
    case core::CollisionShape::Type::kBox: return 0.5 * shape.size.norm();
    case core::CollisionShape::Type::kCylinder: return std::hypot(shape.size.x(), 0.5 * shape.size.y());
    case core::CollisionShape::Type::kSphere: return shape.size.x();
  }
  return 0.0;
}

/// The shape's centre and the ends of its three half-axes, in its own frame: how far it moves
/// between two postures is near enough the farthest of these.
std::vector<Eigen::Vector3d> shapeProbes(const core::CollisionShape& shape) {
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
  switch (shape.type) {
    case core::CollisionShape::Type::kBox: half = 0.5 * shape.size; break;
    case core::CollisionShape::Type::kCylinder: half = Eigen::Vector3d(shape.size.x(), shape.size.x(), 0.5 * shape.size.y()); break;
    case core::CollisionShape::Type::kSphere: half = Eigen::Vector3d::Constant(shape.size.x()); break;
  }
  std::vector<Eigen::Vector3d> probes{Eigen::Vector3d::Zero()};
  for (int axis = 0; axis < 3; ++axis) {
    for (const double sign : {-1.0, 1.0}) {
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      p[axis] = sign * half[axis];
      probes.push_back(p);
    }
  }
  return probes;
}

}  // namespace

void WoodColourRule::validate() const {
  requireIn("WoodColourRule.min_hue_deg", min_hue_deg, 0.0, 60.0);
  requireIn("WoodColourRule.max_hue_deg", max_hue_deg, min_hue_deg, 60.0);
  requireIn("WoodColourRule.min_saturation", min_saturation, 0.0, 1.0);
  requireIn("WoodColourRule.max_saturation", max_saturation, min_saturation, 1.0);
  requireIn("WoodColourRule.min_value", min_value, 0.0, 1.0);
  requireIn("WoodColourRule.max_value", max_value, min_value, 1.0);
  requireIn("WoodColourRule.dark_value", dark_value, 0.0, max_value);
}

bool WoodColourRule::isWood(std::uint8_t b, std::uint8_t g, std::uint8_t r) const {
  // Hue in [0, 60] degrees is exactly "red largest, then green, then blue": leaves (green
  // largest) and anything bluish fall out before any division.
  const int top = std::max({r, g, b});
  if (top / 255.0 <= dark_value && r == top && top > 0 && top / 255.0 >= min_value) {
    return static_cast<double>(r - std::min(g, b)) / r <= max_saturation;
  }
  if (!(r >= g && g >= b)) return false;
  const double value = r / 255.0;
  if (value < min_value || value > max_value || r == 0) return false;
  const double chroma = static_cast<double>(r - b);
  const double saturation = chroma / r;
  if (saturation < min_saturation || saturation > max_saturation) return false;
  const double hue = chroma > 0.0 ? 60.0 * (g - b) / chroma : 0.0;
  return hue >= min_hue_deg && hue <= max_hue_deg;
}

void WoodMapConfig::validate() const {
  requireIn("WoodMapConfig.voxel_size_m", voxel_size_m, 0.005, 0.2);
  requireIn("WoodMapConfig.min_depth_m", min_depth_m, 0.0, 10.0);
  requireIn("WoodMapConfig.max_depth_m", max_depth_m, min_depth_m, 10.0);
  requireIn("WoodMapConfig.apple_box_growth", apple_box_growth, 0.0, 2.0);
  requireIn("WoodMapConfig.target_clearance_m", target_clearance_m, 0.0, 0.5);
  requireIn("WoodMapConfig.twig_max_width_m", twig_max_width_m, 0.0, 0.1);
  requireIn("WoodMapConfig.twig_clearance_m", twig_clearance_m, 0.0, 1.0);
  if (pixel_stride < 1 || pixel_stride > 64) {
    throw std::invalid_argument(fieldError("WoodMapConfig.pixel_stride", pixel_stride, "in [1, 64]"));
  }
  if (min_frame_hits < 1 || min_frame_hits > 1000) {
    throw std::invalid_argument(fieldError("WoodMapConfig.min_frame_hits", min_frame_hits, "in [1, 1000]"));
  }
  if (max_voxels < 1) throw std::invalid_argument(fieldError("WoodMapConfig.max_voxels", 0, "at least 1"));
  colour.validate();
}

WoodMap::WoodMap(WoodMapConfig config) : config_(config), map_(occupancyConfig(config)) {}

WoodInsertion WoodMap::insertFrame(const cv::Mat& bgr, const cv::Mat& depth_mm, const core::CameraIntrinsics& k,
                                   const Eigen::Isometry3d& world_T_camera,
                                   const std::vector<perception::PixelBox>& apples) {
  if (bgr.type() != CV_8UC3 || depth_mm.type() != CV_16UC1 || bgr.cols != k.width || bgr.rows != k.height ||
      depth_mm.cols != k.width || depth_mm.rows != k.height || !(k.fx > 0.0 && k.fy > 0.0)) {
    throw std::invalid_argument("WoodMap::insertFrame: the colour image (" + std::to_string(bgr.cols) + "x" +
                                std::to_string(bgr.rows) + ", type " + std::to_string(bgr.type()) +
                                ") and the depth image (" + std::to_string(depth_mm.cols) + "x" +
                                std::to_string(depth_mm.rows) + ", type " + std::to_string(depth_mm.type()) +
                                ") must be CV_8UC3 and CV_16UC1 of the intrinsics' " + std::to_string(k.width) + "x" +
                                std::to_string(k.height));
  }
  std::vector<perception::PixelBox> grown;
  grown.reserve(apples.size());
  for (const perception::PixelBox& box : apples) {
    const double gx = config_.apple_box_growth * box.width();
    const double gy = config_.apple_box_growth * box.height();
    grown.push_back({box.x1 - gx, box.y1 - gy, box.x2 + gx, box.y2 + gy});
  }
  WoodInsertion out;
  const std::size_t before = map_.size();
  // Readings per voxel in this frame: a wood surface gives a voxel tens of them, a stray pixel
  // of the right colour (a leaf's sunlit edge, a shadowed midrib) one or two.
  std::unordered_map<std::uint64_t, int> hits;
  // How wide the wood is round each pixel, in pixels: twice its distance to the nearest pixel
  // that is not wood, or is wood at another depth (a twig in front of the trunk is cut off the
  // trunk's face by its depth, not its colour).
  const bool widths = config_.twig_max_width_m > 0.0;
  // A sampled reading the map takes: a depth within range, a wood colour.
  const auto wood_reading = [&](std::uint16_t depth, const std::uint8_t* px) {
    const double z = 0.001 * depth;
    return depth != 0 && z >= config_.min_depth_m && z <= config_.max_depth_m && config_.colour.isWood(px[0], px[1], px[2]);
  };
  std::unordered_map<std::uint64_t, float> widest;  // this frame's, m
  cv::Mat distance;
  cv::Mat wood;  // 255: wood colour with a depth in range (only when widths are told)
  if (widths) {
    wood = cv::Mat(k.height, k.width, CV_8UC1, cv::Scalar(0));
    for (int v = 0; v < k.height; ++v) {
      const auto* colour = bgr.ptr<std::uint8_t>(v);
      const auto* depth = depth_mm.ptr<std::uint16_t>(v);
      auto* out_row = wood.ptr<std::uint8_t>(v);
      for (int u = 0; u < k.width; ++u) {
        if (wood_reading(depth[u], colour + 3 * u)) out_row[u] = 255;
      }
    }
    // A seam where the depth jumps more than a thick branch is deep: the nearer side keeps its
    // own width, the farther one loses a pixel's.
    constexpr int kSeamMm = 30;
    cv::Mat cut = wood.clone();
    for (int v = 0; v < k.height; ++v) {
      const auto* depth = depth_mm.ptr<std::uint16_t>(v);
      const auto* w = wood.ptr<std::uint8_t>(v);
      auto* c = cut.ptr<std::uint8_t>(v);
      for (int u = 0; u < k.width; ++u) {
        if (w[u] == 0) continue;
        const int d = depth[u];
        const auto nearer_wood = [&](int vv, int uu) {
          return vv >= 0 && vv < k.height && uu >= 0 && uu < k.width && wood.ptr<std::uint8_t>(vv)[uu] != 0 &&
                 d - depth_mm.ptr<std::uint16_t>(vv)[uu] > kSeamMm;
        };
        if (nearer_wood(v, u + 1) || nearer_wood(v + 1, u) || nearer_wood(v, u - 1) || nearer_wood(v - 1, u)) c[u] = 0;
      }
    }
    cv::distanceTransform(cut, distance, cv::DIST_L2, cv::DIST_MASK_5);
  }
  const int stride = config_.pixel_stride;
  for (int v = 0; v < k.height; v += stride) {
    const auto* colour = bgr.ptr<std::uint8_t>(v);
    const auto* depth = depth_mm.ptr<std::uint16_t>(v);
    for (int u = 0; u < k.width; u += stride) {
      const double z = 0.001 * depth[u];
      // Told already for every pixel where widths are.
      if (widths ? wood.ptr<std::uint8_t>(v)[u] == 0 : !wood_reading(depth[u], colour + 3 * u)) continue;
      ++out.wood_pixels;
      // Box coordinates put pixel u's centre at u + 0.5 (perception::PixelBox).
      const double x = u + 0.5;
      const double y = v + 0.5;
      const bool in_apple = std::any_of(grown.begin(), grown.end(), [&](const perception::PixelBox& b) {
        return x >= b.x1 && x < b.x2 && y >= b.y1 && y < b.y2;
      });
      if (in_apple) {
        ++out.apple_pixels;
        continue;
      }
      const Eigen::Vector3d world =
          world_T_camera * Eigen::Vector3d((u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z);
      const Eigen::Vector3d index = (world / config_.voxel_size_m).array().floor();
      if (!index.allFinite() || index.cwiseAbs().maxCoeff() >= kIndexLimit) continue;
      const std::uint64_t key = voxelKey(index);
      ++hits[key];
      if (widths) {
        // A pixel at depth z spans z / fx metres.
        const auto width = static_cast<float>(2.0 * distance.at<float>(v, u) * z / k.fx);
        float& w = widest[key];
        w = std::max(w, width);
      }
    }
  }
  for (const auto& [key, count] : hits) {
    if (count < config_.min_frame_hits) continue;
    const auto axis = [&](unsigned shift) {
      return (static_cast<double>((key >> shift) & 0x1FFFFFU) - kIndexLimit + 0.5) * config_.voxel_size_m;
    };
    const Eigen::Vector3d centre(axis(42U), axis(21U), axis(0U));
    map_.insertPoint(centre);
    if (widths && map_.occupied(centre)) {
      float& w = widths_[key];
      w = std::max(w, widest[key]);
    }
  }
  out.new_voxels = map_.size() - before;
  if (out.new_voxels > 0) ++revision_;
  return out;
}

std::size_t WoodMap::carveArm(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                              const Eigen::VectorXd& q, double margin_m) {
  return carvePostures(model, world_T_root, {q}, margin_m);
}

std::size_t WoodMap::carveSweep(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                                const std::vector<Eigen::VectorXd>& path, double margin_m, double max_step_rad) {
  if (!(max_step_rad > 0.0)) {
    throw std::invalid_argument("WoodMap::carveSweep: max_step_rad = " + std::to_string(max_step_rad) + " must be > 0");
  }
  if (path.empty()) return 0;
  std::vector<Eigen::VectorXd> postures{path.front()};
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Eigen::VectorXd step = path[i] - path[i - 1];
    const int samples = std::max(1, static_cast<int>(std::ceil(step.cwiseAbs().maxCoeff() / max_step_rad)));
    for (int k = 1; k <= samples; ++k) postures.push_back(path[i - 1] + step * (static_cast<double>(k) / samples));
  }
  return carvePostures(model, world_T_root, postures, margin_m);
}

std::size_t WoodMap::carvePostures(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                                   const std::vector<Eigen::VectorXd>& postures, double margin_m) {
  if (map_.empty() || postures.empty()) return 0;
  std::vector<ArmVolume> volumes;
  volumes.reserve(postures.size());
  for (const Eigen::VectorXd& q : postures) volumes.emplace_back(model, world_T_root, q);
  return keepOnly([&](const Eigen::Vector3d& c) {
    return std::none_of(volumes.begin(), volumes.end(), [&](const ArmVolume& v) { return v.contains(c, margin_m); });
  });
}

std::size_t WoodMap::carveBall(const Eigen::Vector3d& centre, double radius_m) {
  if (map_.empty()) return 0;
  return keepOnly([&](const Eigen::Vector3d& c) { return (c - centre).norm() > radius_m; });
}

std::size_t WoodMap::keepOnly(const std::function<bool(const Eigen::Vector3d&)>& keep) {
  const std::vector<Eigen::Vector3d> centres = map_.voxelCentres();
  std::vector<Eigen::Vector3d> kept;
  kept.reserve(centres.size());
  for (const Eigen::Vector3d& c : centres) {
    if (keep(c)) kept.push_back(c);
  }
  const std::size_t removed = centres.size() - kept.size();
  if (removed == 0) return 0;
  // OccupancyMap has no erase: rebuild it from the voxels kept (rare: only when the arm stands
  // where a reading was).
  map_.clear();
  for (const Eigen::Vector3d& c : kept) map_.insertPoint(c);
  if (!widths_.empty()) {
    std::unordered_map<std::uint64_t, float> kept_widths;
    for (const Eigen::Vector3d& c : kept) {
      const std::uint64_t key = voxelKey((c / config_.voxel_size_m).array().floor());
      if (const auto w = widths_.find(key); w != widths_.end()) kept_widths.emplace(key, w->second);
    }
    widths_ = std::move(kept_widths);
  }
  ++revision_;
  return removed;
}

std::optional<double> WoodMap::visibleWidth(const Eigen::Vector3d& world) const {
  if (!map_.occupied(world)) return std::nullopt;
  const Eigen::Vector3d index = (world / config_.voxel_size_m).array().floor();
  if (!index.allFinite() || index.cwiseAbs().maxCoeff() >= kIndexLimit) return std::nullopt;
  const auto w = widths_.find(voxelKey(index));
  if (w == widths_.end()) return std::nullopt;
  return w->second;
}

bool WoodMap::twig(const Eigen::Vector3d& world) const {
  if (!(config_.twig_max_width_m > 0.0) || !map_.occupied(world)) return false;
  const double s = config_.voxel_size_m;
  // The neighbourhood is 6 cm round, at least two voxels: a surface's centres spread 1.5 cm or
  // more across even at its edge or corner (a half or quarter disc of it), a twig's (within a
  // voxel of its line) a few millimetres. At 1.2 cm the strips of 2-4 cm branches that leaves
  // leave in view passed as lines: on rendered orchard frames (seeds 11, 13, 14) half their
  // voxels were called twigs at a 16 mm width, 5-13 % at 0.6 cm and 12 mm.
  constexpr double kNeighbourhoodM = 0.06;
  constexpr double kLineSpreadM = 0.006;
  const int reach = std::max(2, static_cast<int>(std::ceil(kNeighbourhoodM / s - 1e-9)));
  const Eigen::Vector3d index = (world / s).array().floor();
  if (!index.allFinite() || index.cwiseAbs().maxCoeff() >= kIndexLimit - reach - 1) return false;
  std::vector<Eigen::Vector3d> near;
  for (int dx = -reach; dx <= reach; ++dx) {
    for (int dy = -reach; dy <= reach; ++dy) {
      for (int dz = -reach; dz <= reach; ++dz) {
        const Eigen::Vector3d step(dx, dy, dz);
        if (step.squaredNorm() > static_cast<double>(reach * reach)) continue;
        const Eigen::Vector3d other = index + step;
        const Eigen::Vector3d centre = (other.array() + 0.5) * s;
        if (!map_.occupied(centre)) continue;
        if (step.cwiseAbs().maxCoeff() <= 1.0) {
          const auto w = widths_.find(voxelKey(other));
          if (w == widths_.end() || w->second > config_.twig_max_width_m) return false;
        }
        near.push_back(centre);
      }
    }
  }
  if (near.size() < 3) return true;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& c : near) mean += c;
  mean /= static_cast<double>(near.size());
  Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& c : near) spread += (c - mean) * (c - mean).transpose();
  spread /= static_cast<double>(near.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pca(spread, Eigen::EigenvaluesOnly);
  return std::sqrt(std::max(0.0, pca.eigenvalues()[1])) <= kLineSpreadM;
}

std::size_t WoodMap::addTo(planning::WorldObstacles& obstacles, const std::optional<Eigen::Vector3d>& clear_around,
                           const std::optional<Eigen::Vector3d>& twigs_around, std::size_t* twigs_left_out) const {
  if (!obstacles.occupied_points.empty() && obstacles.octree_resolution_m != config_.voxel_size_m) {
    throw std::invalid_argument("WoodMap::addTo: the obstacles already hold points at octree resolution " +
                                std::to_string(obstacles.octree_resolution_m) + " m, not the map's " +
                                std::to_string(config_.voxel_size_m) + " m");
  }
  obstacles.octree_resolution_m = config_.voxel_size_m;
  std::size_t added = 0;
  std::size_t twigs = 0;
  for (const Eigen::Vector3d& c : map_.voxelCentres()) {
    if (clear_around && (c - *clear_around).norm() <= config_.target_clearance_m) continue;
    if (twigs_around && (c - *twigs_around).norm() <= config_.twig_clearance_m && twig(c)) {
      ++twigs;
      continue;
    }
    obstacles.occupied_points.push_back(c);
    ++added;
  }
  if (twigs_left_out != nullptr) *twigs_left_out = twigs;
  return added;
}

StallContact stallContact(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                          const Eigen::VectorXd& stalled, const Eigen::VectorXd& commanded, double short_rad,
                          double voxel_m, double beyond_m) {
  if (!(short_rad > 0.0) || !(voxel_m > 0.0) || !(beyond_m > 0.0)) {
    std::ostringstream m;
    m << "stallContact: short_rad = " << short_rad << ", voxel_m = " << voxel_m << ", beyond_m = " << beyond_m
      << ": each must be > 0";
    throw std::invalid_argument(m.str());
  }
  if (stalled.size() != model.dof() || commanded.size() != model.dof()) {
    throw std::invalid_argument("stallContact: the joint vectors have " + std::to_string(stalled.size()) + " and " +
                                std::to_string(commanded.size()) + " entries, the model " + model.name() + " has " +
                                std::to_string(model.dof()) + " joints");
  }
  StallContact out;
  const Eigen::VectorXd error = commanded - stalled;
  if (!error.allFinite()) return out;
  const double largest = error.cwiseAbs().maxCoeff();
  const double threshold = std::max(short_rad, 0.25 * largest);
  for (int j = model.dof() - 1; j >= 0; --j) {
    if (std::abs(error[j]) > threshold) {
      out.joint = j;
      break;
    }
  }
  if (out.joint < 0) return out;
  // The links out.joint moves itself, not through a joint beyond it: the contact is on one of
  // them (on a link beyond the next joint, that joint would be short of its goal too).
  const std::vector<core::Link>& links = model.links();
  std::vector<int> driven_by(links.size(), -1);
  struct Selected {
    std::size_t link;
    const core::CollisionShape* shape;
  };
  std::vector<Selected> selected;
  for (std::size_t i = 0; i < links.size(); ++i) {
    driven_by[i] = links[i].joint >= 0 ? links[i].joint : (links[i].parent >= 0 ? driven_by[links[i].parent] : -1);
    if (driven_by[i] != out.joint || links[i].collisions.empty()) continue;
    out.links.push_back(links[i].name);
    for (const core::CollisionShape& shape : links[i].collisions) selected.push_back({i, &shape});
  }
  if (selected.empty()) return out;
  const auto placedAt = [&](const Eigen::VectorXd& q) {
    const std::vector<Eigen::Isometry3d> poses = model.linkPoses(q);
    std::vector<Eigen::Isometry3d> placed;
    placed.reserve(selected.size());
    for (const Selected& s : selected) placed.push_back(world_T_root * poses[s.link] * s.shape->origin);
    return placed;
  };
  const std::vector<Eigen::Isometry3d> at_stall = placedAt(stalled);
  const std::vector<Eigen::Isometry3d> at_goal = placedAt(commanded);
  double moved = 0.0;  // of the farthest-moving point of those links, stall to goal
  for (std::size_t k = 0; k < selected.size(); ++k) {
    for (const Eigen::Vector3d& probe : shapeProbes(*selected[k].shape)) {
      moved = std::max(moved, (at_goal[k] * probe - at_stall[k] * probe).norm());
    }
  }
  if (moved < 1e-6) return out;
  // On to beyond_m past the goal, but no farther than 2 beyond_m from where they stand (a move
  // stopped early has most of its way still ahead, and what stopped it is at its start), and
  // beyond_m back for where they stand; in the joints no more than 0.15 rad past the goal:
  // extrapolating a joint move much farther says nothing.
  const double extra = std::min(beyond_m / moved, 0.15 / largest);
  const double last = std::min(1.0 + extra, 2.0 * beyond_m / moved);
  const int samples = std::max(1, static_cast<int>(std::ceil(last * moved / (0.5 * voxel_m))));
  std::unordered_map<std::uint64_t, Eigen::Vector3d> swept;
  for (int n = 0; n <= samples; ++n) {
    const std::vector<Eigen::Isometry3d> placed = placedAt(stalled + error * (last * n / samples));
    for (std::size_t k = 0; k < selected.size(); ++k) {
      const double reach = shapeReach(*selected[k].shape);
      const Eigen::Vector3d low = ((placed[k].translation().array() - reach) / voxel_m).floor();
      const Eigen::Vector3d high = ((placed[k].translation().array() + reach) / voxel_m).floor();
      if (!low.allFinite() || !high.allFinite() || low.cwiseAbs().maxCoeff() >= kIndexLimit ||
          high.cwiseAbs().maxCoeff() >= kIndexLimit) {
        continue;
      }
      for (double x = low.x(); x <= high.x(); ++x) {
        for (double y = low.y(); y <= high.y(); ++y) {
          for (double z = low.z(); z <= high.z(); ++z) {
            const Eigen::Vector3d index(x, y, z);
            const Eigen::Vector3d centre = (index.array() + 0.5) * voxel_m;
            if (insideShape(*selected[k].shape, placed[k], centre, 0.0)) swept.emplace(voxelKey(index), centre);
          }
        }
      }
    }
  }
  const std::vector<Eigen::Isometry3d> behind = placedAt(stalled - error * extra);
  for (const auto& [key, centre] : swept) {
    bool trailing = false;
    for (std::size_t k = 0; k < selected.size() && !trailing; ++k) trailing = insideShape(*selected[k].shape, behind[k], centre, 0.0);
    if (!trailing) out.voxels.push_back(centre);
  }
  return out;
}

ArmVolume::ArmVolume(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root, const Eigen::VectorXd& q) {
  const std::vector<Eigen::Isometry3d> poses = model.linkPoses(q);
  for (std::size_t i = 0; i < model.links().size(); ++i) {
    for (const core::CollisionShape& shape : model.links()[i].collisions) {
      placed_.push_back({&shape, world_T_root * poses[i] * shape.origin, shapeReach(shape)});
    }
  }
}

bool ArmVolume::contains(const Eigen::Vector3d& p, double margin_m) const {
  return std::any_of(placed_.begin(), placed_.end(), [&](const Placed& s) {
    return (p - s.world_T_shape.translation()).norm() <= s.reach + margin_m && insideShape(*s.shape, s.world_T_shape, p, margin_m);
  });
}

bool nearArm(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root, const Eigen::VectorXd& q,
             const Eigen::Vector3d& p, double margin_m) {
  return ArmVolume(model, world_T_root, q).contains(p, margin_m);
}

cv::Mat woodColourMask(const cv::Mat& bgr, const WoodColourRule& rule) {
  if (bgr.type() != CV_8UC3) throw std::invalid_argument("woodColourMask: the image must be CV_8UC3 (bgr8)");
  cv::Mat mask(bgr.rows, bgr.cols, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < bgr.rows; ++v) {
    const auto* px = bgr.ptr<std::uint8_t>(v);
    auto* out = mask.ptr<std::uint8_t>(v);
    for (int u = 0; u < bgr.cols; ++u) {
      if (rule.isWood(px[3 * u], px[3 * u + 1], px[3 * u + 2])) out[u] = 255;
    }
  }
  return mask;
}

bool FoliageColourRule::isFoliage(std::uint8_t b, std::uint8_t g, std::uint8_t r) const {
  if (g > 0 && g >= min_green_ratio * r && g >= min_green_ratio * b) return true;
  const bool shaded = std::max({b, g, r}) <= max_shade_level;
  return shaded && g > 0 && g >= r && g >= min_shade_green_over_blue * b;
}

namespace {

void requireAlignedColourAndDepth(const cv::Mat& bgr, const cv::Mat& depth_mm, const char* what) {
  if (bgr.type() != CV_8UC3 || depth_mm.type() != CV_16UC1 || bgr.size() != depth_mm.size()) {
    throw std::invalid_argument(std::string(what) + ": needs a CV_8UC3 colour image and a CV_16UC1 depth image of one size (" +
                                std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) + " colour, " +
                                std::to_string(depth_mm.cols) + "x" + std::to_string(depth_mm.rows) + " depth)");
  }
}

/// Calls `visit(depth)` for every pixel of `depth_mm` on the apple's projected disc.
template <class Visit>
void forEachPixelOnDisc(cv::Mat& depth_mm, const core::CameraIntrinsics& intrinsics, const Eigen::Vector3d& apple_camera,
                        double radius_m, Visit&& visit) {
  if (!(apple_camera.z() > radius_m) || !(radius_m > 0.0)) return;
  const double u0 = intrinsics.cx + intrinsics.fx * apple_camera.x() / apple_camera.z();
  const double v0 = intrinsics.cy + intrinsics.fy * apple_camera.y() / apple_camera.z();
  const double r_px = intrinsics.fx * radius_m / apple_camera.z();
  const int v_lo = std::max(0, static_cast<int>(std::floor(v0 - r_px)));
  const int v_hi = std::min(depth_mm.rows - 1, static_cast<int>(std::ceil(v0 + r_px)));
  const int u_lo = std::max(0, static_cast<int>(std::floor(u0 - r_px)));
  const int u_hi = std::min(depth_mm.cols - 1, static_cast<int>(std::ceil(u0 + r_px)));
  for (int v = v_lo; v <= v_hi; ++v) {
    auto* row = depth_mm.ptr<std::uint16_t>(v);
    for (int u = u_lo; u <= u_hi; ++u) {
      if (std::hypot(u - u0, v - v0) <= r_px) visit(row[u]);
    }
  }
}

}  // namespace

int fillTargetAppleHoles(cv::Mat& depth_mm, const core::CameraIntrinsics& intrinsics, const Eigen::Vector3d& apple_camera,
                         double radius_m) {
  const auto surface_mm = static_cast<std::uint16_t>(std::lround(1000.0 * (apple_camera.norm() - radius_m)));
  int filled = 0;
  forEachPixelOnDisc(depth_mm, intrinsics, apple_camera, radius_m, [&](std::uint16_t& depth) {
    if (depth != 0) return;
    depth = surface_mm;
    ++filled;
  });
  return filled;
}

int pushBackTargetApple(cv::Mat& depth_mm, const core::CameraIntrinsics& intrinsics, const Eigen::Vector3d& apple_camera,
                        double radius_m, double band_m, double give_m) {
  if (depth_mm.type() != CV_16UC1) throw std::invalid_argument("pushBackTargetApple: needs a CV_16UC1 depth image");
  if (!(band_m >= 0.0) || !(give_m >= 0.0)) {
    throw std::invalid_argument("pushBackTargetApple: band_m (" + std::to_string(band_m) + ") and give_m (" +
                                std::to_string(give_m) + ") must be >= 0 m");
  }
  const double front_m = apple_camera.z() - radius_m;
  const double nearest_mm = 1000.0 * (front_m - band_m);
  const double moved_mm = 1000.0 * (front_m + give_m);
  if (!(moved_mm > 0.0) || moved_mm > 65535.0) return 0;
  const auto moved = static_cast<std::uint16_t>(std::lround(moved_mm));
  int count = 0;
  forEachPixelOnDisc(depth_mm, intrinsics, apple_camera, radius_m, [&](std::uint16_t& depth) {
    if (depth == 0 || depth < nearest_mm || depth >= moved) return;
    depth = moved;
    ++count;
  });
  return count;
}

int pushBackFoliage(cv::Mat& depth_mm, const cv::Mat& bgr, double give_m, const FoliageColourRule& rule) {
  requireAlignedColourAndDepth(bgr, depth_mm, "pushBackFoliage");
  if (!(give_m >= 0.0) || !std::isfinite(give_m)) {
    throw std::invalid_argument("pushBackFoliage: give_m is " + std::to_string(give_m) + "; it must be >= 0 m");
  }
  const int give_mm = static_cast<int>(std::lround(1000.0 * give_m));
  if (give_mm == 0) return 0;
  int moved = 0;
  for (int v = 0; v < bgr.rows; ++v) {
    const auto* px = bgr.ptr<std::uint8_t>(v);
    auto* depth = depth_mm.ptr<std::uint16_t>(v);
    for (int u = 0; u < bgr.cols; ++u) {
      if (depth[u] == 0 || !rule.isFoliage(px[3 * u], px[3 * u + 1], px[3 * u + 2])) continue;
      depth[u] = static_cast<std::uint16_t>(std::min(65535, depth[u] + give_mm));
      ++moved;
    }
  }
  return moved;
}

bool SkyColourRule::isSky(std::uint8_t b, std::uint8_t g, std::uint8_t r) const {
  const bool grey_white = b >= min_grey_level && g >= min_grey_level && r >= min_grey_level;
  const bool blue = b >= min_blue_level && b >= g && static_cast<int>(b) - static_cast<int>(r) > min_blue_over_red;
  return grey_white || blue;
}

int markSkyFar(cv::Mat& depth_mm, const cv::Mat& bgr, double far_m, const SkyColourRule& rule) {
  requireAlignedColourAndDepth(bgr, depth_mm, "markSkyFar");
  if (!(far_m > 0.0) || !std::isfinite(far_m) || far_m > 65.0) {
    throw std::invalid_argument("markSkyFar: far_m is " + std::to_string(far_m) +
                                "; it must lie in (0, 65] m (16-bit millimetres)");
  }
  const auto far_mm = static_cast<std::uint16_t>(std::lround(1000.0 * far_m));
  int set = 0;
  for (int v = 0; v < bgr.rows; ++v) {
    const auto* px = bgr.ptr<std::uint8_t>(v);
    auto* depth = depth_mm.ptr<std::uint16_t>(v);
    for (int u = 0; u < bgr.cols; ++u) {
      if (depth[u] != 0 || !rule.isSky(px[3 * u], px[3 * u + 1], px[3 * u + 2])) continue;
      depth[u] = far_mm;
      ++set;
    }
  }
  return set;
}

}  // namespace coharvest::control
