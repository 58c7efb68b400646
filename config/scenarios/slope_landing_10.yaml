# SPEC 5.1, 10 deg slope: take off on the flat, hover 3 m above the ground 3 m before the
# touchdown point (downhill of it, facing uphill), then land on the slope. The slope rises along
# +x from x = 3 m; the touchdown point (5, 0) is 2 m up the slope. A vertical descent straight
# down onto a 30 deg slope is infeasible for the planner (the uphill wheels would touch first),
# hence the approach from the side.
name: slope_landing_10
description: Slope landing on 10 deg, fusion controller vs cascade PID, no disturbance.
kind: landing
controllers: [fusion, pid]
seed: 0
terrain:
  slope_deg: 10.0
  slope_start_m: 3.0
initial:
  arms: unfolded
mission:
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
    after_s: 1.0
    timeout_s: 30.0
limits:
  max_sim_time_s: 60.0
  tail_s: 5.0
