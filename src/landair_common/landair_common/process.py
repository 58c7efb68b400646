"""Child processes of tests, scripts and the orchestration: started, watched and stopped by PID.
Every child dies with this process (parent-death signal, landair_common.lifeline); ``run``
is subprocess.run with the same lifeline, for one-shot children of tests.

Pure (no rclpy). Rules this module enforces: a child is only ever signalled through its own PID
(never by name); stop() escalates SIGINT -> SIGTERM -> SIGKILL with a deadline each, and always
reaps the child; waits are bounded by deadlines and raise ``TimeoutError`` naming what was awaited.
"""
import os
import signal
import subprocess
import time

from landair_common.lifeline import child_popen_kwargs


def executable_path(package, executable):
    """Path of an installed executable, found the way ``ros2 run`` finds it.

    The package's prefix comes from the ament index (AMENT_PREFIX_PATH), the executable lives in
    ``<prefix>/lib/<package>/``. Raises FileNotFoundError naming what is missing.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError as exc:
        raise FileNotFoundError(f"package '{package}' is not in the ament index "
                                f'(is the workspace sourced?)') from exc
    path = os.path.join(prefix, 'lib', package, executable)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable '{executable}' in {os.path.dirname(path)}")
    return path


def wait_until(predicate, timeout, what, interval=0.01, idle=None):
    """Call ``predicate()`` until it returns a truthy value or ``timeout`` seconds pass; between
    two calls sleep ``interval`` s, or call ``idle()`` instead (e.g. an executor's spin_once).

    Returns the value; raises TimeoutError('timed out after Xs waiting for <what>').
    """
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise TimeoutError(f'timed out after {timeout:g} s waiting for {what}')
        if idle is None:
            time.sleep(interval)
        else:
            idle()


def proc_text(pid, name):
    """The text of /proc/<pid>/<name> (Linux), or None when it cannot be read (the process is
    gone, or the file is not ours to read)."""
    try:
        with open(f'/proc/{pid}/{name}', 'rb') as f:
            return f.read().decode(errors='replace')
    except OSError:
        return None


def proc_texts(name):
    """(pid, text of /proc/<pid>/<name>) of every process whose file can be read (Linux)."""
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            text = proc_text(entry, name)
            if text is not None:
                yield int(entry), text


def stat_fields(stat):
    """The fields of a /proc/<pid>/stat text after the parenthesised command name (which may
    hold spaces and parentheses): state, ppid, pgrp, session, ... (proc(5) fields 3 on)."""
    return stat.rsplit(')', 1)[-1].split()


def run(argv, **kwargs):
    """subprocess.run(argv, **kwargs) whose child dies with this process (SIGTERM on parent
    death, its own session) and holds this process's domain leases."""
    return subprocess.run(argv, **child_popen_kwargs(), **kwargs)


class ManagedProcess:
    """One child process with its output in a log file (or inherited), stopped by its PID.
    With ``pipes=True`` its stdin and stdout are text pipes (line-buffered) for a request/reply
    protocol, and only its stderr goes to the log file."""

    def __init__(self, name, argv, env=None, log_path=None, cwd=None, pipes=False):
        self.name = name
        self.argv = list(argv)
        self.env = env
        self.log_path = log_path
        self.cwd = cwd
        self.pipes = bool(pipes)   # True: stdin and stdout are pipes (proc.stdin / proc.stdout)
        self.proc = None
        self._log = None

    @property
    def pid(self):
        return None if self.proc is None else self.proc.pid

    def start(self):
        if self.proc is not None:
            raise RuntimeError(f'{self.name} already started')
        out = None
        if self.log_path is not None:
            self._log = open(self.log_path, 'ab')
            out = self._log
        # A new session: a Ctrl-C in the user's terminal reaches the orchestrator only, which then
        # stops its children in order instead of all of them racing. The child dies with this
        # process (SIGTERM on parent death) and holds its domain leases (landair_common.lifeline).
        lifeline = child_popen_kwargs()
        if self.pipes:
            self.proc = subprocess.Popen(self.argv, env=self.env, cwd=self.cwd,
                                         stdout=subprocess.PIPE, stderr=out,
                                         stdin=subprocess.PIPE, text=True, bufsize=1, **lifeline)
        else:
            self.proc = subprocess.Popen(self.argv, env=self.env, cwd=self.cwd, stdout=out,
                                         stderr=subprocess.STDOUT if out else None,
                                         stdin=subprocess.DEVNULL, **lifeline)
        return self

    def poll(self):
        """Exit status, or None while running."""
        return None if self.proc is None else self.proc.poll()

    def running(self):
        return self.proc is not None and self.proc.poll() is None

    def signal(self, sig):
        if self.running():
            self.proc.send_signal(sig)

    def stop(self, sigint_timeout=10.0, sigterm_timeout=5.0):
        """SIGINT, then SIGTERM, then SIGKILL, each after its deadline. Returns the exit status.

        The returned status is the child's own when it exited on SIGINT or SIGTERM; a killed
        child gives -9. Always reaps the child and closes its log.
        """
        if self.proc is None:
            return None
        try:
            for sig, timeout in ((signal.SIGINT, sigint_timeout),
                                 (signal.SIGTERM, sigterm_timeout)):
                if self.proc.poll() is not None:
                    break
                self.proc.send_signal(sig)
                try:
                    self.proc.wait(timeout)
                except subprocess.TimeoutExpired:
                    continue
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            return self.proc.returncode
        finally:
            for pipe in (self.proc.stdin, self.proc.stdout):
                if pipe is not None:
                    try:
                        pipe.close()
                    except OSError:
                        pass
            if self._log is not None:
                self._log.close()
                self._log = None

    def read_log(self):
        if self.log_path is None or not os.path.exists(self.log_path):
            return ''
        with open(self.log_path, 'rb') as f:
            return f.read().decode(errors='replace')

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
