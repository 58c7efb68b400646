# SPEC 5.2: undisturbed, and random-direction forces at the CoM of 40 / 60 / 80 N, 10 seeds per
# controller, slope and level. The force (direction drawn from the plant's seeded generator)
# acts from the start of the LAND goal until the touchdown (the first step with all four wheels
# in contact), whenever each controller gets there: both are disturbed over the same phase of
# their landing, the whole approach, and never while standing on the slope afterwards. (Until
# issue 18 it acted for the first 5 s after LAND: the PID's whole approach, but only the first
# 5 of fusion's then 8 s.) The LAND goal has an absolute start time (at_s), so the onset is a
# fixed simulation time known before the run starts. summary.json records per run the onset,
# end, magnitude and direction read back from the plant states.
name: disturbance_sweep
description: Slope landing under random CoM forces of 40, 60 and 80 N on 10 and 30 deg slopes.
kind: landing
controllers: [fusion, pid]
seed: 0
terrain:
  slope_deg: 10.0
  slope_start_m: 3.0
initial:
  arms: unfolded
disturbance:
  force_n: 40.0
  start_at: land
  until_touchdown: true
mission:                         # the geometry of slope_landing_10 / _30
  - goal: TAKEOFF
    altitude: 3.0
  - goal: FLY_TO
    target: [2.0, 0.0]
    altitude: 3.0
  - goal: HOVER
    hover_time: 1.0
  - goal: LAND
    label: land
    target: [5.0, 0.0]
    at_s: 10.0                   # absolute: the disturbance starts at the same step
    timeout_s: 30.0
sweep:
  slope_deg: [10.0, 30.0]
  disturbance_n: [0.0, 40.0, 60.0, 80.0]   # 0 = the undisturbed reference (one seed)
  seeds: 10
limits:
  max_sim_time_s: 60.0
