#pragma once

#include <filesystem>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "coharvest/control/arm_driver.hpp"
#include "coharvest/core/ur_inverse_kinematics.hpp"

namespace coharvest::control {

/// Detector settings of the arm process (perception::YoloDetectorConfig's subset an operator tunes).
struct DetectorSettings {
  std::filesystem::path model;    ///< Darknet .cfg or .onnx; resolved against the data path
  std::filesystem::path weights;  ///< empty: beside the cfg
  double confidence = 0.25;       ///< (0, 1)
  double nms = 0.45;              ///< (0, 1]
  int threads = 1;                ///< OpenCV threads, >= 0 (0: OpenCV's default)
  /// Square network input in pixels, a multiple of 32; 0: the cfg's [net] width/height.
  int input_size = 0;
  /// Apples localized farther than this from the camera are not published as observations
  /// (0: no limit). The scenes' backdrop rows of trees are 2-3 m away, out of either arm's
  /// reach: their fruit (and the detector's false positives there) would only become graph
  /// nodes that no path can reach.
  double max_range_m = 0.0;
  /// Observations below this detector score are not published (the boxes still go out on
  /// rt/<arm>/detections): a weak box makes a node the coordinator spends commands on.
  double min_observation_score = 0.0;
  /// SCAN publishes an apple only when at least this many of its viewpoints saw one within
  /// `confirm_distance_m` of it (1: every sighting). A real apple is seen from neighbouring
  /// viewpoints at the same place; a false positive (a leaf in a lucky light) rarely is twice.
  /// With more than 1 the scan's observations go out together at its end.
  int scan_min_views = 1;
  double confirm_distance_m = 0.04;  ///< the localization error's maximum is ~1.5 cm in the sim
  double confirm_diameter_m = 0.015;  ///< ... and their diameters differ by at most this (m)
  /// Publish apples the pinhole model placed because the depth on them fits no single apple (a
  /// leaf or branch in front: a partly hidden apple, its box clipped). Their range is a guess:
  /// in orchard_row frames 79 % of them lay more than 8 cm from any apple (median 19 cm), and
  /// as graph nodes they sent the Grasp arm to look where no apple was. Apples placed by the
  /// pinhole model for want of depth (holes, no depth image) are published either way: their
  /// boxes are whole (median 5 cm off).
  bool publish_occluded_pinhole = false;
};

/// How commands move the arm and when it counts as arrived / at rest.
struct MotionSettings {
  double velocity_scale = 0.5;          ///< (0, 1] of the URDF joint velocity limits
  double acceleration_rad_s2 = 1.5;     ///< (0, 10]
  double rest_velocity_rad_s = 0.02;    ///< every |joint velocity| below this: at rest
  double arrival_tolerance_rad = 0.02;  ///< every joint within this of the goal: arrived
  double settle_timeout_s = 5.0;        ///< beyond the trajectory's duration, before giving up
  double frame_timeout_s = 5.0;         ///< waiting for a frame captured at rest
  std::uint32_t planner_iterations = 5000;  ///< joint-space RRT-Connect budget when the straight move collides
  /// Every link shape is inflated by this much in collision checks (and motions are checked at
  /// steps that move no point further). The scenes' start poses put the camera within 5 mm of
  /// the wrist, so more than ~4 mm would call them colliding and freeze the arm.
  double link_padding_m = 0.004;
  /// When the arm stands where its checker sees a self or ground contact (after a disturbed
  /// move, e.g. pushed by a branch), the escape move may keep that same contact for its first
  /// this many degrees on every joint, and must be free after. More would let the escape drag
  /// the links through each other; less and a pose a few degrees into a contact cannot leave.
  double recovery_relax_deg = 5.0;
  /// The first escape tried: back along -tool z by this much (m), out of what the cup met.
  double recovery_retreat_m = 0.05;
};

/// Approach, grasp, place and retreat geometry.
struct GraspSettings {
  double target_gate_m = 0.08;      ///< a detection farther than this from the commanded target is another apple
  double standoff_m = 0.12;         ///< pre-grasp: TCP this far from the apple surface
  double contact_offset_m = 0.003;  ///< final TCP distance from the surface (the sim seals within 12 mm)
  double pull_back_m = 0.15;        ///< after sealing, back along the approach axis or 30 deg off it (breaks the stem)
  double retreat_m = 0.15;          ///< RETREAT: back along -tool z
  int servo_iterations = 3;         ///< re-localizations at the pre-grasp pose
  double servo_converged_m = 0.005; ///< stop servoing when the target moves less than this
  double grip_timeout_s = 2.0;      ///< vacuum on -> holding, and vacuum off -> released
  /// No seal at the contact pose: advance along the approach up to this far before giving up
  /// (a pinhole-localized apple is centimetres off in range; 0: off) ...
  double seal_search_m = 0.0;
  /// ... in one straight guarded move at this TCP speed, stopped the moment the cup reports a
  /// seal (a vacuum gripper's "move until vacuum"); slow enough that the cup, polled every
  /// 10 ms, passes the sim's 12 mm seal band in ~0.4 s. Where that move is refused, 1 cm steps.
  double feel_speed_m_s = 0.03;
  /// Re-measured by depth at the pre-grasp pose, a target narrower than this is not an apple
  /// (a leaf edge or a twig the detector took for one): the approach ends with the target absent
  /// instead of pressing the cup into air. Commercial apples are 60-100 mm; 0 turns it off.
  double min_apple_diameter_m = 0.035;
  /// The apples beside the target that the approach's first look (and the pre-grasp look)
  /// placed by depth are obstacles of the approach, each as a sphere of this share of its
  /// radius: the cup may brush a neighbour aside but not drive through it. 0: off. Pinhole-
  /// placed neighbours are left out (their range is centimetres off), as are neighbours the arm
  /// already touches where it stands.
  double neighbour_core_share = 0.0;
  /// The same neighbours as obstacles of the move to the pre-grasp pose, each a sphere of this
  /// share of its radius (1: the whole apple). That move comes from outside, often by a detour,
  /// and a cup that swings through the outer half of a neighbour knocks it off its stem. Where
  /// the move is refused for a neighbour so kept out, it is planned round the cores alone
  /// (neighbour_core_share). At or under neighbour_core_share, or 0: the cores throughout.
  double pre_grasp_neighbour_share = 0.0;
  /// The apples in the coordinator's graph (red and blue nodes, rt/coordinator/graph_snapshot)
  /// as obstacles of the arm's moves, each a sphere of this share of its estimated radius: what
  /// no camera of this move looks at, the graph remembers. 0: off.
  double known_apple_share = 0.0;
  /// Known apples within this of the apple approached or held are left to the approach's own
  /// looks (neighbour_core_share, pre_grasp_neighbour_share): the cup must come near them, and
  /// the graph's place for them is centimetres off the look's.
  double known_apple_clearance_m = 0.15;
};

/// The Search arm's answer to a path request (Heuristic Positioning + In-Image RRT-Connect).
struct ConnectSettings {
  /// Camera poses tried, best ranked first. Each costs a move and a look (~2-3 s of sim time);
  /// the coordinator gives the whole request 120 s.
  int max_candidates = 3;
  /// The green node is where the Grasp arm's cup is: in the Search arm's depth image that point
  /// lies behind the Grasp arm's own wrist and camera, never free. The path starts instead at
  /// the first free point on the way from it towards the apple, at most this far (m); the
  /// proposal keeps the green node as its first waypoint, the cup moving forward off it.
  double start_search_m = 0.25;
  /// Foliage in the depth image is moved this far back before planning (pushBackFoliage): the
  /// cup pushes through leaves (as the wood map assumes). Most In-Image refusals on orchard_row
  /// (11 apples abandoned for no path over seeds 11-15) were a surface a few cm in front of the
  /// goal or under the gripper's square there.
  double foliage_give_m = 0.15;
  /// Sky-coloured pixels without depth are read as this far away (markSkyFar; the D435's
  /// nominal range ends at 10 m); 0 leaves them unknown. Over seed 13 of orchard_row, 16 of 24
  /// attempts were refused for "no depth" under the gripper's square at the start or the goal,
  /// nearly all of it sky seen through the canopy.
  double sky_depth_m = 10.0;
  /// The path's goal lies in front of the apple's centre by the node radius + the planner's
  /// clearance + this. On orchard_row many goal refusals were the target's own front skin, a
  /// few mm nearer than the goal's depth plus the clearance (apples up to 4.4 cm in radius,
  /// depth noise), but 2.5 cm put paper_two_apples' goal for apple B 12 cm out, where the Grasp
  /// arm's first look no longer found B within its gate: 1 cm until the target's own pixels are
  /// left out of the goal's check instead.
  double goal_skin_margin_m = 0.01;
  /// The lone apple is measured again in the frame the path is planned on (the nearest apple
  /// located by masked depth within this distance of its node) and the path aimed at it: a node
  /// from a partly hidden view can be 5-6 cm off, and then its own skin blocks the goal. 0: off.
  double remeasure_gate_m = 0.07;
};

/// Scan viewpoints given as places to look at (deploy/config/<role>_arm.yaml `scan_views`): the
/// camera looks at each target from `standoff_m` away along `look_from`, image up towards world
/// +z. Places, unlike joint vectors, say what the scan covers, and stay right when the arm's
/// mount or camera changes; the arm finds the joints by IK at run time.
struct ScanViewSettings {
  double standoff_m = 0.55;  ///< camera optical centre to target, m
  /// Unit direction from each target towards the camera, world (the file's vector, unit-ised).
  Eigen::Vector3d look_from = Eigen::Vector3d(-1.0, 0.0, 0.0);
  std::vector<Eigen::Vector3d> targets;  ///< world, m; a grid expanded x-major, then y, then z
  /// Counts along x, y, z when the targets came from a grid (the scan then visits them in a
  /// serpentine); empty for an explicit list (visited nearest-neighbour first).
  std::vector<int> grid_counts;
};

/// The Grasp arm's map of the tree's wood from its still frames (`wood_map:`; see WoodMap):
/// branches become obstacles of every motion, leaves do not.
struct WoodMapSettings {
  bool enabled = false;             ///< the loader's default: on for the grasp role, off for search
  double voxel_m = 0.02;            ///< [0.01, 0.05]: voxel (and octree leaf) edge
  double max_range_m = 1.2;         ///< (0.2, 3]: depth readings farther than this are not fused
  /// [0, 0.2]: no obstacle this near the apple being approached. Its stem and the branch it hangs
  /// on lie ~9 cm from its centre, nearer once voxelized: at 0.06 most contact poses on
  /// orchard_row seed 12 were refused (1 of 20 picked, against 3 of 20 at 0.10).
  double target_clearance_m = 0.10;
  /// [0, 0.05]: mapped wood no wider than this where the frames show it, along a line of voxels,
  /// is a twig (WoodMap::twig); 0 tells none.
  double twig_max_width_m = 0.0;
  /// [0, 0.5]: the approach treats the twigs this near its apple as no obstacle (they spring
  /// aside; ArmSkills' twigs_give_); 0: every twig is one.
  double twig_clearance_m = 0.0;
};

/// Everything an arm process is configured with (deploy/config/<role>_arm.yaml). Loaded and
/// validated at start: a bad field is a core::InputError naming the file, the field and the fix.
struct ArmConfig {
  std::string source;  ///< file it came from
  ArmRole role = ArmRole::kGrasp;
  std::string driver = "sim";
  std::filesystem::path urdf = "models/ur5/ur5.urdf";
  std::filesystem::path camera_intrinsics = "third_party_configs/realsense/d435_color_640x480.yaml";
  /// World pose of the controller Base frame (URDF link `base`, the IK reference).
  Eigen::Isometry3d world_T_base = Eigen::Isometry3d::Identity();
  /// World pose of the other arm's Base frame (from the scene's arms.<other role>; the same
  /// UR5 model). Unset: motions are not checked against the other arm.
  std::optional<Eigen::Isometry3d> other_world_T_base;
  /// Fixed things every motion is checked against besides the ground: the scene's harvest bin
  /// (applyScene). World-axis-aligned boxes.
  struct FixedBox {
    std::string name;  ///< as a refusal names it ("the harvest bin")
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    Eigen::Vector3d size = Eigen::Vector3d::Zero();  ///< full extents, m
  };
  std::vector<FixedBox> fixed_boxes;
  core::JointVector6 initial_q = core::JointVector6::Zero();  ///< informational; the driver reports the real joints
  DetectorSettings detector;
  std::vector<core::JointVector6> scan_viewpoints;  ///< rad (the file gives degrees)
  /// Looked-at places the scan visits after the joint viewpoints. Unset: joint viewpoints only.
  /// At least one of the two is given.
  std::optional<ScanViewSettings> scan_views;
  core::JointVector6 bin_q = core::JointVector6::Zero();  ///< rad (the file gives degrees)
  /// PLACE releases with the TCP here (world, m), the tool kept as it left the apple: a short
  /// move over a bin that stands near the picking poses. Unset: PLACE goes to bin_q.
  std::optional<Eigen::Vector3d> bin_drop_xyz;
  /// PLACE folds the arm into this posture, its shoulder pan kept, before it turns to the bin
  /// (bin_drop_xyz), and comes back the same way (rad; the file gives place_fold_q_deg; joint 0
  /// is ignored). A turn with the arm stretched into the canopy swings the wrist and cup across
  /// the tree, through wood no camera saw (the trunk behind the fruit). Unset: PLACE turns from
  /// where it picked.
  std::optional<core::JointVector6> place_fold_q;
  /// When no way into place_fold_q is free, PLACE tries it again with the upper arm leaned by
  /// each of these in turn (rad: the shoulder lift + and the elbow - as much, so forearm and
  /// tool keep their direction; the file gives place_fold_lean_deg, [] for none). The shipped
  /// fold has the upper arm 23.6 deg past upright, its elbow 0.17 m out on the side high fruit
  /// is reached over; +15 and +30 bring it to 8.6 past and 6.4 short of upright, -15 lowers
  /// the elbow. A branch over the pedestal met that elbow (orchard_row seed 14).
  std::vector<double> place_fold_leans = {15.0 * std::numbers::pi / 180.0, 30.0 * std::numbers::pi / 180.0,
                                          -15.0 * std::numbers::pi / 180.0};
  /// Where PLACE leaves the way back into the tree (the file gives `place_way_back:`).
  enum class PlaceWayBack {
    /// Turn back to the fold and walk into the tree before PLACE reports (`at_once`).
    kAtOnce,
    /// Turn back to the fold and end there; the way into the tree goes with the next command
    /// (`with_next_move`). A MOVE_ALONG then goes from the fold straight to its first waypoint
    /// when the checker passes that move: one rest-to-rest move instead of two (into the node,
    /// and on from it).
    kWithNextMove,
    /// End over the bin; the turn back to the fold goes with the next command too
    /// (`from_the_bin`). A MOVE_ALONG first tries the straight move from the bin to its first
    /// waypoint (the pan's turn back and the unfolding in one move: PLACE 8.6 -> 6.7 s on
    /// orchard_row seed 15); refused, it turns back to the fold and walks into the node first,
    /// as any other command does. Only the move out of the canopy is folded: the waypoints
    /// stand in front of the fruit, where the cameras have looked.
    kFromTheBin,
  };
  PlaceWayBack place_way_back = PlaceWayBack::kAtOnce;
  /// With place_fold_q: PLACE, back at the node its approach began from (a waypoint in front of
  /// the fruit, where the cameras looked), turns to the bin by one straight move when the checker
  /// passes it, to the drop posture the fold would have turned to; folds first only when that
  /// move is refused, or out of the canopy short of the node. The file gives `place_turn:
  /// from_the_node`; `folded`, the default, always folds first.
  bool place_turn_from_node = false;
  /// The last escape from an invalid start, after the retreat and the scan viewpoints: a pose
  /// known to be free (rad; the file gives home_q_deg). Unset: none.
  std::optional<core::JointVector6> home_q;
  MotionSettings motion;
  GraspSettings grasp;
  ConnectSettings connect;
  WoodMapSettings wood_map;
  double heartbeat_hz = 4.0;
  double status_hz = 2.0;
};

/// Parses and validates an arm config. Relative paths in it stay relative (resolve them with
/// core::findDataFile or against the file's folder). Throws core::InputError.
[[nodiscard]] ArmConfig loadArmConfig(const std::filesystem::path& path);
[[nodiscard]] ArmConfig parseArmConfig(const std::string& yaml_text, const std::string& source);

/// Takes the arm's base pose and initial joints from a simulator scene file (its
/// `arms.<role>` block: base_xyz, base_rpy_deg, initial_q_deg), and the other arm's base pose
/// from its block when the scene has one. Throws core::InputError.
void applyScene(ArmConfig& config, const std::filesystem::path& scene_file);

}  // namespace coharvest::control
