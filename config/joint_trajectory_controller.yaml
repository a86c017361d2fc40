# ros2_control configuration for following ff_planner's trajectories with
# joint_trajectory_controller (ros2_controllers, Jazzy). Load it into your controller_manager
# next to your hardware's own configuration; run ff-planner-node with
#   -p execute:=true -p execute_topic:=/arm_controller/joint_trajectory
# (the default topic) to send each verified plan to it, or leave execute false and forward
# ~/joint_trajectory yourself after your own checks.
controller_manager:
  ros__parameters:
    update_rate: 500                      # Hz; the plan's points are 0.05 s apart, the controller interpolates
    arm_controller:
      type: joint_trajectory_controller/JointTrajectoryController
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster   # publishes joint_states, which the planner reads

arm_controller:
  ros__parameters:
    joints: [joint_1, joint_2, joint_3, joint_4]   # the chaser URDF's arm joints, in its order
    # Position + velocity commands follow the planned q(t), dq(t). With an effort interface
    # instead, run the planner with trajectory_include_effort:=true (the planned torques as
    # feed-forward) and set gains below; a position or velocity controller rejects a
    # trajectory that carries effort.
    command_interfaces: [position, velocity]
    state_interfaces: [position, velocity]
    interpolation_method: splines          # quintic with positions, velocities, accelerations
    # The plan ends AT CONTACT, moving with the grasp feature: its last point has non-zero
    # joint rates. The controller refuses such a trajectory unless this is true.
    allow_nonzero_velocity_at_trajectory_end: true
    # A trajectory stamped in the future (ff_planner's are: header.stamp = planned start)
    # is held until then; a tracking re-plan stamped at its join takes over there.
    allow_partial_joints_goal: false
    open_loop_control: false
    constraints:
      stopped_velocity_tolerance: 10.0     # rad/s: the end is not a stop (contact), do not wait for rest
      goal_time: 0.2                       # s after the planned end the goal may still be reached
      joint_1: {trajectory: 0.02, goal: 0.01}   # rad
      joint_2: {trajectory: 0.02, goal: 0.01}
      joint_3: {trajectory: 0.02, goal: 0.01}
      joint_4: {trajectory: 0.02, goal: 0.01}
    # Hand-over at capture: when the gripper closes, switch this controller off and the
    # capture (impedance / hold) controller on in the same switch_controller call, e.g.
    #   switch_controller: activate [capture_controller], deactivate [arm_controller],
    #   strictness STRICT, activate_asap true
    # so that no controller holds the arm at the trajectory's last point with its non-zero
    # end velocity.
