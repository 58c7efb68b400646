# Full state of the land-air plant at one instant of simulation time, published by the plant.
# Per-corner arrays are ordered FL, FR, RL, RR (front-left, front-right, rear-left, rear-right);
# the same order names the four arms, rotors, wheels and suspension corners.

std_msgs/Header header                 # stamp: simulation time; frame_id: world frame ("odom")
uint64 step                            # lockstep control-step index k of this state (0 at start)
uint32 run_id                          # the plant's incarnation (nonzero, new at every start): a
                                       # participant follows one run_id and ignores the others

# Rigid body (REP 103: world ENU z up, body FLU).
geometry_msgs/Pose pose                # base_link in odom: position m, orientation unit quaternion
geometry_msgs/Twist twist              # linear m/s and angular rad/s, both in base_link (body FLU)
geometry_msgs/Vector3 velocity_world   # m/s, velocity of the centre of mass in odom
geometry_msgs/Vector3 specific_force   # m/s^2, accelerometer reading in base_link (gravity excluded)

# Arms, lock pins, servos.
float64[4] arm_fold_angle              # rad, 0 = unfolded for flight, positive = towards folded
float64[4] arm_fold_rate               # rad/s
float64[4] arm_servo_torque            # N m, torque the fold servo applies now
float64[4] lock_pin                    # 1, normalized pin travel: 1.0 fully engaged, 0.0 retracted

# Rotors.
float64[4] rotor_speed                 # rad/s, actual (after motor lag), always >= 0
float64[4] rotor_thrust                # N, actual thrust including ground effect
float64[4] rotor_height                # m, rotor hub height above the terrain directly below it
float64[4] ground_effect_ratio         # 1, T_IGE / T_OGE per rotor (1.0 out of ground effect)
geometry_msgs/Point[4] rotor_position  # m, rotor hub positions in odom (moves with the arms)

# Chassis.
float64[4] wheel_speed                 # rad/s, wheel spin rate, positive = rolling forwards
float64 steering_angle                 # rad, equivalent (bicycle) front steering angle, + = left
float64[2] front_wheel_steer           # rad, actual Ackermann angles of the FL and FR wheels
float64[4] suspension_stroke           # m, spring compression from full extension, + = compressed
float64[4] suspension_rate             # m/s, compression rate
float64[4] tire_normal_force           # N, 0 when the wheel is off the ground
bool[4] wheel_contact                  # true while the tire touches the terrain

# Terrain and derived outputs.
float64 height_above_ground            # m, centre of mass height above the terrain directly below
float64 terrain_height                 # m, terrain height under the centre of mass (odom z)
geometry_msgs/Vector3 terrain_normal   # 1, unit terrain normal under the centre of mass, in odom
float64 span                           # m, largest horizontal extent of the robot (arm tips)
float64 projected_area                 # m^2, vertical projection area of the robot
float64 total_mass                     # kg
geometry_msgs/Vector3 disturbance_force   # N, external force at the centre of mass, in odom
geometry_msgs/Vector3 disturbance_torque  # N m, external torque, in base_link
