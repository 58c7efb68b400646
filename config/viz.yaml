# Parameters of the `viz` node (landair_sim.viz_node): robot and terrain markers for Foxglove.
# Identical to the built-in defaults. The terrain values must match the plant node's (same names).
viz:
  ros__parameters:
    plant_config: ''             # plant parameter YAML for the geometry ('' = built-in defaults)
    rate_hz: 25.0                # Hz of simulation time, robot markers (0.1..1000)
    terrain_period: 1.0          # s of simulation time between terrain re-publications (0.01..3600)
    terrain_extent: 15.0         # m, half side of the square terrain patch (0.5..500)
    terrain_center_x: 0.0        # m, patch centre in odom x
    terrain_center_y: 0.0        # m, patch centre in odom y
    terrain_resolution: 0.5      # m, mesh spacing on rough terrain (smooth terrain is meshed exactly)
    seed: 0                      # roughness seed, as the plant's
    slope_deg: 0.0               # deg, as the plant's (0..35)
    slope_heading: 0.0           # rad, as the plant's (-pi..pi)
    slope_start: 5.0             # m, as the plant's
    roughness_class: none        # ISO 8608 class A..H or none, as the plant's
    pin_engaged_min: 1.0         # pin travel counted as engaged (rotor disc colour), as the plant's
