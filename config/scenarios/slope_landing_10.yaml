# SPEC 5.1, 10 deg slope: take off on the flat, fly over the slope, hover, land on it.
name: slope_landing_10
description: Slope landing on 10 deg, fusion controller vs cascade PID, no disturbance.
kind: landing
controllers: [fusion, pid]
seed: 0
terrain:
  slope_deg: 10.0
  slope_start_m: 2.0
initial:
  arms: unfolded
mission:
  - goal: TAKEOFF
    altitude: 2.0
  - goal: FLY_TO
    target: [4.0, 0.0]
    altitude: 2.0
  - goal: HOVER
    hover_time: 0.0
  - goal: LAND
    label: land
    target: [4.0, 0.0]
    after_s: 2.0
limits:
  max_sim_time_s: 120.0
