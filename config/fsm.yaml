# Parameters of the landair FSM node (`fsm` executable, landair_fsm.fsm_node).
# Identical to the built-in defaults (a test checks it). SI units; per-arm lists are
# FL, FR, RL, RR. Run: fsm --ros-args --params-file config/fsm.yaml
fsm:
  ros__parameters:
    # the plant owns /clock; every node runs on simulation time
    use_sim_time: true
    # ==== sequencer: unlock -> fold/unfold -> lock, pair by pair
    # fold angle of each arm in the drive configuration FL, FR, RL, RR, rad; must equal the plant's
    # params.folded_angles [0.05, 3.14159]
    folded_angles: [2.37506, 2.37506, 2.37506, 2.37506]
    # arm angle within this of its target counts as there, rad (inside the plant pin chamfer's 0.05
    # rad) [0.0001, 0.5]
    fold_angle_tolerance: 0.03
    # arm rate below this counts as still, rad/s [0.0001, 2]
    fold_rate_tolerance: 0.05
    # arm must stay at target and still this long before locking, s [0, 10]
    settle_time: 0.2
    # time for the pins of a pair to report retracted, s [0.01, 120]
    unlock_timeout: 2.0
    # time for a pair of arms to reach and settle at the target, s [0.01, 300]
    move_timeout: 8.0
    # time for the pins of a pair to report engaged, s [0.01, 120]
    lock_timeout: 2.0
    # ground speed below which the robot counts as stopped, m/s [0.001, 2]
    standstill_speed: 0.05
    # time to come to a standstill before a transform, s [0.01, 600]
    standstill_timeout: 15.0
    # servo feedback older than this (simulation time) counts as lost, s [0.001, 10]
    servo_feedback_timeout: 0.1
    # ==== land detector and takeoff threshold
    # height above ground (centre of mass) above which TAKEOFF counts as done, m [0.05, 10]
    takeoff_height: 0.5
    # mean suspension compression of the four wheels that shows weight on the wheels, m [0, 0.5]
    land_min_stroke: 0.002
    # wheels in contact that a touchdown needs (3: a robot that turned on a steep slope may rest with its uphill wheel unloaded at full strut extension) [3, 4]
    land_min_wheels: 3
    # vertical speed below which touchdown settled, m/s [0.001, 5]
    land_max_vertical_speed: 0.15
    # roll/pitch rate below which touchdown settled (PX4 LNDMC_ROT_MAX 20 deg/s), rad/s [0.001, 20]
    land_max_rotation_rate: 0.35
    # dwell of any wheel contact before ground contact, s [0, 10]
    land_contact_time: 0.05
    # dwell of all-wheels contact, compression and low speed before maybe-landed, s [0, 10]
    land_maybe_time: 0.1
    # dwell of maybe-landed before landed, s [0, 30]
    land_confirm_time: 0.5
    # a stage is left only after its condition failed this long (hysteresis), s [0, 30]
    land_release_time: 0.3
    # ==== goal limits (validation)
    # lower corner of the goal box in odom, m [-1e+06, 1e+06]
    workspace_min: [-500.0, -500.0, -50.0]
    # upper corner of the goal box in odom, m [-1e+06, 1e+06]
    workspace_max: [500.0, 500.0, 200.0]
    # lowest goal altitude above ground (TAKEOFF, FLY_TO, HOVER), m [0.05, 1000]
    min_altitude: 1.0
    # highest goal altitude above ground, m [0.1, 10000]
    max_altitude: 50.0
    # highest accepted flight speed (SPEC section 1), m/s [0.01, 100]
    max_flight_speed: 7.47
    # highest accepted driving speed (SPEC section 1), m/s [0.01, 100]
    max_drive_speed: 15.1
    # steepest accepted landing slope (35 deg), rad [0, 1.2]
    max_slope_angle: 0.610865
    # longest accepted HOVER duration, s [0, 1e+06]
    max_hover_time: 3600.0
    # ==== mission semantics
    # cruise speed of FLY_TO and LAND when the goal says 0, m/s [0.01, 100]
    default_flight_speed: 2.0
    # cruise speed of DRIVE_TO when the goal says 0, m/s [0.01, 100]
    default_drive_speed: 1.0
    # climb speed of TAKEOFF when the goal says 0, m/s [0.01, 100]
    default_climb_speed: 1.0
    # distance to a flight target that counts as arrived, m [0.01, 100]
    arrival_tolerance: 0.3
    # speed below which an arrived flight counts as settled, m/s [0.001, 100]
    arrival_speed: 0.3
    # horizontal distance to a drive target that counts as arrived, m [0.01, 100]
    drive_arrival_tolerance: 0.5
    # ground speed below which an arrived drive is done, m/s [0.001, 100]
    drive_arrival_speed: 0.3
    # height above ground below which TRAJECTORY_PLANNING hands over to LANDING, m [0.05, 100]
    landing_handover_height: 1.0
    # time to climb above takeoff_height before giving up, s [0.1, 3600]
    takeoff_timeout: 30.0
    # DRIVE_TO folds unfolded arms first (false: drive as they are)
    drive_fold_arms: true
    # mode at start; HOVERING for runs that start in the air (STATIC | HOVERING)
    initial_mode: STATIC
    # ==== node: feedback source, stream watchdog, action feedback, diagnostics
    # where the sequencer reads servo feedback: the PlantState (reproducible) or
    # /landair/servo_feedback (plant_state | servo_feedback)
    servo_feedback_source: plant_state
    # plant_state source: pin travel at or above which a pin counts as engaged, 1 (the plant's own
    # pin_engaged is travel >= 1) [0.5, 1]
    pin_engaged_threshold: 1.0
    # plant_state source: pin travel at or below which a pin counts as retracted, 1 (the plant's
    # own pin_retracted is travel <= 0) [0, 0.5]
    pin_retracted_threshold: 0.0
    # wall seconds without a PlantState before the stream counts as lost [0.05, 3600]
    state_timeout: 10.0
    # simulated seconds between Mission feedback messages (and on every mode change) [0, 3600]
    feedback_period: 0.1
    # wall seconds between /diagnostics messages [0.05, 3600]
    diagnostics_period: 1.0
