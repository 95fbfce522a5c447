#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Geometry>

#include "coharvest/core/robot_model.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"

namespace coharvest::planning {

/// An oriented box obstacle in the world frame.
struct ObstacleBox {
  Eigen::Isometry3d world_T_box = Eigen::Isometry3d::Identity();  ///< box centre and axes
  Eigen::Vector3d size = Eigen::Vector3d::Zero();                 ///< full extents (m)
  std::string name{};  ///< as a refusal names it; empty: "box <index>"
};

struct ObstacleSphere {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< world frame (m)
  double radius = 0.0;                               ///< m
  std::string name{};  ///< as a refusal names it; empty: "sphere <index>"
};

/// What the arm must not touch, as plain values. The measured points (e.g. the arms' depth
/// frames back-projected to the world) become an occupancy octree (octomap, checked by FCL):
/// every leaf holding a point is occupied, everything else is treated as free, so the caller
/// decides what "unknown" means by what it passes in.
struct WorldObstacles {
  std::vector<ObstacleBox> boxes;
  std::vector<ObstacleSphere> spheres;
  std::vector<Eigen::Vector3d> occupied_points;  ///< world frame (m)
  double octree_resolution_m = 0.02;             ///< leaf size of the occupancy octree
  /// What the occupied points are, as a refusal names them ("link X touches <this>"), e.g.
  /// "the tree (wood map, 812 voxels)". Empty: "an occupied octree leaf".
  std::string occupied_points_name;
  bool ground_plane = true;
  double ground_height_m = 0.0;  ///< the ground is z <= ground_height_m in the world frame
};

struct CollisionCheckConfig {
  /// Every link shape is inflated by this much (m). It also covers what a dense motion check
  /// can miss between two samples: see max_step_displacement_m.
  double link_padding_m = 0.01;
  /// The smaller inflation of the arm's own links when checked against each other (m; the
  /// smaller of this and link_padding_m is used). The arm's links are known exactly, unlike
  /// the world: in this UR5 model the wrist-2 housing clears the forearm tube by 7.5 mm at
  /// every wrist-1 angle (wrist 1 turns freely on the real arm), and padding both by
  /// link_padding_m made 44% of the (wrist 1, wrist 2) angles self-collisions, the shipped
  /// Grasp-arm start pose among them; at 3 mm 14% remain, with the wrist-3 end turned back
  /// onto the forearm. The price: a self-contact shallower than the step between two checked
  /// states can be missed.
  double self_collision_padding_m = 0.003;
  /// A straight joint move is checked at steps of at most this many radians per joint...
  double max_joint_step_rad = 0.01;
  /// ...and at most this far (m) moved by any point of the arm between two checked states,
  /// bounded from the joints' lever arms. Keep it <= link_padding_m so that a gap between two
  /// samples cannot hide a collision of the unpadded arm.
  double max_step_displacement_m = 0.01;

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
};

/// Why a configuration is or is not valid, cheapest test first.
enum class StateValidity : std::uint8_t {
  kValid,
  kInvalidVector,     ///< wrong size or not finite
  kOutsideLimits,     ///< a joint is outside the model's limits
  kSelfCollision,     ///< two non-adjacent links of the arm touch
  kGroundCollision,   ///< a moving link reaches into the ground
  kObstacleCollision, ///< a link touches a box, a sphere or an occupied octree leaf
  kOtherArmCollision, ///< a link touches the other arm at one of its given configurations
};
[[nodiscard]] std::string_view toString(StateValidity validity);

/// What touched what, for a refusal a person can act on (see ArmCollisionChecker::explain).
struct CollisionDetail {
  StateValidity validity = StateValidity::kValid;
  std::string link;  ///< this arm's link; empty for kValid, kInvalidVector and kOutsideLimits
  /// What `link` touched: another link of this arm, "the ground", "box N", "sphere N", "an
  /// occupied octree leaf", or the other arm's link; for kOutsideLimits the joint's name.
  std::string other;
  /// kOtherArmCollision: which of the other arm's configurations (in the order given to
  /// setOtherArm; for a trajectory, 0 is the current one and the samples follow in time).
  int other_configuration = -1;
  /// kObstacleCollision: where (world frame) FCL found the contact, when it reported one.
  std::optional<Eigen::Vector3d> contact_world;
  /// One sentence, e.g. "collision with the other arm: wrist_3_link touches the other arm's
  /// forearm_link (its configuration 0)".
  [[nodiscard]] std::string describe() const;
};

struct MotionCheck {
  bool valid = false;
  StateValidity first_failure = StateValidity::kValid;  ///< kValid when valid
  double failure_fraction = 0.0;  ///< where along the move (0..1) the first failure is
  int checked_states = 0;
};

struct JointTrajectory;

/// A sphere the arm carries, fixed to one of its links: the apple in the cup.
struct CarriedSphere {
  std::string link;                                  ///< the link it is fixed to, e.g. "tcp"
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< in that link's frame (m)
  double radius = 0.0;                               ///< m, > 0
  std::string name = "the carried object";          ///< as a refusal names it
};

/// FCL collision checking of one arm (its links' collision shapes from the RobotModel, posed
/// by forward kinematics) against the ground, boxes, spheres, an occupancy octree and the
/// other arm. Pairs of links that cannot move relative to each other, or are connected by
/// one joint, are not checked against each other (their approximating shapes overlap at the
/// joint by construction), nor are pairs that already touch at q = 0 (the same reason, one
/// link further). check() keeps no state between calls (it poses the shapes afresh each
/// time), so one checker serves every query of a planning scene.
class ArmCollisionChecker {
 public:
  /// `world_T_root`: where the model's root link is in the world. Throws
  /// std::invalid_argument for an invalid config or obstacle (negative sizes, zero octree
  /// resolution).
  ArmCollisionChecker(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                      const WorldObstacles& obstacles, CollisionCheckConfig config = {});
  ~ArmCollisionChecker();
  ArmCollisionChecker(ArmCollisionChecker&&) noexcept;
  ArmCollisionChecker& operator=(ArmCollisionChecker&&) noexcept;

  /// The other arm, at each of `configurations` (its current one, and the states along its
  /// planned trajectory): a configuration of this arm is valid only when it is clear of the
  /// other arm at all of them, which holds whatever the two arms' timing. Replaces any
  /// previous other arm. Throws std::invalid_argument for a bad joint vector.
  void setOtherArm(const core::RobotModel& other_model, const Eigen::Isometry3d& world_T_other_root,
                   const std::vector<Eigen::VectorXd>& configurations);
  /// The other arm at `current` and along its `planned` trajectory (which may be empty),
  /// checked conservatively against ALL of it, not at matching times: neither arm's planner
  /// knows when the other's move will start, and a motion clear of the other arm's whole sweep
  /// stays clear however late either arm is. The trajectory is sampled so that no point of the
  /// other arm moves more than config().max_step_displacement_m (nor a joint more than
  /// max_joint_step_rad) between two samples, and every sample's shapes are inflated by that
  /// distance, so the samples cover the continuous sweep. Replaces any previous other arm.
  /// Throws std::invalid_argument for a bad joint vector.
  void setOtherArm(const core::RobotModel& other_model, const Eigen::Isometry3d& world_T_other_root,
                   const Eigen::VectorXd& current, const JointTrajectory& planned);
  void clearOtherArm();
  /// Replaces every obstacle given at construction (boxes, spheres, occupied points, ground)
  /// with `obstacles`; the other arm is kept. Builds the octree afresh (cost grows with the
  /// points: call it when they changed, not before every query). Throws std::invalid_argument
  /// for an invalid obstacle, leaving the previous obstacles in place.
  void setObstacles(const WorldObstacles& obstacles);
  /// Checks `carried` (nullopt: nothing) as part of the arm from now on: against the ground,
  /// the obstacles and the other arm (not the arm's own links, see setCarried's body);
  /// motions are sampled densely enough for its extra reach. Throws std::invalid_argument for
  /// an unknown link or a radius that is not positive, leaving the previous one in place.
  void setCarried(const std::optional<CarriedSphere>& carried);
  /// Number of the other arm's configurations checked against (0 without an other arm).
  [[nodiscard]] int otherArmConfigurations() const;

  [[nodiscard]] const core::RobotModel& model() const;
  [[nodiscard]] const Eigen::Isometry3d& worldTRoot() const;
  [[nodiscard]] const CollisionCheckConfig& config() const;
  /// Pairs of link indices checked for self-collision.
  [[nodiscard]] const std::vector<std::pair<int, int>>& selfCollisionPairs() const;

  [[nodiscard]] StateValidity check(const Eigen::VectorXd& q) const;
  /// The same verdict as check(q), with the first contact found named (slower: use it for
  /// the reason of a refusal, not inside a planner).
  [[nodiscard]] CollisionDetail explain(const Eigen::VectorXd& q) const;
  /// Number of states a straight move a -> b is checked at (both ends included) with
  /// `density` (in (0, 1000]) times the configured density.
  [[nodiscard]] int motionStates(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double density = 1.0) const;
  /// Checks the straight joint-space move a -> b at motionStates(a, b, density) states.
  [[nodiscard]] MotionCheck checkMotion(const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                                        double density = 1.0) const;
  /// The verdict of checkMotion(a, b, density).valid, found sooner when the move collides: the
  /// ends, then the states halfway between those checked so far (a wall across the move is met
  /// after a few checks, not after every state before it). It does not say where the move
  /// fails: for searches, which try thousands of moves and only keep the free ones.
  [[nodiscard]] bool motionIsFree(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double density = 1.0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One rest-to-rest straight joint move with a trapezoidal speed profile shared by all joints
/// (so the arm stays on the checked straight segment).
struct TrajectorySegment {
  core::JointVector6 from = core::JointVector6::Zero();
  core::JointVector6 to = core::JointVector6::Zero();
  double start_time_s = 0.0;
  double duration_s = 0.0;
  double accel_time_s = 0.0;  ///< time spent accelerating (and, symmetrically, braking)
  /// Segments timed as one move (timeAsOneMove) share one trapezoid over their joint progress
  /// sigma in [0, 1], of which this segment covers [sigma_from, sigma_to]; the arm passes its
  /// ends without stopping; the group starts with the trajectory. group_duration_s = 0: the
  /// segment is its own rest-to-rest move.
  double group_duration_s = 0.0;
  double group_accel_time_s = 0.0;
  double sigma_from = 0.0;
  double sigma_to = 1.0;
};

struct JointTrajectorySample {
  core::JointVector6 position = core::JointVector6::Zero();      ///< rad
  core::JointVector6 velocity = core::JointVector6::Zero();      ///< rad/s
  core::JointVector6 acceleration = core::JointVector6::Zero();  ///< rad/s^2
};

struct JointTrajectory {
  std::vector<TrajectorySegment> segments;
  [[nodiscard]] double duration() const;
  /// State at time t (clamped to [0, duration()]). Throws std::logic_error when empty.
  [[nodiscard]] JointTrajectorySample sample(double t) const;
};

/// Times a joint path as rest-to-rest trapezoidal moves between its waypoints: each joint
/// within `velocity_limits` and `acceleration_limit`, all joints synchronised so that each
/// segment is the straight joint-space move that was collision-checked. Stopping at every
/// waypoint is slower than blending but never leaves the validated segments. Throws
/// std::invalid_argument for non-positive limits.
[[nodiscard]] JointTrajectory timeParameterize(const std::vector<core::JointVector6>& path,
                                               const core::JointVector6& velocity_limits,
                                               double acceleration_limit);

/// Times a joint path as one move: a single trapezoid over the whole path, the arm passing
/// every inner waypoint at speed, each segment still the straight joint move between its ends
/// (the path checked is the path driven). Each segment's share of the progress is the time its
/// slowest joint needs at full speed, so that every joint keeps within `velocity_limits` on
/// every segment at the cruise; the acceleration is the least any segment allows. Meant for
/// paths whose segments nearly line up (IK points along a Cartesian line): at an inner
/// waypoint the joint velocities change direction at once, by as much as the segments turn.
/// A path of one segment is timed as timeParameterize times it. Throws std::invalid_argument
/// for non-positive limits.
[[nodiscard]] JointTrajectory timeAsOneMove(const std::vector<core::JointVector6>& path,
                                            const core::JointVector6& velocity_limits, double acceleration_limit);

/// Multiplies every time of `trajectory` by `factor` (>= 1 slows it), segments and groups alike.
void stretchTrajectory(JointTrajectory& trajectory, double factor);

struct JointSpacePlannerConfig {
  CollisionCheckConfig collision;
  /// The frame the move's target pose is given for (IK tip), e.g. the cup lip.
  std::string tip_frame = "tcp";
  /// The controller's Base frame, the IK reference (see core::UrInverseKinematics).
  std::string ik_base_frame = "base";
  /// rad/s^2 on every joint. Universal Robots publish no joint acceleration limit for the
  /// UR5 (CB3) in the datasheet or the ROS description this URDF comes from; 3 rad/s^2 is a
  /// conservative default chosen here, not a UR figure. The shipped arm configs use 5 rad/s^2,
  /// the figure Universal Robots' ur_moveit_config (joint_limits.yaml) gives every joint.
  double acceleration_limit = 3.0;
  /// Fraction (0, 1] of the URDF velocity limits that the trajectory uses.
  double velocity_scale = 1.0;
  /// RRT-Connect extension step (rad, Euclidean in joint space).
  double rrt_range_rad = 0.5;
  /// RRT-Connect iterations before giving up: a count, not a time, so that an answer does not
  /// depend on how loaded the machine is.
  std::uint32_t max_iterations = 20000;
  /// (0, 1]: RRT-Connect's search and the shortcutting check moves at this share of the
  /// collision config's density; the path they return is then checked at the full density, and
  /// searched for again at the full density when that check refuses it. Moves are checked at
  /// link_padding_m steps (4 mm in the shipped configs), so that no gap between samples hides a
  /// collision; a search tries thousands of moves and keeps a handful, and on orchard_row its
  /// dense checks took 40-70 s for one move around mapped wood (20 mm voxels, which a 16 mm step
  /// does not jump). 1: every check dense, as before.
  double search_density = 0.25;
  /// After the greedy vertex shortcuts, at most this many partial shortcuts are asked about
  /// (internal::shortcutPartially): a detour's every vertex is a stop, so on orchard_row its
  /// moves took 5-14 s where the arm travels a metre. 0: none.
  int partial_shortcut_checks = 24;

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
};

enum class MoveStatus : std::uint8_t {
  kPlanned,
  kStartInvalid,    ///< the current configuration is itself invalid
  kNoIkSolution,    ///< the target pose has no IK solution within the joint limits
  kGoalInvalid,     ///< every IK solution (or the given goal) collides
  kNoPathFound,     ///< RRT-Connect found nothing within max_iterations
  kValidationFailed, ///< the final path failed the dense re-check (never returned)
  kCancelled         ///< the owner's cancellation (a STOP, a newer command) ended the search
};

/// How far a move may stray from the straight joint move.
enum class PathSearch : std::uint8_t {
  kStraightOrRrt,  ///< the straight move when free, else RRT-Connect
  /// Only the straight move (kNoPathFound when it collides): for moves that must keep to
  /// space the arm has seen, where a detour could pass through wood no camera has looked at.
  kStraightOnly
};
[[nodiscard]] std::string_view toString(MoveStatus status);

struct MoveResult {
  MoveStatus status = MoveStatus::kNoPathFound;
  std::string reason;  ///< empty when planned
  bool direct = false; ///< the straight joint move was free, no RRT-Connect was needed
  /// Waypoints, start and goal included; empty unless planned.
  std::vector<core::JointVector6> path;
  JointTrajectory trajectory;
  std::uint32_t iterations = 0;  ///< RRT-Connect iterations used
  [[nodiscard]] bool planned() const { return status == MoveStatus::kPlanned; }
};

/// Collision-checked joint-space moves for one UR arm: IK at the target (nearest solution to
/// the current configuration first), the straight joint move when it is free, else OMPL's
/// RRT-Connect (J. J. Kuffner and S. M. LaValle, ICRA 2000) in joint space within the joint
/// limits; then greedy shortcutting, a dense re-check, and trapezoidal timing. A move that
/// cannot be validated is refused with the reason, never returned.
class JointSpacePlanner {
 public:
  /// Throws InputError when the model is not a UR arm or lacks the frames, and
  /// std::invalid_argument for an invalid config.
  explicit JointSpacePlanner(const core::RobotModel& model, JointSpacePlannerConfig config = {});

  [[nodiscard]] const JointSpacePlannerConfig& config() const { return config_; }
  [[nodiscard]] const core::UrInverseKinematics& ik() const { return ik_; }

  /// Asked during RRT-Connect searches; true ends the search with MoveStatus::kCancelled. The
  /// arm's control thread sets it to its abort flag so that a STOP interrupts planning too.
  void setCancellation(std::function<bool()> cancelled) { cancelled_ = std::move(cancelled); }

  /// Move to `world_T_tip` (pose of the tip frame in the world), the arm standing where the
  /// checker places it. Deterministic for a given seed. `max_iterations` > 0 caps RRT-Connect's
  /// budget below the config's for this move (a move of a few centimetres that needs thousands
  /// of iterations is better refused early); 0: the config's.
  [[nodiscard]] MoveResult planToPose(const ArmCollisionChecker& checker, const core::JointVector6& start,
                                      const Eigen::Isometry3d& world_T_tip, std::uint32_t seed = 1,
                                      PathSearch search = PathSearch::kStraightOrRrt, std::uint32_t max_iterations = 0) const;
  /// The tip carried along the straight line from where `start` puts it to `world_T_tip`'s
  /// position (orientation as `world_T_tip`), through IK solutions every `step_m`, each nearest
  /// the one before and reached by a checked straight joint move: `start` first, then as many
  /// points as are free in a row (only `start` when the first is not). Over centimetres the
  /// straight joint move between the ends bows off the line; these steps keep to it.
  [[nodiscard]] std::vector<core::JointVector6> alongLine(const ArmCollisionChecker& checker, const core::JointVector6& start,
                                                          const Eigen::Isometry3d& world_T_tip, double step_m) const;
  /// Move to a joint configuration (`max_iterations` as for planToPose).
  [[nodiscard]] MoveResult planToJoints(const ArmCollisionChecker& checker, const core::JointVector6& start,
                                        const core::JointVector6& goal, std::uint32_t seed = 1,
                                        PathSearch search = PathSearch::kStraightOrRrt, std::uint32_t max_iterations = 0) const;

 private:
  core::RobotModel model_;
  JointSpacePlannerConfig config_;
  core::UrInverseKinematics ik_;
  Eigen::Isometry3d root_T_ik_base_;
  core::JointVector6 velocity_limits_;
  std::function<bool()> cancelled_;
};

}  // namespace coharvest::planning
