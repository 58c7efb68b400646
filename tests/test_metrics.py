"""Metrics on synthetic bags with known answers (tests/support/synthbag.py).

The bags are written with the recorder's own code and rclpy's CDR serialization; the metrics
module reads them back with mcap and its own XCDR1 decoder (landair_bringup.cdr) only. Every
expected value is closed-form.
"""
import dataclasses
import math

import numpy as np
import pytest
from mcap.writer import CompressionType

from landair_bringup.metrics import (MetricsConfig, MetricsError, drop_report,
                                     driving_metrics, fold_events, fold_order_violations,
                                     landing_metrics, lock_violations, mode_sequence,
                                     read_bag, run_metrics)
from support.synthbag import DT, LandingTruth, drive_bag, fold_bag, landing_bag

TRUTH = LandingTruth()


@pytest.fixture(scope='module')
def landing(tmp_path_factory):
    return read_bag(landing_bag(tmp_path_factory.mktemp('bags') / 'landing.mcap', TRUTH))


def test_landing_metrics_match_the_closed_form(landing):
    cfg = MetricsConfig(settle_window_s=TRUTH.settle_window, pitch_band_deg=TRUTH.pitch_band_deg,
                        stroke_band_m=TRUTH.stroke_band)
    m = landing_metrics(landing, cfg)
    assert m['problems'] == []
    assert m['landing_found']
    assert m['t_plan_s'] == pytest.approx(TRUTH.t_plan, abs=1e-9)
    # Touchdown is the first step with all four wheels down (one touched 0.1 s earlier).
    assert m['landing_time_s'] == pytest.approx(TRUTH.landing_time, abs=DT)
    # The offset uses the trajectory in force at touchdown (revision 2), not the first one.
    assert m['landing_offset_m'] == pytest.approx(TRUTH.offset, abs=1e-9)
    assert m['landing_offset_horizontal_m'] == pytest.approx(TRUTH.offset_horizontal, abs=1e-9)
    assert m['touchdown_vz_mps'] == pytest.approx(TRUTH.v_td[2], abs=1e-12)
    assert m['touchdown_vn_mps'] == pytest.approx(float(np.dot(TRUTH.v_td, TRUTH.normal)),
                                                  abs=1e-12)
    assert m['max_pitch_osc_deg'] == pytest.approx(TRUTH.pitch_amp_deg, rel=1e-6)
    assert m['pitch_settle_s'] == pytest.approx(TRUTH.pitch_settle, abs=DT)
    assert m['final_pitch_deg'] == pytest.approx(-TRUTH.slope_deg, abs=1e-6)
    assert m['final_tilt_deg'] == pytest.approx(TRUTH.slope_deg, abs=1e-6)
    assert m['max_suspension_stroke_m'] == pytest.approx(
        TRUTH.stroke_static + TRUTH.stroke_amp, rel=1e-9)
    assert m['suspension_settle_s'] == pytest.approx(TRUTH.stroke_settle, abs=DT)


def test_a_landing_holds_unless_it_slides_or_lands_far_from_the_plan(landing, tmp_path):
    m = landing_metrics(landing)
    assert m['slide_m'] == pytest.approx(0.0, abs=1e-12) and m['held']
    slid = read_bag(landing_bag(tmp_path / 's.mcap', LandingTruth(slide=0.8)))
    m = landing_metrics(slid)
    # 0.8 m straight down the slope, all of it in the landing plane.
    assert m['slide_m'] == pytest.approx(0.8, rel=1e-9)
    assert not m['held'] and any('did not hold' in p for p in m['problems'])
    assert not run_metrics(slid, 'landing')['bag_success']
    short = read_bag(landing_bag(tmp_path / 'h.mcap', LandingTruth(slide=0.3)))
    assert landing_metrics(short)['held']
    # The touchdown 0.13 m from the planned point: held with the default 1 m, not with 0.1 m.
    assert not landing_metrics(landing, MetricsConfig(max_offset_m=0.1))['held']


def test_the_settling_window_ends_when_the_robot_moves_on(tmp_path):
    # A bag that leaves STATIC (TRANSFORM) 0.3 s after touchdown: the final values come from
    # the shortened window, so the pitch has not settled yet and max osc is still the peak.
    truth = LandingTruth(t_end=10.0)
    data = read_bag(landing_bag(tmp_path / 'l.mcap', truth))
    data.modes = [m if m[0] < truth.t_touch + 0.3 else (m[0], m[1], 1, 'TRANSFORM', '', '')
                  for m in data.modes]
    m = landing_metrics(data)
    assert m['t_window_end_s'] == pytest.approx(truth.t_touch + 0.3, abs=DT)
    assert m['pitch_settle_s'] <= 0.3 + DT


def test_run_metrics_success_and_faults(landing, tmp_path):
    m = run_metrics(landing, 'landing')
    assert m['bag_success'] and m['problems'] == []
    assert m['mode_sequence'] == ['HOVERING', 'TRAJECTORY_PLANNING', 'LANDING', 'STATIC']
    assert m['dropped']['ok']
    faulty = read_bag(landing_bag(tmp_path / 'f.mcap', fault_at=2.0))
    m = run_metrics(faulty, 'landing')
    assert not m['bag_success']
    assert any('synthetic fault' in p for p in m['problems'])


def test_no_landing_is_reported_not_invented(tmp_path):
    data = read_bag(drive_bag(tmp_path / 'd.mcap'))
    m = landing_metrics(data)
    assert not m['landing_found'] and math.isnan(m['landing_time_s'])
    assert 'never entered TRAJECTORY_PLANNING' in m['problems'][0]


def test_dropped_messages_are_found_by_step_and_by_the_recorder_counts(landing, tmp_path):
    assert drop_report(landing)['ok']
    lossy = read_bag(landing_bag(tmp_path / 'lossy.mcap', drop_steps=(100, 101, 500)))
    rep = drop_report(lossy)
    assert not rep['ok']
    assert rep['missing'] == {'/landair/actuator_command': [100, 101, 500]}
    assert 'received 2501 != written 2498' in rep['recorder']['/landair/actuator_command']


def test_motor_vertical_displacement_of_whole_cosine_periods(tmp_path):
    amps = (0.004, 0.006, 0.008, 0.010)
    data = read_bag(drive_bag(tmp_path / 'd.mcap', amplitude=amps))
    m = driving_metrics(data, MetricsConfig(drive_skip_s=2.0))
    assert m['drive_found']
    # mean |A cos| over whole periods = 2A/pi; the linear climb is removed by the fit.
    expected = [1000.0 * 2.0 * a / math.pi for a in amps]
    assert m['motor_vertical_disp_each_mm'] == pytest.approx(expected, rel=5e-3)
    assert m['motor_vertical_disp_mm'] == pytest.approx(np.mean(expected), rel=5e-3)
    assert m['drive_interval_s'][0] == pytest.approx(3.0, abs=DT)
    assert m['drive_mean_speed_mps'] == pytest.approx(1.0, rel=1e-9)


def test_fold_order_and_lock_pins(tmp_path):
    good = read_bag(fold_bag(tmp_path / 'good.mcap'))
    events = fold_events(good)
    unfold = [e for e in events if e['direction'] == 'unfold']
    fold = [e for e in events if e['direction'] == 'fold']
    assert sorted(e['arm'] for e in unfold[:2]) == ['fl', 'fr'], 'front unfolds first'
    assert sorted(e['arm'] for e in fold[:2]) == ['rl', 'rr'], 'rear folds first'
    assert fold_order_violations(good) == []
    checked, bad = lock_violations(good)
    assert checked > 0 and bad == []
    assert mode_sequence(good) == ['DRIVE', 'TRANSFORM', 'TAKEOFF', 'FLYING', 'HOVERING',
                                   'TRAJECTORY_PLANNING', 'LANDING', 'STATIC', 'TRANSFORM',
                                   'DRIVE']
    wrong = read_bag(fold_bag(tmp_path / 'wrong.mcap', wrong_order=True))
    problems = fold_order_violations(wrong)
    # The front pair leaves 0 by the 0.05 rad tolerance at 12 + 0.05 / (1.57 / 0.8) s, long
    # before the rear pair reaches within 0.05 rad of folded at 13.8 - 0.05 / (1.57 / 0.8) s.
    assert len(problems) == 1, problems
    assert problems[0] == 'fold: FL/FR started at 12.028 s before RL/RR finished at 13.776 s'
    loose = read_bag(fold_bag(tmp_path / 'loose.mcap', unlocked_while='HOVERING'))
    checked, bad = lock_violations(loose)
    assert bad and {b[1] for b in bad} == {'HOVERING'}
    assert all(b[2][3] == 0.5 for b in bad)


def test_a_single_pin_dip_in_a_flight_mode_is_caught(tmp_path):
    data = read_bag(landing_bag(tmp_path / 'dip.mcap', pin_dip_at=0.5))
    checked, bad = lock_violations(data)
    assert len(bad) == 1 and bad[0][1] == 'HOVERING' and bad[0][2][2] == 0.9


def test_unreadable_files_raise_a_named_error(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    with pytest.raises(MetricsError, match='junk.mcap'):
        read_bag(str(junk))
    with pytest.raises(MetricsError, match='no such file'):
        read_bag(str(tmp_path / 'missing.mcap'))


def _copy(src, dst, **writer_options):
    """Copy every schema, channel, message and metadata record of an MCAP into a new file."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    with open(src, 'rb') as f, open(dst, 'wb') as out:
        reader = make_reader(f)
        writer = Writer(out, **writer_options)
        writer.start(profile='ros2', library='test copy')
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id],
                    channel.metadata)
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        for meta in reader.iter_metadata():
            writer.add_metadata(meta.name, meta.metadata)
        writer.finish()
    return str(dst)


@pytest.mark.parametrize('options', [dict(use_chunking=False),
                                     dict(compression=CompressionType.NONE, chunk_size=4096)],
                         ids=['unchunked', 'uncompressed-small-chunks'])
def test_bags_laid_out_otherwise_read_the_same(landing, tmp_path, options):
    """Chunked bags are read chunk by chunk by read_bag itself; unchunked ones by mcap's
    iter_messages: both give the same BagData as the recorder's own layout."""
    copy = read_bag(_copy(landing.path, tmp_path / 'copy.mcap', **options))
    for field in dataclasses.fields(landing):
        a, b = getattr(landing, field.name), getattr(copy, field.name)
        if field.name == 'path':
            continue
        if field.name == 'joints':
            assert a[1] == b[1] and np.array_equal(a[0], b[0]) and np.array_equal(a[2], b[2])
        elif isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), field.name
        else:
            assert a == b, field.name


def test_until_cuts_the_states_after_the_runs_end(landing):
    """A ROS stack still steps while it is stopped: its bag may hold states after the run's
    end (RunResult.end_s), which the sweep's metrics leave out, as if the recording had ended
    at the first state at or after end_s."""
    from landair_bringup.metrics import until
    k = len(landing.t) - 40
    cut = until(landing, float(landing.t[k]) - 1e-4)        # between states k - 1 and k
    assert len(cut.t) == k + 1 and cut.t[-1] == landing.t[k] and cut.step[-1] == landing.step[k]
    for name in ('position', 'quaternion', 'wheel_contact', 'rotor_world', 'height_above_ground'):
        assert getattr(cut, name).shape[0] == k + 1, name
        assert np.array_equal(getattr(cut, name), getattr(landing, name)[:k + 1]), name
    assert cut.modes == [m for m in landing.modes if m[0] <= cut.t[-1] + 1e-9]
    assert all(max(s, default=-1) <= cut.step[-1] for s in cut.steps.values())
    assert max(len(s) for s in cut.steps.values()) <= k + 1
    assert np.all(cut.joints[0] <= cut.t[-1] + 1e-9)
    assert run_metrics(cut, 'landing')['sim_time_s'] == float(landing.t[k])
    assert run_metrics(cut, 'landing')['steps'] == int(landing.step[k])
    # At or after the last state there is nothing to cut.
    assert until(landing, float(landing.t[-1])) is landing
    assert until(landing, float(landing.t[-1]) + 10.0) is landing
