"""Propose the next gait from one recorded trial: one offline step of the optimiser, with its set-point table.

:func:`propose` is what ``geogait propose`` does, for a user whose robot loop
is their own (ROS, a lab script, a notebook): give it the trial just run (a
:class:`~geogait.data.trajectory.Trajectory`, however it was recorded), the
parametrization of the gaits and the objective, and it returns a
:class:`~geogait.optimize.proposal.Proposal` — the next gait's parameters,
the gait itself, what the model predicts, and (with the robot's joint limits)
the set-point table to play, clamped and safe to repeat.

The chain (thesis §2.6): the models are fitted to the trial
(:func:`geogait.models.fitting.fit_models`); without ``params`` the gait as
executed is estimated from it and expressed in the parametrization
(``parametrization.fit``); one step of
:class:`~geogait.optimize.optimizer.GaitOptimizer` follows the objective's
gradient through the model as far as the trial's own noise explored (the
Mahalanobis threshold of eq. 2.22), halving the step until the model predicts
a gain; the proposed gait must be one the safety clamp only trims
(:func:`~geogait.sources.hardware.limits.check_plausible_gait`); its table has
whole rows per cycle (:func:`~geogait.sources.hardware.setpoints.periodic_rows`)
and is clamped as a table played over and over
(:func:`~geogait.sources.hardware.setpoints.periodic_clamp`).
"""

from __future__ import annotations

import math
import numbers
import warnings
from typing import Any

import numpy as np

from geogait import registry
from geogait.data.trajectory import Trajectory
from geogait.errors import GeogaitError, InputError, InputTypeError, refuse_unknown
from geogait.optimize.objectives import Objective, PenalizedDisplacement
from geogait.optimize.parametrize import EllipseBumps, GaitParametrization
from geogait.optimize.proposal import Proposal
from geogait.optimize.steps import DEFAULT_THRESHOLD
from geogait.sources.hardware.limits import (LIMIT_MARGIN, RATE_FACTOR, JointLimits, check_plausible_gait,
                                             check_plausible_limits, limits_from_trajectory)
from geogait.sources.hardware.setpoints import periodic_clamp, periodic_rows, setpoint_table
from geogait.sources.recorded import RecordedTrialSource

__all__ = ["propose", "ProposalError", "ProposalWarning", "DEFAULT_RATE", "DEFAULT_BUMPS", "MAX_SETPOINT_RATE",
           "MAX_TABLE_SETPOINTS", "MIN_THRESHOLD", "MAX_THRESHOLD", "PROPOSE_SEED", "GAIT_PHASES"]

#: Default set-point rate of the table, Hz (hobby servos take 50-330 Hz; ``geogait propose --rate``).
DEFAULT_RATE = 50.0
#: Bumps per joint of the default parametrization, ellipse + bumps (eqs. 2.19-2.21; the thesis uses 30).
DEFAULT_BUMPS = 30
#: Highest set-point rate, Hz. Joint servo loops of robot controllers run at 1-10 kHz (hobby servos take
#: 50-330 Hz, EtherCAT drives typically 1-8 kHz); a table faster than the servo loop only repeats
#: set-points, and 1e9 Hz asked for 13.6 GB (issue 11).
MAX_SETPOINT_RATE = 10_000.0
#: Most set-points in one table: 10^7 rows is 1000 s at the 10 kHz maximum, or over two days at 50 Hz;
#: a robot plays a longer run by repeating the one-cycle table.
MAX_TABLE_SETPOINTS = 10_000_000
#: Bounds of the Mahalanobis step threshold (thesis §2.6.2 uses 9.5, a mean squared distance of about 3
#: noise standard deviations). Beyond 100 the step leaves the region the trial explored and the local
#: model is extrapolated (a threshold of 1e12 proposed 1166 rad, issue 11); below 1e-6 the step is lost
#: in rounding.
MIN_THRESHOLD, MAX_THRESHOLD = 1e-6, 100.0
#: Seed of the step's generator. A recorded trial draws nothing from it; it is fixed so that the same
#: trial always gives the same proposal (``geogait propose`` uses the same).
PROPOSE_SEED = 0
#: Phases at which the gait as executed is sampled to express it in the parametrization (256, as the
#: optimizer's model phases).
GAIT_PHASES = 256

_OPTIONS = ("params", "limits", "rate", "period", "table_cycles", "threshold", "seed")


class ProposalError(GeogaitError, ValueError):
    """The trial was read but no finite proposal came out of it (the data could not be fitted)."""


class ProposalWarning(UserWarning):
    """Something about the proposal the user should know (a shortened step, set-points a model doubts)."""


def _number(name: str, value, *, low: float, high: float = math.inf, low_open: bool = True,
            unit: str = "") -> float:
    """``value`` as a finite float within ``(low, high]`` (``[low, high]`` unless ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputTypeError(f"propose: {name} must be a number{unit}, got {type(value).__name__} {value!r:.60}")
    v = float(value)
    ok = math.isfinite(v) and (v > low if low_open else v >= low) and v <= high
    if not ok:
        span = f"{'above' if low_open else 'at least'} {low:g}" + ("" if high == math.inf else f" and at most {high:g}")
        raise InputError(f"propose: {name} must be a finite number {span}{unit}, got {value!r}")
    return v


def _numbers(options: dict) -> tuple[float, float, float, float | None, int]:
    """``rate``, ``threshold``, ``table_cycles``, ``period`` and ``seed`` of :func:`propose`, checked."""
    rate = _number("rate", options.get("rate", DEFAULT_RATE), low=0.0, high=MAX_SETPOINT_RATE, unit=" (Hz)")
    threshold = _number("threshold", options.get("threshold", DEFAULT_THRESHOLD), low=MIN_THRESHOLD,
                        high=MAX_THRESHOLD, low_open=False)
    table_cycles = _number("table_cycles", options.get("table_cycles", 1.0), low=0.0)
    period = options.get("period")
    if period is not None:
        period = _number("period", period, low=0.0, unit=" (seconds)")
    seed = options.get("seed", PROPOSE_SEED)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InputTypeError(f"propose: seed must be a non-negative integer, got {seed!r:.60}")
    return rate, threshold, table_cycles, period, int(seed)


def _objective(objective):
    """An :class:`Objective` from a registered name or an Objective; the name shown in messages."""
    if isinstance(objective, str):
        def refuse(kind_name):
            raise InputError(f"propose: objective {objective!r} is a {kind_name}, not a single-gait "
                             f"Objective; a library objective (coverage) cannot propose one gait")

        factory = registry.lookup("objective", objective)
        if isinstance(factory, type) and not issubclass(factory, Objective):  # before building it: a library
            refuse(factory.__name__)                                           # objective needs goals to be built
        made = registry.create("objective", objective)
        if not isinstance(made, Objective):
            refuse(type(made).__name__)
        return made, objective
    if isinstance(objective, Objective):
        return objective, repr(objective)
    raise InputTypeError(f"propose: objective must be a registered name ({', '.join(registry.names('objective'))}) "
                         f"or an Objective, got {type(objective).__name__}")


def _check_inputs(trajectory, parametrization) -> GaitParametrization:
    """Refuse a trajectory or parametrization of the wrong kind; the parametrization (default ellipse + bumps)."""
    if not isinstance(trajectory, Trajectory):
        raise InputTypeError(f"propose: trajectory must be a geogait Trajectory (e.g. Trajectory.from_csv(path)), "
                             f"got {type(trajectory).__name__}")
    n = trajectory.n_actuated
    if parametrization is None:
        return EllipseBumps(n, DEFAULT_BUMPS)
    if not isinstance(parametrization, GaitParametrization):
        raise InputTypeError(f"propose: parametrization must be a GaitParametrization (e.g. EllipseBumps({n}, 30)) "
                             f"or None, got {type(parametrization).__name__}")
    if parametrization.shape_dim != n:
        raise InputError(f"propose: the parametrization is of gaits of {parametrization.shape_dim} joints; the "
                         f"trajectory has {n} actuated joints")
    return parametrization


def _check_cycles(trajectory: Trajectory) -> None:
    """Refuse a trial that holds fewer cycles than the phase estimator needs (as ``geogait fit`` refuses it)."""
    from geogait.data.spectra import TREND_CYCLES, spectral_cycles
    from geogait.phase.phaser import PHASER_MIN_CYCLES

    counted = float(spectral_cycles([trajectory.r], slowest=TREND_CYCLES))
    if counted < PHASER_MIN_CYCLES:
        raise InputError(f"propose: the trajectory holds about {counted:.1f} cycles ({trajectory.n_samples} "
                         f"samples); fitting needs at least {PHASER_MIN_CYCLES:g}: record more cycles")


def _limits(limits, trajectory: Trajectory, n: int) -> tuple[JointLimits | None, str]:
    """The table's limits and where they came from: None, a JointLimits, a dict, or ``"trial"``."""
    if limits is None:
        return None, "none"
    if isinstance(limits, str):
        if limits != "trial":
            raise InputError(f"propose: limits must be None, a JointLimits, a dict or 'trial', got {limits!r}")
        from geogait.data.sanity import limits_trajectory

        base, why = limits_trajectory(trajectory)  # the commanded set-points only if they hold no glitch
        if why:
            warnings.warn(ProposalWarning(f"propose: {why}"), stacklevel=3)
        with np.errstate(over="ignore", invalid="ignore"):  # absurd limits are refused below, by name
            made = limits_from_trajectory(base, margin=LIMIT_MARGIN, rate_factor=RATE_FACTOR)
        origin = f"joint range of the trial +- {LIMIT_MARGIN:g} rad; {RATE_FACTOR:g} x the trial's peak joint speed"
    elif isinstance(limits, dict):
        made, origin = JointLimits.from_dict(limits), "given"
    elif isinstance(limits, JointLimits):
        made, origin = limits, "given"
    else:
        raise InputTypeError(f"propose: limits must be None, a JointLimits, a dict with lower, upper and max_rate, "
                             f"or 'trial', got {type(limits).__name__}")
    if made.n_u == 1 and n > 1:  # one value for every joint
        made = JointLimits(*(np.full(n, getattr(made, k)[0]) for k in ("lower", "upper", "max_rate")))
    if made.n_u != n:
        raise InputError(f"propose: the limits are for {made.n_u} joints; the gait drives {n}")
    check_plausible_limits(made, where=f"propose: the set-point limits ({origin})")
    return made, origin


def _start(trajectory: Trajectory, par: GaitParametrization, params, period):
    """The parameters of the gait that was run (checked), or of the gait as executed (fitted), and which."""
    from geogait.models.fitting import fit_models

    if params is not None:
        try:
            p0 = par.check(params)
        except (GeogaitError, ValueError, TypeError) as exc:
            raise InputError(f"propose: params do not fit the parametrization ({exc})") from None
        if p0.ndim != 1:
            raise InputError(f"propose: params must be one parameter vector ({par.n_params},), got shape {p0.shape}")
        # the gait that was commanded must be one a robot can play; judged by the absolute bounds only,
        # since the robot's own clamp may have bent it on the trial
        period0 = period if period else float(fit_models(trajectory).gait.period)
        check_plausible_gait(par.gait(p0), None, period=period0, where="propose: the gait of params")
        return p0, "the gait of params"
    if not hasattr(par, "fit"):
        raise InputError(f"propose: {type(par).__name__} cannot fit a gait; give params (the gait that was run)")
    from geogait.optimize.predict import model_phases

    gait = fit_models(trajectory).gait
    phi = model_phases(GAIT_PHASES)
    theta = np.asarray(gait.theta(phi), dtype=float)
    if theta.shape[-1] != par.shape_dim:  # passive joints: the gait commands the actuated ones
        theta = theta[:, trajectory.actuated_mask]
    return par.fit(phi, theta), "the gait as executed (estimated from the trial)"


def _require_finite(values: dict[str, Any]) -> None:
    bad = [k for k, v in values.items() if v is not None and not np.all(np.isfinite(np.asarray(v, dtype=float)))]
    if bad:
        raise ProposalError(f"propose: {', '.join(bad)} came out NaN or infinite; the trial could not be fitted "
                            "(too few or too irregular cycles, an absurd value, a constant cost?)")


def _table(gait, limits: JointLimits, period: float, rate: float, table_cycles: float):
    """The periodic, clamped table of ``gait`` and its description."""
    if not table_cycles * period * rate + 1 <= MAX_TABLE_SETPOINTS:
        raise InputError(f"propose: table_cycles {table_cycles:g} x period {period:.4g} s x rate {rate:g} Hz is "
                         f"{table_cycles * period * rate:.3g} set-points, more than the {MAX_TABLE_SETPOINTS:.0e} a "
                         f"table may hold; lower the rate or table_cycles (a robot repeats a one-cycle table)")
    # whole rows span exactly one period (the played rate is rows / period, at least ``rate``), so the repeated
    # table plays the proposed period, not one rounded up to whole rows of 1 / rate (issue 25)
    rows = periodic_rows(period, rate)
    t, raw = setpoint_table(gait, period=period, rate=rate, cycles=table_cycles, periodic=True)
    r = periodic_clamp(raw, period / rows, limits)  # played over and over: safe when repeated
    clamped = int(np.count_nonzero(np.any(r != raw, axis=1)))
    note = {"rate_hz": rows / period, "requested_rate_hz": float(rate), "row_interval_s": period / rows,
            "rows_per_cycle": rows, "played_period_s": rows * (period / rows), "cycles": len(t) / rows,
            "clamped_setpoints": clamped, "setpoints": int(len(t))}
    return t, r, note


def _step(trajectory, par, objective, p0, threshold, seed):
    """One step of the optimiser from ``p0`` on the one recorded trial: ``(next params, record, its numbers)``."""
    from geogait.optimize.optimizer import GaitOptimizer

    opt = GaitOptimizer(RecordedTrialSource([trajectory]), par, objective, iterations=1, progress=False,
                        threshold=threshold, adaptive=False, backtrack=True)
    p1, rec = opt.step(p0, np.random.default_rng(seed))
    if rec.get("step_note"):  # the model's predicted gain was implausible: the step was shortened (issue 25)
        warnings.warn(ProposalWarning(f"propose: {rec['step_note']}"), stacklevel=3)
    numbers_ = {k: rec[k] for k in ("measured_objective", "predicted_objective", "predicted_next", "step_size",
                                    "mahalanobis_limit", "cycles")}
    _require_finite({**numbers_, "next parameters": p1})
    return p1, rec, numbers_


def _checked_inputs(trajectory, parametrization, objective, options: dict):
    """The checked inputs of :func:`propose` but the limits: ``(parametrization, objective, its name, numbers)``.

    ``numbers`` are ``(rate, threshold, table_cycles, period, seed)`` (:func:`_numbers`). Unknown options, a
    trial too short and an objective needing a cost rate the trial lacks are refused here, in that order.
    """
    refuse_unknown("propose", options, _OPTIONS)
    par = _check_inputs(trajectory, parametrization)
    objective, objective_name = _objective(objective)
    numbers_ = _numbers(options)
    _check_cycles(trajectory)
    if not isinstance(objective, PenalizedDisplacement) and trajectory.cost_rate is None:
        raise InputError(f"propose: objective {objective_name} needs the trial's cost rate (e.g. the power); the "
                         f"trajectory has none. Record one, or use an objective of motion alone ('forward')")
    return par, objective, objective_name, numbers_


def _proposed_gait(trajectory: Trajectory, par: GaitParametrization, p1, cycles: float, period, limits):
    """The proposed gait of ``p1`` and the table's period (given, or the trial's), the gait checked for the robot."""
    period = period if period else float(trajectory.duration / cycles)
    _number("the period of the trial", period, low=0.0, unit=" (seconds; give period=)")
    gait1 = par.gait(p1)
    # the proposal must be one the clamp only trims (as HardwareTrialSource demands before it sends
    # anything): a runaway step is refused, not flattened
    check_plausible_gait(gait1, limits, period=period, where="propose: the proposed gait")
    return gait1, period


def _limited_table(details: dict, gait, limits: JointLimits | None, limits_origin: str, period: float, rate: float,
                   table_cycles: float):
    """With limits, the table of ``gait`` (``times``, ``setpoints``), described in ``details``; else ``(None, None)``."""
    times = setpoints = None
    if limits is not None:
        times, setpoints, note = _table(gait, limits, period, rate, table_cycles)
        details["table"] = {k: v for k, v in note.items() if k not in ("clamped_setpoints", "setpoints")}
        details["limits"] = {**limits.to_dict(), "from": limits_origin, "clamped_setpoints": note["clamped_setpoints"],
                             "setpoints": note["setpoints"], "periodic": True}
    return times, setpoints


def propose(trajectory: Trajectory, parametrization: GaitParametrization | None = None,
            objective: str | Objective = registry.DEFAULT_OBJECTIVE, **options) -> Proposal:
    """The next gait to run after ``trajectory``: one offline step of the optimiser (thesis §2.6, eq. 2.22).

    Parameters
    ----------
    trajectory : Trajectory
        The trial just run (time in seconds, joint angles in radians, poses in body lengths and radians,
        and a cost rate unless the objective is of motion alone), e.g. ``Trajectory.from_csv(path)``.
        It must hold at least :data:`~geogait.phase.phaser.PHASER_MIN_CYCLES` cycles.
    parametrization : GaitParametrization, optional
        The gaits' family, for the trajectory's actuated joints (default
        ``EllipseBumps(n_actuated, DEFAULT_BUMPS)``, eqs. 2.19-2.21).
    objective : str or Objective
        A registered objective name (:func:`geogait.registry.names` ``("objective")``; default
        :data:`geogait.registry.DEFAULT_OBJECTIVE`, ``"straight"``) or a single-gait Objective.
    params : array_like, shape (n_params,), optional, keyword-only
        The parameters of the gait that was commanded on the trial. Default: the gait as executed,
        estimated from the trial and expressed in the parametrization (its ``fit``).
    limits : None, JointLimits, dict or "trial", keyword-only
        The robot's joint limits (radians) and rate limits (rad/s) of the actuated joints (limits of one
        joint apply to every joint). With limits
        the proposal carries its set-point table. ``"trial"`` takes them from the trial, as
        ``geogait propose`` does by default: each joint's range widened by
        :data:`~geogait.sources.hardware.limits.LIMIT_MARGIN` rad and
        :data:`~geogait.sources.hardware.limits.RATE_FACTOR` times its peak speed
        (:func:`~geogait.sources.hardware.limits.limits_from_trajectory`). None (default): no table.
    rate : float, keyword-only
        Set-point rate of the table, Hz (default :data:`DEFAULT_RATE`, at most :data:`MAX_SETPOINT_RATE`);
        the rows are ``period / N`` apart with ``N = ceil(period * rate)``.
    period : float, optional, keyword-only
        Seconds per cycle of the table (default: the trial's, its duration over its cycles).
    table_cycles : float, keyword-only
        Cycles in the table (default 1: a robot repeats it).
    threshold : float, keyword-only
        The Mahalanobis step threshold (default 9.5, the thesis's; between :data:`MIN_THRESHOLD` and
        :data:`MAX_THRESHOLD`).
    seed : int, keyword-only
        Seed of the step's generator (default :data:`PROPOSE_SEED`; a recorded trial draws nothing).
    **options
        Where the keyword-only options above (``params``, ``limits``, ``rate``, ``period``,
        ``table_cycles``, ``threshold``, ``seed``) arrive; any other name raises
        :class:`~geogait.errors.UnknownOptionError` before any work.

    Returns
    -------
    Proposal
        ``params`` and ``gait`` of the next gait, ``predicted`` (the model's objective of it), and with
        limits ``times`` (s) and ``setpoints`` (rad), the table clamped to the limits and safe when
        repeated (its last row leads into its first within the rate limit). ``details`` holds
        ``measured_objective``, ``predicted_objective`` (the model's, of the trial's gait),
        ``predicted_next``, ``step_size``, ``mahalanobis_limit``, ``cycles``, ``step_note``,
        ``period_s``, ``objective``, ``started_from``, ``start_params``, ``parametrization``,
        ``table`` and ``limits`` (with the number of clamped set-points and their origin).

    Raises
    ------
    InputTypeError
        For an argument of the wrong type (a trajectory that is not a Trajectory, ...).
    InputError
        For a bad value: a trial too short, limits for another number of joints, a rate or threshold out
        of range, an objective needing a cost rate the trial lacks, a table too large or that cannot be
        made safe to repeat.
    PlausibilityError
        For implausible limits, or a gait (given, or proposed) the clamp would have to bend into another.
    UnknownOptionError
        For a keyword that is not one of the above.
    ProposalError
        If the step came out NaN or infinite (the trial could not be fitted).

    Examples
    --------
    >>> import numpy as np
    >>> from geogait.optimize.propose import propose
    >>> from geogait.optimize.parametrize import EllipseBumps
    >>> from geogait.sources import SimulatedTrialSource
    >>> from geogait.systems import PurcellSwimmer
    >>> par = EllipseBumps(2, 4)
    >>> p0 = par.pack(a=[0.6, 0.6], phase=[0.0, -1.2])
    >>> trial = SimulatedTrialSource(PurcellSwimmer(3)).run(par.gait(p0), 30, seed=1)
    >>> nxt = propose(trial, par, "straight", params=p0, limits="trial")
    >>> nxt.setpoints.shape[1], nxt.predicted > nxt.details["predicted_objective"]
    (2, True)
    """
    par, objective, objective_name, (rate, threshold, table_cycles, period, seed) = _checked_inputs(
        trajectory, parametrization, objective, options)
    limits, limits_origin = _limits(options.get("limits"), trajectory, par.shape_dim)
    p0, origin = _start(trajectory, par, options.get("params"), period)
    p1, rec, numbers_ = _step(trajectory, par, objective, p0, threshold, seed)
    gait1, period = _proposed_gait(trajectory, par, p1, rec["cycles"], period, limits)
    details = {**numbers_, "step_note": rec.get("step_note", ""), "period_s": period, "objective": objective_name,
               "started_from": origin, "start_params": np.asarray(p0, dtype=float), "parametrization": par,
               "table": None, "limits": None}
    times, setpoints = _limited_table(details, gait1, limits, limits_origin, period, rate, table_cycles)
    return Proposal(params=np.asarray(p1, dtype=float), gait=gait1, predicted=float(rec["predicted_next"]),
                    times=times, setpoints=setpoints, iteration=None, details=details)
