# Mode of the land-air robot's finite state machine (SPEC section 3), published latched
# (transient local, depth 1) by the FSM on every change and once per lockstep step.

uint8 STATIC=0
uint8 TRANSFORM=1
uint8 DRIVE=2
uint8 TAKEOFF=3
uint8 FLYING=4
uint8 HOVERING=5
uint8 TRAJECTORY_PLANNING=6
uint8 LANDING=7

uint8 ARMS_UNFOLDED=0                  # all arms at 0 rad and locked (flight configuration)
uint8 ARMS_FOLDED=1                    # all arms folded and locked (drive configuration)
uint8 ARMS_MOVING=2                    # a transform is in progress or an arm is unlocked
uint8 ARMS_UNKNOWN=3                   # no servo feedback yet, or feedback contradicts itself

std_msgs/Header header                 # stamp: simulation time
uint64 step                            # lockstep step index k this mode answers
uint8 mode                             # one of the eight state constants above
string name                            # the state's name, e.g. "HOVERING"
uint8 arm_configuration                # ARMS_* constant
string transform_step                  # active transform step, e.g. "unlock RL" ("" if none)
uint8 previous_mode                    # state before the last transition
string last_transition                 # e.g. "HOVERING -> TRAJECTORY_PLANNING"
string last_transition_reason          # why the last transition happened
string fault                           # "" when healthy, else which arm and step failed and why
bool rotors_held_idle                  # true after an in-flight arm fault, until the next accepted
                                       # goal: the controller keeps the rotors idle even once the
                                       # arms read unfolded and locked again (false otherwise)
uint32 goal_id                         # increments with every accepted mission goal (0 = none)

# Active setpoint for the controller and planner (odom frame).
geometry_msgs/Point target_position    # m
float64 target_yaw                     # rad
float64 target_speed                   # m/s, cruise speed towards the target (0 = default)
float64 slope_angle                    # rad, slope of the landing site (LANDING goals)
float64 slope_heading                  # rad, yaw of the slope's steepest ascent direction
