# The generic S/C target of the paper (868.92 kg, 2 m cube, Table 1) spinning at -5 deg/s
# about an axis tilted 30 deg out of the chaser's x-y plane normal (towards world x), so the
# grasp feature sweeps out of the arm's plane: at contact it moves 7 cm/s along z. The
# feature is a bracket, not a nozzle: the tool must meet it in SE(3), its +x along the
# body's +x and its angular velocity equal to the target's (grasp_match: full).
# A cube of uniform density has equal principal moments: every axis is principal, so the
# spin is steady (closed form). Not from the paper (which is planar); made for issue #12.
name: sc_tilted_spin_3d
description: Generic S/C target spinning -5 deg/s about an axis 30 deg out of the arm's plane normal, SE(3) grasp, 3D chaser
chaser:
  urdf: config/urdf/chaser_3d.urdf
  root_joint: free_flyer
  grasp_frame: grasp_tool
  base_position: [0.0, 0.0, 0.0]
  base_orientation: [0.0, 0.0, 0.0, 1.0]
  q_arm0_deg: [0.0, -60.0, 45.0, 15.0, 0.0, 0.0]
target:
  mass: 868.92
  inertia: [[579.28, 0.0, 0.0], [0.0, 579.28, 0.0], [0.0, 0.0, 579.28]]
  shape: box
  size: [2.0, 2.0, 2.0]
  state_time: t_f
  com_position: [0.3149, 5.2615, 0.0]
  orientation: [0.0, 0.0, 0.0, 1.0]
  angular_velocity_deg_s: [-2.5, 0.0, -4.330127]   # -5 deg/s about (sin 30, 0, cos 30)
  com_velocity: [0.0, 0.0, 0.0]
  grasp_point_body: [0.0, -1.6, 0.0]
  approach_axis_body: [0.0, 1.0, 0.0]
  grasp_match: full
  grasp_x_axis_body: [1.0, 0.0, 0.0]      # the tool's +x at contact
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
  mayer_omega_unit: deg/s
