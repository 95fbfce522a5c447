#pragma once

#include <Eigen/Geometry>
#include <utility>
#include <vector>

#include "coharvest/core/robot_model.hpp"
#include "coharvest/sim/render_geometry.hpp"
#include "coharvest/sim/scene.hpp"
#include "coharvest/sim/tree_generator.hpp"

namespace coharvest::sim {

/// The parts of a scene that never move: wood, leaves, distant rows, the arms' pedestals.
/// Apples and arms are added per frame (appendApple, appendArm) because they move.
[[nodiscard]] RenderScene makeStaticScene(const SceneDescription& scene, const Tree& tree);

/// The bin's floor and four walls as boxes (centre, full extents), world frame: what the
/// physics collides with and the renderer draws.
[[nodiscard]] std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> binPanels(const BinDescription& bin);

/// Sets the scene's sky and sun and rebuilds its sun shadows (cast by the tree and the
/// pedestals over 6 m round the trunk) when the preset has a sun.
void lightScene(RenderScene& render_scene, LightingPreset preset, double sun_azimuth_rad,
                const Eigen::Vector3d& trunk_base);

/// Skin colours of the apple's variety with its own hue, blush and brightness variation.
[[nodiscard]] Material appleMaterial(const Apple& apple);

/// The apple as a sphere at `centre` (its current position), with its stem when `hanging`.
void appendApple(std::vector<RenderPrimitive>& out, const Apple& apple, const Eigen::Vector3d& centre, bool hanging);

/// Every collision shape of `model` at joint positions `q`, placed by the arm's Base frame
/// pose `world_T_base` (the URDF link `base`). Object ids are kArm with index
/// arm_index * 256 + link index.
void appendArm(std::vector<RenderPrimitive>& out, const core::RobotModel& model, const Eigen::Isometry3d& world_T_base,
               const Eigen::VectorXd& q, int arm_index);

/// World pose of the wrist camera's colour optical frame (URDF `camera_color_optical_frame`).
[[nodiscard]] Eigen::Isometry3d armCameraPose(const core::RobotModel& model, const Eigen::Isometry3d& world_T_base,
                                              const Eigen::VectorXd& q);

}  // namespace coharvest::sim
