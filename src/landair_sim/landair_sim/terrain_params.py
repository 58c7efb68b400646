"""The terrain's node parameters, declared alike by the plant and the viz node (so one YAML or one
set of -p overrides configures both the same way), with every default and range taken from
landair_model.terrain.TerrainParams, their only owner. Pure: no rclpy (Param is a plain record).
"""
import dataclasses

from landair_common.params_ros import Param
from landair_model.terrain import ISO_CLASSES, TerrainParams

ROUGHNESS = ('none',) + tuple(ISO_CLASSES)
_FIELDS = {f.name: f for f in dataclasses.fields(TerrainParams)}


def _ranged(name, description):
    """The node parameter of TerrainParams field ``name``: its default and its range."""
    field = _FIELDS[name]
    return Param(name, field.default, description, *field.metadata['range'])


SHAPE = (
    _ranged('seed', 'seed of terrain roughness and random disturbances'),
    _ranged('slope_deg', 'terrain slope angle, deg'),
    _ranged('slope_heading', 'yaw of the steepest ascent of the slope, rad'),
    _ranged('slope_start', 'distance from the origin along the heading to the slope foot, m'),
    Param('roughness_class', 'none', 'ISO 8608 road class', choices=ROUGHNESS),
)
FRICTION = (
    _ranged('friction_flat', 'tire-ground friction coefficient on the flat'),
    _ranged('friction_slope', 'tire-ground friction coefficient on the slope'),
)
