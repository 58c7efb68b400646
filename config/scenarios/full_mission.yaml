# SPEC 5.4: drive -> transform -> take off -> fly -> hover -> plan -> land on a slope -> fold ->
# drive on. The ground is flat up to x = 10 m and rises at 30 deg beyond it (heading 0 = +x).
# The robot lands facing downhill (yaw 180 deg) so it can drive on, forwards, back down to the
# flat: a rear-wheel-driven car cannot climb 30 deg on mu = 0.9 (the traction needed, m g
# sin 30 = 0.5 m g, exceeds mu times the rear axle load, about 0.45 m g).
name: full_mission
description: >-
  Full land-air mission on a 30 deg slope: drive 5 m, unfold and take off, fly onto the slope,
  hover, plan and land (jerk-limited trajectory, then the landing controller), fold and drive
  back down to the flat.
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
    target: [13.0, 0.0]          # z: the slope height there (1.73 m); altitude above it
    altitude: 2.5
    yaw_deg: 180.0
  - goal: HOVER                  # hold until the LAND goal replaces it
    hover_time: 0.0
  - goal: LAND
    target: [13.0, 0.0]          # touchdown point on the slope (z and slope from the terrain)
    yaw_deg: 180.0
    after_s: 2.0
  - goal: DRIVE_TO               # fold (unlock-fold-lock) and drive on, down to the flat
    target: [7.0, 0.0]
    yaw_deg: 180.0
    speed: 1.0
limits:
  max_sim_time_s: 200.0
  wall_timeout_s: 1800.0
  stall_timeout_s: 30.0
metrics:
  settle_window_s: 5.0
