# Angular momentum split of the chaser over one plan (Jankovic & Kirchner, Eq. 4-5):
#   L = L_b + L_bm + L_p,  L_b = H~_b w_b,  L_bm = H~_bm dphi,  L_p = r_g x P
# Every vector is an angular momentum in N m s, expressed in header.frame_id (the inertial
# planning frame) and taken about its origin. Sample k is at header.stamp + time_from_start[k].

std_msgs/Header header                          # stamp: manoeuvre start (plan t = 0); frame_id: inertial frame
string request_id                               # the PlanRequest answered; "" for plans started by an estimate

builtin_interfaces/Duration[] time_from_start   # sample times since header.stamp, s, strictly increasing
geometry_msgs/Vector3[] l_b                     # base partial angular momentum L_b, N m s, inertial frame
geometry_msgs/Vector3[] l_bm                    # manipulator partial angular momentum L_bm, N m s, inertial frame
geometry_msgs/Vector3[] l_p                     # linear-momentum term L_p = r_g x P, N m s, inertial frame
geometry_msgs/Vector3 l_t                       # target angular momentum (constant, torque-free), N m s, inertial frame

float64 l_b_final_norm                          # |L_b(t_f)|, N m s
float64 l_b_final_ratio                         # |L_b(t_f)| / |L_t|, dimensionless (0 is the paper's ideal case, Eq. 7)
float64 momentum_drift                          # max_k |L(t_k) - L(0)| in the re-simulated plan, N m s
bool eq6_satisfied                              # |L_bm(t_f)| <= |L_t| and L_bm(t_f) . L_t < 0 (paper Eq. 6)
