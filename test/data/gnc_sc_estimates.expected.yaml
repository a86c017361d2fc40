# Expected outputs of ff-planner-node for the bag gnc_sc_estimates (tools/make_test_bag.py),
# replayed at rate 0.5 with /clock into the node on sim time, default parameters but
# min_replan_period_s = 60 (so only the first estimate is planned).
# Measured 2026-12-14 with test/ros/test_bag_regression.py:run_replay on the dev machine:
#   first plan: solved, t_f = 3.745 s, |L_b(t_f)| = 2.8e-5 N m s, final joints
#   [-6.915, 31.649, 11.097, -51.03] deg, L_t z = -50.80 N m s (noisy rate estimate).
#   (With the default 5 s period a second plan, 5 s later in sim time, was infeasible: the
#   nozzle has turned 25 deg further away by then.)
# Tolerances cover solver and platform variation, not behaviour changes (tightened 2026-12-15,
# issue #8: the bag and the seed are fixed, so the first plan is the same up to IPOPT/MUMPS
# round-off; a regression to a partial distribution, another t_f or other joints fails).
min_plans: 1
max_plans: 1
# The other 19 estimates wait behind the 60 s period; each one a newer estimate replaces is
# answered STATUS_SUPERSEDED (18 measured 2026-12-15; the last one is never replaced).
min_superseded: 15
# Re-measured 2026-12-15 after the NLP's 0.5 % limit back-off (issue #8): t_f = 3.739 s,
# |L_b(t_f)| = 2.7e-5 N m s, final joints [-7.094, 32.547, 9.804, -50.377] deg.
# Re-measured 2026-12-16 (issue #10, plans start in the future): the bag's target now reaches
# the paper's pose 8 s after the first estimate (tools/make_test_bag.py LEAD_S), replayed at
# rate 0.5 into a node with start_delay_s = 8 (latency allowance 1 s, not learnt): the plan
# starts at bag time 1008 s. First plan: solved, t_f = 3.679 s, |L_b(t_f)| = 2.5e-5 N m s,
# final joints [-7.100, 34.633, 6.458, -48.647] deg (the first estimate's noise propagated
# 8 s), L_t z = -50.80 N m s; 18 superseded.
t_f_s: 3.679
t_f_tol_s: 0.02
l_b_final_norm_max: 0.05       # 0.1 % of |L_t| (measured 2.8e-5): the ideal distribution
first_stamp_sec: 1008
final_joint_positions_deg: [-7.100, 34.633, 6.458, -48.647]
joint_tol_deg: 0.5
l_t_z: -50.80
l_t_tol: 0.05
