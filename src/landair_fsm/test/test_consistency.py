"""The FSM's enums, defaults and config file agree with the interfaces and the plant.

- Mode, ArmConfiguration, GoalType and GoalOutcome carry the constants of landair_msgs/Mode and
  landair_msgs/action/Mission;
- the default folded angle equals the plant's (landair_model.params), so a fold ends where the
  plant's pins can catch the arms;
- config/fsm.yaml lists exactly the node's parameters, with the built-in defaults;
- config validation names the bad parameter and its range.
"""
import math
import os

import pytest
import yaml
from landair_msgs.action import Mission
from landair_msgs.msg import Mode as ModeMsg

from landair_fsm.config import SPECS, FsmConfig, SequencerConfig
from landair_fsm.errors import ConfigError
from landair_fsm.fsm_node import PARAMS
from landair_fsm.goals import GoalOutcome, GoalType
from landair_model.modes import ArmConfiguration, Mode

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))


def test_enums_match_the_messages():
    assert {m.name: int(m) for m in Mode} == {m.name: getattr(ModeMsg, m.name) for m in Mode}
    assert {a.name: int(a) for a in ArmConfiguration} == {
        a.name: getattr(ModeMsg, f'ARMS_{a.name}') for a in ArmConfiguration}
    assert {g.name: int(g) for g in GoalType} == {g.name: getattr(Mission.Goal, g.name)
                                                  for g in GoalType}
    assert {o.name: int(o) for o in GoalOutcome} == {o.name: getattr(Mission.Result, o.name)
                                                     for o in GoalOutcome}
    consts = [n for n in dir(ModeMsg) if n.isupper() and n != 'SLOT_TYPES']
    assert len(consts) == len(Mode) + len(ArmConfiguration)


def test_default_folded_angle_is_the_plants():
    from landair_model.params import load_plant_params
    plant = load_plant_params(None).folded_angles
    assert FsmConfig.make().sequencer.folded_angles == pytest.approx(plant, abs=1e-6)
    assert FsmConfig.make().sequencer.fold_angle_tolerance < 0.05   # plant pin chamfer


def test_config_file_has_every_parameter_with_its_default():
    with open(os.path.join(ROOT, 'config', 'fsm.yaml')) as f:
        values = yaml.safe_load(f)['fsm']['ros__parameters']
    assert values.pop('use_sim_time') is True
    assert set(values) == {p.name for p in PARAMS}
    for p in PARAMS:
        expected = p.ros_default
        if isinstance(expected, list):
            assert values[p.name] == pytest.approx(expected), p.name
        else:
            assert values[p.name] == expected, p.name
    FsmConfig.make(**{k: v for k, v in values.items() if k in SPECS})


@pytest.mark.parametrize('overrides,words', [
    ({'settle_time': -0.1}, "'settle_time' = -0.1 is out of range [0, 10]"),
    ({'folded_angles': [2.0, 2.0, 2.0]}, "'folded_angles' must have 4 values"),
    ({'folded_angles': [2.0, math.nan, 2.0, 2.0]}, "'folded_angles[1]' must be finite"),
    ({'folded_angles': [2.0, 0.05, 2.0, 2.0]}, "'folded_angles[1]' = 0.05 rad must exceed"),
    ({'initial_mode': 'FLYING'}, "'initial_mode' = 'FLYING' is not one of STATIC, HOVERING"),
    ({'drive_fold_arms': 1}, "'drive_fold_arms' must be bool"),
    ({'workspace_min': [0.0, 0.0, 0.0], 'workspace_max': [1.0, -1.0, 1.0]},
     "'workspace_min[1]' (y = 0 m) must be below 'workspace_max[1]'"),
    ({'min_altitude': 0.4}, "'min_altitude' = 0.4 m must exceed 'takeoff_height' = 0.5 m"),
    ({'default_drive_speed': 20.0}, "'default_drive_speed' = 20 m/s exceeds 'max_drive_speed'"),
    ({'no_such_thing': 1.0}, 'unknown parameter(s): no_such_thing'),
])
def test_bad_configuration_names_the_parameter(overrides, words):
    with pytest.raises(ConfigError) as info:
        FsmConfig.make(**overrides)
    assert words in str(info.value), str(info.value)


def test_sub_configs_are_frozen_and_validated_on_their_own():
    cfg = SequencerConfig.make()
    with pytest.raises(Exception):
        cfg.settle_time = 1.0
    with pytest.raises(ConfigError, match='unknown parameter'):
        SequencerConfig.make(takeoff_height=1.0)
