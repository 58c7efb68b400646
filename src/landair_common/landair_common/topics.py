"""Topic names of the landair stack (SPEC section 6). Nodes and tests import them from here."""

CLOCK = '/clock'
ODOM = '/landair/odom'
JOINT_STATES = '/landair/joint_states'
IMU = '/landair/imu'
DISTURBANCE = '/landair/disturbance'
PLANT_STATE = '/landair/plant_state'
SERVO_FEEDBACK = '/landair/servo_feedback'
ACTUATOR_COMMAND = '/landair/actuator_command'
SERVO_COMMAND = '/landair/servo_command'
MODE = '/landair/mode'
TRAJECTORY = '/landair/trajectory'
PLANNER_STATUS = '/landair/planner_status'
DIAGNOSTICS = '/diagnostics'
MARKERS = '/landair/markers'
MISSION_ACTION = '/landair/mission'
TF = '/tf'
TF_STATIC = '/tf_static'
ROBOT_DESCRIPTION = '/robot_description'

# Every topic the stack publishes, recorded by default.
ALL = (CLOCK, ODOM, JOINT_STATES, IMU, DISTURBANCE, PLANT_STATE, SERVO_FEEDBACK,
       ACTUATOR_COMMAND, SERVO_COMMAND, MODE, TRAJECTORY, PLANNER_STATUS, DIAGNOSTICS, MARKERS,
       TF, TF_STATIC, ROBOT_DESCRIPTION)
