# The outcome of one planning attempt. For a PlanRequest, request_id echoes it.

uint8 STATUS_SOLVED=0               # a plan was found and passed every verification check
uint8 STATUS_INFEASIBLE=1           # the solver found no plan that meets the constraints
uint8 STATUS_TIMEOUT=2              # the solver time limit was reached
uint8 STATUS_REFUSED=3              # the input was invalid; status_text says which field and why
uint8 STATUS_VERIFICATION_FAILED=4  # a plan was found but failed re-simulation, limit or collision checks
uint8 STATUS_SUPERSEDED=5           # a newer estimate replaced this one before it was planned
uint8 STATUS_ERROR=6                # an internal error; status_text says where
uint8 STATUS_CANCELLED=7            # the plan was cancelled while it ran
uint8 STATUS_LATE=8                 # solved and verified, but ready after its planned start: not published

std_msgs/Header header              # stamp: time the result was produced; frame_id: inertial frame
string request_id                   # the PlanRequest answered; "" for plans started by an estimate
uint8 status                        # one of the STATUS_* constants above
string status_text                  # human-readable reason, naming the failing field or check

float64 solve_time_s                # wall time of both solver steps, s
float64 final_time_s                # planned manoeuvre duration t_f, s (0 if no plan; every figure is finite, 0 if not computed)
float64 final_position_error_m      # |grasp frame - grasp point| at t_f in the re-simulated plan, m
float64 final_velocity_error_mps    # |grasp frame velocity - grasp point velocity| at t_f, m/s
float64 l_b_final_norm              # |L_b(t_f)|, N m s
float64 estimate_age_s              # age of the target estimate when planning started, s
