# The paper's second test case (Jankovic & Kirchner, section 5, Table 1): a Vega 3rd stage
# rocket body, approximated by a solid cylinder (999.6 kg = 833 kg + 20 %, diameter 1.907 m,
# length 3.467 m), tumbling end over end at -5 deg/s about z (a transverse principal axis:
# Izz = m (3 r^2 + L^2) / 12 = 1228.47 kg m^2, Table 1).
#
# Choices where the paper is silent: as paper_sc_target.yaml (r_gf is the grasp point at
# contact; the stage's axis is the world y axis then, nozzle towards the chaser). The nozzle
# is 0.9 m from the body, so the centre of mass is r_gf + (0, 3.467 / 2 + 0.9) =
# (0.3149, 6.295) m.
name: paper_vega_rb
description: Vega 3rd stage rocket body (cylinder, 999.6 kg), flat spin -5 deg/s, grasp at the nozzle
chaser:
  urdf: config/urdf/chaser_planar.urdf
  root_joint: planar
  grasp_frame: grasp_tool
  base_position: [0.0, 0.0, 0.0]
  base_orientation: [0.0, 0.0, 0.0, 1.0]
  q_arm0_deg: [-60.0, 45.0, 45.0, -30.0]
target:
  mass: 999.6
  # axial Iyy = m r^2 / 2 = 454.36; transverse Ixx = Izz = m (3 r^2 + L^2) / 12 = 1228.47
  inertia: [[1228.47, 0.0, 0.0], [0.0, 454.36, 0.0], [0.0, 0.0, 1228.47]]
  shape: cylinder
  size: [0.9535, 3.467]                   # radius, length (axis along body y), m
  state_time: t_f
  com_position: [0.3149, 6.2950, 0.0]
  orientation: [0.0, 0.0, 0.0, 1.0]
  angular_velocity_deg_s: [0.0, 0.0, -5.0]
  com_velocity: [0.0, 0.0, 0.0]
  grasp_point_body: [0.0, -2.6335, 0.0]   # nozzle tip: 3.467 / 2 + 0.9 m below the centre
  approach_axis_body: [0.0, 1.0, 0.0]
problem:
  tf_min_s: 1.0
  tf_max_s: 60.0
  nodes: 30
  step1_nodes: 20
  kappa: [1.0, 0.02, 0.001]
  kinetic_energy_max_j: null
  collision_margin_m: 0.05
  momentum_condition: eq6
  mayer_omega_unit: deg/s                 # see paper_sc_target.yaml
