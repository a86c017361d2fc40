# An explicit request to plan a capture approach. Always answered by exactly one
# ff_planner_msgs/PlanResult with the same request_id on ~/plan_result.

std_msgs/Header header          # stamp: time the request was made; frame_id: unused (see target.header)
string request_id               # caller's identifier, echoed in the PlanResult; must not be empty

# The target estimate, with the conventions of the target/odometry topic:
# target.header.frame_id must equal the node's inertial_frame; target.pose is the target body
# pose in it (position in m, orientation as a unit quaternion); target.twist is expressed in the
# target body frame (target.child_frame_id): linear in m/s, angular in rad/s.
nav_msgs/Odometry target

# Optional overrides of the node's target parameters for this request only.
# A value of 0 (all zeros for arrays) means "use the node parameter".
float64 target_mass             # kg; 0: use parameter target.mass
float64[9] target_inertia       # kg m^2, row-major, body frame, about the centre of mass; zeros: use target.inertia
geometry_msgs/Point grasp_point # m, target body frame; all zeros: use parameter target.grasp_point
bool override_grasp_point       # true: use grasp_point above, even if it is the origin
