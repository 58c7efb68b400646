"""Scenario files: the shipped ones load and expand; bad ones are refused with the key named.

Pure (no ROS): validation happens before anything starts. Goal resolution is checked against
the terrain's closed form (ramp height tan(slope) * (d - slope_start), slope angle).
"""
import copy
import math
import os
import sys

import pytest
import yaml

from landair_common.process import run as run_child
from landair_bringup.scenario import (ScenarioError, find_scenario, load_scenario,
                                      parse_scenario, scenario_dir)

SHIPPED = ('full_mission', 'slope_landing_10', 'slope_landing_30', 'disturbance_sweep',
           'driving_vibration')
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

BASE = {
    'name': 'tiny',
    'kind': 'landing',
    'terrain': {'slope_deg': 10.0, 'slope_start_m': 2.0},
    'initial': {'arms': 'unfolded'},
    'mission': [
        {'goal': 'TAKEOFF', 'altitude': 2.0},
        {'goal': 'FLY_TO', 'target': [4.0, 0.0], 'altitude': 2.0},
        {'goal': 'LAND', 'label': 'land', 'target': [4.0, 0.0], 'at_s': 20.0},
    ],
}


def variant(**changes):
    data = copy.deepcopy(BASE)
    for path, value in changes.items():
        node = data
        keys = path.split('__')
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
        last = keys[-1]
        if value is KeyError:
            del node[int(last) if isinstance(node, list) else last]
        elif isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return data


@pytest.mark.parametrize('name', SHIPPED)
def test_shipped_scenarios_load_and_expand(name):
    scenario = find_scenario(name)
    runs = scenario.runs()
    assert runs and len({r.run_id for r in runs}) == len(runs), 'run ids must be unique'
    for run in runs:
        assert run.controller in ('fusion', 'pid')
        assert run.node_params('plant')['slope_deg'] == run.slope_deg


def test_full_mission_is_the_spec_sequence_on_a_30_deg_slope():
    scenario = find_scenario('full_mission')
    goals = [g.goal for g in scenario.mission]
    assert goals == ['DRIVE_TO', 'TAKEOFF', 'FLY_TO', 'HOVER', 'LAND', 'DRIVE_TO']
    assert scenario.terrain['slope_deg'] == 30.0
    assert scenario.controllers == ('fusion', 'pid')


def test_disturbance_sweep_expands_to_the_spec_matrix():
    runs = find_scenario('disturbance_sweep').runs()
    # 2 slopes x 2 controllers x (10 seeds for each of 40/60/80 N + 1 undisturbed run).
    assert len(runs) == 2 * 2 * (3 * 10 + 1)
    levels = sorted({r.disturbance_n for r in runs})
    assert levels == [0.0, 40.0, 60.0, 80.0]
    for r in runs:
        plant = r.node_params('plant')
        assert plant['disturbance_force'] == r.disturbance_n
        land = [g for g in r.goals if g.type == 'LAND'][0]
        # The onset is mid-period in the LAND goal's tick: the force and the goal start at the
        # same control step (the client sends the goal with the same mid-period start_time).
        dt = 1.0 / plant['control_rate_hz']
        assert plant['disturbance_start'] == pytest.approx(land.at_s + dt / 2, abs=1e-12)
    seeds = {r.seed for r in runs if r.disturbance_n == 60.0 and r.controller == 'pid'
             and r.slope_deg == 30.0}
    assert seeds == set(range(10))


def test_driving_vibration_drives_in_the_starting_configuration():
    runs = find_scenario('driving_vibration').runs()
    assert {r.arms for r in runs} == {'folded', 'unfolded'}
    for r in runs:
        assert r.node_params('fsm')['drive_fold_arms'] is False
        assert r.node_params('plant')['initial_arms'] == r.arms
        assert r.node_params('plant')['roughness_class'] == 'C'


@pytest.mark.parametrize('slope', [0.0, 10.0, 30.0])
def test_land_goal_resolves_onto_the_terrain(slope):
    runs = parse_scenario(variant(terrain__slope_deg=slope)).runs()
    land = [g for g in runs[0].goals if g.type == 'LAND'][0]
    # Ramp along +x from x = 2 m: h = tan(slope) * (4 - 2).
    assert land.target[2] == pytest.approx(math.tan(math.radians(slope)) * 2.0, abs=1e-12)
    assert land.slope_angle == pytest.approx(math.radians(slope), abs=1e-12)
    fly = [g for g in runs[0].goals if g.type == 'FLY_TO'][0]
    assert fly.target[2] == pytest.approx(land.target[2], abs=1e-12)


def test_seeds_only_multiply_runs_with_something_random():
    data = variant(sweep={'seeds': 5})
    assert len(parse_scenario(data).runs()) == 2          # deterministic: one seed suffices
    data = variant(sweep={'seeds': 5}, disturbance={'force_n': 40.0, 'start_at': 'land'})
    assert len(parse_scenario(data).runs()) == 10


@pytest.mark.parametrize('changes, key, words', [
    ({'colour': 'red'}, 'colour', 'unknown key'),
    ({'terrain__slope': 10.0}, 'terrain.slope', 'unknown key'),
    ({'mission__1__altitud': 2.0}, 'mission[1].altitud', 'unknown key'),
    ({'name': KeyError}, 'name', 'missing value'),
    ({'kind': KeyError}, 'kind', 'missing value'),
    ({'mission': KeyError}, 'mission', 'missing value'),
    ({'mission__1__target': KeyError}, 'mission[1].target', 'missing value'),
    ({'mission__0__altitude': KeyError}, 'mission[0].altitude', 'must be > 0'),
    ({'terrain__slope_deg': 40.0}, 'terrain.slope_deg', '[0, 35] deg'),
    ({'terrain__slope_deg': 'steep'}, 'terrain.slope_deg', 'must be a number'),
    ({'terrain__slope_deg': float('nan')}, 'terrain.slope_deg', 'out of range'),
    ({'rates__control_hz': 5.0}, 'rates.control_hz', '[10, 2000] Hz'),
    ({'disturbance': {'force_n': 900.0}}, 'disturbance.force_n', '[0, 500] N'),
    ({'controllers': ['fusion', 'lqr']}, 'controllers[1]', 'not one of fusion, pid'),
    ({'controllers': []}, 'controllers', 'non-empty list'),
    ({'seed': -1}, 'seed', 'out of range'),
    ({'initial__arms': 'half'}, 'initial.arms', 'not one of folded, unfolded'),
    ({'mission__0__goal': 'JUMP'}, 'mission[0].goal', 'not one of'),
    ({'mission__1__target': [1.0]}, 'mission[1].target', '[x, y] or [x, y, z]'),
    ({'mission__2__at_s': 10.0, 'mission__2__after_s': 1.0}, 'mission[2].at_s', 'not both'),
    ({'disturbance': {'force_n': 40.0, 'start_at': 'nowhere'}}, 'disturbance.start_at',
     "no goal is labelled 'nowhere'"),
    ({'kind': 'driving'}, 'mission', 'needs a DRIVE_TO goal'),
    ({'node_parameters': {'radar': {'x': 1}}}, 'node_parameters.radar', 'unknown node'),
    ({'sweep': {'seeds': 0}}, 'sweep.seeds', 'seed count'),
    ({'name': 'Has Spaces'}, 'name', 'must match'),
])
def test_bad_scenarios_are_refused_with_the_key_named(changes, key, words):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(variant(**changes)).runs()
    assert err.value.key == key
    assert f"'{key}'" in str(err.value) and words in str(err.value), str(err.value)


def test_start_at_needs_an_absolute_goal_start():
    data = variant(disturbance={'force_n': 40.0, 'start_at': 'land'})
    data['mission'][2].pop('at_s')
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data)
    assert err.value.key == 'disturbance.start_at' and 'at_s' in str(err.value)


def test_file_errors_name_the_file_and_key(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(variant(terrain__slope_deg=36.0)))
    with pytest.raises(ScenarioError) as err:
        load_scenario(str(path))
    assert str(path) in str(err.value) and "'terrain.slope_deg'" in str(err.value)
    dup = tmp_path / 'dup.yaml'
    dup.write_text('name: a\nkind: landing\nname: b\n')
    with pytest.raises(ScenarioError) as err:
        load_scenario(str(dup))
    assert err.value.key == 'name' and 'given twice' in str(err.value)
    with pytest.raises(ScenarioError) as err:
        find_scenario('no_such_scenario')
    assert 'full_mission' in str(err.value)


def test_run_refuses_a_bad_scenario_before_starting_anything(tmp_path):
    """landair_bringup.run exits with status 2 naming the key; nothing is started (its output
    directory is never created)."""
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(variant(mission__1__speed=99.0)))
    out = tmp_path / 'runs'
    proc = run_child([sys.executable, '-m', 'landair_bringup.run',
                      '--scenario', str(path), '--out', str(out)],
                     capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "'mission[1].speed'" in proc.stderr and '[0, 20]' in proc.stderr, proc.stderr
    assert not out.exists() or not any(out.iterdir())


def test_scenario_dir_is_config_scenarios():
    assert scenario_dir() == os.path.join(ROOT, 'config', 'scenarios')
