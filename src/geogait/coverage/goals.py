"""Goal designs for the coverage cost: weighted goal motions on SE(2) (thesis §3.3.2, Fig. 3.2, §3.6.1, §3.9.1).

A :class:`GoalSet` is a discrete measure on the group: goal poses ``G_i``
(body frame of the start, body lengths and radians) with weights ``w_i``.
More points in a region at the same total weight ask for finer resolution
there; a larger weight asks for more accuracy (§3.3.2).

* :func:`grid_goals` — the 125 points of §3.6.1 (versatility, Fig. 3.2 A).
* :func:`hardware_grid_goals` — the same with theta in ±pi/2 (§3.9.1).
* :func:`wedge_goals` — translations with (almost) no rotation (Fig. 3.2 B).
* :func:`lateral_goals` — a one-sided region to the right (Fig. 3.2 C).
* :func:`custom_goals` — user-given points and weights, checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from geogait import registry
from geogait.lie.groups import SE2, get_group
from geogait.coverage.cost import CoverageError

__all__ = ["GoalSet", "GOAL_DESIGNS", "MAX_GOAL_DISTANCE", "MAX_GOAL_HEADING", "grid_goals", "hardware_grid_goals", "wedge_goals", "lateral_goals",
           "lateral_right_goals", "lateral_left_goals",
           "custom_goals", "goal_design"]

#: The translation values of §3.6.1 (eqs. 3.7–3.8), body lengths.
GRID_TRANSLATIONS = (-1.0, -0.5, 0.0, 0.5, 1.0)
#: The rotation values of §3.6.1 (eq. 3.9), radians.
GRID_ROTATIONS = (-np.pi, -np.pi / 2, 0.0, np.pi / 2, np.pi)
#: The rotation values of the tree-branch robot's goals (§3.9.1), radians.
HARDWARE_ROTATIONS = (-np.pi / 2, -np.pi / 4, 0.0, np.pi / 4, np.pi / 2)
#: Half-width of the zero-rotation slab of :func:`wedge_goals` (Fig. 3.2 B "thin wedge"): pi/8 rad,
#: an eighth of the rotation range of the §3.6.1 grid (our choice; the thesis draws it, giving no number).
WEDGE_HALF_ROTATION = np.pi / 8
#: Farthest coverage goal, body lengths from the start: coverage scores words of at most
#: ``cli.MAX_WORDS_LENGTH`` = 8 cycles, and the thesis's goals lie within 1 body length (§3.6.1) of
#: gaits that move well under one body length per cycle; a goal 1000 body lengths away is a unit
#: mistake (millimetres for body lengths), and 1e300 overflowed the distances (NumPy warnings, issue 25).
MAX_GOAL_DISTANCE = 1000.0
#: Largest |theta| of an SE(2) goal, radians: of a goal file or ``plan --goal`` (the one bound of both).
#: A heading is known modulo one turn (the group distance wraps it, thesis eq. 3.2 via the log map) and the
#: thesis's goals lie within half a turn (§3.6.1, ±pi); a hundred turns (200 pi) leaves room for headings
#: written unwrapped, while a larger value is a unit mistake (degrees, or degrees times something) or a
#: damaged file (1e308 rad was accepted, issue 25).
MAX_GOAL_HEADING = 200 * np.pi


@dataclass(frozen=True)
class GoalSet:
    """Weighted goal motions: ``goals`` (G, *pose) on ``group`` and ``weights`` (G,), positive sum.

    Checked on construction as :func:`custom_goals` checks them (and stored
    as float64 copies).

    Parameters
    ----------
    goals : array_like (G, *pose)
        Goal poses in the body frame of the start (on SE(2) ``(x, y, theta)``,
        body lengths and radians), at least one.
    weights : array_like (G,)
        Their weights: finite, non-negative, with a positive finite sum.
    name : str, default "custom"
        The design's name (shown in reports and files).
    group : LieGroup, str or dict, default SE2
        The group of the poses (:func:`~geogait.lie.groups.get_group`); stored
        resolved.

    Raises
    ------
    CoverageError
        For goals or weights that :func:`custom_goals` refuses.
    GroupError, GroupTypeError
        For a ``group`` that does not resolve.
    """

    goals: np.ndarray
    weights: np.ndarray
    name: str = "custom"
    group: object = field(default=SE2)

    def __post_init__(self):
        object.__setattr__(self, "group", get_group(self.group))
        checked = custom_goals(self.goals, self.weights, group=self.group, name=self.name, _raw=True)
        object.__setattr__(self, "goals", checked[0])
        object.__setattr__(self, "weights", checked[1])

    def __len__(self) -> int:
        return len(self.goals)

    def to_dict(self) -> dict:
        return {"name": self.name, "group": self.group.name, "goals": self.goals.tolist(),
                "weights": self.weights.tolist()}

    @classmethod
    def from_dict(cls, spec: dict) -> "GoalSet":
        """The goal set of a dict as :meth:`to_dict` writes it (a goal file).

        Parameters
        ----------
        spec : dict
            ``"goals"`` (a list of poses, all of one shape) and ``"weights"``
            (a list of numbers); optional ``"name"`` (default ``"custom"``)
            and ``"group"`` (default ``"SE2"``).

        Returns
        -------
        GoalSet

        Raises
        ------
        CoverageError
            For a missing or non-numeric ``goals`` or ``weights``, a number
            beyond the float range, or values the constructor refuses.
        """
        try:
            goals = np.asarray(spec["goals"], dtype=float)
            weights = np.asarray(spec["weights"], dtype=float)
        except OverflowError:  # a JSON integer beyond the float range, e.g. 10**400
            raise CoverageError("a goal or weight is a number beyond the float range (about 1.8e308); goals are "
                                "poses in body lengths and radians") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise CoverageError(f"a goal set needs 'goals' (a list of poses, all of one shape) and 'weights' "
                                f"(a list of numbers) ({type(exc).__name__}: {exc})") from None
        return cls(goals, weights, name=str(spec.get("name", "custom")), group=spec.get("group", "SE2"))


def _product(xs, ys, thetas) -> np.ndarray:
    X, Y, T = np.meshgrid(np.asarray(xs, float), np.asarray(ys, float), np.asarray(thetas, float), indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), T.ravel()])


def grid_goals(translations=GRID_TRANSLATIONS, rotations=GRID_ROTATIONS, *, scale: float = 1.0) -> GoalSet:
    """All combinations of x, y in ``translations`` (times ``scale``) and theta in ``rotations``; equal weights.

    The defaults are the 125 points of §3.6.1 (eqs. 3.7–3.9).

    Parameters
    ----------
    translations : sequence of float, default :data:`GRID_TRANSLATIONS`
        The values of both x and y, body lengths (default -1 to 1 in steps of 0.5).
    rotations : sequence of float, default :data:`GRID_ROTATIONS`
        The values of theta, radians (default -pi to pi in steps of pi/2).
    scale : float, default 1.0, keyword-only
        Factor on the translations (positive).

    Returns
    -------
    GoalSet
        ``len(translations)**2 * len(rotations)`` goals on SE(2), named ``"grid"``.

    Raises
    ------
    CoverageError
        If ``scale`` is not positive and finite, or a goal is out of the
        bounds of :func:`custom_goals`.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise CoverageError(f"grid_goals: scale must be positive, got {scale!r}")
    t = scale * np.asarray(translations, dtype=float)
    g = _product(t, t, rotations)
    return GoalSet(g, np.ones(len(g)), name="grid")


def hardware_grid_goals() -> GoalSet:
    """The 125 goals of the tree-branch robot (§3.9.1): x, y in {-1, ..., 1}, theta in {-pi/2, ..., pi/2}."""
    g = grid_goals(rotations=HARDWARE_ROTATIONS)
    return GoalSet(g.goals, g.weights, name="hardware-grid")


def wedge_goals(n: int = 5, *, extent: float = 1.0, half_rotation: float = WEDGE_HALF_ROTATION) -> GoalSet:
    """Translations with almost no rotation (Fig. 3.2 B): an n x n grid over [-extent, extent]^2, theta in
    {-half_rotation, 0, half_rotation}; the identity motion left out (it needs no gait).

    Parameters
    ----------
    n : int, default 5
        Grid points per translation axis, at least 2.
    extent : float, default 1.0, keyword-only
        Half-width of the translation grid, body lengths (positive).
    half_rotation : float, default :data:`WEDGE_HALF_ROTATION` (pi/8), keyword-only
        The rotations ``-half_rotation`` and ``+half_rotation`` beside 0,
        radians in ``[0, pi]``; 0 keeps only theta = 0.

    Returns
    -------
    GoalSet
        Equally weighted SE(2) goals named ``"wedge"``.

    Raises
    ------
    CoverageError
        For ``n`` not an integer >= 2, a non-positive ``extent`` or a
        ``half_rotation`` outside ``[0, pi]``.
    """
    if int(n) != n or n < 2:
        raise CoverageError(f"wedge_goals: n must be an integer >= 2, got {n!r}")
    if not (np.isfinite(extent) and extent > 0) or not (np.isfinite(half_rotation) and 0 <= half_rotation <= np.pi):
        raise CoverageError(f"wedge_goals: extent must be positive and half_rotation in [0, pi], got "
                            f"{extent!r}, {half_rotation!r}")
    t = np.linspace(-extent, extent, int(n))
    rot = [0.0] if half_rotation == 0 else [-half_rotation, 0.0, half_rotation]
    g = _product(t, t, rot)
    g = g[np.any(np.abs(g) > 1e-12, axis=1)]
    return GoalSet(g, np.ones(len(g)), name="wedge")


def lateral_goals(n: int = 5, *, reach: float = 1.0, side: str = "right") -> GoalSet:
    """Sideways motion to one side (Fig. 3.2 C): x in [-reach/4, reach/4], the lateral offset in
    [reach/4, reach] to ``side`` (right is -y in the body frame), theta in {-pi/8, 0, pi/8}.

    Parameters
    ----------
    n : int, default 5
        Points along x and along the lateral offset, at least 2 (``3 n^2``
        goals).
    reach : float, default 1.0, keyword-only
        The farthest lateral offset, body lengths (positive).
    side : {"right", "left"}, default "right", keyword-only
        The side of the body the goals lie on (right: -y).

    Returns
    -------
    GoalSet
        Equally weighted SE(2) goals named ``"lateral-right"`` or ``"lateral-left"``.

    Raises
    ------
    CoverageError
        For another ``side``, ``n`` not an integer >= 2, or a non-positive ``reach``.
    """
    if side not in ("right", "left"):
        raise CoverageError(f"lateral_goals: side must be 'right' or 'left', got {side!r}")
    if int(n) != n or n < 2 or not (np.isfinite(reach) and reach > 0):
        raise CoverageError(f"lateral_goals: n must be an integer >= 2 and reach positive, got {n!r}, {reach!r}")
    sign = -1.0 if side == "right" else 1.0
    g = _product(np.linspace(-reach / 4, reach / 4, int(n)), sign * np.linspace(reach / 4, reach, int(n)),
                 [-WEDGE_HALF_ROTATION, 0.0, WEDGE_HALF_ROTATION])
    return GoalSet(g, np.ones(len(g)), name=f"lateral-{side}")


def lateral_right_goals() -> GoalSet:
    """:func:`lateral_goals` to the right at its defaults (the built-in design ``"lateral-right"``).

    Returns
    -------
    GoalSet
    """
    return lateral_goals(side="right")


def lateral_left_goals() -> GoalSet:
    """:func:`lateral_goals` to the left at its defaults (the built-in design ``"lateral-left"``).

    Returns
    -------
    GoalSet
    """
    return lateral_goals(side="left")


def _translation_norm(group, g) -> np.ndarray:
    """How far each goal (G, *pose) translates, in body lengths (SE(2): x, y; SE(3): the matrix's last column)."""
    with np.errstate(over="ignore"):
        if group.name == "SE2":
            return np.hypot(g[:, 0], g[:, 1])
        if group.name == "SE3":
            return np.linalg.norm(g[:, :3, 3], axis=-1)
        return np.linalg.norm(g.reshape(len(g), -1), axis=-1)


def custom_goals(goals, weights=None, *, group=SE2, name: str = "custom", _raw: bool = False):
    """User-given goal poses (G, *pose) and weights (G,) (default equal), checked; a :class:`GoalSet`.

    Weights must be finite, non-negative and not all zero (with a finite
    sum); poses must be valid poses of ``group`` (finite; SE(3) rotations
    orthonormal) within :data:`MAX_GOAL_DISTANCE` body lengths of the start
    and, on SE(2), with headings within :data:`MAX_GOAL_HEADING` radians.

    Parameters
    ----------
    goals : array_like (G, *pose)
        The goal poses (body frame of the start; body lengths and radians).
    weights : array_like (G,), optional
        Their weights (default all 1).
    group : LieGroup or str
        The group of the poses (default SE(2)).
    name : str
        The name of the goal set.

    Other Parameters
    ----------------
    _raw : bool, default False
        Internal (how :class:`GoalSet` checks itself): return the checked
        arrays ``(goals, weights)`` (float64 copies) instead of a GoalSet.

    Returns
    -------
    GoalSet
        The checked goals and weights.

    Raises
    ------
    CoverageError
        For poses that are not finite poses of ``group``, too far from the
        start, with a heading beyond :data:`MAX_GOAL_HEADING`, or weights that
        are not finite non-negative numbers with a positive sum; the message
        names the goal and the bound.
    """
    group = get_group(group)
    try:
        g = group.check_poses(np.asarray(goals, dtype=float), "coverage goals")
    except (TypeError, ValueError) as exc:
        raise CoverageError(f"coverage goals: {exc}") from None
    if g.ndim != 1 + group.pose_ndim or len(g) == 0:
        raise CoverageError(f"coverage goals: need a list of at least one pose of shape {group.pose_shape}, "
                            f"got an array of shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise CoverageError("coverage goals: every goal must be finite")
    far = _translation_norm(group, g)
    if far.max() > MAX_GOAL_DISTANCE:
        i = int(np.argmax(far))
        raise CoverageError(f"coverage goals: goal {i} is {far[i]:.4g} body lengths from the start, beyond "
                            f"MAX_GOAL_DISTANCE = {MAX_GOAL_DISTANCE:g} (coverage scores words of a few cycles); "
                            "goals are in body lengths: check the units")
    if group.name == "SE2":
        turn = np.abs(g[:, 2])
        if turn.max() > MAX_GOAL_HEADING:
            i = int(np.argmax(turn))
            raise CoverageError(f"coverage goals: goal {i} has the heading {g[i, 2]:.6g} rad, beyond "
                                f"MAX_GOAL_HEADING = {MAX_GOAL_HEADING:.6g} rad (100 turns); headings are in "
                                "radians (within a turn): check the units (degrees?)")
    try:
        w = np.ones(len(g)) if weights is None else np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        raise CoverageError(f"coverage goals: weights must be numbers, got {weights!r}") from None
    with np.errstate(over="ignore"):
        total = float(w.sum()) if w.shape == (len(g),) else 0.0
    if w.shape != (len(g),) or not np.all(np.isfinite(w)) or np.any(w < 0) or not 0 < total < np.inf:
        raise CoverageError(f"coverage goals: weights must be {len(g)} finite non-negative numbers with a "
                            f"positive sum, got shape {w.shape}")
    if _raw:
        return g.copy(), w.copy()
    return GoalSet(g, w, name=name, group=group)


#: name -> constructor of the goal designs (the CLI's ``--goals``): a live view of the registry's kind
#: ``"goal_design"`` (:mod:`geogait.registry`; plug-ins through the entry-point group ``geogait.goal_design``).
GOAL_DESIGNS = registry.view("goal_design")


def goal_design(name: str) -> GoalSet:
    """A goal design by name (:data:`GOAL_DESIGNS`, the registry's kind ``"goal_design"``).

    Parameters
    ----------
    name : str
        A registered design (``"grid"``, ``"hardware-grid"``, ``"wedge"``, ``"lateral-right"``,
        ``"lateral-left"``, or a plug-in's).

    Returns
    -------
    GoalSet

    Raises
    ------
    CoverageError
        If ``name`` is not a registered design.
    """
    if name not in GOAL_DESIGNS:
        raise CoverageError(f"unknown goal design {name!r}; choose one of {sorted(GOAL_DESIGNS)}")
    return GOAL_DESIGNS[name]()
