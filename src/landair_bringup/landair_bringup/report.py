"""summary.json, report.md and plots of a set of runs. Pure: no rclpy (matplotlib Agg).

``summary_row(run, result, metrics)`` makes one summary object per run; ``aggregate(rows)``
groups them (scenario, controller, slope, disturbance level, arms) into mean and standard
deviation per metric; ``write_report(out_dir, rows, bags, ...)`` writes summary.json, report.md
and the PNG plots next to them, each with a caption in report.md (PLOT_CAPTIONS). Plots: side
view of the trajectories over the terrain and a 3-D view with equal axes; pitch, velocity along
the terrain normal and suspension stroke against time since planning for every controller on one
axis; landing-offset scatter per disturbance level; motor vertical displacement folded vs
unfolded (each DRIVE phase fitted on its own). Per run shown (the first seed of each controller
per group): the mode timeline with the transform steps (fold angle and lock-pin travel per arm),
rotor speeds and collective thrust, the planned trajectories (every revision: the replans) against
the flown one, and, for runs that drive, SPEC 5.3's angle changes at the centre and at each motor.
"""
import datetime
import json
import math
import os
import subprocess
import sys

import matplotlib
import numpy as np

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the Agg backend)

from landair_bringup import metrics as bagmetrics  # noqa: E402

SUMMARY_KEYS = ('scenario', 'controller', 'slope_deg', 'disturbance_n', 'seed', 'arms',
                'success', 'outcome', 'error', 'landing_time_s', 'landing_offset_m',
                'landing_offset_horizontal_m', 'max_pitch_osc_deg', 'pitch_settle_s',
                'max_suspension_stroke_m', 'suspension_settle_s', 'touchdown_vz_mps',
                'touchdown_vn_mps', 'final_pitch_deg', 'final_tilt_deg', 't_plan_s',
                't_touchdown_s', 't_window_end_s', 'planned_touchdown',
                'rest_tilt_from_normal_deg', 'pitch_reach_s', 'pitch_overshoot_deg',
                'pitch_p2p_deg', 'rest_stroke_m', 'stroke_overshoot_m', 'disturbance_onset_s',
                'disturbance_end_s', 'disturbance_magnitude_n', 'disturbance_direction',
                'disturbance_lead_s', 'slide_m', 'held',
                'motor_vertical_disp_mm', 'motor_vertical_disp_each_mm',
                'centre_pitch_std_deg', 'centre_roll_std_deg', 'drive_mean_speed_mps', 'bag',
                'run_id', 'mode_sequence', 'dropped', 'late_starts', 'goals', 'sim_time_s',
                'wall_time_s', 'real_time_factor', 'problems')
AGGREGATE_METRICS = ('landing_time_s', 'landing_offset_m', 'max_pitch_osc_deg',
                     'pitch_overshoot_deg', 'pitch_p2p_deg', 'rest_tilt_from_normal_deg',
                     'pitch_settle_s', 'max_suspension_stroke_m', 'stroke_overshoot_m',
                     'rest_stroke_m', 'suspension_settle_s', 'slide_m',
                     'touchdown_vz_mps', 'touchdown_vn_mps', 'final_pitch_deg',
                     'motor_vertical_disp_mm')
GROUP_KEYS = ('scenario', 'controller', 'slope_deg', 'disturbance_n', 'arms')
COLOURS = {'fusion': 'tab:blue', 'pid': 'tab:orange'}
ARM_NAMES = ('FL', 'FR', 'RL', 'RR')
MODE_LABELS = bagmetrics.MODE_NAMES
DRIVE_MODE = MODE_LABELS.index('DRIVE')
TRANSFORM_MODE = MODE_LABELS.index('TRANSFORM')
# What each kind of plot shows: its caption in report.md (keyed by the file name's suffix).
PLOT_CAPTIONS = {
    'trajectory': 'Centre-of-mass path of each controller: side view (x-z) over the terrain '
                  'profile at the paths\' median y, and a 3-D view with equal scales on all '
                  'three axes.',
    'landing': 'Pitch, velocity along the landing plane\'s normal and the largest suspension '
               'stroke of the four corners against the time since TRAJECTORY_PLANNING began; '
               'dotted: touchdown (all four wheels down).',
    'landing_offset_scatter': 'Landing offset (distance between the actual and the planned '
                              'touchdown point) of every run per disturbance magnitude; lines: '
                              'the mean per level.',
    'motor_displacement': 'Left: mean vertical displacement of the four motors while driving '
                          '(metric motor_vertical_disp_mm), folded vs unfolded, per slope (only '
                          'the arm configurations that were run). Right: mean motor height '
                          'about its straight-line trend against the time in DRIVE, each DRIVE '
                          'phase fitted and drawn on its own (its first drive_skip_s seconds '
                          'left out, as in the metric).',
    'modes': 'Mode timeline (top) with the transform steps: fold angle (middle, 0 = unfolded) '
             'and lock-pin travel (bottom, 1 = engaged, 0 = retracted) of each arm against '
             'simulation time; shaded: TRANSFORM (unlock, fold, lock).',
    'rotors': 'Rotor speeds of the four motors (top) and collective thrust, the sum of the '
              'four rotor thrusts, with the robot\'s weight for reference (bottom), against '
              'simulation time; shaded: TRANSFORM.',
    'plan': 'Planned against flown: every trajectory revision the planner published (thin '
            'lines, sampled from its jerk segments; later revisions are replans) and the '
            'flown CoM path (thick), side view (x-z) and top view (x-y), with each revision\'s '
            'planned touchdown point (x).',
    'angles': 'SPEC 5.3, angle changes while driving, each DRIVE phase on its own: at the '
              'centre, body pitch and roll about their phase mean (top); at each motor, the '
              'elevation angle of the line from the centre of mass to the motor hub about its '
              'phase mean (bottom).',
}


def caption_of(path):
    """The PLOT_CAPTIONS entry for a plot file (its name's last '-' part, or the whole stem)."""
    stem = os.path.splitext(os.path.basename(path))[0]
    return PLOT_CAPTIONS.get(stem) or PLOT_CAPTIONS.get(stem.rsplit('-', 1)[-1], '')


def _clean(value):
    """JSON-safe: NaN/inf -> None, numpy -> python."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def summary_row(run, result=None, metrics=None, bag=None):
    """One summary object. run: RunSpec; result: RunResult-like with outcome, error, goals,
    late_starts, sim_time_s, wall_time_s (or None for the pure loop's dict); metrics: the
    dict of metrics.run_metrics (or None when there is no bag)."""
    m = dict(metrics or {})
    row = {k: m.get(k, float('nan')) for k in SUMMARY_KEYS}
    row.update(scenario=run.scenario, controller=run.controller, slope_deg=run.slope_deg,
               disturbance_n=run.disturbance_n, seed=run.seed, arms=run.arms,
               run_id=run.run_id, bag=bag)
    if result is not None:
        row['outcome'] = result['outcome'] if isinstance(result, dict) else result.outcome.value
        row['error'] = result['error'] if isinstance(result, dict) else result.error
        goals = result['goals'] if isinstance(result, dict) else [
            {'index': g.index, 'type': g.type, 'outcome': g.outcome.name, 'reason': g.reason,
             'start_s': g.start_s, 'elapsed_s': g.elapsed_s} for g in result.goals]
        row['goals'] = goals
        row['late_starts'] = (result['late_starts'] if isinstance(result, dict)
                              else result.late_starts)
        sim = result['sim_time_s'] if isinstance(result, dict) else result.sim_time_s
        wall = result['wall_time_s'] if isinstance(result, dict) else result.wall_time_s
        row['sim_time_s'], row['wall_time_s'] = sim, wall
        row['real_time_factor'] = sim / wall if wall and math.isfinite(wall) and wall > 0 else (
            float('nan'))
    mission_ok = row['outcome'] == 'succeeded'
    row['success'] = bool(mission_ok and m.get('bag_success', False))
    row['mode_sequence'] = m.get('mode_sequence', [])
    row['dropped'] = m.get('dropped', {})
    row['problems'] = list(m.get('problems', []))
    if run.kind != 'driving':
        for k in ('motor_vertical_disp_mm', 'motor_vertical_disp_each_mm'):
            if k not in m:
                row.pop(k, None)
    return _clean(row)


def _num(v):
    return float(v) if isinstance(v, (int, float)) and v is not None and math.isfinite(
        float(v)) else float('nan')


def aggregate(rows):
    """Groups of rows by GROUP_KEYS: n, successes and {metric: (mean, std, count)} over the
    runs where the metric is defined (std: population standard deviation, 0 for one run)."""
    groups = {}
    for r in rows:
        key = tuple(r.get(k) for k in GROUP_KEYS)
        groups.setdefault(key, []).append(r)
    out = []
    for key, members in sorted(groups.items(), key=lambda kv: tuple(str(x) for x in kv[0])):
        entry = dict(zip(GROUP_KEYS, key))
        entry['n'] = len(members)
        entry['successes'] = sum(1 for m in members if m.get('success'))
        stats = {}
        for metric in AGGREGATE_METRICS:
            vals = np.array([_num(m.get(metric)) for m in members])
            vals = vals[np.isfinite(vals)]
            if len(vals):
                stats[metric] = (float(np.mean(vals)), float(np.std(vals)), int(len(vals)))
        entry['metrics'] = stats
        out.append(entry)
    return out


def _fmt(v, digits=3):
    v = _num(v)
    return '-' if not math.isfinite(v) else f'{v:.{digits}f}'


def results_table(rows):
    """Plain-text table of the runs (console and report)."""
    head = ('run', 'ok', 'land t [s]', 'offset [m]', 'pitch osc [deg]', 'pitch settle [s]',
            'stroke [m]', 'stroke settle [s]', 'vz td [m/s]', 'motor disp [mm]')
    lines = [' | '.join(head), ' | '.join('-' * len(h) for h in head)]
    for r in rows:
        lines.append(' | '.join([
            r['run_id'], 'yes' if r['success'] else 'NO', _fmt(r.get('landing_time_s'), 2),
            _fmt(r.get('landing_offset_m')), _fmt(r.get('max_pitch_osc_deg'), 2),
            _fmt(r.get('pitch_settle_s'), 2), _fmt(r.get('max_suspension_stroke_m'), 4),
            _fmt(r.get('suspension_settle_s'), 2), _fmt(r.get('touchdown_vz_mps'), 3),
            _fmt(r.get('motor_vertical_disp_mm'), 2)]))
    return '\n'.join(lines)


def aggregate_table(groups):
    head = ['scenario', 'controller', 'slope [deg]', 'dist. [N]', 'arms', 'n', 'ok']
    metrics = [m for m in AGGREGATE_METRICS if any(m in g['metrics'] for g in groups)]
    head += [f'{m} (mean ± sd)' for m in metrics]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for g in groups:
        cells = [g['scenario'], g['controller'], f"{g['slope_deg']:g}", f"{g['disturbance_n']:g}",
                 g['arms'], str(g['n']), str(g['successes'])]
        for m in metrics:
            if m in g['metrics']:
                mean, sd, n = g['metrics'][m]
                cells.append(f'{mean:.3f} ± {sd:.3f}' + (f' ({n})' if n != g['n'] else ''))
            else:
                cells.append('-')
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


# -- plots ----------------------------------------------------------------------------------
def _save(fig, path):
    """Lay out, write (PNG, 110 dpi) and close one figure; returns path."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _landing_series(data, row):
    """(tau, pitch deg, v_n m/s, max stroke m) from t_plan on, or None."""
    t_plan = _num(row.get('t_plan_s'))
    if not math.isfinite(t_plan):
        entries = [m[0] for m in data.modes if m[2] == 6]
        if not entries:
            return None
        t_plan = entries[-1]
    t_end = _num(row.get('t_window_end_s'))
    sel = (data.t >= t_plan) & (data.t <= (t_end if math.isfinite(t_end) else math.inf))
    if sel.sum() < 2:
        return None
    # Velocity along the landing plane's normal (the terrain normal at touchdown, or at the end
    # of the window without one), so crossing the foot of the slope does not jump the curve.
    t_td = _num(row.get('t_touchdown_s'))
    k = int(np.searchsorted(data.t, t_td)) if math.isfinite(t_td) else int(np.nonzero(sel)[0][-1])
    n = data.terrain_normal[min(k, len(data.t) - 1)]
    vn = data.velocity_world[sel] @ (n / np.linalg.norm(n))
    return (data.t[sel] - t_plan, np.degrees(data.pitch[sel]), vn,
            data.suspension_stroke[sel].max(axis=1))


def plot_trajectories(path, runs, terrain_fn=None):
    """Side view (x-z) and 3-D view of the CoM paths. runs: list of (label, controller,
    BagData); terrain_fn(x, y) -> h draws the ground profile along the paths."""
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1)
    ax3 = fig.add_subplot(1, 2, 2, projection='3d')
    xs = np.concatenate([d.position[:, 0] for _, _, d in runs]) if runs else np.zeros(1)
    ys = np.concatenate([d.position[:, 1] for _, _, d in runs]) if runs else np.zeros(1)
    if terrain_fn is not None and runs:
        gx = np.linspace(xs.min() - 1.0, xs.max() + 1.0, 200)
        y0 = float(np.median(ys))
        gz = np.array([terrain_fn(x, y0) for x in gx])
        ax.fill_between(gx, gz, gz.min() - 0.5, color='0.85', label='terrain (y = %.1f m)' % y0)
        gy = np.linspace(ys.min() - 1.0, ys.max() + 1.0, 20)
        X, Y = np.meshgrid(gx[::10], gy)
        Z = np.vectorize(terrain_fn)(X, Y)
        ax3.plot_surface(X, Y, Z, color='0.8', alpha=0.4, linewidth=0)
    for label, ctrl, d in runs:
        c = COLOURS.get(ctrl)
        ax.plot(d.position[:, 0], d.position[:, 2], color=c, label=label)
        ax3.plot(d.position[:, 0], d.position[:, 1], d.position[:, 2], color=c, label=label)
    ax.set_xlabel('x [m]')
    ax.set_ylabel('z [m]')
    ax.set_title('CoM trajectory, side view')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax3.set_xlabel('x [m]')
    ax3.set_ylabel('y [m]')
    ax3.set_zlabel('z [m]')
    ax3.set_title('CoM trajectory, 3-D (equal axes)')
    if runs:
        _equal_3d(ax3, np.concatenate([d.position for _, _, d in runs]))
    return _save(fig, path)


def _equal_3d(ax, points):
    """Equal scales on the three axes of a 3-D plot: a cube around points (N, 3) m."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2.0, max(float((hi - lo).max()) / 2.0, 0.5)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def plot_landing(path, runs, rows):
    """Pitch, velocity along the terrain normal and peak suspension stroke vs time since the
    start of TRAJECTORY_PLANNING; runs: (label, controller, BagData); rows: matching rows."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for (label, ctrl, d), row in zip(runs, rows):
        s = _landing_series(d, row)
        if s is None:
            continue
        tau, pitch, vn, stroke = s
        c = COLOURS.get(ctrl)
        axes[0].plot(tau, pitch, color=c, label=label)
        axes[1].plot(tau, vn, color=c, label=label)
        axes[2].plot(tau, 1000.0 * stroke, color=c, label=label)
        td = _num(row.get('landing_time_s'))
        if math.isfinite(td):
            for a in axes:
                a.axvline(td, color=c, ls=':', lw=1)
    axes[0].set_ylabel('pitch [deg]')
    axes[1].set_ylabel('v · n (landing plane) [m/s]')
    axes[2].set_ylabel('max stroke [mm]')
    axes[2].set_xlabel('time since TRAJECTORY_PLANNING [s] (dotted: touchdown)')
    axes[0].set_title('Landing: pitch, velocity perpendicular to the slope, suspension stroke')
    for a in axes:
        a.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    return _save(fig, path)


def plot_offset_scatter(path, rows):
    """Landing offset per disturbance level, one panel per slope, one colour per controller."""
    slopes = sorted({r['slope_deg'] for r in rows})
    fig, axes = plt.subplots(1, len(slopes), figsize=(5 * len(slopes), 4), squeeze=False)
    ctrls = sorted({r['controller'] for r in rows})
    for ax, slope in zip(axes[0], slopes):
        for j, ctrl in enumerate(ctrls):
            sel = [r for r in rows if r['slope_deg'] == slope and r['controller'] == ctrl]
            x = np.array([r['disturbance_n'] for r in sel], dtype=float)
            y = np.array([_num(r.get('landing_offset_m')) for r in sel])
            off = (j - (len(ctrls) - 1) / 2) * 3.0
            ax.scatter(x + off, y, color=COLOURS.get(ctrl), alpha=0.7, label=ctrl, s=18)
            levels = sorted(set(x))
            means = [np.nanmean(y[x == lv]) if np.any(np.isfinite(y[x == lv])) else np.nan
                     for lv in levels]
            ax.plot(np.array(levels) + off, means, color=COLOURS.get(ctrl), lw=1)
        ax.set_title(f'slope {slope:g} deg')
        ax.set_xlabel('disturbance force magnitude [N]')
        ax.set_ylabel('landing offset [m]')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def plot_motor_displacement(path, rows, runs=()):
    """Bar chart of motor_vertical_disp_mm, folded vs unfolded per slope; if ``runs`` (label,
    arms, BagData) are given, a second panel with the mean motor height deviation over time."""
    drive_rows = [r for r in rows if math.isfinite(_num(r.get('motor_vertical_disp_mm')))]
    skip = bagmetrics.MetricsConfig().drive_skip_s
    fig, axes = plt.subplots(1, 2 if runs else 1, figsize=(12 if runs else 6, 4),
                             squeeze=False)
    ax = axes[0][0]
    slopes = sorted({r['slope_deg'] for r in drive_rows})
    # Only the arm configurations that were run get a bar and a legend entry.
    configs = [a for a in ('folded', 'unfolded') if any(r['arms'] == a for r in drive_rows)]
    width = 0.76 / max(len(configs), 1)
    for j, arms in enumerate(configs):
        vals = []
        for s in slopes:
            got = [_num(r['motor_vertical_disp_mm']) for r in drive_rows
                   if r['slope_deg'] == s and r['arms'] == arms]
            vals.append(float(np.mean(got)) if got else np.nan)
        ax.bar(np.arange(len(slopes)) + (j - (len(configs) - 1) / 2) * width, vals,
               width * 0.95, label=f'arms {arms}')
    ax.set_xticks(np.arange(len(slopes)), [f'{s:g} deg' for s in slopes])
    ax.set_ylabel('mean motor vertical displacement [mm]')
    ax.set_title('Driving vibration, folded vs unfolded')
    ax.grid(True, axis='y', alpha=0.3)
    ax.legend(fontsize=8)
    if runs:
        ax2 = axes[0][1]
        for label, arms, d in runs:
            phases = drive_deviations(d, skip)
            for k, (t, dev) in enumerate(phases):
                name = label if len(phases) == 1 else f'{label}, DRIVE phase {k + 1}'
                ax2.plot(t - t[0], 1000.0 * dev, label=name, lw=0.8)
        ax2.set_xlabel('time since the DRIVE phase began [s]')
        ax2.set_ylabel('mean motor height about trend [mm]')
        ax2.grid(True, alpha=0.3)
        if ax2.get_lines():
            ax2.legend(fontsize=8)
        else:
            ax2.text(0.5, 0.5, f'no DRIVE phase longer than {skip:g} s', ha='center',
                     transform=ax2.transAxes)
    return _save(fig, path)


def drive_phases(data, min_samples=10):
    """[(i0, i1)] index ranges of the consecutive DRIVE-mode state samples of ``data`` (a
    BagData), each at least ``min_samples`` long, in time order: one per driving phase."""
    drive = data.mode_at(data.t) == DRIVE_MODE
    edges = np.flatnonzero(np.diff(np.concatenate([[0], drive.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_samples]


def drive_deviations(data, skip_s=0.0):
    """[(t (K,) s, deviation (K,) m)] per DRIVE phase (drive_phases): the mean height of the four
    motor hubs about its own least-squares straight line in time, fitted on that phase alone
    (its first ``skip_s`` seconds left out, as the metric does); phases with fewer than 10
    samples left are left out."""
    out = []
    for i0, i1 in drive_phases(data):
        keep = data.t[i0:i1] >= data.t[i0] + skip_s
        if keep.sum() < 10:
            continue
        t, z = data.t[i0:i1][keep], data.rotor_z[i0:i1][keep].mean(axis=1)
        out.append((t, z - np.polyval(np.polyfit(t - t[0], z, 1), t - t[0])))
    return out


def _mode_spans(data, mode):
    """[(t0, t1)] s of the intervals in ``mode``."""
    inside = data.mode_at(data.t) == mode
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
    last = len(data.t) - 1
    return [(data.t[a], data.t[min(b, last)]) for a, b in zip(edges[::2], edges[1::2])]


def _shade(axes, spans):
    for a in axes:
        for t0, t1 in spans:
            a.axvspan(t0, t1, color='tab:purple', alpha=0.12, lw=0)


def plot_mode_timeline(path, label, data):
    """Mode against time, with the fold angle (deg) and lock-pin travel of each arm."""
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True,
                             gridspec_kw={'height_ratios': [1.2, 1, 1]})
    mode = data.mode_at(data.t)
    axes[0].step(data.t, mode, where='post', color='k', lw=1.2)
    axes[0].set_yticks(range(len(MODE_LABELS)), MODE_LABELS, fontsize=7)
    axes[0].set_ylim(-0.5, len(MODE_LABELS) - 0.5)
    axes[0].set_title(f'{label}: modes and transform steps')
    for i, arm in enumerate(ARM_NAMES):
        axes[1].plot(data.t, np.degrees(data.arm_fold_angle[:, i]), label=arm, lw=1)
        axes[2].plot(data.t, data.lock_pin[:, i], label=arm, lw=1)
    axes[1].set_ylabel('fold angle [deg]')
    axes[2].set_ylabel('lock-pin travel [1]')
    axes[2].set_ylim(-0.05, 1.05)
    axes[2].set_xlabel('simulation time [s]')
    _shade(axes, _mode_spans(data, TRANSFORM_MODE))
    for a in axes:
        a.grid(True, alpha=0.3)
    axes[1].legend(fontsize=8, ncol=4)
    return _save(fig, path)


def plot_rotors(path, label, data, weight_n=None):
    """Rotor speeds (rad/s) and collective thrust (N) against time; weight_n: drawn for
    reference."""
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for i, arm in enumerate(ARM_NAMES):
        axes[0].plot(data.t, data.rotor_speed[:, i], label=arm, lw=0.8)
    axes[1].plot(data.t, data.rotor_thrust.sum(axis=1), color='k', lw=1,
                 label='collective thrust')
    if weight_n:
        axes[1].axhline(weight_n, color='tab:red', ls='--', lw=1, label='weight')
    axes[0].set_ylabel('rotor speed [rad/s]')
    axes[1].set_ylabel('thrust [N]')
    axes[1].set_xlabel('simulation time [s]')
    axes[0].set_title(f'{label}: rotors')
    _shade(axes, _mode_spans(data, TRANSFORM_MODE))
    for a in axes:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8, ncol=4)
    return _save(fig, path)


def planned_paths(bag_path, samples_per_s=50.0):
    """[(revision, points (K, 3) m, touchdown (3,) m or None)] of every /landair/trajectory in a
    bag, sampled from its jerk segments (p0 + v0 t + a0 t^2/2 + j t^3/6), decoded with the
    independent mcap-ros2-support reader."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = []
    with open(bag_path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        prefix = '' if summary is None else bagmetrics.robot_prefix(
            [ch.topic for ch in summary.channels.values()], bag_path)
        for _, _, _, msg in reader.iter_decoded_messages(
                topics=[prefix + '/landair/trajectory']):
            pts = []
            for seg in msg.segments:
                p0, v0, a0, j = (np.array([v.x, v.y, v.z]) for v in (
                    seg.position, seg.velocity, seg.acceleration, seg.jerk))
                tau = np.linspace(0.0, seg.duration, max(2, int(seg.duration * samples_per_s)))
                pts.append(p0 + np.outer(tau, v0) + np.outer(tau ** 2 / 2, a0)
                           + np.outer(tau ** 3 / 6, j))
            if pts:
                tp = msg.touchdown_point
                touchdown = np.array([tp.x, tp.y, tp.z])
                out.append((int(msg.revision), np.concatenate(pts),
                            touchdown if np.any(touchdown) else None))
    return out


def plot_plan(path, label, data, plans):
    """Flown CoM path against every planned revision (planned_paths), side and top view."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for k, (rev, pts, touchdown) in enumerate(plans):
        colour = plt.cm.viridis(k / max(len(plans) - 1, 1))
        for ax, (i, j) in zip(axes, ((0, 2), (0, 1))):
            ax.plot(pts[:, i], pts[:, j], color=colour, lw=0.8, label=f'plan revision {rev}'
                    if ax is axes[0] and (k < 6 or k == len(plans) - 1) else None)
            if touchdown is not None:
                ax.plot(touchdown[i], touchdown[j], 'x', color=colour, ms=7)
    for ax, (i, j), name in zip(axes, ((0, 2), (0, 1)), ('side view (x-z)', 'top view (x-y)')):
        ax.plot(data.position[:, i], data.position[:, j], color='k', lw=1.6, alpha=0.7,
                label='flown' if ax is axes[0] else None)
        ax.set_xlabel('x [m]')
        ax.set_ylabel(('x', 'y', 'z')[j] + ' [m]')
        ax.set_title(f'{label}: {name}')
        ax.set_aspect('equal', adjustable='datalim')
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    return _save(fig, path)


def motor_elevations(data):
    """(N, 4) rad: elevation angle of the line from the centre of mass to each motor hub
    (asin of its height difference over its length), SPEC 5.3's angle at each motor."""
    rel = data.rotor_world - data.position[:, None, :]
    return np.arcsin(np.clip(rel[..., 2] / np.linalg.norm(rel, axis=2), -1.0, 1.0))


def plot_drive_angles(path, label, data):
    """Centre pitch and roll and each motor's elevation angle about their phase means (deg)
    against time in each DRIVE phase (drive_phases); None without a DRIVE phase."""
    phases = drive_phases(data)
    if not phases:
        return None
    fig, axes = plt.subplots(2, len(phases), figsize=(6 * len(phases), 6), sharex='col',
                             squeeze=False)
    elev = motor_elevations(data)
    for k, (i0, i1) in enumerate(phases):
        t = data.t[i0:i1] - data.t[i0]
        top, bottom = axes[0][k], axes[1][k]
        for name, series in (('pitch', data.pitch), ('roll', data.roll)):
            x = np.degrees(series[i0:i1])
            top.plot(t, x - x.mean(), lw=0.8, label=f'centre {name}')
        for i, arm in enumerate(ARM_NAMES):
            x = np.degrees(elev[i0:i1, i])
            bottom.plot(t, x - x.mean(), lw=0.8, label=f'motor {arm}')
        top.set_title(f'{label}: DRIVE phase {k + 1} ({data.t[i0]:.1f}-{data.t[i1 - 1]:.1f} s)')
        top.set_ylabel('angle change at the centre [deg]')
        bottom.set_ylabel('angle change at each motor [deg]')
        bottom.set_xlabel('time since the phase began [s]')
        for a in (top, bottom):
            a.grid(True, alpha=0.3)
            a.legend(fontsize=7, ncol=2)
    return _save(fig, path)


def run_plots(out_dir, row, data, weight_n=None):
    """The per-run plots of one shown run (mode timeline, rotors, plan, drive angles); returns
    the paths written."""
    stem = os.path.join(out_dir, row['run_id'])
    label = f"{row['controller']} (seed {row['seed']})"
    paths = [plot_mode_timeline(f'{stem}-modes.png', label, data),
             plot_rotors(f'{stem}-rotors.png', label, data, weight_n)]
    plans = planned_paths(data.path) if data.trajectories else []
    if plans:
        paths.append(plot_plan(f'{stem}-plan.png', label, data, plans))
    angles = plot_drive_angles(f'{stem}-angles.png', label, data)
    if angles:
        paths.append(angles)
    return paths


# -- the report -----------------------------------------------------------------------------
def git_commit(root):
    try:
        return subprocess.run(['git', '-C', root, 'rev-parse', '--short', 'HEAD'],
                              capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ''


def write_summary(out_dir, rows, extra=None):
    path = os.path.join(out_dir, 'summary.json')
    doc = {'runs': _clean(rows), 'aggregate': _clean(aggregate(rows))}
    doc.update(_clean(extra or {}))
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(doc, f, indent=1, sort_keys=False)
    return path


def _bag_data(bag):
    """BagData of ``bag``: BagData as it is, or the path of a bag, read (MetricsError if it
    cannot be)."""
    return bag if isinstance(bag, bagmetrics.BagData) else bagmetrics.read_bag(bag)


def group_plots(out_dir, stem, members, bags, terrain_fn, weight_n):
    """The plots of one group of shown runs (one scenario, slope, disturbance level and arm
    configuration; ``members``: the rows of the first seed of each controller): trajectories,
    landing (if any member landed), then each member's run_plots. bags: {run_id: BagData or
    bag path}; a bag that cannot be read leaves its run out (a line on stderr). Returns the
    paths written, in that order."""
    data = {}
    for m in members:
        try:
            data[m['run_id']] = _bag_data(bags[m['run_id']])
        except bagmetrics.MetricsError as exc:
            print(f"{m['run_id']}: {exc}", file=sys.stderr)
    members = [m for m in members if m['run_id'] in data]
    if not members:
        return []
    runs = [(f"{m['controller']} (seed {m['seed']})", m['controller'], data[m['run_id']])
            for m in members]
    paths = [plot_trajectories(os.path.join(out_dir, f'{stem}-trajectory.png'), runs,
                               terrain_fn)]
    if any(math.isfinite(_num(m.get('landing_time_s'))) for m in members):
        paths.append(plot_landing(os.path.join(out_dir, f'{stem}-landing.png'), runs, members))
    for m in members:
        paths += run_plots(out_dir, m, data[m['run_id']], weight_n)
    return paths


def _group_plots_task(args):
    return group_plots(*args)


def _plot_worker_init(parent):
    """A plot worker ends with the process that started it (landair_common.lifeline)."""
    from landair_common import lifeline
    lifeline.die_with_parent(parent)


def plot_pool(jobs):
    """A process pool of ``jobs`` spawned plot workers for write_report(..., pool=), each ending
    with this process (use it as a context manager). The calling program's main module must be
    safe to import, as multiprocessing's spawn requires."""
    import concurrent.futures
    import multiprocessing
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=jobs, mp_context=multiprocessing.get_context('spawn'),
        initializer=_plot_worker_init, initargs=(os.getpid(),))


def write_report(out_dir, title, rows, bags=None, terrain_fns=None, command='', notes=(),
                 weight_n=None, pool=None):
    """Write summary.json, report.md and plots. bags: {run_id: BagData or the path of its bag}
    (for the time-series plots; runs without one are in the tables only; a path is read where
    its plots are drawn); terrain_fns: {slope_deg: h(x, y)}; weight_n: N, the robot's weight on
    the thrust plots (None: the built-in parameters'); pool: a plot_pool that draws the
    groups' plots at the same time (None: in this process). The files written do not depend on
    it."""
    if weight_n is None:
        from landair_model.params import load_plant_params
        p = load_plant_params(None)
        weight_n = p.mass * p.gravity
    bags = bags or {}
    terrain_fns = terrain_fns or {}
    os.makedirs(out_dir, exist_ok=True)
    write_summary(out_dir, rows, {'title': title, 'command': command})
    # Time-series plots: per (scenario, slope, disturbance), the first seed of each controller.
    shown = {}
    for r in rows:
        if r['run_id'] in bags:
            key = (r['scenario'], r['slope_deg'], r['disturbance_n'], r['arms'])
            shown.setdefault(key, {}).setdefault(r['controller'], r)
    tasks = []
    for (scen, slope, dist, arms), by_ctrl in sorted(shown.items(), key=str):
        members = list(by_ctrl.values())
        stem = f'{scen}-slope{slope:g}-d{dist:g}' + (f'-{arms}' if arms and any(
            m.get('motor_vertical_disp_mm') is not None for m in members) else '')
        tasks.append((out_dir, stem, members, {m['run_id']: bags[m['run_id']] for m in members},
                      terrain_fns.get(slope), weight_n))
    if pool is not None and len(tasks) > 1:
        done = list(pool.map(_group_plots_task, tasks))
    else:
        done = [group_plots(*task) for task in tasks]
    plots = [path for paths in done for path in paths]
    dist_rows = [r for r in rows if r.get('landing_offset_m') is not None]
    if len({r['disturbance_n'] for r in dist_rows}) > 1:
        plots.append(plot_offset_scatter(os.path.join(out_dir, 'landing_offset_scatter.png'),
                                         dist_rows))
    if any(r.get('motor_vertical_disp_mm') is not None for r in rows):
        runs = []
        for r in rows:
            if r['run_id'] in bags and r.get('motor_vertical_disp_mm') is not None:
                try:
                    runs.append((f"{r['arms']} slope {r['slope_deg']:g}", r['arms'],
                                 _bag_data(bags[r['run_id']])))
                except bagmetrics.MetricsError as exc:
                    print(f"{r['run_id']}: {exc}", file=sys.stderr)
        plots.append(plot_motor_displacement(os.path.join(out_dir, 'motor_displacement.png'),
                                             rows, runs))
    groups = aggregate(rows)
    lines = [f'# {title}', '',
             f'Generated {datetime.datetime.now().isoformat(timespec="seconds")}'
             f', commit {git_commit(os.path.dirname(os.path.realpath(__file__))) or "?"}.', '']
    if command:
        lines += ['Command:', '', f'    {command}', '']
    lines += list(notes) + [''] if notes else []
    lines += ['## Runs', '', '```', results_table(rows), '```', '']
    failed = [r for r in rows if not r['success']]
    if failed:
        lines += ['### Runs that did not succeed', '']
        for r in failed:
            why = r.get('error') or '; '.join(r.get('problems') or []) or 'see its logs'
            lines.append(f"- `{r['run_id']}` ({r.get('outcome')}): {why}")
        lines.append('')
    lines += ['## Aggregates (mean ± population standard deviation over runs)', '',
              aggregate_table(groups), '']
    lines += ['## Plots', '']
    for p in plots:
        name = os.path.basename(p)
        lines += [f'![{name}]({name})', '', f'*{name}*: {caption_of(p)}', '']
    lines += ['## Metric definitions', '',
              'Computed from each run\'s MCAP file alone by `landair_bringup.metrics` '
              '(mcap, and landair_bringup.cdr decoding with the definitions stored in the '
              'file):', '',
              _definitions_markdown(), '']
    lines += ['## Reproducing', '',
              'Every run is a lockstep simulation: the same scenario file, controller and seed '
              'give the same bag. Each run folder holds `params.yaml` (every node parameter), '
              '`run_result.json` (goals, outcomes, exit statuses), the logs of every node and '
              'the MCAP file; `summary.json` holds the numbers of this report.', '']
    path = os.path.join(out_dir, 'report.md')
    with open(path, 'w', encoding='utf-8') as f:
        f.write('\n'.join(lines))
    return path, plots


def _definitions_markdown():
    doc = bagmetrics.__doc__
    body = doc[doc.index('Definitions'):]
    return '\n'.join(ln[2:] if ln.startswith('  ') else ln for ln in body.splitlines())
