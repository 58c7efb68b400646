"""Plant parameters: defaults equal config/plant.yaml, every value is sourced, bad files fail
naming the parameter and its range, derived quantities match the paper's numbers."""
import math
import os
import re

import pytest

from landair_model.params import (ParameterError, PlantParams, flatten_params, load_plant_params,
                                  params_from_flat)
from landair_model.terrain import TerrainParams, load_terrain_params

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
PLANT_YAML = os.path.join(ROOT, 'config', 'plant.yaml')
TERRAIN_YAML = os.path.join(ROOT, 'config', 'terrain.yaml')


def write(tmp_path, text, name='p.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_config_file_equals_builtin_defaults():
    assert load_plant_params(PLANT_YAML) == load_plant_params() == PlantParams()


def test_config_file_sets_every_parameter_and_marks_its_source():
    text = open(PLANT_YAML, encoding='utf-8').read()
    leaves = [line for line in text.splitlines()
              if re.match(r'^\s+\w+:\s*\S', line) and 'ros__parameters' not in line]
    keys = set()
    for line in leaves:
        assert re.search(r'# (paper|estimate)', line), f'unsourced value: {line.strip()}'
    section = None
    for line in text.splitlines():
        m = re.match(r'^ {4}(\w+):\s*$', line)
        if m:
            section = m.group(1)
        m = re.match(r'^ {6}(\w+):\s*\S', line)
        if m:
            keys.add(f'{section}.{m.group(1)}')
        m = re.match(r'^ {4}(\w+):\s*[-\d]', line)
        if m:
            keys.add(m.group(1))
    assert keys == set(flatten_params(PlantParams()))


def test_terrain_config_equals_defaults():
    assert load_terrain_params(TERRAIN_YAML) == TerrainParams()


def test_paper_numbers_and_derived_quantities():
    p = PlantParams()
    assert p.mass == pytest.approx(5.74 + 7.81 + 7.07)
    assert p.hover_thrust == pytest.approx(50.6, abs=0.1)
    rpm = p.hover_rotor_speed * 60.0 / (2.0 * math.pi)
    assert 2500.0 <= rpm <= 3500.0
    assert p.c_T * p.hover_rotor_speed ** 2 == pytest.approx(p.hover_thrust)
    assert 1.8 <= p.thrust_to_weight <= 2.3
    assert p.rotor_radius == pytest.approx(26 * 0.0254 / 2.0, abs=0.001)
    assert p.servos.torque_max == 8.0
    assert p.c_Q * p.max_rotor_speed ** 2 <= p.rotors.motor_torque_max
    assert p.hover_induced_velocity == pytest.approx(
        math.sqrt(p.hover_thrust / (2.0 * 1.225 * math.pi * 0.33 ** 2)))
    assert sorted(p.spin_direction) == [-1.0, -1.0, 1.0, 1.0]
    assert len(p.folded_angles) == 4 and p.folded_tilts == pytest.approx(
        (math.radians(20), math.radians(20), 0.0, 0.0))


def test_nested_and_dotted_keys_are_equivalent(tmp_path):
    nested = write(tmp_path, 'plant:\n  ros__parameters:\n    rotors:\n      c_T: 6.0e-4\n'
                   '    gravity: 9.8\n', 'a.yaml')
    dotted = write(tmp_path, "plant:\n  ros__parameters:\n    rotors.c_T: 6.0e-4\n"
                   '    gravity: 9.8\n', 'b.yaml')
    a, b = load_plant_params(nested), load_plant_params(dotted)
    assert a == b and a.c_T == 6.0e-4 and a.gravity == 9.8
    assert load_plant_params(overrides={'rotors.c_T': 6.0e-4, 'gravity': 9.8}) == a
    assert params_from_flat(flatten_params(a)) == a


@pytest.mark.parametrize('body,needle', [
    ('    rotors:\n      c_T: -1.0\n', "'rotors.c_T'"),
    ('    suspension:\n      stiffness: 0.0\n', "'suspension.stiffness'"),
    ('    servos:\n      torque_max: 1.0e+9\n', "'servos.torque_max'"),
    ('    gravity: .nan\n', "'gravity'"),
    ('    rotors:\n      spin_direction: [1.0, 1.0, 1.0]\n', "'rotors.spin_direction'"),
    ('    rotors:\n      spin_direction: [1.0, 0.5, -1.0, -1.0]\n', "'rotors.spin_direction'"),
    ('    chassis:\n      wheel_radius: fast\n', "'chassis.wheel_radius'"),
])
def test_out_of_range_or_mistyped_values_fail_naming_parameter_and_range(
        tmp_path, body, needle):
    path = write(tmp_path, 'plant:\n  ros__parameters:\n' + body)
    with pytest.raises(ParameterError) as info:
        load_plant_params(path)
    msg = str(info.value)
    assert needle in msg
    assert re.search(r'\[.*\]|-1 or \+1', msg), msg


def test_range_message_states_the_bounds(tmp_path):
    path = write(tmp_path, 'plant:\n  ros__parameters:\n    body:\n      total_mass: 0.5\n')
    with pytest.raises(ParameterError, match=r"'body.total_mass'.*\[1.0, 200.0\] kg"):
        load_plant_params(path)


@pytest.mark.parametrize('body,needle', [
    ('    rotors:\n      c_t: 5.0e-4\n', "'rotors.c_t'"),
    ('    rotor:\n      c_T: 5.0e-4\n', "'rotor.c_T'"),
    ('    mass: 20.0\n', "'mass'"),
])
def test_unknown_keys_fail_naming_them(tmp_path, body, needle):
    path = write(tmp_path, 'plant:\n  ros__parameters:\n' + body)
    with pytest.raises(ParameterError, match=re.escape(needle)):
        load_plant_params(path)


@pytest.mark.parametrize('text', ['other:\n  ros__parameters: {}\n', 'plant: [1, 2]\n',
                                  'plant:\n  params: {}\n', 'plant: {ros__parameters: [1]}\n',
                                  'plant: [\n'])
def test_malformed_files_fail(tmp_path, text):
    with pytest.raises(ParameterError):
        load_plant_params(write(tmp_path, text))


def test_missing_file_fails(tmp_path):
    with pytest.raises(ParameterError, match='does not exist'):
        load_plant_params(str(tmp_path / 'nope.yaml'))


def test_cross_field_constraints():
    with pytest.raises(ParameterError, match='ground_effect_z_min'):
        load_plant_params(overrides={'rotors.ground_effect_z_min': 0.05})
    with pytest.raises(ParameterError, match='thrust-to-weight'):
        load_plant_params(overrides={'rotors.max_speed': 300.0})
    with pytest.raises(ParameterError, match='stroke_max'):
        load_plant_params(overrides={'suspension.stroke_max': 0.5})
    with pytest.raises(ParameterError, match='pivot'):
        load_plant_params(overrides={'arms.pivot_x': 0.7})


def test_terrain_subtree_is_left_to_terrain_params(tmp_path):
    path = write(tmp_path, 'plant:\n  ros__parameters:\n    terrain:\n      slope_deg: 10.0\n'
                 '    gravity: 9.81\n')
    assert load_plant_params(path) == PlantParams()
    assert load_terrain_params(path).slope_deg == 10.0


@pytest.mark.parametrize('over,needle', [
    ({'slope_deg': 36.0}, "'terrain.slope_deg'"),
    ({'friction_slope': -0.1}, "'terrain.friction_slope'"),
    ({'roughness_class': 'Z'}, "'terrain.roughness_class'"),
    ({'seed': 1.5}, "'terrain.seed'"),
    ({'roughness_grid_points': 1000}, "'terrain.roughness_grid_points'"),
    ({'slope_angle': 3.0}, "'terrain.slope_angle'"),
])
def test_bad_terrain_parameters_fail_naming_them(over, needle):
    with pytest.raises(ParameterError, match=re.escape(needle)):
        load_terrain_params(overrides=over)


def test_terrain_roughness_class_spellings():
    assert TerrainParams(roughness_class='none').roughness_class is None
    assert TerrainParams(roughness_class='c').roughness_class == 'C'
