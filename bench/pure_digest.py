"""Bit-identity check for speed changes: a SHA-256 digest of every message of pure-loop runs.

    python bench/pure_digest.py [--runs RUN_ID ...] [--json PATH]

For each run (default: a fixed set covering both controllers, 10 and 30 deg landings, a
disturbed landing, driving folded and unfolded and the full mission) the pure loop
(landair_bringup.pure_loop.run_pure) runs with its records kept, and every message a lockstep
run would publish (landair_bringup.execute._record_messages: servo feedback, odometry, imu,
joint states, plant state, mode, servo command, trajectory, planner status, actuator command;
without the view derived from the state since issue 15, /tf and the integrated wheel angles, so
digests stay comparable with the commits before it) is
written field by field in a canonical text (every float as float.hex, so bit exact; CDR bytes
would not do: rclpy's serializer leaves its alignment padding uninitialised, so two serializations
of one message can differ) into one SHA-256 per run, with the run's outcome, step count and
simulated time. Two commits whose digests agree produced the same value, bit for bit, in every
field of every topic of every step. Prints JSON {run_id: {...}}; not a benchmark (its timing is
not the figure).
"""
import argparse
import hashlib
import json
import sys
import time
from benchio import write_json

DEFAULT_RUNS = (
    ('slope_landing_10', 'fusion', 0), ('slope_landing_10', 'pid', 0),
    ('slope_landing_30', 'fusion', 0), ('slope_landing_30', 'pid', 0),
    ('disturbance_sweep', 'fusion', 'disturbance_sweep-fusion-slope30-d60-s3'),
    ('disturbance_sweep', 'pid', 'disturbance_sweep-pid-slope10-d80-s1'),
    ('driving_vibration', 'pid', 'driving_vibration-pid-slope28-unfolded-s0'),
    ('driving_vibration', 'pid', 'driving_vibration-pid-slope0-folded-s0'),
    ('full_mission', 'fusion', 0),
)


def _select(spec):
    from landair_bringup.scenario import find_scenario
    name, controller, which = spec
    runs = find_scenario(name).runs(controllers=[controller])
    if isinstance(which, str):
        return next(r for r in runs if r.run_id == which)
    return runs[which]


def canonical(value):
    """Bit-exact text of a message or field value: messages field by field, sequences element
    by element, floats as float.hex."""
    fields = getattr(value, 'get_fields_and_field_types', None)
    if fields is not None:
        return '{' + ','.join(f'{name}:{canonical(getattr(value, name))}'
                              for name in fields()) + '}'
    if isinstance(value, (str, bytes)):
        return repr(value)
    if isinstance(value, (bool, int)) or type(value).__name__.startswith(('bool', 'int', 'uint')):
        return repr(int(value))
    if hasattr(value, '__len__'):
        return '[' + ','.join(canonical(v) for v in value) + ']'
    return float(value).hex()


def digest(run):
    """{outcome, steps, sim_time_s, sha256, loop_wall_s} of one pure run of ``run``."""
    from landair_bringup.execute import _record_messages, resolve_disturbance
    from landair_bringup.pure_loop import run_pure
    run = resolve_disturbance(run, say=lambda _t: None)
    t0 = time.perf_counter()
    result = run_pure(run, say=lambda _t: None)
    wall = time.perf_counter() - t0
    h = hashlib.sha256()
    for rec in result.records:
        for topic, msg in _record_messages(rec):
            h.update(topic.encode())
            h.update(canonical(msg).encode())
    return {'outcome': result.outcome.value, 'error': result.error,
            'steps': len(result.records), 'sim_time_s': result.sim_time_s,
            'sha256': h.hexdigest(), 'loop_wall_s': round(wall, 3)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--runs', nargs='+', metavar='RUN_ID', help='run ids (default: a fixed set)')
    ap.add_argument('--json', metavar='PATH')
    opts = ap.parse_args(argv)
    specs = DEFAULT_RUNS
    if opts.runs:
        specs = [(rid.split('-')[0], rid.split('-')[1], rid) for rid in opts.runs]
    out = {}
    for spec in specs:
        run = _select(spec)
        out[run.run_id] = digest(run)
        print(run.run_id, json.dumps(out[run.run_id]), file=sys.stderr, flush=True)
    print(json.dumps(out, indent=1))
    write_json(opts.json, out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
