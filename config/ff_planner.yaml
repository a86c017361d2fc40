# Default parameters of ff-planner-node (node name ff_planner): the paper's generic
# spacecraft scenario (config/scenarios/paper_sc_target.yaml). Use with
#   ff-planner-node --ros-args --params-file config/ff_planner.yaml
# The node's built-in defaults are read from this file, so both always agree.
ff_planner:
  ros__parameters:
    autostart: true                                          # configure + activate at start-up (false: a lifecycle manager does)
    robot_description_path: config/urdf/chaser_planar.urdf   # only while unconfigured; relative to the repo (or share/ff_planner)
    root_joint: planar                                       # only while unconfigured: planar | free_flyer
    scenario_file: ""                 # only while unconfigured: a scenario YAML whose target and problem replace the target.* and problem parameters at configure
    grasp_frame: grasp_tool
    inertial_frame: inertial          # estimates must be in this frame; the chaser base is at its origin at t_0
    chaser_state_source: measured     # measured: joint_states + chaser/odometry; assumed: the two lines below and Eq. 12
    max_chaser_state_age_s: 0.5       # a measured chaser state older than this is refused, s
    arm_initial_positions_deg: [-60.0, 45.0, 45.0, -30.0]     # assumed chaser: Eq. 13 (arm at rest at t_0)
    kappa: [1.0, 0.02, 0.001]         # Eq. 9 weights kappa1..3 (the old names kappa1, kappa2, kappa3 still work until 0.4)
    mayer_omega_unit: deg/s           # unit of |w_b(t_f)| in the Mayer term (see docs/reproduction.md)
    collocation_method: chebyshev_lobatto
    nodes: 30                         # step-2 collocation nodes (was collocation_nodes)
    step1_nodes: 20
    tf_min_s: 1.0
    tf_max_s: 60.0
    tf_guess_s: 0.0                   # first t_f guess (clipped into the bounds), the screen's "early" lead; 0: sqrt(tf_min_s x tf_max_s) (7.75 s)
    collision_margin_m: 0.05
    kinetic_energy_max_j: 0.0         # bound on T(t_f); 0 disables it
    solver_time_limit_s: 60.0
    max_refined_nodes: 60             # a plan that does not verify is re-solved on 1.5 x the nodes up to this; <= nodes: never
    plan_on_estimate: true
    min_replan_period_s: 5.0
    warm_start: true             # an estimate's plan starts from the last solved one (step 2 only)
    max_estimate_age_s: 2.0
    max_spin_rate_deg_s: 30.0         # estimates spinning faster are refused as implausible
    max_target_distance_m: 100.0      # ... so are targets farther from the inertial origin (m)
    max_target_speed_mps: 5.0         # ... and targets moving faster (m/s)
    start_delay_s: 0.0                # the manoeuvre starts no earlier than the estimate stamp + this (target propagated), s
    latency_allowance_s: 5.0          # ... and at least this long after the plan is begun (node clock), s
    learn_latency_allowance: true     # raised to 1.25 x the longest of the last 5 solved plans' durations when longer ...
    max_latency_allowance_s: 10.0     # ... but never above this, s
    stretch_tf_max_s: 90.0            # a stretched approach (to the grasp point's next pass beyond the window) may take up to this t_f (<= tf_max_s: tf_max_s), s
    capture_window_s: 120.0           # plan the next capture window: the earliest start, up to this far ahead and one target revolution (0: now + allowance only), s
    tracking_rate_hz: 0.0             # > 0: while a trajectory executes, re-plan at this rate joining it (measured chaser)
    tracking:
      tf_band_s: 0.5                  # a re-plan moves the contact time by at most this, s
      min_horizon_s: 1.0              # no re-plan joins later than this before contact, s
    output_dir: ""                    # if set, each plan is also written there (plan.json, plan.png)
    sample_period_s: 0.01             # largest spacing of a plan's samples (plan file, momentum), s
    trajectory_point_period_s: 0.05   # spacing of the JointTrajectory's points, s
    execute: false                    # true: also send each published trajectory to execute_topic (a controller)
    execute_topic: /arm_controller/joint_trajectory   # joint_trajectory_controller's topic (only while unconfigured)
    trajectory_include_effort: false  # the planned torques in effort (an effort command interface only)
    verification:                     # what a plan must meet at contact, re-simulated (else VERIFICATION_FAILED)
      grasp_position_m: 0.002
      grasp_velocity_mps: 0.002
      approach_axis_deg: 0.5
      angular_rate_deg_s: 0.05
    target:
      mass: 868.92                    # kg
      inertia: [579.28, 0.0, 0.0, 0.0, 579.28, 0.0, 0.0, 0.0, 579.28]   # kg m^2, body frame, row-major
      grasp_point_body: [0.0, -1.6, 0.0]   # m, body frame (the names as in a scenario file; the old ones without _body / _m work until 0.4)
      approach_axis_body: [0.0, 1.0, 0.0]  # body frame: the tool moves along it into the target
      grasp_match: axis               # axis: roll about the approach axis free; full: SE(3), tool +x on grasp_x_axis_body (3D chaser)
      grasp_x_axis_body: [1.0, 0.0, 0.0]   # body frame, for grasp_match full: perpendicular to approach_axis_body
      feature_radius_m: 0.05          # the grasp feature (nozzle): a cylinder from the grasp point into the body, m
      shape: box                      # box | cylinder (axis along body y)
      size: [2.0, 2.0, 2.0]           # box edges, or [radius, length], m
