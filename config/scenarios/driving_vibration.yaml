# SPEC 5.3: driving at 1 m/s on rough ground (ISO 8608 class C), arms folded vs unfolded (the
# FSM drives in the configuration it starts in: drive_fold_arms false), on the flat and on a
# 28 deg field slope. The robot starts at x = 14 m facing -x and drives to x = 0; with a slope,
# the ground rises for x > 2 m, so it drives downhill: a rear-wheel-driven car cannot climb
# 28 deg on mu = 0.9 (m g sin 28 = 0.47 m g exceeds mu times the rear axle load, ~0.4 m g).
# Metric: mean vertical displacement of the four motors (rotor hubs) about their trend.
name: driving_vibration
description: Vibration while driving at 1 m/s on class C road, arms folded vs unfolded.
kind: driving
controllers: [pid]
seed: 0
terrain:
  slope_deg: 0.0
  slope_start_m: 2.0
  roughness_class: C
initial:
  x_m: 14.0
  yaw_deg: 180.0
  arms: folded
mission:
  - goal: DRIVE_TO
    target: [0.0, 0.0]
    yaw_deg: 180.0
    speed: 1.0
    timeout_s: 60.0
sweep:
  arms: [folded, unfolded]
  slope_deg: [0.0, 28.0]
  seeds: 1
metrics:
  drive_skip_s: 3.0
limits:
  max_sim_time_s: 90.0
