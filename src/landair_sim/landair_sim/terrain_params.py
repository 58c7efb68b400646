"""The terrain's node parameters, declared alike by the plant and the viz node (so one YAML or one
set of -p overrides configures both the same way), with every default taken from
landair_model.terrain.TerrainParams, their only owner. Pure: no rclpy (Param is a plain record).
"""
import math

from landair_common.params_ros import Param
from landair_model.terrain import ISO_CLASSES, TerrainParams

ROUGHNESS = ('none',) + tuple(ISO_CLASSES)
_D = TerrainParams()

SHAPE = (
    Param('seed', _D.seed, 'seed of terrain roughness and random disturbances', 0, 2 ** 31 - 1),
    Param('slope_deg', _D.slope_deg, 'terrain slope angle, deg', 0.0, 35.0),
    Param('slope_heading', _D.slope_heading, 'yaw of the steepest ascent of the slope, rad',
          -math.pi, math.pi),
    Param('slope_start', _D.slope_start,
          'distance from the origin along the heading to the slope foot, m', -1000.0, 1000.0),
    Param('roughness_class', 'none', 'ISO 8608 road class', choices=ROUGHNESS),
)
FRICTION = (
    Param('friction_flat', _D.friction_flat, 'tire-ground friction coefficient on the flat',
          0.01, 2.0),
    Param('friction_slope', _D.friction_slope, 'tire-ground friction coefficient on the slope',
          0.01, 2.0),
)
