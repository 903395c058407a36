"""A MuJoCo model as a trial source (extra ``geogait[mujoco]``).

:class:`MuJoCoTrialSource` runs the optimizer's trials (the
:class:`~geogait.sources.base.TrialSource` protocol, ``run(gait, cycles, rng) ->
Trajectory``) on any MJCF model: named joints follow the gait through
position servos, and the trial records what a robot's sensors would, at a
fixed number of samples per cycle:

* ``r``: the executed angles of the named joints (radians; the model's
  position units for slide joints);
* ``g``: the planar pose ``(x, y, theta)`` of a named body or site, or the
  mean frame of a chain of bodies (:meth:`MuJoCoTrialSource.pose`);
* ``cost_rate``: the power drawn by the servos (``power=``);
* ``commanded``: the set-points the servos were given, after the safety clamp.

MuJoCo itself is deterministic, so the thesis's system noise enters through
the set-points: they are drawn by :func:`geogait.systems.noisy_setpoints`
(eq. 2.18, a noisy phase plus an Ornstein-Uhlenbeck offset) in the model's
time units (seconds). Before they reach the servos every set-point passes
:func:`geogait.sources.hardware.source.safety_clamp` (joint limits from the model's joint
ranges, or given, and an optional rate limit), and a
:class:`~geogait.sources.hardware.source.SetpointClampWarning` says when it changed any:
geogait commands robots, and a gait tried in simulation is one step away
from a robot.

``mujoco`` is imported only when a source is made; without it a
:class:`MuJoCoNotInstalledError` names ``pip install geogait[mujoco]``.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from geogait.errors import GeogaitError, InputError, InputTypeError, refuse_unknown
from geogait.sources.base import gait_callable, trial_rng
from geogait.sources.hardware.limits import JointLimits, SetpointClampWarning, check_plausible_gait, safety_clamp
from geogait.data.trajectory import Trajectory

__all__ = ["MuJoCoTrialSource", "MuJoCoTrialReport", "MuJoCoNotInstalledError", "MuJoCoSimulationError",
           "CONTROL_MODES", "POWER_MODES", "POSE_POINTS", "DEFAULT_PERIOD_S", "DEFAULT_SAMPLES_PER_CYCLE"]

#: How the named joints are servoed: the model's own position actuators, or a PD law computed here.
CONTROL_MODES = ("actuators", "pd")
#: How servo power enters ``cost_rate``: ``|tau * qdot|`` summed over joints, or its positive part.
POWER_MODES = ("abs", "positive")
#: Which point of a body stands for its position: its frame origin or its centre of mass.
POSE_POINTS = ("origin", "com")
#: Default period of one cycle, seconds (model time units).
DEFAULT_PERIOD_S = 1.0
#: Default samples per cycle: the thesis's about 100 samples per cycle (§2.5.2).
DEFAULT_SAMPLES_PER_CYCLE = 100
#: Relative tolerance when checking that a position actuator's bias cancels its gain
#: (``biasprm[1] = -gainprm[0]``): MuJoCo writes them from one ``kp`` attribute, so they agree
#: to rounding; anything else is a general actuator whose control is not a set-point.
_SERVO_RTOL = 1e-9
#: MuJoCo warnings that mean the state left the finite numbers (MuJoCo then resets the state
#: silently, which must never pass for a trial).
_BAD_STATE_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")
#: How many names an error message lists at most.
_MAX_NAMES = 40

#: The keyword options of :class:`MuJoCoTrialSource` (anything else is refused by name).
_OPTION_NAMES = ("body", "site", "chain", "point", "control", "kp", "kv", "power", "period", "samples_per_cycle",
                 "alpha", "eta", "joint_limits", "max_rate", "body_length", "keyframe")


class MuJoCoNotInstalledError(GeogaitError, ImportError):
    """The optional dependency ``mujoco`` is not installed (``pip install geogait[mujoco]``)."""


class MuJoCoSimulationError(GeogaitError, RuntimeError):
    """The MuJoCo simulation left the finite numbers (unstable gains or timestep); no trajectory is returned."""


def _import_mujoco():
    try:
        import mujoco
    except ImportError as exc:
        raise MuJoCoNotInstalledError(
            "MuJoCoTrialSource needs the MuJoCo simulator, which is not installed; install it with: "
            "pip install geogait[mujoco]") from exc
    return mujoco


@dataclass(frozen=True)
class MuJoCoTrialReport:
    """What one trial of a :class:`MuJoCoTrialSource` did (its ``last_report``).

    Attributes
    ----------
    samples : int
        Recorded samples.
    physics_steps : int
        MuJoCo steps taken.
    tracking_rms, tracking_max : float
        RMS and largest ``|executed - commanded|`` over samples and joints
        (radians): how well the servos follow the set-points.
    tracking_rms_per_joint : tuple of float
    clamped : int
        Set-points the safety clamp changed.
    mean_power : float
        Mean of ``cost_rate`` (model units, W for SI models).
    wall_time_s : float
        Seconds of host time the simulation took.
    """

    samples: int
    physics_steps: int
    tracking_rms: float
    tracking_max: float
    tracking_rms_per_joint: tuple
    clamped: int
    mean_power: float
    wall_time_s: float

    def to_dict(self) -> dict:
        return {"samples": self.samples, "physics_steps": self.physics_steps,
                "tracking_rms": self.tracking_rms, "tracking_max": self.tracking_max,
                "tracking_rms_per_joint": list(self.tracking_rms_per_joint), "clamped": self.clamped,
                "mean_power": self.mean_power, "wall_time_s": self.wall_time_s}


def _names(mujoco, model, obj, count: int) -> list[str]:
    out = []
    for i in range(count):
        name = mujoco.mj_id2name(model, obj, i)
        if name:
            out.append(name)
    return out


def _listing(names: list[str]) -> str:
    if not names:
        return "none (the model names none; add name=\"...\" attributes)"
    shown = ", ".join(repr(n) for n in names[:_MAX_NAMES])
    return shown + (f", ... ({len(names)} in all)" if len(names) > _MAX_NAMES else "")


def _lookup(mujoco, model, obj, count: int, name: Any, what: str, who: str) -> int:
    if not isinstance(name, str):
        raise InputTypeError(f"{who}: {what} names must be strings, got {type(name).__name__} {name!r}")
    idx = mujoco.mj_name2id(model, obj, name)
    if idx < 0:
        raise InputError(f"{who}: the model has no {what} named {name!r}; its {what}s are "
                         f"{_listing(_names(mujoco, model, obj, count))}")
    return int(idx)


def _gains(who: str, name: str, value: Any, n: int, *, allow_zero: bool) -> np.ndarray:
    if value is None:
        raise InputError(f"{who}: control='pd' needs {name} (per joint or one value; N m/rad for "
                         f"hinge joints); give kp=... and kv=...")
    if isinstance(value, bool):
        raise InputTypeError(f"{who}: {name} must be a number or {n} numbers, got {value!r}")
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{who}: {name} must be a number or {n} numbers, got {value!r}") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise InputError(f"{who}: {name} must be one value or {n} values (one per joint), got shape {a.shape}")
    ok = np.isfinite(a) & ((a >= 0) if allow_zero else (a > 0))
    if not ok.all():
        j = int(np.flatnonzero(~ok)[0])
        need = "finite and >= 0" if allow_zero else "finite and > 0"
        raise InputError(f"{who}: {name} must be {need}, got {a[j]!r} for joint {j}")
    return a


class MuJoCoTrialSource:
    """A MuJoCo model whose named joints follow the gait; one trial per :meth:`run`.

    Parameters
    ----------
    model : str, path or mujoco.MjModel
        An MJCF file (path), an MJCF document as a string (starting with
        ``<``), or a compiled ``mujoco.MjModel`` (used as it is, not copied).
    joints : sequence of str
        Names of the 1-degree-of-freedom (hinge or slide) joints that follow
        the gait, in the order of the gait's shape variables.
    body, site : str, keyword-only
        The pose is that of this body (its frame origin, or its centre of mass
        with ``point="com"``) or site: planar position ``(x, y)`` and heading
        ``atan2(R[1, 0], R[0, 0])``, the direction of its x axis projected to
        the plane.
    chain : sequence of str, keyword-only
        The pose is the mean frame of these bodies: the mean of their
        positions and the circular mean of their headings. Give exactly one
        of ``body``, ``site`` and ``chain``.
    point : {"origin", "com"}
        The point of a body (``body``, ``chain``) that gives its position.
    control : {"actuators", "pd"}
        ``"actuators"`` (default): each joint must carry one position servo
        of the model (``<position joint=... kp=... kv=...>``: MuJoCo applies
        ``kp (ctrl - gear q) - kv gear qdot``, its damping integrated
        implicitly by the ``implicit``/``implicitfast`` integrators, so stiff
        servos are stable), and the source writes ``gear * set-point`` into
        its ``ctrl``. ``"pd"``: the source computes the torque
        ``kp (r* - q) - kv qdot`` itself each physics step and applies it as
        a generalised force (``qfrc_applied``; explicit in time, so both
        ``kp h^2 / I`` and ``kv h / I`` must stay well below 1 for the
        smallest inertia ``I`` a joint moves and the timestep ``h``: stiff or
        strongly damped servos need a small timestep, or ``"actuators"``);
        any actuators of the model are left at zero control. ``kp`` (N m/rad) and ``kv`` (N m s/rad) are then
        required, one value or one per joint.
    kp, kv : float or array_like, keyword-only
        PD gains of ``control="pd"`` (refused with ``"actuators"``, whose
        gains are the model's).
    power : {"abs", "positive"}
        ``cost_rate`` is the servo power summed over the joints:
        ``sum |tau_j qdot_j|`` (``"abs"``, default: an actuator pays for
        braking as well as for driving, as geared motors that cannot
        regenerate do), or ``sum max(tau_j qdot_j, 0)`` (``"positive"``: only
        the work done on the body and the fluid). ``tau`` is the actuator's
        force and ``qdot`` its velocity (the joint's, times the gear).
    period : float
        Seconds (model time units) per cycle (default 1).
    samples_per_cycle : int
        Samples recorded per cycle (default 100); the physics runs at the
        model's own ``opt.timestep``, and each sample is taken at the physics
        step nearest its time (a sample time that is not a whole number of
        timesteps is recorded at the time of that step). Between samples the
        set-point is interpolated linearly (a first-order hold).
    alpha, eta : float or None
        Set-point noise of eq. 2.18 in seconds (see
        :func:`geogait.systems.noisy_setpoints`; ``None``: the thesis's noise
        per cycle; ``eta=0``: none).
    joint_limits : "model", None, scalar, pair or JointLimits
        Where the set-points must stay. ``"model"`` (default): the model's
        ranges of the limited joints (unlimited joints are unlimited) and the
        control ranges of limited position actuators (divided by the gear).
        A scalar ``L`` (meaning ``(-L, L)``), a pair ``(lower, upper)`` or a
        :class:`~geogait.sources.hardware.source.JointLimits` is intersected with the
        model's ranges (a set-point beyond them would press on the joint's
        limit constraint). ``None``: only the model's ranges.
    max_rate : float or array_like, optional
        Largest set-point speed, rad/s (None: a JointLimits' ``max_rate``,
        else unlimited).
    body_length : float
        Model length units per body length: positions are divided by it so
        that poses are in body lengths (DESIGN.md §2). Default 1.
    keyframe : str, optional
        Name of a keyframe to start every trial from (default: the model's
        ``qpos0`` at rest).
    **unknown
        Any other keyword is refused with :class:`~geogait.errors.UnknownOptionError`
        (naming it and the options above); none is accepted.

    Every trial starts from the same state (the keyframe or ``qpos0``, at
    rest) with the named joints at the first set-point, so trials differ only
    by their set-points. A gait beyond the plausibility bounds or more than
    :data:`~geogait.sources.hardware.source.GAIT_LIMIT_TOLERANCE` outside the limits is
    refused (:func:`~geogait.sources.hardware.source.check_plausible_gait`) before anything
    is simulated; within that, the clamp bends it and warns.

    Attributes
    ----------
    model : mujoco.MjModel
    joint_names : tuple of str
    limits : JointLimits
        The limits the clamp enforces.
    last_report : MuJoCoTrialReport or None
        Tracking error, power and time of the last trial.
    last_seed : int or None
        The seed of the last trial's set-point noise (None when it was given an ``rng``).

    Raises
    ------
    UnknownOptionError
        For a keyword option the source does not take.
    InputError, InputTypeError
        For a bad model, joint, pose, control, gain, timing or limit option (the message names it).
    MuJoCoNotInstalledError
        Without the ``mujoco`` package.
    """

    def __init__(self, model, joints: Sequence[str], *, body: str | None = None, site: str | None = None,
                 chain: Sequence[str] | None = None, point: str = "origin", control: str = "actuators",
                 kp=None, kv=None, power: str = "abs", period: float = DEFAULT_PERIOD_S,
                 samples_per_cycle: int = DEFAULT_SAMPLES_PER_CYCLE, alpha: float | None = None,
                 eta: float | None = None, joint_limits="model", max_rate=None, body_length: float = 1.0,
                 keyframe: str | None = None, **unknown):
        who = "MuJoCoTrialSource"
        refuse_unknown(who, unknown, _OPTION_NAMES)
        mujoco = self._mujoco = _import_mujoco()
        self.model = self._load(mujoco, model, who)
        m = self.model
        # -- joints ------------------------------------------------------------
        if isinstance(joints, str) or not hasattr(joints, "__iter__"):
            raise InputTypeError(f"{who}: joints must be a sequence of joint names, got {joints!r}")
        names = list(joints)
        if not names:
            raise InputError(f"{who}: joints is empty; name the joints that follow the gait")
        if len(set(names)) != len(names):
            raise InputError(f"{who}: joints names a joint twice: {names}")
        jids = [_lookup(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, m.njnt, nm, "joint", who) for nm in names]
        one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        for nm, j in zip(names, jids):
            if int(m.jnt_type[j]) not in one_dof:
                raise InputError(f"{who}: joint {nm!r} is a {mujoco.mjtJoint(int(m.jnt_type[j])).name} joint; "
                                 f"only hinge and slide joints (one degree of freedom) can follow a gait")
        self.joint_names = tuple(names)
        self._jid = np.array(jids, dtype=int)
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids], dtype=int)
        self._dadr = np.array([m.jnt_dofadr[j] for j in jids], dtype=int)
        n = len(names)
        # -- control -----------------------------------------------------------
        if control not in CONTROL_MODES:
            raise InputError(f"{who}: control must be one of {CONTROL_MODES}, got {control!r}")
        self.control = control
        ctrl_lo, ctrl_hi = np.full(n, -np.inf), np.full(n, np.inf)
        if control == "actuators":
            if kp is not None or kv is not None:
                raise InputError(f"{who}: kp and kv are the gains of control='pd'; with control='actuators' "
                                 f"the gains are the model's position actuators' (their kp, kv attributes)")
            self._act, self._gear = self._servos(mujoco, m, names, jids, who)
            for i, a in enumerate(self._act):
                if m.actuator_ctrllimited[a]:
                    lo, hi = m.actuator_ctrlrange[a] / self._gear[i]
                    ctrl_lo[i], ctrl_hi[i] = min(lo, hi), max(lo, hi)
            self.kp = self.kv = None
        else:
            self.kp = _gains(who, "kp", kp, n, allow_zero=False)
            self.kv = _gains(who, "kv", kv, n, allow_zero=True)
            self._act, self._gear = None, np.ones(n)
        self._init_pose(mujoco, who, body, site, chain, point)
        # -- power, timing, noise ---------------------------------------------
        if power not in POWER_MODES:
            raise InputError(f"{who}: power must be one of {POWER_MODES}, got {power!r}")
        self.power = power
        self._period = self._positive(who, "period", period)
        if isinstance(samples_per_cycle, bool) or int(samples_per_cycle) != samples_per_cycle \
                or samples_per_cycle < 4:
            raise InputError(f"{who}: samples_per_cycle must be an integer >= 4, got {samples_per_cycle!r}")
        self.samples_per_cycle = int(samples_per_cycle)
        h = float(m.opt.timestep)
        if self._period / self.samples_per_cycle < h * (1 - 1e-9):
            raise InputError(f"{who}: {self.samples_per_cycle} samples per {self._period:g} s cycle are "
                             f"{self._period / self.samples_per_cycle:.3g} s apart, less than the model's "
                             f"timestep {h:g} s; lower samples_per_cycle or the model's timestep")
        self.alpha, self.eta = alpha, eta
        self.body_length = self._positive(who, "body_length", body_length)
        self.limits = self._init_limits(who, names, ctrl_lo, ctrl_hi, joint_limits, max_rate)
        # -- start state -------------------------------------------------------
        self._key = None
        if keyframe is not None:
            self._key = _lookup(mujoco, m, mujoco.mjtObj.mjOBJ_KEY, m.nkey, keyframe, "keyframe", who)
        self._bad_warnings = [int(getattr(mujoco.mjtWarning, w)) for w in _BAD_STATE_WARNINGS]
        self.last_report: MuJoCoTrialReport | None = None
        self.last_seed: int | None = None

    def _init_pose(self, mujoco, who, body, site, chain, point) -> None:
        """Where the pose comes from: exactly one of ``body``, ``site``, ``chain`` (see the class docstring)."""
        m = self.model
        given = [k for k, v in (("body", body), ("site", site), ("chain", chain)) if v is not None]
        if len(given) != 1:
            raise InputError(f"{who}: give exactly one of body=, site= or chain= for the pose, got "
                             f"{given or 'none'}")
        if point not in POSE_POINTS:
            raise InputError(f"{who}: point must be one of {POSE_POINTS}, got {point!r}")
        self.point = point
        if site is not None:
            self._pose_kind = "site"
            self._pose_ids = np.array([_lookup(mujoco, m, mujoco.mjtObj.mjOBJ_SITE, m.nsite, site, "site", who)])
        else:
            bodies = [body] if body is not None else chain
            if isinstance(bodies, str) or not hasattr(bodies, "__iter__"):
                raise InputTypeError(f"{who}: chain must be a sequence of body names, got {chain!r}")
            bodies = list(bodies)
            if not bodies:
                raise InputError(f"{who}: chain is empty; name the bodies whose mean frame is the pose")
            ids = [_lookup(mujoco, m, mujoco.mjtObj.mjOBJ_BODY, m.nbody, b, "body", who) for b in bodies]
            if 0 in ids:
                raise InputError(f"{who}: the world body cannot give the pose; name a moving body")
            self._pose_kind = "body" if body is not None else "chain"
            self._pose_ids = np.array(ids, dtype=int)
        self.pose_source = {"body": body, "site": site, "chain": None if chain is None else tuple(chain)}

    def _init_limits(self, who, names, ctrl_lo, ctrl_hi, joint_limits, max_rate) -> JointLimits:
        """The limits the clamp enforces: the model's joint and control ranges, intersected with ``joint_limits``."""
        m, n = self.model, len(names)
        lo = np.where(m.jnt_limited[self._jid].astype(bool), m.jnt_range[self._jid, 0], -np.inf)
        hi = np.where(m.jnt_limited[self._jid].astype(bool), m.jnt_range[self._jid, 1], np.inf)
        lo, hi = np.maximum(lo, ctrl_lo), np.minimum(hi, ctrl_hi)
        rate = None
        if isinstance(joint_limits, str):
            if joint_limits != "model":
                raise InputError(f"{who}: joint_limits must be 'model', None, a scalar, a pair (lower, "
                                 f"upper) or a JointLimits, got {joint_limits!r}")
        elif joint_limits is not None:
            from geogait.sources.hardware.limits import _split_joint_limits  # the one parser of joint_limits= in geogait

            if isinstance(joint_limits, JointLimits):
                if joint_limits.n_u != n:
                    raise InputError(f"{who}: joint_limits are for {joint_limits.n_u} joints, the source "
                                     f"drives {n}")
                rate = joint_limits.max_rate
            given_lo, given_hi = _split_joint_limits(who, joint_limits)
            given = JointLimits(-np.inf if given_lo is None else given_lo,
                                np.inf if given_hi is None else given_hi, np.inf)
            if given.n_u not in (1, n):
                raise InputError(f"{who}: joint_limits give {given.n_u} values, the source drives {n} joints")
            lo = np.maximum(lo, np.broadcast_to(given.lower, (n,)))
            hi = np.minimum(hi, np.broadcast_to(given.upper, (n,)))
        if max_rate is not None:
            rate = max_rate
        limits = JointLimits(lo, hi, np.inf if rate is None else rate)
        if limits.n_u != n:
            raise InputError(f"{who}: max_rate must be one value or {n} values, got {max_rate!r}")
        bad = np.flatnonzero(~(limits.lower < limits.upper))
        if bad.size:
            j = int(bad[0])
            raise InputError(f"{who}: joint {names[j]!r} has an empty range [{limits.lower[j]:g}, "
                             f"{limits.upper[j]:g}] after combining the model's ranges with joint_limits")
        if not np.all(limits.max_rate > 0):
            raise InputError(f"{who}: max_rate must be positive (rad/s), got {limits.max_rate}")
        return limits

    # -- construction helpers ----------------------------------------------------
    @staticmethod
    def _positive(who: str, name: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InputTypeError(f"{who}: {name} must be a number, got {type(value).__name__} {value!r}")
        v = float(value)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{who}: {name} must be a positive finite number, got {value!r}")
        return v

    @staticmethod
    def _load(mujoco, model, who: str):
        if isinstance(model, mujoco.MjModel):
            return model
        if isinstance(model, (str, os.PathLike)):
            text = os.fspath(model)
            try:
                if isinstance(model, str) and text.lstrip().startswith("<"):
                    return mujoco.MjModel.from_xml_string(text)
                path = Path(text)
                if not path.is_file():
                    raise InputError(f"{who}: model {text!r} is neither an MJCF string (starting with '<') "
                                     f"nor an existing file")
                return mujoco.MjModel.from_xml_path(str(path))
            except ValueError as exc:
                if isinstance(exc, GeogaitError):
                    raise
                raise InputError(f"{who}: MuJoCo could not compile the model: {exc}") from None
        raise InputTypeError(f"{who}: model must be an MJCF path, an MJCF string or a mujoco.MjModel, "
                             f"got {type(model).__name__}")

    @staticmethod
    def _servos(mujoco, m, names, jids, who):
        """The one position actuator of each joint, and its gear."""
        acts, gears = [], []
        act_names = _names(mujoco, m, mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu)
        for nm, j in zip(names, jids):
            on = [a for a in range(m.nu) if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
                  and int(m.actuator_trnid[a, 0]) == j]
            if not on:
                raise InputError(f"{who}: joint {nm!r} has no actuator (the model's actuators: "
                                 f"{_listing(act_names)}); add <position joint=\"{nm}\" kp=\"...\" kv=\"...\"/> "
                                 f"to the model's <actuator>, or use control='pd' with kp and kv")
            servos = []
            for a in on:
                kp = float(m.actuator_gainprm[a, 0])
                is_servo = (int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
                            and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
                            and int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
                            and kp > 0 and m.actuator_biasprm[a, 0] == 0
                            and abs(m.actuator_biasprm[a, 1] + kp) <= _SERVO_RTOL * kp)
                if is_servo:
                    servos.append(a)
            if len(servos) != 1:
                what = ("none of them is a position servo (gain kp, bias -kp q, no activation dynamics)"
                        if not servos else f"{len(servos)} position servos act on it")
                raise InputError(f"{who}: joint {nm!r} has actuators "
                                 f"{[mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in on]} but "
                                 f"{what}; give it exactly one <position> actuator, or use control='pd'")
            gear = float(m.actuator_gear[servos[0], 0])
            if gear == 0:
                raise InputError(f"{who}: the position actuator of joint {nm!r} has gear 0")
            acts.append(servos[0])
            gears.append(gear)
        return np.array(acts, dtype=int), np.array(gears)

    # -- the protocol ---------------------------------------------------------------
    def __repr__(self):
        pose = next(f"{k}={v!r}" for k, v in self.pose_source.items() if v is not None)
        return (f"MuJoCoTrialSource(joints={list(self.joint_names)}, {pose}, control={self.control!r}, "
                f"period={self._period:g}, samples_per_cycle={self.samples_per_cycle})")

    @property
    def period(self) -> float:
        """Seconds (model time units) per cycle; the optimizer judges joint speeds with it."""
        return self._period

    @property
    def shape_dim(self) -> int:
        """Number of joints that follow the gait."""
        return len(self.joint_names)

    @property
    def timestep(self) -> float:
        """The model's physics timestep, seconds."""
        return float(self.model.opt.timestep)

    def setpoints(self, gait, cycles: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, int]:
        """The trial's set-points: times (K,), clamped set-points (K, n) and how many the clamp changed.

        The noisy set-points of eq. 2.18 (:func:`geogait.systems.noisy_setpoints`)
        pass :func:`~geogait.sources.hardware.source.safety_clamp` with :attr:`limits`; a
        :class:`~geogait.sources.hardware.source.SetpointClampWarning` is issued when any changed.

        Parameters
        ----------
        gait : callable or Proposal
            Phase in radians (K,) -> set-points (K, n) of :attr:`joint_names`, radians.
        cycles : float
            Cycles of :attr:`period` seconds (> 0).
        rng : numpy.random.Generator
            The set-point noise of eq. 2.18.

        Returns
        -------
        t : ndarray, shape (K,)
            Set-point times, seconds.
        setpoints : ndarray, shape (K, n)
            The noisy set-points after the safety clamp, radians.
        clamped : int
            How many of the K set-points the clamp changed.

        Raises
        ------
        InputError, InputTypeError
            For bad ``cycles`` or ``rng``, or a gait with the wrong number of shape variables.
        PlausibilityError
            For a gait far beyond the limits (:func:`~geogait.sources.hardware.source.check_plausible_gait`).
        """
        from geogait.systems.driver import noisy_setpoints

        who = "MuJoCoTrialSource.run"
        cycles = self._positive(who, "cycles", cycles)
        if not isinstance(rng, np.random.Generator):
            raise InputTypeError(f"{who}: rng must be a numpy.random.Generator (numpy.random.default_rng(seed)), "
                                 f"got {type(rng).__name__}")
        check_plausible_gait(gait, self.limits, period=self._period, where=who)
        t, wanted = noisy_setpoints(gait, cycles, rng, period=self._period,
                                    samples_per_cycle=self.samples_per_cycle, alpha=self.alpha, eta=self.eta)
        if wanted.shape[1] != self.shape_dim:
            raise InputError(f"{who}: the gait has {wanted.shape[1]} shape variables, the source drives "
                             f"{self.shape_dim} joints {list(self.joint_names)}")
        dt = self._period / self.samples_per_cycle
        safe = safety_clamp(wanted, dt, self.limits.lower, self.limits.upper, self.limits.max_rate)
        clamped = int(np.count_nonzero((safe != wanted).any(axis=1)))
        if clamped:
            warnings.warn(SetpointClampWarning(
                f"MuJoCoTrialSource: the safety clamp changed {clamped} of {safe.shape[0]} set-points "
                f"({self.limits.describe()}); the model runs the clamped gait"), stacklevel=3)
        return t, safe, clamped

    def run(self, gait, cycles: float, rng: np.random.Generator | None = None, *,
            seed: int | None = None) -> Trajectory:
        """Run ``cycles`` cycles of ``gait`` (phase in radians -> (K, n) set-points); the recorded trial.

        Parameters
        ----------
        gait : callable or Proposal
            Phase in radians (K,) -> set-points (K, n) of :attr:`joint_names`, radians.
        cycles : float
            Cycles of :attr:`period` seconds.
        rng : numpy.random.Generator, optional
            The set-point noise of eq. 2.18.
        seed : int, optional, keyword-only
            Instead of ``rng``: the seed of a fresh generator. With neither, a fresh seed is drawn; the
            seed used is recorded as :attr:`last_seed`.

        Returns
        -------
        Trajectory
            Time (s), joint angles, planar poses (body lengths, rad), servo power, and the clamped
            set-points as ``commanded``.

        Raises
        ------
        InputError, InputTypeError
            For a bad gait, cycles, rng or seed.
        PlausibilityError
            For a gait far beyond the limits.
        MuJoCoSimulationError
            If the simulation becomes non-finite (nothing is returned then).
        """
        who = "MuJoCoTrialSource.run"
        gait = gait_callable(who, gait)
        rng, self.last_seed = trial_rng(who, rng, seed)
        t, safe, clamped = self.setpoints(gait, cycles, rng)
        wall0 = time.perf_counter()
        rec = self._simulate(t, safe)
        q, poses, power, times, steps = rec
        err = q - safe
        self.last_report = MuJoCoTrialReport(
            samples=int(times.size), physics_steps=int(steps),
            tracking_rms=float(np.sqrt(np.mean(err ** 2))), tracking_max=float(np.abs(err).max()),
            tracking_rms_per_joint=tuple(float(v) for v in np.sqrt(np.mean(err ** 2, axis=0))),
            clamped=clamped, mean_power=float(power.mean()), wall_time_s=time.perf_counter() - wall0)
        return Trajectory(times, q, poses, power, commanded=safe)

    # -- the simulation -------------------------------------------------------------
    def _reset(self, data, first: np.ndarray) -> None:
        mujoco, m = self._mujoco, self.model
        if self._key is None:
            mujoco.mj_resetData(m, data)
        else:
            mujoco.mj_resetDataKeyframe(m, data, self._key)
            data.qvel[:] = 0.0
        data.qpos[self._qadr] = first
        data.qvel[self._dadr] = 0.0

    def _unstable(self, data, t: float) -> MuJoCoSimulationError:
        m = self.model
        what = [name for name, w in zip(_BAD_STATE_WARNINGS, self._bad_warnings) if data.warning[w].number > 0]
        detail = (f"MuJoCo reported {', '.join(what)}" if what else "the state became non-finite")
        gains = ("the model's position actuators' kp/kv" if self.control == "actuators" else
                 f"kp={self.kp.tolist()}, kv={self.kv.tolist()}")
        return MuJoCoSimulationError(
            f"MuJoCoTrialSource: the simulation became unstable at t = {t:.6g} s ({detail}); no trajectory "
            f"is returned. Lower the servo gains ({gains}), the model's timestep ({m.opt.timestep:g} s), "
            f"or use the implicitfast integrator with position actuators (control='actuators')")

    def _read_pose(self, data) -> np.ndarray:
        ids = self._pose_ids
        if self._pose_kind == "site":
            pos, mat = data.site_xpos[ids], data.site_xmat[ids]
        else:
            pos = data.xipos[ids] if self.point == "com" else data.xpos[ids]
            mat = data.xmat[ids]
        heading = np.arctan2(mat[:, 3], mat[:, 0])  # R[1, 0], R[0, 0]: the x axis in the plane
        if ids.size == 1:
            return np.array([pos[0, 0], pos[0, 1], heading[0]])
        return np.array([pos[:, 0].mean(), pos[:, 1].mean(),
                         math.atan2(np.sin(heading).mean(), np.cos(heading).mean())])

    def _simulate(self, t: np.ndarray, safe: np.ndarray):
        """Step the model along the set-points; samples at the physics steps nearest ``t``."""
        mujoco, m = self._mujoco, self.model
        data = mujoco.MjData(m)
        h = float(m.opt.timestep)
        sample_step = np.rint(t / h).astype(np.int64)
        if np.any(np.diff(sample_step) < 1):  # guarded in __init__; kept for safety
            raise InputError("MuJoCoTrialSource: two samples fall on one physics step; lower samples_per_cycle")
        n_steps = int(sample_step[-1])
        # set-point at every physics step: linear interpolation of the clamped table (first-order hold);
        # between two set-points within the limits and the rate limit, it stays within both
        step_t = np.arange(n_steps + 1) * h
        sp = np.column_stack([np.interp(step_t, t, safe[:, j]) for j in range(safe.shape[1])])
        sp[sample_step] = safe  # the samples' set-points exactly as recorded in `commanded`
        self._reset(data, sp[0])
        K, n = t.size, safe.shape[1]
        q = np.empty((K, n))
        poses = np.empty((K, 3))
        power = np.empty(K)
        qadr, dadr = self._qadr, self._dadr
        actuators = self.control == "actuators"
        if actuators:
            act, gear = self._act, self._gear
        else:
            kp, kv = self.kp, self.kv
        positive = self.power == "positive"
        bad = self._bad_warnings
        k = 0
        for s in range(n_steps + 1):
            if actuators:
                data.ctrl[act] = gear * sp[s]
            else:
                data.qfrc_applied[dadr] = kp * (sp[s] - data.qpos[qadr]) - kv * data.qvel[dadr]
            if s == sample_step[k]:
                mujoco.mj_forward(m, data)  # kinematics and actuator forces of the state at this time
                if actuators:
                    p = data.actuator_force[act] * data.actuator_velocity[act]
                else:
                    p = data.qfrc_applied[dadr] * data.qvel[dadr]
                power[k] = np.maximum(p, 0.0).sum() if positive else np.abs(p).sum()
                q[k] = data.qpos[qadr]
                poses[k] = self._read_pose(data)
                if not (np.isfinite(q[k]).all() and np.isfinite(poses[k]).all() and np.isfinite(power[k])):
                    raise self._unstable(data, s * h)
                k += 1
                if k == K:
                    break
            mujoco.mj_step(m, data)
            if any(data.warning[w].number for w in bad):
                raise self._unstable(data, (s + 1) * h)
        times = sample_step * h  # from 0 on the physics clock (a keyframe's time is not added)
        poses[:, :2] /= self.body_length
        poses[:, 2] = np.unwrap(poses[:, 2])
        return q, poses, power, times, n_steps
