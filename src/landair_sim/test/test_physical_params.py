"""config/plant.yaml is a --params-file of the plant's physical parameters
(landair_sim.physical_params): ROS's own parser reads it into parameters that PARAMS declares
(names, types and ranges accepted), and they give the built-in PlantParams; a value given on the
node overrides the plant_config file, which overrides the defaults."""
import os

import pytest
from rclpy.parameter import Parameter

from landair_common.params_ros import ConfigError, declare
from landair_common.stack_node import StackNode
from landair_common.testing import private_context
from landair_model.params import PlantParams, flatten_params
from landair_sim import physical_params

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
PLANT_YAML = os.path.join(ROOT, 'config', 'plant.yaml')


def _declared(context, **kwargs):
    """(values declare reads back, the parameters the node was given) of a 'plant' node."""
    node = StackNode('plant', context=context, **kwargs)
    try:
        values = declare(node, physical_params.PARAMS)
        given = {name: p.value for name, p in node.given_parameters().items()}
        return values, given
    finally:
        node.destroy_node()


def test_every_field_is_a_parameter_with_the_fields_default():
    defaults = flatten_params(PlantParams())
    assert {p.name for p in physical_params.PARAMS} == set(defaults)
    for p in physical_params.PARAMS:
        assert p.ros_default == defaults[p.name], p.name


def test_plant_yaml_loads_as_a_params_file_and_gives_the_defaults(ros_domain):
    with private_context() as context:
        values, given = _declared(context, cli_args=['--ros-args', '--params-file', PLANT_YAML])
    assert set(given) == physical_params.NAMES          # the file sets every parameter
    assert physical_params.plant_params('', given) == PlantParams()
    assert physical_params.plant_params('', values) == PlantParams()


def test_given_values_override_the_plant_config_file(tmp_path, ros_domain):
    path = tmp_path / 'heavy.yaml'
    path.write_text('plant:\n  ros__parameters:\n    body:\n      total_mass: 22.0\n'
                    '    rotors:\n      c_T: 6.0e-4\n')
    with private_context() as context:
        _, given = _declared(context, parameter_overrides=[Parameter('rotors.c_T', value=5.5e-4)])
    params = physical_params.plant_params(str(path), given)
    assert params.body.total_mass == 22.0 and params.rotors.c_T == 5.5e-4
    assert params.rotors.c_Q == PlantParams().rotors.c_Q


def test_a_value_out_of_range_is_refused_naming_it(ros_domain):
    with private_context() as context:
        with pytest.raises(ConfigError, match="'body.total_mass'"):
            _declared(context, parameter_overrides=[Parameter('body.total_mass', value=500.0)])
