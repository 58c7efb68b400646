"""The short full mission that the mission and pure-loop tests share (run once per session).

``short_mission()`` is config/scenarios/full_mission.yaml on a 10 deg slope with shorter
distances: drive 2 m, unfold and take off to 2 m, fly 2.5 m towards the slope, hover 0.5 s,
land 0.5 m up the slope, fold and drive 0.8 m on. ``mission_run(controller, root)`` runs it once
per controller with the real executables as separate processes, or with fsm, planner and
controller in the control container (cached for the session).
``drive_scenario_file(path, name, target_x)`` writes a one-goal variant (fusion only, DRIVE_TO
(target_x, 0) at 1 m/s) for the tests that kill or orphan a running stack.
"""
import copy
import functools
import os

import yaml

from landair_bringup.scenario import parse_scenario, scenario_dir

SLOPE_DEG = 10.0


def short_mission():
    with open(os.path.join(scenario_dir(), 'full_mission.yaml'), encoding='utf-8') as f:
        data = yaml.safe_load(f)
    data = copy.deepcopy(data)
    data['name'] = 'short_mission'
    data['terrain'].update(slope_deg=SLOPE_DEG, slope_start_m=6.0)
    data['mission'] = [
        {'goal': 'DRIVE_TO', 'target': [2.0, 0.0], 'speed': 1.5},
        {'goal': 'TAKEOFF', 'altitude': 2.0},
        {'goal': 'FLY_TO', 'target': [4.0, 0.0], 'altitude': 2.0},
        {'goal': 'HOVER', 'hover_time': 0.5},
        {'goal': 'LAND', 'target': [6.5, 0.0], 'after_s': 0.5},
        {'goal': 'DRIVE_TO', 'target': [7.3, 0.0], 'speed': 0.5},
    ]
    data['limits'] = {'max_sim_time_s': 90.0, 'stall_timeout_s': 30.0, 'tail_s': 1.0}
    return parse_scenario(data, 'tests/support/mission_runs.py')


def drive_scenario_file(path, name, target_x):
    """Write full_mission.yaml as a driving scenario ``name`` with the one goal DRIVE_TO
    (target_x, 0) m at 1 m/s, fusion only, to path (a pathlib.Path); return path."""
    with open(os.path.join(scenario_dir(), 'full_mission.yaml'), encoding='utf-8') as f:
        data = yaml.safe_load(f)
    data['name'] = name
    data['kind'] = 'driving'
    data['controllers'] = ['fusion']
    data['mission'] = [{'goal': 'DRIVE_TO', 'target': [target_x, 0.0], 'speed': 1.0}]
    path.write_text(yaml.safe_dump(data))
    return path


def mission_run(controller, root, layout='separate'):
    """(RunSpec, RunResult) of the short mission with ``controller``, processes backend in
    ``layout`` (mission.LAYOUTS: every node its own process, or the control container); run
    once per (controller, root, layout) in a session, however the arguments are spelled (a
    cache on this function would key ``mission_run(c, r)`` and ``mission_run(c, r,
    'separate')`` apart and run the second into the first one's folder)."""
    return _mission_run(controller, str(root), layout)


@functools.lru_cache(maxsize=None)
def _mission_run(controller, root, layout):
    from landair_bringup.mission import run_stack
    run = short_mission().runs(controllers=[controller])[0]
    out = os.path.join(root, run.run_id if layout == 'separate' else f'{run.run_id}-{layout}')
    result = run_stack(run, out, say=print, layout=layout)
    return run, result
