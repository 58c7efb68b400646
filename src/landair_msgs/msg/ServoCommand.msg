# Arm servo command, published by the FSM's servo sequencer, applied by the plant.
# Arm order FL, FR, RL, RR.

std_msgs/Header header                 # stamp: simulation time the command is for
uint64 step                            # lockstep step index k this command answers
float64[4] fold_target                 # rad, fold servo target angle, 0 = unfolded for flight
bool[4] lock_engage                    # true = drive the lock pin in, false = retract it
