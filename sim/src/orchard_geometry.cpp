#include "coharvest/sim/orchard_geometry.hpp"

#include <algorithm>
#include <cmath>

#include "coharvest/sim/random.hpp"

namespace coharvest::sim {
namespace {

/// Ambient reaching a point of the crown: the inside of a fruit wall gets a fraction of the
/// open-sky light (canopy light interception in tall-spindle rows is 60-80 %), so parts near the
/// trunk are darker than the crown's surface.
float crownAmbient(const Eigen::Vector3d& point, const Eigen::Vector3d& trunk_base) {
  const double radial = std::hypot(point.x() - trunk_base.x(), 0.5 * (point.y() - trunk_base.y()));
  return static_cast<float>(std::clamp(0.4 + 0.6 * radial / 0.55, 0.4, 1.0));
}

Material leafMaterial(const Leaf& leaf, std::uint32_t seed) {
  Material m;
  m.surface = SurfaceKind::kLeaf;
  // Linear-RGB greens of apple foliage: upper side dark glossy green, underside pale and felty.
  const float t = leaf.tint;
  m.albedo = Eigen::Vector3f(0.045F + 0.02F * t, 0.13F + 0.035F * t, 0.025F + 0.01F * std::abs(t));
  m.secondary = Eigen::Vector3f(0.11F + 0.02F * t, 0.19F + 0.03F * t, 0.09F);
  m.specular = 0.06F;
  m.shininess = 25.0F;
  m.texture_seed = seed;
  return m;
}

Material barkMaterial(std::uint32_t seed) {
  Material m;
  m.surface = SurfaceKind::kBark;
  m.albedo = Eigen::Vector3f(0.10F, 0.075F, 0.055F);
  m.pattern = 0.8F;
  m.texture_seed = seed;
  return m;
}

void appendBackdrop(RenderScene& out, const SceneDescription& scene) {
  if (!scene.backdrop.enabled) {
    return;
  }
  SimRandom random(scene.tree.seed ^ 0xBACD80ULL);
  const Eigen::Vector3d base = scene.tree.trunk_base;
  const double spacing = scene.backdrop.row_spacing_m;
  auto crown = [&](double x, double y, std::uint32_t index) {
    const double height = random.uniform(2.4, 3.2);
    Material wood = barkMaterial(static_cast<std::uint32_t>(random.next()));
    RenderPrimitive trunk = RenderPrimitive::cylinder({x, y, 0.0}, {x, y, 0.9}, 0.05);
    trunk.material = wood;
    trunk.object_id = makeObjectId(ObjectCategory::kBackdrop, index);
    out.primitives.push_back(trunk);
    Material foliage;
    foliage.surface = SurfaceKind::kFoliage;
    const float tint = static_cast<float>(random.uniform(-1.0, 1.0));
    foliage.albedo = Eigen::Vector3f(0.06F + 0.015F * tint, 0.15F + 0.03F * tint, 0.04F);
    foliage.ambient = 0.8F;
    foliage.texture_seed = static_cast<std::uint32_t>(random.next());
    const Eigen::Vector3d semi(random.uniform(0.45, 0.65), random.uniform(0.6, 0.8), 0.5 * (height - 0.6));
    RenderPrimitive blob = RenderPrimitive::ellipsoid({x, y, 0.6 + semi.z()}, Eigen::Matrix3d::Identity(), semi);
    blob.material = foliage;
    blob.object_id = makeObjectId(ObjectCategory::kBackdrop, index);
    out.primitives.push_back(blob);
  };
  std::uint32_t index = 0;
  for (int row = -scene.backdrop.rows_each_side; row <= scene.backdrop.rows_each_side; ++row) {
    const double x = base.x() + row * spacing;
    for (double y = -24.0; y <= 24.0; y += random.uniform(1.0, 1.4)) {
      // Leave the simulated tree its own place in its row.
      if (row == 0 && std::abs(y) < 1.7) {
        continue;
      }
      crown(x + random.uniform(-0.15, 0.15), base.y() + y, index++);
    }
  }
}

}  // namespace

Material appleMaterial(const Apple& apple) {
  Material m;
  m.surface = SurfaceKind::kApple;
  // Linear-RGB skin colours (ground colour, blush) by eye from cultivar photographs:
  // red (Gala/Fuji-like), red-yellow (Honeycrisp-like), yellow-green (Golden-like).
  switch (apple.variety) {
    case AppleVariety::kRed:
      m.albedo = Eigen::Vector3f(0.42F, 0.30F, 0.05F);
      m.secondary = Eigen::Vector3f(0.30F, 0.025F, 0.02F);
      m.pattern = 0.7F + 0.3F * apple.blush;
      break;
    case AppleVariety::kRedYellow:
      m.albedo = Eigen::Vector3f(0.60F, 0.42F, 0.06F);
      m.secondary = Eigen::Vector3f(0.45F, 0.06F, 0.025F);
      m.pattern = 0.3F + 0.35F * apple.blush;
      break;
    case AppleVariety::kYellowGreen:
      m.albedo = Eigen::Vector3f(0.32F, 0.42F, 0.07F);
      m.secondary = Eigen::Vector3f(0.52F, 0.46F, 0.08F);
      m.pattern = 0.15F + 0.3F * apple.blush;
      break;
  }
  const float hue = 0.15F * apple.hue_shift;
  const float bright = 1.0F + 0.15F * apple.brightness;
  for (Eigen::Vector3f* colour : {&m.albedo, &m.secondary}) {
    colour->x() *= (1.0F + hue) * bright;
    colour->y() *= (1.0F - hue) * bright;
    colour->z() *= bright;
  }
  m.pattern_axis = apple.blush_axis;
  m.specular = 0.3F;
  m.shininess = 45.0F;
  m.texture_seed = static_cast<std::uint32_t>(mix64(static_cast<std::uint64_t>(apple.id) + 0x51ULL));
  return m;
}

void lightScene(RenderScene& render_scene, LightingPreset preset, double sun_azimuth_rad,
                const Eigen::Vector3d& trunk_base) {
  render_scene.lighting = makeLighting(preset, sun_azimuth_rad);
  render_scene.shadow = ShadowMap{};
  if (render_scene.lighting.sun_rgb.maxCoeff() <= 0.0F || render_scene.lighting.shadow_strength <= 0.0F) {
    return;
  }
  std::vector<RenderPrimitive> casters;
  for (const RenderPrimitive& p : render_scene.primitives) {
    if (objectCategory(p.object_id) != ObjectCategory::kBackdrop) {
      casters.push_back(p);
    }
  }
  // 6 mm texels: a leaf's shadow keeps its shape.
  render_scene.shadow = buildShadowMap(casters, render_scene.lighting.sun_direction,
                                       (trunk_base + Eigen::Vector3d(0.0, 0.0, 1.5)).cast<float>(), 3.0F, 1024);
}

std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> binPanels(const BinDescription& bin) {
  // 2 cm plastic: thick enough that a falling apple (< 5 mm per 1 kHz step) cannot pass through.
  constexpr double kWall = 0.02;
  const Eigen::Vector3d c = bin.centre;
  const Eigen::Vector3d s = bin.size;
  const double wall_z = c.z() + 0.5 * kWall;
  const double wall_h = s.z() - kWall;
  return {
      {Eigen::Vector3d(c.x(), c.y(), c.z() - 0.5 * s.z() + 0.5 * kWall), Eigen::Vector3d(s.x(), s.y(), kWall)},
      {Eigen::Vector3d(c.x() - 0.5 * (s.x() - kWall), c.y(), wall_z), Eigen::Vector3d(kWall, s.y(), wall_h)},
      {Eigen::Vector3d(c.x() + 0.5 * (s.x() - kWall), c.y(), wall_z), Eigen::Vector3d(kWall, s.y(), wall_h)},
      {Eigen::Vector3d(c.x(), c.y() - 0.5 * (s.y() - kWall), wall_z), Eigen::Vector3d(s.x() - 2 * kWall, kWall, wall_h)},
      {Eigen::Vector3d(c.x(), c.y() + 0.5 * (s.y() - kWall), wall_z), Eigen::Vector3d(s.x() - 2 * kWall, kWall, wall_h)},
  };
}

RenderScene makeStaticScene(const SceneDescription& scene, const Tree& tree) {
  RenderScene out;
  const Eigen::Vector3d trunk = scene.tree.trunk_base;
  for (std::size_t i = 0; i < tree.wood.size(); ++i) {
    const BranchSegment& wood = tree.wood[i];
    RenderPrimitive p = RenderPrimitive::capsule(wood.a, wood.b, wood.radius_m);
    p.material = barkMaterial(static_cast<std::uint32_t>(mix64(i)));
    p.material.ambient = crownAmbient(0.5 * (wood.a + wood.b), trunk);
    p.object_id = makeObjectId(ObjectCategory::kWood, static_cast<std::uint32_t>(i));
    out.primitives.push_back(p);
  }
  for (std::size_t i = 0; i < tree.leaves.size(); ++i) {
    const Leaf& leaf = tree.leaves[i];
    RenderPrimitive p =
        RenderPrimitive::disc(leaf.centre, leaf.normal, leaf.major_axis, leaf.half_length_m, leaf.half_width_m);
    p.material = leafMaterial(leaf, static_cast<std::uint32_t>(mix64(i + 0x1EAFULL)));
    p.material.ambient = crownAmbient(leaf.centre, trunk);
    p.object_id = makeObjectId(ObjectCategory::kLeaf, static_cast<std::uint32_t>(i));
    out.primitives.push_back(p);
  }
  for (const ArmPlacement* arm : {&scene.grasp_arm, &scene.search_arm}) {
    if (arm->pedestal_height_m > 0.0) {
      const Eigen::Vector3d top = arm->world_T_base.translation();
      RenderPrimitive post = RenderPrimitive::cylinder(top - Eigen::Vector3d(0.0, 0.0, arm->pedestal_height_m),
                                                       top - Eigen::Vector3d(0.0, 0.0, 0.001), 0.09);
      post.material.surface = SurfaceKind::kMetal;
      post.material.albedo = Eigen::Vector3f(0.12F, 0.12F, 0.13F);
      post.material.specular = 0.15F;
      post.object_id = makeObjectId(ObjectCategory::kArm, 0xFFFFU);
      out.primitives.push_back(post);
    }
  }
  for (const auto& [centre, size] : binPanels(scene.bin)) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation() = centre;
    RenderPrimitive panel = RenderPrimitive::box(pose, 0.5 * size);
    panel.material.albedo = Eigen::Vector3f(0.55F, 0.33F, 0.12F);  // an orange harvest bin
    panel.object_id = makeObjectId(ObjectCategory::kArm, 0xFFFEU);
    out.primitives.push_back(panel);
  }
  appendBackdrop(out, scene);
  lightScene(out, scene.lighting, scene.sun_azimuth_rad, trunk);
  return out;
}

void appendApple(std::vector<RenderPrimitive>& out, const Apple& apple, const Eigen::Vector3d& centre, bool hanging) {
  RenderPrimitive p = RenderPrimitive::sphere(centre, apple.radius_m);
  p.material = appleMaterial(apple);
  p.object_id = makeObjectId(ObjectCategory::kApple, static_cast<std::uint32_t>(apple.id));
  out.push_back(p);
  if (hanging) {
    const Eigen::Vector3d top = centre + Eigen::Vector3d(0.0, 0.0, apple.radius_m * 0.85);
    if ((apple.stem_anchor - top).norm() > 1e-3) {
      RenderPrimitive stem = RenderPrimitive::capsule(top, apple.stem_anchor, 0.0018);
      stem.material = barkMaterial(7U);
      stem.material.albedo = Eigen::Vector3f(0.12F, 0.10F, 0.04F);
      stem.object_id = makeObjectId(ObjectCategory::kStem, static_cast<std::uint32_t>(apple.id));
      out.push_back(stem);
    }
  }
}

void appendArm(std::vector<RenderPrimitive>& out, const core::RobotModel& model, const Eigen::Isometry3d& world_T_base,
               const Eigen::VectorXd& q, int arm_index) {
  const std::vector<Eigen::Isometry3d> poses = model.linkPoses(q);
  const int base_index = model.linkIndex("base");
  // linkPoses are in the root frame; the scene places the Base frame.
  const Eigen::Isometry3d world_T_root = world_T_base * poses[static_cast<std::size_t>(base_index)].inverse();
  const auto& links = model.links();
  for (std::size_t l = 0; l < links.size(); ++l) {
    const core::Link& link = links[l];
    const bool dark = link.name == "gripper_link" || link.name == "camera_link";
    for (const core::CollisionShape& shape : link.collisions) {
      const Eigen::Isometry3d world_T_shape = world_T_root * poses[l] * shape.origin;
      RenderPrimitive p;
      switch (shape.type) {
        case core::CollisionShape::Type::kCylinder: {
          const Eigen::Vector3d half_axis = world_T_shape.linear().col(2) * (0.5 * shape.size.y());
          p = RenderPrimitive::cylinder(world_T_shape.translation() - half_axis, world_T_shape.translation() + half_axis,
                                        shape.size.x());
          break;
        }
        case core::CollisionShape::Type::kBox:
          p = RenderPrimitive::box(world_T_shape, 0.5 * shape.size);
          break;
        case core::CollisionShape::Type::kSphere:
          p = RenderPrimitive::sphere(world_T_shape.translation(), shape.size.x());
          break;
      }
      // UR5 look: aluminium tubes, light blue-grey joint covers, black tool and camera.
      const bool tube = shape.type == core::CollisionShape::Type::kCylinder && shape.size.y() > 0.3;
      p.material.surface = SurfaceKind::kMetal;
      if (dark) {
        p.material.albedo = Eigen::Vector3f(0.03F, 0.03F, 0.035F);
        p.material.specular = 0.2F;
      } else if (tube) {
        p.material.albedo = Eigen::Vector3f(0.50F, 0.51F, 0.53F);
        p.material.specular = 0.35F;
        p.material.shininess = 12.0F;
      } else {
        p.material.albedo = Eigen::Vector3f(0.36F, 0.48F, 0.62F);
        p.material.specular = 0.1F;
      }
      p.object_id = makeObjectId(ObjectCategory::kArm, static_cast<std::uint32_t>(arm_index * 256) +
                                                           static_cast<std::uint32_t>(l));
      out.push_back(p);
    }
  }
}

Eigen::Isometry3d armCameraPose(const core::RobotModel& model, const Eigen::Isometry3d& world_T_base,
                                const Eigen::VectorXd& q) {
  return world_T_base * model.pose(q, "camera_color_optical_frame", "base");
}

}  // namespace coharvest::sim
