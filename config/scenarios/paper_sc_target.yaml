# The paper's first test case (Jankovic & Kirchner, section 5, Table 1, Eq. 13):
# a generic spacecraft target, like the chaser's base, in a flat spin of -5 deg/s about z.
#
# Choices where the paper is silent (also in docs/reproduction.md, "Where we had to choose"):
#  - state_time: t_f. The paper gives the grasp point's inertial position r_gf, not the
#    instant it refers to. We take r_gf as the grasp point AT CONTACT (t_f): the
#    manoeuvre's start is timed so that the spinning nozzle passes r_gf at capture. The
#    target's pose below is therefore its pose at t_f; its pose at t_0 is that rotated
#    back by w * t_f. (With a live estimate, state_time is t_0; see ff_planner.scenario.)
#  - geometry at contact: the target's symmetry axis is the world y axis and the nozzle
#    points at the chaser (-y), so the centre of mass is r_gf + (0, d) with d = half the
#    body (1 m) + the nozzle's 0.6 m = 1.6 m: (0.3149, 5.2615) m. The tool approaches
#    along +y (into the target), as the arm's Eq. 13 pose already points (sum of angles 0).
#  - no relative linear motion (the paper's assumption 4): com_velocity = 0.
name: paper_sc_target
description: Generic S/C target (2 m cube, 868.92 kg), flat spin -5 deg/s, grasp at the nozzle
chaser:
  urdf: config/urdf/chaser_planar.urdf
  root_joint: planar
  grasp_frame: grasp_tool
  base_position: [0.0, 0.0, 0.0]          # m, world (Eq. 13: x_b(t0) = 0)
  base_orientation: [0.0, 0.0, 0.0, 1.0]  # quaternion x y z w
  q_arm0_deg: [-60.0, 45.0, 45.0, -30.0]  # Eq. 13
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
  nodes: 30                               # Chebyshev-Lobatto nodes of step 2 (the paper: 30)
  step1_nodes: 20                         # trapezoidal nodes of step 1 (coarse)
  kappa: [1.0, 0.02, 0.001]               # Eq. 9 weights (the paper's)
  kinetic_energy_max_j: null              # optional bound on the chaser's T(t_f), J
  collision_margin_m: 0.05
  momentum_condition: eq6                 # enforce Eq. 6 at t_f
  # |w_b(t_f)| enters the Mayer term in deg/s, as the paper states its states (Eq. 13).
  # In rad/s, k1 = 1 makes it 57x weaker than the path terms and the ideal distribution is
  # not the optimum (measured |L_b(t_f)| / |L_t| = 0.47-0.83 for this scenario, by local optimum);
  # see docs/reproduction.md.
  mayer_omega_unit: deg/s
