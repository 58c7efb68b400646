# Per-step status of the planner: its part in the lockstep protocol. The controller uses the
# trajectory with this revision for step k, so it waits until that Trajectory has arrived.

std_msgs/Header header                 # stamp: simulation time
uint64 step                            # lockstep step index k this status answers
uint32 revision                        # revision of the trajectory in force (0 = none)
bool planning                          # true while a trajectory is in force
string reason                          # last planning result or refusal reason
