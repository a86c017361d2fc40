# A 3D variant of paper_sc_target.yaml: the same target and grasp, planned for the 3D
# chaser (config/urdf/chaser_3d.urdf, 6-DOF arm) under a free-flyer root, so the base can
# move and turn in all six directions. Not from the paper (which is 2D); it exercises the
# quaternion state, the 3D grasp-axis and angular-rate terms and the SRDF collision pairs.
# Initial arm angles: shoulder roll 0, the three in-plane joints (-60, 45, 15) deg (the tool
# points along +y as in Eq. 13), wrist yaw and roll 0.
name: sc_target_3d
description: Generic S/C target, planned for the 6-DOF 3D chaser with a free-flyer root
chaser:
  urdf: config/urdf/chaser_3d.urdf
  root_joint: free_flyer
  grasp_frame: grasp_tool
  base_position: [0.0, 0.0, 0.0]          # m, world (Eq. 13: x_b(t0) = 0)
  base_orientation: [0.0, 0.0, 0.0, 1.0]  # quaternion x y z w
  q_arm0_deg: [0.0, -60.0, 45.0, 15.0, 0.0, 0.0]
target:
  mass: 868.92                            # kg (Table 1)
  inertia: [[579.28, 0.0, 0.0], [0.0, 579.28, 0.0], [0.0, 0.0, 579.28]]  # kg m^2, body, about com
  shape: box
  size: [2.0, 2.0, 2.0]                   # m
  state_time: t_f                         # the pose below is at contact (see above)
  com_position: [0.3149, 5.2615, 0.0]     # m, world
  orientation: [0.0, 0.0, 0.0, 1.0]       # body -> world, x y z w
  angular_velocity_deg_s: [0.0, 0.0, -5.0]  # world
  com_velocity: [0.0, 0.0, 0.0]           # m/s, world
  grasp_point_body: [0.0, -1.6, 0.0]      # m: the nozzle tip, 0.6 m from the 2 m body
  approach_axis_body: [0.0, 1.0, 0.0]     # the tool moves along +y body into the target
problem:
  tf_min_s: 1.0                           # the paper: 0 <= t_f <= 60; t_f = 0 is degenerate
  tf_max_s: 60.0
  nodes: 20                               # Chebyshev-Lobatto nodes of step 2 (the paper, planar: 30). A single
                                          # segment's KKT system is dense, its factorisation ~N^3: on the 3D
                                          # chaser 20 nodes take 0.12 s per step-2 iteration against 0.29 s for
                                          # 30, and the plans verify (2 mm / 2 mm/s re-simulated); a plan that
                                          # does not is refined (1.5 x the nodes) by the service
  step1_nodes: 20                         # trapezoidal nodes of step 1 (coarse)
  kappa: [1.0, 0.02, 0.001]               # Eq. 9 weights (the paper's)
  kinetic_energy_max_j: null              # optional bound on the chaser's T(t_f), J
  collision_margin_m: 0.05
  momentum_condition: eq6                 # enforce Eq. 6 at t_f
  # |w_b(t_f)| enters the Mayer term in deg/s, as the paper states its states (Eq. 13).
  # In rad/s, k1 = 1 makes it 57x weaker than the path terms and the ideal distribution is
  # not the optimum (measured |L_b(t_f)| / |L_t| = 0.47-0.83 for the planar paper_sc_target, by local optimum);
  # see docs/reproduction.md.
  mayer_omega_unit: deg/s
