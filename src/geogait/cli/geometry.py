"""``geogait geometry SYSTEM|MODEL``: connection vector fields, curvature and extremal gaits."""

from __future__ import annotations

from pathlib import Path

from geogait.errors import InputError
from geogait.cli.checks import _computing, _finite, _print
from geogait.cli.options import _add_debug, _add_output_options

__all__ = ['cmd_geometry', 'add_parser', 'GEOMETRY_GRID_RANGE']

#: Grid points per axis that ``geometry`` accepts (the fields are evaluated at n^2 shapes).
GEOMETRY_GRID_RANGE = (11, 401)


def cmd_geometry(args):
    """``geogait geometry SYSTEM|MODEL``: connection vector fields, curvature (DA = dA + [A_i, A_j]) and
    extremal gaits of a registered system, or the curvature a fitted model implies along its gait.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    import numpy as np

    from geogait.geometry.fields import ShapeSlice
    from geogait.geometry.study import GEOMETRY_SYSTEMS, geometry_system, model_geometry, system_geometry

    out = Path(args.out)
    if args.target not in GEOMETRY_SYSTEMS:
        path = Path(args.target)
        if not path.is_file():
            raise InputError(f"{args.target!r} is neither a built-in system ({', '.join(sorted(GEOMETRY_SYSTEMS))}) "
                             "nor a model file")
        from geogait.models.modelfile import load_models

        fitted = load_models(path)
        with _computing(f"could not compute the curvature of the model in {path}"):
            summary = model_geometry(fitted.connection, out, name="model_geometry")
        _print(f"curvature along the gait of {path} at {len(summary['phases'])} phases; wrote {summary['png']}, "
               f"{summary['json']}", args.quiet)
        return
    lo, hi = GEOMETRY_GRID_RANGE
    if not lo <= args.grid <= hi:
        raise InputError(f"--grid must be between {lo} and {hi} points per axis, got {args.grid}")
    system, extent = geometry_system(args.target)
    if args.extent is not None:
        _finite("--extent", args.extent, low=0.0, high=100.0, what=" (half-width of the shape region, radians "
                "or body lengths)")
        extent = args.extent
    n = system.shape_dim
    axes = tuple(args.axes) if args.axes is not None else (0, 1)
    if any(not 0 <= a < n for a in axes) or axes[0] == axes[1]:
        raise InputError(f"--axes must be two different shape indices in 0..{n - 1}, got {list(axes)}")
    center = np.zeros(n) if args.center is None else np.asarray(args.center, dtype=float)
    if center.shape != (n,) or not np.all(np.isfinite(center)):
        raise InputError(f"--center must give {n} finite shape values, got {args.center}")
    with _computing(f"could not compute the geometry of {args.target}"):
        summary = system_geometry(system, out, extent=extent, n=args.grid, frame=args.frame,
                                  plane=ShapeSlice(center, axes), part=args.part)
    found = [k for k, v in summary["components"].items() if v.get("enclosed_integral") is not None]
    _print(f"{args.target}: fields and curvature over [{-extent:.3g}, {extent:.3g}]^2 ({args.frame} frame); "
           f"extremal gaits for {', '.join(found) or 'no component'}; wrote {summary['png']}, {summary['json']}",
           args.quiet)


def add_parser(sub) -> None:
    """Add the ``geometry`` command to ``sub`` (the sub-parsers of :func:`geogait.cli.app.build_parser`).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers to add to.
    """
    p = sub.add_parser("geometry", help="connection vector fields, curvature and extremal gaits of a system or model",
                       description="For a built-in system: every body coordinate's connection vector field and "
                       "curvature (DA = dA + [A_i, A_j], or dA with --part dA) over a 2-D slice of its shape space, "
                       "in the body frame or Hatton & Choset's minimum-perturbation frame, with the extremal gait "
                       "(zero level set around the slice centre) scored by exact reconstruction. For a model file "
                       "of `geogait fit`: the curvature the model implies along its gait, with 1.96 standard-error "
                       "bands. Writes geometry.png and geometry.json (model_geometry.* for a model).")
    p.add_argument("target", help="a built-in system (purcell, two-slider, three-branch, paddle-boat) or a model.npz")
    p.add_argument("--frame", choices=("body", "minimum-perturbation"), default="body", help="default: %(default)s")
    p.add_argument("--part", choices=("total", "dA"), default="total",
                   help="curvature whose zero level set gives the extremal gait (default: %(default)s)")
    p.add_argument("--extent", type=float, default=None,
                   help="half-width of the shape region (default: the system's, holding its extremal gaits)")
    p.add_argument("--grid", type=int, default=81, help="grid points per axis (default: %(default)s)")
    p.add_argument("--axes", type=int, nargs=2, default=None, help="the two shape axes of the slice (default: 0 1)")
    p.add_argument("--center", type=float, nargs="+", default=None,
                   help="the slice's centre, one value per shape variable (default: the origin)")
    _add_output_options(p, "geogait-out/geometry", "output folder")
    _add_debug(p)
    p.set_defaults(func=cmd_geometry)
