# coharvest_arm --role search: the Search arm of sim/scenes/paper_two_apples.yaml (stands back
# and to the side, finds the apples the Grasp arm cannot see and plans paths to them in its
# depth image). `--scene FILE` takes base pose and initial joints from the scene's arms.search.
role: search
driver: sim
urdf: models/ur5/ur5.urdf
camera_intrinsics: third_party_configs/realsense/d435_color_640x480.yaml
base_xyz: [-1.56, 0.36, 1.0]
base_rpy_deg: [0, 0, 0]
initial_q_deg: [101.2, -87.0, 88.2, -181.2, -11.2, 90.0]

detector:
  model: models/yolo/apple.cfg
  confidence: 0.25
  nms: 0.45
  threads: 1
  # The backdrop rows 2-3 m away gave false and unreachable nodes; the tree's fruit is 0.9-1.3 m
  # from this camera.
  max_range_m: 1.6
  min_observation_score: 0.3
  # A sighting behind the tree (x 0.17, score 0.63) was seen from one viewpoint only and became
  # a blue node no path could reach; A and B are seen from 2 and 4 of the 4.
  scan_min_views: 2

# Wide views of the tree from further back: the start pose, panned both ways, raised.
scan_viewpoints_deg:
  - [101.2, -87.0, 88.2, -181.2, -11.2, 90.0]
  - [111.2, -87.0, 88.2, -181.2, -11.2, 90.0]
  - [91.2, -87.0, 88.2, -181.2, -11.2, 90.0]
  - [101.2, -92.0, 88.2, -171.2, -11.2, 90.0]

motion:
  velocity_scale: 0.8            # sim seconds are the CI's cost; the sim tracks 0.8 of the limits
  acceleration_rad_s2: 5.0      # what Universal Robots' ur_moveit_config joint_limits.yaml gives every UR joint (the arm limits torque, not acceleration); 3 until session 11
  planner_iterations: 5000
  link_padding_m: 0.004

# Path requests: the 3 best camera poses (each ~2-3 s of sim time); the green node (the Grasp
# arm's cup) is hidden behind its own wrist in this camera, so the path starts at the first free
# point on the way towards the apple, within 0.25 m.
connect:
  max_candidates: 3
  start_search_m: 0.25
  foliage_give_m: 0.15   # leaves in the depth image count 15 cm further back: the cup pushes through them
  sky_depth_m: 10.0      # sky-coloured pixels without depth read as 10 m away (the D435 gives none for the sky)
  goal_skin_margin_m: 0.01   # the path ends 10 cm before the apple's centre (2.5 cm had put paper_two_apples' B out of the first look)
  remeasure_gate_m: 0.07     # the apple is located again in the planning frame (nearest within 7 cm)

heartbeat_hz: 4
status_hz: 2

# The tree's wood from the scan's still frames (bark-coloured depth outside the detected apples,
# 2 cm voxels), as obstacles of every later motion, as for the Grasp arm. The Search arm stands
# 1-1.6 m from the trunk, so it reads farther than the Grasp arm; its connect frames are not fused.
wood_map:
  enabled: true
  voxel_m: 0.02
  max_range_m: 1.6
