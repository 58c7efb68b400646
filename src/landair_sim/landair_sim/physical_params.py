"""The plant's physical parameters (landair_model.params.PlantParams) as node parameters, so that
``config/plant.yaml`` is a ``--params-file`` of the plant like the other node files. Pure: no
rclpy (Param is a plain record).

``PARAMS`` has one Param per dotted field (``body.total_mass``, ``rotors.c_T``, ...,
``gravity``), its default and range read from the field, their only owner. The values a node
was given (its --params-file or -p) override the ``plant_config`` file, which overrides the
built-in defaults: ``plant_params(plant_config, given)``.
"""
import dataclasses

from landair_common.params_ros import Param
from landair_model.params import PlantParams, load_plant_params


def _param(name, field):
    meta = field.metadata
    lo, hi = meta['range']
    unit = f", {meta['unit']}" if meta['unit'] not in ('', '1') else ''
    return Param(name, field.default, f'plant parameter {name}{unit}', lo, hi,
                 length=meta.get('length'))


def _params():
    for top in dataclasses.fields(PlantParams):
        if 'range' in top.metadata:                  # gravity
            yield _param(top.name, top)
        else:                                        # a section: body, arms, rotors, ...
            for f in dataclasses.fields(top.default_factory):
                yield _param(f'{top.name}.{f.name}', f)


PARAMS = tuple(_params())
NAMES = frozenset(p.name for p in PARAMS)


def plant_params(plant_config, given):
    """PlantParams from the built-in defaults, then the YAML file ``plant_config`` ('' or None:
    none), then ``given`` ({dotted name: value}: the node's own parameters the user set; the
    others are left to the file). ParameterError names a bad value."""
    return load_plant_params(plant_config or None,
                             overrides={k: v for k, v in given.items() if k in NAMES})
