#include "coharvest/sim/sim_world.hpp"
#include "coharvest/sim/wood_compliance.hpp"

#include <ode/ode.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>

#include "coharvest/sim/orchard_geometry.hpp"
#include "coharvest/sim/random.hpp"

namespace coharvest::sim {
namespace {

constexpr double kPi = 3.141592653589793;
/// Consecutive physics steps a stem (or a cup seal) must be overloaded before it gives: one
/// step's constraint force can spike when a contact starts.
constexpr int kOverloadSteps = 3;

void initOde() {
  static std::once_flag once;
  std::call_once(once, [] { dInitODE2(0); });
}

void toOde(const Eigen::Matrix3d& r, dMatrix3 out) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      out[i * 4 + j] = r(i, j);
    }
    out[i * 4 + 3] = 0.0;
  }
}

Eigen::Isometry3d bodyPose(dBodyID body) {
  const dReal* p = dBodyGetPosition(body);
  const dReal* r = dBodyGetRotation(body);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      pose.linear()(i, j) = r[i * 4 + j];
    }
  }
  return pose;
}

void setBodyPose(dBodyID body, const Eigen::Isometry3d& pose) {
  dBodySetPosition(body, pose.translation().x(), pose.translation().y(), pose.translation().z());
  dMatrix3 r;
  toOde(pose.linear(), r);
  dBodySetRotation(body, r);
  dBodySetLinearVel(body, 0.0, 0.0, 0.0);
  dBodySetAngularVel(body, 0.0, 0.0, 0.0);
}

Eigen::Vector3d vec(const dReal* v) { return {v[0], v[1], v[2]}; }

double wrapToPi(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a < 0.0) {
    a += 2.0 * kPi;
  }
  return a - kPi;
}

/// What a geom belongs to, read in the collision callback.
struct GeomTag {
  enum class Kind { kArmBody, kArmStatic, kWood, kApple, kGround, kBin };
  Kind kind = Kind::kGround;
  int arm = -1;   ///< kArmRoles index
  int link = -1;  ///< RobotModel link index
  int apple = -1;
  int wood = -1;  ///< Tree::wood index
};

/// Which piece of wood is which, for the ground truth's words: "trunk", or "branch N" by the
/// chain it belongs to (woodChains; the twigs of explicit apples included).
struct WoodNames {
  std::vector<int> branch;  ///< per wood index: 0 for the trunk, else the branch number
  [[nodiscard]] std::string name(std::size_t wood) const {
    return branch[wood] == 0 ? std::string("trunk") : "branch " + std::to_string(branch[wood]);
  }
};

/// A solid cylinder: the cup's swept approach corridor.
struct Corridor {
  Eigen::Vector3d start = Eigen::Vector3d::Zero();  ///< on the apple's skin
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  ///< unit, outward
  double length = 0.0;
  double radius = 0.0;

  [[nodiscard]] double distance(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d d = p - start;
    const double h = d.dot(axis);
    const double radial = std::max(0.0, (d - h * axis).norm() - radius);
    const double along = h < 0.0 ? -h : std::max(0.0, h - length);
    return std::hypot(radial, along);
  }

  /// Distance to the segment ab. The distance to a convex solid is a convex function of the
  /// point, so along a segment it has one minimum: a ternary search finds it exactly.
  [[nodiscard]] double distance(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
    double lo = 0.0;
    double hi = 1.0;
    for (int i = 0; i < 80 && hi - lo > 1e-9; ++i) {
      const double m1 = lo + (hi - lo) / 3.0;
      const double m2 = hi - (hi - lo) / 3.0;
      if (distance(a + m1 * (b - a)) <= distance(a + m2 * (b - a))) {
        hi = m2;
      } else {
        lo = m1;
      }
    }
    return std::min({distance(a), distance(b), distance(a + 0.5 * (lo + hi) * (b - a))});
  }
};

}  // namespace

CollisionEpisodes::CollisionEpisodes(double quiet_gap_s) : quiet_gap_s_(quiet_gap_s) {
  if (!(quiet_gap_s > 0.0) || !std::isfinite(quiet_gap_s)) {
    throw std::invalid_argument("SimWorldConfig.collision_quiet_gap_s is " + std::to_string(quiet_gap_s) +
                                "; it must be > 0 s (0.25 s: contacts closer than that are one collision)");
  }
}

bool CollisionEpisodes::touch(const ContactPair& pair, double time_s) {
  const auto [it, first] = last_touch_s_.try_emplace(pair, time_s);
  const bool begins = first || time_s - it->second > quiet_gap_s_;
  it->second = time_s;
  episodes_ += begins ? 1 : 0;
  return begins;
}

std::string describeReach(const GraspReach& reach) {
  switch (reach.blocked_by) {
    case ReachBlock::kNone:
      return reach.reachable ? "reachable" : "not reachable";
    case ReachBlock::kNoIk:
      return "no IK at the grasp pose";
    case ReachBlock::kNoPreGraspIk:
      return "no IK at the pre-grasp pose";
    case ReachBlock::kTrunk:
      return "enclosed by trunk";
    case ReachBlock::kBranch:
      return "enclosed by branch " + std::to_string(reach.blocker);
    case ReachBlock::kApple:
      return "behind apple " + std::to_string(reach.blocker + 1);
  }
  return "not reachable";
}

std::string_view appleStateName(AppleState state) {
  switch (state) {
    case AppleState::kHanging:
      return "hanging";
    case AppleState::kGrasped:
      return "grasped";
    case AppleState::kPicked:
      return "picked";
    case AppleState::kDropped:
      return "dropped";
  }
  return "hanging";
}

struct SimWorld::Impl {
  struct ArmBodies {
    std::array<dBodyID, 6> body{};        ///< body of each joint's child link group
    std::array<dJointID, 6> hinge{};
    std::vector<int> group;               ///< per link: joint index whose body carries it, -1 static
    std::vector<Eigen::Isometry3d> body_T_link;  ///< per link (static links: world_T_link)
    Eigen::Isometry3d world_T_base = Eigen::Isometry3d::Identity();
    JointState state;
    std::optional<int> held_apple;
    dJointID suction = nullptr;
    dJointFeedback suction_feedback{};
    int suction_overload = 0;
  };
  struct AppleBody {
    dBodyID body = nullptr;
    dJointID stem = nullptr;
    dJointFeedback stem_feedback{};
    int stem_overload = 0;
    AppleState state = AppleState::kHanging;
    GraspReach reach;
    Eigen::Vector3d external_force = Eigen::Vector3d::Zero();
    int held_by = -1;
    bool in_bin = false;
  };

  SceneDescription scene;
  core::RobotModel model;
  SimWorldConfig config;
  Tree tree;
  RgbdRenderer renderer;
  RenderScene static_scene;
  int tcp_link = -1;
  int base_link = -1;

  dWorldID world = nullptr;
  dSpaceID space = nullptr;
  dJointGroupID contacts = nullptr;
  std::vector<std::unique_ptr<GeomTag>> tags;
  std::array<ArmBodies, 2> arms;
  std::vector<AppleBody> apples;

  double time = 0.0;
  double step_s = 0.001;
  double carry_s = 0.0;
  std::uint64_t frame_counter = 0;
  std::uint64_t apple_changes = 0;
  WoodNames wood_names;
  std::optional<WoodCompliance> compliance;  ///< refers to `tree`
  std::set<ContactPair> touching;  ///< this step
  std::array<std::set<std::string>, 2> held_touching;  ///< this step: what each arm's held apple touches
  std::map<int, std::set<std::string>> loose_touching;  ///< this step: what each apple on no cup touches
  CollisionEpisodes episodes;
  GroundTruth truth;

  Impl(const SceneDescription& scene_in, const core::RobotModel& model_in, const SimWorldConfig& config_in,
       core::D435CameraModel camera)
      : scene(scene_in),
        model(model_in),
        config(config_in),
        renderer(std::move(camera)),
        episodes(config_in.collision_quiet_gap_s) {
    if (!(config.physics_rate_hz >= 500.0) || config.physics_rate_hz > 100000.0) {
      throw std::invalid_argument("SimWorldConfig.physics_rate_hz is " + std::to_string(config.physics_rate_hz) +
                                  "; it must lie in [500, 100000] Hz");
    }
    if (model.dof() != 6) {
      throw std::invalid_argument("SimWorld needs a 6-joint UR arm; '" + model.source() + "' has " +
                                  std::to_string(model.dof()) + " actuated joints");
    }
    step_s = 1.0 / config.physics_rate_hz;
    tcp_link = model.linkIndex("tcp");
    base_link = model.linkIndex("base");
    initOde();
    world = dWorldCreate();
    dWorldSetGravity(world, 0.0, 0.0, -9.81);
    dWorldSetERP(world, 0.2);
    dWorldSetCFM(world, 1e-7);
    space = dHashSpaceCreate(nullptr);
    contacts = dJointGroupCreate(0);
    addGeomTag(dCreatePlane(space, 0.0, 0.0, 1.0, 0.0), GeomTag{GeomTag::Kind::kGround});

    if (!(config.pre_grasp_distance_m >= 0.0) || !(config.approach_corridor_length_m >= 0.0)) {
      throw std::invalid_argument("SimWorldConfig.pre_grasp_distance_m and approach_corridor_length_m must be >= 0 m");
    }
    tree = buildTree(scene);
    wood_names = WoodNames{woodChains(tree, scene.generate_tree)};
    compliance.emplace(tree, scene.generate_tree, config.wood_elastic_modulus_pa);
    static_scene = makeStaticScene(scene, tree);
    for (std::size_t i = 0; i < tree.wood.size(); ++i) {
      addWood(tree.wood[i], static_cast<int>(i));
    }
    addBin(scene.bin);
    for (int a = 0; a < 2; ++a) {
      buildArm(a);
    }
    // Stem feedback structs are owned by `apples`; reserve so that ODE's pointers stay valid.
    apples.reserve(tree.apples.size());
    for (const Apple& apple : tree.apples) {
      addApple(apple);
    }
    computeReachability();
  }

  ~Impl() {
    if (contacts != nullptr) {
      dJointGroupDestroy(contacts);
    }
    if (space != nullptr) {
      dSpaceDestroy(space);  // destroys its geoms
    }
    if (world != nullptr) {
      dWorldDestroy(world);  // destroys bodies and joints
    }
  }

  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  void addGeomTag(dGeomID geom, GeomTag tag) {
    tags.push_back(std::make_unique<GeomTag>(tag));
    dGeomSetData(geom, tags.back().get());
  }

  void addWood(const BranchSegment& wood, int index) {
    const Eigen::Vector3d axis = wood.b - wood.a;
    const double length = axis.norm();
    if (length < 1e-6) {
      return;
    }
    dGeomID geom = dCreateCapsule(space, wood.radius_m, length);
    const Eigen::Vector3d centre = 0.5 * (wood.a + wood.b);
    dGeomSetPosition(geom, centre.x(), centre.y(), centre.z());
    const Eigen::Matrix3d r = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis / length)
                                  .toRotationMatrix();
    dMatrix3 m;
    toOde(r, m);
    dGeomSetRotation(geom, m);
    addGeomTag(geom, GeomTag{GeomTag::Kind::kWood, -1, -1, -1, index});
  }

  /// An open-topped box: floor and four walls, static; apples fall in, arms collide with it.
  void addBin(const BinDescription& bin) {
    for (const auto& [centre, size] : binPanels(bin)) {
      dGeomID geom = dCreateBox(space, size.x(), size.y(), size.z());
      dGeomSetPosition(geom, centre.x(), centre.y(), centre.z());
      addGeomTag(geom, GeomTag{GeomTag::Kind::kBin});
    }
  }

  void buildArm(int a) {
    ArmBodies& arm = arms[static_cast<std::size_t>(a)];
    const ArmPlacement& placement = scene.arm(kArmRoles[static_cast<std::size_t>(a)]);
    arm.world_T_base = placement.world_T_base;
    const auto& links = model.links();
    const auto& joints = model.joints();
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(6);
    const std::vector<Eigen::Isometry3d> root_zero = model.linkPoses(zero);
    const Eigen::Isometry3d world_T_root =
        placement.world_T_base * root_zero[static_cast<std::size_t>(base_link)].inverse(Eigen::Isometry);

    // Which moving body carries each link: the nearest ancestor moved by a joint.
    arm.group.assign(links.size(), -1);
    for (std::size_t l = 0; l < links.size(); ++l) {
      if (links[l].joint >= 0) {
        arm.group[l] = links[l].joint;
      } else if (links[l].parent >= 0) {
        arm.group[l] = arm.group[static_cast<std::size_t>(links[l].parent)];
      }
    }
    std::vector<Eigen::Isometry3d> world_zero(links.size());
    for (std::size_t l = 0; l < links.size(); ++l) {
      world_zero[l] = world_T_root * root_zero[l];
    }
    // One body per joint: masses and inertias of its links merged about their common centre.
    std::array<Eigen::Isometry3d, 6> world_T_body{};
    for (int j = 0; j < 6; ++j) {
      const int child = joints[static_cast<std::size_t>(j)].child_link;
      double mass = 0.0;
      Eigen::Vector3d moment = Eigen::Vector3d::Zero();
      for (std::size_t l = 0; l < links.size(); ++l) {
        if (arm.group[l] == j && links[l].inertial) {
          mass += links[l].inertial->mass;
          moment += links[l].inertial->mass * (world_zero[l] * links[l].inertial->origin.translation());
        }
      }
      if (mass <= 0.0) {
        throw std::invalid_argument("URDF '" + model.source() + "': the links moved by joint '" +
                                    joints[static_cast<std::size_t>(j)].name + "' have no mass; give them <inertial>");
      }
      const Eigen::Vector3d com = moment / mass;
      Eigen::Matrix3d inertia_world = Eigen::Matrix3d::Zero();
      for (std::size_t l = 0; l < links.size(); ++l) {
        if (arm.group[l] == j && links[l].inertial) {
          const core::Inertial& in = *links[l].inertial;
          const Eigen::Isometry3d world_T_com = world_zero[l] * in.origin;
          const Eigen::Matrix3d r = world_T_com.linear();
          const Eigen::Vector3d d = world_T_com.translation() - com;
          inertia_world += r * in.inertia * r.transpose() +
                           in.mass * (d.squaredNorm() * Eigen::Matrix3d::Identity() - d * d.transpose());
        }
      }
      Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
      pose.linear() = world_zero[static_cast<std::size_t>(child)].linear();
      pose.translation() = com;
      world_T_body[static_cast<std::size_t>(j)] = pose;
      const Eigen::Matrix3d inertia_body = pose.linear().transpose() * inertia_world * pose.linear();
      dBodyID body = dBodyCreate(world);
      dMass m;
      dMassSetZero(&m);
      dMassSetParameters(&m, mass, 0.0, 0.0, 0.0, inertia_body(0, 0), inertia_body(1, 1), inertia_body(2, 2),
                         inertia_body(0, 1), inertia_body(0, 2), inertia_body(1, 2));
      dBodySetMass(body, &m);
      dBodySetAutoDisableFlag(body, 0);
      setBodyPose(body, pose);
      arm.body[static_cast<std::size_t>(j)] = body;
    }
    arm.body_T_link.resize(links.size());
    for (std::size_t l = 0; l < links.size(); ++l) {
      const int g = arm.group[l];
      arm.body_T_link[l] =
          g < 0 ? world_zero[l]
                : world_T_body[static_cast<std::size_t>(g)].inverse(Eigen::Isometry) * world_zero[l];
    }
    // Collision shapes on their bodies (static ones in place).
    for (std::size_t l = 0; l < links.size(); ++l) {
      for (const core::CollisionShape& shape : links[l].collisions) {
        dGeomID geom = nullptr;
        switch (shape.type) {
          case core::CollisionShape::Type::kCylinder:
            geom = dCreateCylinder(space, shape.size.x(), shape.size.y());
            break;
          case core::CollisionShape::Type::kBox:
            geom = dCreateBox(space, shape.size.x(), shape.size.y(), shape.size.z());
            break;
          case core::CollisionShape::Type::kSphere:
            geom = dCreateSphere(space, shape.size.x());
            break;
        }
        const int g = arm.group[l];
        const Eigen::Isometry3d offset = arm.body_T_link[l] * shape.origin;
        dMatrix3 r;
        toOde(offset.linear(), r);
        if (g < 0) {
          dGeomSetPosition(geom, offset.translation().x(), offset.translation().y(), offset.translation().z());
          dGeomSetRotation(geom, r);
          addGeomTag(geom, GeomTag{GeomTag::Kind::kArmStatic, a, static_cast<int>(l)});
        } else {
          dGeomSetBody(geom, arm.body[static_cast<std::size_t>(g)]);
          dGeomSetOffsetPosition(geom, offset.translation().x(), offset.translation().y(), offset.translation().z());
          dGeomSetOffsetRotation(geom, r);
          addGeomTag(geom, GeomTag{GeomTag::Kind::kArmBody, a, static_cast<int>(l)});
        }
      }
    }
    // Hinges at q = 0, so that ODE's zero angle is the URDF's zero.
    for (int j = 0; j < 6; ++j) {
      const core::RevoluteJoint& joint = joints[static_cast<std::size_t>(j)];
      const Eigen::Isometry3d& child = world_zero[static_cast<std::size_t>(joint.child_link)];
      const Eigen::Vector3d axis = child.linear() * joint.axis;
      const int parent_group = arm.group[static_cast<std::size_t>(joint.parent_link)];
      dJointID hinge = dJointCreateHinge(world, nullptr);
      // body1 = child: ODE's hinge rate is axis . (w1 - w2), the URDF joint velocity.
      dJointAttach(hinge, arm.body[static_cast<std::size_t>(j)],
                   parent_group < 0 ? nullptr : arm.body[static_cast<std::size_t>(parent_group)]);
      dJointSetHingeAnchor(hinge, child.translation().x(), child.translation().y(), child.translation().z());
      dJointSetHingeAxis(hinge, axis.x(), axis.y(), axis.z());
      dJointSetHingeParam(hinge, dParamFMax, joint.limits.effort);
      dJointSetHingeParam(hinge, dParamVel, 0.0);
      arm.hinge[static_cast<std::size_t>(j)] = hinge;
    }
    // Move to the initial joint positions.
    core::JointVector6 q0;
    for (int j = 0; j < 6; ++j) {
      q0[j] = placement.initial_q[static_cast<std::size_t>(j)];
    }
    checkTargets(a, q0, "initial_q_deg of arms." + std::string(armRoleName(kArmRoles[static_cast<std::size_t>(a)])));
    const std::vector<Eigen::Isometry3d> root_q = model.linkPoses(Eigen::VectorXd(q0));
    for (int j = 0; j < 6; ++j) {
      const int child = joints[static_cast<std::size_t>(j)].child_link;
      const Eigen::Isometry3d world_T_child = world_T_root * root_q[static_cast<std::size_t>(child)];
      setBodyPose(arm.body[static_cast<std::size_t>(j)],
                  world_T_child * arm.body_T_link[static_cast<std::size_t>(child)].inverse(Eigen::Isometry));
    }
    arm.state.position = q0;
    arm.state.target = q0;
  }

  void checkTargets(int a, const core::JointVector6& q, const std::string& what) const {
    for (int j = 0; j < 6; ++j) {
      const core::RevoluteJoint& joint = model.joints()[static_cast<std::size_t>(j)];
      if (!std::isfinite(q[j]) || q[j] < joint.limits.lower || q[j] > joint.limits.upper) {
        throw std::invalid_argument(what + ": joint '" + joint.name + "' of the " +
                                    std::string(armRoleName(kArmRoles[static_cast<std::size_t>(a)])) + " arm is " +
                                    std::to_string(q[j]) + " rad; it must lie in [" +
                                    std::to_string(joint.limits.lower) + ", " + std::to_string(joint.limits.upper) +
                                    "] rad");
      }
    }
  }

  void addApple(const Apple& apple) {
    AppleBody a;
    a.body = dBodyCreate(world);
    dMass m;
    const double mass = config.apple_density_kg_m3 * 4.0 / 3.0 * kPi * std::pow(apple.radius_m, 3);
    dMassSetSphereTotal(&m, mass, apple.radius_m);
    dBodySetMass(a.body, &m);
    dBodySetAutoDisableFlag(a.body, 0);
    // Stems and air damp the swing of hanging fruit within a few periods.
    dBodySetLinearDamping(a.body, 0.002);
    dBodySetAngularDamping(a.body, 0.01);
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation() = apple.centre;
    setBodyPose(a.body, pose);
    dGeomID geom = dCreateSphere(space, apple.radius_m);
    dGeomSetBody(geom, a.body);
    addGeomTag(geom, GeomTag{GeomTag::Kind::kApple, -1, -1, apple.id});
    a.stem = dJointCreateBall(world, nullptr);
    dJointAttach(a.stem, a.body, nullptr);
    dJointSetBallAnchor(a.stem, apple.stem_anchor.x(), apple.stem_anchor.y(), apple.stem_anchor.z());
    apples.push_back(a);
    dJointSetFeedback(apples.back().stem, &apples.back().stem_feedback);
  }

  /// The cup's radius: the URDF's gripper_link collision cylinder (models/ur5/ur5.urdf, r 0.04 m).
  [[nodiscard]] double cupRadius() const {
    constexpr double kDefaultCupRadius = 0.04;
    for (const core::Link& link : model.links()) {
      if (link.name == "gripper_link") {
        for (const core::CollisionShape& shape : link.collisions) {
          if (shape.type == core::CollisionShape::Type::kCylinder) {
            return shape.size.x();
          }
        }
      }
    }
    return kDefaultCupRadius;
  }

  /// Issue 8's "reachable": inside the Grasp arm's workspace and not enclosed. An approach works
  /// when IK exists at the grasp pose and at the pre-grasp pose behind it, and the corridor the
  /// cup sweeps between them and beyond is free of wood (trunk, branches: rigid) and of other
  /// apples (which the cup would knock). Leaves are not obstacles: they are drawn only, with no
  /// ODE geom, and bend aside in a real canopy.
  void computeReachability() {
    const core::UrInverseKinematics ik(model, "base", "tcp");
    const ArmBodies& grasp = arms[0];
    const Eigen::Isometry3d base_T_world = grasp.world_T_base.inverse(Eigen::Isometry);
    const Eigen::Vector3d shoulder = grasp.world_T_base * Eigen::Vector3d(0.0, 0.0, 0.089159);
    const double cup_radius = cupRadius();
    for (std::size_t i = 0; i < tree.apples.size(); ++i) {
      const Apple& apple = tree.apples[i];
      const Eigen::Vector3d straight = (apple.centre - shoulder).normalized();
      GraspReach reach;
      int wood_block = -1;   // the first approach with IK that wood blocks: its wood
      int apple_block = -1;  // the first approach with IK that only apples block: its apple
      // The direct approach and four tilted ones (a harvester may come in obliquely).
      const std::array<Eigen::Vector3d, 5> offsets{Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 0.35),
                                                   Eigen::Vector3d(0, 0, -0.35), Eigen::Vector3d(0, 0.35, 0),
                                                   Eigen::Vector3d(0, -0.35, 0)};
      for (const Eigen::Vector3d& offset : offsets) {
        const Eigen::Vector3d z = (straight + offset).normalized();
        Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
        if (x.norm() < 1e-6) {
          x = Eigen::Vector3d::UnitX();
        }
        x.normalize();
        Eigen::Isometry3d tcp = Eigen::Isometry3d::Identity();
        tcp.linear().col(0) = x;
        tcp.linear().col(1) = z.cross(x);
        tcp.linear().col(2) = z;
        tcp.translation() = apple.centre - apple.radius_m * z;
        if (ik.solveNear(base_T_world * tcp, grasp.state.position).empty()) {
          continue;
        }
        reach.ik_reachable = true;
        Eigen::Isometry3d pre_grasp = tcp;
        pre_grasp.translation() -= config.pre_grasp_distance_m * z;
        if (ik.solveNear(base_T_world * pre_grasp, grasp.state.position).empty()) {
          continue;
        }
        const Corridor corridor{tcp.translation(), -z, config.approach_corridor_length_m, cup_radius};
        const int wood = firstWoodIn(corridor);
        if (wood >= 0) {
          wood_block = wood_block < 0 ? wood : wood_block;
          continue;
        }
        const int other = firstAppleIn(corridor, i);
        if (other >= 0) {
          apple_block = apple_block < 0 ? other : apple_block;
          continue;
        }
        reach.reachable = true;
        break;
      }
      if (!reach.reachable) {
        if (apple_block >= 0) {
          reach.blocked_by = ReachBlock::kApple;
          reach.blocker = apple_block;
        } else if (wood_block >= 0) {
          const int branch = wood_names.branch[static_cast<std::size_t>(wood_block)];
          reach.blocked_by = branch == 0 ? ReachBlock::kTrunk : ReachBlock::kBranch;
          reach.blocker = branch == 0 ? -1 : branch;
        } else {
          // An approach that passed the pre-grasp check would have been blocked, above.
          reach.blocked_by = reach.ik_reachable ? ReachBlock::kNoPreGraspIk : ReachBlock::kNoIk;
        }
      }
      apples[i].reach = reach;
    }
  }

  /// The first piece of wood the corridor cuts, or -1 (the trunk is first in Tree::wood).
  [[nodiscard]] int firstWoodIn(const Corridor& corridor) const {
    for (std::size_t w = 0; w < tree.wood.size(); ++w) {
      const BranchSegment& wood = tree.wood[w];
      if (corridor.distance(wood.a, wood.b) < wood.radius_m) {
        return static_cast<int>(w);
      }
    }
    return -1;
  }

  /// The nearest other apple (along the corridor) whose sphere the corridor cuts, or -1.
  [[nodiscard]] int firstAppleIn(const Corridor& corridor, std::size_t self) const {
    int nearest = -1;
    double nearest_along = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < tree.apples.size(); ++j) {
      const Apple& other = tree.apples[j];
      if (j == self || corridor.distance(other.centre) >= other.radius_m) {
        continue;
      }
      const double along = (other.centre - corridor.start).dot(corridor.axis);
      if (along < nearest_along) {
        nearest_along = along;
        nearest = static_cast<int>(j);
      }
    }
    return nearest;
  }

  // ---------------------------------------------------------------- state from the bodies
  [[nodiscard]] Eigen::Isometry3d linkPose(int a, int link) const {
    const ArmBodies& arm = arms[static_cast<std::size_t>(a)];
    const int g = arm.group[static_cast<std::size_t>(link)];
    if (g < 0) {
      return arm.body_T_link[static_cast<std::size_t>(link)];
    }
    return bodyPose(arm.body[static_cast<std::size_t>(g)]) * arm.body_T_link[static_cast<std::size_t>(link)];
  }

  void measureJoints(int a) {
    ArmBodies& arm = arms[static_cast<std::size_t>(a)];
    const auto& joints = model.joints();
    for (int j = 0; j < 6; ++j) {
      const core::RevoluteJoint& joint = joints[static_cast<std::size_t>(j)];
      const Eigen::Isometry3d parent = linkPose(a, joint.parent_link);
      const Eigen::Isometry3d child = linkPose(a, joint.child_link);
      // child = parent * origin * Rot(axis, q): recover q about the axis.
      const Eigen::Matrix3d m = joint.origin.linear().transpose() * parent.linear().transpose() * child.linear();
      const Eigen::Vector3d vee(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1));
      const double angle = std::atan2(0.5 * joint.axis.dot(vee), 0.5 * (m.trace() - 1.0));
      double& q = arm.state.position[j];
      q += wrapToPi(angle - q);  // unwrapped: joints turn up to +-2 pi
      const Eigen::Vector3d axis_world = child.linear() * joint.axis;
      const int pg = arm.group[static_cast<std::size_t>(joint.parent_link)];
      Eigen::Vector3d w_parent = Eigen::Vector3d::Zero();
      if (pg >= 0) {
        w_parent = vec(dBodyGetAngularVel(arm.body[static_cast<std::size_t>(pg)]));
      }
      arm.state.velocity[j] = axis_world.dot(vec(dBodyGetAngularVel(arm.body[static_cast<std::size_t>(j)])) - w_parent);
    }
  }

  static std::string joinNames(const std::set<std::string>& names) {
    std::string joined;
    for (const std::string& name : names) joined += (joined.empty() ? "" : ", ") + name;
    return joined;
  }

  // ---------------------------------------------------------------- contacts
  /// How the ground truth names a body: wood by its branch, "ground", "bin", "apple N", or
  /// "<role> arm <link>".
  [[nodiscard]] std::string nameOf(const GeomTag& tag) const {
    switch (tag.kind) {
      case GeomTag::Kind::kWood:
        return wood_names.name(static_cast<std::size_t>(tag.wood));
      case GeomTag::Kind::kGround:
        return "ground";
      case GeomTag::Kind::kBin:
        return "bin";
      case GeomTag::Kind::kApple:
        return "apple " + std::to_string(tag.apple + 1);
      default:
        return std::string(armRoleName(kArmRoles[static_cast<std::size_t>(tag.arm)])) + " arm " +
               model.links()[static_cast<std::size_t>(tag.link)].name;
    }
  }

  static void nearCallback(void* data, dGeomID o1, dGeomID o2) {
    static_cast<Impl*>(data)->collide(o1, o2);
  }

  void collide(dGeomID o1, dGeomID o2) {
    dBodyID b1 = dGeomGetBody(o1);
    dBodyID b2 = dGeomGetBody(o2);
    if (b1 == nullptr && b2 == nullptr) {
      return;
    }
    if (b1 != nullptr && b2 != nullptr && dAreConnectedExcluding(b1, b2, dJointTypeContact)) {
      return;  // neighbouring links, or a held apple and its cup
    }
    const auto* t1 = static_cast<const GeomTag*>(dGeomGetData(o1));
    const auto* t2 = static_cast<const GeomTag*>(dGeomGetData(o2));
    using Kind = GeomTag::Kind;
    const bool arm1 = t1->kind == Kind::kArmBody || t1->kind == Kind::kArmStatic;
    const bool arm2 = t2->kind == Kind::kArmBody || t2->kind == Kind::kArmStatic;
    if (arm1 && arm2 && t1->arm == t2->arm) {
      return;  // self-collision is the planner's business, not the simulator's
    }
    // A held apple does not push against the arm holding it.
    for (const auto& [a, b] : {std::pair{t1, t2}, std::pair{t2, t1}}) {
      if ((a->kind == Kind::kArmBody || a->kind == Kind::kArmStatic) && b->kind == Kind::kApple &&
          apples[static_cast<std::size_t>(b->apple)].held_by == a->arm) {
        return;
      }
    }
    constexpr int kMaxContacts = 4;
    std::array<dContact, kMaxContacts> contact{};
    const int n = dCollide(o1, o2, kMaxContacts, &contact[0].geom, sizeof(dContact));
    if (n == 0) {
      return;
    }
    // An arm, or the apple it holds, pushing on wood bends the branch: the contact is a spring of
    // the branch's own stiffness there (WoodCompliance), shared by the pair's contact points, and
    // never harder than branch_contact_cfm. ODE: ERP = h k / (h k + c), CFM = 1 / (h k + c), so
    // at a fixed ERP the CFM of a spring k is ERP / (h k).
    auto held = [&](const GeomTag* t) {
      return t->kind == Kind::kApple && apples[static_cast<std::size_t>(t->apple)].held_by >= 0;
    };
    const bool pusher1 = arm1 || held(t1);
    const bool pusher2 = arm2 || held(t2);
    const GeomTag* wood = pusher1 && t2->kind == Kind::kWood ? t2 : (pusher2 && t1->kind == Kind::kWood ? t1 : nullptr);
    constexpr double kContactErp = 0.2;
    for (int i = 0; i < n; ++i) {
      dSurfaceParameters& s = contact[static_cast<std::size_t>(i)].surface;
      s.mode = dContactApprox1 | dContactSoftCFM | dContactSoftERP;
      s.mu = 0.8;
      s.soft_erp = kContactErp;
      s.soft_cfm = 1e-6;
      if (wood != nullptr) {
        const dReal* at = contact[static_cast<std::size_t>(i)].geom.pos;
        const double give = compliance->complianceAt(static_cast<std::size_t>(wood->wood), Eigen::Vector3d(at[0], at[1], at[2]));
        s.soft_cfm = std::max(config.branch_contact_cfm, kContactErp * n * give / step_s);
      }
      dJointID c = dJointCreateContact(world, contacts, &contact[static_cast<std::size_t>(i)]);
      dJointAttach(c, b1, b2);
    }
    // What a held apple is pressed against: the name a lost seal is reported with.
    for (const auto& [a, b] : {std::pair{t1, t2}, std::pair{t2, t1}}) {
      if (a->kind != Kind::kApple) continue;
      if (apples[static_cast<std::size_t>(a->apple)].held_by < 0) {
        loose_touching[a->apple].insert(nameOf(*b));
        continue;
      }
      held_touching[static_cast<std::size_t>(apples[static_cast<std::size_t>(a->apple)].held_by)].insert(nameOf(*b));
    }
    // Arm against anything but an apple is a collision in the ground truth: an apple brushed
    // aside, or the one on the cup, is part of harvesting.
    for (const auto& [a, b] : {std::pair{t1, t2}, std::pair{t2, t1}}) {
      if ((a->kind == Kind::kArmBody || a->kind == Kind::kArmStatic) && b->kind != Kind::kApple) {
        touching.insert(ContactPair{a->arm, a->link, nameOf(*b)});
      }
    }
  }

  // ---------------------------------------------------------------- stepping
  void physicsStep() {
    for (int a = 0; a < 2; ++a) {
      ArmBodies& arm = arms[static_cast<std::size_t>(a)];
      for (int j = 0; j < 6; ++j) {
        const core::JointLimits& limits = model.joints()[static_cast<std::size_t>(j)].limits;
        const double error = arm.state.target[j] - arm.state.position[j];
        const double v = std::clamp(arm.state.target_velocity[j] + config.joint_position_gain_per_s * error,
                                    -limits.velocity, limits.velocity);
        dJointSetHingeParam(arm.hinge[static_cast<std::size_t>(j)], dParamVel, v);
      }
    }
    for (AppleBody& apple : apples) {
      if (!apple.external_force.isZero()) {
        dBodyAddForce(apple.body, apple.external_force.x(), apple.external_force.y(), apple.external_force.z());
      }
    }
    touching.clear();
    for (std::set<std::string>& names : held_touching) names.clear();
    loose_touching.clear();
    dSpaceCollide(space, this, &nearCallback);
    dWorldStep(world, step_s);
    dJointGroupEmpty(contacts);
    time += step_s;
    for (int a = 0; a < 2; ++a) {
      measureJoints(a);
    }
    // Stems break under a sustained pull above the scene's limit; seals give way likewise.
    for (std::size_t i = 0; i < apples.size(); ++i) {
      AppleBody& apple = apples[i];
      if (apple.stem != nullptr) {
        const double force = vec(apple.stem_feedback.f1).norm();
        apple.stem_overload = force > scene.stem_break_force_n ? apple.stem_overload + 1 : 0;
        if (apple.stem_overload >= kOverloadSteps) {
          if (apple.held_by < 0) {
            truth.apple_losses.push_back({time, static_cast<int>(i), "knocked off its stem", force, std::nullopt, false,
                                          joinNames(loose_touching[static_cast<int>(i)])});
          }
          dJointDestroy(apple.stem);
          apple.stem = nullptr;
          apple.state = apple.held_by >= 0 ? AppleState::kPicked : AppleState::kDropped;
          ++apple_changes;
          if (apple.held_by >= 0) {
            // The load on the seal was the stem's; it is gone with it.
            arms[static_cast<std::size_t>(apple.held_by)].suction_overload = 0;
          }
        }
      }
    }
    for (AppleBody& apple : apples) {
      const bool in_bin = apple.state == AppleState::kDropped && scene.bin.contains(vec(dBodyGetPosition(apple.body)));
      if (in_bin != apple.in_bin) {
        apple.in_bin = in_bin;
        ++apple_changes;
      }
    }
    for (int a = 0; a < 2; ++a) {
      ArmBodies& arm = arms[static_cast<std::size_t>(a)];
      if (arm.suction != nullptr) {
        const double force = vec(arm.suction_feedback.f1).norm();
        arm.suction_overload = force > config.suction_force_limit_n ? arm.suction_overload + 1 : 0;
        if (arm.suction_overload >= kOverloadSteps) {
          if (arm.held_apple) {
            const AppleBody& held = apples[static_cast<std::size_t>(*arm.held_apple)];
            truth.apple_losses.push_back({time, *arm.held_apple, "seal gave way", force,
                                          kArmRoles[static_cast<std::size_t>(a)], held.stem != nullptr,
                                          joinNames(held_touching[static_cast<std::size_t>(a)])});
          }
          releaseArm(a);
        }
      }
    }
    for (const ContactPair& pair : touching) {
      if (episodes.touch(pair, time)) {
        truth.collisions.push_back({time, kArmRoles[static_cast<std::size_t>(pair.arm)],
                                    model.links()[static_cast<std::size_t>(pair.link)].name, pair.other});
        ++truth.collision_count[static_cast<std::size_t>(pair.arm)];
      }
    }
  }

  void releaseArm(int a) {
    ArmBodies& arm = arms[static_cast<std::size_t>(a)];
    if (arm.suction == nullptr || !arm.held_apple) {
      return;
    }
    dJointDestroy(arm.suction);
    arm.suction = nullptr;
    arm.suction_overload = 0;
    AppleBody& apple = apples[static_cast<std::size_t>(*arm.held_apple)];
    apple.held_by = -1;
    apple.state = apple.stem != nullptr ? AppleState::kHanging : AppleState::kDropped;
    ++apple_changes;
    arm.held_apple.reset();
  }

  GraspResult graspWith(int a) {
    ArmBodies& arm = arms[static_cast<std::size_t>(a)];
    GraspResult result;
    if (arm.held_apple) {
      result.status = GraspStatus::kAlreadyHolding;
      result.apple_id = *arm.held_apple;
      return result;
    }
    const Eigen::Isometry3d tcp = linkPose(a, tcp_link);
    const Eigen::Vector3d cup_axis = tcp.linear().col(2);
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < apples.size(); ++i) {
      if (apples[i].held_by >= 0) {
        continue;
      }
      const Eigen::Vector3d centre = vec(dBodyGetPosition(apples[i].body));
      const Eigen::Vector3d to_centre = centre - tcp.translation();
      const double distance = std::abs(to_centre.norm() - tree.apples[i].radius_m);
      if (distance < best) {
        best = distance;
        result.apple_id = static_cast<int>(i);
        result.distance_m = distance;
        result.angle_rad = std::acos(std::clamp(cup_axis.dot(to_centre.normalized()), -1.0, 1.0));
      }
    }
    if (result.apple_id < 0 || result.distance_m > config.grasp_distance_tolerance_m) {
      result.status = GraspStatus::kNoAppleInTolerance;
      return result;
    }
    if (result.angle_rad > config.grasp_angle_tolerance_rad) {
      result.status = GraspStatus::kMisaligned;
      return result;
    }
    AppleBody& apple = apples[static_cast<std::size_t>(result.apple_id)];
    const int wrist_group = arm.group[static_cast<std::size_t>(tcp_link)];
    arm.suction = dJointCreateFixed(world, nullptr);
    dJointAttach(arm.suction, apple.body, arm.body[static_cast<std::size_t>(wrist_group)]);
    dJointSetFixed(arm.suction);
    dJointSetFeedback(arm.suction, &arm.suction_feedback);
    arm.held_apple = result.apple_id;
    apple.held_by = a;
    apple.state = apple.stem != nullptr ? AppleState::kGrasped : AppleState::kPicked;
    ++apple_changes;
    result.status = GraspStatus::kGrasped;
    return result;
  }

  [[nodiscard]] GroundTruth snapshot() const {
    GroundTruth out;
    out.time_s = time;
    out.collision_count = truth.collision_count;
    out.collisions = truth.collisions;
    out.apple_losses = truth.apple_losses;
    out.apples.resize(apples.size());
    for (std::size_t i = 0; i < apples.size(); ++i) {
      AppleTruth& t = out.apples[i];
      t.id = static_cast<int>(i);
      t.position = vec(dBodyGetPosition(apples[i].body));
      t.diameter_m = 2.0 * tree.apples[i].radius_m;
      t.state = apples[i].state;
      t.reachable_by_grasp_arm = apples[i].reach.reachable;
      t.grasp_reach = apples[i].reach;
      t.in_bin = apples[i].in_bin;
    }
    return out;
  }
};

SimWorld::SimWorld(const SceneDescription& scene, const core::RobotModel& model, SimWorldConfig config,
                   core::D435CameraModel camera)
    : impl_(std::make_unique<Impl>(scene, model, config, std::move(camera))) {}

SimWorld::~SimWorld() = default;

void SimWorld::step(double dt_s) {
  if (!std::isfinite(dt_s) || dt_s < 0.0) {
    throw std::invalid_argument("SimWorld::step: dt is " + std::to_string(dt_s) + " s; it must be >= 0");
  }
  impl_->carry_s += dt_s;
  const auto steps = static_cast<long>(std::floor(impl_->carry_s / impl_->step_s + 1e-9));
  for (long i = 0; i < steps; ++i) {
    impl_->physicsStep();
  }
  impl_->carry_s = std::max(0.0, impl_->carry_s - static_cast<double>(steps) * impl_->step_s);
}

double SimWorld::time() const { return impl_->time; }
double SimWorld::physicsStep() const { return impl_->step_s; }

void SimWorld::setJointTargets(ArmRole arm, const core::JointVector6& q, const core::JointVector6& velocity) {
  const int a = arm == ArmRole::kGrasp ? 0 : 1;
  impl_->checkTargets(a, q, "SimWorld::setJointTargets");
  if (!velocity.allFinite()) {
    throw std::invalid_argument("SimWorld::setJointTargets: the " + std::string(armRoleName(arm)) +
                                " arm's target velocity is not finite");
  }
  impl_->arms[static_cast<std::size_t>(a)].state.target = q;
  impl_->arms[static_cast<std::size_t>(a)].state.target_velocity = velocity;
}

JointState SimWorld::jointState(ArmRole arm) const {
  return impl_->arms[arm == ArmRole::kGrasp ? 0U : 1U].state;
}

Eigen::Isometry3d SimWorld::tcpPose(ArmRole arm) const {
  return impl_->linkPose(arm == ArmRole::kGrasp ? 0 : 1, impl_->tcp_link);
}

GraspResult SimWorld::grasp(ArmRole arm) { return impl_->graspWith(arm == ArmRole::kGrasp ? 0 : 1); }

void SimWorld::release(ArmRole arm) { impl_->releaseArm(arm == ArmRole::kGrasp ? 0 : 1); }

std::optional<int> SimWorld::heldApple(ArmRole arm) const {
  return impl_->arms[arm == ArmRole::kGrasp ? 0U : 1U].held_apple;
}

void SimWorld::setAppleExternalForce(int apple_id, const Eigen::Vector3d& force_n) {
  if (apple_id < 0 || apple_id >= static_cast<int>(impl_->apples.size()) || !force_n.allFinite()) {
    throw std::invalid_argument("SimWorld::setAppleExternalForce: apple " + std::to_string(apple_id) +
                                " does not exist (ids 0.." + std::to_string(impl_->apples.size()) +
                                " exclusive) or the force is not finite");
  }
  impl_->apples[static_cast<std::size_t>(apple_id)].external_force = force_n;
}

RgbdImage SimWorld::render(ArmRole arm) { return renderCapture(captureFrame(arm)); }

FrameCapture SimWorld::captureFrame(ArmRole arm) {
  Impl& w = *impl_;
  const int a = arm == ArmRole::kGrasp ? 0 : 1;
  FrameCapture capture;
  for (std::size_t i = 0; i < w.apples.size(); ++i) {
    const Apple& apple = w.tree.apples[i];
    appendApple(capture.moving, apple, vec(dBodyGetPosition(w.apples[i].body)), w.apples[i].stem != nullptr);
  }
  for (int other = 0; other < 2; ++other) {
    appendArm(capture.moving, w.model, w.arms[static_cast<std::size_t>(other)].world_T_base,
              Eigen::VectorXd(w.arms[static_cast<std::size_t>(other)].state.position), other);
  }
  capture.arm = arm;
  capture.stamp_s = w.time;
  capture.joint_positions = w.arms[static_cast<std::size_t>(a)].state.position;
  // The camera pose from the joint state, as a driver on the real arm would have it.
  capture.world_T_camera = armCameraPose(w.model, w.arms[static_cast<std::size_t>(a)].world_T_base,
                                         Eigen::VectorXd(capture.joint_positions));
  capture.frame_seed = mix64(w.config.render_seed * 0x100000001B3ULL + (++w.frame_counter));
  return capture;
}

RgbdImage SimWorld::renderCapture(const FrameCapture& capture) { return renderCapture(capture, impl_->renderer); }

RgbdImage SimWorld::renderCapture(const FrameCapture& capture, RgbdRenderer& renderer) const {
  const Impl& w = *impl_;
  RgbdImage image;
  image.arm = capture.arm;
  image.stamp_s = capture.stamp_s;
  image.joint_positions = capture.joint_positions;
  image.world_T_camera = capture.world_T_camera;
  image.frame = renderer.render(w.static_scene, capture.moving, capture.world_T_camera, SensorEffects{},
                                capture.frame_seed);
  return image;
}

GroundTruth SimWorld::groundTruth() const { return impl_->snapshot(); }

namespace {
/// The events of `all` from index `first` on (none when `first` is past the end).
template <typename Event>
std::vector<Event> eventsFrom(const std::vector<Event>& all, std::size_t first) {
  if (first >= all.size()) {
    return {};
  }
  return {all.begin() + static_cast<std::ptrdiff_t>(first), all.end()};
}
}  // namespace

std::vector<CollisionEvent> SimWorld::collisionsSince(std::size_t first) const {
  return eventsFrom(impl_->truth.collisions, first);
}
std::vector<AppleLossEvent> SimWorld::appleLossesSince(std::size_t first) const {
  return eventsFrom(impl_->truth.apple_losses, first);
}
std::uint64_t SimWorld::appleChangeCount() const { return impl_->apple_changes; }

const Tree& SimWorld::tree() const { return impl_->tree; }
const SceneDescription& SimWorld::scene() const { return impl_->scene; }

}  // namespace coharvest::sim
