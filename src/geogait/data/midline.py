"""Body pose and shape variables from midlines (K points per frame), and readers for midline files.

A tracked animal (a nematode's skeleton, a fish's or a snake's midline), a
motion-capture rig with markers along a robot, or a simulated chain gives,
at every frame, K points ordered along the body: ``points`` of shape
``(T, K, 2)`` (time first, DESIGN.md §2). Geometric mechanics needs a body
pose ``g = (x, y, theta)`` (T, 3) on SE(2) and shape variables ``r`` (T, n).
:func:`points_to_pose_shape` computes both; :func:`read_points` and
:func:`read_modes` read the points and mode matrices from CSV, npz/npy and
MATLAB v5 files.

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

Files are data, never code: npz/npy files are read with
``allow_pickle=False`` and MATLAB files with :func:`scipy.io.loadmat`
(MATLAB v5/v6/v7 files; v7.3 files are HDF5 and are refused with a hint).
Reads are bounded: before a file is loaded, the sizes it declares are
checked by :func:`geogait.data.fileio.check_numpy_file` or
:func:`geogait.data.fileio.check_matlab` (CSV: :func:`geogait.data.fileio.check_text_file`)
against the read limit (256 MiB of data per file, environment variable
``GEOGAIT_MAX_READ_MB``), so a decompression bomb is refused, not loaded.
"""

from __future__ import annotations

import math
import os
import re
import zipfile
import zlib
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from geogait.errors import InputError
from geogait.data.fileio import check_matlab, check_numpy_file, check_text_file

__all__ = [
    "MidlineError",
    "MidlinePoses",
    "PointRecord",
    "points_to_pose_shape",
    "tangent_angles",
    "read_points",
    "read_modes",
    "MIN_POINTS",
    "STEPHENS_N_MODES",
    "WT2_SKELETON",
    "WT2_FPS",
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
#: Where a Worm Tracker 2 features file (Yemini et al. 2013, Nature Methods 10:877; the MRC LMB
#: single-worm database) keeps the skeleton: a struct with fields x and y of shape (49, T),
#: microns, head first.
WT2_SKELETON = "worm.posture.skeleton"
#: Where a WT2 features file keeps the video frame rate (frames per second).
WT2_FPS = "info.video.resolution.fps"
#: Other places a frame rate may be stored (top-level scalars), tried after :data:`WT2_FPS`.
_FPS_NAMES = ("fps", "frame_rate", "framerate")
#: Names of a time column / key / variable found without being asked for.
_TIME_NAMES = ("t", "time")
#: A segment shorter than this fraction of its frame's mean segment length has no direction,
#: and a mean tangent (mean of unit vectors) shorter than this has none either: such frames
#: are invalid. (Relative rounding of a coordinate difference is ~1e-16; 1e-12 leaves room.)
_DEGENERATE_RTOL = 1e-12
#: First bytes of a zip archive (npz) and of a .npy array.
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"
#: First bytes of a MATLAB v7.3 file (HDF5 container; the 128-byte text header comes first).
_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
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


@dataclass(frozen=True)
class PointRecord:
    """Midline points read from a file by :func:`read_points`.

    Attributes
    ----------
    points : (T, K, 2) array
        ``(x, y)`` of the K points of each frame, in the file's units, in the
        file's order (e.g. head first); NaN for missing frames.
    t : (T,) array or None
        Time stamps in seconds when the file has them.
    fps : float or None
        Frame rate in frames per second when the file states it.
    source : str
        The file and the variable / columns read (for messages and records).
    """

    points: np.ndarray
    t: np.ndarray | None
    fps: float | None
    source: str

    def times(self) -> np.ndarray:
        """Time stamps (T,) in seconds: :attr:`t`, else ``arange(T) / fps``; raises if neither is known."""
        if self.t is not None:
            return self.t
        if self.fps is not None:
            return np.arange(self.points.shape[0]) / self.fps
        raise MidlineError(
            f"{self.source}: the file has neither time stamps nor a frame rate; build the times "
            f"yourself, e.g. numpy.arange(T) / fps with the recording's frame rate"
        )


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


def points_to_pose_shape(points: Any, *, origin: Any = "centroid", heading: Any = "mean_tangent",
                         shape: str = "tangent", modes: Any = None, n_modes: int | None = None,
                         length_scale: Any = "body", toward: str = "last") -> MidlinePoses:
    """Body poses ``g`` (T, 3) and shape variables ``r`` (T, n) of midlines ``points`` (T, K, 2).

    Points are ordered along the body (point 0 first, e.g. the head of a
    head-first skeleton); segment ``i`` joins point ``i`` to point ``i+1``
    and has the tangent angle ``phi_i``, unwrapped along the body. Any
    leading axes are accepted in place of ``T`` (``(K, 2)`` is one frame).
    Every frame is computed at once.

    Parameters
    ----------
    points : array (T, K, 2)
        Coordinates, any unit; K >= :data:`MIN_POINTS`. A frame with a NaN
        is invalid and gives NaN (see ``valid``); inf is refused.
    origin : str, int or tuple
        The body frame's position.
        ``"centroid"`` (default): the centre of mass of the polyline with
        uniform density per unit length, ``sum_i l_i m_i / sum_i l_i`` over
        segment lengths ``l_i`` and midpoints ``m_i``; unlike the plain mean
        of the points, it does not depend on how densely a part of the body
        is sampled (and for equally spaced points it gives the two end
        points half weight). ``"mean"``: the mean of the K points. An integer
        ``i`` or ``("point", i)``: point ``i`` (negative counts from the end).
        ``("segment", i)``: the midpoint of segment ``i``. ``"middle"``: the
        N-link swimmer's reference point (midpoint of the middle segment
        when K-1 is odd, the middle point when K-1 is even).
    heading : str or tuple
        The body frame's direction.
        ``"mean_tangent"`` (default): the circular mean of the segment
        directions (direction of the mean of their unit vectors; for equally
        spaced points this is the direction from the first to the last
        point); a frame where it has no direction (a closed ring) is invalid.
        ``"mean_angle"``: the arithmetic mean of the unwrapped tangent angles,
        the rotation Stephens et al. (2008) remove from a worm's posture;
        defined even for a coiled body, and with it the ``"tangent"`` shape
        has zero mean along the body. ``("segment", i)``: the direction of
        segment ``i``. ``("segments", i, j)``: the mean unwrapped angle of
        segments ``i..j`` (inclusive). ``("points", i, j)``: the direction
        from point ``i`` to point ``j`` (e.g. ``("points", -1, 0)``, tail to
        head). ``"middle"``: the N-link swimmer's direction (the middle
        segment when K-1 is odd, the mean angle of the two segments beside
        the middle point when K-1 is even).
    shape : {"tangent", "joint"}
        ``"tangent"``: the K-1 tangent angles relative to the heading,
        ``phi_i - heading`` (radians, no 2 pi jumps along the body).
        ``"joint"``: the K-2 relative angles ``phi_{i+1} - phi_i`` between
        successive segments (the N-link swimmer's joint angles).
    modes : None, "pca" or array (m, K-1)
        Replace the shape by the amplitudes of the tangent angles on modes.
        The angles are first taken relative to their mean along the body,
        ``phi_i - mean(phi)`` (the eigenworm convention of Stephens et al.
        2008, so the amplitudes do not depend on ``heading``), then projected
        by least squares on the rows of the mode matrix, which for
        orthonormal modes (eigenworms) is the dot product with each mode.
        ``"pca"``: the record's own principal modes, the leading eigenvectors
        of the covariance over the valid frames of those angles (signs fixed
        so that each mode's largest entry is positive); the amplitudes are
        projections of the angles themselves (not of their deviation from
        the time mean), exactly as for a given matrix, so that passing
        ``result.modes`` back reproduces ``result.r``.
    n_modes : int, optional
        How many modes: for ``"pca"`` default :data:`STEPHENS_N_MODES` (4,
        or K-1 if fewer); for a matrix, its first ``n_modes`` rows (default
        all).
    length_scale : "body", float or None
        Positions ``x, y`` are divided by it. ``"body"`` (default): the
        median over the valid frames of the midline length (sum of segment
        lengths), so positions are in body lengths; a positive number: that
        length, in the units of ``points``; ``None``: no scaling (1.0).
    toward : {"last", "first"}
        Which way along the chain the body x axis points: toward the last
        point (default; the direction of increasing point index, as in the
        N-link swimmer), or toward the first (``theta + pi``: for a
        head-first skeleton the x axis then points to the head, so forward
        crawling has positive forward velocity). The shape does not depend
        on it: tangent angles are always relative to the chain-direction
        heading.

    Returns
    -------
    MidlinePoses
        ``g``, ``r``, ``valid``, the shape names, the length scale used, the
        body lengths, the tangent angles and, with ``modes``, the mode matrix
        and the explained variance fractions.

    Notes
    -----
    The N-link swimmer (:class:`geogait.systems.PurcellSwimmer`, DESIGN.md
    §2) in its own frame: pass its N+1 link end points (link 0's tail first)
    with ``origin="middle", heading="middle", shape="joint",
    length_scale=None`` (or the default ``"body"`` for the default total
    length 1). ``g`` and ``r`` then equal the simulator's pose (``theta``
    modulo 2 pi) and joint angles, for odd and even N.

    Invariances: moving every frame by a rigid motion ``h`` turns ``g`` into
    ``h g`` (with ``h``'s translation divided by the length scale) and leaves
    ``r`` unchanged; scaling all points by ``c`` scales the positions by
    ``c`` over the length scale (``"body"``: not at all) and leaves ``r``
    unchanged; reversing the point order (tail first) turns ``theta`` by pi
    and keeps the position for the symmetric choices (origins
    ``"centroid"``, ``"mean"``, ``"middle"``; headings ``"mean_tangent"``,
    ``"mean_angle"``, ``"middle"``), reverses the order of the tangent
    angles and reverses and negates the joint angles.

    Raises
    ------
    MidlineError
        For points of the wrong shape or type, too few points, infinite
        values, unknown options, a mode matrix of the wrong shape, or when
        ``"body"`` scaling or ``"pca"`` need valid frames and there are none.
    """
    where = "points_to_pose_shape"
    p = _as_points(points, where)
    lead, K = p.shape[:-2], p.shape[-2]
    p = p.reshape((-1, K, 2))
    n_seg = K - 1
    o_spec = _parse_origin(origin, K, where)
    h_spec = _parse_heading(heading, K, where)
    if shape not in ("tangent", "joint"):
        raise MidlineError(f"{where}: shape must be 'tangent' or 'joint', got {shape!r}")
    if toward not in ("last", "first"):
        raise MidlineError(f"{where}: toward must be 'last' or 'first', got {toward!r}")
    mode_kind, mode_arg = _parse_modes(modes, n_modes, n_seg, shape, where)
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

    # geometry of the frames whose points are all finite
    finite = np.isfinite(p).all(axis=(1, 2))
    q = p[finite]
    d = np.diff(q, axis=1)
    seg = np.hypot(d[..., 0], d[..., 1])
    ok = (seg > _DEGENERATE_RTOL * seg.mean(axis=1, keepdims=True)).all(axis=1) & (seg.sum(axis=1) > 0)
    unit = d / np.where(seg > 0, seg, 1.0)[..., None]
    phi = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    h, defined = _heading_angle(h_spec, q, phi, unit)
    ok &= defined
    q, seg, phi, h = q[ok], seg[ok], phi[ok], h[ok]
    valid = np.zeros(p.shape[0], dtype=bool)
    valid[np.flatnonzero(finite)[ok]] = True
    n_valid = int(valid.sum())

    body = seg.sum(axis=1)
    if length_scale == "body":
        if n_valid == 0:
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

    E = frac = None
    if mode_kind is None:
        if shape == "tangent":
            r_valid = tangent
            names = tuple(f"tangent_{i}" for i in range(n_seg))
        else:
            r_valid = np.diff(phi, axis=1)
            names = tuple(f"joint_{i}" for i in range(n_seg - 1))
        kind = shape
    else:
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
        names = tuple(f"mode_{i + 1}" for i in range(E.shape[0]))
        kind = "modes"

    T = p.shape[0]
    g = np.full((T, 3), np.nan)
    g[valid, :2] = xy
    g[valid, 2] = theta
    r = np.full((T, r_valid.shape[1]), np.nan)
    r[valid] = r_valid
    tang = np.full((T, n_seg), np.nan)
    tang[valid] = tangent
    length = np.full(T, np.nan)
    length[valid] = body

    def _frozen(a: np.ndarray) -> np.ndarray:
        a.flags.writeable = False
        return a

    return MidlinePoses(
        g=_frozen(g.reshape(lead + (3,))), r=_frozen(r.reshape(lead + (r.shape[1],))),
        valid=_frozen(valid.reshape(lead)), shape_names=names, shape_kind=kind,
        length_scale=scale, body_length=_frozen(length.reshape(lead)),
        tangent=_frozen(tang.reshape(lead + (n_seg,))),
        modes=None if E is None else _frozen(np.array(E, dtype=float)),
        explained_variance=None if frac is None else _frozen(np.asarray(frac, dtype=float)),
    )


# --------------------------------------------------------------------------
# readers
# --------------------------------------------------------------------------

_FORMATS = {".csv": "csv", ".txt": "csv", ".npz": "npz", ".npy": "npy", ".mat": "mat"}


def _format(path: str, fmt: str | None, where: str, allowed: Sequence[str]) -> str:
    if fmt is None:
        suffix = os.path.splitext(path)[1].lower()
        fmt = _FORMATS.get(suffix)
        if fmt is None or fmt not in allowed:
            raise MidlineError(
                f"{where}: cannot tell the format from the suffix {suffix!r}; pass fmt= one of "
                f"{list(allowed)}"
            )
        return fmt
    if fmt not in allowed:
        raise MidlineError(f"{where}: fmt must be one of {list(allowed)}, got {fmt!r}")
    return fmt


def _short(value: Any, limit: int = 120) -> str:
    text = str(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _shown(names: Sequence[str], limit: int = 30) -> list[str]:
    names = list(names)
    return names[:limit] + (["..."] if len(names) > limit else [])


def _orient(x: np.ndarray, layout: str | None, what: str, where: str) -> np.ndarray:
    """A 2-D array of coordinates as (T, K): ``layout`` "TK" / "KT", or None: the longer axis is time."""
    if x.ndim == 1:  # one frame (MATLAB files squeeze a single column)
        return x[None, :]
    if x.ndim != 2:
        raise MidlineError(
            f"{where}: {what} must be a 2-D array (frames x points), got shape {x.shape}"
        )
    if layout == "TK":
        return x
    if layout == "KT":
        return x.T
    if x.shape[0] == x.shape[1]:
        raise MidlineError(
            f"{where}: {what} has shape {x.shape}, as many frames as points, so the layout "
            f"cannot be told; pass layout='KT' (points x frames, as MATLAB trackers store it) "
            f"or layout='TK' (frames x points)"
        )
    # records have more frames than points along the body (WT2: 49 points, thousands of frames)
    return x.T if x.shape[0] < x.shape[1] else x


def _check_layout(layout: Any, where: str) -> None:
    if layout not in (None, "TK", "KT"):
        raise MidlineError(
            f"{where}: layout must be None (automatic: the longer axis is time), 'TK' (frames x "
            f"points) or 'KT' (points x frames), got {layout!r}"
        )


def _coords(x: Any, y: Any, layout: str | None, names: tuple[str, str], where: str) -> np.ndarray:
    """Points (T, K, 2) from coordinate arrays ``x`` and ``y`` of the same shape."""
    xa = _real_array(x, names[0], where)
    ya = _real_array(y, names[1], where)
    if xa.shape != ya.shape:
        raise MidlineError(
            f"{where}: {names[0]} and {names[1]} must have the same shape, got {xa.shape} and "
            f"{ya.shape}"
        )
    pts = np.stack([_orient(xa, layout, names[0], where), _orient(ya, layout, names[1], where)],
                   axis=-1)
    return _as_points(pts, where)


def _points_array(a: Any, layout: str | None, name: str, where: str) -> np.ndarray:
    """Points (T, K, 2) from a stored 3-D array (T, K, 2) (or (K, T, 2) with layout='KT')."""
    arr = _real_array(a, name, where)
    if arr.ndim != 3 or arr.shape[-1] != 2:
        raise MidlineError(
            f"{where}: {name} must have shape (T, K, 2) (frames, points, x and y), got shape "
            f"{arr.shape}; store the points as (T, K, 2), or store x and y arrays"
        )
    if layout == "KT":
        arr = arr.transpose(1, 0, 2)
    return _as_points(arr, where)


def _check_times(t: Any, T: int, name: str, where: str) -> np.ndarray:
    ta = _real_array(t, name, where)
    if ta.size == T and sum(n > 1 for n in ta.shape) <= 1:  # (T,), (T, 1) or (1, T)
        ta = ta.reshape(-1)
    if ta.shape != (T,):
        raise MidlineError(
            f"{where}: the time stamps {name!r} must have one value per frame ({T}), got shape "
            f"{np.shape(t)}"
        )
    if not np.isfinite(ta).all():
        k = int(np.flatnonzero(~np.isfinite(ta))[0])
        raise MidlineError(
            f"{where}: the time stamps {name!r} are not finite at frame {k} ({ta[k]!r}); every "
            f"frame needs a time, even a missing one"
        )
    bad = np.flatnonzero(~(np.diff(ta) > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise MidlineError(
            f"{where}: the time stamps {name!r} are not strictly increasing at frame {k} "
            f"({ta[k - 1]!r} then {ta[k]!r}); sort the frames by time"
        )
    return ta


def _check_fps(value: Any, name: str, where: str) -> float:
    a = np.asarray(value)
    if a.size != 1 or a.dtype.kind not in "iuf" or not (np.isfinite(a).all() and float(a.reshape(-1)[0]) > 0):
        raise MidlineError(
            f"{where}: the frame rate {name!r} must be one positive finite number, got "
            f"{_short(repr(value), 60)}"
        )
    return float(a.reshape(-1)[0])


def read_points(path: str | os.PathLike, *, fmt: str | None = None, variable: str | None = None,
                x: str = "x", y: str = "y", time: str | None = None,
                layout: str | None = None, delimiter: str = ",") -> PointRecord:
    """Read midline points (T, K, 2) from a CSV, npz, npy or MATLAB v5 file.

    Parameters
    ----------
    path : path-like
    fmt : {"csv", "npz", "npy", "mat"}, optional
        Default from the suffix (``.csv``/``.txt``, ``.npz``, ``.npy``, ``.mat``).
    variable : str, optional
        npz: the key of a (T, K, 2) array (default ``"points"`` if present,
        else the ``x`` and ``y`` keys, else the file's only 3-D array).
        mat: a dotted path to a struct with fields ``x`` and ``y``, or to a
        (T, K, 2) array (default :data:`WT2_SKELETON` if present, else the
        file's only top-level struct with ``x`` and ``y`` fields or only 3-D
        array). Not used for CSV and npy.
    x, y : str
        CSV: the column prefixes (columns ``x0 .. x{K-1}`` and ``y0 ..
        y{K-1}``; ``x_0`` and numbering from 1 are accepted; case is
        ignored). npz: the keys, mat: the struct fields of the coordinate
        arrays.
    time : str, optional
        The time column (CSV), key (npz) or variable (mat) in seconds.
        Default: a column / key / top-level variable named ``t`` or ``time``
        if there is one; none otherwise.
    layout : {None, "TK", "KT"}
        Layout of 2-D coordinate arrays (npz, mat): frames x points or
        points x frames. ``None``: the longer axis is time (a record has
        more frames than points; equal sizes must be told). For 3-D arrays,
        ``"KT"`` means (K, T, 2) instead of (T, K, 2).
    delimiter : str
        CSV field delimiter.

    Returns
    -------
    PointRecord
        ``points`` (T, K, 2) in the file's units and order, ``t`` when the
        file has time stamps, ``fps`` when it states a frame rate (npz: a
        ``fps`` key; mat: :data:`WT2_FPS` in a WT2 features file, or a
        top-level ``fps`` / ``frame_rate``), and ``source``.

    CSV cells that are empty or ``nan`` (any case) are missing values: the
    frame is then invalid for :func:`points_to_pose_shape`. Raises
    :class:`MidlineError` for a missing variable, key or column (listing
    what the file has), coordinates of the wrong shape or not numeric, too
    few points, bad time stamps or frame rate, and files that are not what
    their format says (pickles are never loaded), and for files that
    declare or decompress to more data than the read limit
    (:func:`geogait.data.fileio.max_read_bytes`, environment variable
    ``GEOGAIT_MAX_READ_MB``; CSV files larger than it). ``OSError`` (a
    missing file) propagates.
    """
    path = os.fspath(path)
    where = f"read_points({path!r})"
    f = _format(path, fmt, where, ("csv", "npz", "npy", "mat"))
    _check_layout(layout, where)
    for name, value in (("x", x), ("y", y)):
        if not isinstance(value, str) or not value:
            raise MidlineError(f"{where}: {name} must be a non-empty string, got {value!r}")
    if time is not None and (not isinstance(time, str) or not time):
        raise MidlineError(f"{where}: time must be a column/key name or None, got {time!r}")
    if f == "csv":
        return _read_points_csv(path, x, y, time, delimiter, where)
    if f in ("npz", "npy"):
        return _read_points_npz(path, variable, x, y, time, layout, where)
    return _read_points_mat(path, variable, x, y, time, layout, where)


# ---- CSV ----

def _csv_float(cells: np.ndarray, header: list[str], cols: list[int], lines: list[int],
               where: str) -> np.ndarray:
    """Text cells (T, C) as floats; empty and 'nan' cells are NaN; errors name the line and column."""
    stripped = np.char.strip(cells.astype(str))
    blank = stripped == ""
    filled = np.where(blank, "nan", stripped)
    try:
        vals = filled.astype(float)
    except ValueError:
        vals = None
    if vals is None:  # find the offending cell (error path only)
        for (i, j), text in np.ndenumerate(filled):
            try:
                float(text)
            except ValueError:
                raise MidlineError(
                    f"{where}: line {lines[i]}, column {cols[j] + 1} ({header[cols[j]]!r}): "
                    f"{_short(repr(str(text)), 60)} is not a number; write numbers (empty or "
                    f"nan for a missing value)"
                ) from None
    if np.isinf(vals).any():
        i, j = (int(k) for k in np.argwhere(np.isinf(vals))[0])
        raise MidlineError(
            f"{where}: line {lines[i]}, column {cols[j] + 1} ({header[cols[j]]!r}): infinite "
            f"value; mark missing values with nan or an empty cell"
        )
    return vals


def _numbered_columns(header: list[str], prefix: str, where: str) -> list[int]:
    """Column indices of ``prefix0 .. prefix{K-1}`` (or ``prefix_0``, or numbered from 1), in order."""
    pattern = re.compile(re.escape(prefix.casefold()) + r"_?(\d+)$")
    found: dict[int, int] = {}
    for j, name in enumerate(header):
        m = pattern.match(name.strip().casefold())
        if m:
            k = int(m.group(1))
            if k in found:
                raise MidlineError(
                    f"{where}: columns {header[found[k]]!r} and {name!r} both number point {k} "
                    f"of {prefix!r}; rename one"
                )
            found[k] = j
    if not found:
        raise MidlineError(
            f"{where}: no columns {prefix}0, {prefix}1, ... found; the header has "
            f"{_shown(header)}; pass x= and y= with the column prefixes"
        )
    numbers = sorted(found)
    start = numbers[0]
    if start not in (0, 1) or numbers != list(range(start, start + len(numbers))):
        raise MidlineError(
            f"{where}: the {prefix!r} columns are numbered {numbers[:10]}"
            f"{'...' if len(numbers) > 10 else ''}; they must run without gaps from 0 (or 1)"
        )
    return [found[k] for k in numbers]


def _read_points_csv(path: str, x: str, y: str, time: str | None, delimiter: str,
                     where: str) -> PointRecord:
    from geogait.data.trajectory import TrajectoryError, _read_csv  # bounded, line-by-line CSV reading

    try:
        header, rows, lines = _read_csv(path, delimiter, where)
    except TrajectoryError as exc:
        raise MidlineError(str(exc)) from None
    if header is None:
        raise MidlineError(
            f"{where}: the file is empty; expected a header line such as "
            f"t,{x}0,...,{x}{{K-1}},{y}0,...,{y}{{K-1}}"
        )
    if x.casefold() == y.casefold():
        raise MidlineError(f"{where}: x and y name the same columns ({x!r}); pass different prefixes")
    xc = _numbered_columns(header, x, where)
    yc = _numbered_columns(header, y, where)
    if len(xc) != len(yc):
        raise MidlineError(
            f"{where}: {len(xc)} {x!r} columns but {len(yc)} {y!r} columns; every point needs "
            f"both coordinates"
        )
    if not rows:
        raise MidlineError(f"{where}: the file has a header but no data lines")
    cells = np.array(rows, dtype=object)
    xy = _csv_float(cells[:, xc + yc], header, xc + yc, lines, where)
    K = len(xc)
    pts = _as_points(np.stack([xy[:, :K], xy[:, K:]], axis=-1), where)
    keys = {name.strip().casefold(): j for j, name in enumerate(header)}
    t = None
    if time is not None:
        if time.casefold() not in keys:
            raise MidlineError(
                f"{where}: no time column {time!r}; the header has {_shown(header)}; pass "
                f"time=None to read no times"
            )
        tcol = keys[time.casefold()]
    else:
        tcol = next((keys[n] for n in _TIME_NAMES if n in keys), None)
    if tcol is not None:
        tv = _csv_float(cells[:, [tcol]], header, [tcol], lines, where)[:, 0]
        t = _check_times(tv, pts.shape[0], header[tcol], where)
    return PointRecord(points=pts, t=t, fps=None,
                       source=f"{path} (columns {header[xc[0]]}.., {header[yc[0]]}..)")


# ---- npz / npy ----

def _read_points_npz(path: str, variable: str | None, x: str, y: str, time: str | None,
                     layout: str | None, where: str) -> PointRecord:
    with open(path, "rb") as fh:
        head = fh.read(8)
    if not (head.startswith(_ZIP_MAGIC) or head.startswith(_NPY_MAGIC)):
        what = "empty" if not head else f"starts with {head!r}"
        raise MidlineError(
            f"{where}: not an .npz or .npy file (the file is {what}); save the points with "
            f"numpy.savez(path, points=points) (pickled data is never loaded)"
        )
    check_numpy_file(path, where=where, error=MidlineError)  # declared sizes, before decompressing
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, EOFError, OSError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
        raise MidlineError(
            f"{where}: cannot read the file as npz/npy ({_short(exc)}); geogait never unpickles "
            f"data: save plain numeric arrays with numpy.savez"
        ) from None
    if isinstance(data, np.ndarray):  # .npy: one (T, K, 2) array
        if variable is not None:
            raise MidlineError(f"{where}: a .npy file holds one array; do not pass variable=")
        return PointRecord(points=_points_array(data, layout, "the array", where), t=None,
                           fps=None, source=path)
    with data:
        files = list(data.files)

        def member(key: str) -> np.ndarray:
            try:
                return data[key]
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
                raise MidlineError(
                    f"{where}: the array {key!r} cannot be read ({_short(exc)}); it needs pickle "
                    f"or the file is corrupt: store plain numeric arrays"
                ) from None

        if variable is not None:
            if variable not in files:
                raise MidlineError(
                    f"{where}: no array {variable!r}; the file holds {_shown(files)}"
                )
            pts = _points_array(member(variable), layout, repr(variable), where)
            used = variable
        elif "points" in files:
            pts = _points_array(member("points"), layout, "'points'", where)
            used = "points"
        elif x in files and y in files:
            pts = _coords(member(x), member(y), layout, (repr(x), repr(y)), where)
            used = f"{x}, {y}"
        else:
            three = [k for k in files if member(k).ndim == 3]
            if len(three) != 1:
                raise MidlineError(
                    f"{where}: cannot tell which arrays hold the points: no 'points' array, no "
                    f"{x!r} and {y!r} arrays, and {len(three)} 3-D arrays; the file holds "
                    f"{_shown(files)}; pass variable=<key> or x=, y="
                )
            used = three[0]
            pts = _points_array(member(used), layout, repr(used), where)
        t = None
        tkey = time if time is not None else next((k for k in _TIME_NAMES if k in files), None)
        if tkey is not None:
            if tkey not in files:
                raise MidlineError(
                    f"{where}: no time array {tkey!r}; the file holds {_shown(files)}"
                )
            t = _check_times(member(tkey), pts.shape[0], tkey, where)
        fkey = next((k for k in _FPS_NAMES if k in files), None)
        fps = None if fkey is None else _check_fps(member(fkey), fkey, where)
    return PointRecord(points=pts, t=t, fps=fps, source=f"{path} ({used})")


# ---- MATLAB ----

def _load_mat(path: str, where: str, squeeze: bool = True) -> dict[str, Any]:
    """The variables of a MATLAB v4-v7 file (structs as ``mat_struct``; ``squeeze`` drops unit axes)."""
    import scipy.io

    with open(path, "rb") as fh:
        head = fh.read(520)
    if head[512:520] == _HDF5_MAGIC or head.startswith(_HDF5_MAGIC):
        raise MidlineError(
            f"{where}: this is a MATLAB v7.3 (HDF5) file, which scipy.io.loadmat cannot read; "
            f"save it in MATLAB with save(..., '-v7'), or export the points to CSV or npz"
        )
    check_matlab(path, where=where, error=MidlineError)  # declared and decompressed sizes, with bounded memory
    try:
        return scipy.io.loadmat(path, squeeze_me=squeeze, struct_as_record=False)
    except Exception as exc:  # noqa: BLE001 - a parser of untrusted bytes fails in many ways
        raise MidlineError(
            f"{where}: cannot read the file as a MATLAB v5 .mat file ({_short(exc)}); save it "
            f"with MATLAB's save(..., '-v7') or export the points to CSV or npz"
        ) from None


def _top_names(mat: dict[str, Any]) -> list[str]:
    return [k for k in mat if not k.startswith("__")]


def _fields(obj: Any) -> list[str] | None:
    names = getattr(obj, "_fieldnames", None)
    return list(names) if names is not None else None


def _mat_get(mat: dict[str, Any], dotted: str, where: str, required: bool = True) -> Any:
    """The value at a dotted path ``a.b.c`` of a loaded MATLAB file (structs as mat_struct)."""
    parts = dotted.split(".")
    if not all(parts):
        raise MidlineError(f"{where}: {dotted!r} is not a dotted variable path such as 'worm.posture.skeleton'")
    if parts[0] not in _top_names(mat):
        if not required:
            return None
        raise MidlineError(
            f"{where}: no variable {parts[0]!r}; the file holds {_shown(_top_names(mat))}"
        )
    obj = mat[parts[0]]
    for k, part in enumerate(parts[1:], start=1):
        if isinstance(obj, np.ndarray) and obj.dtype == object and obj.size == 1:
            obj = obj.reshape(-1)[0]
        fields = _fields(obj)
        if fields is None or part not in fields:
            if not required:
                return None
            at = ".".join(parts[:k])
            if fields is None:
                size = f" ({obj.size} elements: struct arrays are not supported)" \
                    if isinstance(obj, np.ndarray) and obj.dtype == object else ""
                raise MidlineError(
                    f"{where}: {at!r} is not a struct{size}, so it has no field {part!r}"
                )
            raise MidlineError(
                f"{where}: {at!r} has no field {part!r}; its fields are {_shown(fields)}"
            )
        obj = getattr(obj, part)
    return obj


def _read_points_mat(path: str, variable: str | None, x: str, y: str, time: str | None,
                     layout: str | None, where: str) -> PointRecord:
    mat = _load_mat(path, where)
    names = _top_names(mat)
    if variable is None:
        if _mat_get(mat, WT2_SKELETON, where, required=False) is not None:
            variable = WT2_SKELETON
        else:
            cands = [k for k in names
                     if (_fields(mat[k]) is not None and {x, y} <= set(_fields(mat[k])))
                     or (isinstance(mat[k], np.ndarray) and mat[k].ndim == 3)]
            if len(cands) != 1:
                raise MidlineError(
                    f"{where}: cannot tell which variable holds the points ({len(cands)} "
                    f"candidates: structs with fields {x!r} and {y!r}, or 3-D arrays); the file "
                    f"holds {_shown(names)}; pass variable='a.b.c'"
                )
            variable = cands[0]
    obj = _mat_get(mat, variable, where)
    if isinstance(obj, np.ndarray) and obj.dtype == object and obj.size == 1:
        obj = obj.reshape(-1)[0]
    fields = _fields(obj)
    if fields is not None:
        missing = [f for f in (x, y) if f not in fields]
        if missing:
            raise MidlineError(
                f"{where}: the struct {variable!r} has no field(s) {missing}; its fields are "
                f"{_shown(fields)}; pass x= and y= with the coordinate fields"
            )
        pts = _coords(getattr(obj, x), getattr(obj, y), layout,
                      (f"{variable}.{x}", f"{variable}.{y}"), where)
    else:
        pts = _points_array(obj, layout, repr(variable), where)
    t = None
    tname = time if time is not None else next((n for n in _TIME_NAMES if n in names), None)
    if tname is not None:
        t = _check_times(_mat_get(mat, tname, where), pts.shape[0], tname, where)
    fps = None
    for fname in (WT2_FPS, *_FPS_NAMES):
        value = _mat_get(mat, fname, where, required=False)
        if value is not None:
            fps = _check_fps(value, fname, where)
            break
    return PointRecord(points=pts, t=t, fps=fps, source=f"{path} ({variable})")


# ---- modes ----

def read_modes(path: str | os.PathLike, variable: str | None = None, *, fmt: str | None = None,
               n_angles: int | None = None) -> np.ndarray:
    """Read a mode matrix (m, K-1), one mode of the tangent angles per row, e.g. eigenworms.

    ``variable`` names the MATLAB variable (a dotted path) or npz key; by
    default the file's only 2-D numeric array (the canonical N2 eigenworm
    file of Brown et al. 2013 holds ``eigenWorms``, 7 x 48; Stephens et al.
    2008). CSV / text files hold the matrix itself (comma separated, ``#``
    comments). ``n_angles`` (K-1), when given, orients the matrix so that
    its rows have that many entries (transposing a (K-1, m) matrix) and
    refuses it otherwise. Pass the result as ``modes=`` to
    :func:`points_to_pose_shape`. Raises :class:`MidlineError` for a missing
    variable (listing what the file has), a non-numeric, non-finite or
    non-2-D matrix, a file that is not what its format says, or a file
    holding more data than the read limit (``GEOGAIT_MAX_READ_MB``, see
    :func:`geogait.data.fileio.max_read_bytes`).
    """
    path = os.fspath(path)
    where = f"read_modes({path!r})"
    f = _format(path, fmt, where, ("csv", "npz", "npy", "mat"))
    if n_angles is not None and (isinstance(n_angles, bool) or not isinstance(n_angles, (int, np.integer))
                                 or n_angles < 2):
        raise MidlineError(f"{where}: n_angles must be an integer >= 2 or None, got {n_angles!r}")
    if f == "mat":
        mat = _load_mat(path, where, squeeze=False)  # keep a single mode (1, K-1) 2-D
        if variable is not None:
            value = _mat_get(mat, variable, where)
        else:
            cands = [k for k in _top_names(mat)
                     if isinstance(mat[k], np.ndarray) and mat[k].ndim == 2
                     and mat[k].dtype.kind in "iuf" and max(mat[k].shape) >= 2]
            if len(cands) != 1:
                raise MidlineError(
                    f"{where}: {len(cands)} 2-D numeric variables, cannot tell which holds the "
                    f"modes; the file holds {_shown(_top_names(mat))}; pass variable="
                )
            variable, value = cands[0], mat[cands[0]]
    elif f in ("npz", "npy"):
        with open(path, "rb") as fh:
            head = fh.read(8)
        if not (head.startswith(_ZIP_MAGIC) or head.startswith(_NPY_MAGIC)):
            raise MidlineError(f"{where}: not an .npz or .npy file; save the modes with numpy.savez")
        check_numpy_file(path, where=where, error=MidlineError)
        try:
            data = np.load(path, allow_pickle=False)
            if isinstance(data, np.ndarray):
                value = data
            else:
                with data:
                    files = list(data.files)
                    if variable is None:
                        if len(files) != 1:
                            raise MidlineError(
                                f"{where}: the file holds {_shown(files)}; pass variable=<key>"
                            )
                        variable = files[0]
                    if variable not in files:
                        raise MidlineError(f"{where}: no array {variable!r}; the file holds {_shown(files)}")
                    value = data[variable]
        except (ValueError, EOFError, OSError, zipfile.BadZipFile, zlib.error, NotImplementedError) as exc:
            if isinstance(exc, MidlineError):
                raise
            raise MidlineError(
                f"{where}: cannot read the modes ({_short(exc)}); geogait never unpickles data: "
                f"store a plain numeric array"
            ) from None
    else:
        check_text_file(path, where=where, error=MidlineError)  # np.loadtxt reads the file whole
        try:
            value = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
        except ValueError as exc:
            raise MidlineError(
                f"{where}: not a numeric comma-separated matrix ({_short(exc)}); write one mode "
                f"per line"
            ) from None
    name = variable or "the matrix"
    E = _real_array(value, name, where)
    if E.ndim != 2:
        raise MidlineError(f"{where}: {name} must be a 2-D matrix (modes x angles), got shape {E.shape}")
    if not np.isfinite(E).all():
        raise MidlineError(f"{where}: {name} has NaN or infinite entries")
    if n_angles is not None:
        if E.shape[1] != n_angles:
            if E.shape[0] != n_angles:
                raise MidlineError(
                    f"{where}: {name} has shape {E.shape}, neither axis has n_angles = {n_angles} "
                    f"entries"
                )
            E = E.T.copy()
    return E
