# Planner node parameters (landair_control planner_node). Every value here is the built-in
# default; limits are estimates for the simulated robot (SPEC section 4), see the README.
planner:
  ros__parameters:
    plant_config: ''  # plant parameter YAML for mass, thrust and geometry; "" = built-in
    max_velocity_xy: 6.0  # horizontal velocity limit per axis, m/s
    max_climb_speed: 1.5  # vertical velocity limit up, m/s
    max_descent_speed: 1.5  # vertical velocity limit down, m/s
    max_acceleration_xy: 7.0  # horizontal acceleration limit per axis, m/s^2
    max_acceleration_up: 3.0  # vertical acceleration limit up, m/s^2
    max_acceleration_down: 4.0  # vertical acceleration limit down, m/s^2
    max_jerk_xy: 12.0  # horizontal jerk limit per axis, m/s^3
    max_jerk_z: 8.0  # vertical jerk limit, m/s^3
    max_body_rate: 2.0  # body-rate bound along the trajectory, rad/s
    min_thrust_to_weight: 0.3  # f_min as a fraction of the weight
    max_thrust_fraction: 0.8  # f_max as a fraction of the rotors maximum thrust
    max_duration: 30.0  # longest accepted trajectory, s
    clearance_tolerance: 0.02  # allowed CoM dip below the touchdown height, m
    wheel_clearance: 0.03  # least wheel clearance before the settle segment, m
    check_all_candidates: false  # check every candidate, not only up to the winner
    # Selection: the shortest feasible duration T_min is the preferred duration; the jerk cost
    # J ranks the feasible candidates no longer than T_min (1 + duration_window). J alone falls
    # as ~T^-6 for one manoeuvre, so it always chose the slowest candidate (30 deg: 7.9 s with
    # a 6 m back-off instead of a feasible 3.0 s plan). 0.15: a jerk-limited duration scales as
    # j_max^(-1/3), so the halved-jerk family is >= 26 % slower than the full-jerk one; a
    # window below that keeps the winner within the fastest jerk family while the approach
    # speed, touchdown mode and velocity-scale variants (3-15 % apart) are ranked by J.
    duration_window: 0.15  # fraction of the shortest feasible duration, [0, 10]
    # Receding-horizon replanning (landair_control.replan): every replan_period_steps control
    # steps, if the measured state is off the reference, a new plan of the same candidate
    # family with the time left as the preferred duration. 0 = plan once per goal (default):
    # on 30 deg every replan from a disturbed state needs a new run-up for the level touchdown
    # and the approach never converged (seeds 100-102, src/landair_control/README.md).
    replan_period_steps: 0  # control steps between replan checks, [0, 100000]
    replan_min_remaining: 0.8  # no replan once less than this is left of the plan, s
    approach_speeds: [0.2, 0.3]  # candidate touchdown speeds along the normal, m/s
    settle_times: [0.4]  # candidate durations of the final zero-jerk segment, s
    velocity_scales: [1.0, 0.6]  # candidate scalings of the velocity limits
    jerk_scales: [1.0, 0.5, 0.25]  # candidate scalings of the jerk limits
    duration_scales: [1.0, 1.5]  # candidate stretches of the time-optimal duration
    touchdown_modes: ['level', 'glide']  # candidate terminal accelerations (level, glide)
