# coharvest_arm --role grasp: the Grasp arm of sim/scenes/paper_two_apples.yaml (stands close to
# the tree, registers and picks). `--scene FILE` replaces base pose and initial joints with the
# scene's `arms.grasp` block, so one config serves every scene that places the arm alike.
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

# The scan routine: the camera looks at the fruit wall (world +x) from the start pose, turned
# left and right about the shoulder, and 2 cm lower. Joint vectors in degrees.
scan_viewpoints_deg:
  - [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]
  - [-77.2, -113.6, 103.9, 9.7, -179.2, -90.0]
  - [-101.2, -113.6, 103.9, 9.7, -179.2, -90.0]
  - [-89.2, -108.6, 103.9, 4.7, -179.2, -90.0]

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
# PLACE walks its way back to the node before it reports (the default). with_next_move ends PLACE
# at the fold and lets the next MOVE_ALONG leave straight from it; from_the_bin, as in
# grasp_arm_orchard_row.yaml (with place_turn: from_the_node), ends it over the bin and lets the
# MOVE_ALONG leave straight from there. The hil scenarios are measured with at_once and folded.
place_way_back: at_once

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
  voxel_m: 0.02                  # voxel and octree leaf edge
  max_range_m: 1.2               # farther readings are out of reach (and the next row)
  # The approached apple's stem and the branch it hangs on (~9 cm from its centre, nearer once
  # voxelized) are no obstacles to its approach: at 0.06 m most contact poses on orchard_row
  # seed 12 were refused ("gripper_link touches the tree"; 1 of 20 picked, 3 at 0.10).
  target_clearance_m: 0.10
