"""The in-process composition backend (every node of the stack in one process, on one
executor, each with its own parameter overrides) runs a landing to the same recorded result as
the pure-core loop: the same metrics, read back from each run's own MCAP bag."""
from landair_bringup.execute import execute_run
from landair_bringup.scenario import find_scenario

METRICS = ('success', 'landing_time_s', 'landing_offset_m', 'max_pitch_osc_deg', 'pitch_settle_s',
           'max_suspension_stroke_m', 'suspension_settle_s', 'touchdown_vz_mps',
           'final_pitch_deg', 'mode_sequence')


def test_composed_landing_equals_the_pure_loop(tmp_path, ros_domain):
    run = find_scenario('slope_landing_10').runs(controllers=['fusion'], seeds=[0])[0]
    composed, data, result = execute_run(run, str(tmp_path / 'compose'), 'compose',
                                         say=lambda _text: None, with_viz=False)
    assert result.outcome.value == 'succeeded', composed.get('error')
    assert composed['dropped']['ok'], composed['dropped']
    assert data is not None and len(data.t) > 1000
    pure, _, _ = execute_run(run, str(tmp_path / 'pure'), 'pure', say=lambda _text: None)
    for key in METRICS:
        assert composed[key] == pure[key], (key, composed[key], pure[key])
