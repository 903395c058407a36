"""Goals of gait optimisation: functions of net motions per cycle and their costs.

An :class:`Objective` scores one gait: it maps the net motion per cycle
``net`` (body frame at the cycle's start; body lengths, radians) as a pose of
its group — ``(..., 3)`` ``(x, y, theta)`` on SE(2), ``(..., 4, 4)`` on SE(3),
``(..., k)`` on R^k — and the cycle's metric length ``cost`` (...) (eq. 2.2)
to a number (...) to *maximise*. A :class:`LibraryObjective` scores a library
of K gaits at once from ``nets`` (..., K, *pose) and ``costs`` (..., K) (the
coverage of Chapter III is one). All are vectorised over candidates.

* :class:`Efficiency` — ``gamma = g_x / s`` (eqs. 2.2, 2.9).
* :class:`StraightEfficiency` — ``g_x / s - w (y^2 + theta^2)``: efficiency
  of gaits that go straight. Plain efficiency is degenerate for gaits that
  turn: the forward displacement of one cycle in its start frame can be made
  large by spinning, so the optimisation studies use this one.
* :class:`PenalizedDisplacement` — ``x - w_y y^2 - w_theta theta^2``;
  :func:`snake_objective` is §2.9.1's five-link snake goal (``w_theta = pi / L``)
  and :func:`forward_objective` §3.9.1's ``x - y^2 - theta^2``.
* :class:`CustomObjective` — any user callable of ``(net, cost)``.
* :class:`SumOverGaits` — a library scored by the sum of one objective over its gaits.
* :class:`geogait.coverage.CoverageObjective` — how well the words of a library cover goal motions.

Every objective describes itself by configuration (:meth:`Objective.to_dict`),
which checkpoints store and compare; :func:`objective_from_dict` rebuilds the
built-in ones.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from geogait import registry
from geogait.errors import InputError, InputTypeError

from geogait.lie.groups import SE2, get_group

__all__ = ["Objective", "LibraryObjective", "Efficiency", "StraightEfficiency", "PenalizedDisplacement",
           "CustomObjective", "SumOverGaits", "SingleGait", "snake_objective", "forward_objective",
           "forward_displacement", "sidling_turning_penalty", "objective_from_dict", "OBJECTIVE_KINDS",
           "STRAIGHT_WEIGHT", "as_library"]

#: Weight of the sidling-and-turning penalty of :class:`StraightEfficiency` (per body length^2
#: and radian^2): large enough that the 3-link optimum swims straight (|y|, |theta| < 0.01 per
#: cycle), small enough not to dominate efficiencies of order 0.1.
STRAIGHT_WEIGHT = 10.0


def forward_displacement(net, group=SE2) -> np.ndarray:
    """The x translation of net motions (...) in the body frame at the cycle's start.

    Parameters
    ----------
    net : array_like, shape (..., *group.pose_shape)
        Net motions per cycle as poses of ``group`` (SE(2): ``(x, y, theta)``; body lengths, radians).
    group : LieGroup or str or dict, default SE2
        The group of the net motions (anything :func:`geogait.lie.groups.get_group` accepts).

    Returns
    -------
    numpy.ndarray, shape (...)
        The forward displacement ``g_x``, in body lengths.
    """
    return get_group(group).translation(np.asarray(net, dtype=float))[..., 0]


def sidling_turning_penalty(net, weight: float = STRAIGHT_WEIGHT) -> np.ndarray:
    """``weight (y^2 + theta^2)`` of SE(2) net motions (...): the one definition of the "straight" penalty.

    Parameters
    ----------
    net : array_like, shape (..., 3)
        SE(2) net motions per cycle ``(x, y, theta)``: body lengths and radians.
    weight : float, default STRAIGHT_WEIGHT (10)
        Weight per body length^2 and rad^2.

    Returns
    -------
    numpy.ndarray, shape (...)
    """
    net = np.asarray(net, dtype=float)
    return weight * (net[..., 1] ** 2 + net[..., 2] ** 2)


def _nonneg(who, name, v):
    if not (np.isfinite(v) and v >= 0):
        raise InputError(f"{who}: {name} must be finite and >= 0, got {v!r}")
    return float(v)


class Objective(ABC):
    """A goal to maximise for one gait; ``objective(net, cost)`` is vectorised over leading axes.

    ``group`` is the group of the net motions (default SE(2)).

    Parameters
    ----------
    group : LieGroup or str or dict, default SE2
        The group of the net motions (anything :func:`geogait.lie.groups.get_group` accepts).
    """

    name = "objective"
    kind = ""
    n_gaits = 1

    def __init__(self, group=SE2):
        self.group = get_group(group)

    @abstractmethod
    def __call__(self, net, cost) -> np.ndarray:
        """Objective of cycles with net motion (..., *pose) and metric length (...).

        Parameters
        ----------
        net : array_like, shape (..., *group.pose_shape)
            Net motion per cycle in the body frame at the cycle's start (SE(2): ``(x, y, theta)``, body
            lengths and radians).
        cost : array_like, shape (...)
            Metric length ``s`` of each cycle (eq. 2.2); some objectives ignore it.

        Returns
        -------
        numpy.ndarray, shape (...)
            The value to maximise.
        """

    def params(self) -> dict:
        """Configuration beyond the kind and group (JSON values)."""
        return {}

    def to_dict(self) -> dict:
        """The objective's configuration; equal dicts mean the same objective."""
        return {"kind": self.kind or type(self).__name__, "group": self.group.to_dict(), **self.params()}

    @classmethod
    def from_dict(cls, spec: dict) -> "Objective":
        """Rebuild the objective from :meth:`to_dict` (its ``kind`` is ignored; ``group`` defaults to SE(2)).

        Parameters
        ----------
        spec : dict
            What :meth:`to_dict` wrote: ``group`` and the keyword arguments of the constructor.

        Returns
        -------
        Objective

        Raises
        ------
        InputError
            If the parameters are not the constructor's.
        """
        spec = dict(spec)
        spec.pop("kind", None)
        group = spec.pop("group", SE2.to_dict())
        try:
            return cls(**spec, group=group)
        except TypeError as exc:
            raise InputError(f"objective_from_dict: bad parameters for {cls.kind or cls.__name__!r}: {exc}") from None

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        return f"{type(self).__name__}({args})"

    def _require_se2(self):
        if self.group.name != "SE2":
            raise InputError(f"{type(self).__name__} penalises sidling and turning, which needs SE(2) motions; "
                             f"got {self.group!r}")


class Efficiency(Objective):
    """gamma = g_x / s: forward displacement per unit metric length (DESIGN.md §2)."""

    name = kind = "efficiency"

    def __call__(self, net, cost):
        return forward_displacement(net, self.group) / np.asarray(cost)


class StraightEfficiency(Objective):
    """``g_x / s - weight (y^2 + theta^2)``: efficiency with a quadratic penalty on sidling and turning.

    Parameters
    ----------
    weight : float, default STRAIGHT_WEIGHT (10)
        Weight of the penalty, per body length^2 and rad^2; finite and >= 0.
    group : LieGroup or str or dict, default SE2
        The group of the net motions (:func:`geogait.lie.groups.get_group`); must be SE(2).

    Raises
    ------
    InputError
        If ``weight`` is negative or not finite, or the group is not SE(2).
    """

    name = kind = "straight_efficiency"

    def __init__(self, weight: float = STRAIGHT_WEIGHT, group=SE2):
        super().__init__(group)
        self._require_se2()
        self.weight = _nonneg("StraightEfficiency", "weight", weight)

    def params(self):
        return {"weight": self.weight}

    def __call__(self, net, cost):
        net = np.asarray(net)
        return net[..., 0] / np.asarray(cost) - sidling_turning_penalty(net, self.weight)


class PenalizedDisplacement(Objective):
    """``x - w_y y^2 - w_theta theta^2`` per cycle (the cost is ignored).

    Parameters
    ----------
    w_y : float, default 0
        Weight of the sidling penalty, per body length^2; finite and >= 0.
    w_theta : float, default 0
        Weight of the turning penalty, per rad^2; finite and >= 0.
    group : LieGroup or str or dict, default SE2
        The group of the net motions (:func:`geogait.lie.groups.get_group`); must be SE(2) when a weight is
        not zero.

    Raises
    ------
    InputError
        If a weight is negative or not finite, or a penalty is asked of a group other than SE(2).
    """

    name = kind = "penalized_displacement"

    def __init__(self, *, w_y: float = 0.0, w_theta: float = 0.0, group=SE2):
        super().__init__(group)
        self.w_y = _nonneg("PenalizedDisplacement", "w_y", w_y)
        self.w_theta = _nonneg("PenalizedDisplacement", "w_theta", w_theta)
        if self.w_y or self.w_theta:
            self._require_se2()

    def params(self):
        return {"w_y": self.w_y, "w_theta": self.w_theta}

    def __call__(self, net, cost=None):
        x = forward_displacement(net, self.group)
        if not (self.w_y or self.w_theta):
            return x
        net = np.asarray(net, dtype=float)
        return x - self.w_y * net[..., 1] ** 2 - self.w_theta * net[..., 2] ** 2


def snake_objective(body_length: float = 1.0) -> PenalizedDisplacement:
    """§2.9.1: displacement per cycle with a quadratic penalty ``(pi / L) theta^2`` on turning.

    Parameters
    ----------
    body_length : float, default 1
        The snake's length ``L``, in the units of the net motion's translation.

    Returns
    -------
    PenalizedDisplacement
        With ``w_theta = pi / body_length``.
    """
    return PenalizedDisplacement(w_theta=np.pi / body_length)


def forward_objective() -> PenalizedDisplacement:
    """§3.9.1: ``x - y^2 - theta^2`` per cycle (body lengths, radians)."""
    return PenalizedDisplacement(w_y=1.0, w_theta=1.0)


class CustomObjective(Objective):
    """Wrap a user callable ``func(net (..., *pose), cost (...)) -> (...)``.

    Its configuration is its ``name``: give two different functions different
    names, or a checkpoint of one could be resumed with the other.

    Parameters
    ----------
    func : callable
        ``func(net, cost) -> (...)``: net motions (..., *pose) and metric lengths (...) to the values to
        maximise.
    name : str, default "custom"
        The objective's name and its whole configuration (:meth:`to_dict`).
    group : LieGroup or str or dict, default SE2
        The group of the net motions (anything :func:`geogait.lie.groups.get_group` accepts).

    Raises
    ------
    InputTypeError
        If ``func`` is not callable.
    """

    kind = "custom"

    def __init__(self, func, name: str = "custom", group=SE2):
        super().__init__(group)
        if not callable(func):
            raise InputTypeError(f"CustomObjective: func must be callable, got {type(func).__name__}")
        self.func, self.name = func, str(name)

    def params(self):
        return {"name": self.name}

    def __call__(self, net, cost):
        return np.asarray(self.func(np.asarray(net), np.asarray(cost)), dtype=float)


# --------------------------------------------------------------------------
# libraries
# --------------------------------------------------------------------------

class LibraryObjective(ABC):
    """A goal to maximise for a library of ``n_gaits`` gaits, vectorised over leading axes.

    ``objective(nets (..., K, *pose), costs (..., K)) -> (...)``; the gaits
    share the group ``group``.

    Parameters
    ----------
    n_gaits : int
        ``K``, the number of gaits in the library; a positive integer.
    group : LieGroup or str or dict, default SE2
        The group of the net motions (anything :func:`geogait.lie.groups.get_group` accepts).

    Raises
    ------
    InputError
        If ``n_gaits`` is not a positive integer.
    """

    name = "library_objective"
    kind = ""
    n_gaits: int
    #: True when evaluating the objective costs more than predicting a gait's motion (coverage: words
    #: x goals): the optimizer then differentiates it through the gaits' net motions and costs
    #: (:func:`geogait.optimize.optimizer.chain_gradient`) instead of at every perturbed parameter vector.
    chain_gradient: bool = False
    #: True when the gaits' contributions interact (coverage: a goal's nearest word mixes gaits), so
    #: that steps taken for each gait with the others held fixed can undo each other: the optimizer
    #: then scales the library's combined step by the model (:data:`geogait.optimize.optimizer.LIBRARY_FRACTIONS`).
    coupled: bool = True

    def __init__(self, n_gaits: int, group=SE2):
        if int(n_gaits) != n_gaits or n_gaits < 1:
            raise InputError(f"{type(self).__name__}: n_gaits must be a positive integer, got {n_gaits!r}")
        self.n_gaits, self.group = int(n_gaits), get_group(group)

    @abstractmethod
    def __call__(self, nets, costs) -> np.ndarray:
        """Objective of libraries with net motions (..., K, *pose) and metric lengths (..., K).

        Parameters
        ----------
        nets : array_like, shape (..., K, *group.pose_shape)
            Net motion per cycle of each of the ``K`` gaits (SE(2): ``(x, y, theta)``, body lengths and
            radians).
        costs : array_like, shape (..., K)
            Metric length of each gait's cycle.

        Returns
        -------
        numpy.ndarray, shape (...)
            The value to maximise.
        """

    def params(self) -> dict:
        return {}

    def to_dict(self) -> dict:
        return {"kind": self.kind or type(self).__name__, "group": self.group.to_dict(),
                "n_gaits": self.n_gaits, **self.params()}

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        return f"{type(self).__name__}(n_gaits={self.n_gaits}{', ' if args else ''}{args})"


class SingleGait(LibraryObjective):
    """One gait's :class:`Objective` as a library of one: how the optimizer treats every objective.

    Parameters
    ----------
    objective : Objective
        The gait objective; the library's group is its group.

    Raises
    ------
    InputTypeError
        If ``objective`` is not an :class:`Objective`.
    """

    kind = "single_gait"
    coupled = False

    def __init__(self, objective: Objective):
        if not isinstance(objective, Objective):
            raise InputTypeError(f"SingleGait: expected an Objective, got {type(objective).__name__}")
        super().__init__(1, objective.group)
        self.objective, self.name = objective, objective.name

    def to_dict(self):
        return self.objective.to_dict()

    def __call__(self, nets, costs):
        nets, costs = np.asarray(nets), np.asarray(costs)
        return self.objective(nets[..., 0, *([slice(None)] * self.group.pose_ndim)], costs[..., 0])


class SumOverGaits(LibraryObjective):
    """The sum of one gait objective over the K gaits of a library (each gait scored on its own).

    Parameters
    ----------
    objective : Objective
        The gait objective scoring each gait; the library's group is its group.
    n_gaits : int
        ``K``, the number of gaits; a positive integer.

    Raises
    ------
    InputTypeError
        If ``objective`` is not an :class:`Objective`.
    InputError
        If ``n_gaits`` is not a positive integer.
    """

    kind = "sum_over_gaits"
    coupled = False

    def __init__(self, objective: Objective, n_gaits: int):
        if not isinstance(objective, Objective):
            raise InputTypeError(f"SumOverGaits: expected an Objective, got {type(objective).__name__}")
        super().__init__(n_gaits, objective.group)
        self.objective, self.name = objective, f"sum of {objective.name}"

    def params(self):
        return {"objective": self.objective.to_dict()}

    @classmethod
    def from_dict(cls, spec: dict) -> "SumOverGaits":
        """Rebuild from :meth:`to_dict`: ``objective`` (a gait objective's dict) and ``n_gaits``.

        Parameters
        ----------
        spec : dict
            What :meth:`to_dict` wrote.

        Returns
        -------
        SumOverGaits
        """
        return cls(objective_from_dict(spec["objective"]), spec["n_gaits"])

    def __call__(self, nets, costs):
        return np.sum(self.objective(nets, costs), axis=-1)


def as_library(objective) -> LibraryObjective:
    """A library objective for ``objective`` (an Objective becomes a :class:`SingleGait`).

    Parameters
    ----------
    objective : Objective or LibraryObjective
        A library objective is returned as it is.

    Returns
    -------
    LibraryObjective

    Raises
    ------
    InputTypeError
        If ``objective`` is neither.
    """
    if isinstance(objective, LibraryObjective):
        return objective
    if isinstance(objective, Objective):
        return SingleGait(objective)
    raise InputTypeError(f"expected an Objective or a LibraryObjective, got {type(objective).__name__}")


#: Objective classes by the ``kind`` their ``to_dict`` writes, for :func:`objective_from_dict`: a live view of
#: the registry's kind ``"objective_kind"`` (:mod:`geogait.registry`; the coverage objective is found there,
#: by name, so this module does not import :mod:`geogait.coverage`).
OBJECTIVE_KINDS = registry.view("objective_kind")


def objective_from_dict(spec: dict):
    """Rebuild an objective from its ``to_dict`` (kinds of the registry's ``"objective_kind"``).

    Parameters
    ----------
    spec : dict
        What :meth:`Objective.to_dict` (or a library objective's) wrote: a ``kind`` and its parameters.

    Returns
    -------
    Objective or LibraryObjective

    Raises
    ------
    InputError
        If ``spec`` has no kind, a kind that is not registered (a :class:`CustomObjective` cannot be
        rebuilt) or parameters its class does not take.
    """
    if not isinstance(spec, dict) or not isinstance(spec.get("kind"), str):
        raise InputError(f"objective_from_dict: expected a dict with a 'kind', got {spec!r}")
    spec = dict(spec)
    kind = spec.pop("kind")
    group = spec.pop("group", SE2.to_dict())
    if kind not in registry.names("objective_kind"):
        raise InputError(f"objective_from_dict: cannot rebuild an objective of kind {kind!r}; "
                         f"registered kinds: {sorted(registry.names('objective_kind'))}")
    cls = registry.lookup("objective_kind", kind)
    try:
        return cls.from_dict(dict(spec, group=group))
    except TypeError as exc:
        raise InputError(f"objective_from_dict: bad parameters for {kind!r}: {exc}") from None
