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

motion:
  velocity_scale: 0.5
  acceleration_rad_s2: 1.5
  rest_velocity_rad_s: 0.02
  arrival_tolerance_rad: 0.02
  settle_timeout_s: 5.0
  frame_timeout_s: 5.0
  planner_iterations: 5000
  link_padding_m: 0.004          # the scene's start pose has the camera within 5 mm of the wrist

grasp:
  target_gate_m: 0.08            # a detection farther than this from the commanded apple is another one
  standoff_m: 0.12               # pre-grasp distance from the apple surface
  contact_offset_m: 0.003        # the simulator seals within 12 mm of the surface
  pull_back_m: 0.15              # breaks the stem (20 N in the scenes)
  retreat_m: 0.15
  servo_iterations: 3
  servo_converged_m: 0.005
  grip_timeout_s: 2.0

heartbeat_hz: 4
status_hz: 2
