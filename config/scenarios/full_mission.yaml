# SPEC 5.4: drive -> transform -> take off -> fly -> hover -> plan -> land on a slope -> fold ->
# drive on. The ground is flat up to x = 10 m and rises at 30 deg beyond it (heading 0 = +x).
# The robot drives 5 m, unfolds and takes off, flies to a hover point 3 m before the touchdown
# point and 3 m above the flat (the approach the landing planner needs on a steep slope: straight
# down onto 30 deg the uphill wheels would touch first), lands facing uphill, folds its arms
# (unlock-fold-lock, rear pair first) and drives on up the slope.
name: full_mission
description: >-
  Full land-air mission on a 30 deg slope: drive 5 m, unfold and take off, fly towards the
  slope, hover, plan and land (jerk-limited trajectory, then the landing controller), fold and
  drive on up the slope.
kind: mission
controllers: [fusion, pid]
seed: 1
rates:
  physics_hz: 1000.0
  control_hz: 250.0
terrain:
  slope_deg: 30.0
  slope_heading_deg: 0.0
  slope_start_m: 10.0
  roughness_class: none
initial:
  x_m: 0.0
  y_m: 0.0
  yaw_deg: 0.0
  arms: folded
mission:
  - goal: DRIVE_TO
    target: [5.0, 0.0]
    speed: 1.5
  - goal: TAKEOFF
    altitude: 2.0
  - goal: FLY_TO
    target: [10.0, 0.0]          # z: the ground height there; altitude above it
    altitude: 3.0
  - goal: HOVER                  # hold 1 s (ends by itself; the LAND goal follows)
    hover_time: 1.0
  - goal: LAND
    target: [13.0, 0.0]          # touchdown point on the slope (z and slope from the terrain)
    after_s: 1.0
    timeout_s: 30.0
  - goal: DRIVE_TO               # fold (unlock-fold-lock) and drive on up the slope
    target: [14.5, 0.0]
    speed: 0.5
limits:
  max_sim_time_s: 150.0
  wall_timeout_s: 1800.0
  stall_timeout_s: 30.0
  tail_s: 2.0
metrics:
  settle_window_s: 5.0
