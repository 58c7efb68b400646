"""Small kinematic stand-ins for the arm servos and the robot, to run the FSM headless. Pure.

Not the physics plant (that is landair_sim.plant): just enough behaviour to exercise the FSM tick
by tick in tests and demos, with faults that can be switched on.

``ServoModel``: per arm a rate-limited fold servo and a lock pin with a travel time. A pin only
goes in where its arm sits at a lock position (0 or the folded angle, within ``lock_window``);
elsewhere it stops half-way, as a real pin hits the side of the arm. An arm whose pin is not fully
out does not move. Faults: ``stalled[i]`` (servo i does not move), ``pin_stuck[i]`` (pin i does not
move at all).

``KinematicRobot``: a point that follows the FSM's setpoint at the setpoint speed when the FSM
allows it (DRIVE with drive_enabled, or rotors_enabled), falls when the rotors are off in the
air, and reports wheel contact and suspension compression when its centre of mass is at the
resting height above the terrain.
"""
import dataclasses

import numpy as np

from landair_fsm.config import FOLDED_ANGLE
from landair_fsm.machine import TickInput
from landair_fsm.sequencer import ServoSample


@dataclasses.dataclass(frozen=True)
class ServoModelConfig:
    folded_angles: tuple = (FOLDED_ANGLE,) * 4   # rad
    max_rate: float = 1.5          # rad/s, servo rate limit
    pin_travel_time: float = 0.3   # s, from fully out to fully in
    lock_window: float = 0.02      # rad, a pin goes in only this close to a lock position
    blocked_travel: float = 0.4    # 1, where a pin stops when the arm is not at a lock position
    engaged_threshold: float = 0.98
    retracted_threshold: float = 0.02


class ServoModel:
    """Four fold servos and four lock pins (FL, FR, RL, RR), stepped with a fixed dt (s)."""

    def __init__(self, config=None, folded=False):
        self.config = config or ServoModelConfig()
        self.folded = np.array(self.config.folded_angles, dtype=float)
        self.angle = self.folded.copy() if folded else np.zeros(4)
        self.rate = np.zeros(4)
        self.pin = np.ones(4)
        self.target = self.angle.copy()
        self.engage = np.ones(4, dtype=bool)
        self.stalled = np.zeros(4, dtype=bool)
        self.pin_stuck = np.zeros(4, dtype=bool)

    def command(self, fold_target, lock_engage):
        self.target = np.array(fold_target, dtype=float)
        self.engage = np.array(lock_engage, dtype=bool)

    def step(self, dt):
        cfg = self.config
        at_lock = ((np.abs(self.angle) <= cfg.lock_window)
                   | (np.abs(self.angle - self.folded) <= cfg.lock_window))
        limit = np.where(at_lock, 1.0, cfg.blocked_travel)
        dp = dt / cfg.pin_travel_time
        goal = np.where(self.engage, limit, 0.0)
        # A pin blocked half-way stays where it is; it does not jump back out.
        goal = np.where(self.engage & (self.pin > limit), self.pin, goal)
        new_pin = self.pin + np.clip(goal - self.pin, -dp, dp)
        self.pin = np.where(self.pin_stuck, self.pin, new_pin)
        free = (self.pin <= 0.0) & ~self.stalled
        step = np.clip(self.target - self.angle, -cfg.max_rate * dt, cfg.max_rate * dt)
        step = np.where(free, step, 0.0)
        self.angle = self.angle + step
        self.rate = step / dt

    def sample(self, stamp):
        cfg = self.config
        return ServoSample.from_pin_travel(stamp, self.angle, self.rate, self.pin,
                                           cfg.engaged_threshold, cfg.retracted_threshold)


class KinematicRobot:
    """A point robot on flat terrain (height ``terrain`` m) that obeys the FSM's gates."""

    def __init__(self, position=(0.0, 0.0), rest_height=0.35, terrain=0.0, climb_speed=1.0,
                 fall_speed=2.0):
        self.rest_height = rest_height
        self.terrain = terrain
        self.climb_speed = climb_speed
        self.fall_speed = fall_speed
        self.position = np.array([position[0], position[1], terrain + rest_height])
        self.velocity = np.zeros(3)

    def step(self, out, dt):
        """Move for dt (s) following the FSM output ``out`` (TickOutput)."""
        ground = self.terrain + self.rest_height
        target = np.array(out.setpoint.position, dtype=float)
        speed = max(out.setpoint.speed, 0.3)
        new = self.position.copy()
        if out.rotors_enabled:
            target[2] = max(target[2], ground)
            delta = target - self.position
            dist = float(np.linalg.norm(delta))
            new = target if dist <= speed * dt else self.position + delta / dist * speed * dt
        elif out.drive_enabled:
            delta = target[:2] - self.position[:2]
            dist = float(np.linalg.norm(delta))
            new[:2] = (target[:2] if dist <= speed * dt
                       else self.position[:2] + delta / dist * speed * dt)
        if not out.rotors_enabled and new[2] > ground:
            new[2] = max(ground, new[2] - self.fall_speed * dt)
        self.velocity = (new - self.position) / dt
        self.position = new

    def tick_input(self, servo_sample):
        h = self.position[2] - self.terrain
        contact = h <= self.rest_height + 1e-9
        stroke = 0.02 if contact else 0.0
        return TickInput(position=self.position, velocity=self.velocity,
                         orientation=(0.0, 0.0, 0.0, 1.0), height_above_ground=h,
                         terrain_height=self.terrain, wheel_contact=(contact,) * 4,
                         suspension_stroke=(stroke,) * 4, servo=servo_sample)


class HeadlessRig:
    """The FSM core closed around a ServoModel and a KinematicRobot, stepped every ``dt`` s.

    ``freeze_feedback = True`` keeps handing the machine the last servo sample (with its old
    stamp), as a node does when the servo feedback stream stops. ``history`` holds one
    (t, TickOutput, ServoSample) per tick.
    """

    def __init__(self, machine, servo, robot, dt=0.01, t0=0.0):
        self.machine = machine
        self.servo = servo
        self.robot = robot
        self.dt = dt
        self.t0 = t0
        self.k = 0
        self.freeze_feedback = False
        self.history = []
        self._sample = None

    @property
    def now(self):
        return self.t0 + self.k * self.dt

    def step(self):
        t = self.now
        if not self.freeze_feedback or self._sample is None:
            self._sample = self.servo.sample(t)
        out = self.machine.tick(t, self.robot.tick_input(self._sample))
        self.history.append((t, out, self._sample))
        self.servo.command(out.fold_target, out.lock_engage)
        self.servo.step(self.dt)
        self.robot.step(out, self.dt)
        self.k += 1
        return out

    def run_until(self, predicate, max_time, what):
        """Step until ``predicate(out)`` is true; TimeoutError after ``max_time`` simulated s."""
        end = self.now + max_time
        while self.now <= end:
            out = self.step()
            if predicate(out):
                return out
        raise TimeoutError(f'{what} not reached within {max_time:g} s of simulation time')
