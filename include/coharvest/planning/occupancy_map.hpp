#pragma once

#include <cstddef>
#include <cstdint>
#include <unordered_set>
#include <vector>

#include <Eigen/Geometry>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/planning/depth_image.hpp"
#include "coharvest/planning/joint_space_planner.hpp"

namespace coharvest::planning {

struct OccupancyMapConfig {
  /// Edge of a voxel (m). 2 cm keeps a branch a few voxels thick and a 640x480 frame at 1 m
  /// (1.6 mm per pixel) to some thousand voxels.
  double voxel_size_m = 0.02;
  /// Most voxels held; readings that would add more are dropped and counted (see saturated()).
  std::size_t max_voxels = 1'000'000;
  double min_depth_m = 0.175;  ///< D435 MinZ: nearer readings are not trusted
  double max_depth_m = 3.0;    ///< deeper readings (the next row, the sky) are not the tree in reach
  int pixel_stride = 1;        ///< fuse every n-th pixel in u and v

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
};

/// The tree as the arms' depth frames have measured it so far: the set of voxels in the world
/// frame that hold at least one depth reading. Only what was measured is occupied; unknown
/// space (never seen, or pixels with no depth) is not, so this map is the obstacles known so
/// far, not a free-space guarantee. Plain values; fed to the FCL checker as WorldObstacles'
/// occupied points with the octree at the same resolution (addTo), so each voxel becomes one
/// occupied octree leaf.
class OccupancyMap {
 public:
  /// Throws std::invalid_argument for an invalid config.
  explicit OccupancyMap(OccupancyMapConfig config = {});

  [[nodiscard]] const OccupancyMapConfig& config() const { return config_; }

  /// Fuses one frame (optical frame: x right, y down, z forward). Returns the number of new
  /// voxels. Throws std::invalid_argument when the image and the intrinsics disagree.
  std::size_t insertDepth(const DepthImage& depth, const core::CameraIntrinsics& intrinsics,
                          const Eigen::Isometry3d& world_T_camera);
  /// Marks the voxel holding `world` occupied; false when it was already, or when the map is
  /// full (counted in droppedReadings()) or the point is not finite.
  bool insertPoint(const Eigen::Vector3d& world);

  [[nodiscard]] bool occupied(const Eigen::Vector3d& world) const;
  [[nodiscard]] std::size_t size() const { return voxels_.size(); }
  [[nodiscard]] bool empty() const { return voxels_.empty(); }
  /// Readings that fell into a new voxel after max_voxels was reached. Non-zero means the map
  /// misses obstacles that were seen.
  [[nodiscard]] std::size_t droppedReadings() const { return dropped_; }
  [[nodiscard]] bool saturated() const { return dropped_ > 0; }

  /// Voxel centres, in a fixed order (sorted by voxel index).
  [[nodiscard]] std::vector<Eigen::Vector3d> voxelCentres() const;
  /// Appends the voxel centres to `obstacles.occupied_points` and sets its octree resolution to
  /// the voxel size (the voxel grid and the octree's leaves are both aligned at multiples of
  /// it). Throws std::invalid_argument when `obstacles` already holds points at another
  /// resolution.
  void addTo(WorldObstacles& obstacles) const;
  void clear();

 private:
  [[nodiscard]] bool key(const Eigen::Vector3d& world, std::uint64_t& out) const;

  OccupancyMapConfig config_;
  std::unordered_set<std::uint64_t> voxels_;
  std::size_t dropped_ = 0;
};

}  // namespace coharvest::planning
