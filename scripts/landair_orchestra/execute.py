"""One run end to end on a chosen backend, and its metrics from the bag it produced.

Backends:
- ``processes`` (default): every node a separate process (mission.run_stack).
- ``compose``: every node in one process on one executor (compose.run_composed).
- ``pure``: the pure-core loop, no ROS at all while simulating (pure_loop.run_pure); its
  messages are then serialized (rclpy's CDR serializer, no middleware) into an MCAP file with
  the recorder's own writer, so the metrics come from a bag in every case.

``execute_run(run, out_dir, backend)`` returns ``(row, data)``: the summary row
(report.summary_row) and the BagData read back from the bag (None without one).
"""
import os

from landair_orchestra import metrics as bagmetrics
from landair_orchestra.report import summary_row

BACKENDS = ('processes', 'compose', 'pure')


def execute_run(run, out_dir, backend='processes', say=print, with_viz=True, kill=None):
    if backend not in BACKENDS:
        raise ValueError(f'backend {backend!r} is not one of {", ".join(BACKENDS)}')
    os.makedirs(out_dir, exist_ok=True)
    if backend == 'processes':
        from landair_orchestra.mission import run_stack
        result = run_stack(run, out_dir, say=say, with_viz=with_viz, kill=kill)
    elif backend == 'compose':
        from landair_orchestra.compose import run_composed
        result = run_composed(run, out_dir, say=say, with_viz=with_viz)
    else:
        from landair_orchestra.pure_loop import run_pure, write_bag
        result = run_pure(run, say=say)
        result.bag = write_bag(result, os.path.join(out_dir, f'{run.run_id}.mcap'))
        result.out_dir = out_dir
    data, m = None, None
    if result.bag and os.path.exists(result.bag):
        try:
            data = bagmetrics.read_bag(result.bag)
            m = bagmetrics.run_metrics(data, run.kind,
                                       bagmetrics.MetricsConfig.from_scenario(run.metrics))
        except bagmetrics.MetricsError as exc:
            say(f'metrics: {exc}')
            m = {'problems': [str(exc)]}
    row = summary_row(run, result, m, result.bag)
    return row, data, result
