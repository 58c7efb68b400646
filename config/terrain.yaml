# Terrain of the plant (landair_sim.terrain.TerrainParams); same node as config/plant.yaml.
plant:
  ros__parameters:
    terrain:
      slope_deg: 0.0                 # deg, ramp angle, 0..35 (paper experiments: 10 and 30)
      slope_heading: 0.0             # rad, uphill direction of the ramp (0 = world +x)
      slope_start: 5.0               # m, distance from the origin along the heading where the ramp begins
      roughness_class: none          # ISO 8608 class A..H, or none for smooth ground
      friction_flat: 0.9             # estimate: rubber on dry asphalt
      friction_slope: 0.9            # estimate: same surface on the ramp
      seed: 0                        # roughness generator seed
      roughness_resolution: 0.05     # m, grid spacing of the roughness field
      roughness_grid_points: 1024    # grid points per side (period 51.2 m)
      roughness_n_max: 2.83          # cycles/m, upper band limit (ISO 8608)
