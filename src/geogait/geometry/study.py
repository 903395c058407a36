"""Geometry reports of a system or a fitted model: the work behind ``geogait geometry``.

:func:`system_geometry` draws every body coordinate's connection vector
field and curvature over a 2-D slice of a system's shape space, in the body
frame or the minimum-perturbation frame, finds each coordinate's extremal
gait where the zero level set closes around the slice centre, and scores it
by exact reconstruction. :func:`model_geometry` draws the curvature a fitted
connection model implies along its gait, with its uncertainty (and the true
curvature, when the system is known). Both write a PNG and a JSON.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from geogait import registry
from geogait.errors import InputError
from geogait.data.fileio import write_json
from geogait.lie.core import se2_log
from geogait.viz.plotting import new_figure, save_figure
from geogait.systems import cycle_motion
from geogait.geometry.curvature import curvature
from geogait.geometry.data import model_curvature
from geogait.geometry.extremal import ExtremalGaitError, extremal_gait
from geogait.geometry.fields import DEFAULT_GRID_POINTS, ShapeSlice, slice_fields
from geogait.geometry.frames import MP_GRID_POINTS, ReframedSystem, minimum_perturbation_frame, reframe_fields
from geogait.geometry.plots import plot_connection_field, plot_curvature, plot_model_curvature

__all__ = ["GEOMETRY_SYSTEMS", "GEOMETRY_EXTENTS", "DEFAULT_GEOMETRY_EXTENT", "geometry_system", "best_start_motion", "system_geometry", "model_geometry",
           "FRAMES"]

FRAMES = ("body", "minimum-perturbation")


#: Default half-width of the shape slice of each built-in system (radians or body lengths): the extents hold
#: the systems' extremal gaits: the 3-link swimmer's reaches |r| = 2.5 (thesis Fig. 2.4), the two-slider's
#: gaits of §3.4.2.1 stay within 1.5, the paddle boat's y diamond reaches pi.
GEOMETRY_EXTENTS = {"purcell": 3.0, "two-slider": 2.0, "three-branch": 2.0, "paddle-boat": np.pi + 0.3}
#: Half-width of the slice of a system registered without an extent here (a plug-in of ``geogait.system``).
DEFAULT_GEOMETRY_EXTENT = 2.0


class _GeometrySystems(Mapping):
    """``name -> (constructor, default extent)`` of every system of the registry (kind ``"system"``)."""

    def __getitem__(self, name):
        if name not in registry.view("system"):
            raise KeyError(name)
        return (lambda: registry.create("system", name)), GEOMETRY_EXTENTS.get(name, DEFAULT_GEOMETRY_EXTENT)

    def __iter__(self):
        return iter(registry.names("system"))

    def __len__(self):
        return len(registry.names("system"))


#: Systems of ``geogait geometry``: name -> (constructor, default half-width of the slice); a live view of
#: the registry's kind ``"system"`` (:mod:`geogait.registry`) with the extents of :data:`GEOMETRY_EXTENTS`.
GEOMETRY_SYSTEMS = _GeometrySystems()


def geometry_system(name: str):
    """``(system, default extent)`` of a registered system name (:data:`GEOMETRY_SYSTEMS`).

    Parameters
    ----------
    name : str
        A name of the registry's kind ``"system"`` (``"purcell"`` is the 3-link swimmer).

    Returns
    -------
    tuple
        The system, built with its defaults, and the default half-width of its shape slice.

    Raises
    ------
    InputError
        If ``name`` is not a registered system.
    """
    if name not in GEOMETRY_SYSTEMS:
        raise InputError(f"unknown system {name!r}; choose one of {sorted(GEOMETRY_SYSTEMS)} or a model file")
    make, extent = GEOMETRY_SYSTEMS[name]
    return make(), extent


def best_start_motion(system, shapes, component: int = 0):
    """Net motion (log coordinates and pose) of the closed path ``shapes`` (N, n) started at each of its samples;
    returns ``(start index, pose)`` of the start that maximises pose ``component``.

    A cycle's net motion depends on where it starts (by conjugation); the
    thesis's reference strokes start at their symmetry point, which is where
    the forward displacement peaks.

    Parameters
    ----------
    system : StokesianSystem
        The system that runs the path (exact reconstruction by
        :func:`~geogait.systems.cycle_motion`).
    shapes : array_like (N, n)
        One cycle of shapes, ``N >= 3``, the first not repeated at the end.
    component : int, default 0
        The pose component maximised: 0, 1, 2 for ``x``, ``y``, ``theta`` on SE(2).

    Returns
    -------
    tuple
        ``(k, pose)``: the start index in ``[0, N)`` and the net pose (3,)
        (body lengths, radians) of the cycle started at ``shapes[k]``.
    """
    shapes = np.asarray(shapes, dtype=float)
    N = shapes.shape[0]
    idx = (np.arange(N)[:, None] + np.arange(N)[None, :]) % N
    nets = cycle_motion(system, shapes[idx]).net  # (N starts, 3)
    k = int(np.argmax(nets[:, component]))
    return k, nets[k]


def _fields(system, frame, extent, n, plane):
    fields = slice_fields(system, extent=extent, n=n, plane=plane)
    if frame == "body":
        return fields, system, None
    mp = minimum_perturbation_frame(system, extent=extent, n=min(n, MP_GRID_POINTS), plane=plane)
    return reframe_fields(fields, mp), ReframedSystem(system, mp), mp


def system_geometry(system, out_dir, *, name: str = "geometry", extent=None, n: int = DEFAULT_GRID_POINTS,
                    frame: str = "body", plane: ShapeSlice | None = None, part: str = "total") -> dict:
    """Fields, curvature and extremal gaits of ``system`` over a slice; writes ``<name>.png`` and ``<name>.json``.

    A body coordinate whose zero level set does not close around the slice
    centre is reported without an extremal gait (``"why"``), not raised.

    Parameters
    ----------
    system : StokesianSystem
        The system (:func:`geometry_system` builds a registered one).
    out_dir : str or path
        Folder of the PNG and JSON (created if missing).
    name : str, default "geometry", keyword-only
        Stem of the two files.
    extent : float or (float, float), optional, keyword-only
        Half-width or ``(lo, hi)`` of the slice coordinates, in shape units
        (radians for joint angles); default 2.0 (:data:`GEOMETRY_EXTENTS`
        holds each built-in system's, which ``geogait geometry`` passes).
    n : int, default :data:`~geogait.geometry.fields.DEFAULT_GRID_POINTS` (61), keyword-only
        Grid points per axis of the fields (the minimum-perturbation solve
        uses at most :data:`~geogait.geometry.frames.MP_GRID_POINTS`).
    frame : {"body", "minimum-perturbation"}, default "body", keyword-only
        The body frame of the fields and gaits (:data:`FRAMES`); the
        minimum-perturbation frame is for SE(2) systems only.
    plane : ShapeSlice, optional, keyword-only
        The slice; default shape axes (0, 1) through the origin.
    part : {"total", "dA"}, default "total", keyword-only
        The curvature drawn and whose zero contour gives the extremal gaits
        (:func:`~geogait.geometry.extremal.extremal_gait`).

    Returns
    -------
    dict
        The JSON's content: ``system``, ``frame``, ``extent``,
        ``grid_points``, ``slice``, ``part``, ``components`` (per body
        coordinate: ``enclosed_integral``, ``exact_net_pose``,
        ``exact_net_log``, metric ``length`` and ``gait_fourier``, or
        ``extremal_gait: None`` and ``why``), and the paths ``png`` and ``json``.

    Raises
    ------
    InputError
        For an unknown ``frame`` or ``part``, the minimum-perturbation frame
        of a system not on SE(2), or a bad grid (``extent``, ``n``, ``plane``).
    """
    if frame not in FRAMES:
        raise InputError(f"frame must be one of {FRAMES}, got {frame!r}")
    if frame == "minimum-perturbation" and system.group.name != "SE2":
        raise InputError("the minimum-perturbation frame is defined for SE(2) systems only")
    extent = 2.0 if extent is None else extent
    fields, seen, mp = _fields(system, frame, extent, n, plane)
    dim = fields.A.shape[-2]
    names = list(system.group.velocity_names)
    summary = {"system": repr(system), "frame": frame, "extent": extent, "grid_points": int(n),
               "slice": {"center": fields.plane.center, "axes": list(fields.plane.axes)}, "part": part,
               "components": {}}
    fig, axes = new_figure(dim, 2, figsize=(10.5, 4.2 * dim), squeeze=False)
    for a in range(dim):
        entry, gaits = {}, []
        try:
            eg = extremal_gait(fields, a, part=part)
            pts = fields.plane.points(eg.loop[:, 0], eg.loop[:, 1])
            k, pose = best_start_motion(seen, pts, a)
            entry = {"enclosed_integral": eg.enclosed, "exact_net_pose": pose,
                     "exact_net_log": se2_log(pose) if dim == 3 else pose,
                     "length": float(cycle_motion(seen, pts).length),
                     "gait_fourier": eg.gait.coef}
            gaits = [np.roll(pts, -k, axis=0)]
        except ExtremalGaitError as exc:
            entry = {"extremal_gait": None, "why": str(exc)}
        summary["components"][names[a]] = entry
        plot_connection_field(axes[a, 0], fields, a, gaits=gaits)
        plot_curvature(axes[a, 1], fields, a, part=part, gaits=gaits)
        axes[a, 0].set_title(f"{names[a]}: connection vector field ({frame} frame)")
        axes[a, 1].set_title(f"{names[a]}: {'DA' if part == 'total' else 'dA'} with extremal gait")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig.suptitle(f"{system!r}")
    fig.tight_layout()
    summary["png"] = save_figure(fig, out_dir / f"{name}.png")
    summary["json"] = str(out_dir / f"{name}.json")
    write_json(out_dir / f"{name}.json", summary, nonfinite="null")
    return summary


def model_geometry(model, out_dir, *, name: str = "model_geometry", system=None) -> dict:
    """The curvature a fitted connection model implies along its gait (with 1.96 s.e. bands); PNG + JSON.

    With ``system`` (the true system, for simulated data) the true curvature
    at the model's gait points is drawn too and the fraction of phases where
    it lies inside the band is reported.

    Parameters
    ----------
    model : PhaseLocalModel
        A fitted connection model (:func:`~geogait.geometry.data.model_curvature`
        says which).
    out_dir : str or path
        Folder of the PNG and JSON (created if missing).
    name : str, default "model_geometry", keyword-only
        Stem of the two files.
    system : StokesianSystem, optional, keyword-only
        The true system, for a model fitted to simulated data.

    Returns
    -------
    dict
        The JSON's content: ``phases`` (radians), the shape ``pairs`` (at
        most three), the body coordinate names ``components``, the model's
        ``curvature`` and ``standard_error`` per pair (``"ij"`` -> (M, dim)),
        with ``system`` also ``true_curvature`` and ``fraction_within_band``
        (per body coordinate, the 1.96 s.e. band), and the paths ``png`` and
        ``json``.

    Raises
    ------
    InputError
        What :func:`~geogait.geometry.data.model_curvature` refuses (a model
        not fitted, or without the connection blocks or their covariance).
    """
    mc = model_curvature(model)
    n = model.shape_dim
    names = list(model.group_.velocity_names)
    true = curvature(system, mc.curvature.r).total if system is not None else None
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)][:3]
    summary = {"phases": mc.phases, "pairs": pairs, "components": names, "curvature": {}, "standard_error": {}}
    fig, axes = new_figure(len(pairs), len(names), figsize=(4.2 * len(names), 3.0 * len(pairs) + 0.6),
                           squeeze=False)
    for p, (i, j) in enumerate(pairs):
        key = f"{i}{j}"
        summary["curvature"][key] = mc.total[:, :, i, j]
        summary["standard_error"][key] = mc.total_se[:, :, i, j]
        if true is not None:
            z = np.abs(mc.total[:, :, i, j] - true[:, :, i, j]) <= 1.96 * mc.total_se[:, :, i, j]
            summary.setdefault("true_curvature", {})[key] = true[:, :, i, j]
            summary.setdefault("fraction_within_band", {})[key] = z.mean(axis=0)
        for a in range(len(names)):
            plot_model_curvature(axes[p, a], mc, a, (i, j), true=true)
            axes[p, a].set_title(f"{names[a]}, dr{i}^dr{j}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    summary["png"] = save_figure(fig, out_dir / f"{name}.png")
    summary["json"] = str(out_dir / f"{name}.json")
    write_json(out_dir / f"{name}.json", summary, nonfinite="null")
    return summary
