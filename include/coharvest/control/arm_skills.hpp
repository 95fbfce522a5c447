#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "coharvest/control/arm_config.hpp"
#include "coharvest/control/arm_driver.hpp"
#include "coharvest/control/frame_perception.hpp"
#include "coharvest/control/wood_map.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/planning/heuristic_positioning.hpp"
#include "coharvest/planning/joint_space_planner.hpp"

namespace coharvest::control {

enum class SkillKind : std::uint8_t { kScan, kMoveAlong, kApproachAndGrasp, kVerifyEmpty, kPlace, kRetreat, kStop };
[[nodiscard]] const char* toString(SkillKind kind);

/// A command as the skills see it (the process turns ArmCommand messages into these).
struct ArmTask {
  std::uint64_t id = 0;
  SkillKind kind = SkillKind::kStop;
  std::vector<Eigen::Vector3d> waypoints;  ///< kMoveAlong: TCP positions, world
  std::optional<Eigen::Vector3d> target;   ///< the apple centre, world (kMoveAlong: what to look at)
  double target_diameter_m = 0.0;
};

/// The Search arm's PathRequest: connect blue node `apple_node_id` to one of the green nodes.
struct ConnectTask {
  std::uint64_t id = 0;  ///< request_id == the coordinator's command id
  std::uint64_t apple_node_id = 0;
  Eigen::Vector3d apple_position = Eigen::Vector3d::Zero();
  std::vector<std::uint64_t> green_ids;
  std::vector<Eigen::Vector3d> green_positions;
};

enum class SkillResult : std::uint8_t { kSucceeded, kFailed, kAborted };
[[nodiscard]] const char* toString(SkillResult result);

/// How a command ended (ArmStatus fields).
struct SkillOutcome {
  SkillResult result = SkillResult::kFailed;
  std::string reason;  ///< why it failed or was aborted; a short summary when it succeeded
  bool target_absent = false;
  std::optional<Eigen::Vector3d> reached_location;  ///< TCP, world
  bool holding_apple = false;
  [[nodiscard]] bool succeeded() const { return result == SkillResult::kSucceeded; }
};

/// Observations of one frame, for rt/<arm>/observations.
struct ViewpointObservation {
  PerceivedFrame frame;
  bool at_viewpoint = false;
  Eigen::Vector3d viewpoint_position = Eigen::Vector3d::Zero();  ///< TCP, world
  /// Partly hidden apples taken out of `frame` (detector.publish_occluded_pinhole false).
  int occluded_left_out = 0;
  /// Apples taken out of `frame` that lie in or on a fixed box (the harvest bin: apples already
  /// picked) or on the ground (fallen): none hangs on the tree.
  int off_tree_left_out = 0;
};

/// What a ConnectTask produced, for rt/search/path_proposal.
struct PathProposalResult {
  bool found = false;
  std::uint64_t start_node_id = 0;
  std::vector<Eigen::Vector3d> waypoints_world;  ///< from the green node towards the apple
  std::string reason;
};

/// One place the scan looks at (ArmConfig::scan_views), with the poses that see it.
struct ScanView {
  Eigen::Vector3d target = Eigen::Vector3d::Zero();                ///< world
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();  ///< camera_color_optical_frame
  Eigen::Isometry3d world_T_tcp = Eigen::Isometry3d::Identity();     ///< what the IK is asked for
};

/// The camera pose that looks at `target` from `views.standoff_m` away along `views.look_from`:
/// the optical axis (z) through the target, image down (y) towards world -z, so image up is
/// world +z as far as the view direction allows. `views.look_from` must be unit and not vertical
/// (the loader ensures both).
[[nodiscard]] Eigen::Isometry3d scanCameraPose(const Eigen::Vector3d& target, const ScanViewSettings& views);

/// The views of `views` in the order the scan visits them, each with its camera pose and the TCP
/// pose that puts the camera there (`tcp_T_camera`: the camera's mount on the tool). A grid
/// (views.grid_counts) is swept as a serpentine: the corner whose TCP is nearest `tcp_now` first,
/// then along the rows that make the shortest TCP path; an explicit list goes nearest-neighbour
/// first from `tcp_now`. Either keeps the motion between views short.
[[nodiscard]] std::vector<ScanView> orderScanViews(const ScanViewSettings& views, const Eigen::Isometry3d& tcp_T_camera,
                                                   const Eigen::Vector3d& tcp_now);

/// `posture` with each joint from 1 on turned by whole turns to the angle nearest the same joint
/// of `from`, within the model's limits (joint 0 as given): the same posture, reached without a
/// joint going the long way round (a wrist turning 2 pi made a PLACE fold 3.3 s).
[[nodiscard]] core::JointVector6 sameTurnsAs(const core::JointVector6& posture, const core::JointVector6& from,
                                             const core::RobotModel& model);

/// `world_T_tcp` moved to `drop_world` and turned about the base's vertical axis as far as the
/// shoulder pan turns to get there: the tool as the pan alone would carry it, so that the turn to
/// the bin leaves the wrists where the fold put them (kept in the world instead, they turned back
/// as far as the pan turned, and more where the cup was tilted).
[[nodiscard]] Eigen::Isometry3d turnedWithThePan(const Eigen::Isometry3d& world_T_tcp, const Eigen::Vector3d& drop_world,
                                                 const Eigen::Isometry3d& world_T_base);

/// The postures PLACE may fold into from `from`, in the order tried: `fold_q` at `from`'s
/// shoulder pan with every joint the short way round (sameTurnsAs); the same with wrist 1, wrist
/// 2, then both turned the long way round (within the limits); `fold_q` as configured; then all
/// of those with the upper arm leaned by each of `leans` in turn (rad: shoulder lift +lean,
/// elbow -lean, so forearm and tool keep their direction; ArmConfig::place_fold_leans), where
/// the limits allow. Each is one straight joint move away; duplicates are left out.
[[nodiscard]] std::vector<core::JointVector6> foldPostures(const core::JointVector6& fold_q, const core::JointVector6& from,
                                                           const core::RobotModel& model,
                                                           const std::vector<double>& leans = {});

/// The cores (`share` of their radius) of the apples beside an approach's target: those `frame`
/// places by depth, less `target` (nullptr when hidden) and any second box on it, plus each of
/// `earlier` that no apple of `frame` is within its radius of and that does not lie within the
/// target's radius: from the pre-grasp pose, 25 cm from the fruit, the camera sees a few of the
/// apples its first look saw round the target, and the ones it no longer sees still hang there
/// (orchard_row seed 12: four neighbours knocked off by the gripper on contact moves planned
/// with one core of the first look's seven).
[[nodiscard]] std::vector<planning::ObstacleSphere> neighbourCores(const std::vector<planning::ObstacleSphere>& earlier,
                                                                   const PerceivedFrame& frame, const LocatedApple* target,
                                                                   double share);

/// The command executors of one arm, written against ArmDriver and plain values. One command
/// runs at a time (the control thread's); requestAbort() may be called from any thread and makes
/// the running command stop the arm and end kAborted.
///
/// Every motion is a joint-space move checked by ArmCollisionChecker (ground, self) through
/// JointSpacePlanner, time-parameterized within the URDF limits; a move that cannot be checked
/// fails with the reason and sends nothing.
/// An apple the coordinator's graph holds (world frame, m).
struct KnownApple {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double diameter_m = 0.0;
};

class ArmSkills {
 public:
  using ObservationSink = std::function<void(const ViewpointObservation&)>;
  /// Takes a picture by name (no extension), e.g. to write it into the run's report.
  using PictureSink = std::function<void(const std::string& name, const cv::Mat& picture)>;

  /// Throws core::InputError when the model is not a UR arm.
  ArmSkills(ArmDriver& driver, PerceptionSource& perception, const core::RobotModel& model, const ArmConfig& config,
            const core::CameraIntrinsics& intrinsics, ObservationSink sink);

  [[nodiscard]] SkillOutcome run(const ArmTask& task);
  [[nodiscard]] SkillOutcome scan(const ArmTask& task);
  [[nodiscard]] SkillOutcome moveAlong(const ArmTask& task);
  [[nodiscard]] SkillOutcome approachAndGrasp(const ArmTask& task);
  [[nodiscard]] SkillOutcome verifyEmpty(const ArmTask& task);
  [[nodiscard]] SkillOutcome place(const ArmTask& task);
  [[nodiscard]] SkillOutcome retreat(const ArmTask& task);
  /// Search arm: Heuristic Positioning -> move -> still frame -> In-Image RRT-Connect.
  [[nodiscard]] SkillOutcome connect(const ConnectTask& task, PathProposalResult& proposal);

  /// connect() hands each In-Image RRT-Connect attempt to `sink` as a picture of the frame it
  /// planned on (drawInImageAttempt), named connect_<request id>_<candidate>. None by default.
  void setConnectPictureSink(PictureSink sink) { connect_pictures_ = std::move(sink); }

  /// Any thread: the apples the coordinator's graph holds now (grasp.known_apple_share); the
  /// next motion planned takes them. Entries with a non-finite centre or a diameter that is not
  /// positive are left out.
  void setKnownApples(std::vector<KnownApple> apples);

  /// Any thread: the running command stops the arm and ends kAborted. Sticky until clearAbort().
  void requestAbort() { abort_.store(true); }
  void clearAbort() { abort_.store(false); }
  /// The control thread, after run()/connect(): each motion of the last command as
  /// "what planned/took s" (driver clock), for the log that sizes the coordinator's timeouts.
  [[nodiscard]] const std::string& motionTimings() const { return timings_; }
  [[nodiscard]] bool abortRequested() const { return abort_.load(); }
  /// The control thread, after run()/connect(): each escape from an invalid start the last
  /// command made ("from <contact> via <escape>"), empty when none.
  [[nodiscard]] const std::string& recoveries() const { return recoveries_; }

  /// The TCP now (world), from the driver's joints.
  [[nodiscard]] std::optional<Eigen::Vector3d> tcpNow() const;
  [[nodiscard]] const CameraPoseModel& poses() const { return poses_; }
  /// The tree's wood seen so far (ArmConfig::wood_map); null when the map is off.
  [[nodiscard]] const WoodMap* woodMap() const { return wood_map_ ? &*wood_map_ : nullptr; }
  /// Voxel centres (world) that the links felt as wood where no camera saw any: what lay just
  /// ahead of them where a move stopped short (stallContact). Obstacles of every later plan
  /// with the wood map, except where the arm stands. Empty when the wood map is off.
  [[nodiscard]] const std::vector<Eigen::Vector3d>& feltWood() const { return felt_; }
  /// The camera's mount: camera_color_optical_frame in the tcp frame (from the URDF).
  [[nodiscard]] const Eigen::Isometry3d& tcpTCamera() const { return tcp_T_camera_; }
  /// TCP pose at `position` whose z (the cup axis, the camera's view direction) points at
  /// `look_at`, rolled to stay nearest `reference`'s orientation.
  [[nodiscard]] static Eigen::Isometry3d lookAtPose(const Eigen::Vector3d& position, const Eigen::Vector3d& look_at,
                                                    const Eigen::Matrix3d& reference);
  /// The ways to pull a sealed apple (centre, radius) off its stem, `length` m: 30 degrees down
  /// from `straight` (away from the wood the apple hangs from), `straight`, then 30 degrees down
  /// and to either side, to either side, up and to either side, and up, in that order
  /// (`straight` first where it points down more), except that those keeping the apple 1 cm
  /// clear of the wood map and of `neighbours` (the apples beside it, whole) come before those
  /// that do not (the rest most clearance first).
  [[nodiscard]] std::vector<Eigen::Vector3d> pullDirections(const Eigen::Vector3d& straight, const Eigen::Vector3d& centre,
                                                            double radius, double length,
                                                            const std::vector<planning::ObstacleSphere>& neighbours = {}) const;
  /// One of pullDirections' pulls, with what it was chosen by: its name in the motion log
  /// ("30 deg down", "straight", "30 deg down-left", ..., "30 deg up") and the clearance
  /// the apple keeps along it from the mapped wood and the neighbours (m; infinite where nothing
  /// it comes nearer to is known).
  struct Pull {
    Eigen::Vector3d direction = Eigen::Vector3d::Zero();
    std::string name;
    double clearance_m = 0.0;
  };
  /// pullDirections' pulls in its order, with their names and clearances.
  [[nodiscard]] std::vector<Pull> pulls(const Eigen::Vector3d& straight, const Eigen::Vector3d& centre, double radius,
                                        double length, const std::vector<planning::ObstacleSphere>& neighbours = {}) const;

 private:
  struct Motion {
    bool ok = false;
    bool aborted = false;
    bool planned = false;  ///< a trajectory was sent (false: IK or the planner refused the goal)
    /// Stopped early to give way: the other arm began a move across this one's path at about
    /// the time it was sent (see execute); planned is false, so callers plan again from here.
    bool yielded = false;
    /// Stopped by something the plan did not know of (execute's stall check, or far short of
    /// its goal at the end).
    bool blocked = false;
    std::string reason;
    /// ok: the configurations the move went through, its start and goal included (the ends of
    /// its straight joint segments): a way back known to be free in the world.
    std::vector<core::JointVector6> path;
  };
  /// The lone apple near `node` (within ConnectSettings::remeasure_gate_m, by masked depth) in
  /// a frame captured at or after `stamp_s`: its place as seen from this viewpoint, or none.
  [[nodiscard]] std::optional<Eigen::Vector3d> remeasureTarget(const Eigen::Vector3d& node, double stamp_s);
  /// Why `path` may not be sent now: the other arm, as its driver reports it now (its joints and
  /// what is left of its trajectory), is in the way of a segment it was not in the way of when
  /// the path was planned; nullopt when clear (or no other arm is followed).
  [[nodiscard]] std::optional<std::string> otherArmCrosses(const std::vector<core::JointVector6>& path);
  /// Where along `path` the other arm (as updateOtherArm last set it in the checker) is first
  /// met, as "(contact, x % along segment i/n)"; `start_counts`: false when a start that already
  /// touches it is no crossing (it is the escapes' to deal with).
  [[nodiscard]] std::optional<std::string> otherArmContactAlong(const std::vector<core::JointVector6>& path,
                                                                bool start_counts) const;
  /// Whether this arm gives way to the other when both began to move at once: the Search arm,
  /// whose moves only look, yields to the Grasp arm, whose moves carry the harvest.
  [[nodiscard]] bool yieldsToOtherArm() const;
  /// `m`, or when it yielded to the other arm (at most twice in a row), `again()`: the same
  /// move planned afresh from where the arm stopped.
  [[nodiscard]] Motion replannedAfterYield(Motion m, const std::function<Motion()>& again);
  [[nodiscard]] Motion moveToJoints(const core::JointVector6& goal, const std::string& what,
                                    planning::PathSearch search = planning::PathSearch::kStraightOrRrt);
  /// Clears the wood map along the last approach's trail (trail's points from the node the
  /// approach began at, and where the arm stands): the links swept it moments ago.
  void carveApproachTrail(const std::vector<core::JointVector6>& trail);
  /// How the arm left the tree after an approach (outTheWayTheCupCameIn).
  struct WayOut {
    bool at_node = false;  ///< back at the node the approach began from
    bool aborted = false;
    std::string reason;   ///< why it was aborted
    std::string refused;  ///< why the one straight move to the node was not made (empty: it was)
    /// Not at the node: the trail points it stepped out through, in order.
    std::vector<core::JointVector6> retraced;
  };
  /// Out of the tree the way the cup came in, `trail` being trail_ as the approach left it: the
  /// straight joint move to the node the approach began from, else, from each point the arm
  /// reaches, the straight move to the trail point nearest the node that the checker passes.
  /// Needs 0 < approach_began_ <= trail.size().
  [[nodiscard]] WayOut outTheWayTheCupCameIn(const std::vector<core::JointVector6>& trail);
  /// APPROACH_AND_GRASP from the node it begins at (approachAndGrasp's trail and cores set).
  [[nodiscard]] SkillOutcome sealOnTheApple(const ArmTask& task);
  /// PLACE's way from the fold back to where it left (the node the approach began from, or
  /// where PLACE began): the trail points it stepped out through, nearest the fold first.
  struct WayBack {
    std::vector<core::JointVector6> points;
    std::size_t trail_points = 0;   ///< how many of `points` are trail points (the rest: the end)
    std::size_t detour_points = 0;  ///< how many of those, first, retrace a detour planned to the bin
    std::string end_what = "back from the bin";
  };
  /// Walks `way` from where the arm stands: from each trail point the straight move to the
  /// furthest point of it the checker passes. `skipped` counts the points left out.
  [[nodiscard]] Motion walkWayBack(const WayBack& way, std::size_t& skipped);
  /// The way back a PLACE left for the next command (`place_way_back: with_next_move` or
  /// `from_the_bin`), and the joints the arm stood with when it was left; walked before any
  /// command but MOVE_ALONG, whose first leg goes straight from where PLACE left the arm when
  /// the checker passes it. `owed_to_fold_`: the turn from the bin back to the fold, owed before
  /// `way_back_owed_` when PLACE ended over the bin (`from_the_bin`).
  std::optional<WayBack> way_back_owed_;
  std::optional<WayBack> owed_to_fold_;
  core::JointVector6 owed_at_ = core::JointVector6::Zero();
  /// The owed way back, walked now (nothing owed: ok). It is owed no longer either way. A
  /// failure's reason begins "the way back from the last PLACE's fold: " (or "... bin drop to
  /// its fold: ").
  [[nodiscard]] Motion payWayBack();
  /// MOVE_ALONG's first leg from where a PLACE left the arm (over the bin, else at the fold):
  /// the straight joint move to `waypoint` (looked at `target` from there) when the checker
  /// passes it; not planned when it does not (the way back is still owed then, and walked
  /// before the leg is planned from the node).
  [[nodiscard]] Motion fromWherePlaceLeft(const Eigen::Vector3d& waypoint, const std::optional<Eigen::Vector3d>& target,
                                          const std::string& what);
  /// `rrt_iterations` > 0 caps RRT-Connect below motion.planner_iterations for this move.
  [[nodiscard]] Motion moveToPose(const Eigen::Isometry3d& world_T_tcp, const std::string& what,
                                  planning::PathSearch search = planning::PathSearch::kStraightOrRrt,
                                  std::uint32_t rrt_iterations = 0);
  /// The tool to `world_T_tcp` on the straight line: the straight joint move, else through IK
  /// points along the line when all of it is free; not planned otherwise (no search).
  [[nodiscard]] Motion lineMove(const Eigen::Isometry3d& world_T_tcp, const std::string& what);
  /// How far the TCP comes off the straight line between the ends of `path` (joint-linear
  /// between its points), m.
  [[nodiscard]] double tcpStrayFromLine(const std::vector<core::JointVector6>& path) const;
  /// The straight joint move to `world_T_tcp` (the tool turned as planToPose turns it) where the
  /// TCP keeps within 1 cm of the line on it, else the IK points 1 cm apart along the line as
  /// far as they are free (`whole_line`: only when all of it is), joined into the fewest
  /// segments that keep within 1 cm, noted in `along_line`.
  [[nodiscard]] planning::MoveResult planStraightOrAlongLine(const core::JointVector6& start, const Eigen::Isometry3d& world_T_tcp,
                                                             bool whole_line, std::string& along_line);
  /// The scan's move to a looked-at view: the collision-free IK solution nearest the current
  /// joints (the camera's roll is part of the view, so unlike moveToPose no other roll is
  /// tried), then the checked planner.
  [[nodiscard]] Motion moveToScanView(const ScanView& view, const std::string& what);
  /// Some IK solution of `world_T_tcp`, or of it turned about the tool axis as moveToPose
  /// turns it, passes the checker as the obstacles stand now (no motion, no planning);
  /// `any_roll` false: the pose as given only.
  [[nodiscard]] bool poseHasFreeSolution(const Eigen::Isometry3d& world_T_tcp, bool any_roll = true) const;
  /// The first IK solution of `world_T_tcp` nearest `near` that passes the checker as the
  /// obstacles stand now: the one a plan to that pose takes (JointSpacePlanner::planToPose).
  [[nodiscard]] std::optional<core::JointVector6> firstFreeSolution(const Eigen::Isometry3d& world_T_tcp,
                                                                   const core::JointVector6& near) const;
  /// Sends the planned move and waits until the arm is at `goal` and still; `stop_when`, when
  /// given and true on a poll, holds the arm where it is and counts as arrived.
  [[nodiscard]] Motion execute(const planning::MoveResult& move, const core::JointVector6& goal, const std::string& what,
                               const std::function<bool()>& stop_when = {});
  /// The checked straight move to `world_T_tcp` (its tool turns as moveToPose tries them), timed
  /// no faster than `tcp_speed_m_s` along the TCP's path, ended early where `stop_when` holds;
  /// along the line as far as it is free where the straight joint move is refused (the feel
  /// stops at the seal anyway), or only when all of it is (`whole_line`).
  [[nodiscard]] Motion guardedMove(const Eigen::Isometry3d& world_T_tcp, double tcp_speed_m_s,
                                   const std::function<bool()>& stop_when, const std::string& what,
                                   bool whole_line = false);
  /// IK and the planner for a TCP pose, the tool turned about its axis where the pose as given
  /// has no free solution (the roll about the view axis is free).
  [[nodiscard]] planning::MoveResult planToPose(const core::JointVector6& start, const Eigen::Isometry3d& world_T_tcp,
                                                planning::PathSearch search, std::uint32_t rrt_iterations = 0);
  /// When the current joints fail the checker with a self or ground contact, moves the arm out
  /// (back along -tool z, else a straight joint move to the nearest scan viewpoint, else to
  /// home_q), the contact it stands in tolerated for the first motion.recovery_relax_deg only.
  /// nullopt: the start is valid now; a Motion: the escape failed or was aborted.
  [[nodiscard]] std::optional<Motion> escapeInvalidStart(const std::string& what);
  /// Gives the checker the other arm as the driver last heard of it (its joints now and what
  /// is left of its trajectory), before every plan; without a reading, or without its base
  /// pose in the config, there is no other arm to check against.
  void updateOtherArm();
  /// Gives the checker the wood map (less what lies near the apple being approached) and the
  /// cores of the apples beside it when any of these changed since the last plan, after
  /// carving out the arm where it stands.
  void updateWoodObstacles();
  /// Adds what the links that stopped short of `commanded` at `stalled` met to feltWood();
  /// returns the note for the move's reason ("; N voxel(s) ahead of LINK marked as wood"), empty
  /// when nothing was added.
  std::string markStall(const core::JointVector6& stalled, const core::JointVector6& commanded);
  /// Holds `carried` as part of the arm, for the checker and the map carving (nullopt: nothing).
  void carry(const std::optional<planning::CarriedSphere>& carried);
  /// The apples `frame` placed by depth, but the target (`target`, nullptr when hidden): each
  /// one's core (grasp.neighbour_core_share of its radius) an obstacle of the approach's moves.
  /// `keep_earlier`: the cores set before stay where `frame` shows nothing (neighbourCores).
  void setNeighbourCores(const PerceivedFrame& frame, const LocatedApple* target, bool keep_earlier = false);
  void clearNeighbourCores();
  /// Whether the move to the pre-grasp pose keeps out of the neighbours whole
  /// (grasp.pre_grasp_neighbour_share over neighbour_core_share, and cores set).
  [[nodiscard]] bool keepsNeighboursWhole() const;
  /// The move to an approach's pre-grasp pose `pre`, round the neighbours whole (`whole`) or
  /// round their cores.
  Motion preGraspMove(const Eigen::Isometry3d& pre, const std::string& what, bool whole);
  /// Whether a move planned round the neighbours whole may have been refused for them (its goal
  /// invalid, or a neighbour named), so that round their cores it may not be.
  [[nodiscard]] static bool refusedForTheNeighbours(const Motion& m);
  /// Fuses the raw frame behind `frame` (the driver's newest, still at the same pose) into the
  /// wood map, its detections left out.
  void recordWood(const PerceivedFrame& frame);
  /// How far beyond a link's padded shape a voxel centre is carved: the cube's half diagonal on top.
  [[nodiscard]] double woodCarveMargin() const;
  /// The straight move start -> goal is free, except that states within the relax distance of
  /// `start` may keep `contact` (the same pair of links, or the same link in the ground).
  [[nodiscard]] bool escapeIsFree(const core::JointVector6& start, const core::JointVector6& goal,
                                  const planning::CollisionDetail& contact) const;
  /// Waits until the arm is at rest; returns the time rest was seen, nullopt on abort/timeout.
  [[nodiscard]] std::optional<double> waitForRest(double timeout_s);
  [[nodiscard]] std::optional<PerceivedFrame> stillFrame(std::string& reason);
  [[nodiscard]] std::optional<std::shared_ptr<const CameraFrame>> stillRawFrame(std::string& reason);
  /// Returns how many apples went out (partly hidden ones may be left out).
  std::size_t publishAtViewpoint(const PerceivedFrame& frame);
  [[nodiscard]] const LocatedApple* nearestTo(const PerceivedFrame& frame, const Eigen::Vector3d& target) const;
  /// A detection whose box covers where `target` projects in the frame and that depth could not
  /// place (the pinhole model did: no depth on it, or depth that fits no apple, as leaves across
  /// the fruit give): the target, partly hidden. A depth-placed box there is another apple.
  [[nodiscard]] const LocatedApple* hiddenAt(const PerceivedFrame& frame, const Eigen::Vector3d& target) const;
  [[nodiscard]] core::JointVector6 currentJoints() const;
  [[nodiscard]] SkillOutcome fail(std::string reason) const;
  [[nodiscard]] SkillOutcome aborted(std::string reason);
  /// Adds "what S s" (sim seconds since `since`) to the command's timings: the waits that are
  /// no motion (a still frame, a seal) are where a cycle's time goes unseen otherwise.
  void noteWait(const std::string& what, double since);

  ArmDriver& driver_;
  PerceptionSource& perception_;
  core::RobotModel model_;
  ArmConfig config_;
  core::CameraIntrinsics intrinsics_;
  ObservationSink sink_;
  PictureSink connect_pictures_;
  /// What the arm holds as part of itself (the checker's carried sphere), for carving the map.
  std::optional<planning::CarriedSphere> carried_;
  CameraPoseModel poses_;
  Eigen::Isometry3d tcp_T_camera_;
  Eigen::Isometry3d world_T_root_;
  planning::ArmCollisionChecker checker_;
  planning::JointSpacePlanner planner_;
  std::atomic<bool> abort_{false};
  std::uint64_t task_id_ = 0;  ///< the command the trajectories sent belong to
  std::string timings_;
  std::string recoveries_;
  std::optional<Eigen::Isometry3d> other_world_T_root_;
  /// OtherArmReading::trajectory_start_s of the newest reading of it (< 0: none heard).
  double other_trajectory_start_s_ = -1.0;
  int yield_replans_ = 0;  ///< nesting depth of replannedAfterYield
  /// Approach lines the cup was stopped on by something no map showed (execute's `blocked`),
  /// with the apple's centre then: for that apple they are tried after every other line.
  struct BlockedLine {
    Eigen::Vector3d centre;
    Eigen::Vector3d axis;
  };
  std::vector<BlockedLine> blocked_lines_;
  std::optional<WoodMap> wood_map_;
  std::optional<Eigen::Vector3d> wood_target_;  ///< the apple APPROACH_AND_GRASP is after
  /// While APPROACH_AND_GRASP runs, the mapped twigs within wood_map.twig_clearance_m of its
  /// apple are no obstacle (WoodMap::twig): they spring aside (orchard_row seeds 11-15 at
  /// 91fd291: 7 of 11 apples given up with no approach pose had the gripper, camera or wrist on
  /// an 8 mm twig at the pre-grasp or contact pose). The pull back still ranks its ways by all
  /// the wood, so the held apple keeps off twigs where it can; PLACE has them back. Off in the
  /// shipped configs: WoodMap::twig calls too many branches twigs (grasp_arm_orchard_row.yaml).
  bool twigs_give_ = false;
  /// Where the arm stood still and published a viewpoint (its green nodes), and with which
  /// joints, oldest first: a waypoint whose look at the apple has no IK can still be reached as
  /// it was, and an apple missed from a node can be looked for again as the node first saw it.
  struct VisitedNode {
    Eigen::Vector3d tcp;
    core::JointVector6 joints;
  };
  std::vector<VisitedNode> visited_;
  void rememberVisit(const Eigen::Vector3d& tcp, const core::JointVector6& joints);
  /// Every remembered configuration at `tcp` (within a centimetre), oldest first.
  [[nodiscard]] std::vector<VisitedNode> visitsAt(const Eigen::Vector3d& tcp) const;
  /// Where the arm has moved, as the ends of the straight joint segments it went along, oldest
  /// first, since the last SCAN began (the scan's views stand outside the canopy): a way back
  /// known to be free in the world, not only in the map. PLACE backs out along it when the
  /// straight move to the bin meets wood: a detour planned from inside the canopy can swing a
  /// link through wood no camera has looked at.
  std::vector<core::JointVector6> trail_;
  std::size_t approach_began_ = 0;  ///< trail_'s size when the last APPROACH_AND_GRASP began
  /// Where the apple the last grasp took hung (none: no grasp since the last PLACE). PLACE keeps
  /// the wood map's target clearance around it: the arm came in through that space, and the
  /// branch the apple hung from, kept out for the approach, would otherwise hem in the cup.
  std::optional<Eigen::Vector3d> held_centre_;
  double held_radius_m_ = 0.0;  ///< the held apple's radius as the grasp measured it (0: none measured)
  void extendTrail(const core::JointVector6& q);
  /// The approach's obstacles besides the wood: the cores of the apples around its target, so
  /// that the cup goes round them, not through (orchard_row: 13 apples in five runs were
  /// knocked off their stems, most by the Grasp arm's gripper on its way to a neighbour).
  std::vector<planning::ObstacleSphere> neighbour_cores_;
  std::uint64_t neighbour_revision_ = 0;
  std::uint64_t neighbour_applied_revision_ = 0;
  bool neighbours_whole_ = false;  ///< the cores grown to pre_grasp_neighbour_share (preGraspMove)
  /// The apple approached, whole, while the arm goes to its first pre-grasp pose (nullopt
  /// otherwise): every other obstacle leaves it out, since the cup must reach it, and a move to a
  /// pre-grasp pose on another side of it than the arm's swept the gripper through it (hil
  /// paper_two_apples at 5df96b8: apple B knocked off at 138 N on a 1.7 s pre-grasp move).
  std::optional<planning::ObstacleSphere> pre_grasp_target_;
  /// setKnownApples' latest list (any thread, under known_mutex_) and its revision; the control
  /// thread applies it in updateWoodObstacles, round known_target_.
  std::mutex known_mutex_;
  std::vector<KnownApple> known_apples_;
  std::atomic<std::uint64_t> known_revision_{0};
  std::uint64_t known_applied_revision_ = 0;
  /// The apple the running command approaches or holds: the known apples near it are left out.
  std::optional<Eigen::Vector3d> known_target_;
  std::optional<Eigen::Vector3d> known_applied_target_;
  bool wood_applied_ = false;
  std::uint64_t wood_applied_revision_ = 0;
  std::optional<Eigen::Vector3d> wood_applied_target_;
  bool twigs_applied_ = false;
  std::vector<Eigen::Vector3d> felt_;  ///< feltWood()
  std::vector<bool> felt_applied_;     ///< which of felt_ the checker's obstacles hold
  double plan_s_ = -1.0;  ///< wall time of the last plan, for the motion's timing entry; < 0: none
};

}  // namespace coharvest::control
