# Terrain of the plant: the plant node's terrain parameters, a --params-file for it
#   install/landair_sim/lib/landair_sim/plant --ros-args --params-file config/terrain.yaml
# and the defaults of landair_model.terrain.TerrainParams (load_terrain_params reads this file;
# the roughness grid's resolution, size and band limit are TerrainParams fields only).
plant:
  ros__parameters:
    slope_deg: 0.0                 # deg, ramp angle, 0..35 (paper experiments: 10 and 30)
    slope_heading: 0.0             # rad, uphill direction of the ramp (0 = world +x)
    slope_start: 5.0               # m, distance from the origin along the heading where the ramp begins
    roughness_class: none          # ISO 8608 class A..H, or none for smooth ground
    friction_flat: 0.9             # estimate: rubber on dry asphalt
    friction_slope: 0.9            # estimate: same surface on the ramp
    seed: 0                        # roughness generator seed (and of the scenario disturbance)
