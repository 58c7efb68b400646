# Jerk-limited trajectory of the centre of mass from the JLT planner (ruckig), published when the
# planner replans. Sample it exactly from its segments (see JerkSegment).

std_msgs/Header header                 # stamp: simulation time of planning; frame_id: "odom"
uint64 step                            # lockstep step index at which it was planned
uint32 revision                        # increments with every new trajectory (0 = none yet)
uint32 goal_id                         # the FSM goal this trajectory serves
builtin_interfaces/Time start_time     # simulation time of t = 0
float64 duration                       # s, total duration T
float64 jerk_cost                      # m^2/s^6, J = (1/T) integral of |j(t)|^2 dt
bool feasible                          # true when every check below passed
bool thrust_ok                         # f_min <= f(t) <= f_max along the whole trajectory
bool body_rate_ok                      # |omega(t)| <= omega_max along the whole trajectory
float64 min_thrust                     # N, smallest collective thrust along the trajectory
float64 max_thrust                     # N, largest collective thrust along the trajectory
float64 max_body_rate                  # rad/s, largest body-rate norm along the trajectory
uint32 candidates                      # number of candidates evaluated
string reason                          # why it is infeasible, or which candidate won
geometry_msgs/Point touchdown_point    # m, planned touchdown point (landing trajectories)
float64 touchdown_pitch                # rad, body pitch implied at touchdown
JerkSegment[] segments
