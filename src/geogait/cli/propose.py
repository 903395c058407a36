"""``geogait propose DATA``: the next gait from a recorded trial, as a clamped set-point table."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from geogait import registry
from geogait.errors import InputError
from geogait.cli.checks import MAX_BUMPS, MAX_SETPOINT_RATE, MAX_TABLE_SETPOINTS, MAX_THRESHOLD, MIN_BUMPS, MIN_THRESHOLD, _check_bumps, _computing, _finite, _print, _require_finite, _short
from geogait.cli.choices import make_objective, objective_help, objective_names
from geogait.cli.options import CHECKED_HELP, _add_csv_options, _add_debug, _add_output_options, _add_unit_options, _paragraphs
from geogait.cli.output import _write_gait
from geogait.cli.reading import _read_params, _read_trial, _require_cycles

__all__ = ['cmd_propose', 'add_parser', 'BEFORE_PLAYING']

#: What a robot must do before it plays a table (in ``propose --help`` and ``params.json``'s ``limits``): the
#: first set-point is only clipped into the limits, not rate-limited from wherever the robot stands.
BEFORE_PLAYING = ("bring the robot to row 0 of setpoints.csv at no more than max_rate before playing the table "
                  "(geogait.sources.hardware.source.HardwareTrialSource ramps there itself); the table may then be repeated "
                  "cycle after cycle, its wrap-around from the last row to row 0 is within the limits and the rate")


def _propose_limits(args, traj, n: int):
    """The limits of the set-point table: from the trial, with ``--joint-limits`` / ``--max-rate`` overriding.

    Returns ``(limits, origin)``; ``limits`` is a :class:`geogait.sources.hardware.source.JointLimits`
    of ``n`` joints, ``origin`` says where each part came from (printed).
    """
    import dataclasses

    import numpy as np

    from geogait.sources.hardware.source import limits_from_trajectory

    need_trial = args.joint_limits is None or args.max_rate is None
    base = None
    if need_trial:
        from geogait.data.sanity import limits_trajectory

        traj, why = limits_trajectory(traj)  # commanded set-points only if they hold no glitch
        if why:
            print(f"geogait {args.command}: warning: {args.data}: {_short(why)}", file=sys.stderr, flush=True)
        # an absurd commanded set-point overflows its rate: the limits come out huge or infinite, and
        # check_plausible_limits refuses them with a message (not a NumPy RuntimeWarning)
        with np.errstate(over="ignore", invalid="ignore"):
            base = limits_from_trajectory(traj, margin=args.limit_margin, rate_factor=args.rate_factor)
        if np.asarray(base.lower).shape != (n,):
            raise InputError(f"{args.data} has {np.asarray(base.lower).size} actuated joints but the gait drives "
                             f"{n}; give both --joint-limits and --max-rate (they apply to every joint)")
    parts = []
    if args.joint_limits is None:
        lower, upper = np.asarray(base.lower, dtype=float), np.asarray(base.upper, dtype=float)
        parts.append(f"joint range of the trial +- {args.limit_margin:g} rad")
    else:
        lim = args.joint_limits
        lo, hi = (-abs(lim[0]), abs(lim[0])) if len(lim) == 1 else (lim[0], lim[1])
        for name, v in (("--joint-limits", lo), ("--joint-limits", hi)):
            _finite(name, v)
        if len(lim) == 1 and not lim[0] > 0:
            raise InputError(f"--joint-limits L means (-L, L) and must be positive, got {lim[0]:.6g}")
        if not lo < hi:
            raise InputError(f"--joint-limits LOW HIGH needs LOW < HIGH, got {lo:.6g} {hi:.6g}")
        lower, upper = np.full(n, float(lo)), np.full(n, float(hi))
        parts.append("--joint-limits")
    if args.max_rate is None:
        max_rate = np.asarray(base.max_rate, dtype=float)
        parts.append(f"{args.rate_factor:g} x the trial's peak joint speed")
    else:
        _finite("--max-rate", args.max_rate, low=0.0, what=" (rad/s)")
        max_rate = np.full(n, float(args.max_rate))
        parts.append("--max-rate")
    if base is not None:
        limits = dataclasses.replace(base, lower=lower, upper=upper, max_rate=max_rate)
    else:
        from geogait.sources.hardware.source import JointLimits

        limits = JointLimits(lower=lower, upper=upper, max_rate=max_rate)
    return limits, "; ".join(parts)


def _check_propose_options(args) -> None:
    """Every number of ``propose`` first: a bad option is refused before the trial is read or anything is fitted."""
    if args.joint_limits is not None and len(args.joint_limits) not in (1, 2):
        raise InputError(f"--joint-limits takes L or LOW HIGH, got {len(args.joint_limits)} numbers")
    _finite("--threshold", args.threshold, low=MIN_THRESHOLD, low_open=False, high=MAX_THRESHOLD,
            what=" (the Mahalanobis step threshold; the thesis uses 9.5)")
    _finite("--rate", args.rate, low=0.0, high=MAX_SETPOINT_RATE, what=" Hz")
    _finite("--table-cycles", args.table_cycles, low=0.0)
    if args.period is not None:
        _finite("--period", args.period, low=0.0, what=" (seconds)")
    _finite("--limit-margin", args.limit_margin, low=0.0, low_open=False, high=math.pi, what=" rad")
    _finite("--rate-factor", args.rate_factor, low=0.0, high=100.0)
    _check_bumps("--bumps", args.bumps, low=MIN_BUMPS)
    if args.period is not None:
        _check_table_size(args, args.period)


def _start_gait(args, traj, n: int):
    """``(parametrization, params or None, origin)``: the gait of ``--params`` (checked), or ellipse + bumps of
    ``--bumps`` per joint for the gait as executed (estimated by :func:`geogait.optimize.propose.propose`)."""
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.sources.hardware.limits import check_plausible_gait

    if not args.params:
        return EllipseBumps(n, args.bumps), None, "the gait as executed (estimated from the trial)"
    par, p0, _ = _read_params(args.params)
    if par.shape_dim != n:
        raise InputError(f"{args.params} is a gait for {par.shape_dim} joints; {args.data} has {n}")
    # the gait that was commanded must be one a robot can play (an amplitude of 50 rad is not); it
    # is judged by the absolute bounds only, since the robot's own clamp may have bent it on the trial
    period0 = args.period if args.period else _trial_period(traj)
    check_plausible_gait(par.gait(p0), None, period=period0, where=f"the gait in --params {args.params}")
    return par, p0, f"the gait in {args.params}"


def _propose(args, traj, par, p0, objective, limits):
    """:func:`geogait.optimize.propose.propose` on the trial as read, its failures in the command's words."""
    import warnings

    from geogait.optimize.propose import ProposalWarning, propose

    with _computing(f"could not propose a gait from {args.data}"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ProposalWarning)  # reported below, as the command's own lines
        nxt = propose(traj, par, objective, params=p0, limits=limits, rate=args.rate, period=args.period,
                      table_cycles=args.table_cycles, threshold=args.threshold)
    for w in caught:  # any other warning goes to the command's warning lines, as it would have
        if not issubclass(w.category, ProposalWarning):
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    if nxt.details["step_note"]:  # the model's predicted gain was implausible: the step was shortened (issue 25)
        print(f"geogait propose: warning: {args.data}: {nxt.details['step_note']}", file=sys.stderr, flush=True)
    return nxt


def cmd_propose(args):
    """``geogait propose DATA``: one offline step of the optimiser (thesis §2.6, the Mahalanobis step of
    eq. 2.22) from a recorded trial, written as a clamped, repeatable set-point table and a gait file.

    The step and the table are :func:`geogait.optimize.propose.propose` (the path Python users take), on
    the trial as read, scaled and checked, with the limits of :func:`_propose_limits`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from geogait.optimize.objectives import PenalizedDisplacement
    from geogait.phase.phaser import PHASER_MIN_CYCLES
    from geogait.sources.hardware.limits import check_plausible_limits
    from geogait.sources.hardware.setpoints import write_setpoint_table

    _check_propose_options(args)
    traj = _read_trial(args.data, args)  # scaled and checked as fit reads and checks its trials
    _require_cycles([traj], str(args.data), PHASER_MIN_CYCLES)  # the floor fit applies: both refuse alike
    n = traj.r.shape[1]
    objective = make_objective(args.objective)
    if not isinstance(objective, PenalizedDisplacement) and traj.cost_rate is None:
        raise InputError(f"--objective {args.objective} needs a cost-rate column (e.g. 'cost', the power); "
                         f"{args.data} has none. Give --cost COLUMN or use --objective forward")
    limits, limits_origin = _propose_limits(args, traj, n)
    check_plausible_limits(limits, where=f"the set-point limits ({limits_origin})")
    par, p0, origin = _start_gait(args, traj, n)
    nxt = _propose(args, traj, par, p0, objective, limits)
    d, table = nxt.details, nxt.details["table"]
    clamped, t, period = d["limits"]["clamped_setpoints"], nxt.times, d["period_s"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    limits_note = {**limits.to_dict(), "from": limits_origin, "clamped_setpoints": clamped,
                   "setpoints": int(len(t)), "periodic": True, "before_playing": BEFORE_PLAYING}
    extra = dict(objective=args.objective, period_s=period, table=table,
                 measured_objective=d["measured_objective"],
                 predicted_objective=d["predicted_objective"], predicted_next=d["predicted_next"],
                 step_size=d["step_size"], source=str(args.data), started_from=origin, limits=limits_note,
                 step_note=d["step_note"])
    _require_finite(extra, f"could not propose a gait from {args.data}")
    write_setpoint_table(out / "setpoints.csv", t, nxt.setpoints)
    _write_gait(out / "params.json", par, nxt.params, **extra)
    rows = table["rows_per_cycle"]
    _print(f"from {origin}:\n  {args.objective} measured on the trial {d['measured_objective']:.4g}, "
           f"model {d['predicted_objective']:.4g}; proposed gait predicted {d['predicted_next']:.4g} "
           f"(step {d['step_size']:.3g}; the full step reaches Mahalanobis distance {d['mahalanobis_limit']:.3g})\n"
           f"  {limits.describe()} ({limits_origin}); {clamped} of {len(t)} set-points clamped\n"
           f"  wrote {out / 'setpoints.csv'} ({len(t)} set-points at {rows / period:.6g} Hz, {rows} per cycle "
           f"of {period:.6g} s) "
           f"and {out / 'params.json'} (pass it as --params next time)", args.quiet)


def _periodic_clamp(raw, dt: float, limits, *, max_copies: int | None = None):
    """:func:`geogait.sources.hardware.setpoints.periodic_clamp` (kept here for scripts that imported it)."""
    from geogait.sources.hardware.setpoints import periodic_clamp

    return periodic_clamp(raw, dt, limits, max_copies=max_copies)


def _trial_period(traj) -> float:
    """The trial's mean period from its estimated phase (for checks before the step)."""
    from geogait.models.fitting import fit_models

    with _computing("could not estimate the period of the trial"):
        return float(fit_models(traj).gait.period)


def _check_table_size(args, period: float) -> None:
    k = args.table_cycles * period * args.rate
    if not k + 1 <= MAX_TABLE_SETPOINTS:
        raise InputError(f"--table-cycles {args.table_cycles:g} x period {period:.4g} s x --rate {args.rate:g} Hz "
                         f"is {k:.3g} set-points, more than the {MAX_TABLE_SETPOINTS:.0e} a table may hold; lower "
                         f"--rate or --table-cycles (a robot repeats a one-cycle table)")


def add_parser(sub) -> None:
    """Add the ``propose`` command to ``sub`` (the sub-parsers of :func:`geogait.cli.app.build_parser`).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers to add to.
    """
    from geogait.optimize.optimizer import DEFAULT_THRESHOLD
    from geogait.sources.hardware.source import (GAIT_LIMIT_TOLERANCE, GAIT_RATE_TOLERANCE, LIMIT_MARGIN,
                                                 PLAUSIBLE_ANGLE, PLAUSIBLE_JOINT_RATE, RATE_FACTOR)

    objectives, checked = objective_help(), CHECKED_HELP
    p = sub.add_parser("propose", help="the next gait from a recorded trial, as a clamped set-point table",
                       description=_paragraphs("One offline step of the optimiser: fit the models to DATA, take the "
                       "gradient of the objective through them and step as far as the trial's own noise "
                       "explored (Mahalanobis threshold, eq. 2.22), halving the step until the model "
                       "predicts a gain. Writes setpoints.csv (t, r0, r1, ...: "
                       "play it on the robot) and params.json (the gait; pass it as --params with the "
                       f"next trial). Objectives: {objectives}.",
                       "Safety: setpoints.csv is ALWAYS clamped (clipped to joint limits, its speed "
                       "rate-limited). By default the limits come from the recorded trial: each joint's "
                       f"recorded range widened by {LIMIT_MARGIN:g} rad on both sides, and {RATE_FACTOR:g} "
                       "times its peak recorded speed (rad/s); --limit-margin and --rate-factor change those "
                       "two numbers, --joint-limits and --max-rate replace them. The limits are printed, "
                       "written to params.json ('limits', with how many set-points were clamped), and "
                       f"refused (exit 2) when physically implausible (beyond {PLAUSIBLE_ANGLE:.4g} rad or "
                       f"{PLAUSIBLE_JOINT_RATE:g} rad/s), as is a gait (--params, or the proposal) beyond "
                       "those bounds, and a proposal the clamp would have to bend into another gait (more "
                       f"than {GAIT_LIMIT_TOLERANCE:g} rad outside the limits or over {GAIT_RATE_TOLERANCE:g} "
                       "times too fast: take a smaller --threshold, or widen the limits if the robot can go "
                       f"there). --rate is at most {MAX_SETPOINT_RATE:g} Hz, a table at most "
                       f"{MAX_TABLE_SETPOINTS:.0e} set-points, --threshold between {MIN_THRESHOLD:g} and "
                       f"{MAX_THRESHOLD:g}.",
                       "Playing the table: setpoints.csv is clamped as a table that is played over and over (the "
                       "step from its last row back to row 0 is within the limits and the rate too), so it may "
                       "be repeated cycle after cycle; a table the clamp cannot make so is refused (exit 2). "
                       "Its first row is not rate-limited from wherever the robot stands: "
                       "bring the robot to row 0 at no more than the rate limit before playing it "
                       "(geogait.sources.hardware.source.HardwareTrialSource ramps there itself).", checked),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("data", help="trial: CSV with header t,x,y,theta,<joints>[,cost] or a geogait .npz")
    p.add_argument("--objective", choices=objective_names(), default=registry.DEFAULT_OBJECTIVE,
                   help="default: %(default)s")
    p.add_argument("--params", default=None,
                   help="params.json of the gait that was commanded (default: fit the gait as executed)")
    p.add_argument("--bumps", type=int, default=30,
                   help=f"bumps per joint when fitting the gait, {MIN_BUMPS} to {MAX_BUMPS} "
                   "(default: %(default)s)")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                   help=f"Mahalanobis step threshold, {MIN_THRESHOLD:g} to {MAX_THRESHOLD:g} "
                   "(default: %(default)s, the thesis's)")
    p.add_argument("--rate", type=float, default=50.0,
                   help=f"set-point rate, Hz, at most {MAX_SETPOINT_RATE:g} (default: %(default)s); the rows are "
                   "period / N apart with N = ceil(period x rate) per cycle, so that the repeated table plays the "
                   "period exactly (the rate played is in params.json's table.rate_hz)")
    p.add_argument("--period", type=float, default=None, help="seconds per cycle (default: as recorded)")
    p.add_argument("--table-cycles", type=float, default=1.0, help="cycles in the table (default: %(default)s)")
    p.add_argument("--joint-limits", type=float, nargs="+", default=None, metavar="LIMIT",
                   help="joint limits of the table, radians: L for (-L, L), or LOW HIGH, for every joint "
                   "(default: each joint's range in the trial +- --limit-margin)")
    p.add_argument("--max-rate", type=float, default=None,
                   help="largest joint speed of the table, rad/s, for every joint (default: --rate-factor "
                   "times each joint's peak speed in the trial)")
    p.add_argument("--limit-margin", type=float, default=LIMIT_MARGIN,
                   help="radians added on both sides of the trial's joint range for the default joint "
                   "limits (default: %(default)s)")
    p.add_argument("--rate-factor", type=float, default=RATE_FACTOR,
                   help="multiple of the trial's peak joint speed for the default --max-rate "
                   "(default: %(default)s)")
    _add_unit_options(p, length=True)
    _add_csv_options(p)
    _add_output_options(p, "geogait-out/next", "output folder")
    _add_debug(p)
    p.set_defaults(func=cmd_propose)
