# Actuator command for one control period, published by the controller, applied by the plant.
# Rotor order FL, FR, RL, RR.

uint8 DRIVE_TORQUE=0                   # drive_torque is applied at the rear axle
uint8 DRIVE_WHEEL_SPEED=1              # the plant's wheel-speed loop tracks wheel_speed

std_msgs/Header header                 # stamp: simulation time the command is for
uint64 step                            # lockstep step index k this command answers
uint32 run_id                          # run_id of the PlantState answered (0 = unknown, a hand tool)
uint32 source_id                       # the sender's incarnation (nonzero, new at every start;
                                       # 0 = a hand tool): the plant follows one source per topic
float64[4] rotor_speed                 # rad/s, commanded rotor speeds, each in [0, max]
uint8 drive_mode                       # DRIVE_TORQUE or DRIVE_WHEEL_SPEED
float64 drive_torque                   # N m, total rear-axle drive torque (DRIVE_TORQUE)
float64 wheel_speed                    # rad/s, rear wheel speed target (DRIVE_WHEEL_SPEED)
float64 steering_angle                 # rad, equivalent front steering angle, + = left
float64 brake                          # 1, normalized brake command in [0, 1], 1 = full brake
