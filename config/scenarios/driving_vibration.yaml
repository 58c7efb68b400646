# SPEC 5.3: driving at 1 m/s on rough ground (ISO 8608 class C), arms folded vs unfolded (the
# FSM drives in the configuration it starts in: drive_fold_arms false), on the flat and up a
# 28 deg field slope that begins 2 m ahead. (Downhill at 28 deg the drive controller does not
# hold 1 m/s: the robot runs away and overturns at the foot of the slope, so the slope case
# drives uphill.) Metric: mean vertical displacement of the four motors (rotor hubs) about their
# own straight-line trend, over the DRIVE interval after the first 3 s.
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
  x_m: 0.0
  yaw_deg: 0.0
  arms: folded
mission:
  - goal: DRIVE_TO
    target: [12.0, 0.0]
    speed: 1.0
    timeout_s: 40.0
sweep:
  arms: [folded, unfolded]
  slope_deg: [0.0, 28.0]
  seeds: 1
metrics:
  drive_skip_s: 3.0
limits:
  max_sim_time_s: 60.0
  tail_s: 1.0
