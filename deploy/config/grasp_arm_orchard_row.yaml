# coharvest_arm --role grasp on a full fruit-wall tree (sim/scenes/orchard_row.yaml): the same
# arm as grasp_arm.yaml (coharvest_launch picks this file for orchard_row.yaml), whose four hand-picked viewpoints saw a fifth of the reachable apples
# there, with a scan that covers the wall the arm can pick from. Not for paper_two_apples: any
# view off its start pose sees apple B round its leaf cluster, and that scene wants B found by
# the Search arm only. `--scene FILE` replaces base pose and initial joints, as there.
role: grasp
driver: sim                      # the simulator over DDS (coharvest_sim); the only driver so far
urdf: models/ur5/ur5.urdf
camera_intrinsics: third_party_configs/realsense/d435_color_640x480.yaml
base_xyz: [-0.60, -0.36, 1.0]    # m, world: the controller's Base frame (the scene's arms.grasp.base_xyz)
base_rpy_deg: [0, 0, 0]
initial_q_deg: [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]

detector:
  model: models/yolo/apple.cfg   # weights beside it (apple.weights); found via the data path
  confidence: 0.25
  nms: 0.45
  threads: 1                     # leaves the other core to the control thread and DDS
  # 320, not the shipped cfg's 416: at the pre-grasp pose the apple is ~0.25 m from the camera, nearer
  # and larger than any the model trained on (0.3-1.5 m at 320), and at 416 it was lost there more often
  # (orchard_row seed 12, one run each: 3 approaches lost at the pre-grasp pose and 3 picks at 416, 1 and
  # 7 at 320); 320 also costs the arm about half the CPU. The Search arm, looking from afar, keeps 416.
  input_size: 320
  max_range_m: 1.5               # fruit beyond this (the backdrop rows) is out of reach anyway
  min_observation_score: 0.3     # a 0.25 box behind the fruit wall became a red node no one could pick

# The scan routine: the start pose (also the escape of last resort from an invalid start), then
# a grid of places on the fruit wall, each seen square-on. Chosen from the arm's geometry, not from
# one seed's apples:
# - the tree: trunk at x = 0, wall along y (wall_flatness 0.7: branches within ~35 deg of the
#   row), branches 0.45-0.95 m, the lowest at 0.6 m, so fruit hangs from ~0.5 m up; the apples
#   the arm can reach lie on its side of the trunk, x -0.45..0.1;
# - the arm: Base at (-0.60, -0.36, 1.0), shoulder 1.09 m up, the UR5's 0.85 m reach: IK puts the
#   camera, facing +x upright, anywhere in y -1.0..0.3, z 0.5..1.8 at x -0.6/-0.7 (coharvest ik
#   --frame camera_color_optical_frame), but not within ~0.1 m of y = -0.36 at shoulder height
#   (the camera meets the pedestal's base link), nor at the -y top corner (the wrist sits 85 mm
#   on the camera's -y side: at x = -0.65, y -1.0 at z 1.59 is out of reach);
# - the camera at x = -0.57 (standoff 0.42 from targets at x = -0.15), 3 cm nearer the tree than at
#   the start pose: 8 cm further back (standoff 0.50) the elbow folds so far that the nearest IK
#   solutions put the forearm on the wrist, the arm swung its base round by 130 deg to other
#   solutions, and on seed 12 it ended in a self-contact it could not escape;
# - the D435's 69 x 42 deg colour view is 0.58 x 0.32 m at 0.42 m, the middle of the picking
#   depth (x = -0.15). Columns 0.5 m and rows 0.27 m apart overlap by 14 % and 17 % there, by 20 %
#   at x = -0.12, and still meet at x = -0.21, covering y -1.29..0.29 and z 0.54..1.66 at x = -0.15.
# 12 views, all reachable without collision from the start pose (control_arm_skills_test checks
# it); the scan sweeps them as a serpentine from the corner nearest the arm (~15 s in all).
scan_viewpoints_deg:
  - [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]
scan_views:
  standoff_m: 0.42                 # camera to target, m (see above)
  look_from: [-1.0, 0.0, 0.0]      # from the targets towards the camera: the camera faces +x
  targets: {x: -0.15, y: [-1.0, 0.0, 3], z: [0.70, 1.50, 4]}

# Over the bin (sim scene: centre [-0.75, -0.85, 0.15], rim at 0.3 m): cup pointing down, TCP
# at (-0.73, -0.89, 0.82) m world (coharvest fk --frame tcp), clear of self-collision.
bin_q_deg: [65.0, -50.0, 115.0, -155.0, -90.0, 0.0]
# PLACE releases with the TCP here (world, m), the tool as it was at the fold (below): the held apple's
# centre is ~4.5 cm ahead of the TCP along the tool, so this puts it over the bin's centre
# (the scenes' bin: centre [-0.34, -0.72, 0.15], rim at 0.3 m) 0.9 m above the rim. A short turn
# of the shoulder from either apple; bin_q_deg is used only without this field.
bin_drop_xyz: [-0.385, -0.72, 1.20]
# Before that turn PLACE folds the arm into the start pose's shape at the pick's shoulder pan
# (joint 0 here is ignored), turns folded, and comes back the same way: turning stretched out
# from the apple swept the wrist across the tree, through trunk the wood map had not seen.
place_fold_q_deg: [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]
# When no way into that fold is free, it is tried with the upper arm leaned by each of these
# (deg; shoulder lift +, elbow - as much: forearm and tool as they were). The fold has the upper
# arm 23.6 deg past upright, its elbow 0.17 m out over the side a high apple is reached from; on
# seed 14 a branch over the pedestal sat there. [] for none.
place_fold_lean_deg: [15, 30, -15]
# PLACE ends over the bin; the turn back to the fold and the way back to the node go with the
# next command: a MOVE_ALONG leaves straight from the bin for its first waypoint when that move is
# free (the pan's turn back and the unfolding in one move), anything else turns back to the fold
# and walks the way back first. Only the way out of the canopy is folded: the waypoints stand in
# front of the fruit, where the cameras have looked. with_next_move (until session 24) turned back
# to the fold before it reported: ~1.5 s more a pick.
place_way_back: from_the_bin
# Back at the approach's node (in front of the fruit), PLACE turns to the bin by one straight move
# to the drop posture the fold would turn to, when the checker passes it; it folds first only
# when that move is refused, or out of the canopy short of the node. Its way back is that move
# reversed, straight into the node (no fold to turn back to).
place_turn: from_the_node

motion:
  velocity_scale: 0.8            # sim seconds are the CI's cost; the sim tracks 0.8 of the limits
  acceleration_rad_s2: 5.0      # what Universal Robots' ur_moveit_config joint_limits.yaml gives every UR joint (the arm limits torque, not acceleration); 3 until session 11
  rest_velocity_rad_s: 0.02
  arrival_tolerance_rad: 0.02
  settle_timeout_s: 5.0
  frame_timeout_s: 5.0
  planner_iterations: 5000
  link_padding_m: 0.004          # the scene's start pose has the camera within 5 mm of the wrist

grasp:
  target_gate_m: 0.08            # a detection farther than this from the commanded apple is another one
  standoff_m: 0.08               # pre-grasp distance from the apple surface (re-localized from there)
  contact_offset_m: -0.005       # 5 mm into the located surface: the sim seals within 12 mm of the true one, and B is located ~1.5 cm off
  pull_back_m: 0.15              # breaks the stem (20 N in the scenes)
  retreat_m: 0.15
  servo_iterations: 1            # the depth fix moves < 1 cm between looks; more looks cost ~0.5 s each
  servo_converged_m: 0.005
  grip_timeout_s: 2.0
  seal_search_m: 0.03             # no seal at the contact pose: creep up to 3 cm along the approach (pinhole range errors)
  neighbour_core_share: 0.5      # the cup goes round the apples beside its target (their inner half), not through them
  pre_grasp_neighbour_share: 1.0 # the move to the pre-grasp pose goes round them whole (their cores where whole leaves no pose)
  known_apple_share: 1.0         # the graph's apples are obstacles of every move (the arm's own wrist, forearm and upper arm knocked them off)
  known_apple_clearance_m: 0.15  # but those within this of the apple approached or held: the approach's own looks place them

heartbeat_hz: 4
status_hz: 2

# The tree's wood (branches, trunk) from the arm's still frames, as obstacles of every motion:
# pixels of bark colour with depth, outside the detected apples, fused into voxels that the
# collision checker's octree holds. Leaves are left out (the cup pushes through them).
wood_map:
  enabled: true
  # Voxel and octree leaf edge. 1 cm, not the default 2: a voxel is checked as a whole cube, so a
  # 2 cm map made every twig up to 2 cm thicker than it is; at 2 cm the links refused at approach
  # poses lay 0.1-3.8 cm from the true wood (orchard_row seeds 11-13 and 15, `coharvest_sim
  # --dump-tree`) and 7 reachable apples on seeds 12-13 were given up with 'no approach pose', at
  # 1 cm 0.2-1.4 cm and 2 (octree rebuilds ~20 ms instead of ~5, ~6000 voxels).
  voxel_m: 0.01
  max_range_m: 1.2               # farther readings are out of reach (and the next row)
  # The approached apple's stem and the branch it hangs on (~9 cm from its centre, nearer once
  # voxelized) are no obstacles to its approach: at 0.06 m most contact poses on orchard_row
  # seed 12 were refused ("gripper_link touches the tree"; 1 of 20 picked, 3 at 0.10).
  target_clearance_m: 0.10
  # Twigs told from branches (WoodMap::twig) and left out of the approach's obstacles within
  # twig_clearance_m of its apple: off here. 7 of the 11 apples given up with 'no approach pose'
  # on seeds 11-15 at 91fd291 had a link on an 8 mm twig, but on rendered orchard frames
  # (`coharvest_sim --render-dataset`, 16 frames per seed, voxels against --dump-tree) the test
  # calls too many branches twigs: at 16 mm (and a 1.2 cm line spread) 48-60 % of the voxels on
  # 2-4 cm branches on seeds 11, 13 and 14 (leaves leave narrow strips of them in view), and a
  # seed-13 run with it on lost 5 held apples pressed on branches (0-1 in runs without); at
  # 12 mm with the 0.6 cm spread now in the code, 5-13 % of those and 38-68 % of the twigs'.
  twig_max_width_m: 0.0
  twig_clearance_m: 0.0
