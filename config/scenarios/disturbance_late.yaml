# Issue 18's harder case of SPEC 5.2: the same random-direction forces of 40 / 60 / 80 N, but
# starting 1 s before the touchdown of the same run undisturbed (same controller, slope and
# seed; the orchestra runs that twin in the pure loop first, execute.resolve_disturbance) and
# acting until the touchdown: the last second of the approach, where the attitude must already
# match the slope and no time is left to recover. Not in the default set of experiments.py.
name: disturbance_late
description: Slope landing with random CoM forces of 40, 60 and 80 N in the last second before touchdown.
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
  before_touchdown_s: 1.0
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
    at_s: 10.0                   # absolute, as in disturbance_sweep
    timeout_s: 30.0
sweep:
  slope_deg: [10.0, 30.0]
  disturbance_n: [0.0, 40.0, 60.0, 80.0]   # 0 = the undisturbed reference (one seed)
  seeds: 10
limits:
  max_sim_time_s: 60.0
