#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"
#include "coharvest/sim/rgbd_renderer.hpp"
#include "coharvest/sim/scene.hpp"
#include "coharvest/sim/sim_world_collisions.hpp"
#include "coharvest/sim/tree_generator.hpp"

namespace coharvest::sim {

struct SimWorldConfig {
  double physics_rate_hz = 1000.0;  ///< fixed ODE step rate; at least 500 Hz
  /// Position loop of the joint motors: commanded velocity = the trajectory's own velocity +
  /// gain * error, clipped to the URDF velocity limit; the motor torque is clipped to the URDF
  /// effort limit. Without the trajectory's velocity fed forward the joints lagged v / gain
  /// behind it (0.17 rad at 2 rad/s) and every move ended with ~0.2 s of settling.
  double joint_position_gain_per_s = 12.0;
  /// Vacuum cup: the TCP must be within this of the apple surface ...
  double grasp_distance_tolerance_m = 0.012;
  /// ... and the cup axis (tcp z) within this angle of the direction to the apple centre.
  double grasp_angle_tolerance_rad = 0.35;
  /// Pull the cup's seal holds before the apple comes off it (a 40 mm bellows cup at -60 kPa
  /// holds about 75 N; an apple's curved skin seals worse).
  double suction_force_limit_n = 50.0;
  /// Apple flesh density, kg/m^3 (apples float: 0.78-0.86 g/cm^3).
  double apple_density_kg_m3 = 820.0;
  /// Contacts of an arm (or its held apple) with wood: never harder than this (ODE CFM; the
  /// trunk and the thick base of a scaffold branch) ...
  double branch_contact_cfm = 1e-4;
  /// ... and as soft as the branch is there, a cantilever of green wood of this modulus
  /// (WoodCompliance; green temperate hardwoods: about 6-12 GPa, USDA Wood Handbook ch. 5).
  double wood_elastic_modulus_pa = 8e9;
  /// Reachability: the cup must also reach the pre-grasp pose this far back along the approach ...
  double pre_grasp_distance_m = 0.10;
  /// ... and the corridor it comes in along (a cylinder of the cup's radius, from the apple's
  /// skin outward this far) must be free of wood and of other apples.
  double approach_corridor_length_m = 0.30;
  /// An arm-link/body pair's contacts closer together than this in sim time are one collision.
  double collision_quiet_gap_s = 0.25;
  std::uint64_t render_seed = 1;  ///< noise of the rendered frames
};

/// What keeps the Grasp arm from an apple (issue 8: reachable = in its workspace and not enclosed).
enum class ReachBlock {
  kNone,          ///< reachable
  kNoIk,          ///< no approach has an IK solution at the grasp pose within the joint limits
  kNoPreGraspIk,  ///< grasp poses have IK, their pre-grasp poses (further back) do not
  kTrunk,         ///< every approach with IK runs into wood; the first of them into the trunk
  kBranch,        ///< ... into a branch
  kApple,         ///< an approach with IK is blocked by other apples only (picking them frees it)
};

struct GraspReach {
  bool reachable = false;
  /// A grasp pose has IK within the limits: reachability as it was defined before the
  /// pre-grasp and corridor checks (kept to compare the two).
  bool ik_reachable = false;
  ReachBlock blocked_by = ReachBlock::kNone;
  /// kBranch: the branch number (as collisions name it, "branch N"); kApple: the apple's id
  /// (0-based, Tree::apples), -1 otherwise.
  int blocker = -1;
};
/// "reachable", "no IK at the grasp pose", "enclosed by branch 7", "behind apple 12" (apple
/// numbers as the sim's messages and logs count them, from 1).
[[nodiscard]] std::string describeReach(const GraspReach& reach);

/// Per-apple state, as the ground truth reports it.
enum class AppleState {
  kHanging,  ///< on its stem
  kGrasped,  ///< held by a cup, stem not yet broken
  kPicked,   ///< off the stem, carried by a cup
  kDropped,  ///< off the stem and free (released, fallen)
};
[[nodiscard]] std::string_view appleStateName(AppleState state);  ///< "hanging", "grasped", "picked", "dropped"

struct AppleTruth {
  int id = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double diameter_m = 0.0;
  AppleState state = AppleState::kHanging;
  /// A vacuum-cup approach from the Grasp arm's side has IK inside the joint limits at the
  /// grasp and the pre-grasp pose and a corridor free of wood and other apples (computed once,
  /// for the hanging positions): grasp_reach.reachable.
  bool reachable_by_grasp_arm = false;
  GraspReach grasp_reach;
  /// Off its stem, free, and inside the scene's bin (released above it and landed in it).
  bool in_bin = false;
};

/// A link of an arm touching something it should not (wood, ground, the other arm).
struct CollisionEvent {
  double time_s = 0.0;
  ArmRole arm = ArmRole::kGrasp;
  std::string link;
  /// "trunk", "branch N", "ground", "bin", "<arm> arm <link>"; touching an apple is not a collision
  std::string other;
};

/// An apple coming off its stem or off a cup other than by a pick: the events a drop count is
/// made of, for finding out why apples drop.
struct AppleLossEvent {
  double time_s = 0.0;
  int apple_id = 0;  ///< as AppleTruth::id
  /// "knocked off its stem" (the stem broke with no cup on the apple) or "seal gave way" (the
  /// load on a holding cup stayed over the suction limit).
  std::string what;
  double force_n = 0.0;            ///< the load that broke it, N
  std::optional<ArmRole> arm;      ///< the arm whose cup lost it ("seal gave way")
  bool stem_intact = false;        ///< "seal gave way": the apple still hung on its stem
  /// What the apple touched in the step it was lost (wood by name, "apple N", "ground", "bin",
  /// "<role> arm <link>"), comma-separated: for "seal gave way" what the held apple was pressed
  /// against (empty: the load was the stem's or the arm's own acceleration), for "knocked off
  /// its stem" what pushed it off (empty: its own swing).
  std::string pressed_against;
};

struct GroundTruth {
  double time_s = 0.0;
  std::vector<AppleTruth> apples;
  /// Per arm (kArmRoles order): contact episodes begun (CollisionEpisodes), not contacts.
  std::array<int, 2> collision_count{0, 0};
  std::vector<CollisionEvent> collisions;  ///< every counted episode, oldest first
  std::vector<AppleLossEvent> apple_losses;  ///< oldest first
};

struct JointState {
  core::JointVector6 position = core::JointVector6::Zero();  ///< rad, unwrapped
  core::JointVector6 velocity = core::JointVector6::Zero();  ///< rad/s
  core::JointVector6 target = core::JointVector6::Zero();    ///< commanded position, rad
  /// The commanded trajectory's own velocity at `target` (rad/s; zero when holding a position).
  core::JointVector6 target_velocity = core::JointVector6::Zero();
};

/// A wrist camera frame with what a driver publishes alongside it.
struct RgbdImage {
  ArmRole arm = ArmRole::kGrasp;
  double stamp_s = 0.0;                ///< sim time of capture
  core::JointVector6 joint_positions;  ///< the arm's joints at capture
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  RenderedFrame frame;                 ///< bgr8 colour, uint16 mm depth aligned to it, intrinsics, object ids
};

/// Everything a wrist frame depends on, taken from the world at one instant (cheap): it can be
/// rendered later, on another thread, while the world steps on.
struct FrameCapture {
  ArmRole arm = ArmRole::kGrasp;
  double stamp_s = 0.0;
  core::JointVector6 joint_positions = core::JointVector6::Zero();
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  std::vector<RenderPrimitive> moving;  ///< apples and both arms as they were
  std::uint64_t frame_seed = 0;
};

enum class GraspStatus { kGrasped, kNoAppleInTolerance, kMisaligned, kAlreadyHolding };

struct GraspResult {
  GraspStatus status = GraspStatus::kNoAppleInTolerance;
  int apple_id = -1;          ///< the apple grasped, or the nearest one considered
  double distance_m = 0.0;    ///< |TCP - apple surface| of that apple
  double angle_rad = 0.0;     ///< cup axis vs direction to its centre
};

/// The simulated orchard: two UR5 arms built from the URDF as ODE bodies with hinge joints and
/// position-tracking motors, apples hanging on breakable stems, a vacuum cup at each TCP, and
/// the wrist cameras rendered on demand. Pure: no clock, no middleware; a process wrapper
/// steps it and moves frames and commands.
class SimWorld {
 public:
  /// Builds the scene's tree and both arms at their initial joint positions. Throws
  /// std::invalid_argument for an unusable configuration (the message names the field).
  SimWorld(const SceneDescription& scene, const core::RobotModel& model, SimWorldConfig config = {},
           core::D435CameraModel camera = core::D435CameraModel::color640x480());
  ~SimWorld();
  SimWorld(const SimWorld&) = delete;
  SimWorld& operator=(const SimWorld&) = delete;

  /// Advances by `dt_s` (>= 0) in fixed physics steps; a remainder shorter than a step is
  /// carried to the next call.
  void step(double dt_s);
  [[nodiscard]] double time() const;
  [[nodiscard]] double physicsStep() const;

  /// Throws std::invalid_argument naming the joint and its limits when a target is outside them.
  /// `velocity` is the trajectory's velocity at q (fed forward); zero holds q.
  void setJointTargets(ArmRole arm, const core::JointVector6& q,
                       const core::JointVector6& velocity = core::JointVector6::Zero());
  [[nodiscard]] JointState jointState(ArmRole arm) const;
  /// Pose of the arm's TCP (URDF `tcp`) in the world, from the simulated bodies.
  [[nodiscard]] Eigen::Isometry3d tcpPose(ArmRole arm) const;

  /// Switches the arm's vacuum on: takes the apple the cup is on if it is within tolerance.
  [[nodiscard]] GraspResult grasp(ArmRole arm);
  /// Switches the vacuum off; a held apple falls (kDropped).
  void release(ArmRole arm);
  [[nodiscard]] std::optional<int> heldApple(ArmRole arm) const;

  /// Adds a constant external force (N, world frame) on an apple from now on; zero clears it.
  /// For tests and for scripted disturbances (wind, a careless pull).
  void setAppleExternalForce(int apple_id, const Eigen::Vector3d& force_n);

  /// renderCapture(captureFrame(arm)).
  [[nodiscard]] RgbdImage render(ArmRole arm);
  /// The state a frame of `arm`'s camera shows, now.
  [[nodiscard]] FrameCapture captureFrame(ArmRole arm);
  /// Draws a capture. Reads only what never changes after construction, so it may run on
  /// another thread while step() and the rest run here; one renderCapture/render at a time.
  [[nodiscard]] RgbdImage renderCapture(const FrameCapture& capture);
  /// The same with the caller's renderer (same camera model), so that several captures can be
  /// drawn at once, one renderer per thread; reads only the world's static scene.
  [[nodiscard]] RgbdImage renderCapture(const FrameCapture& capture, RgbdRenderer& renderer) const;
  [[nodiscard]] GroundTruth groundTruth() const;
  /// The counted collisions from index `first` on (GroundTruth::collisions without copying the
  /// apples): a process wrapper logs each once.
  [[nodiscard]] std::vector<CollisionEvent> collisionsSince(std::size_t first) const;
  /// GroundTruth::apple_losses from index `first` on.
  [[nodiscard]] std::vector<AppleLossEvent> appleLossesSince(std::size_t first) const;
  /// +1 whenever an apple changes state or lands in (or leaves) the bin: a cheap way for a
  /// process wrapper to publish the ground truth on every change.
  [[nodiscard]] std::uint64_t appleChangeCount() const;
  [[nodiscard]] const Tree& tree() const;
  [[nodiscard]] const SceneDescription& scene() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace coharvest::sim
