"""The ``geogait`` command line: the user's loop from a trial to the next gait.

Commands (``geogait COMMAND --help`` for each):

* ``demo`` — the main job: optimise the 3-link swimmer's gait in simulation.
* ``simulate`` — record a noisy simulated trial to CSV or ``.npz`` (example data).
* ``fit DATA`` — phase a recorded trial, fit the connection and metric models,
  score them on held-out data, save them.
* ``propose DATA`` — from a recorded trial, the next gait as a set-point table
  a robot can play (one offline step of the optimiser).
* ``optimize`` — a whole optimisation run against a simulated swimmer, with
  ``--resume``.
* ``reproduce FIGURE`` — a reproduction of one of the thesis's figures.

Exit codes a script can rely on: 0 success; 1 the computation failed on valid
input (phase or model could not be estimated from the data); 2 bad usage or
invalid input (message on stderr); 130 interrupted (an optimisation's
checkpoint is kept; ``--resume`` continues it).

Every file the commands write goes through :mod:`geogait.fileio` (atomic:
an interrupted command never leaves a half-written file); the model file of
``fit`` is ``model.npz``, arrays plus JSON without pickle
(:mod:`geogait.modelfile`), so a model file from someone else cannot run code.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

import numpy as np

from .errors import GeogaitError

from .fileio import read_json, write_json

__all__ = ["main", "load_trial", "OBJECTIVES"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

EPILOG = """\
the loop on your own robot:
  geogait simulate --out trial.csv          # or record a CSV: t,x,y,theta,<joint columns>[,cost]
  geogait fit trial.csv --out fit/          # phase, models, held-out Gamma, fit/model.npz
  geogait propose trial.csv --out next/     # next/setpoints.csv: the next gait to play
  ... run next/setpoints.csv on the robot, record, propose again with --params next/params.json

exit codes: 0 ok, 1 the data could not be fitted, 2 bad usage or input, 130 interrupted.
"""


def _objective_table():
    from .objectives import Efficiency, StraightEfficiency, forward_objective, snake_objective

    return {
        "straight": (StraightEfficiency, "efficiency g_x/s of gaits that swim straight: g_x/s - 10 (y^2 + theta^2)"),
        "efficiency": (Efficiency, "plain efficiency g_x/s (eq. 2.9; rewards spinning gaits, see docs)"),
        "snake": (snake_objective, "displacement per cycle with the five-link snake penalties (thesis §2.9.1)"),
        "forward": (forward_objective, "x - y^2 - theta^2 per cycle (thesis §3.9.1)"),
    }


OBJECTIVES = ("straight", "efficiency", "snake", "forward")


def make_objective(name: str):
    return _objective_table()[name][0]()


# -- input -------------------------------------------------------------------
def load_trial(path, *, time="t", x="x", y="y", theta="theta", shape=None, cost=None):
    """Read a trial from ``.npz`` (written by geogait) or CSV with a header line.

    In a CSV, a column named ``cost`` is taken as the cost rate unless
    ``cost`` names another; every column other than time, pose and cost is
    a joint angle unless ``shape`` lists them.
    """
    from .trajectory import Trajectory

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.suffix == ".npz":
        return Trajectory.load_npz(path)
    return Trajectory.from_csv(path, time=time, x=x, y=y, theta=theta, shape=shape,
                               cost=_cost_column(path, cost))


def _cost_column(path, cost):
    """The cost column of a CSV: ``cost`` if given, else a column named 'cost' if there is one."""
    if cost is not None or Path(path).suffix == ".npz":
        return cost
    with open(path, newline="") as fh:
        header = [h.strip() for h in fh.readline().split(",")]
    return "cost" if "cost" in header else None


def _system(name: str, links: int):
    from .systems import PurcellSwimmer, ThreeBranchSwimmer, TwoSliderSwimmer

    if name == "purcell":
        if links < 2:
            raise ValueError(f"--links must be at least 2, got {links}")
        return PurcellSwimmer(links)
    return {"two-slider": TwoSliderSwimmer, "three-branch": ThreeBranchSwimmer}[name]()


def _read_params(path):
    from .parametrize import parametrization_from_dict

    spec = read_json(path, what="gait file")
    try:
        par = parametrization_from_dict(spec["parametrization"])
        return par, par.check(spec["params"]), spec
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path} is not a geogait gait file (JSON with 'parametrization' and 'params'): "
                         f"{type(exc).__name__}: {exc}") from None


def _write_gait(path, par, p, **extra):
    """Write a gait file (JSON: parametrization, params and ``extra`` notes), atomically.

    The parameters must be finite (a gait file with NaN could not be played);
    a non-finite note (e.g. an objective that could not be measured) is
    written as ``null``.
    """
    from .parametrize import parametrization_to_dict

    p = np.asarray(p, dtype=float)
    if not np.all(np.isfinite(p)):
        raise ValueError(f"cannot write the gait file {path}: its parameters contain NaN or inf")
    spec = {"parametrization": parametrization_to_dict(par), "params": p.tolist(), **extra}
    write_json(path, spec, indent=1, nonfinite="null")


def _gait_for(args, system):
    """The gait to drive: a named reference gait or a gait file."""
    from .systems import purcell_x_extremal_gait, reciprocal_gait, serpenoid_gait

    n = system.shape_dim
    if args.gait == "auto":
        args.gait = "x-extremal" if n == 2 else "serpenoid"
    if args.gait == "x-extremal":
        if n != 2:
            raise ValueError(f"--gait x-extremal is the 3-link swimmer's gait; this system has {n} joints")
        return purcell_x_extremal_gait()
    if args.gait == "serpenoid":
        return serpenoid_gait(n, amplitude=args.amplitude)
    if args.gait == "reciprocal":
        return reciprocal_gait(n, range(n), amplitude=args.amplitude)
    par, p, _ = _read_params(args.gait)
    if par.shape_dim != n:
        raise ValueError(f"{args.gait} is a gait for {par.shape_dim} joints; the system has {n}")
    return par.gait(p)


class CommandFailed(GeogaitError):
    """The computation failed on input that was read correctly (exit code 1)."""


@contextlib.contextmanager
def _computing(what: str):
    """Report estimation failures on valid input as :class:`CommandFailed` (exit 1), not as bad input."""
    try:
        yield
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        raise CommandFailed(f"{what}: {exc}") from exc


def _print(msg, quiet=False):
    if not quiet:
        print(msg, flush=True)


# -- commands ----------------------------------------------------------------
def cmd_demo(args):
    from .demo import run_demo
    from .phase import PHASER_MIN_CYCLES

    if args.iterations < 1:
        raise ValueError(f"--iterations must be at least 1, got {args.iterations}")
    if args.cycles < PHASER_MIN_CYCLES:
        raise ValueError(f"--cycles must be at least {PHASER_MIN_CYCLES} (Phaser needs them), got {args.cycles}")
    run_demo(args.out, iterations=args.iterations, cycles=args.cycles, seed=args.seed)


def cmd_simulate(args):
    from .runners import SimulatedTrialSource

    if args.cycles < 1:
        raise ValueError(f"--cycles must be positive, got {args.cycles}")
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


def cmd_fit(args):
    from .modelfile import MODEL_FILE_NAME, save_models
    from .pipeline import fit_models, score_models
    from .report import model_report

    if not 0 < args.holdout_fraction < 1:
        raise ValueError(f"--holdout-fraction must be between 0 and 1, got {args.holdout_fraction}")
    traj = load_trial(args.data, cost=args.cost)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.holdout:
        train, test = traj, load_trial(args.holdout, cost=args.cost)
        held = f"held-out trial {args.holdout}"
    else:  # fit on the first part, score on the rest, then refit on everything for the saved model
        cut = int(round(len(traj.t) * (1 - args.holdout_fraction)))
        train, test = traj.slice(0, cut), traj.slice(cut, len(traj.t))
        held = f"last {100 * args.holdout_fraction:.0f} % of {args.data}"
    with _computing(f"could not fit models to {args.data}"):
        fitted = fit_models(train)
        scores = score_models(fitted, test)
        final = fit_models(traj) if not args.holdout else fitted
    model_file = out / MODEL_FILE_NAME
    save_models(final, model_file)
    png = model_report(fitted, test, scores, out / "fit.png", title=f"model fitted to {Path(args.data).name}")
    cycles = float(traj.duration / final.gait.period)
    summary = {"data": str(args.data), "samples": len(traj.t), "cycles": cycles, "period_s": final.gait.period,
               "shape_dim": traj.r.shape[1], "phase_channels": final.channels.tolist(),
               "has_cost": traj.cost_rate is not None, "held_out": held,
               "gamma_abs": dict(zip(final.group.velocity_names, map(float, scores["gamma_abs"]), strict=True)),
               "gamma_rms": dict(zip(final.group.velocity_names, map(float, scores["gamma_rms"]), strict=True)),
               "cost_gamma_abs": scores["cost_gamma_abs"], "model": str(model_file), "plot": png}
    write_json(out / "fit.json", summary, nonfinite="null")
    g = summary["gamma_abs"]
    _print(f"fitted {summary['shape_dim']} joints, {cycles:.1f} cycles, period {final.gait.period:.4g} s\n"
           f"  held-out Gamma ({held}): " + ", ".join(f"{k} {v:.3f}" for k, v in g.items())
           + ("" if scores["cost_gamma_abs"] is None else f", cost {scores['cost_gamma_abs']:.3f}")
           + f"\n  wrote {model_file}, {out / 'fit.json'}, {png}", args.quiet)


def cmd_propose(args):
    from .hardware import setpoint_table, write_setpoint_table
    from .objectives import PenalizedDisplacement
    from .optimize import GaitOptimizer
    from .parametrize import EllipseBumps
    from .pipeline import fit_models
    from .predict import model_phases
    from .runners import RecordedTrialSource

    if args.joint_limits is not None and len(args.joint_limits) not in (1, 2):
        raise ValueError(f"--joint-limits takes L or LOW HIGH, got {len(args.joint_limits)} numbers")
    traj = load_trial(args.data, cost=args.cost)
    objective = make_objective(args.objective)
    if not isinstance(objective, PenalizedDisplacement) and traj.cost_rate is None:
        raise ValueError(f"--objective {args.objective} needs a cost-rate column (e.g. 'cost', the power); "
                         f"{args.data} has none. Give --cost COLUMN or use --objective forward")
    if args.params:
        par, p0, _ = _read_params(args.params)
        if par.shape_dim != traj.r.shape[1]:
            raise ValueError(f"{args.params} is a gait for {par.shape_dim} joints; {args.data} has {traj.r.shape[1]}")
        origin = f"the gait in {args.params}"
    else:  # the gait as executed, estimated from the trial, in the bump parametrization
        par = EllipseBumps(traj.r.shape[1], args.bumps)
        with _computing(f"could not estimate the gait of {args.data}"):
            gait = fit_models(traj).gait
        phi = model_phases(256)
        p0 = par.fit(phi, gait.theta(phi))
        origin = "the gait as executed (estimated from the trial)"
    cost = _cost_column(args.data, args.cost)
    source = RecordedTrialSource([args.data], **({} if cost is None else {"cost": cost}))
    opt = GaitOptimizer(source, par, objective, iterations=1, progress=False, threshold=args.threshold,
                        adaptive=False, backtrack=True)
    with _computing(f"could not propose a gait from {args.data}"):
        p1, rec = opt.step(p0, np.random.default_rng(0))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    period = args.period if args.period else float(traj.duration / rec["cycles"])
    limits = None if args.joint_limits is None else (
        args.joint_limits[0] if len(args.joint_limits) == 1 else tuple(args.joint_limits))
    t, r = setpoint_table(par.gait(p1), period=period, rate=args.rate, cycles=args.table_cycles,
                          joint_limits=limits, max_rate=args.max_rate)
    write_setpoint_table(out / "setpoints.csv", t, r)
    _write_gait(out / "params.json", par, p1, objective=args.objective, period_s=period,
                measured_objective=rec["measured_objective"], predicted_objective=rec["predicted_objective"],
                predicted_next=rec["predicted_next"], step_size=rec["step_size"], source=str(args.data),
                started_from=origin)
    _print(f"from {origin}:\n  {args.objective} measured on the trial {rec['measured_objective']:.4g}, "
           f"model {rec['predicted_objective']:.4g}; proposed gait predicted {rec['predicted_next']:.4g} "
           f"(step {rec['step_size']:.3g}; the full step reaches Mahalanobis distance {rec['mahalanobis_limit']:.3g})\n"
           f"  wrote {out / 'setpoints.csv'} ({len(t)} set-points at {args.rate:g} Hz, period {period:.4g} s) "
           f"and {out / 'params.json'} (pass it as --params next time)", args.quiet)


def cmd_optimize(args):
    from .optimize import GaitOptimizer
    from .parametrize import EllipseBumps
    from .report import optimization_report, run_summary
    from .runners import SimulatedTrialSource

    if args.iterations < 1:
        raise ValueError(f"--iterations must be at least 1, got {args.iterations}")
    system = _system(args.system, args.links)
    n = system.shape_dim
    out = Path(args.out)
    checkpoint = out / "checkpoint.json"
    if checkpoint.exists() and not args.resume:
        raise ValueError(f"{checkpoint} exists: pass --resume to continue that run, or choose another --out")
    if args.start == "reciprocal":
        par = EllipseBumps(n, args.bumps)
        p0 = par.reciprocal(range(min(n, 2)), 1.0)
    else:
        par, p0, _ = _read_params(args.start)
        if par.shape_dim != n:
            raise ValueError(f"{args.start} is a gait for {par.shape_dim} joints; the system has {n}")
    objective = make_objective(args.objective)
    source = SimulatedTrialSource(system, eta=args.eta, alpha=args.alpha)
    out.mkdir(parents=True, exist_ok=True)
    opt = GaitOptimizer(source, par, objective, iterations=args.iterations, cycles=args.cycles,
                        checkpoint=checkpoint, progress=not args.quiet)
    with _computing("the optimisation failed (the checkpoint keeps the iterations done)"):
        res = opt.run(p0, seed=args.seed, resume=args.resume)
    summary = run_summary(system, par, objective, res)
    png = optimization_report(res, par, out / "optimize.png", title=f"{system!r}: {args.objective}",
                              true_objective=summary["true_efficiency"])
    _write_gait(out / "final_gait.json", par, res.x, objective=args.objective)
    summary.update(system=repr(system), objective=args.objective, seed=args.seed, plot=png,
                   final_gait=str(out / "final_gait.json"))
    write_json(out / "optimize.json", summary, nonfinite="null")
    _print(f"{res.nit} iterations, {summary['cycles_used']:.0f} cycles: true efficiency "
           f"{summary['true_efficiency'][0]:.4f} -> {summary['true_efficiency'][-1]:.4f}; "
           f"wrote {png}, {out / 'optimize.json'}, {out / 'final_gait.json'}", args.quiet)


def cmd_reproduce(args):
    from .experiments import run_experiment

    if args.jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {args.jobs}")
    figures = run_experiment(args.figure, args.size, out_dir=args.out, seed=args.seed,
                             jobs=args.jobs, backend=args.backend)
    print(f"{args.figure} ({args.size}): wrote {figures['png']} and {figures['json']} "
          f"in {figures.get('wall_time_s', float('nan')):.1f} s")


# -- parser ------------------------------------------------------------------
def _add_csv_options(p):
    p.add_argument("--cost", default=None,
                   help="CSV column with the cost rate (power); default: a column named 'cost' if present")


def _add_output_options(p, default, what, *, quiet="print nothing on success"):
    p.add_argument("--out", default=default, help=f"{what} (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help=quiet)


def _add_seed(p):
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")


def _add_system_options(p):
    p.add_argument("--system", choices=("purcell", "two-slider", "three-branch"), default="purcell",
                   help="simulated swimmer (default: %(default)s)")
    p.add_argument("--links", type=int, default=3, help="links of the Purcell swimmer (default: %(default)s)")
    p.add_argument("--eta", type=float, default=0.025, help="driver noise eta of eq. 2.18 (default: %(default)s)")
    p.add_argument("--alpha", type=float, default=0.05, help="driver noise decay alpha (default: %(default)s)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="geogait", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Data-driven geometric gait optimisation: from a few dozen noisy cycles of one gait, "
        "estimate phase, fit a phase-local model of the connection and cost, and propose a better gait.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    objectives = "; ".join(f"{k}: {v[1]}" for k, v in _objective_table().items())

    p = sub.add_parser("demo", help="the main job: optimise the 3-link swimmer in simulation (under a minute)",
                       description="Optimise the gait of a noisy simulated 3-link Purcell swimmer from a "
                       "reciprocal start (no net motion, the scallop theorem) for a few iterations, printing "
                       "progress, and write demo.png (report) and demo.json into --out.")
    p.add_argument("--out", default="geogait-out", help="output folder (default: %(default)s)")
    p.add_argument("--iterations", type=int, default=12, help="optimiser iterations (default: %(default)s)")
    p.add_argument("--cycles", type=int, default=30, help="cycles per trial (default: %(default)s)")
    _add_seed(p)
    p.set_defaults(func=cmd_demo)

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
    _add_output_options(p, "trial.csv", "output file, .csv or .npz")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("fit", help="phase a trial, fit the models, score them on held-out data, save them",
                       description="Estimate the phase of every sample (Phaser), the gait as executed, and "
                       "the phase-local models of the connection (eqs. 2.12-2.13) and, with a cost column, "
                       "the metric (eq. 2.14). Gamma (1 perfect, 0 no better than the phase average) is measured on held-out data: "
                       "--holdout, or the last --holdout-fraction of DATA. Writes model.npz (the fitted models as "
                       "arrays and JSON, no pickle; geogait.modelfile.load_models reads it), "
                       "fit.json and fit.png into --out.")
    p.add_argument("data", help="trial: CSV with header t,x,y,theta,<joints>[,cost] or a geogait .npz")
    p.add_argument("--holdout", default=None, help="a second trial of the same gait to score on")
    p.add_argument("--holdout-fraction", type=float, default=0.3, help="default: %(default)s")
    _add_csv_options(p)
    _add_output_options(p, "geogait-out/fit", "output folder")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("propose", help="the next gait from a recorded trial, as a set-point table",
                       description="One offline step of the optimiser: fit the models to DATA, take the "
                       "gradient of the objective through them and step as far as the trial's own noise "
                       "explored (Mahalanobis threshold, eq. 2.22), halving the step until the model "
                       "predicts a gain. Writes setpoints.csv (t, r0, r1, ...: "
                       "play it on the robot) and params.json (the gait; pass it as --params with the "
                       f"next trial). Objectives: {objectives}.")
    p.add_argument("data", help="trial: CSV with header t,x,y,theta,<joints>[,cost] or a geogait .npz")
    p.add_argument("--objective", choices=OBJECTIVES, default="straight", help="default: %(default)s")
    p.add_argument("--params", default=None,
                   help="params.json of the gait that was commanded (default: fit the gait as executed)")
    p.add_argument("--bumps", type=int, default=30, help="bumps per joint when fitting the gait (default: %(default)s)")
    p.add_argument("--threshold", type=float, default=9.5, help="Mahalanobis step threshold (default: %(default)s)")
    p.add_argument("--rate", type=float, default=50.0, help="set-point rate, Hz (default: %(default)s)")
    p.add_argument("--period", type=float, default=None, help="seconds per cycle (default: as recorded)")
    p.add_argument("--table-cycles", type=float, default=1.0, help="cycles in the table (default: %(default)s)")
    p.add_argument("--joint-limits", type=float, nargs="+", default=None, metavar="LIMIT",
                   help="clamp the table to joint limits: L for (-L, L), or LOW HIGH (radians)")
    p.add_argument("--max-rate", type=float, default=None,
                   help="clamp the table's joint speed to this many rad/s (a rate limiter)")
    _add_csv_options(p)
    _add_output_options(p, "geogait-out/next", "output folder")
    p.set_defaults(func=cmd_propose)

    p = sub.add_parser("optimize", help="a whole optimisation run against a simulated swimmer (--resume)",
                       description="Iterate trial -> phase -> model -> gradient -> step against a noisy "
                       "simulated swimmer. A checkpoint is written to --out after every iteration; after an "
                       "interruption, the same command with --resume continues where it stopped. Writes "
                       f"optimize.png, optimize.json and final_gait.json. Objectives: {objectives}.")
    _add_system_options(p)
    p.add_argument("--objective", choices=OBJECTIVES, default="straight", help="default: %(default)s")
    p.add_argument("--start", default="reciprocal",
                   help="'reciprocal' (the first two joints in phase) or a gait file (default: %(default)s)")
    p.add_argument("--bumps", type=int, default=30, help="bumps per joint (default: %(default)s)")
    p.add_argument("--iterations", type=int, default=30, help="default: %(default)s")
    p.add_argument("--cycles", type=float, default=30, help="cycles per trial (default: %(default)s)")
    _add_seed(p)
    p.add_argument("--resume", action="store_true", help="continue the run checkpointed in --out")
    _add_output_options(p, "geogait-out/optimize", "output folder", quiet="no progress lines")
    p.set_defaults(func=cmd_optimize)

    from .experiments import EXPERIMENTS

    p = sub.add_parser("reproduce", help="reproduce a figure of the thesis (PNG + JSON of its numbers)",
                       description="Run one reproduction at its quick size (seconds to a minute) or full size "
                       "(the thesis's trial counts; minutes to hours). Optimisation studies cache every "
                       "finished run in the output folder, so an interrupted full run resumes where it stopped.")
    p.add_argument("figure", choices=sorted(EXPERIMENTS), help="which reproduction")
    p.add_argument("--size", choices=("quick", "full"), default="quick", help="default: %(default)s")
    p.add_argument("--jobs", type=int, default=1, help="parallel workers through joblib (default: %(default)s)")
    p.add_argument("--backend", default=None, help="joblib backend: loky (default), dask or ray for a cluster")
    _add_seed(p)
    p.add_argument("--out", default="geogait-out/experiments", help="output folder (default: %(default)s)")
    p.set_defaults(func=cmd_reproduce)
    return parser


def main(argv=None) -> int:
    """Run the command line; returns the exit code (see the module docstring)."""
    from .models import ModelFitError
    from .phase import PhaserError

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        args.func(args)
    except KeyboardInterrupt:
        print(f"geogait {args.command}: interrupted" + (" (the checkpoint is kept; rerun with --resume)"
                                                          if args.command == "optimize" else ""), file=sys.stderr)
        return EXIT_INTERRUPTED
    except (CommandFailed, PhaserError, ModelFitError, FloatingPointError) as exc:
        print(f"geogait {args.command}: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except (ValueError, TypeError, OSError) as exc:
        print(f"geogait {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
