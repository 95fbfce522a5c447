# The seed paper's Fig. 10 case: apple A lies open in front of the Grasp arm and is found by its
# scan; apple B is hidden from the Grasp arm by a leaf cluster and is seen only by the Search
# arm, which stands further back and to the side. A sparse tree carries no other fruit.
name: paper_two_apples
lighting: overcast
stem_break_force_n: 20

arms:
  grasp:
    base_xyz: [-0.60, -0.36, 1.0]
    pedestal_height_m: 1.0
    initial_q_deg: [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]
  search:
    base_xyz: [-1.56, 0.36, 1.0]
    pedestal_height_m: 1.0
    initial_q_deg: [101.2, -87.0, 88.2, -181.2, -11.2, 90.0]

tree:
  generate: true
  seed: 3
  height_m: 2.8
  branch_count: 8
  leaf_clusters_per_branch: 3
  leaves_per_cluster: 6
  apple_count: 0

apples:
  - {position: [-0.22, -0.15, 1.40], diameter_m: 0.080, variety: red}          # A
  - {position: [-0.18, 0.25, 1.55], diameter_m: 0.078, variety: red_yellow}   # B

leaf_clusters:
  # Between the Grasp arm's camera and B, clear of the Search arm's line of sight to B.
  - {centre: [-0.34, 0.132, 1.512], radius_m: 0.035, leaves: 14}

# The harvest bin (an open box on the ground; released apples above it land in it): beside the
# Grasp arm, away from the tree, where the Grasp arm reaches 0.25 m above its rim.
bin:
  # In front of the Grasp arm's pedestal (0.16 m clear of its 0.09 m post), its tree-side edge at
  # x = -0.14 (the trunk stands at x = 0): a held apple reaches it by a ~90 deg turn of the shoulder, not
  # the old ~150 deg swing behind the arm (deploy/config/grasp_arm.yaml bin_drop_xyz).
  centre: [-0.34, -0.72, 0.15]   # m, world
  size_m: [0.4, 0.4, 0.3]        # outer extents x, y, z

backdrop:
  enabled: true
