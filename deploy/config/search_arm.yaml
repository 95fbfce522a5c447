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

# Wide views of the tree from further back: the start pose, panned both ways, raised.
scan_viewpoints_deg:
  - [101.2, -87.0, 88.2, -181.2, -11.2, 90.0]
  - [111.2, -87.0, 88.2, -181.2, -11.2, 90.0]
  - [91.2, -87.0, 88.2, -181.2, -11.2, 90.0]
  - [101.2, -92.0, 88.2, -171.2, -11.2, 90.0]

motion:
  velocity_scale: 0.5
  acceleration_rad_s2: 1.5
  planner_iterations: 5000
  link_padding_m: 0.004

heartbeat_hz: 4
status_hz: 2
