# Feedback of the eight arm servos (4 dual-axis fold servos, 4 lock-pin servos).
# Arm order FL, FR, RL, RR.

std_msgs/Header header                 # stamp: simulation time
float64[4] fold_angle                  # rad, measured arm angle, 0 = unfolded for flight
float64[4] fold_rate                   # rad/s
float64[4] fold_torque                 # N m, servo torque now (saturates at the servo limit)
bool[4] fold_saturated                 # true while the servo is at its torque limit
float64[4] lock_pin                    # 1, normalized pin travel: 1.0 engaged, 0.0 retracted
bool[4] pin_engaged                    # true when the pin is fully in (arm mechanically locked)
bool[4] pin_retracted                  # true when the pin is fully out (arm free to move)
