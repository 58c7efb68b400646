# One piece of a piecewise-constant-jerk trajectory: on [t_start, t_start + duration) the state
# follows p(t) = p0 + v0 t + a0 t^2 / 2 + j t^3 / 6 with t measured from t_start.

float64 t_start                        # s, relative to the trajectory's start_time
float64 duration                       # s
geometry_msgs/Vector3 position         # m, p0 in odom
geometry_msgs/Vector3 velocity         # m/s, v0
geometry_msgs/Vector3 acceleration     # m/s^2, a0
geometry_msgs/Vector3 jerk             # m/s^3, constant jerk on the segment
