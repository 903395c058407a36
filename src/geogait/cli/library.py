"""``geogait optimize --objective coverage``: a gait library for coverage (thesis Ch. III)."""

from __future__ import annotations

from pathlib import Path

from geogait.errors import InputError
from geogait.cli.checks import _computing, _print, _require_finite
from geogait.cli.choices import _goal_designs
from geogait.cli.runfile import RUN_FILE_NAME, RUN_FORMAT, RUN_VERSION, _check_run_config, _run_config

__all__ = ['MAX_GAITS', 'MAX_WORDS_LENGTH', 'MAX_LIBRARY_WORDS']

#: Largest library and longest words ``optimize --objective coverage`` accepts: (2K)^k words per goal
#: and candidate; 6 gaits of 6 letters would be 3e9.
MAX_GAITS, MAX_WORDS_LENGTH, MAX_LIBRARY_WORDS = 10, 8, 2_000_000


def _read_goals(spec: str):
    """A built-in goal design by name, or a goal file (JSON: ``goals`` [[x, y, theta], ...], ``weights``)."""
    from geogait.coverage import CoverageError, GoalSet, goal_design
    from geogait.data.fileio import read_json

    if spec in _goal_designs():
        return goal_design(spec)
    path = Path(spec)
    if not path.is_file():
        raise InputError(f"--goals {spec!r} is neither a built-in design ({', '.join(sorted(_goal_designs()))}) "
                         "nor a goal file")
    data = read_json(path, what="goal file")
    if not isinstance(data, dict):
        raise InputError(f"{path} is not a goal file: expected a JSON object with 'goals' (a list of "
                         "[x, y, theta]) and 'weights'")
    data.setdefault("weights", [1.0] * len(data.get("goals", []) or []))
    try:
        return GoalSet.from_dict({**data, "name": str(data.get("name", path.stem))})
    except CoverageError as exc:
        raise InputError(f"{path}: {exc}") from None


def _optimize_coverage(args, system, out: Path):
    """``optimize --objective coverage``: a gait library for coverage (Ch. III), optionally with a locked joint."""
    import numpy as np

    from geogait.coverage.plots import library_report
    from geogait.coverage.study import optimize_library
    from geogait.data.fileio import write_json
    from geogait.optimize.parametrize import parametrization_to_dict

    if args.start != "reciprocal":
        raise InputError("--objective coverage starts from the thesis's sines (§3.7: each gait a sine on its own "
                         "random joint); --start FILE is for the single-gait objectives")
    if args.bumps is not None:
        raise InputError("--objective coverage uses the base-point gaits of eqs. 3.10-3.12 (N_o = 18, f = 3); "
                         "leave out --bumps")
    for name, v, low, high in (("--gaits", args.gaits, 1, MAX_GAITS), ("--words", args.words, 1, MAX_WORDS_LENGTH),
                               ("--locked-iterations", args.locked_iterations, 0, 10_000)):
        if not low <= v <= high:
            raise InputError(f"{name} must be an integer from {low} to {high}, got {v}")
    n_words = sum((2 * args.gaits) ** k for k in range(1, args.words + 1))
    if n_words > MAX_LIBRARY_WORDS:
        raise InputError(f"--gaits {args.gaits} with --words {args.words} makes {n_words:.3g} words per goal, more "
                         f"than {MAX_LIBRARY_WORDS:.0e}; take fewer gaits or shorter words (the thesis: 3 and 4)")
    if args.locked_iterations and system.shape_dim < 2:
        raise InputError(f"--locked-iterations: {system!r} has one joint; locking it leaves none")
    goals = _read_goals(args.goals)
    first, run_file = out / "before" / "checkpoint.json", out / RUN_FILE_NAME
    if first.exists() and not args.resume:
        raise InputError(f"{first} exists: pass --resume to continue that run, or choose another --out")
    config = _run_config(args)
    if args.resume and run_file.exists():
        _check_run_config(run_file, config)
    elif args.resume and first.exists():
        raise InputError(f"--resume: {first} has no {RUN_FILE_NAME} beside it, so its options cannot be checked "
                         "against this command; start again in another --out")
    out.mkdir(parents=True, exist_ok=True)
    if not run_file.exists():
        write_json(run_file, {"format": RUN_FORMAT, "version": RUN_VERSION, "command": "optimize",
                              "config": config.to_json()}, indent=1)
    with _computing("the library optimisation failed (the checkpoints in --out keep the iterations done)"):
        res = optimize_library(system, goals, n_gaits=args.gaits, k=args.words, iterations=args.iterations,
                               locked_iterations=args.locked_iterations, cycles=args.cycles, seed=args.seed,
                               out=out, progress=not args.quiet, eta=args.eta, alpha=args.alpha)
    stages = [st for st in (res["before"], res["after"]) if st is not None]
    last = stages[-1]
    best_record = last.result.records[int(last.result.best_iteration)]
    library = {"format": "geogait-library", "version": 1, "group": goals.group.name, "goals": goals.name,
               "words": args.words, "system": repr(last.system),
               "parametrization": parametrization_to_dict(last.parametrization),
               "gaits": np.asarray(last.best).tolist(),
               "nets": best_record["measured_net"], "true_nets": last.best_nets.tolist(),
               "locked_joint": res["locked_joint"], "locked_value": res["locked_value"]}
    _require_finite({"nets": library["nets"], "gaits": library["gaits"]},
                    f"the library optimisation in {out} (the checkpoints keep the iterations done)")
    write_json(out / "library.json", library, indent=1, nonfinite="error")
    png = library_report(stages, out / "optimize.png", title=f"{system!r}\ncoverage of {goals.name} "
                         f"({len(goals)} goals), {args.gaits} gaits, words of <= {args.words}", k=args.words)
    summary = {"system": repr(system), "objective": "coverage", "goals": goals.name, "n_goals": len(goals),
               "gaits": args.gaits, "words": args.words, "seed": args.seed,
               "h_measured": np.concatenate([st.h_measured for st in stages]).tolist(),
               "h_true": np.concatenate([st.h_true for st in stages]).tolist(),
               "h_best_true": [st.h_best for st in stages], "locked_joint": res["locked_joint"],
               "plot": png, "library": str(out / "library.json")}
    write_json(out / "optimize.json", summary, nonfinite="null")
    h = summary["h_true"]
    _print(f"{len(h)} iterations of {args.gaits} trials: exact h_{args.words} {h[0]:.4f} -> "
           f"{stages[-1].h_best:.4f} (recommended library)"
           + (f"; joint {res['locked_joint']} locked after iteration {args.iterations}" if res["after"] else "")
           + f"; wrote {png}, {out / 'optimize.json'}, {out / 'library.json'}", args.quiet)
