"""The lockstep protocol's bookkeeping, shared by every node that takes part in it. Pure.

Protocol (documented in the landair_sim README): the plant publishes its state for control step
k; every participant answers with its own message tagged ``step = k``; the plant integrates the
period [t_k, t_k+1) only once it holds every required answer for k. While it waits it re-publishes
state k every ``resend_period`` (wall) seconds, and a participant that sees state k again re-sends
its cached answer for k, so a message published before a subscription matched is not a deadlock.

Run identity: the plant stamps every state with its ``run_id`` (a random nonzero incarnation,
new at every start, unless the run sets it); a participant follows the run_id of the first
state it takes (``RunFollower``) and ignores, counts and names every state of another run, so a
stray PlantState (a second plant, a ``replay`` into the live domain) never stalls the stack.
Each participant stamps its answers with the run_id it follows and its own incarnation
(``source_id``); the plant accepts answers of its own run only, and on each command topic from
one source (landair_sim.plant_node).

``StepGate`` collects the answers for the step in progress: answers for an older step are late
duplicates (ignored and counted), answers for a newer step are a protocol error (raised).
"""
import os


def incarnation():
    """A random nonzero 32-bit id: a run_id or a source_id (new at every process start)."""
    return int.from_bytes(os.urandom(4), 'little') or 1


class RunFollower:
    """A participant's side of the run identity: ``follows(run_id)`` is True for the run it
    follows (the first one offered), False for any other (counted in ``foreign``)."""

    def __init__(self):
        self.run_id = None
        self.foreign = 0
        self.foreign_runs = set()

    def follows(self, run_id):
        run_id = int(run_id)
        if self.run_id is None:
            self.run_id = run_id
        if run_id == self.run_id:
            return True
        self.foreign += 1
        self.foreign_runs.add(run_id)
        return False

    def describe(self):
        """One line for logs and /diagnostics."""
        runs = ', '.join(f'{r:#010x}' for r in sorted(self.foreign_runs)[:4])
        return (f'{self.foreign} PlantState of other runs ignored ({runs}); following run '
                f'{self.run_id:#010x}' if self.run_id is not None else 'no run yet')


class LockstepError(RuntimeError):
    """A participant answered a step the plant has not reached."""


class StepGate:
    """Waits for one answer per required input for the current step."""

    def __init__(self, required):
        if not required:
            raise ValueError('StepGate needs at least one required input')
        self.required = tuple(required)
        self.step = 0
        self._answers = {}
        self.late = 0

    def offer(self, name, step, value):
        """Store ``value`` as input ``name`` for ``step``; True when the step is complete."""
        if name not in self.required:
            raise ValueError(f"'{name}' is not a lockstep input (expected one of "
                             f'{", ".join(self.required)})')
        if step < self.step:
            self.late += 1
            return False
        if step > self.step:
            raise LockstepError(f"'{name}' answered step {step} while the plant is at step "
                                f'{self.step}')
        self._answers[name] = value
        return self.complete()

    def complete(self):
        return all(name in self._answers for name in self.required)

    def missing(self):
        return [name for name in self.required if name not in self._answers]

    def take(self):
        """Return the answers of the current step and move to the next step."""
        if not self.complete():
            raise LockstepError(f'step {self.step} is missing {", ".join(self.missing())}')
        answers, self._answers = self._answers, {}
        self.step += 1
        return answers


class StepJoin:
    """A participant's side: gathers the inputs of one step from several topics.

    ``offer(name, step, value)`` returns the dict of inputs once all required inputs for the
    same step have arrived (each step fires at most once); older steps than the last fired one
    are ignored. Inputs may arrive for several steps ahead (a fast topic) and are kept by step.
    """

    def __init__(self, required, keep=64):
        self.required = tuple(required)
        self.keep = keep
        self.last_fired = -1
        self._pending = {}

    def offer(self, name, step, value):
        if step <= self.last_fired:
            return None
        slot = self._pending.setdefault(step, {})
        slot[name] = value
        if all(n in slot for n in self.required):
            self.last_fired = step
            for old in [s for s in self._pending if s <= step]:
                del self._pending[old]
            return slot
        if len(self._pending) > self.keep:
            del self._pending[min(self._pending)]
        return None
