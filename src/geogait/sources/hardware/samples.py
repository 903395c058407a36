"""The samples a robot streams back during a hardware trial: validation and measurement sanity checks.

Internal to :class:`geogait.sources.hardware.source.HardwareTrialSource`:
:class:`_Samples` collects what ``read_state`` returns, dropping (and
counting) duplicates, samples with NaN or inf and physically implausible
ones; the constants below say what is plausible.
"""

from __future__ import annotations

import numpy as np

from geogait.data.sanity import PLAUSIBLE_BODY_SPEED  # one definition: the fastest plausible body, body lengths/s
from geogait.data.trajectory import MIN_SAMPLES, Trajectory
from geogait.errors import InputError, InputTypeError
from geogait.sources.hardware.limits import PLAUSIBLE_ANGLE, PLAUSIBLE_JOINT_RATE

__all__ = ["MEASUREMENT_RATE_FACTOR", "PLAUSIBLE_TURN_RATE", "MEASUREMENT_JUMP_ALLOWANCE",
           "MAX_IMPLAUSIBLE_IN_A_ROW", "MAX_INVALID_IN_A_ROW", "PLAUSIBLE_BODY_SPEED"]

#: Measured joint speed (a factor on ``max_rate``) beyond which a sample is implausible: a
#: servo that follows rate-limited set-points overshoots its commanded speed by well under 2x
#: (first-order lag, backlash); 3x leaves margin, while the glitches seen in practice (a
#: wrapped encoder, a corrupted byte, a 50 rad spike) are orders of magnitude faster.
MEASUREMENT_RATE_FACTOR = 3.0
#: Fastest plausible body turning rate, rad/s (same reasoning as PLAUSIBLE_JOINT_RATE).
PLAUSIBLE_TURN_RATE = 50.0
#: Jump between two samples always accepted, in radians (joints, heading) or body lengths
#: (position): sensor noise and quantisation (encoders ~0.002 rad, motion capture ~0.01
#: body length) with margin, so samples close together in time are not refused for noise.
MEASUREMENT_JUMP_ALLOWANCE = 0.05
#: Implausible samples in a row after which the trial is aborted (reason ``"implausible"``):
#: isolated glitches are dropped and counted; ten in a row (0.1 s at 100 Hz) mean the sensor
#: or the robot is not doing what the checks assume, and the gait must not go on.
MAX_IMPLAUSIBLE_IN_A_ROW = 10
#: Unusable samples in a row (NaN or infinite values, or implausible ones) after which the trial is
#: aborted (reason ``"invalid"``), the same limit as :data:`MAX_IMPLAUSIBLE_IN_A_ROW` for the same
#: reason: a sensor that reports NaN ten times in a row has failed, and set-points must not go on
#: blind (with ``timeout=None`` nothing else would stop them: all 101 of 101 were sent, issue 25).
MAX_INVALID_IN_A_ROW = MAX_IMPLAUSIBLE_IN_A_ROW


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class _Samples:
    """Collects samples from ``read_state``: validation, dropping duplicates, invalid and
    implausible ones.

    ``joint_speed`` (n,) is the fastest plausible speed of each joint (rad/s); a sample whose
    joints, position or heading moved further from the last accepted sample than physically
    plausible (speed * time + :data:`MEASUREMENT_JUMP_ALLOWANCE`), or with an angle beyond
    :data:`PLAUSIBLE_ANGLE`, is dropped and counted (``implausible``). While ``keep`` is False
    (the pre-trial ramp) accepted samples only move the reference, they are not recorded.
    """

    def __init__(self, n: int, last_t: float = -np.inf, actuated: np.ndarray | None = None,
                 joint_speed: np.ndarray | None = None, step_allowance: np.ndarray | None = None):
        self.n, self.last_t = n, last_t
        # a servo may reach a new set-point (one rate step away) between two reads at any read rate
        self.step_allowance = np.zeros(n) if step_allowance is None else step_allowance
        self.actuated = np.ones(n, dtype=bool) if actuated is None else actuated
        self.joint_speed = np.full(n, PLAUSIBLE_JOINT_RATE) if joint_speed is None else joint_speed
        self.t: list[float] = []
        self.g: list[np.ndarray] = []
        self.r: list[np.ndarray] = []
        self.cmd: list[np.ndarray] = []  # the set-point in force when each kept sample arrived
        self.cost: list[float] = []  # NaN where a sample had no cost rate
        self.duplicates = self.invalid = self.implausible = 0
        self.implausible_run = 0  # implausible samples since the last accepted one
        self.unusable_run = 0  # invalid (NaN/inf) or implausible samples since the last accepted one
        self.last_invalid = ""
        self.last_bad = ""
        self.ref: tuple[np.ndarray, np.ndarray] | None = None  # (r, g) of the last accepted sample
        self.keep = True

    def __len__(self):
        return len(self.t)

    def _parse(self, sample):
        if not isinstance(sample, (tuple, list)) or len(sample) not in (3, 4):
            raise InputTypeError(f"HardwareTrialSource: read_state must return (t, g, r), (t, g, r, "
                                 f"cost_rate) or None, got {type(sample).__name__} {sample!r:.200}")
        try:
            t = float(sample[0])
            g = np.asarray(sample[1], dtype=float).reshape(-1)
            r = np.asarray(sample[2], dtype=float).reshape(-1)
            c = float(sample[3]) if len(sample) == 4 and sample[3] is not None else np.nan
        except (TypeError, ValueError) as exc:
            raise InputTypeError(f"HardwareTrialSource: read_state returned a sample that is not "
                                 f"numeric ({exc}): {sample!r:.200}") from None
        if g.shape != (3,):
            raise InputError(f"HardwareTrialSource: read_state's pose g must be (x, y, theta), 3 "
                             f"numbers, got {g.size}")
        if r.shape != (self.n,):
            raise InputError(f"HardwareTrialSource: read_state's joint angles r have {r.size} "
                             f"values but the gait has {self.n} shape variables"
                             if self.actuated.all() else
                             f"HardwareTrialSource: read_state's joint angles r have {r.size} "
                             f"values but the robot has {self.n} joints (actuated mask of length "
                             f"{self.n})")
        return t, g, r, c

    def _implausible(self, t: float, g: np.ndarray, r: np.ndarray) -> str:
        """Why the sample is physically implausible, or '' if it is not."""
        big = np.flatnonzero(np.abs(r) > PLAUSIBLE_ANGLE)
        if big.size:
            j = int(big[0])
            return f"joint {j} at {r[j]:.6g} rad (|angle| > PLAUSIBLE_ANGLE = {PLAUSIBLE_ANGLE:.4g})"
        if self.ref is None or not np.isfinite(self.last_t):
            return ""
        dt = t - self.last_t
        r0, g0 = self.ref
        jump = np.abs(r - r0)
        allowed = self.joint_speed * dt + self.step_allowance + MEASUREMENT_JUMP_ALLOWANCE
        bad = np.flatnonzero(jump > allowed)
        if bad.size:
            j = int(bad[0])
            return (f"joint {j} jumped {jump[j]:.4g} rad in {dt:.4g} s (plausible: {self.joint_speed[j]:.4g} "
                    f"rad/s)")
        d = float(np.hypot(*(g[:2] - g0[:2])))
        if d > PLAUSIBLE_BODY_SPEED * dt + MEASUREMENT_JUMP_ALLOWANCE:
            return (f"the pose moved {d:.4g} body lengths in {dt:.4g} s (PLAUSIBLE_BODY_SPEED = "
                    f"{PLAUSIBLE_BODY_SPEED:g} body lengths/s)")
        turn = abs(float(_wrap(g[2] - g0[2])))
        if turn > PLAUSIBLE_TURN_RATE * dt + MEASUREMENT_JUMP_ALLOWANCE:
            return (f"the heading turned {turn:.4g} rad in {dt:.4g} s (PLAUSIBLE_TURN_RATE = "
                    f"{PLAUSIBLE_TURN_RATE:g} rad/s)")
        return ""

    def add(self, sample, commanded: np.ndarray | None = None, *, check_jumps: bool = True) -> bool:
        """Validate one sample; accept it if finite, newer than the last accepted and plausible.

        Returns True if accepted (recorded when ``keep``); ``commanded`` is the set-point in force
        (n_u,), recorded beside a kept sample. ``check_jumps=False`` checks only absurd values
        (for the first sample of the pre-trial state).
        """
        t, g, r, c = self._parse(sample)
        if not (np.isfinite(t) and np.isfinite(g).all() and np.isfinite(r).all()) or np.isinf(c):
            self.invalid += 1
            self.unusable_run += 1
            bad = [name for name, ok in (("t", np.isfinite(t)), ("g", np.isfinite(g).all()),
                                         ("r", np.isfinite(r).all()), ("cost_rate", not np.isinf(c))) if not ok]
            self.last_invalid = f"{', '.join(bad)} not finite"
            return False
        if not t > self.last_t:
            self.duplicates += 1
            return False
        why = self._implausible(t, g, r) if check_jumps else (
            "" if np.abs(r).max() <= PLAUSIBLE_ANGLE else
            f"an angle of {r[np.argmax(np.abs(r))]:.6g} rad (|angle| > PLAUSIBLE_ANGLE)")
        if why:
            self.implausible += 1
            self.implausible_run += 1
            self.unusable_run += 1
            self.last_bad = f"sample at t = {t:.6g}: {why}"
            return False
        self.implausible_run = self.unusable_run = 0
        self.last_t = t
        self.ref = (r, g)
        if self.keep:
            self.t.append(t)
            self.g.append(g)
            self.r.append(r)
            self.cmd.append(r[self.actuated] if commanded is None else np.asarray(commanded, dtype=float))
            self.cost.append(c)
        return True

    def arrays(self):
        t = np.array(self.t, dtype=float)
        r = np.array(self.r, dtype=float).reshape(-1, self.n)
        g = np.array(self.g, dtype=float).reshape(-1, 3)
        cost = np.array(self.cost, dtype=float)
        return t, r, g, (cost if cost.size and not np.isnan(cost).any() else None)

    def commanded(self) -> np.ndarray:
        return np.array(self.cmd, dtype=float).reshape(-1, int(np.count_nonzero(self.actuated)))

    def trajectory(self) -> Trajectory | None:
        """The samples as a Trajectory, or None if there are too few; may raise TrajectoryError."""
        if len(self) < MIN_SAMPLES:
            return None
        t, r, g, cost = self.arrays()
        return Trajectory(t, r, g, cost, commanded=self.commanded(), actuated=self.actuated)
