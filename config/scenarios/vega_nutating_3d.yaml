# A Vega 3rd stage rocket body (the paper's second case: a solid cylinder of 999.6 kg,
# diameter 1.907 m, length 3.467 m) that does not spin flat: besides the -5 deg/s end over
# end about world z it turns 1.5 deg/s about its symmetry axis (body y) and 1 deg/s about
# world x at contact. An axisymmetric body with an angular velocity off its principal axes
# nutates: its symmetry axis cones about the angular momentum at |h| / I_t = 5.1 deg/s while
# it spins about itself at (I_t - I_3) / I_t w_3 = 0.95 deg/s (ff_planner.ocp.target_model,
# closed form). The nozzle moves out of the chaser's x-y plane on the way in (4.6 cm/s along
# z at contact), so it is planned for the 6-DOF 3D chaser under a free-flyer root.
# The nozzle is axisymmetric: the grasp matches its axis and the angular rate across it;
# the tool's roll about the nozzle axis is free (grasp_match: axis).
# Not from the paper (which is planar); made for issue #12.
name: vega_nutating_3d
description: Vega 3rd stage rocket body nutating (-5 deg/s end over end, 1.5 deg/s axial, 1 deg/s across), 3D chaser
chaser:
  urdf: config/urdf/chaser_3d.urdf
  root_joint: free_flyer
  grasp_frame: grasp_tool
  base_position: [0.0, 0.0, 0.0]
  base_orientation: [0.0, 0.0, 0.0, 1.0]
  q_arm0_deg: [0.0, -60.0, 45.0, 15.0, 0.0, 0.0]
target:
  mass: 999.6
  # axial Iyy = m r^2 / 2 = 454.36; transverse Ixx = Izz = m (3 r^2 + L^2) / 12 = 1228.47
  inertia: [[1228.47, 0.0, 0.0], [0.0, 454.36, 0.0], [0.0, 0.0, 1228.47]]
  shape: cylinder
  size: [0.9535, 3.467]                   # radius, length (axis along body y), m
  state_time: t_f                         # the pose below is at contact
  com_position: [0.3149, 6.2950, 0.0]     # the nozzle tip at contact where the paper's is
  orientation: [0.0, 0.0, 0.0, 1.0]
  angular_velocity_deg_s: [1.0, 1.5, -5.0]  # world, at contact
  com_velocity: [0.0, 0.0, 0.0]
  grasp_point_body: [0.0, -2.6335, 0.0]   # nozzle tip: 3.467 / 2 + 0.9 m below the centre
  approach_axis_body: [0.0, 1.0, 0.0]
  grasp_match: axis
problem:
  tf_min_s: 1.0
  tf_max_s: 60.0
  nodes: 20                               # Chebyshev-Lobatto nodes of step 2 (the paper, planar: 30). A single
                                          # segment's KKT system is dense, its factorisation ~N^3: on the 3D
                                          # chaser 20 nodes take 0.12 s per step-2 iteration against 0.29 s for
                                          # 30, and the plans verify (2 mm / 2 mm/s re-simulated); a plan that
                                          # does not is refined (1.5 x the nodes) by the service
  step1_nodes: 20
  kappa: [1.0, 0.02, 0.001]
  kinetic_energy_max_j: null
  collision_margin_m: 0.05
  momentum_condition: eq6
  mayer_omega_unit: deg/s                 # see paper_sc_target.yaml
