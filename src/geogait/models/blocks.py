"""Regressor blocks: the named groups of columns a phase-local regression is built from.

A phase-local model (:class:`geogait.models.PhaseLocalModel`) regresses some
output channels ``y`` on features of the offsets from the gait at each phase
``phi_m`` (thesis §2.4.2): with ``theta_m = theta(phi_m)`` and its time
derivatives, a sample's

    delta = r - theta_m,   deltadot = rdot - thetadot_m,   deltaddot = rddot - thetaddot_m.

A *block* maps these offsets to a few named columns of the design matrix, and
the model's design is the concatenation of its blocks. Eq. 2.13 (the Stokes
connection), the recentred metric of eq. 2.14, the perturbed-Stokes
regressors (DESIGN.md §3) and the SUDS model of eq. 4.20 are different
block lists over one solver:

=====================  ===============================  ==========================
block                  columns                          coefficient (per output)
=====================  ===============================  ==========================
:class:`Constant`      1                                value on the gait, C
:class:`Delta`         delta_j                          B_j
:class:`DeltaDot`      deltadot_i                       A_i
:class:`DeltaDotDelta` deltadot_i delta_j (all i, j)    dA_ij
:class:`SymDeltaDelta` delta_a delta_b (a <= b)         E_ab (symmetric)
:class:`DeltaDDot`     deltaddot_i                      P_i
:class:`SymDeltaDotDeltaDot`  deltadot_a deltadot_b (a <= b)   Q_ab (symmetric)
:class:`RecentredVelocityQuadratic`  w_ab (rdot_a rdot_b - thetadot_a thetadot_b)  M_ab
:class:`RecentredVelocityQuadraticDelta`  the above times delta_j   dM_abj
=====================  ===============================  ==========================

Each block can be restricted to some shape variables (``index=``: e.g. the
actuated joints' ``deltadot_u`` of eq. 4.20). A new block is a subclass that
implements :meth:`RegressorBlock.features` and :meth:`RegressorBlock.labels`
and needs no edit of the model code. Blocks are configuration: they are
immutable, JSON-describable (:meth:`RegressorBlock.to_dict`) and rebuilt from
that description through :data:`BLOCKS` (a whitelist, so a model file names
blocks but cannot name arbitrary code).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Sequence

import numpy as np

from geogait.errors import InputError, InputTypeError

__all__ = [
    "LocalOffsets", "RegressorBlock", "Constant", "Delta", "DeltaDot", "DeltaDotDelta",
    "SymDeltaDelta", "DeltaDDot", "SymDeltaDotDeltaDot", "RecentredVelocityQuadratic",
    "RecentredVelocityQuadraticDelta", "BLOCKS", "register_block", "block_from_dict", "sym_pairs",
]


def sym_pairs(n: int):
    """Upper-triangle index pairs ``(a, b)``, ``a <= b``, and the weights 1 (diagonal) / 2 (off it).

    Parameters
    ----------
    n : int
        Size of the square matrix (the number of shape variables, say).

    Returns
    -------
    a, b : ndarray of int (n (n + 1) / 2,)
        Row and column of each upper-triangle entry, row by row.
    w : ndarray (n (n + 1) / 2,)
        1.0 where ``a == b``, 2.0 elsewhere.
    """
    a, b = np.triu_indices(n)
    return a, b, np.where(a == b, 1.0, 2.0)


@dataclass(frozen=True)
class LocalOffsets:
    """What a block sees: offsets from the gait, batched over leading axes ``...``.

    ``delta``, ``deltadot`` (..., n) and, when some block needs it,
    ``deltaddot`` (..., n); the gait's velocity ``thetadot`` (..., n) at the
    same phases (broadcastable), for recentred blocks.

    Attributes
    ----------
    delta : ndarray (..., n)
        Shape offsets ``r - theta(phi)`` (radians for joint angles).
    deltadot : ndarray (..., n)
        Shape-velocity offsets ``rdot - thetadot(phi)``, per second.
    thetadot : ndarray (..., n)
        The gait's shape velocity at the samples' phases, per second
        (broadcastable against ``delta``).
    deltaddot : ndarray (..., n), optional
        Shape-acceleration offsets ``rddot - thetaddot(phi)``, per second
        squared; None (default) when no block reads accelerations.
    """

    delta: np.ndarray
    deltadot: np.ndarray
    thetadot: np.ndarray
    deltaddot: np.ndarray | None = None


class RegressorBlock(ABC):
    """A named group of design-matrix columns; see the module docstring.

    Subclasses set :attr:`kind` (the registry name) and implement
    :meth:`n_columns`, :meth:`features` and :meth:`labels`;
    ``needs_acceleration = True`` when :meth:`features` reads ``deltaddot``.

    Parameters
    ----------
    index : sequence of int, optional
        Restrict the block to these shape variables (distinct indices >= 0,
        e.g. the actuated joints); None (default) uses every shape variable.

    Raises
    ------
    InputError
        If ``index`` is empty, not integers, negative or repeated.
    """

    kind: ClassVar[str] = ""
    needs_acceleration: ClassVar[bool] = False

    def __init__(self, index: Sequence[int] | None = None):
        if index is not None:
            idx = np.asarray(index)
            if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer) or np.any(idx < 0):
                raise InputError(f"{type(self).__name__}: index must be a non-empty sequence of shape-variable "
                                 f"indices >= 0, got {index!r}")
            if len(set(idx.tolist())) != idx.size:
                raise InputError(f"{type(self).__name__}: index has repeated entries: {index!r}")
            index = tuple(int(i) for i in idx)
        self.index = index

    # -- what subclasses implement ---------------------------------------
    @abstractmethod
    def n_columns(self, n: int) -> int:
        """Number of columns for ``n`` shape variables.

        Parameters
        ----------
        n : int
            Number of shape variables.

        Returns
        -------
        int
        """

    @abstractmethod
    def features(self, x: LocalOffsets) -> np.ndarray:
        """Columns (..., n_columns) of the offsets ``x``.

        Parameters
        ----------
        x : LocalOffsets
            The offsets from the gait, batched over leading axes ``...``.

        Returns
        -------
        ndarray (..., n_columns)
        """

    @abstractmethod
    def labels(self, names: Sequence[str]) -> list[str]:
        """Readable column names, given the shape variables' names.

        Parameters
        ----------
        names : sequence of str
            One name per shape variable (``"r0"``, ``"r1"``, ...).

        Returns
        -------
        list of str
            One label per column, in column order.
        """

    # -- shared ------------------------------------------------------------
    def check(self, n: int) -> None:
        """Refuse an index that does not fit ``n`` shape variables.

        Parameters
        ----------
        n : int
            Number of shape variables of the data.

        Raises
        ------
        InputError
            If an index is ``n`` or more.
        """
        if self.index is not None and max(self.index) >= n:
            raise InputError(f"{self!r}: index {list(self.index)} does not fit {n} shape variables")

    def _pick(self, v: np.ndarray) -> np.ndarray:
        return v if self.index is None else v[..., list(self.index)]

    def _names(self, names: Sequence[str]) -> list[str]:
        return list(names) if self.index is None else [names[i] for i in self.index]

    def _m(self, n: int) -> int:
        return n if self.index is None else len(self.index)

    def to_dict(self) -> dict:
        """JSON-able description; :func:`block_from_dict` rebuilds the block."""
        return {"kind": self.kind, "index": None if self.index is None else list(self.index)}

    def __eq__(self, other):
        return type(other) is type(self) and other.to_dict() == self.to_dict()

    def __hash__(self):
        return hash((self.kind, self.index))

    def __repr__(self):
        return f"{type(self).__name__}()" if self.index is None else f"{type(self).__name__}(index={list(self.index)})"


def _outer(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """All products ``u_i v_j``, flattened i-major: (..., m_u * m_v)."""
    return (u[..., :, None] * v[..., None, :]).reshape(u.shape[:-1] + (-1,))


def _pair_labels(left: list[str], right: list[str], fmt: str) -> list[str]:
    return [fmt.format(a, b) for a in left for b in right]


class Constant(RegressorBlock):
    """The intercept: the output on the gait itself (``C`` of eq. 2.12)."""

    kind = "constant"

    def __init__(self):
        super().__init__(None)

    def n_columns(self, n):
        return 1

    def features(self, x):
        return np.ones(x.delta.shape[:-1] + (1,))

    def labels(self, names):
        return ["1"]

    def to_dict(self):
        return {"kind": self.kind}


class _Linear(RegressorBlock):
    """One offset vector itself (``delta``, ``deltadot`` or ``deltaddot``), optionally some components."""

    symbol: ClassVar[str] = ""

    def _vector(self, x: LocalOffsets) -> np.ndarray:
        return getattr(x, self.symbol)

    def n_columns(self, n):
        return self._m(n)

    def features(self, x):
        return self._pick(self._vector(x))

    def labels(self, names):
        return [f"{self.symbol}[{a}]" for a in self._names(names)]


class Delta(_Linear):
    """``delta_j``: first-order shape dependence of the on-gait output (``B`` of eq. 2.12)."""

    kind = symbol = "delta"


class DeltaDot(_Linear):
    """``deltadot_i``: the connection at the gait point (``A`` of eq. 2.12)."""

    kind = symbol = "deltadot"


class DeltaDotDelta(RegressorBlock):
    """``deltadot_i delta_j`` for all ``i, j`` (i-major): the connection's shape derivative ``dA_ij``.

    ``index`` restricts the velocities (``deltadot_u`` of eq. 4.20's
    ``B_r delta (x) deltadot_u``); every ``delta_j`` is kept.
    """

    kind = "deltadot_delta"

    def n_columns(self, n):
        return self._m(n) * n

    def features(self, x):
        return _outer(self._pick(x.deltadot), x.delta)

    def labels(self, names):
        return _pair_labels([f"deltadot[{a}]" for a in self._names(names)],
                            [f"delta[{b}]" for b in names], "{}*{}")


class _Symmetric(RegressorBlock):
    """Products ``u_a v_b`` over ``a <= b`` of one vector with itself (upper triangle, row by row)."""

    symbol: ClassVar[str] = ""

    def n_columns(self, n):
        m = self._m(n)
        return m * (m + 1) // 2

    def _vector(self, x: LocalOffsets) -> np.ndarray:
        raise NotImplementedError

    def features(self, x):
        u = self._pick(self._vector(x))
        a, b, _ = sym_pairs(u.shape[-1])
        return u[..., a] * u[..., b]

    def labels(self, names):
        sub = self._names(names)
        a, b, _ = sym_pairs(len(sub))
        return [f"{self.symbol}[{sub[i]}]*{self.symbol}[{sub[j]}]" for i, j in zip(a, b)]


class SymDeltaDelta(_Symmetric):
    """``delta_a delta_b`` (a <= b): the second-order shape dependence ``E = 1/2 d^2A/dr^2 thetadot``."""

    kind = "sym_delta_delta"
    symbol = "delta"

    def _vector(self, x):
        return x.delta


class SymDeltaDotDeltaDot(_Symmetric):
    """``deltadot_a deltadot_b`` (a <= b): quadratic velocity terms of the perturbed-Stokes correction."""

    kind = "sym_deltadot_deltadot"
    symbol = "deltadot"

    def _vector(self, x):
        return x.deltadot


class DeltaDDot(_Linear):
    """``deltaddot_i``: shape-acceleration terms of the perturbed-Stokes correction (DESIGN.md §3)."""

    kind = symbol = "deltaddot"
    needs_acceleration = True

    def _vector(self, x):
        if x.deltaddot is None:
            raise InputError(f"{self!r} needs shape accelerations (rddot); pass them to fit / predict")
        return x.deltaddot


class RecentredVelocityQuadratic(RegressorBlock):
    """``q_ab = w_ab (rdot_a rdot_b - thetadot_a thetadot_b)``, a <= b: the metric ``M_ab`` (eq. 2.14, recentred).

    ``w_ab`` is 1 on the diagonal and 2 off it, so the coefficients are the
    unique entries of the symmetric metric: ``sum_ab q_ab M_ab = rdot^T M
    rdot - thetadot^T M thetadot``.
    """

    kind = "recentred_velocity_quadratic"

    def __init__(self):
        super().__init__(None)

    def n_columns(self, n):
        return n * (n + 1) // 2

    def features(self, x):
        a, b, w = sym_pairs(x.delta.shape[-1])
        rd = x.deltadot + x.thetadot
        td = np.broadcast_to(x.thetadot, rd.shape)
        return w * (rd[..., a] * rd[..., b] - td[..., a] * td[..., b])

    def labels(self, names):
        a, b, _ = sym_pairs(len(names))
        return [f"M[{names[i]},{names[j]}]" for i, j in zip(a, b)]

    def to_dict(self):
        return {"kind": self.kind}


class RecentredVelocityQuadraticDelta(RecentredVelocityQuadratic):
    """``q_ab delta_j`` (ab-major): the metric's shape derivative ``dM_abj`` (eq. 2.14)."""

    kind = "recentred_velocity_quadratic_delta"

    def n_columns(self, n):
        return n * (n + 1) // 2 * n

    def features(self, x):
        return _outer(super().features(x), x.delta)

    def labels(self, names):
        return _pair_labels(super().labels(names), [f"delta[{b}]" for b in names], "{}*{}")


#: Block kinds by registry name (read through :func:`block_from_dict`).
BLOCKS: dict[str, type[RegressorBlock]] = {}


def register_block(cls: type[RegressorBlock]) -> type[RegressorBlock]:
    """Add a block class to :data:`BLOCKS` so model files can name it (usable as a decorator).

    Parameters
    ----------
    cls : type
        A :class:`RegressorBlock` subclass with a non-empty ``kind``.

    Returns
    -------
    type
        ``cls``.

    Raises
    ------
    InputTypeError
        If ``cls`` is not such a subclass.
    InputError
        If another class holds its kind.
    """
    if not (isinstance(cls, type) and issubclass(cls, RegressorBlock)) or not cls.kind:
        raise InputTypeError(f"register_block: expected a RegressorBlock subclass with a kind, got {cls!r}")
    if BLOCKS.get(cls.kind, cls) is not cls:
        raise InputError(f"register_block: the kind {cls.kind!r} is taken by {BLOCKS[cls.kind].__name__}")
    BLOCKS[cls.kind] = cls
    return cls


for _cls in (Constant, Delta, DeltaDot, DeltaDotDelta, SymDeltaDelta, DeltaDDot, SymDeltaDotDeltaDot,
             RecentredVelocityQuadratic, RecentredVelocityQuadraticDelta):
    register_block(_cls)


def block_from_dict(spec) -> RegressorBlock:
    """Rebuild a block from :meth:`RegressorBlock.to_dict` (only registered kinds).

    Parameters
    ----------
    spec : dict
        ``{"kind": ..., "index": ...}`` as :meth:`RegressorBlock.to_dict` wrote it.

    Returns
    -------
    RegressorBlock

    Raises
    ------
    InputError
        For an unregistered kind or a field other than ``kind`` and ``index``.
    """
    if not isinstance(spec, dict) or spec.get("kind") not in BLOCKS:
        raise InputError(f"block_from_dict: unknown regressor block {spec!r}; known kinds: {sorted(BLOCKS)}")
    cls = BLOCKS[spec["kind"]]
    extra = sorted(set(spec) - {"kind", "index"})
    if extra:
        raise InputError(f"block_from_dict: unexpected fields {extra} for block {spec['kind']!r}")
    if "index" in spec and spec["index"] is not None:
        return cls(index=spec["index"])
    return cls()
