"""Coverage of goal motions by the words of a gait library (thesis Chapter III, eq. 3.2).

A library of K gaits with net motions ``g_1..g_K`` per cycle (sharing a base
point, so that cycles compose by group multiplication, §3.5) offers the
letters ``g_1..g_K`` and their inverses (each gait run backwards in phase).
A word of ``l`` letters ``a_1 ... a_l`` moves the body by the product
``g_{a_1} g_{a_2} ... g_{a_l}`` (body frame: the first letter runs first).
Given goal motions ``G_i`` with weights ``w_i`` (a discrete measure on the
group), the coverage cost of the words of at most ``k`` letters is

    h_k = sum_i w_i min_word d(G_i, word) / sum_i w_i,

with the left-invariant distance ``d(g, h) = |W log(g^-1 h)|`` of §3.3
(rotations weighted by ``rotation_weight``: half a turn, pi, weighs like one
body length by default). It is the same on any group (SE(2), SE(3), R^k).
:class:`CoverageObjective` is ``-h_k`` as a :class:`~geogait.optimize.objectives.LibraryObjective`.
"""

from __future__ import annotations

import numpy as np

from geogait.errors import GeogaitError
from geogait.lie.groups import DEFAULT_ROTATION_WEIGHT, SE2, get_group
from geogait.lie.core import checked_weight
from geogait.optimize.objectives import LibraryObjective

__all__ = ["CoverageError", "library_letters", "library_words", "reduced_words", "coverage_cost",
           "CoverageObjective"]

#: Goal-word distances evaluated per chunk of candidate libraries, to bound memory.
_CHUNK_PAIRS = 2_000_000
#: Goals per block of the SE(2) kernel: 32 goals x ~1000 words of float64 stay in cache
#: (``benchmarks/coverage_speed.py``: 1.50 ms for 32, 1.59 for 16, 1.91 for all 125 at once).
_SE2_GOAL_BLOCK = 32
#: Added to (d/2)^2 and sin^2(d/2) so that their ratio is 1 at d = 0 (and to rounding for tiny d).
_TINY = 1e-300


def _pose_slices(group):
    return (slice(None),) * group.pose_ndim


class CoverageError(GeogaitError, ValueError):
    """Bad goals, weights or options of a coverage cost."""


def _check_weights(w, n_goals, given):
    if w.shape != (n_goals,) or np.any(w < 0) or not np.all(np.isfinite(w)) or w.sum() <= 0:
        raise CoverageError(f"coverage: weights must be {n_goals} finite non-negative numbers "
                            f"with a positive sum, got {given!r}")


def _check_word_length(who: str, k) -> None:
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise CoverageError(f"{who}: k must be a positive integer, got {k!r}")


def library_letters(nets, group=SE2) -> np.ndarray:
    """The 2K letters (..., 2K, *pose): the K net motions, then their inverses.

    Parameters
    ----------
    nets : array_like (..., K, *pose)
        The library's net motions per cycle, poses of ``group`` (on SE(2)
        ``(x, y, theta)`` in body lengths and radians); any leading axes.
    group : LieGroup, str or dict, default SE2
        The group of the motions (:func:`~geogait.lie.groups.get_group`).

    Returns
    -------
    ndarray (..., 2K, *pose)
        Letter ``a < K`` is gait ``a``, letter ``K + a`` its inverse (the
        gait run backwards in phase).
    """
    group = get_group(group)
    nets = np.asarray(nets, dtype=float)
    return np.concatenate([nets, group.inverse(nets)], axis=-1 - group.pose_ndim)

def library_words(nets, k: int, group=SE2) -> np.ndarray:
    """Net motions (..., W, *pose) of every word of 1..k letters, ``W = sum_l (2K)^l``.

    Words of length l come after those of length l - 1; within a length, in
    lexicographic order of the letter indices of :func:`library_letters`.

    Parameters
    ----------
    nets : array_like (..., K, *pose)
        The library's net motions per cycle, poses of ``group``.
    k : int
        The longest word, in letters (cycles), at least 1.
    group : LieGroup, str or dict, default SE2
        The group of the motions.

    Returns
    -------
    ndarray (..., W, *pose)
        The words' net motions (body frame: the first letter runs first).

    Raises
    ------
    CoverageError
        If ``k`` is not a positive integer.
    """
    group = get_group(group)
    _check_word_length("library_words", k)
    letters = library_letters(nets, group)
    ps = _pose_slices(group)
    ax = -1 - group.pose_ndim
    out, cur = [letters], letters
    for _ in range(int(k) - 1):
        prod = group.compose(cur[(..., slice(None), None) + ps], letters[(..., None, slice(None)) + ps])
        cur = prod.reshape(prod.shape[:ax - 1] + (-1,) + group.pose_shape)
        out.append(cur)
    return np.concatenate(out, axis=ax)


def reduced_words(nets, k: int, group=SE2, *, return_letters: bool = False):
    """The identity (for k >= 2) and the freely reduced words of 1..k letters: (..., W_r, *pose).

    A word with a letter next to its inverse equals a shorter word, so the
    nearest word of at most k letters is always among these ``1 + sum_l 2K
    (2K - 1)^(l-1)`` (937 instead of 1554 for K = 3, k = 4); they give the same
    minimum distance as :func:`library_words` (to rounding). Order: identity,
    then by length, each length in lexicographic order of the letter indices.
    With ``return_letters`` also the words' letters (W_r, k), padded with -1
    (the identity's row is all -1).

    Parameters
    ----------
    nets : array_like (..., K, *pose)
        The library's net motions per cycle, poses of ``group``.
    k : int
        The longest word, in letters (cycles), at least 1.
    group : LieGroup, str or dict, default SE2
        The group of the motions.
    return_letters : bool, default False, keyword-only
        Also return the table of each word's letter indices.

    Returns
    -------
    words : ndarray (..., W_r, *pose)
        The reduced words' net motions.
    letters : ndarray (W_r, k) of int64
        Only with ``return_letters``: each word's letter indices
        (:func:`library_letters`), padded with -1.

    Raises
    ------
    CoverageError
        If ``k`` is not a positive integer.
    """
    group = get_group(group)
    _check_word_length("reduced_words", k)
    letters = library_letters(nets, group)
    ps = _pose_slices(group)
    ax = -1 - group.pose_ndim
    n_letters = letters.shape[ax]
    K = n_letters // 2
    inverse_of = (np.arange(n_letters) + K) % n_letters
    seq = np.arange(n_letters)[:, None]
    out, cur, seqs = [letters], letters, [seq]
    for _ in range(int(k) - 1):
        ok = np.arange(n_letters)[None, :] != inverse_of[seq[:, -1]][:, None]  # (W_cur, 2K)
        wi, li = np.nonzero(ok)  # row-major: each word's extensions in letter order, so lexicographic
        cur = group.compose(cur[(..., wi) + ps], letters[(..., li) + ps])
        seq = np.column_stack([seq[wi], li])
        out.append(cur)
        seqs.append(seq)
    if k >= 2:
        ident = np.broadcast_to(group.identity(), letters.shape[:ax] + (1,) + group.pose_shape)
        out.insert(0, ident)
        seqs.insert(0, np.zeros((1, 0), dtype=int))
    words = np.concatenate(out, axis=ax)
    if not return_letters:
        return words
    table = np.full((sum(len(q) for q in seqs), int(k)), -1, dtype=np.int64)
    row = 0
    for q in seqs:
        table[row:row + len(q), :q.shape[1]] = q
        row += len(q)
    return words, table


def _se2_nearest(words, goals, rotation_weight) -> np.ndarray:
    """min over words (W, 3) of the SE(2) distance of each goal (G, 3): (G,), in closed form.

    With ``t = p_w - p_g`` and ``d = theta_w - theta_g`` wrapped to [-pi, pi],
    ``log(G^-1 W) = (V(d)^-1 R(-theta_g) t, d)`` and ``V(d)`` is a rotation
    scaled by ``sin(d/2) / (d/2)``, so ``dist^2 = |t|^2 (d/2)^2 / sin^2(d/2) + (w d)^2``:
    no per-pair rotation or log, blocked over goals to stay in cache.
    """
    out = np.empty(goals.shape[0])
    xw, yw, half = words[:, 0], words[:, 1], 0.5 * words[:, 2]
    w2 = 4.0 * float(rotation_weight) ** 2  # of (d/2)^2
    for s in range(0, goals.shape[0], _SE2_GOAL_BLOCK):
        g = goals[s:s + _SE2_GOAL_BLOCK]
        t2 = np.subtract(xw, g[:, 0:1])
        t2 *= t2
        dy = np.subtract(yw, g[:, 1:2])
        dy *= dy
        t2 += dy
        h = np.subtract(half, 0.5 * g[:, 2:3])  # d/2, wrapped to [-pi/2, pi/2] below
        h -= np.pi * np.rint(h * (1.0 / np.pi))
        s2 = np.sin(h)
        s2 *= s2
        h *= h  # (d/2)^2
        s2 += _TINY
        t2 *= h + _TINY  # |t|^2 (d/2)^2 / sin^2(d/2), exactly |t|^2 at d = 0
        t2 /= s2
        h *= w2
        t2 += h
        out[s:s + _SE2_GOAL_BLOCK] = t2.min(axis=1)
    return np.sqrt(out)


def coverage_cost(words, goals, weights=None, group=SE2, *, rotation_weight=DEFAULT_ROTATION_WEIGHT,
                  temperature: float | None = None) -> np.ndarray:
    """Weighted mean distance of the goals (G, *pose) to their nearest word (..., W, *pose): (...).

    ``temperature`` replaces the minimum by the soft minimum
    ``-t log sum exp(-d / t)`` (smooth in the words; tends to the minimum as t -> 0).
    On SE(2) the hard minimum uses the closed form of :func:`_se2_nearest`.

    Parameters
    ----------
    words : array_like (..., W, *pose)
        The net motions of candidate words (:func:`reduced_words` or
        :func:`library_words`); any leading axes (e.g. one set per library).
    goals : array_like (G, *pose)
        The goal motions ``G_i``, poses of ``group`` (on SE(2) body lengths
        and radians).
    weights : array_like (G,), optional
        The goals' weights ``w_i``: finite, non-negative, positive sum
        (default all equal).
    group : LieGroup, str or dict, default SE2
        The group of the motions.
    rotation_weight : float, default :data:`~geogait.lie.groups.DEFAULT_ROTATION_WEIGHT` (1/pi), keyword-only
        Body lengths per radian of rotation in the distance ``|W log(g^-1 h)|``
        (§3.3): the default weighs half a turn like one body length.
    temperature : float, optional, keyword-only
        Temperature ``t`` of the soft minimum, in distance units (body
        lengths); None (default) takes the hard minimum.

    Returns
    -------
    ndarray (...)
        ``h_k``: the weighted mean distance of the goals to their nearest
        word (body lengths), one per leading index of ``words``.

    Raises
    ------
    CoverageError
        For weights that are not finite non-negative numbers with a positive
        sum, or a temperature that is not positive.
    GroupError
        For goals that are not finite poses of ``group``, or a negative or
        non-finite ``rotation_weight``.
    """
    group = get_group(group)
    ps = _pose_slices(group)
    words = np.asarray(words, dtype=float)
    goals = group.check_poses(goals, "coverage_cost goals")
    w = np.ones(goals.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    _check_weights(w, goals.shape[0], weights)
    if group is SE2 and temperature is None:
        checked_weight(rotation_weight, "rotation_weight", "coverage_cost")
        lead = words.shape[:-2]
        flat = words.reshape((-1,) + words.shape[-2:])
        nearest = np.stack([_se2_nearest(wd, goals, rotation_weight) for wd in flat]) if flat.shape[0] else \
            np.zeros((0, goals.shape[0]))
        return (nearest @ w / w.sum()).reshape(lead)
    d = group.distance(goals[(slice(None), None) + ps], words[(..., None, slice(None)) + ps],
                       rotation_weight=rotation_weight)  # (..., G, W)
    if temperature is None:
        nearest = d.min(axis=-1)
    else:
        if not (np.isfinite(temperature) and temperature > 0):
            raise CoverageError(f"coverage_cost: temperature must be positive, got {temperature!r}")
        m = d.min(axis=-1, keepdims=True)
        nearest = m[..., 0] - temperature * np.log(np.exp(-(d - m) / temperature).sum(axis=-1))
    return nearest @ w / w.sum()


class CoverageObjective(LibraryObjective):
    """``-h_k`` of a library of ``n_gaits`` gaits over weighted goal motions (eq. 3.2); maximised.

    Parameters
    ----------
    goals : array (G, *pose)
        Goal motions, poses of ``group``.
    weights : array (G,), optional
        Their weights (default equal).
    n_gaits : int
        K, the library's size.
    k : int
        Longest word (default 4, as §3.6).
    group, rotation_weight, temperature
        The group of the motions, the distance's rotation weight, and an
        optional soft-minimum temperature (:func:`coverage_cost`).
    """

    name = "coverage"
    kind = "coverage"
    chain_gradient = True

    def __init__(self, goals, weights=None, *, n_gaits: int, k: int = 4, group=SE2,
                 rotation_weight: float = DEFAULT_ROTATION_WEIGHT, temperature: float | None = None):
        super().__init__(n_gaits, group)
        self.goals = self.group.check_poses(goals, "CoverageObjective goals")
        self.weights = np.ones(len(self.goals)) if weights is None else np.asarray(weights, dtype=float)
        if int(k) != k or k < 1:
            raise CoverageError(f"CoverageObjective: k must be a positive integer, got {k!r}")
        if not (np.isfinite(rotation_weight) and rotation_weight >= 0):
            raise CoverageError(f"CoverageObjective: rotation_weight must be finite and >= 0, got {rotation_weight!r}")
        if temperature is not None and not (np.isfinite(temperature) and temperature > 0):
            raise CoverageError(f"CoverageObjective: temperature must be positive or None, got {temperature!r}")
        self.k, self.rotation_weight = int(k), float(rotation_weight)
        self.temperature = None if temperature is None else float(temperature)
        _check_weights(self.weights, len(self.goals), weights)

    def params(self):
        return {"goals": self.goals.tolist(), "weights": self.weights.tolist(), "k": self.k,
                "rotation_weight": self.rotation_weight, "temperature": self.temperature}

    @classmethod
    def from_dict(cls, spec: dict) -> "CoverageObjective":
        """The objective that :meth:`to_dict` wrote.

        Parameters
        ----------
        spec : dict
            ``goals`` and ``weights`` (lists), and the keywords of the
            constructor (``n_gaits``, ``k``, ``group``, ``rotation_weight``,
            ``temperature``); a ``kind`` entry is ignored. Not changed.

        Returns
        -------
        CoverageObjective

        Raises
        ------
        KeyError
            If ``goals`` or ``weights`` is missing.
        CoverageError, InputError
            For a bad value (as the constructor: ``n_gaits`` gives InputError).
        """
        spec = dict(spec)
        spec.pop("kind", None)
        return cls(np.asarray(spec.pop("goals"), dtype=float), spec.pop("weights"), **spec)

    def __repr__(self):
        return (f"CoverageObjective({len(self.goals)} goals, n_gaits={self.n_gaits}, k={self.k}, "
                f"group={self.group!r})")

    def cost(self, nets) -> np.ndarray:
        """h_k of libraries with net motions (..., K, *pose).

        Parameters
        ----------
        nets : array_like (..., K, *pose)
            Net motions per cycle of libraries of ``n_gaits`` gaits, poses of
            :attr:`group`; any leading axes.

        Returns
        -------
        ndarray (...)
            The coverage cost ``h_k`` of each library (body lengths), by the
            reduced words for the hard minimum, all words for a soft one.
        """
        nets = np.asarray(nets, dtype=float)
        lead = nets.shape[:nets.ndim - 1 - self.group.pose_ndim]
        flat = nets.reshape((-1, self.n_gaits) + self.group.pose_shape)
        # the hard minimum needs only the reduced words; a soft minimum counts every word
        words = library_words if self.temperature is not None else reduced_words
        n_words = sum((2 * self.n_gaits) ** l for l in range(1, self.k + 1))
        step = max(1, _CHUNK_PAIRS // (n_words * len(self.goals)))
        out = np.concatenate([
            coverage_cost(words(flat[i:i + step], self.k, self.group), self.goals, self.weights,
                          self.group, rotation_weight=self.rotation_weight, temperature=self.temperature)
            for i in range(0, flat.shape[0], step)])
        return out.reshape(lead)

    def __call__(self, nets, costs=None):
        """``-h_k`` of libraries with net motions (..., K, *pose): the value to maximise.

        Parameters
        ----------
        nets : array_like (..., K, *pose)
            Net motions per cycle of the libraries' gaits (:meth:`cost`).
        costs : array_like (..., K), optional
            The gaits' metric lengths, taken for the
            :class:`~geogait.optimize.objectives.LibraryObjective` interface
            and not used: coverage depends on the motions only.

        Returns
        -------
        ndarray (...)
            ``-h_k`` (body lengths).
        """
        return -self.cost(nets)
