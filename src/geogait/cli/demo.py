"""The main job on built-in defaults: optimise a noisy 3-link Purcell swimmer's gait in simulation.

Starts from a reciprocal gait (both joints in phase: no net motion, by the
scallop theorem) and runs the data-driven optimizer of §2.6 for a few
iterations of noisy 30-cycle trials (eq. 2.18), with the straight-swimming
efficiency objective. Every iterate is also scored on the noiseless
simulator, and compared with the thesis's x-extremal gait of the 3-link
swimmer. Writes ``demo.png`` (the run's report) and ``demo.json``.
"""

from __future__ import annotations

from pathlib import Path

from geogait.errors import InputError
from geogait.cli.checks import _check_cycles
from geogait.cli.options import _add_debug, _add_seed

__all__ = ['cmd_demo', 'run_demo', 'add_parser']


def cmd_demo(args):
    """``geogait demo``: optimise the 3-link swimmer's gait in simulation (:func:`run_demo`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    if args.iterations < 1:
        raise InputError(f"--iterations must be at least 1, got {args.iterations}")
    _check_cycles(args.cycles)
    run_demo(args.out, iterations=args.iterations, cycles=args.cycles, seed=args.seed)


def run_demo(out_dir="geogait-out", *, iterations: int = 30, cycles: int = 10, seed: int = 0,
             n_links: int = 3, verbose: bool = True) -> dict:
    """Run the demo, write ``demo.png`` and ``demo.json`` into ``out_dir``, return the figures.

    Parameters
    ----------
    out_dir : str or os.PathLike, default "geogait-out"
        Output folder (created if needed).
    iterations : int, default 30
        Optimiser iterations (trials).
    cycles : int, default 10
        Cycles per trial.
    seed : int, default 0
        Seed of the run (noise of every trial).
    n_links : int, default 3
        Links of the Purcell swimmer.
    verbose : bool, default True
        Print progress and a summary.

    Returns
    -------
    dict
        The figures written to ``demo.json`` (true efficiencies of every iterate, the best gait's net
        motion, the thesis's x-extremal gait's efficiency for 3 links, wall time).
    """
    import time

    import numpy as np

    from geogait.data.fileio import write_json
    from geogait.optimize.objectives import StraightEfficiency
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.sources.runners import SimulatedTrialSource
    from geogait.systems import PurcellSwimmer, gait_motion, purcell_x_extremal_gait
    from geogait.viz.report import optimization_report, run_summary

    started = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    system = PurcellSwimmer(n_links)
    par = EllipseBumps(system.shape_dim, 30)
    objective = StraightEfficiency()
    source = SimulatedTrialSource(system, eta=0.025, alpha=0.05)
    if verbose:
        print(f"optimising the gait of a noisy {system!r} ({par.n_params} gait parameters) from a reciprocal "
              f"start: {iterations} trials of {cycles} cycles", flush=True)
    opt = GaitOptimizer(source, par, objective, iterations=iterations, cycles=cycles, progress=verbose)
    res = opt.run(par.reciprocal(range(min(2, system.shape_dim)), 1.0), seed=seed)
    figures = run_summary(system, par, objective, res)
    reference = float(gait_motion(system, purcell_x_extremal_gait(), 512).efficiency) if n_links == 3 else None
    png = optimization_report(res, par, out_dir / "demo.png", title=f"geogait demo: {system!r}, straight efficiency",
                              true_objective=figures["true_efficiency"])
    figures.update(system=repr(system), seed=seed, cycles_per_trial=cycles, eta=0.025, alpha=0.05,
                   objective=repr(objective), x_extremal_gait_efficiency=reference, plot=png,
                   units="efficiency g_x/s in body lengths per unit metric length (sqrt(power) * time)",
                   wall_time_s=time.perf_counter() - started)
    write_json(out_dir / "demo.json", figures, nonfinite="null")  # atomic; NaN/inf (none expected) as null
    if verbose:
        eff = figures["true_efficiency"]
        net = np.asarray(figures["best_true_net_per_cycle"])
        print(f"true efficiency g_x/s (noiseless simulator): start {eff[0]:.4f}, best gait measured (trial "
              f"{figures['best_iteration'] + 1}) {figures['best_true_efficiency']:.4f}"
              + ("" if reference is None else f" (the thesis's x-extremal gait: {reference:.4f})"))
        print(f"best gait's net motion per cycle: x = {net[0]:+.4f}, y = {net[1]:+.4f} body lengths, "
              f"theta = {net[2]:+.4f} rad; {figures['cycles_used']:.0f} cycles of data used, "
              f"{len(figures['rejected_trials'])} trials rejected")
        print(f"wrote {png} and {out_dir / 'demo.json'} in {figures['wall_time_s']:.1f} s", flush=True)
    return figures


def add_parser(sub) -> None:
    """Add the ``demo`` command to ``sub`` (the sub-parsers of :func:`geogait.cli.app.build_parser`).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers to add to.
    """
    p = sub.add_parser("demo", help="the main job: optimise the 3-link swimmer in simulation (under a minute)",
                       description="Optimise the gait of a noisy simulated 3-link Purcell swimmer from a "
                       "reciprocal start (no net motion, the scallop theorem) for a few iterations, printing "
                       "progress, and write demo.png (report) and demo.json into --out.")
    p.add_argument("--out", default="geogait-out", help="output folder (default: %(default)s)")
    p.add_argument("--iterations", type=int, default=30, help="optimiser iterations (default: %(default)s)")
    p.add_argument("--cycles", type=int, default=10, help="cycles per trial (default: %(default)s)")
    _add_seed(p)
    _add_debug(p)
    p.set_defaults(func=cmd_demo)
