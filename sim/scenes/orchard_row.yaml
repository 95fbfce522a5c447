# One tall-spindle tree of a fruit-wall row, as the two arms meet it: 40 apples of three
# varieties, a realistic share of them hidden by leaves or beyond the Grasp arm's reach.
# World frame: z up, ground at z = 0, the row runs along y, the arms stand on the -x side.
name: orchard_row
lighting: overcast          # overcast | harsh_sun | backlit | dusk
sun_azimuth_deg: 0          # the sun's azimuth from +x towards +y (backlit: behind the tree)
stem_break_force_n: 20      # pull that breaks a stem, N

arms:
  # Seed paper's placement: bases 1.2 m apart, the Grasp arm close to the tree, the Search arm
  # further back (and to the side, so it sees past the Grasp arm).
  grasp:
    base_xyz: [-0.60, -0.36, 1.0]     # controller Base frame in the world, m
    base_rpy_deg: [0, 0, 0]
    pedestal_height_m: 1.0
    initial_q_deg: [-89.2, -113.6, 103.9, 9.7, -179.2, -90.0]   # camera looks along +x
  search:
    base_xyz: [-1.56, 0.36, 1.0]
    base_rpy_deg: [0, 0, 0]
    pedestal_height_m: 1.0
    initial_q_deg: [101.2, -87.0, 88.2, -181.2, -11.2, 90.0]

tree:
  generate: true
  seed: 11                  # coharvest_sim --seed N replaces it
  trunk_base: [0, 0, 0]
  height_m: 3.0
  trunk_radius_m: 0.055
  branch_count: 16
  branch_length_m: [0.45, 0.95]
  lowest_branch_m: 0.6
  wall_flatness: 0.7        # 0 round tree .. 1 flat fruit wall along the row
  leaf_clusters_per_branch: 12
  leaves_per_cluster: 9
  leaf_length_m: 0.085
  apple_count: 40
  apple_diameter_m: [0.065, 0.090]
  variety_weights: [0.5, 0.3, 0.2]   # red, red_yellow, yellow_green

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
  row_spacing_m: 3.5
  rows_each_side: 2
