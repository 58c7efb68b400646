"""Progress lines of a run and the runs-done bar of ``make run`` (pure: no rclpy).

``stamp(sim_t, rtf)`` is the ``[   12.34 s sim | RTF 0.45]`` prefix of every progress line of the
process and pure backends; a real-time factor that is not known yet (before the second /clock)
is left out rather than printed as ``nan``. ``mode_line`` adds a mode change, with its reason in
parentheses only when there is one.

``RunsProgress`` shows runs done / total with an ETA: with tqdm when the stream is a terminal
(the bar stays at the bottom, every line is written above it), plain lines otherwise (logs,
CI): ``run 2/4 done, 190 s elapsed, ETA 190 s``.
"""
import math
import sys
import time


def stamp(sim_t, rtf=float('nan')):
    """'[   12.34 s sim | RTF 0.45]' (s simulated, real-time factor), RTF left out when unknown."""
    if rtf is None or not math.isfinite(rtf):
        return f'[{sim_t:8.2f} s sim]'
    return f'[{sim_t:8.2f} s sim | RTF {rtf:4.2f}]'


def mode_line(sim_t, rtf, mode, reason='', fault=''):
    """A mode change: stamp, 'mode NAME', ' (reason)' if any, ' FAULT: ...' if any."""
    why = f' ({reason})' if reason else ''
    bad = f' FAULT: {fault}' if fault else ''
    return f'{stamp(sim_t, rtf)} mode {mode}{why}{bad}'


class RunsProgress:
    """Runs done out of ``total`` with an ETA (mean wall time per finished run). stream: where
    lines go (default stdout); tqdm draws a bar there only when it is a terminal."""

    def __init__(self, total, stream=None, desc='runs'):
        self.total = int(total)
        self.stream = stream or sys.stdout
        self.done = 0
        self.t0 = time.monotonic()
        self.bar = None
        if getattr(self.stream, 'isatty', lambda: False)():
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, desc=desc, unit='run', file=self.stream,
                            dynamic_ncols=True)

    def write(self, text):
        """One line of output, above the bar when there is one."""
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def run_done(self, label=''):
        """Count one finished run; without a bar, print the runs-done line with the ETA."""
        self.done += 1
        if self.bar is not None:
            if label:
                self.bar.set_postfix_str(label)
            self.bar.update(1)
            return
        elapsed = time.monotonic() - self.t0
        eta = elapsed / self.done * (self.total - self.done)
        self.write(f'run {self.done}/{self.total} done{f" ({label})" if label else ""}, '
                   f'{elapsed:.0f} s elapsed, ETA {eta:.0f} s')

    def close(self):
        if self.bar is not None:
            self.bar.close()
