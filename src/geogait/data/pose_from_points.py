"""Body pose and shape variables of midlines (K points per frame): :func:`points_to_pose_shape`.

A tracked animal (a nematode's skeleton, a fish's or a snake's midline), a
motion-capture rig with markers along a robot, or a simulated chain gives,
at every frame, K points ordered along the body: ``points`` of shape
``(T, K, 2)`` (time first, DESIGN.md §2). Geometric mechanics needs a body
pose ``g = (x, y, theta)`` (T, 3) on SE(2) and shape variables ``r`` (T, n).
:func:`points_to_pose_shape` computes both (the readers of midline files are
in :mod:`geogait.data.midline_io`).

Geometry of a midline
---------------------
The K points make K-1 *segments*; segment ``i`` runs from point ``i`` to
point ``i+1`` and has the direction (tangent angle) ``phi_i``. The angles
are unwrapped along the body (from the head, ``phi_0`` in ``[-pi, pi]``), so
that successive angles never jump by 2 pi; this assumes neighbouring
segments turn by less than half a turn, which any sampled midline does.

Body frame (pose)
    The *origin* is the centroid of the midline, a chosen point, the midpoint
    of a chosen segment, or the N-link swimmer's reference point; the
    *heading* is a mean direction of the body or the direction of a chosen
    segment (see :func:`points_to_pose_shape`). ``theta`` is wrapped to
    ``[-pi, pi)``; unwrapping it over time is left to the caller, since
    missing frames make it ambiguous.

Shape
    ``"tangent"``: the K-1 tangent angles relative to the heading,
    ``phi_i - heading``; ``"joint"``: the K-2 relative angles between
    successive segments, ``phi_{i+1} - phi_i`` (the N-link swimmer's joint
    angles, DESIGN.md §2); or the amplitudes of the tangent angles on a set
    of modes, such as the *eigenworms* of Stephens et al. (2008): with the
    tangent angles taken relative to their mean along the body (which
    removes the body's rotation), ``theta(s) - <theta>_s``, a nematode's
    posture is, to a few per cent, a combination of four modes (Stephens,
    Johnson-Kerner, Bialek & Ryu 2008, "Dimensionality and dynamics in the
    behavior of C. elegans", PLoS Comput. Biol. 4:e1000028).

The N-link swimmer's own frame
------------------------------
For the chain of N links of :class:`geogait.systems.PurcellSwimmer` (its
N+1 link end points, tail of link 0 first), the options
``origin="middle", heading="middle", shape="joint", length_scale=None``
give exactly the simulator's pose and shape (DESIGN.md §2): the centre and
direction of the middle link for odd N; for even N the middle joint,
directed along the mean angle of the two links beside it; shape the
relative joint angles.

Missing frames
--------------
A frame with any NaN point (trackers write NaN while the stage moves or the
animal is lost) is *invalid*: its pose and shape are NaN, and the ``valid``
mask of the result says so. Frames whose geometry is undefined (two
coincident successive points, or a mean tangent of zero length) are invalid
in the same way. Nothing is interpolated here; gap handling happens
downstream. Infinite coordinates are refused (they are data errors, not
missing-frame markers).


The options of :func:`points_to_pose_shape`
-------------------------------------------
``origin`` (the body frame's position):
    ``"centroid"`` (default): the centre of mass of the polyline with
    uniform density per unit length, ``sum_i l_i m_i / sum_i l_i`` over
    segment lengths ``l_i`` and midpoints ``m_i``; unlike the plain mean of
    the points, it does not depend on how densely a part of the body is
    sampled (and for equally spaced points it gives the two end points half
    weight). ``"mean"``: the mean of the K points. An integer ``i`` or
    ``("point", i)``: point ``i`` (negative counts from the end).
    ``("segment", i)``: the midpoint of segment ``i``. ``"middle"``: the
    N-link swimmer's reference point (midpoint of the middle segment when
    K-1 is odd, the middle point when K-1 is even).
``heading`` (the body frame's direction):
    ``"mean_tangent"`` (default): the circular mean of the segment
    directions (direction of the mean of their unit vectors; for equally
    spaced points this is the direction from the first to the last point);
    a frame where it has no direction (a closed ring) is invalid.
    ``"mean_angle"``: the arithmetic mean of the unwrapped tangent angles,
    the rotation Stephens et al. (2008) remove from a worm's posture;
    defined even for a coiled body, and with it the ``"tangent"`` shape has
    zero mean along the body. ``("segment", i)``: the direction of segment
    ``i``. ``("segments", i, j)``: the mean unwrapped angle of segments
    ``i..j`` (inclusive). ``("points", i, j)``: the direction from point
    ``i`` to point ``j`` (e.g. ``("points", -1, 0)``, tail to head).
    ``"middle"``: the N-link swimmer's direction (the middle segment when
    K-1 is odd, the mean angle of the two segments beside the middle point
    when K-1 is even).
``shape``:
    ``"tangent"``: the K-1 tangent angles relative to the heading,
    ``phi_i - heading`` (radians, no 2 pi jumps along the body).
    ``"joint"``: the K-2 relative angles ``phi_{i+1} - phi_i`` between
    successive segments (the N-link swimmer's joint angles).
``modes`` (``None``, ``"pca"`` or an array (m, K-1)) and ``n_modes``:
    replace the shape by the amplitudes of the tangent angles on modes. The
    angles are first taken relative to their mean along the body,
    ``phi_i - mean(phi)`` (the eigenworm convention of Stephens et al. 2008,
    so the amplitudes do not depend on ``heading``), then projected by least
    squares on the rows of the mode matrix, which for orthonormal modes
    (eigenworms) is the dot product with each mode. ``"pca"``: the record's
    own principal modes, the leading eigenvectors of the covariance over
    the valid frames of those angles (signs fixed so that each mode's
    largest entry is positive); the amplitudes are projections of the
    angles themselves (not of their deviation from the time mean), exactly
    as for a given matrix, so that passing ``result.modes`` back reproduces
    ``result.r``. ``n_modes``: for ``"pca"`` default
    :data:`STEPHENS_N_MODES` (4, or K-1 if fewer); for a matrix, its first
    ``n_modes`` rows (default all).
``length_scale``:
    positions ``x, y`` are divided by it. ``"body"`` (default): the median
    over the valid frames of the midline length (sum of segment lengths),
    so positions are in body lengths; a positive number: that length, in
    the units of ``points``; ``None``: no scaling (1.0).
``toward`` (``"last"`` or ``"first"``):
    which way along the chain the body x axis points: toward the last point
    (the default of this function: the direction of increasing point index,
    as in the N-link swimmer), or toward the first (``theta + pi``: for a
    head-first skeleton the x axis then points to the head, so forward
    crawling has positive forward velocity; the default of
    :func:`geogait.data.recording.recording_from_midline`,
    :func:`geogait.data.midline.trajectory_from_midline` and ``geogait fit``).
    The shape does not depend on it: tangent angles are always relative to
    the chain-direction heading.

Invariances
-----------
Moving every frame by a rigid motion ``h`` turns ``g`` into
``h g`` (with ``h``'s translation divided by the length scale) and leaves
``r`` unchanged; scaling all points by ``c`` scales the positions by
``c`` over the length scale (``"body"``: not at all) and leaves ``r``
unchanged; reversing the point order (tail first) turns ``theta`` by pi
and keeps the position for the symmetric choices (origins
``"centroid"``, ``"mean"``, ``"middle"``; headings ``"mean_tangent"``,
``"mean_angle"``, ``"middle"``), reverses the order of the tangent
angles and reverses and negates the joint angles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from geogait.errors import InputError

__all__ = [
    "MidlineError",
    "MidlinePoses",
    "points_to_pose_shape",
    "tangent_angles",
    "MIN_POINTS",
    "STEPHENS_N_MODES",
    "MODE_NORM_RANGE",
    "POSE_OPTIONS",
]

#: Fewest points per frame: two segments, so that a midline has a shape (one joint angle).
MIN_POINTS = 3
#: Principal modes kept by ``modes="pca"`` when ``n_modes`` is not given: Stephens et al.
#: (2008, PLoS Comput. Biol. 4:e1000028) found that four "eigenworms" carry about 95 % of the
#: variance of a crawling C. elegans' tangent angles.
STEPHENS_N_MODES = 4
#: Norms a mode (one row of a mode matrix) may have: eigenworms (Stephens et al. 2008) and principal
#: modes have norm 1, and a mode amplitude is the tangent angles' size over the mode's norm, so a norm
#: beyond 1e6 either way gives amplitudes of micro- or mega-radians: a unit mistake (issue 25: modes
#: x 1e300 gave amplitudes of 1e-300, and the fit failed with "channel 0 does not oscillate").
MODE_NORM_RANGE = (1e-6, 1e6)
#: The keyword options of :func:`points_to_pose_shape` (besides ``points``).
POSE_OPTIONS = ("origin", "heading", "shape", "modes", "n_modes", "length_scale", "toward")
#: A segment shorter than this fraction of its frame's mean segment length has no direction,
#: and a mean tangent (mean of unit vectors) shorter than this has none either: such frames
#: are invalid. (Relative rounding of a coordinate difference is ~1e-16; 1e-12 leaves room.)
_DEGENERATE_RTOL = 1e-12
_TWO_PI = 2.0 * math.pi


class MidlineError(InputError):
    """Bad midline data, option or file; the message names it and the fix.

    Subclasses :class:`~geogait.errors.InputError`, hence
    :class:`~geogait.errors.GeogaitError` and :class:`ValueError`.
    """


# --------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class MidlinePoses:
    """Body poses and shape variables computed from a midline record by :func:`points_to_pose_shape`.

    Attributes
    ----------
    g : (T, 3) array
        World-frame body poses ``(x, y, theta)``: positions divided by
        :attr:`length_scale` (body lengths by default), ``theta`` in radians,
        wrapped to ``[-pi, pi)``. NaN on invalid frames.
    r : (T, n) array
        Shape variables (radians for angles, mode amplitudes in radians),
        named by :attr:`shape_names`. NaN on invalid frames.
    valid : (T,) bool array
        Frames with every point finite and a well-defined geometry.
    shape_names : tuple of str
        ``tangent_0 ... tangent_{K-2}``, ``joint_0 ... joint_{K-3}`` or
        ``mode_1 ... mode_m`` (numbered like Stephens et al.'s ``a_1 ... a_m``).
    shape_kind : str
        ``"tangent"``, ``"joint"`` or ``"modes"``.
    length_scale : float
        What positions were divided by, in the input's units (1.0 when
        ``length_scale=None``).
    body_length : (T,) array
        Length of the midline (sum of segment lengths) in the input's units;
        NaN on invalid frames.
    tangent : (T, K-1) array
        Tangent angles relative to the heading of the chain (see
        :func:`points_to_pose_shape`), unwrapped along the body, radians.
    modes : (m, K-1) array or None
        The mode matrix the tangent angles were projected on (the given
        modes, or the record's principal modes), one mode per row.
    explained_variance : (m,) array or None
        Fraction of the tangent-angle variance (relative to the mean angle
        along the body, about the time mean, over the valid frames) carried
        by each mode's amplitude. For orthonormal modes (eigenworms, PCA) the
        fractions sum to at most 1; for PCA they are the normalised
        eigenvalues, in decreasing order.
    """

    g: np.ndarray
    r: np.ndarray
    valid: np.ndarray
    shape_names: tuple[str, ...]
    shape_kind: str
    length_scale: float
    body_length: np.ndarray
    tangent: np.ndarray
    modes: np.ndarray | None = None
    explained_variance: np.ndarray | None = None

    @property
    def n_valid(self) -> int:
        """Number of valid frames."""
        return int(np.count_nonzero(self.valid))


# --------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------

def _real_array(value: Any, name: str, where: str) -> np.ndarray:
    """``value`` as a new float array; refuses complex, boolean, text and object data."""
    if isinstance(value, np.ndarray) and value.dtype.kind not in "iuf":
        kind = {"c": "complex", "b": "boolean", "U": "text", "S": "bytes", "O": "object",
                "V": "structured"}.get(value.dtype.kind, str(value.dtype))
        raise MidlineError(
            f"{where}: {name} must be real numbers, got an array of {kind} data (dtype "
            f"{value.dtype}); pass a numeric array" + (f" (e.g. {name}.real)" if kind == "complex" else "")
        )
    if np.iscomplexobj(value):
        raise MidlineError(f"{where}: {name} is complex; pass real values (e.g. {name}.real)")
    try:
        out = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MidlineError(
            f"{where}: {name} cannot be converted to an array of floats ({exc}); pass a "
            f"numeric array"
        ) from None
    return out


def _check_no_inf(arr: np.ndarray, name: str, where: str) -> None:
    bad = np.isinf(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise MidlineError(
            f"{where}: {name} has an infinite value ({float(arr[idx])!r}) at index {idx}; mark "
            f"missing data with NaN (the frame is then invalid), not with inf"
        )


def _as_points(points: Any, where: str) -> np.ndarray:
    p = _real_array(points, "points", where)
    if p.ndim < 2 or p.shape[-1] != 2:
        raise MidlineError(
            f"{where}: points must have shape (T, K, 2) (frames, points along the body, x and "
            f"y), got shape {p.shape}; stack x and y on the last axis, e.g. "
            f"numpy.stack([x, y], axis=-1)"
        )
    if p.shape[-2] < MIN_POINTS:
        raise MidlineError(
            f"{where}: too few points per frame: got K = {p.shape[-2]}, need at least "
            f"{MIN_POINTS} (two segments) for a shape; points must have shape (T, K, 2)"
        )
    _check_no_inf(p, "points", where)
    return p


def _index(value: Any, size: int, what: str, option: str, where: str) -> int:
    """A Python-style index (negative counts from the end) into ``size`` items, as 0..size-1."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise MidlineError(
            f"{where}: {option}: the {what} index must be an integer, got {value!r}"
        )
    i = int(value)
    if not -size <= i < size:
        raise MidlineError(
            f"{where}: {option}: {what} index {i} is out of range for {size} {what}s "
            f"(valid: 0 .. {size - 1}, or negative from the end)"
        )
    return i % size


def _tagged(option: Any) -> tuple[str, tuple] | None:
    """``("tag", a, b, ...)`` as (tag, args), or None if ``option`` is not such a tuple."""
    if isinstance(option, (tuple, list)) and option and isinstance(option[0], str):
        return option[0], tuple(option[1:])
    return None


# --------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------

def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (angle + math.pi) % _TWO_PI - math.pi


def tangent_angles(points: Any) -> np.ndarray:
    """Segment directions ``phi`` (..., K-1) of midlines (..., K, 2), unwrapped along the body (radians).

    ``phi_i`` is the angle of the segment from point ``i`` to point ``i+1``
    measured counter-clockwise from the x axis; ``phi_0`` lies in
    ``[-pi, pi]`` and each later angle is within pi of the previous one
    (:func:`numpy.unwrap` along the body). Frames with a NaN point give NaN.

    Parameters
    ----------
    points : array_like, shape (..., K, 2)
        The points along the body; K >= :data:`MIN_POINTS`.

    Returns
    -------
    ndarray, shape (..., K-1)
        Radians.

    Raises
    ------
    MidlineError
        Points of the wrong shape or type, too few, or infinite.
    """
    where = "tangent_angles"
    p = _as_points(points, where)
    d = np.diff(p, axis=-2)
    phi = np.arctan2(d[..., 1], d[..., 0])
    out = np.full(phi.shape, np.nan)
    ok = np.isfinite(phi).all(axis=-1)
    out[ok] = np.unwrap(phi[ok], axis=-1)
    return out


def _parse_origin(origin: Any, K: int, where: str):
    """Normalised origin spec: ("centroid",), ("mean",), ("point", i) or ("segment", i)."""
    n_seg = K - 1
    if isinstance(origin, str):
        if origin in ("centroid", "mean"):
            return (origin,)
        if origin == "middle":
            m = n_seg // 2
            return ("segment", m) if n_seg % 2 else ("point", m)
    elif isinstance(origin, (int, np.integer)) and not isinstance(origin, (bool, np.bool_)):
        return ("point", _index(origin, K, "point", "origin", where))
    else:
        tag = _tagged(origin)
        if tag is not None and tag[0] in ("point", "segment") and len(tag[1]) == 1:
            size = K if tag[0] == "point" else n_seg
            return (tag[0], _index(tag[1][0], size, tag[0], "origin", where))
    raise MidlineError(
        f"{where}: origin must be 'centroid', 'mean', 'middle', a point index, ('point', i) or "
        f"('segment', i), got {origin!r}"
    )


def _parse_heading(heading: Any, K: int, where: str):
    """Normalised heading spec: ("mean_tangent",), ("mean_angle",), ("segments", i, j) or ("points", i, j)."""
    n_seg = K - 1
    if isinstance(heading, str):
        if heading in ("mean_tangent", "mean_angle"):
            return (heading,)
        if heading == "middle":
            m = n_seg // 2
            return ("segments", m, m) if n_seg % 2 else ("segments", m - 1, m)
    else:
        tag = _tagged(heading)
        if tag is not None:
            name, args = tag
            if name == "segment" and len(args) == 1:
                i = _index(args[0], n_seg, "segment", "heading", where)
                return ("segments", i, i)
            if name in ("segments", "points") and len(args) == 2:
                what = name[:-1]
                size = n_seg if name == "segments" else K
                i = _index(args[0], size, what, "heading", where)
                j = _index(args[1], size, what, "heading", where)
                if name == "segments" and j < i:
                    raise MidlineError(
                        f"{where}: heading=('segments', {args[0]!r}, {args[1]!r}) must list the "
                        f"first and last segment of a run in body order (first <= last)"
                    )
                if name == "points" and i == j:
                    raise MidlineError(
                        f"{where}: heading=('points', i, j) needs two different points, got "
                        f"{i} twice"
                    )
                return (name, i, j)
    raise MidlineError(
        f"{where}: heading must be 'mean_tangent', 'mean_angle', 'middle', ('segment', i), "
        f"('segments', first, last) or ('points', i, j), got {heading!r}"
    )


def _heading_angle(spec, p: np.ndarray, phi: np.ndarray, unit: np.ndarray):
    """Heading (n,) of valid frames in the branch of the unwrapped ``phi``, and frames where it is defined."""
    defined = np.ones(phi.shape[0], dtype=bool)
    kind = spec[0]
    if kind == "mean_angle":
        return phi.mean(axis=1), defined
    if kind == "segments":
        return phi[:, spec[1]:spec[2] + 1].mean(axis=1), defined
    if kind == "mean_tangent":
        v = unit.mean(axis=1)
        defined = np.hypot(v[:, 0], v[:, 1]) > _DEGENERATE_RTOL
    else:  # ("points", i, j): direction from point i to point j
        v = p[:, spec[2]] - p[:, spec[1]]
        scale = np.abs(p - p.mean(axis=1, keepdims=True)).max(axis=(1, 2))
        defined = np.hypot(v[:, 0], v[:, 1]) > _DEGENERATE_RTOL * np.maximum(scale, np.finfo(float).tiny)
    h = np.arctan2(v[:, 1], v[:, 0])
    # the branch nearest the body's mean unwrapped angle, so tangent angles relative to it are small
    h = h + _TWO_PI * np.round((phi.mean(axis=1) - h) / _TWO_PI)
    return h, defined


def _origin_point(spec, p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    kind = spec[0]
    if kind == "mean":
        return p.mean(axis=1)
    if kind == "point":
        return p[:, spec[1]]
    mid = 0.5 * (p[:, 1:] + p[:, :-1])  # segment midpoints (n, K-1, 2)
    if kind == "segment":
        return mid[:, spec[1]]
    # centroid: centre of mass of the polyline with uniform density per unit length
    w = seg / seg.sum(axis=1, keepdims=True)
    return np.einsum("nk,nkc->nc", w, mid)


def _parse_modes(modes: Any, n_modes: Any, n_angles: int, shape: str, where: str):
    """``None``, ``"pca"`` and how many modes, or the given (m, K-1) matrix cut to ``n_modes`` rows."""
    if n_modes is not None:
        if isinstance(n_modes, (bool, np.bool_)) or not isinstance(n_modes, (int, np.integer)) \
                or n_modes < 1:
            raise MidlineError(f"{where}: n_modes must be a positive integer or None, got {n_modes!r}")
        n_modes = int(n_modes)
    if modes is None:
        if n_modes is not None:
            raise MidlineError(
                f"{where}: n_modes={n_modes} is given but modes=None; pass modes='pca' or a mode "
                f"matrix (e.g. read_modes(...)) to project the tangent angles on modes"
            )
        return None, None
    if shape != "tangent":
        raise MidlineError(
            f"{where}: modes project the tangent angles, but shape={shape!r}; leave shape at "
            f"'tangent' when passing modes"
        )
    if isinstance(modes, str):
        if modes != "pca":
            raise MidlineError(
                f"{where}: modes must be None, 'pca' or an array (m, K-1), got {modes!r}"
            )
        n = min(STEPHENS_N_MODES, n_angles) if n_modes is None else n_modes
        if n > n_angles:
            raise MidlineError(
                f"{where}: n_modes={n} principal modes asked for, but there are only "
                f"{n_angles} tangent angles (K-1); pass n_modes <= {n_angles}"
            )
        return "pca", n
    E = _real_array(modes, "modes", where)
    if E.ndim != 2 or E.shape[1] != n_angles:
        hint = ("; it looks transposed: pass modes.T" if E.ndim == 2 and E.shape[0] == n_angles
                else "")
        raise MidlineError(
            f"{where}: modes must have shape (m, K-1) = (m, {n_angles}), one mode of the "
            f"{n_angles} tangent angles per row, got shape {E.shape}{hint}"
        )
    if not np.isfinite(E).all():
        raise MidlineError(f"{where}: modes has NaN or infinite entries; pass a finite mode matrix")
    norms = np.sqrt(np.sum((E / max(1.0, float(np.abs(E).max()))) ** 2, axis=1)) * max(1.0, float(np.abs(E).max()))
    odd = np.flatnonzero((norms < MODE_NORM_RANGE[0]) | (norms > MODE_NORM_RANGE[1]))
    if odd.size:  # the amplitudes scale as 1 / norm: x 1e300 gave amplitudes of 1e-300 ("does not oscillate")
        raise MidlineError(f"{where}: mode {int(odd[0]) + 1} has norm {norms[odd[0]]:.3g}, outside "
                           f"{MODE_NORM_RANGE[0]:g}..{MODE_NORM_RANGE[1]:g} (eigenworms and principal modes have "
                           "norm 1); the mode file is in absurd units: divide each mode by its norm")
    if n_modes is not None:
        if n_modes > E.shape[0]:
            raise MidlineError(
                f"{where}: n_modes={n_modes} but the mode matrix has only {E.shape[0]} modes"
            )
        E = E[:n_modes]
    if E.shape[0] == 0 or np.linalg.matrix_rank(E) < E.shape[0]:
        raise MidlineError(
            f"{where}: the {E.shape[0]} modes are linearly dependent (rank "
            f"{np.linalg.matrix_rank(E) if E.size else 0}); pass independent modes"
        )
    return "given", E


def _principal_modes(x: np.ndarray, n: int, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The ``n`` leading principal axes (n, K-1) of the rows of ``x`` and their variance fractions."""
    if x.shape[0] < 2:
        raise MidlineError(
            f"{where}: modes='pca' needs at least 2 valid frames, got {x.shape[0]}; pass a mode "
            f"matrix instead (e.g. eigenworms from read_modes)"
        )
    c = x - x.mean(axis=0)
    cov = c.T @ c / (x.shape[0] - 1)
    w, v = np.linalg.eigh(cov)
    order = np.argsort(w)[::-1]
    w, v = np.maximum(w[order], 0.0), v[:, order]
    total = w.sum()
    E = v[:, :n].T.copy()
    # deterministic signs: the largest-magnitude entry of each mode is positive
    big = np.argmax(np.abs(E), axis=1)
    E *= np.sign(E[np.arange(n), big])[:, None]
    frac = w[:n] / total if total > 0 else np.full(n, np.nan)
    return E, frac




def _check_length_scale(length_scale: Any, where: str) -> None:
    if isinstance(length_scale, str):
        if length_scale != "body":
            raise MidlineError(
                f"{where}: length_scale must be 'body', a positive number or None, got "
                f"{length_scale!r}"
            )
    elif length_scale is not None:
        if isinstance(length_scale, (bool, np.bool_)) or not isinstance(
                length_scale, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(length_scale) and length_scale > 0):
            raise MidlineError(
                f"{where}: length_scale must be 'body', a positive finite number or None, got "
                f"{length_scale!r}"
            )


def _frame_geometry(p: np.ndarray, h_spec) -> tuple[np.ndarray, ...]:
    """``valid`` (T,) and, for the valid frames, points, segment lengths, unwrapped angles and headings."""
    finite = np.isfinite(p).all(axis=(1, 2))
    q = p[finite]
    d = np.diff(q, axis=1)
    seg = np.hypot(d[..., 0], d[..., 1])
    ok = (seg > _DEGENERATE_RTOL * seg.mean(axis=1, keepdims=True)).all(axis=1) & (seg.sum(axis=1) > 0)
    unit = d / np.where(seg > 0, seg, 1.0)[..., None]
    phi = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    h, defined = _heading_angle(h_spec, q, phi, unit)
    ok &= defined
    valid = np.zeros(p.shape[0], dtype=bool)
    valid[np.flatnonzero(finite)[ok]] = True
    return valid, q[ok], seg[ok], phi[ok], h[ok]


def _shape_variables(phi: np.ndarray, tangent: np.ndarray, shape: str, mode_kind, mode_arg, where: str):
    """Shape values of the valid frames, their names and kind, and the modes and variance fractions."""
    n_seg, n_valid = phi.shape[1], phi.shape[0]
    if mode_kind is None:
        if shape == "tangent":
            return tangent, tuple(f"tangent_{i}" for i in range(n_seg)), shape, None, None
        return np.diff(phi, axis=1), tuple(f"joint_{i}" for i in range(n_seg - 1)), shape, None, None
    rel = phi - phi.mean(axis=1, keepdims=True)  # Stephens et al. 2008: relative to the mean angle
    if mode_kind == "pca":
        E, frac = _principal_modes(rel, mode_arg, where)
        r_valid = rel @ E.T  # orthonormal rows: the least-squares projection
    else:
        E = mode_arg
        r_valid = np.linalg.lstsq(E.T, rel.T, rcond=None)[0].T if n_valid else \
            np.zeros((0, E.shape[0]))
        if n_valid >= 2:
            total = rel.var(axis=0, ddof=1).sum()
            frac = r_valid.var(axis=0, ddof=1) / total if total > 0 else \
                np.full(E.shape[0], np.nan)
        else:
            frac = np.full(E.shape[0], np.nan)
    return r_valid, tuple(f"mode_{i + 1}" for i in range(E.shape[0])), "modes", E, frac


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _full(valid: np.ndarray, values: np.ndarray, lead: tuple) -> np.ndarray:
    """``values`` of the valid frames spread over all frames (NaN elsewhere), reshaped to ``lead``, read-only."""
    out = np.full((valid.shape[0],) + values.shape[1:], np.nan)
    out[valid] = values
    return _frozen(out.reshape(lead + values.shape[1:]))


def points_to_pose_shape(points: Any, *, origin: Any = "centroid", heading: Any = "mean_tangent",
                         shape: str = "tangent", modes: Any = None, n_modes: int | None = None,
                         length_scale: Any = "body", toward: str = "last") -> MidlinePoses:
    """Body poses ``g`` (T, 3) and shape variables ``r`` (T, n) of midlines ``points`` (T, K, 2).

    Points are ordered along the body (point 0 first, e.g. the head of a
    head-first skeleton); segment ``i`` joins point ``i`` to point ``i+1``
    and has the tangent angle ``phi_i``, unwrapped along the body. Any
    leading axes are accepted in place of ``T`` (``(K, 2)`` is one frame).
    Every frame is computed at once. The module docstring describes each
    option's choices in full.

    Parameters
    ----------
    points : array (T, K, 2)
        Coordinates, any unit; K >= :data:`MIN_POINTS`. A frame with a NaN
        is invalid and gives NaN (see ``valid``); inf is refused.
    origin : str, int or tuple
        The body frame's position: ``"centroid"`` (default), ``"mean"``,
        a point index or ``("point", i)``, ``("segment", i)``, ``"middle"``.
    heading : str or tuple
        The body frame's direction: ``"mean_tangent"`` (default),
        ``"mean_angle"``, ``("segment", i)``, ``("segments", i, j)``,
        ``("points", i, j)``, ``"middle"``.
    shape : {"tangent", "joint"}
        Tangent angles relative to the heading (K-1), or relative angles of
        successive segments (K-2, the N-link swimmer's joint angles).
    modes : None, "pca" or array (m, K-1)
        Replace the shape by the amplitudes of the tangent angles (relative
        to their mean along the body) on modes, e.g. eigenworms.
    n_modes : int, optional
        How many modes (``"pca"``: default :data:`STEPHENS_N_MODES`).
    length_scale : "body", float or None
        What positions are divided by (default: the median body length).
    toward : {"last", "first"}
        Which way along the chain the body x axis points (default
        ``"last"``; ``"first"`` adds pi to ``theta``).

    Returns
    -------
    MidlinePoses
        ``g``, ``r``, ``valid``, the shape names, the length scale used, the
        body lengths, the tangent angles and, with ``modes``, the mode matrix
        and the explained variance fractions.

    Raises
    ------
    MidlineError
        For points of the wrong shape or type, too few points, infinite
        values, unknown options, a mode matrix of the wrong shape, or when
        ``"body"`` scaling or ``"pca"`` need valid frames and there are none.

    Notes
    -----
    The N-link swimmer (:class:`geogait.systems.PurcellSwimmer`, DESIGN.md
    §2) in its own frame: pass its N+1 link end points (link 0's tail first)
    with ``origin="middle", heading="middle", shape="joint",
    length_scale=None`` (or the default ``"body"`` for the default total
    length 1). ``g`` and ``r`` then equal the simulator's pose (``theta``
    modulo 2 pi) and joint angles, for odd and even N.
    The invariances (rigid motions, scaling, reversed point order) are in
    the module docstring.
    """
    where = "points_to_pose_shape"
    p = _as_points(points, where)
    lead, K = p.shape[:-2], p.shape[-2]
    p = p.reshape((-1, K, 2))
    o_spec = _parse_origin(origin, K, where)
    h_spec = _parse_heading(heading, K, where)
    if shape not in ("tangent", "joint"):
        raise MidlineError(f"{where}: shape must be 'tangent' or 'joint', got {shape!r}")
    if toward not in ("last", "first"):
        raise MidlineError(f"{where}: toward must be 'last' or 'first', got {toward!r}")
    mode_kind, mode_arg = _parse_modes(modes, n_modes, K - 1, shape, where)
    _check_length_scale(length_scale, where)

    valid, q, seg, phi, h = _frame_geometry(p, h_spec)
    body = seg.sum(axis=1)
    if length_scale == "body":
        if not valid.any():
            raise MidlineError(
                f"{where}: length_scale='body' needs at least one valid frame, but all "
                f"{p.shape[0]} frames have NaN points or no defined heading; pass length_scale=<a "
                f"number> or None"
            )
        scale = float(np.median(body))
    else:
        scale = 1.0 if length_scale is None else float(length_scale)

    xy = _origin_point(o_spec, q, seg) / scale
    theta = _wrap(h + (math.pi if toward == "first" else 0.0))
    tangent = phi - h[:, None]
    r_valid, names, kind, E, frac = _shape_variables(phi, tangent, shape, mode_kind, mode_arg, where)
    return MidlinePoses(
        g=_full(valid, np.column_stack([xy, theta]), lead), r=_full(valid, r_valid, lead),
        valid=_frozen(valid.reshape(lead)), shape_names=names, shape_kind=kind,
        length_scale=scale, body_length=_full(valid, body, lead), tangent=_full(valid, tangent, lead),
        modes=None if E is None else _frozen(np.array(E, dtype=float)),
        explained_variance=None if frac is None else _frozen(np.asarray(frac, dtype=float)),
    )
