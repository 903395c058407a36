"""``geogait optimize``: a whole optimisation run against a simulated swimmer, with ``--resume``."""

from __future__ import annotations

from pathlib import Path

from geogait import registry
from geogait.errors import GeogaitError, InputError
from geogait.cli.checks import MAX_BUMPS, MIN_BUMPS, _check_bumps, _check_cycles, _computing, _finite, _print, _require_finite, _short
from geogait.cli.choices import _system, make_objective, objective_help, objective_names
from geogait.cli.library import _optimize_coverage
from geogait.cli.options import _add_debug, _add_output_options, _add_seed, _add_system_options
from geogait.cli.output import _write_gait
from geogait.cli.reading import _read_params
from geogait.cli.runfile import RUN_FILE_NAME, RUN_FORMAT, RUN_VERSION, _check_run_config, _run_config

__all__ = ['cmd_optimize', 'add_parser', 'DEFAULT_OPTIMIZE_BUMPS']

#: Bumps per joint of the single-gait ``optimize`` runs when --bumps is not given.
DEFAULT_OPTIMIZE_BUMPS = 30


def _check_checkpoint(opt, checkpoint: Path, seed) -> None:
    """Read ``checkpoint`` as ``--resume`` will (:meth:`GaitOptimizer.load_checkpoint`), so that a damaged or
    crafted file is bad input naming it.

    ``load_checkpoint`` validates the file whole and raises
    :class:`~geogait.optimize.optimizer.CheckpointError` or
    :class:`~geogait.data.fileio.FileFormatError` with a message that already
    names the file; those pass through as they are (exit 2). Any other error
    of a malformed file is reported the same way, once, naming the file.
    """
    import numpy as np

    from geogait.optimize.optimizer import CheckpointError

    try:
        opt.load_checkpoint(np.random.default_rng(seed))
    except GeogaitError:  # CheckpointError, FileFormatError: they name the file already
        raise
    except (KeyError, IndexError, AttributeError, TypeError, ValueError, OverflowError) as exc:
        raise CheckpointError(f"checkpoint {checkpoint} is damaged or not a geogait checkpoint "
                              f"({type(exc).__name__}: {_short(str(exc), 200)}); restore it, or start again "
                              "without --resume in another --out") from None


def cmd_optimize(args):
    """``geogait optimize``: a whole optimisation run (thesis §2.6) against a simulated swimmer, with ``--resume``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from geogait.data.fileio import write_json
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.viz.report import optimization_report, run_summary
    from geogait.sources.runners import SimulatedTrialSource

    if args.iterations < 1:
        raise InputError(f"--iterations must be at least 1, got {args.iterations}")
    _check_cycles(args.cycles)
    _finite("--eta", args.eta, low=0.0, low_open=False, high=10.0)
    _finite("--alpha", args.alpha, low=0.0, low_open=False, high=1e3)
    system = _system(args.system, args.links)
    n = system.shape_dim
    out = Path(args.out)
    if args.objective == "coverage":
        return _optimize_coverage(args, system, out)
    if args.bumps is None:
        args.bumps = DEFAULT_OPTIMIZE_BUMPS
    _check_bumps("--bumps", args.bumps, low=MIN_BUMPS)
    checkpoint, run_file = out / "checkpoint.json", out / RUN_FILE_NAME
    if checkpoint.exists() and not args.resume:
        raise InputError(f"{checkpoint} exists: pass --resume to continue that run, or choose another --out")
    config = _run_config(args)
    if args.resume and checkpoint.exists():
        if not run_file.exists():
            raise InputError(f"--resume: {checkpoint} has no {RUN_FILE_NAME} beside it, so its --system, --cycles, "
                             "... cannot be checked against this command; start again in another --out")
        _check_run_config(run_file, config)
    elif args.resume and run_file.exists():  # interrupted before its first checkpoint: still the same run
        _check_run_config(run_file, config)
    if args.start == "reciprocal":
        par = EllipseBumps(n, args.bumps)
        p0 = par.reciprocal(range(min(n, 2)), 1.0)
    else:
        par, p0, _ = _read_params(args.start)
        if par.shape_dim != n:
            raise InputError(f"{args.start} is a gait for {par.shape_dim} joints; the system has {n}")
    objective = make_objective(args.objective)
    source = SimulatedTrialSource(system, eta=args.eta, alpha=args.alpha)
    out.mkdir(parents=True, exist_ok=True)
    opt = GaitOptimizer(source, par, objective, iterations=args.iterations, cycles=args.cycles,
                        checkpoint=checkpoint, progress=not args.quiet)
    if args.resume and checkpoint.exists():
        _check_checkpoint(opt, checkpoint, args.seed)
    else:
        write_json(run_file, {"format": RUN_FORMAT, "version": RUN_VERSION, "command": "optimize",
                              "config": config.to_json()}, indent=1)
    with _computing("the optimisation failed (the checkpoint keeps the iterations done)"):
        res = opt.run(p0, seed=args.seed, resume=args.resume)
    summary = run_summary(system, par, objective, res)
    summary.update(system=repr(system), objective=args.objective, seed=args.seed)
    _require_finite({k: summary[k] for k in ("true_efficiency", "true_objective", "cycles_used")},
                    f"the optimisation in {out} (the checkpoint keeps the iterations done)")
    png = optimization_report(res, par, out / "optimize.png", title=f"{system!r}: {args.objective}",
                              true_objective=summary["true_efficiency"])
    _write_gait(out / "final_gait.json", par, res.x, objective=args.objective)
    summary.update(plot=png, final_gait=str(out / "final_gait.json"))
    write_json(out / "optimize.json", summary, nonfinite="null")  # a trial's NaN measurement is recorded as null
    _print(f"{res.nit} iterations, {summary['cycles_used']:.0f} cycles: true efficiency "
           f"{summary['true_efficiency'][0]:.4f} -> {summary['true_efficiency'][-1]:.4f}; "
           f"wrote {png}, {out / 'optimize.json'}, {out / 'final_gait.json'}", args.quiet)


def add_parser(sub) -> None:
    """Add the ``optimize`` command to ``sub`` (the sub-parsers of :func:`geogait.cli.app.build_parser`).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers to add to.
    """
    objectives = objective_help()
    p = sub.add_parser("optimize", help="a whole optimisation run against a simulated swimmer (--resume)",
                       description="Iterate trial -> phase -> model -> gradient -> step against a noisy "
                       "simulated swimmer. A checkpoint is written to --out after every iteration; after an "
                       "interruption, the same command with --resume continues where it stopped. The run's "
                       f"options are recorded in --out/{RUN_FILE_NAME}; --resume with another --system, "
                       "--links, --eta, --alpha, --objective, --start, --bumps, --cycles or --seed is refused "
                       "(--iterations may grow). Writes "
                       f"optimize.png, optimize.json and final_gait.json. Objectives: {objectives}.")
    _add_system_options(p)
    p.add_argument("--objective", choices=objective_names(), default=registry.DEFAULT_OBJECTIVE,
                   help="default: %(default)s")
    p.add_argument("--start", default="reciprocal",
                   help="'reciprocal' (the first two joints in phase; for coverage the §3.7 sines) or a gait "
                        "file (default: %(default)s)")
    p.add_argument("--bumps", type=int, default=None,
                   help=f"bumps per joint, {MIN_BUMPS} to {MAX_BUMPS} (default: {DEFAULT_OPTIMIZE_BUMPS}; coverage "
                        "uses the base-point gaits of eqs. 3.10-3.12)")
    p.add_argument("--iterations", type=int, default=30, help="default: %(default)s")
    p.add_argument("--cycles", type=float, default=10, help="cycles per trial (default: %(default)s)")
    p.add_argument("--gaits", type=int, default=3, help="coverage: gaits in the library (default: %(default)s)")
    p.add_argument("--goals", default="grid",
                   help="coverage: a goal design (grid: the 125 goals of §3.6.1; hardware-grid: §3.9.1; wedge; "
                        "lateral-right; lateral-left) or a JSON goal file {\"goals\": [[x, y, theta], ...], "
                        "\"weights\": [...]} (default: %(default)s)")
    p.add_argument("--words", type=int, default=4,
                   help="coverage: longest word, k of h_k (default: %(default)s)")
    p.add_argument("--locked-iterations", type=int, default=0,
                   help="coverage: afterwards lock the joint of largest amplitude at its base-point value and "
                        "optimise this many iterations more (§3.8; default: %(default)s)")
    _add_seed(p)
    p.add_argument("--resume", action="store_true", help="continue the run checkpointed in --out")
    _add_output_options(p, "geogait-out/optimize", "output folder", quiet="no progress lines")
    _add_debug(p)
    p.set_defaults(func=cmd_optimize)
