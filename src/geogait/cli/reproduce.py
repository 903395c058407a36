"""``geogait reproduce FIGURE``: a reproduction of one of the thesis's figures."""

from __future__ import annotations


from geogait.errors import InputError
from geogait.cli.options import _add_debug, _add_seed

__all__ = ['cmd_reproduce', 'add_parser']


def cmd_reproduce(args):
    """``geogait reproduce FIGURE``: run one reproduction of :data:`geogait.experiments.EXPERIMENTS`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from geogait.experiments import run_experiment

    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    figures = run_experiment(args.figure, args.size, out_dir=args.out, seed=args.seed,
                             jobs=args.jobs, backend=args.backend)
    print(f"{args.figure} ({args.size}): wrote {figures['png']} and {figures['json']} "
          f"in {figures.get('wall_time_s', float('nan')):.1f} s")


def add_parser(sub) -> None:
    """Add the ``reproduce`` command to ``sub`` (the sub-parsers of :func:`geogait.cli.app.build_parser`).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers to add to.
    """
    from geogait.experiments import EXPERIMENTS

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
    _add_debug(p)
    p.set_defaults(func=cmd_reproduce)
