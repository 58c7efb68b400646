"""A child process of a test that never outlives it."""
import contextlib
import subprocess

from landair_common.lifeline import child_popen_kwargs


@contextlib.contextmanager
def reaped_child(argv, env):
    """Popen of argv with env, stdout and stderr merged into one text pipe and the lifeline's
    kwargs (it dies with the test process); killed and waited for on leaving the block if it
    still runs."""
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, **child_popen_kwargs())
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
