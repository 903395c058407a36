"""Plans: sequences of a gait library's letters that carry the body to a distant pose.

The thesis motivates gait libraries by planning (§3.1-3.3: a planner may
chain any word of the letters the gaits generate) but scores libraries only
by coverage. :func:`plan_word` closes the loop: given the net motions per
cycle ``g_1..g_K`` of a library (the letters ``g_1..g_K, g_1^-1..g_K^-1`` of
:func:`~geogait.coverage.cost.library_letters`), a start pose and a goal
possibly many body lengths away with any orientation, it returns the letters
whose product ``start · g_{a1} g_{a2} ...`` (body frame, first letter first)
ends nearest the goal in the left-invariant distance of §3.3,
``d(g, h) = |W log(g^-1 h)|`` (half a turn weighs like one body length by
default).

Algorithm: receding horizon over the lattice the library generates
-------------------------------------------------------------------
1. *Words.* The words of ``1..H`` letters are precomputed once with
   :func:`~geogait.coverage.cost.reduced_words`, with their letter sequences.
   Words holding a letter next to its own inverse (``g g^-1``) are dropped:
   a shorter word moves the body the same way, so ``2K (2K-1)^(l-1)`` words
   of length ``l`` remain instead of ``(2K)^l`` (936 instead of 1554 for
   K = 3, H = 4).
2. *Step.* From the current pose ``x`` every candidate ``x · w`` is scored by
   one batched group composition and one batched cost (no Python loop over
   words). Among the words within a rounding tolerance of the best score the
   first (shortest, then lexicographic) is taken, so words that are equal as
   group elements never tie-break on rounding noise; this keeps plans left
   invariant (``s -> s G`` gives the same letters as ``I -> G``).
   Only the first letter of that word is committed (model-predictive style):
   its suffix is still a candidate next step, so the best score within reach
   never increases; when that best score stops improving, the whole word is
   committed.
3. *Cost-to-go.* Far from the goal (translation distance above
   :data:`SWITCH_RADIUS` body lengths) the score is translation distance
   plus weighted wrapped heading error, ``|p - p_goal| + w |theta -
   theta_goal|`` (SE(3): the angle of ``R^T R_goal``); it needs no log map and
   does not measure translation in the screw frame of the relative motion,
   which inflates it by up to ``pi/2`` with the heading error. Within the
   radius, or once the far score cannot be improved, the score is the true
   group distance that the plan reports.
4. *Polish.* When no word of ``<= H`` letters lowers the true distance, an
   exhaustive two-word look-ahead ``x · w1 · w2`` (``|w1| <= H``,
   ``|w2| <= 2``: H + 2 letters, in chunks of batched compositions) is tried;
   if it gets closer its letters are committed and the search resumes. It
   stops when neither improves (``converged``) or at ``max_letters``.
5. The plan returned is the prefix of the committed letters whose end is
   nearest the goal in the true distance (never worse than standing still).

On the test suite's "car" library (forward 0.3 with a 0.1 rad left turn, and
arcs of 0.3 turning 1 rad either way, with their inverses) it reaches 20 of
20 random goals 2-5 body lengths away to a pose error below 0.04
(``tests/test_planner.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from geogait.lie.groups import DEFAULT_ROTATION_WEIGHT, SE2, GroupError, LieGroup, get_group
from geogait.lie.core import wrap_angle
from geogait.coverage.cost import CoverageError, library_letters, reduced_words

__all__ = ["Plan", "plan_word", "plan_reach", "check_goal_reach", "MAX_WORDS", "SWITCH_RADIUS"]

#: Most candidate words (``sum_l (2K)^l`` over lengths 1..H) a planner may precompute.
MAX_WORDS = 2_000_000

#: Translation distance (body lengths) below which the cost-to-go is the true group distance.
SWITCH_RADIUS = 1.0

#: Longest second word of the polish step (look-ahead H + this many letters).
_POLISH_LENGTH = 2
#: Most word pairs the polish step scores (it shortens its second word to stay below).
_POLISH_PAIRS = 2_000_000
#: Word pairs composed per batch in the polish step (bounds memory).
_POLISH_CHUNK = 200_000
#: Relative tolerance on costs: improvements below it do not count, scores within it tie.
_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Plan:
    """A sequence of letters of a gait library and where it takes the body.

    Attributes
    ----------
    letters : tuple of int
        Indices into :func:`~geogait.coverage.cost.library_letters` (``0..K-1``
        the gaits forward, ``K..2K-1`` the gaits run backwards), first letter first.
    labels : tuple of str
        ``"g1"``, ..., ``"gK"``, ``"g1^-1"``, ..., one per letter.
    poses : ndarray (L, *pose)
        The pose after each letter (world frame, from the start), read-only.
    reached : ndarray (*pose)
        The final pose (the start for an empty plan), read-only.
    error : float
        ``d(reached, goal)``, the left-invariant distance.
    converged : bool
        True if the search stopped because no word it tries brings the body
        closer -- a local optimum of the lattice search, which may still be far
        from the goal (a library that cannot rotate, or one that does not move:
        then the plan is empty, ``error = d(start, goal)`` and ``converged`` is
        True). False if it ran out of ``max_letters``. Compare ``error`` with
        your own tolerance to decide success.
    message : str
        How the search ended, in words.
    """

    letters: tuple
    labels: tuple
    poses: np.ndarray
    reached: np.ndarray
    error: float
    converged: bool
    message: str

    def __len__(self) -> int:
        return len(self.letters)

    def __repr__(self) -> str:
        shown = " ".join(self.labels[:12]) + (f" ... ({len(self.labels)} letters)" if len(self.labels) > 12 else "")
        return f"Plan([{shown}], error={self.error:.4g}, converged={self.converged})"


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------

def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _check_pose(group: LieGroup, g, name: str) -> np.ndarray:
    try:
        arr = group.check_poses(g, f"plan_word {name}")
    except GroupError as exc:
        raise CoverageError(str(exc)) from None
    if arr.shape != group.pose_shape:
        raise CoverageError(f"plan_word: {name} must be one {group.name} pose of shape {group.pose_shape}, "
                            f"got shape {arr.shape}; pass a single pose (e.g. group.identity())")
    return arr


def _check_nets(group: LieGroup, nets) -> np.ndarray:
    try:
        arr = group.check_poses(nets, "plan_word nets")
    except GroupError as exc:
        raise CoverageError(f"{exc}; nets are the library's K net motions per cycle, shape "
                            f"(K, {', '.join(map(str, group.pose_shape))})") from None
    if arr.ndim != 1 + group.pose_ndim or arr.shape[0] < 1:
        raise CoverageError(f"plan_word: nets must have shape (K, {', '.join(map(str, group.pose_shape))}) "
                            f"with K >= 1 (one {group.name} net motion per gait), got shape {arr.shape}")
    return arr


def _n_words(n_letters: int, horizon: int) -> int:
    return sum(n_letters ** l for l in range(1, horizon + 1))


# ---------------------------------------------------------------------------
# words and costs
# ---------------------------------------------------------------------------

def _word_table(nets, group: LieGroup, horizon: int):
    """Reduced words without the identity: motions (W, *pose), letters (W, H) padded with -1, lengths (W,).

    :func:`~geogait.coverage.cost.reduced_words`: by length, then lexicographic.
    """
    motions, seqs = reduced_words(nets, horizon, group, return_letters=True)
    lengths = np.count_nonzero(seqs >= 0, axis=1)
    keep = lengths > 0
    return motions[keep], seqs[keep], lengths[keep]


def _translation_gap(group: LieGroup, p, goal):
    if group.name == "SE2":
        return np.hypot(p[..., 0] - goal[0], p[..., 1] - goal[1])
    if group.name == "SE3":
        return np.linalg.norm(p[..., :3, 3] - goal[:3, 3], axis=-1)
    return np.linalg.norm(p - goal, axis=-1)  # a group of translations (R^k)


def _far_cost(group: LieGroup, p, goal, rw: float):
    """Translation distance plus weighted rotation angle between poses ``p`` (..., *pose) and ``goal``."""
    gap = _translation_gap(group, p, goal)
    if group.name == "SE2":
        return gap + rw * np.abs(wrap_angle(p[..., 2] - goal[2]))
    if group.name == "SE3":
        cos = (np.einsum("...ij,ij->...", p[..., :3, :3], goal[:3, :3]) - 1.0) / 2.0  # trace(R_g^T R) - 1, / 2
        return gap + rw * np.arccos(np.clip(cos, -1.0, 1.0))
    return gap


def _true_cost(group: LieGroup, p, goal, rw: float):
    return group.distance(goal, p, rotation_weight=rw)


def _improves(new: float, old: float) -> bool:
    """``new`` is below ``old`` by more than the tolerance (any finite value improves on inf)."""
    return new < old - _TOL * (1.0 + abs(old)) if math.isfinite(old) else new < old


def _first_best(c: np.ndarray) -> int:
    """Index of the first score within the tolerance of the minimum (shortest word on ties)."""
    m = float(c.min())
    return int(np.flatnonzero(c <= m + _TOL * (1.0 + abs(m)))[0])


# ---------------------------------------------------------------------------
# the search
# ---------------------------------------------------------------------------

class _Search:
    """State of one receding-horizon search: the committed letters and the poses they reach."""

    def __init__(self, group, letters, words, seqs, lengths, start, goal, rw, max_letters):
        self.group, self.letters, self.words, self.seqs, self.lengths = group, letters, words, seqs, lengths
        self.goal, self.rw, self.max_letters = goal, rw, max_letters
        self.x = start
        self.out: list[int] = []
        self.poses: list[np.ndarray] = []

    def commit(self, seq) -> None:
        for a in seq[:self.max_letters - len(self.out)]:
            self.x = self.group.compose(self.x, self.letters[a])
            self.out.append(int(a))
            self.poses.append(self.x)

    def word(self, i) -> list[int]:
        return [int(a) for a in self.seqs[i, :self.lengths[i]]]

    def polish(self, second_len: int) -> bool:
        """Exhaustive ``x w1 w2`` with ``|w2| <= second_len``; commits both and returns True if closer."""
        g, ps = self.group, (slice(None),) * self.group.pose_ndim
        short = np.flatnonzero(self.lengths <= second_len)
        w2 = self.words[short]
        first = g.compose(self.x[None], self.words)
        best, arg = math.inf, None
        step = max(1, _POLISH_CHUNK // len(short))
        for i in range(0, len(first), step):
            cand = g.compose(first[(slice(i, i + step), None) + ps], w2[(None, slice(None)) + ps])
            c = _true_cost(g, cand, self.goal, self.rw).ravel()
            j = _first_best(c)
            if _improves(float(c[j]), best):
                best, arg = float(c[j]), (i + j // len(short), int(short[j % len(short)]))
        if arg is None or not _improves(best, float(_true_cost(g, self.x, self.goal, self.rw))):
            return False
        self.commit(self.word(arg[0]) + self.word(arg[1]))
        return True

    def run(self, *, commit="letter", far="split", switch_radius=SWITCH_RADIUS,
            polish=_POLISH_LENGTH) -> bool:
        """Search until no word improves (returns True) or ``max_letters`` (returns False).

        ``commit``: "letter" (first letter of the best word; the whole word
        when the best score stalls) or "word" (always the whole word).
        ``far``: "split" (translation + weighted heading), "translation" or
        "true" (the group distance everywhere). ``polish``: longest second word
        of the final two-word look-ahead, 0 or None for none.
        """
        g, goal, rw = self.group, self.goal, self.rw
        far_costs = {"split": _far_cost, "translation": lambda g_, p, q, w: _translation_gap(g_, p, q),
                     "true": _true_cost}
        near = far == "true" or float(_translation_gap(g, self.x, goal)) <= switch_radius
        best_prev = math.inf
        while len(self.out) < self.max_letters:
            cost = _true_cost if near else far_costs[far]
            c = cost(g, g.compose(self.x[None], self.words), goal, rw)
            i = _first_best(c)
            if not _improves(float(c[i]), float(cost(g, self.x, goal, rw))):
                if not near:  # the far score is stuck: hand over to the true distance
                    near, best_prev = True, math.inf
                    continue
                if polish and self.polish(polish):
                    best_prev = math.inf
                    continue
                return True
            stalled = not _improves(float(c[i]), best_prev)
            best_prev = float(c[i])
            word = self.word(i)
            self.commit(word if commit == "word" or stalled else word[:1])
            if not near and float(_translation_gap(g, self.x, goal)) <= switch_radius:
                near, best_prev = True, math.inf
        return False


def _polish_length(n_words: int, lengths: np.ndarray) -> int:
    """Longest second word (<= _POLISH_LENGTH) for which the polish stays within _POLISH_PAIRS."""
    for l in range(min(_POLISH_LENGTH, int(lengths.max())), 0, -1):
        if n_words * int(np.count_nonzero(lengths <= l)) <= _POLISH_PAIRS:
            return l
    return 0


def plan_reach(nets, max_letters: int, group=SE2) -> float:
    """The farthest translation any plan of at most ``max_letters`` letters of the library can reach.

    A product of letters translates the body by the sum of the letters'
    translations, each rotated by the heading before it, so by the triangle
    inequality no word of ``L`` letters ends further than ``L`` times the
    largest translation of one letter (a letter and its inverse translate
    equally far). The bound is exact for a library with a straight gait.

    Parameters
    ----------
    nets : array (K, *pose)
        The net motion per cycle of each gait (poses of ``group``).
    max_letters : int
        The longest plan (letters, i.e. cycles).
    group : LieGroup or name
        ``SE2`` (default), ``SE3`` or a group of translations.

    Returns
    -------
    float
        ``max_letters * max_i |translation of g_i|``, in the units of the
        nets' translations (body lengths).

    Raises
    ------
    CoverageError
        For nets of the wrong shape or non-finite, or a negative ``max_letters``.
    """
    group = get_group(group)
    nets = _check_nets(group, nets)
    if not _is_int(max_letters) or max_letters < 0:
        raise CoverageError(f"plan_reach: max_letters must be a non-negative integer, got {max_letters!r}")
    step = _translation_gap(group, nets, group.identity())
    return float(int(max_letters) * float(np.max(step)))


def check_goal_reach(nets, goal, *, max_letters: int = 500, start=None, group=SE2) -> None:
    """Refuse a goal that no plan of at most ``max_letters`` letters can reach (see :func:`plan_reach`).

    :func:`plan_word` would search its ``max_letters`` letters and return the
    best prefix, which for a goal far beyond reach (say 10^6 body lengths for
    a library moving 0.3 per cycle) is a long search and an empty or useless
    plan; a caller that wants the goal reached checks it first.

    Parameters
    ----------
    nets : array (K, *pose)
        The net motion per cycle of each gait.
    goal : array (*pose)
        The goal pose.
    max_letters : int
        The longest plan allowed (default 500, as :func:`plan_word`).
    start : array (*pose), optional
        The start pose (default the identity).
    group : LieGroup or name
        ``SE2`` (default), ``SE3`` or a group of translations.

    Returns
    -------
    None

    Raises
    ------
    CoverageError
        If the goal's translation from the start exceeds the reach of
        ``max_letters`` letters; the message gives the distance, the largest
        motion per cycle, the reach, and how many letters would be needed.
        Also for malformed nets, goal or start.
    """
    group = get_group(group)
    nets = _check_nets(group, nets)
    goal = _check_pose(group, goal, "goal")
    start = group.identity() if start is None else _check_pose(group, start, "start")
    reach = plan_reach(nets, max_letters, group)
    with np.errstate(over="ignore", invalid="ignore"):
        gap = float(_translation_gap(group, start, goal))
    if not math.isfinite(gap) or gap > reach:
        step = reach / max_letters if max_letters else float(np.max(_translation_gap(group, nets, group.identity())))
        cycles = gap / step if step > 0 else math.inf
        need = ("no number of cycles reaches it" if not math.isfinite(cycles) else
                f"it would take at least {math.ceil(cycles):,} cycles" if cycles < 1e9 else
                f"it would take at least {cycles:.3g} cycles")
        raise CoverageError(
            f"the goal is {gap:.4g} body lengths from the start, but the library's gaits move at most "
            f"{step:.4g} body lengths per cycle, so a plan of at most {max_letters} cycles reaches at most "
            f"{reach:.4g} body lengths ({need}); give a nearer goal (a waypoint) or allow a longer plan")


def plan_word(nets, goal, *, start=None, group=SE2, horizon: int = 4, max_letters: int = 500,
              rotation_weight: float = DEFAULT_ROTATION_WEIGHT) -> Plan:
    """The letters of a gait library that carry the body from ``start`` nearest to ``goal``.

    A receding-horizon search over the words of at most ``horizon`` letters
    (module docstring: split far-field score, true distance near the goal,
    first-letter commits, a final H + 2 letter look-ahead).

    Parameters
    ----------
    nets : array (K, *pose)
        The net motion per cycle of each of the K gaits (poses of ``group``).
        The letters are these then their inverses (:func:`library_letters`).
    goal : array (*pose)
        The goal pose, in the same (world) frame as ``start``; may be many body
        lengths away with any orientation.
    start : array (*pose), optional
        The start pose (default the identity).
    group : LieGroup or name
        ``SE2`` (default, poses ``(x, y, theta)``), ``SE3`` (4x4 matrices) or
        another :class:`~geogait.lie.groups.LieGroup` (e.g. ``R1``).
    horizon : int
        H, the longest word looked ahead (default 4). Each step scores
        ``sum_l 2K (2K-1)^(l-1)`` words; ``sum_l (2K)^l`` must not exceed
        :data:`MAX_WORDS`.
    max_letters : int
        Most letters in the plan (default 500); the search stops there with
        ``converged=False`` and returns the best prefix found.
    rotation_weight : float
        Weight of rotations in the distance (default ``1/pi``: half a turn like
        one body length).

    Returns
    -------
    Plan
        Letters, labels, poses after each letter, the pose reached, its error
        ``d(reached, goal)``, whether the search converged, and a message.

    Raises
    ------
    CoverageError
        For nets, goal or start of the wrong shape or with non-finite values,
        a horizon that is not a positive integer or needs more than
        :data:`MAX_WORDS` words, a bad ``max_letters`` or ``rotation_weight``.
    """
    group = get_group(group)
    nets = _check_nets(group, nets)
    goal = _check_pose(group, goal, "goal")
    start = group.identity() if start is None else _check_pose(group, start, "start")
    if not _is_int(horizon) or horizon < 1:
        raise CoverageError(f"plan_word: horizon must be a positive integer (the longest word looked "
                            f"ahead, e.g. 4), got {horizon!r}")
    k = nets.shape[0]
    n_words = _n_words(2 * k, int(horizon))
    if n_words > MAX_WORDS:
        raise CoverageError(
            f"plan_word: horizon={int(horizon)} with K={k} gaits needs {n_words:,} candidate words "
            f"(sum of (2K)^l for l <= H), more than the limit of {MAX_WORDS:,}; use a smaller horizon")
    if not _is_int(max_letters) or max_letters < 0:
        raise CoverageError(f"plan_word: max_letters must be a non-negative integer, got {max_letters!r}")
    if (isinstance(rotation_weight, (bool, np.bool_))
            or not isinstance(rotation_weight, (int, float, np.integer, np.floating))
            or not (math.isfinite(rotation_weight) and rotation_weight >= 0)):
        raise CoverageError(f"plan_word: rotation_weight must be a finite number >= 0 (default 1/pi), "
                            f"got {rotation_weight!r}")
    horizon, max_letters, rw = int(horizon), int(max_letters), float(rotation_weight)

    words, seqs, lengths = _word_table(nets, group, horizon)
    search = _Search(group, library_letters(nets, group), words, seqs, lengths, start, goal, rw, max_letters)
    converged = search.run(polish=_polish_length(len(words), lengths))
    return _make_plan(group, k, start, goal, search.out, search.poses, converged, horizon, max_letters, rw)


def _make_plan(group, k, start, goal, out, poses, converged, horizon, max_letters, rw) -> Plan:
    visited = np.stack([start] + poses)
    d = _true_cost(group, visited, goal, rw)
    n = _first_best(d)  # the best prefix, the shortest on ties
    letters = tuple(out[:n])
    names = [f"g{i + 1}" for i in range(k)] + [f"g{i + 1}^-1" for i in range(k)]
    pose_arr = np.array(visited[1:n + 1], dtype=float)
    reached = np.array(visited[n], dtype=float)
    pose_arr.flags.writeable = False
    reached.flags.writeable = False
    error = float(d[n])
    if converged:
        how = f"converged after {len(out)} letters: no word of <= {horizon} letters (nor the look-ahead) gets closer"
    else:
        how = f"stopped at max_letters={max_letters} before the search converged"
    if n == 0:
        how += f"; no letter improves on the start (error {error:.4g}): the library cannot approach this goal"
    else:
        how += f"; {n} letters reach error {error:.4g} (from {float(d[0]):.4g} at the start)"
    if n < len(out):
        how += f"; the last {len(out) - n} letters searched did not get closer and were dropped"
    return Plan(letters=letters, labels=tuple(names[a] for a in letters), poses=pose_arr, reached=reached,
                error=error, converged=bool(converged), message=how)
