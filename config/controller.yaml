# Controller node parameters (landair_control controller_node). Every value here is the
# built-in default; ranges and meanings in src/landair_control/README.md. 1.0e9 = no limit.
# Gains and limits are tuned estimates for the simulated robot (not from the paper).
controller:
  ros__parameters:
    mode: 'fusion'  # fusion = JLT trajectory + height-scheduled LQR; pid = cascade PID baseline
    plant_config: ''  # plant parameter file for the mixer geometry and mass ("" = built-in defaults)
    control_rate_hz: 250.0  # control rate of the lockstep (dt = 1 / rate), Hz
    idle_rotor_speed: 0.0
    arm_tolerance: 0.02
    pin_engaged_min: 0.99
    lqr_height: 1.0
    landing_speed: 0.8
    landing_final_speed: 0.3
    landing_slow_height: 1.0
    landing_align_radius: 1.0
    fusion_contact_ramp_time: 0.05
    # Contact collective, fraction of m g: with thrust along the slope normal the tires must
    # hold m g sin(a) by friction, so T <= m g (cos(a) - sin(a) / mu) = 0.31 m g on 30 deg
    # (mu 0.9); 0.2 leaves room for the LQR's differential thrust.
    fusion_contact_collective: 0.2
    # PX4's land-detector rule for the handover: all four wheels down, roll/pitch rate below
    # LNDMC_ROT_MAX (20 deg/s) for the settle time, then the collective ramps to zero.
    fusion_touchdown_rate: 0.35
    fusion_settle_time: 0.1
    # Rotors idle only once the CoM is also slower than this (m/s): a robot sliding across the
    # slope on its tires keeps the LQR on at zero collective against the roll (issue 18).
    fusion_settle_speed: 0.3
    fusion_release_time: 0.3
    pid_contact_ramp_time: 0.5
    pid_contact_collective: 0.4
    pid_lowering_rate: 0.3
    pid_touchdown_rate: 0.35
    overrun_time: 1.0
    overrun_fade: 0.3
    feedforward_lead: 0.08
    # Disturbance observer (issue 18): the accelerometer's force minus the thrust of the
    # measured rotor speeds, low-passed with this time constant, taken out of fusion's commanded
    # acceleration; 0 = off. 0.3 s, not 0.1: a force that sets in with the plan's run-up
    # (the largest tilt change of the plan) and a 0.1 s estimate together asked more tilt than
    # the attitude loop has authority for (rotor at zero thrust, roll past 80 deg; issue 18).
    fusion_observer_time: 0.3
    # Brake when the wheels are not driven (flight, touchdown, parked), fraction of
    # brake_torque_max: the most the loaded downhill wheel on 30 deg takes without locking
    # (a locked tire slides at ~0.65 of its peak friction, barely the pull of a 30 deg slope).
    hold_brake: 0.75
    # Over the plan's last 2 x 0.3 s fusion's horizontal feedback fades out (none in the last
    # 0.3 s), so the attitude reaches the slope's at touchdown, on slopes up to 0.28 rad (16
    # deg), where locked tires stop a touchdown slide faster than the slope pulls in the air.
    fusion_attitude_blend: 0.3
    fusion_blend_max_slope: 0.28
    # On steeper slopes, over the plan's last 0.3 s the observer's compensation of the force's
    # cross-slope part fades out, so the robot stops leaning into it and puts its four wheels
    # down together at the slope's roll (issue 18, third pass); the along-slope part stays.
    fusion_lean_release: 0.3
    cascade.pos_xy.kp: 2.0  # cascade.pos_xy PID kp
    cascade.pos_xy.ki: 0.0  # cascade.pos_xy PID ki
    cascade.pos_xy.kd: 0.0  # cascade.pos_xy PID kd
    cascade.pos_xy.i_limit: 1.0e9  # cascade.pos_xy PID i_limit
    cascade.pos_xy.out_limit: 1.0e9  # cascade.pos_xy PID out_limit
    cascade.pos_xy.d_tau: 0.0  # cascade.pos_xy PID d_tau
    cascade.pos_z.kp: 1.6  # cascade.pos_z PID kp
    cascade.pos_z.ki: 0.0  # cascade.pos_z PID ki
    cascade.pos_z.kd: 0.0  # cascade.pos_z PID kd
    cascade.pos_z.i_limit: 1.0e9  # cascade.pos_z PID i_limit
    cascade.pos_z.out_limit: 1.0e9  # cascade.pos_z PID out_limit
    cascade.pos_z.d_tau: 0.0  # cascade.pos_z PID d_tau
    cascade.vel_xy.kp: 4.0  # cascade.vel_xy PID kp
    cascade.vel_xy.ki: 1.2  # cascade.vel_xy PID ki
    cascade.vel_xy.kd: 0.0  # cascade.vel_xy PID kd
    cascade.vel_xy.i_limit: 1.5  # cascade.vel_xy PID i_limit
    cascade.vel_xy.out_limit: 6.0  # cascade.vel_xy PID out_limit
    cascade.vel_xy.d_tau: 0.0  # cascade.vel_xy PID d_tau
    cascade.vel_z.kp: 4.0  # cascade.vel_z PID kp
    cascade.vel_z.ki: 2.0  # cascade.vel_z PID ki
    cascade.vel_z.kd: 0.0  # cascade.vel_z PID kd
    cascade.vel_z.i_limit: 3.0  # cascade.vel_z PID i_limit
    cascade.vel_z.out_limit: 8.0  # cascade.vel_z PID out_limit
    cascade.vel_z.d_tau: 0.0  # cascade.vel_z PID d_tau
    cascade.rate_rp.kp: 14.0  # cascade.rate_rp PID kp
    cascade.rate_rp.ki: 4.0  # cascade.rate_rp PID ki
    cascade.rate_rp.kd: 0.0  # cascade.rate_rp PID kd
    cascade.rate_rp.i_limit: 4.0  # cascade.rate_rp PID i_limit
    cascade.rate_rp.out_limit: 40.0  # cascade.rate_rp PID out_limit
    cascade.rate_rp.d_tau: 0.0  # cascade.rate_rp PID d_tau
    cascade.rate_yaw.kp: 6.0  # cascade.rate_yaw PID kp
    cascade.rate_yaw.ki: 1.0  # cascade.rate_yaw PID ki
    cascade.rate_yaw.kd: 0.0  # cascade.rate_yaw PID kd
    cascade.rate_yaw.i_limit: 1.0  # cascade.rate_yaw PID i_limit
    cascade.rate_yaw.out_limit: 8.0  # cascade.rate_yaw PID out_limit
    cascade.rate_yaw.d_tau: 0.0  # cascade.rate_yaw PID d_tau
    cascade.att_gain: 7.0
    cascade.yaw_gain: 2.5
    cascade.max_speed_xy: 3.0
    cascade.max_climb: 1.5
    cascade.max_descent: 1.0
    cascade.max_tilt: 0.6
    cascade.tilt_margin: 0.2
    cascade.max_rate: 2.5
    cascade.max_yaw_rate: 1.0
    lqr.contact_height: 0.35
    lqr.dev_z: 0.05
    lqr.dev_vz: 0.15
    lqr.dev_tilt: 0.03
    lqr.dev_yaw: 0.15
    lqr.dev_rate: 0.25
    lqr.dev_yaw_rate: 0.5
    lqr.dev_integral: 0.05
    lqr.dev_thrust: 40.0
    lqr.dev_input: 12.0
    lqr.max_thrust_rate: 1500.0
    lqr.tilt_error_limit: 0.15
    lqr.rate_limit: 1.5
    lqr.descent_speed_limit: 0.9
    lqr.slack_weight: 10000.0
    lqr.horizon: 0.12
    lqr.integrator_limit: 0.3
    lqr.heights: [0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.3, 1.7, 2.2, 3.0]  # m, CoM heights of the gain schedule
