# Arm servo command, published by the FSM's servo sequencer, applied by the plant.
# Arm order FL, FR, RL, RR.

std_msgs/Header header                 # stamp: simulation time the command is for
uint64 step                            # lockstep step index k this command answers
uint32 run_id                          # run_id of the PlantState answered (0 = unknown, a hand tool)
uint32 source_id                       # the sender's incarnation (nonzero, new at every start;
                                       # 0 = a hand tool): the plant follows one source per topic
float64[4] fold_target                 # rad, fold servo target angle, 0 = unfolded for flight
bool[4] lock_engage                    # true = drive the lock pin in, false = retract it
