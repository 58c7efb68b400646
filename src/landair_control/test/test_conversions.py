"""Message conversions of the planner and controller nodes: the trajectory cache converts a
Trajectory message once and gives the same reference as a fresh conversion."""
import numpy as np

from landair_control import conversions
from landair_control.planner import planner_config_for
from landair_control.planner import JltPlanner, KinematicState
from landair_control.segments import sample
from landair_common.messages import time_msg
from landair_model.params import load_plant_params


def _trajectory_msg(revision):
    planner = JltPlanner(planner_config_for(load_plant_params()))
    plan = planner.plan_landing(KinematicState((-1.0, 0.0, 3.0), (0.0, 0.0, 0.0)),
                                (2.0, 0.0, 0.3), np.radians(10.0), 0.0, 0.0)
    assert plan.feasible, plan.reason
    return conversions.trajectory_msg(plan, revision, 7, 100, time_msg(0.4), 0.4)


def test_trajectory_ref_cache_converts_each_message_once_and_matches_a_fresh_conversion():
    cache = conversions.TrajectoryRefCache()
    msg = _trajectory_msg(1)
    first = cache.get(msg, 0.0)
    assert cache.get(msg, 0.0) is first                 # same message, same yaw: no conversion
    fresh = conversions.trajectory_ref_from_msg(msg, 0.0)
    assert (first.start_time, first.revision, first.goal_id, first.yaw) == (
        fresh.start_time, fresh.revision, fresh.goal_id, fresh.yaw)
    for t in np.linspace(0.0, fresh.segments.end_time, 25):
        for a, b in zip(sample(first.segments, t), sample(fresh.segments, t)):
            assert np.array_equal(a, b)
    turned = cache.get(msg, 0.5)                        # another yaw: converted again
    assert turned is not first and turned.yaw == 0.5
    other = cache.get(_trajectory_msg(2), 0.5)          # another message: converted again
    assert other is not turned and other.revision == 2
