#include "coharvest/planning/occupancy_map.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace coharvest::planning {

namespace {

// 21 bits per axis, offset to unsigned: +-2^20 voxels, +-21 km at 2 cm.
constexpr std::int64_t kAxisBits = 21;
constexpr std::int64_t kAxisOffset = std::int64_t{1} << (kAxisBits - 1);
constexpr std::uint64_t kAxisMask = (std::uint64_t{1} << kAxisBits) - 1;

std::string fieldError(const char* field, double value, const char* range) {
  std::ostringstream out;
  out << "OccupancyMapConfig." << field << " = " << value << " is invalid: it must be " << range;
  return out.str();
}

}  // namespace

void OccupancyMapConfig::validate() const {
  if (!(voxel_size_m >= 0.001 && voxel_size_m <= 1.0)) {
    throw std::invalid_argument(fieldError("voxel_size_m", voxel_size_m, "in [0.001, 1] m"));
  }
  if (max_voxels == 0) throw std::invalid_argument(fieldError("max_voxels", 0, "at least 1"));
  if (!(min_depth_m >= 0.0 && max_depth_m > min_depth_m && std::isfinite(max_depth_m))) {
    std::ostringstream out;
    out << "OccupancyMapConfig.min_depth_m = " << min_depth_m << ", max_depth_m = " << max_depth_m
        << " are invalid: they must satisfy 0 <= min_depth_m < max_depth_m (finite, m)";
    throw std::invalid_argument(out.str());
  }
  if (pixel_stride < 1 || pixel_stride > 64) {
    throw std::invalid_argument(fieldError("pixel_stride", pixel_stride, "in [1, 64]"));
  }
}

OccupancyMap::OccupancyMap(OccupancyMapConfig config) : config_((config.validate(), config)) {}

bool OccupancyMap::key(const Eigen::Vector3d& world, std::uint64_t& out) const {
  if (!world.allFinite()) return false;
  out = 0;
  for (int axis = 0; axis < 3; ++axis) {
    // floor, as octomap's keys: voxel k spans [k s, (k + 1) s).
    const double index = std::floor(world[axis] / config_.voxel_size_m);
    if (!(index >= -static_cast<double>(kAxisOffset) && index < static_cast<double>(kAxisOffset))) return false;
    out |= (static_cast<std::uint64_t>(static_cast<std::int64_t>(index) + kAxisOffset) & kAxisMask)
           << (kAxisBits * axis);
  }
  return true;
}

bool OccupancyMap::insertPoint(const Eigen::Vector3d& world) {
  std::uint64_t k = 0;
  if (!key(world, k)) return false;
  if (voxels_.size() >= config_.max_voxels) {
    if (!voxels_.contains(k)) ++dropped_;
    return false;
  }
  return voxels_.insert(k).second;
}

std::size_t OccupancyMap::insertDepth(const DepthImage& depth, const core::CameraIntrinsics& intrinsics,
                                      const Eigen::Isometry3d& world_T_camera) {
  depth.validate("OccupancyMap::insertDepth");
  if (depth.width != intrinsics.width || depth.height != intrinsics.height) {
    throw std::invalid_argument("OccupancyMap::insertDepth: the depth image is " + std::to_string(depth.width) + "x" +
                                std::to_string(depth.height) + " but the intrinsics are for " +
                                std::to_string(intrinsics.width) + "x" + std::to_string(intrinsics.height));
  }
  if (!(intrinsics.fx > 0.0 && intrinsics.fy > 0.0)) {
    throw std::invalid_argument("OccupancyMap::insertDepth: the focal lengths fx, fy must be positive");
  }
  const std::size_t before = voxels_.size();
  const int stride = config_.pixel_stride;
  for (int v = 0; v < depth.height; v += stride) {
    for (int u = 0; u < depth.width; u += stride) {
      const std::uint16_t raw = depth.at(u, v);
      if (raw == 0) continue;  // no depth: unknown, not occupied
      const double z = raw * depth.depth_scale_m;
      if (z < config_.min_depth_m || z > config_.max_depth_m) continue;
      insertPoint(world_T_camera *
                  Eigen::Vector3d((u - intrinsics.cx) * z / intrinsics.fx, (v - intrinsics.cy) * z / intrinsics.fy, z));
    }
  }
  return voxels_.size() - before;
}

bool OccupancyMap::occupied(const Eigen::Vector3d& world) const {
  std::uint64_t k = 0;
  return key(world, k) && voxels_.contains(k);
}

std::vector<Eigen::Vector3d> OccupancyMap::voxelCentres() const {
  std::vector<std::uint64_t> keys(voxels_.begin(), voxels_.end());
  std::sort(keys.begin(), keys.end());
  std::vector<Eigen::Vector3d> centres;
  centres.reserve(keys.size());
  for (const std::uint64_t k : keys) {
    Eigen::Vector3d c;
    for (int axis = 0; axis < 3; ++axis) {
      const auto index = static_cast<std::int64_t>((k >> (kAxisBits * axis)) & kAxisMask) - kAxisOffset;
      c[axis] = (static_cast<double>(index) + 0.5) * config_.voxel_size_m;
    }
    centres.push_back(c);
  }
  return centres;
}

void OccupancyMap::addTo(WorldObstacles& obstacles) const {
  if (!obstacles.occupied_points.empty() && obstacles.octree_resolution_m != config_.voxel_size_m) {
    std::ostringstream out;
    out << "OccupancyMap::addTo: the obstacles already hold points for an octree of " << obstacles.octree_resolution_m
        << " m; this map's voxels are " << config_.voxel_size_m << " m";
    throw std::invalid_argument(out.str());
  }
  obstacles.octree_resolution_m = config_.voxel_size_m;
  const std::vector<Eigen::Vector3d> centres = voxelCentres();
  obstacles.occupied_points.insert(obstacles.occupied_points.end(), centres.begin(), centres.end());
}

void OccupancyMap::clear() {
  voxels_.clear();
  dropped_ = 0;
}

}  // namespace coharvest::planning
