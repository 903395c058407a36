"""``geogait simulate``: record a noisy simulated trial to CSV or ``.npz``."""

from __future__ import annotations

import math
from pathlib import Path

from geogait.errors import InputError
from geogait.cli.checks import MAX_TABLE_SETPOINTS, _finite, _print
from geogait.cli.choices import _system
from geogait.cli.options import _add_debug, _add_seed, _add_system_options
from geogait.cli.reading import _read_params

__all__ = ['cmd_simulate', 'add_parser']


def cmd_simulate(args):
    """``geogait simulate``: record a noisy simulated trial (eq. 2.18) to CSV or ``.npz``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    import numpy as np

    from geogait.sources.runners import SimulatedTrialSource

    _finite("--cycles", args.cycles, low=0.0, high=1e6)
    _finite("--period", args.period, low=0.0, high=1e6, what=" (seconds)")
    if not 2 <= args.samples_per_cycle <= 100_000:
        raise InputError(f"--samples-per-cycle must be between 2 and 100000, got {args.samples_per_cycle}")
    if args.cycles * args.samples_per_cycle > MAX_TABLE_SETPOINTS:
        raise InputError(f"--cycles {args.cycles:g} x --samples-per-cycle {args.samples_per_cycle} is more than "
                         f"{MAX_TABLE_SETPOINTS:.0e} samples; record fewer")
    _finite("--eta", args.eta, low=0.0, low_open=False, high=10.0)
    _finite("--alpha", args.alpha, low=0.0, low_open=False, high=1e3)
    system = _system(args.system, args.links)
    gait = _gait_for(args, system)
    source = SimulatedTrialSource(system, eta=args.eta, alpha=args.alpha, period=args.period,
                                  samples_per_cycle=args.samples_per_cycle)
    traj = source.run(gait, args.cycles, np.random.default_rng(args.seed))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".npz":
        traj.save_npz(out)
    else:
        traj.to_csv(out)
    d = traj.g[-1] - traj.g[0]
    _print(f"simulated {system!r}, {args.cycles} cycles of the {Path(str(args.gait)).name} gait "
           f"(eta={args.eta}, seed={args.seed}): {len(traj.t)} samples, moved "
           f"({d[0]:+.3f}, {d[1]:+.3f}) body lengths; wrote {out}", args.quiet)


def _gait_for(args, system):
    """The gait to drive: a named reference gait or a gait file."""
    from geogait.systems import purcell_x_extremal_gait, reciprocal_gait, serpenoid_gait

    n = system.shape_dim
    if args.gait == "auto":
        args.gait = "x-extremal" if n == 2 else "serpenoid"
    if args.gait == "x-extremal":
        if n != 2:
            raise InputError(f"--gait x-extremal is the 3-link swimmer's gait; this system has {n} joints")
        return purcell_x_extremal_gait()
    if args.gait in ("serpenoid", "reciprocal"):
        _finite("--amplitude", args.amplitude, low=0.0, high=2 * math.pi, what=" (radians)")
    if args.gait == "serpenoid":
        return serpenoid_gait(n, amplitude=args.amplitude)
    if args.gait == "reciprocal":
        return reciprocal_gait(n, range(n), amplitude=args.amplitude)
    par, p, _ = _read_params(args.gait)
    if par.shape_dim != n:
        raise InputError(f"{args.gait} is a gait for {par.shape_dim} joints; the system has {n}")
    return par.gait(p)


def add_parser(sub) -> None:
    """Add the ``simulate`` command to ``sub`` (the sub-parsers of :func:`geogait.cli.app.build_parser`).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers to add to.
    """
    p = sub.add_parser("simulate", help="record a noisy simulated trial to CSV or .npz",
                       description="Drive a simulated swimmer along a noisy copy of a gait (eq. 2.18) and "
                       "write what a motion-capture rig would record: t, x, y, theta, joint angles r0.., and "
                       "the dissipated power as 'cost'. Use it as example data for fit and propose.")
    _add_system_options(p)
    p.add_argument("--gait", default="auto",
                   help="x-extremal (the 3-link swimmer's), serpenoid (a travelling wave), reciprocal, or a "
                   "gait file written by propose/optimize; auto: x-extremal for 2 joints, else serpenoid "
                   "(default: %(default)s)")
    p.add_argument("--amplitude", type=float, default=0.6, help="joint amplitude of named gaits, rad (default: %(default)s)")
    p.add_argument("--cycles", type=float, default=30, help="cycles to record (default: %(default)s)")
    p.add_argument("--period", type=float, default=1.0, help="seconds per cycle (default: %(default)s)")
    p.add_argument("--samples-per-cycle", type=int, default=100, help="default: %(default)s")
    _add_seed(p)
    p.add_argument("--out", default="trial.csv", help="output file, .csv or .npz (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    _add_debug(p)
    p.set_defaults(func=cmd_simulate)
