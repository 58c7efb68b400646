"""A/B of one benchmark between two workspaces (e.g. main and a branch), in one invocation.

    python bench/ab.py --a /work/main --b . --pairs 5 --key rtf --key rtf_warm -- \\
        python /abs/path/bench/bench_modes.py pure --repeats 2

``--a-src-only``: A is a plain checkout (``git worktree add --detach ../base <commit>``) without
its own build; it runs in B's built environment with A's src/ packages first on PYTHONPATH.
The command (one benchmark that writes a JSON document when given ``--json PATH``) runs
``--pairs`` times in each workspace, alternately A, B, A, B, ...: each time in a fresh process
started as ``bash -c 'cd ROOT && source scripts/env.sh && exec COMMAND --json PATH'``, so it
imports that workspace's packages (give the benchmark script by absolute path to run the same
benchmark code against both). For each ``--key`` of the JSON it prints the median of A, the
median of B and the median of the per-pair ratios B / A (pairing keeps the ratio meaningful
while the machine's load drifts; quote the median ratio, not the absolute figures). Bounded:
each run is stopped (by PID, via landair_common.process) after ``--timeout`` seconds. Writes the
whole record as JSON to ``--json`` if given.
"""
import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

from landair_common.process import ManagedProcess
from benchio import write_json


def overlay(root):
    """Shell text that puts the Python packages of checkout ``root`` (its src/<package>/
    folders) first on PYTHONPATH."""
    src = os.path.join(root, 'src')
    dirs = sorted(os.path.join(src, d) for d in os.listdir(src)
                  if os.path.isdir(os.path.join(src, d, d)))
    return 'export PYTHONPATH=' + shlex.quote(':'.join(dirs)) + '${PYTHONPATH:+:$PYTHONPATH}'


def run_once(root, command, timeout, workdir, label, env_root=None):
    """The JSON document of one run of ``command`` in workspace ``root`` (or {'error': ...});
    env_root: take the built environment of that workspace and ``root``'s Python packages over
    it (``overlay``)."""
    out = os.path.join(workdir, f'{label}.json')
    setup = f'cd {shlex.quote(root)} && source scripts/env.sh'
    if env_root:
        setup = (f'source {shlex.quote(os.path.join(env_root, "scripts", "env.sh"))} && '
                 f'{overlay(root)} && cd {shlex.quote(root)}')
    script = (f'{setup} && exec '
              + ' '.join(shlex.quote(c) for c in command) + f' --json {shlex.quote(out)}')
    proc = ManagedProcess(label, ['bash', '-c', script],
                          log_path=os.path.join(workdir, f'{label}.log')).start()
    t0 = time.monotonic()
    try:
        proc.proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.stop()
        return {'error': f'timed out after {timeout:g} s'}
    proc.stop()
    try:
        with open(out, encoding='utf-8') as f:
            doc = json.load(f)
    except (OSError, ValueError) as exc:
        return {'error': f'no JSON ({exc}): {proc.read_log()[-800:]}'}
    doc['process_wall_s'] = time.monotonic() - t0
    return doc


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if '--' not in argv:
        print('ab.py: give the benchmark command after --', file=sys.stderr)
        return 2
    cut = argv.index('--')
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--a', required=True, help='workspace root of A (the baseline)')
    ap.add_argument('--b', required=True, help='workspace root of B')
    ap.add_argument('--a-src-only', action='store_true',
                    help="A is a checkout without its own build: run it with B's built "
                    "environment and A's src/ Python packages over it (valid while the message "
                    'package is the same in both)')
    ap.add_argument('--pairs', type=int, default=5)
    ap.add_argument('--key', action='append', required=True, help='JSON key to compare')
    ap.add_argument('--timeout', type=float, default=600.0, help='s, bound of one run')
    ap.add_argument('--json', metavar='PATH')
    opts = ap.parse_args(argv[:cut])
    command = argv[cut + 1:]
    if not 1 <= opts.pairs <= 50:
        ap.error('--pairs must be in [1, 50]')
    roots = {'A': os.path.abspath(opts.a), 'B': os.path.abspath(opts.b)}
    runs = {'A': [], 'B': []}
    with tempfile.TemporaryDirectory(prefix='landair-ab-') as workdir:
        for i in range(opts.pairs):
            for side in ('A', 'B'):
                env_root = roots['B'] if side == 'A' and opts.a_src_only else None
                doc = run_once(roots[side], command, opts.timeout, workdir, f'{side}{i}',
                               env_root)
                runs[side].append(doc)
                shown = {k: doc.get(k) for k in opts.key}
                error = f' {doc["error"]}' if 'error' in doc else ''
                print(f'[ab] pair {i} {side}: {shown}{error}', flush=True)
    summary = {}
    for key in opts.key:
        a = [d.get(key) for d in runs['A']]
        b = [d.get(key) for d in runs['B']]
        ratios = [y / x for x, y in zip(a, b) if x and y]
        summary[key] = {
            'median_a': statistics.median([x for x in a if x]) if any(a) else None,
            'median_b': statistics.median([y for y in b if y]) if any(b) else None,
            'median_ratio_b_over_a': statistics.median(ratios) if ratios else None,
            'ratios': ratios}
        s = summary[key]
        print(f'{key}: A median {s["median_a"]}, B median {s["median_b"]}, '
              f'B/A median of {len(ratios)} pairs {s["median_ratio_b_over_a"]}')
    doc = {'a': roots['A'], 'b': roots['B'], 'command': command, 'pairs': opts.pairs,
           'load_average_end': list(os.getloadavg()), 'summary': summary, 'runs': runs}
    write_json(opts.json, doc)
    return 0


if __name__ == '__main__':
    sys.exit(main())
