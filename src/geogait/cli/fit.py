"""``geogait fit DATA``: phase a trial, fit the models, score them on held-out data, save them."""

from __future__ import annotations

import sys
from pathlib import Path

from geogait.errors import InputError
from geogait.cli.checks import _computing, _finite, _print, _require_finite
from geogait.cli.exitcodes import CommandFailed
from geogait.cli.options import CHECKED_HELP, _add_csv_options, _add_debug, _add_output_options, _add_unit_options
from geogait.cli.reading import _is_midline, _read_dataset, _require_cycles

__all__ = ['cmd_fit', 'add_parser']


def _fit_phaser(args, bouts):
    """A configured Phaser from --section-channel / --expected-period, or None (the pipeline's own choice)."""
    import numpy as np

    from geogait.phase.phaser import Phaser
    from geogait.data.spectra import oscillating_channels

    if args.section_channel is None and args.expected_period is None:
        return None
    r = np.concatenate([b.r for b in bouts])
    channels = oscillating_channels(r)
    options = {}
    if args.section_channel is not None:
        n = r.shape[1]
        if not 0 <= args.section_channel < n:
            raise InputError(f"--section-channel must be a shape column index from 0 to {n - 1}, got "
                             f"{args.section_channel}")
        if args.section_channel not in channels:
            raise InputError(f"--section-channel {args.section_channel}: that joint barely moves (its swing is "
                             f"under a quarter of the largest); choose one of {channels.tolist()}")
        options["section_channel"] = int(np.flatnonzero(channels == args.section_channel)[0])
    if args.expected_period is not None:
        from geogait.phase.phaser import MIN_SAMPLES_PER_CYCLE

        _finite("--expected-period", args.expected_period, low=0.0, what=" (seconds)")
        dt = float(np.median(np.concatenate([np.diff(b.t) for b in bouts])))
        if not args.expected_period >= MIN_SAMPLES_PER_CYCLE * dt:
            raise InputError(f"--expected-period {args.expected_period:g} s is under {MIN_SAMPLES_PER_CYCLE} samples "
                             f"({MIN_SAMPLES_PER_CYCLE * dt:.4g} s at this sampling): give the cycle's period in seconds")
        options["expected_period"] = float(args.expected_period) / dt
    return Phaser(**options)


def _fit_options(args):
    """``(fraction, folds, min_cycles)`` of ``fit``, checked before anything is read."""
    from geogait.phase.phaser import PHASER_MIN_CYCLES

    frac = args.holdout_fraction
    if frac is not None:
        _finite("--holdout-fraction", frac, what=" (the share of DATA held out for scoring)")
        if not 0 < frac < 1:
            raise InputError(f"--holdout-fraction must be above 0 and below 1 (the share of DATA held out for "
                             f"scoring), got {frac:.6g}")
    min_cycles = None
    if args.holdout and (args.holdout_scheme != "auto" or args.folds is not None or frac is not None):
        raise InputError("--holdout scores the fit on another trial; --holdout-scheme, --folds and "
                         "--holdout-fraction choose held-out cycles of DATA instead: give one or the other")
    if args.holdout_scheme == "kfold" and frac is not None:
        raise InputError("--holdout-fraction is the share the tail scheme holds out; the kfold scheme holds out "
                         "every cycle once (--folds)")
    folds = 5 if args.folds is None else args.folds
    if args.min_cycles is not None:
        _finite("--min-cycles", args.min_cycles, low=0.0, what=" (cycles)")
        if args.min_cycles < 1:
            raise InputError(f"--min-cycles must be at least 1, got {args.min_cycles:.6g}")
        min_cycles = float(args.min_cycles)
        if min_cycles < PHASER_MIN_CYCLES:
            print(f"geogait fit: warning: --min-cycles {min_cycles:g} is below the {PHASER_MIN_CYCLES} cycles the "
                  "phase estimator needs to correct its phase reliably; expect a noisier phase and model",
                  file=sys.stderr, flush=True)
    if folds < 2:
        raise InputError(f"--folds must be at least 2, got {folds}")
    return frac, folds, min_cycles


def _score_on_file(args, bouts, reading, phaser, min_cycles, failing):
    """``--holdout FILE``: fit DATA, score on the other trial; ``(fitted, test, scores, plot_scores, held)``."""
    from geogait.models.fitting import fit_models, score_models

    tests, test_reading = _read_dataset(args, [args.holdout])  # gaps as in DATA: bouts, scored together
    if test_reading.get("gaps"):
        reading["holdout_gaps"] = test_reading["gaps"]
    if tests[0].shape_dim != bouts[0].shape_dim:
        raise InputError(f"--holdout {args.holdout} has {tests[0].shape_dim} joints but DATA has "
                         f"{bouts[0].shape_dim}; score on a trial of the same robot and gait")
    test = max(tests, key=lambda b: b.n_samples)  # the plot shows the longest bout
    held = f"held-out trial {args.holdout}" + (f" ({len(tests)} bouts)" if len(tests) > 1 else "")
    with _computing(failing):
        fitted = fit_models(bouts, phaser=phaser, min_cycles=min_cycles)
        scores = score_models(fitted, tests)
        plot_scores = score_models(fitted, test) if len(tests) > 1 else scores  # the plot's own bout
    return fitted, test, scores, plot_scores, held


def _score_held_out(args, bouts, name, phaser, frac, folds, min_cycles, failing):
    """Held-out cycles of DATA (tail or kfold): the :class:`~geogait.models.validation.Validation`."""
    from geogait.data.trajectory import MIN_SAMPLES
    from geogait.models.validation import DEFAULT_TAIL_FRACTION, validate
    from geogait.phase.phaser import PhaserError

    scheme = args.holdout_scheme
    if scheme == "auto" and frac is not None:
        scheme = "tail"  # a fraction was asked for: hold out the last part
    frac = DEFAULT_TAIL_FRACTION if frac is None else frac
    n = sum(b.n_samples for b in bouts)
    cut = int(round(n * (1 - frac)))
    if scheme != "kfold" and min(cut, n - cut) < MIN_SAMPLES:
        raise InputError(f"--holdout-fraction {frac:.6g} of the {n} samples of {name} leaves {cut} to fit "
                         f"and {n - cut} to score; each part needs at least {MIN_SAMPLES} samples (and the fit "
                         "several cycles): choose a fraction nearer 0.3, or give --holdout")
    if scheme == "tail":
        failing += f" (fitted on the first {100 * (1 - frac):.0f} % of the cycles, --holdout-fraction {frac:.6g})"
    try:
        with _computing(failing):
            return validate(bouts, scheme=scheme, folds=folds, fraction=frac, min_cycles=min_cycles, phaser=phaser)
    except InputError as exc:
        for word, option in (("fraction", "--holdout-fraction"), ("folds", "--folds")):
            if word in str(exc):
                raise InputError(f"{option}: {exc}") from None
        raise
    except CommandFailed as exc:
        cause = exc.__cause__
        if isinstance(cause, PhaserError) and "min_cycles" in str(cause):
            raise InputError(f"{name}: {cause} (the floor: --min-cycles)") from None
        raise


def cmd_fit(args):
    """``geogait fit DATA``: phase, fit, score on held-out data (:func:`geogait.models.validation.validate`
    or ``--holdout``), write ``model.npz``, ``fit.json`` and ``fit.png``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from geogait.data.fileio import write_json
    from geogait.models.modelfile import MODEL_FILE_NAME, save_models
    from geogait.phase.phaser import PHASER_MIN_CYCLES
    from geogait.viz.report import model_report, validation_report

    frac, folds, min_cycles = _fit_options(args)
    bouts, reading = _read_dataset(args)
    name = ", ".join(str(d) for d in args.data)
    floor = PHASER_MIN_CYCLES if min_cycles is None else min_cycles
    _require_cycles(bouts, name, floor, ", or lower the floor with --min-cycles (at the cost of accuracy)",
                    midline=any(_is_midline(d, args) for d in args.data))
    phaser = _fit_phaser(args, bouts)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    failing = f"could not fit models to {name}"
    validation = None
    if args.holdout:
        fitted, test, scores, plot_scores, held = _score_on_file(args, bouts, reading, phaser, min_cycles, failing)
        final = fitted
    else:
        validation = _score_held_out(args, bouts, name, phaser, frac, folds, min_cycles, failing)
        final = validation.fitted
        held = validation.describe()
        scores = {"gamma_abs": validation.gamma_abs, "gamma_rms": validation.gamma_rms,
                  "cost_gamma_abs": validation.cost_gamma_abs}
    total = float(sum(b.duration for b in bouts))
    cycles = total / final.gait.period
    numbers = {"cycles": cycles, "period_s": final.gait.period,
               "gamma_abs": dict(zip(final.group.velocity_names, map(float, scores["gamma_abs"]), strict=True)),
               "gamma_rms": dict(zip(final.group.velocity_names, map(float, scores["gamma_rms"]), strict=True)),
               "cost_gamma_abs": scores["cost_gamma_abs"]}
    _require_finite(numbers, f"could not fit models to {name}")  # before anything is written
    model_file = out / MODEL_FILE_NAME
    save_models(final, model_file)
    title = f"model fitted to {', '.join(Path(str(d)).name for d in args.data)}"
    if validation is None:
        png = model_report(fitted, test, plot_scores, out / "fit.png", title=title)
    else:
        png = validation_report(validation, out / "fit.png", title=title)
    summary = {"data": [str(d) for d in args.data] if len(args.data) > 1 else str(args.data[0]),
               "samples": int(sum(b.n_samples for b in bouts)), "bouts": len(bouts), "cycles": cycles,
               "period_s": final.gait.period, "shape_dim": bouts[0].r.shape[1],
               "phase_channels": final.channels.tolist(), "has_cost": bouts[0].cost_rate is not None,
               "held_out": held, "holdout_scheme": "file" if validation is None else validation.scheme,
               "gamma_abs": numbers["gamma_abs"], "gamma_rms": numbers["gamma_rms"],
               "cost_gamma_abs": scores["cost_gamma_abs"], "reading": reading, "model": str(model_file),
               "plot": png}
    write_json(out / "fit.json", summary, nonfinite="error")
    g = summary["gamma_abs"]
    gaps = "" if not reading.get("gaps") else "\n  " + reading["gaps"]
    _print(f"fitted {summary['shape_dim']} joints, {cycles:.1f} cycles in {len(bouts)} bout(s), period "
           f"{final.gait.period:.4g} s{gaps}\n"
           f"  held-out Gamma ({held}): " + ", ".join(f"{k} {v:.3f}" for k, v in g.items())
           + ("" if scores["cost_gamma_abs"] is None else f", cost {scores['cost_gamma_abs']:.3f}")
           + f"\n  wrote {model_file}, {out / 'fit.json'}, {png}", args.quiet)


def add_parser(sub) -> None:
    """Add the ``fit`` command to ``sub`` (the sub-parsers of :func:`geogait.cli.app.build_parser`).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers to add to.
    """
    checked = CHECKED_HELP
    p = sub.add_parser("fit", help="phase a trial, fit the models, score them on held-out data, save them",
                       description="Estimate the phase of every sample (Phaser), the gait as executed, and "
                       "the phase-local models of the connection (eqs. 2.12-2.13) and, with a cost column, "
                       "the metric (eq. 2.14). Gamma (1 perfect, 0 no better than the phase average) is measured on held-out data: "
                       "--holdout, or the last --holdout-fraction of DATA. Writes model.npz (the fitted models as "
                       "arrays and JSON, no pickle; geogait.models.modelfile.load_models reads it), "
                       "fit.json and fit.png into --out. " + checked + " A fit whose Gamma or period comes out "
                       "NaN writes nothing and exits 1.")
    p.add_argument("data", nargs="+", help="trial(s) of one gait: CSV with header t,x,y,theta,<joints>[,cost] "
                   "(blank or nan cells are gaps), a geogait .npz, or with --midline (any .mat) a midline / "
                   "keypoint file; several files are one data set")
    p.add_argument("--holdout", default=None, help="a second trial of the same gait to score on")
    p.add_argument("--holdout-scheme", choices=("auto", "tail", "kfold"), default="auto",
                   help="after phasing the whole record: hold out its last cycles (tail), or cross-validate by "
                   "whole cycles (kfold); auto: kfold below 20 cycles (default: %(default)s)")
    p.add_argument("--holdout-fraction", type=float, default=None,
                   help="share of the cycles the tail scheme holds out (default 0.3; giving it selects tail)")
    p.add_argument("--folds", type=int, default=None, help="folds of the kfold scheme (default: 5)")
    p.add_argument("--min-cycles", type=float, default=None,
                   help="the floor of cycles below which the fit is refused (default 7, what the phase estimator "
                   "needs; lowering it warns)")
    p.add_argument("--section-channel", type=int, default=None,
                   help="shape column whose crossings of its mean are zero phase (default: the pipeline's choice)")
    p.add_argument("--expected-period", type=float, default=None,
                   help="the gait's period in seconds, to guide the phase estimator (e.g. the stride, where a "
                   "joint moves twice per stride)")
    p.add_argument("--differentiation", choices=("central", "savgol"), default="central",
                   help="how velocities are computed (default: %(default)s; savgol smooths measurement noise, "
                   "but biases a cost that is quadratic in rough joint motion: check the cost Gamma)")
    p.add_argument("--savgol-window", type=int, default=None, help="Savitzky-Golay window in samples (odd; "
                   "default 11)")
    p.add_argument("--max-gap", type=int, default=10,
                   help="longest run of missing frames filled in (default: %(default)s); longer runs split the "
                   "record into bouts")
    p.add_argument("--length-scale", default=None,
                   help="the files' length unit per body length (a number), or for midlines 'body' (default: "
                   "the median midline length) or 'none'")
    _add_unit_options(p)
    g = p.add_argument_group("midline and keypoint files (--midline; .mat files always)")
    g.add_argument("--midline", action="store_true", help="DATA holds midline points (T frames x K points)")
    g.add_argument("--variable", default=None, help="MATLAB variable (dotted path, e.g. worm.posture.skeleton) "
                   "or npz key of the points")
    g.add_argument("--fps", type=float, default=None, help="frame rate, when the file has neither times nor a rate")
    g.add_argument("--modes", default=None, help="project the tangent angles on modes: a file (e.g. eigenworms "
                   ".mat) or 'pca' (the record's own principal modes)")
    g.add_argument("--n-modes", type=int, default=None, help="how many modes (default: 4 for pca, all of a file)")
    g.add_argument("--origin", choices=("centroid", "mean", "middle"), default="centroid",
                   help="body position (default: %(default)s)")
    g.add_argument("--heading", choices=("mean_tangent", "mean_angle", "middle"), default="mean_tangent",
                   help="body direction (default: %(default)s)")
    g.add_argument("--forward", choices=("first", "last"), default="first",
                   help="which end of the midline the body x axis points to (default: %(default)s, the head of "
                   "a head-first skeleton)")
    _add_csv_options(p)
    _add_output_options(p, "geogait-out/fit", "output folder")
    _add_debug(p)
    p.set_defaults(func=cmd_fit)
