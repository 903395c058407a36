"""Phase-local models of shape-underactuated dissipative systems (SUDS, thesis §4.1.3–4.1.6).

A SUDS moves in the Stokes regime (``xi = A(r) rdot``, joint wrenches
``tau = -M(r) rdot``, eqs. 4.2–4.3) with some joints actuated (``u``) and the
others passive (``p``), the passive ones loaded by linear springs and dampers
(``f(r, rdot) = f_o(r) + F(r) rdot``, eq. 4.10). The passive rows of the force
balance then give ``rdot_p`` affine in ``rdot_u`` (eq. 4.14), and with the
connection the body velocity too (eq. 4.13): at every shape ``r``

    (xi, rdot_p) = C~(r) + B(r) rdot_u                                 (eq. 4.16)

Expanding about the gait, ``r = theta + delta``, and folding the gait's own
velocity into the intercepts (eqs. 4.17–4.19) gives the regression at each
phase (eq. 4.20)

    (xi, rdot_p) ~ C + C_r delta + B deltadot_u + B_r delta (x) deltadot_u,

every shape offset ``delta`` (actuated and passive) but only the *actuated*
velocity offsets ``deltadot_u``: per output ``(1 + n) + n_u (1 + n)``
unknowns, ``O(n n_u)`` (§4.1.4.1), against ``1 + 2n + n^2`` for the general
first-order model in ``(delta, deltadot)`` and ``O(n^2)`` for the second-order
one. :func:`suds_blocks` is that block list and :class:`SUDSModel` the
:class:`~geogait.models.PhaseLocalModel` with it and the outputs
``("body_velocity", "passive_rdot")``; :func:`linear_blocks`,
:func:`general_first_order_blocks` and :func:`general_second_order_blocks` are
the comparison designs of §4.1.4.1 (with every joint's velocity by default,
or restricted with ``velocities=``).

Stiff passive joints. When the springs relax much faster than a cycle (the
Purcell cases: ``k / M_pp`` ~ 7e2 to 8e3 per second) the passive offsets
``delta_p`` are almost a linear function of ``(delta_u, deltadot_u)``, and
``rdot_p`` lives in what little is left: the local designs are numerically
rank-deficient (give ``ridge > 0``, e.g. 1e-6) and their large, nearly
cancelling coefficients vary quickly with phase, so a finer phase grid and a
higher Fourier order over phase predict much better than the defaults
(``geogait.experiments.fig4_1`` uses 96 phases, order 47).

Reading the coefficients back as eq. 4.16 (:meth:`SUDSModel.affine_map`): with
``rdot_u = thetadot_u + deltadot_u`` the regression is
``[C + C_r delta - B(r) thetadot_u] + B(r) rdot_u`` with ``B(r) = B + B_r delta``,
so the estimate of ``B(r)`` is ``B + B_r delta`` and that of ``C~(r)`` is
``C + C_r delta - B(r) thetadot_u`` (to first order in ``delta``).

Quality (§4.1.6, eq. 4.32). The baseline is the template: the phase average of
each output (:class:`~geogait.models.PhaseAverageModel`, a Fourier series of
the observed quantity over phase; :func:`fit_template`). Eq. 4.32 is the
absolute-error form

    Gamma_* = 1 - sum_i |*_D - *| / sum_i |*_T - *|,

so we use :func:`~geogait.models.gamma_abs` (not the RMS form of §4.2.4).
:func:`gamma_by_output` reports it per component and *pooled* over the
components of an output (``|.|`` read as the 1-norm of the vector: absolute
errors summed over samples and components), which is the single number per
quantity (``* = xi``, ``* = rdot_p``) of Fig. 4.1.

Ground truth (for comparison code only: it reads the plant, which the
estimator never does): :func:`true_affine_map` evaluates eq. 4.16 from a
:class:`~geogait.systems.PassiveJointPlant`'s metric, connection, springs and
dampers, and :func:`suds_torques` the joint torques of eqs. 4.3 and 4.15.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from geogait.errors import InputError, InputTypeError, refuse_unknown
from geogait.models.blocks import Constant, Delta, DeltaDot, DeltaDotDelta, RegressorBlock, SymDeltaDelta, SymDeltaDotDeltaDot
from geogait.models.local import _FIT_OPTIONS, _MODEL_OPTIONS, PhaseLocalModel, register_model
from geogait.models.quality import PhaseAverageModel, gamma_abs
from geogait.models.suds_truth import SudsTorques, suds_torques, true_affine_map

__all__ = [
    "SUDSModel", "SUDSCoefficients", "suds_blocks", "linear_blocks", "general_first_order_blocks",
    "general_second_order_blocks", "n_unknowns", "suds_unknowns", "fit_template", "gamma_split", "gamma_by_output", "true_affine_map", "SudsTorques",
    "suds_torques", "SUDS_OUTPUTS",
]

#: The outputs of eq. 4.20: the body velocity (xi, "g-ring") and the passive joints' velocities.
SUDS_OUTPUTS = ("body_velocity", "passive_rdot")


def _actuated_indices(actuated, n: int | None, who: str) -> tuple[int, ...]:
    """Actuated joints as sorted indices, from a bool mask (n,) or indices."""
    a = np.asarray(actuated)
    if a.dtype == bool:
        if a.ndim != 1 or (n is not None and a.size != n):
            raise InputError(f"{who}: an actuated mask must have one entry per shape variable "
                             f"({n}), got shape {a.shape}")
        idx = np.flatnonzero(a)
    else:
        if a.ndim != 1 or a.size == 0 or not np.issubdtype(a.dtype, np.integer):
            raise InputError(f"{who}: actuated must be a bool mask or a non-empty sequence of joint "
                             f"indices, got {actuated!r}")
        idx = np.unique(a)
        if idx.size != a.size:
            raise InputError(f"{who}: actuated has repeated joints: {actuated!r}")
    if idx.size == 0:
        raise InputError(f"{who}: at least one joint must be actuated, got {actuated!r}")
    if idx.min() < 0 or (n is not None and idx.max() >= n):
        raise InputError(f"{who}: actuated joints {idx.tolist()} do not fit {n} shape variables")
    return tuple(int(i) for i in idx)


# --------------------------------------------------------------------------
# designs
# --------------------------------------------------------------------------

def suds_blocks(n: int, actuated) -> tuple[RegressorBlock, ...]:
    """Eq. 4.20's design ``[1, delta, deltadot_u, deltadot_u (x) delta]`` for ``n`` shape variables.

    ``actuated`` is a bool mask (n,) or the actuated joints' indices. Columns:
    ``C`` (1), ``C_r`` (n, every shape offset), ``B`` (n_u, actuated velocity
    offsets only) and ``B_r`` (n_u * n, ``deltadot_u[i] * delta[j]``, i-major):
    ``(1 + n) + n_u (1 + n)`` unknowns per output.

    Parameters
    ----------
    n : int
        Number of shape variables (positive integer).
    actuated : array_like of bool (n,) or of int
        The actuated joints, as a mask or as distinct indices below ``n``.

    Returns
    -------
    tuple of RegressorBlock

    Raises
    ------
    InputError
        For a bad ``n``, or an ``actuated`` that is empty, repeated or does not fit ``n``.
    """
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InputError(f"suds_blocks: n must be a positive integer, got {n!r}")
    idx = list(_actuated_indices(actuated, int(n), "suds_blocks"))
    return (Constant(), Delta(), DeltaDot(index=idx), DeltaDotDelta(index=idx))


def _velocity_index(velocities, who):
    if velocities is None:
        return None
    v = np.asarray(velocities)
    if v.dtype == bool:
        v = np.flatnonzero(v)
    return [int(i) for i in v]


def linear_blocks(velocities=None) -> tuple[RegressorBlock, ...]:
    """§4.1.4.1 (1) as printed: linear in ``(delta, deltadot)``, ``[1, delta, deltadot]``: ``O(n)`` unknowns.

    ``velocities`` (indices or bool mask) restricts ``deltadot`` to some joints
    (the actuated ones: ``1 + n + n_u`` unknowns); None keeps every joint.

    Parameters
    ----------
    velocities : array_like of int or bool (n,), optional
        The joints whose velocity offsets ``deltadot`` enter (indices or a
        bool mask); None (default) keeps every joint.

    Returns
    -------
    tuple of RegressorBlock
    """
    v = _velocity_index(velocities, "linear_blocks")
    return (Constant(), Delta(), DeltaDot(index=v))


def general_first_order_blocks(velocities=None) -> tuple[RegressorBlock, ...]:
    """The general first-order model in ``(delta, deltadot)``: ``[1, delta, deltadot, deltadot (x) delta]``.

    With every joint's velocity (``velocities=None``, the default) this is
    eq. 2.13's design, ``1 + 2n + n^2`` unknowns per output. Note that it then
    takes the passive joints' velocities as *inputs*: fitted to
    ``rdot_p`` it contains the output among its regressors (``rdot_p =
    thetadot_p + deltadot_p``), and for ``xi = A(r) rdot`` it is the Stokes
    connection model, so it is a reference that knows more than a controller
    does, not a causal model of the passive response. ``velocities`` =
    the actuated joints gives eq. 4.20 exactly.

    Parameters
    ----------
    velocities : array_like of int or bool (n,), optional
        The joints whose velocity offsets ``deltadot`` enter (indices or a
        bool mask); None (default) keeps every joint.

    Returns
    -------
    tuple of RegressorBlock
    """
    v = _velocity_index(velocities, "general_first_order_blocks")
    return (Constant(), Delta(), DeltaDot(index=v), DeltaDotDelta(index=v))


def general_second_order_blocks(velocities=None) -> tuple[RegressorBlock, ...]:
    """§4.1.4.1 (3): the first-order model plus ``sym(delta (x) delta)`` and ``sym(deltadot (x) deltadot)``.

    ``1 + 2n + n^2 + n (n + 1)`` unknowns per output with every joint's
    velocity (default; see :func:`general_first_order_blocks` for what that
    implies); ``velocities`` restricts ``deltadot`` to some joints.

    Parameters
    ----------
    velocities : array_like of int or bool (n,), optional
        The joints whose velocity offsets ``deltadot`` enter (indices or a
        bool mask); None (default) keeps every joint.

    Returns
    -------
    tuple of RegressorBlock
    """
    v = _velocity_index(velocities, "general_second_order_blocks")
    return general_first_order_blocks(v) + (SymDeltaDelta(), SymDeltaDotDeltaDot(index=v))


def n_unknowns(blocks: Sequence[RegressorBlock], n: int) -> int:
    """Unknowns per output (design columns) of a block list for ``n`` shape variables.

    Parameters
    ----------
    blocks : sequence of RegressorBlock
        The design.
    n : int
        Number of shape variables.

    Returns
    -------
    int
    """
    return int(sum(b.n_columns(n) for b in blocks))


def suds_unknowns(n: int, n_actuated: int) -> int:
    """``(1 + n) + n_u (1 + n)``: the unknowns per output of eq. 4.20 (closed form of :func:`suds_blocks`).

    Parameters
    ----------
    n : int
        Number of shape variables.
    n_actuated : int
        Number of actuated joints, n_u.

    Returns
    -------
    int
    """
    return (1 + n) + n_actuated * (1 + n)


# --------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class SUDSCoefficients:
    """The coefficients of eq. 4.20 at some phases (leading axes ``...``), k outputs.

    Output rows are the model's outputs in order (body-velocity components,
    then the passive joints' velocities).

    Attributes
    ----------
    C : ndarray (..., k)
        ``C~(theta) + B(theta) thetadot_u`` (eq. 4.18): the outputs on the gait.
    C_r : ndarray (..., k, n)
        First-order shape dependence of ``C`` (eq. 4.19), per unit of shape.
    B : ndarray (..., k, n_u)
        ``B(theta)``: the affine map's linear part (eq. 4.16), per unit of actuated shape velocity.
    B_r : ndarray (..., k, n_u, n)
        ``B_r[k, i, j] = d B^k_i / d r_j``.
    """

    C: np.ndarray  # (..., k)            C~(theta) + B(theta) thetadot_u (eq. 4.18)
    C_r: np.ndarray  # (..., k, n)       first-order shape dependence of C (eq. 4.19)
    B: np.ndarray  # (..., k, n_u)       B(theta): the affine map's linear part (eq. 4.16)
    B_r: np.ndarray  # (..., k, n_u, n)  B_r[k, i, j] = d B^k_i / d r_j


@register_model
class SUDSModel(PhaseLocalModel):
    """Phase-local SUDS model (eq. 4.20); outputs body velocity and passive shape velocity.

    Parameters
    ----------
    actuated : bool mask (n,), sequence of joint indices, or None
        The actuated joints (keyword-only). None (default): :meth:`fit` takes them from the
        trajectory (``Trajectory.actuated_mask``; a source that drives a
        :class:`~geogait.systems.PassiveJointPlant` records it). Needed here
        for :meth:`fit_arrays`. Given here and at fit time, they must agree.
    outputs : str or sequence of str
        Default :data:`SUDS_OUTPUTS`. ``"body_velocity"`` or ``"passive_rdot"``
        alone are fine too (the design does not depend on the outputs).
    **options
        The keyword-only options of :class:`~geogait.models.PhaseLocalModel`:
        ``outputs`` (above), ``n_phases``, ``order``, ``radius_scale``,
        ``delta_max``, ``phase_window``, ``min_samples_factor``, ``ridge``.

    Raises
    ------
    InputTypeError
        If ``blocks`` is given (the design is eq. 4.20).
    UnknownOptionError
        For any other name that is not an option.
    InputError
        For an ``actuated`` that is empty or repeated, or an option out of its range.

    Fitted attributes, beyond :class:`~geogait.models.PhaseLocalModel`'s:
    ``actuated_`` (tuple of the actuated joints' indices). The configuration
    and the fitted state are JSON-describable (:meth:`to_state`), and the kind
    ``"SUDSModel"`` is registered, so model files reload it.
    """

    kind = "SUDSModel"
    default_outputs = SUDS_OUTPUTS

    def __init__(self, *, actuated=None, **options):
        if "blocks" in options:
            raise InputTypeError("SUDSModel: the design is eq. 4.20 (suds_blocks); for another block list use "
                                 "PhaseLocalModel(blocks=...), e.g. general_first_order_blocks()")
        refuse_unknown("SUDSModel", options, _MODEL_OPTIONS + ("actuated",))
        super().__init__(**options)
        self.actuated = None if actuated is None else _actuated_indices(actuated, None, "SUDSModel")
        self._pending: tuple[int, ...] | None = None

    def config(self) -> dict:
        cfg = super().config()
        del cfg["blocks"]
        return dict(cfg, actuated=None if self.actuated is None else list(self.actuated))

    def with_options(self, **changes) -> "SUDSModel":
        """An unfitted copy with some options changed; a fitted model's copy keeps its actuated joints.

        Parameters
        ----------
        **changes
            Constructor arguments to replace (``actuated`` and the keys of :meth:`config`).

        Returns
        -------
        SUDSModel
            A new unfitted model.

        Raises
        ------
        UnknownOptionError
            For a name the constructor does not take.
        """
        if self.actuated is None and getattr(self, "actuated_", None) is not None:
            changes.setdefault("actuated", list(self.actuated_))
        return super().with_options(**changes)

    def __repr__(self):
        act = "from the trajectory" if self.actuated is None else list(self.actuated)
        return f"SUDSModel(actuated={act}, outputs={list(self.outputs)}, n_phases={self.n_phases})"

    def default_blocks(self, n):
        """Eq. 4.20's design for ``n`` shape variables and the actuated joints (:func:`suds_blocks`).

        Parameters
        ----------
        n : int
            Number of shape variables.

        Returns
        -------
        tuple of RegressorBlock

        Raises
        ------
        InputError
            When the actuated joints are not known yet.
        """
        act = self._pending if self._pending is not None else self.actuated
        if act is None:
            act = getattr(self, "actuated_", None)
        if act is None:
            raise InputError("SUDSModel: the actuated joints are unknown; fit(trajectory, ...) reads them from "
                             "a trajectory with joint roles (Trajectory(actuated=...)), or pass "
                             "SUDSModel(actuated=[...]) to use fit_arrays")
        return suds_blocks(n, list(act))

    def _needs_acceleration(self, n: int) -> bool:
        return False

    def fit(self, trajectory, phase=None, gait=None) -> "SUDSModel":
        """Fit to ``trajectory``'s :attr:`outputs`; the actuated joints come from its joint roles.

        Parameters
        ----------
        trajectory : Trajectory
            The training trial, with joint roles (``Trajectory(actuated=...)``).
        phase, gait : optional
            As :meth:`PhaseLocalModel.fit`: both given, or both estimated from ``trajectory``.

        Returns
        -------
        SUDSModel
            ``self``, fitted.

        Raises
        ------
        InputError
            When the configured actuated joints disagree with the trajectory's.
        """
        phase, gait = self._phase_and_gait(trajectory, phase, gait, "SUDSModel.fit")
        mask = trajectory.actuated_mask
        act = tuple(int(i) for i in np.flatnonzero(mask))
        if self.actuated is not None and act != self.actuated:
            raise InputError(f"SUDSModel.fit: the model was configured with actuated joints {list(self.actuated)} "
                             f"but the trajectory's are {list(act)}")
        y, names = self.output_data(trajectory)
        return self.fit_arrays(phase, trajectory.r, trajectory.rdot, y, gait, output_names=names,
                               group=trajectory.group, actuated=act)

    def fit_arrays(self, phase, r, rdot, y, gait, *, actuated=None, **kwargs) -> "SUDSModel":
        """Fit from plain arrays (see :meth:`PhaseLocalModel.fit_arrays`); ``actuated`` as the constructor's.

        Parameters
        ----------
        phase : array_like (T,)
            Phase of each sample, radians.
        r : array_like (T, n)
            Shapes (radians for joint angles).
        rdot : array_like (T, n)
            Shape velocities, per second.
        y : array_like (T, k)
            The outputs stacked as :attr:`outputs` (body velocity, then the passive joints' velocities).
        gait : GaitEstimate
            The gait estimate the offsets are taken from.
        actuated : array_like of bool (n,) or of int, optional
            The actuated joints (keyword-only); default the constructor's. Both
            given, they must agree.
        **kwargs
            The keyword-only arguments of :meth:`PhaseLocalModel.fit_arrays`:
            ``rddot``, ``output_names``, ``group``, ``sample_weight``.

        Returns
        -------
        SUDSModel
            ``self``, fitted.

        Raises
        ------
        UnknownOptionError
            For a keyword :meth:`PhaseLocalModel.fit_arrays` does not take.
        InputError
            When the actuated joints are unknown, do not fit ``r`` or disagree
            with the constructor's, or as :meth:`PhaseLocalModel.fit_arrays`.
        ModelFitError
            As :meth:`PhaseLocalModel.fit_arrays`.
        """
        refuse_unknown("SUDSModel.fit_arrays", kwargs, _FIT_OPTIONS + ("actuated",))
        n = np.shape(r)[-1] if np.ndim(r) == 2 else None
        if actuated is None:
            actuated = self.actuated
        if actuated is None:
            self.default_blocks(n or 1)  # raises the error that explains what to pass
        act = _actuated_indices(actuated, n, "SUDSModel.fit")
        if self.actuated is not None and act != self.actuated:
            raise InputError(f"SUDSModel.fit: actuated={list(act)} disagrees with the configured "
                             f"{list(self.actuated)}")
        self._pending = act
        try:
            super().fit_arrays(phase, r, rdot, y, gait, **kwargs)
        finally:
            self._pending = None
        self.actuated_ = act
        return self

    def _extra_state(self) -> dict:
        return {"actuated": list(self.actuated_)}

    def _restore_extra(self, extra: dict) -> None:
        act = extra.get("actuated")
        if act is None:  # recover them from the stored design
            act = self.blocks_[2].index
        self.actuated_ = _actuated_indices(list(act), self.shape_dim, "SUDSModel.from_state")
        if self.blocks_ != suds_blocks(self.shape_dim, list(self.actuated_)):
            raise InputError(f"SUDSModel.from_state: the stored design {list(self.blocks_)} is not eq. 4.20 "
                             f"for actuated joints {list(self.actuated_)}")

    # -- coefficients ----------------------------------------------------------
    @property
    def n_actuated_(self) -> int:
        self._require_fitted()
        return len(self.actuated_)

    def _unpack(self, beta) -> SUDSCoefficients:
        n, nu = self.shape_dim, self.n_actuated_
        lead = beta.shape[:-1]
        return SUDSCoefficients(C=beta[..., 0], C_r=beta[..., 1:1 + n], B=beta[..., 1 + n:1 + n + nu],
                                B_r=beta[..., 1 + n + nu:].reshape(lead + (nu, n)))

    @property
    def local_(self) -> SUDSCoefficients:
        """The per-phase (unsmoothed) coefficients, leading axis the M fitted phases."""
        return self._unpack(self.beta_)

    def coefficients(self, phase) -> SUDSCoefficients:
        """Fourier-interpolated coefficients of eq. 4.20 at phases (...).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        SUDSCoefficients
            With leading axes ``...``.
        """
        return self._unpack(self._coef(phase))

    def affine_map(self, phase, r=None) -> tuple[np.ndarray, np.ndarray]:
        """The model's eq. 4.16 at shapes ``r`` (..., n) near the gait at phases (...): ``(C~ (..., k), B (..., k, n_u))``.

        ``B(r) = B + B_r delta`` and ``C~(r) = C + C_r delta - B(r) thetadot_u``
        (module docstring). ``r=None`` evaluates on the gait (``delta = 0``).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.
        r : array_like (..., n), optional
            Shapes near the gait (radians for joint angles); None (default) is the gait itself.

        Returns
        -------
        C : ndarray (..., k)
            The estimate of ``C~(r)``.
        B : ndarray (..., k, n_u)
            The estimate of ``B(r)``.
        """
        phase = np.asarray(phase, dtype=float)
        c = self.coefficients(phase)
        theta = self.gait_.theta(phase)
        d = np.zeros_like(theta) if r is None else np.asarray(r, dtype=float) - theta
        Br = c.B + np.einsum("...kij,...j->...ki", c.B_r, d)
        td_u = self.gait_.theta_dot(phase)[..., list(self.actuated_)]
        Ct = c.C + np.einsum("...kj,...j->...k", c.C_r, d) - np.einsum("...ki,...i->...k", Br, td_u)
        return Ct, Br

    def template(self, phase) -> np.ndarray:
        """The prediction on the gait itself (every offset zero): C(phi), (..., k).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.

        Returns
        -------
        ndarray (..., k) or (...)
            The outputs on the gait ((...) for a scalar-output model).
        """
        y = self._coef(phase)[..., 0]
        return y[..., 0] if self.scalar_output_ else y


# --------------------------------------------------------------------------
# the template baseline and Gamma (eq. 4.32)
# --------------------------------------------------------------------------

def _output_parts(outputs, trajectory):
    """Values (T, k) of each named output channel of a trajectory, in order."""
    from geogait.models.local import OUTPUT_CHANNELS

    parts = {}
    for name in outputs:
        if name not in OUTPUT_CHANNELS:
            raise InputError(f"unknown output channel {name!r}; choose from {sorted(OUTPUT_CHANNELS)}")
        v, names = OUTPUT_CHANNELS[name](trajectory)
        parts[name] = (np.asarray(v, dtype=float).reshape(len(trajectory.t), -1), list(names))
    return parts


def fit_template(phase, trajectory, outputs=SUDS_OUTPUTS, *, order: int | None = None) -> PhaseAverageModel:
    """The template (phase-average) baseline of Gamma: a Fourier series over phase of the stacked ``outputs``.

    ``phase`` (T,) is the training trajectory's phase; ``outputs`` names
    channels of :data:`~geogait.models.local.OUTPUT_CHANNELS` (default body
    velocity, then passive shape velocity: the order of :class:`SUDSModel`'s
    outputs). ``order`` is the series' order (default that of
    :class:`~geogait.models.PhaseAverageModel`).

    Parameters
    ----------
    phase : array_like (T,)
        Phase of each sample of ``trajectory``, radians.
    trajectory : Trajectory
        The training trial.
    outputs : str or sequence of str
        Output channels, stacked in order (default :data:`SUDS_OUTPUTS`).
    order : int, optional
        Fourier order of the series (keyword-only; default :data:`~geogait.models.quality.PHASE_AVERAGE_ORDER`).

    Returns
    -------
    PhaseAverageModel
        Fitted.

    Raises
    ------
    InputError
        For an unknown output channel or one the trajectory lacks.
    """
    parts = _output_parts((outputs,) if isinstance(outputs, str) else tuple(outputs), trajectory)
    y = np.concatenate([v for v, _ in parts.values()], axis=1)
    model = PhaseAverageModel() if order is None else PhaseAverageModel(order)
    return model.fit(np.asarray(phase, dtype=float), y)


def gamma_split(pred, truth, base, sizes) -> dict:
    """Eq. 4.32 (:func:`~geogait.models.gamma_abs`) of stacked outputs, split into named groups of columns.

    ``pred``, ``truth``, ``base`` (T, k); ``sizes`` maps each output's name to
    its number of columns, in column order (e.g. ``{"body_velocity": 3,
    "passive_rdot": 1}``), or to ``(count, names)``. Returns
    ``{name: {"names": [...], "per_component": [...], "pooled": float}}``;
    ``pooled`` sums the absolute errors over samples *and* components.

    Parameters
    ----------
    pred : array_like (T, k)
        The model's predictions.
    truth : array_like (T, k)
        The measured values.
    base : array_like (T, k)
        The template's (baseline's) predictions.
    sizes : dict
        Output name -> number of columns, or ``(count, names)``, in column order.

    Returns
    -------
    dict
        Per output name: ``{"names", "per_component", "pooled"}``.

    Raises
    ------
    InputError
        For arrays of different or non-2-D shapes, or sizes that do not add up to k.
    """
    pred, truth, base = (np.asarray(x, dtype=float) for x in (pred, truth, base))
    if pred.ndim != 2 or not (pred.shape == truth.shape == base.shape):
        raise InputError(f"gamma_split: pred, truth and base must be (T, k) arrays of one shape, got "
                         f"{pred.shape}, {truth.shape}, {base.shape}")
    spec = {}
    for name, v in sizes.items():
        count, names = (v[0], list(v[1])) if isinstance(v, (tuple, list)) else (v, None)
        spec[name] = (int(count), names or [f"{name}[{i}]" for i in range(int(count))])
    if sum(c for c, _ in spec.values()) != pred.shape[1]:
        raise InputError(f"gamma_split: the sizes {sizes!r} add up to {sum(c for c, _ in spec.values())} columns, "
                         f"the arrays have {pred.shape[1]}")
    out, start = {}, 0
    for name, (count, names) in spec.items():
        sl = slice(start, start + count)
        start = sl.stop
        p, t, b = pred[:, sl], truth[:, sl], base[:, sl]
        out[name] = {"names": names, "per_component": gamma_abs(p, t, b).tolist(),
                     "pooled": float(gamma_abs(p.reshape(-1, 1), t.reshape(-1, 1), b.reshape(-1, 1))[0])}
    return out


def gamma_by_output(model, template: PhaseAverageModel, trajectory, phase) -> dict:
    """Eq. 4.32 of ``model`` against ``template`` on ``trajectory`` (e.g. held-out cycles) at ``phase``.

    ``model`` is any fitted :class:`~geogait.models.PhaseLocalModel` (its
    :meth:`predict` from the trajectory's ``r``, ``rdot``) with outputs stacked
    like the template's (:func:`fit_template`). Truth is the trajectory's own
    channels. Returns :func:`gamma_split`'s dict, one entry per output.

    Parameters
    ----------
    model : PhaseLocalModel
        A fitted model.
    template : PhaseAverageModel
        The fitted baseline (:func:`fit_template`) of the same stacked outputs.
    trajectory : Trajectory
        The data scored (e.g. held-out cycles).
    phase : array_like (T,)
        Phase of each sample of ``trajectory``, radians.

    Returns
    -------
    dict
        As :func:`gamma_split`.
    """
    parts = _output_parts(tuple(model.outputs), trajectory)
    truth = np.concatenate([v for v, _ in parts.values()], axis=1)
    phase = np.asarray(phase, dtype=float)
    pred = np.asarray(model.predict(phase, trajectory.r, trajectory.rdot), dtype=float).reshape(truth.shape)
    base = np.asarray(template.predict(phase), dtype=float).reshape(truth.shape)
    return gamma_split(pred, truth, base, {name: (v.shape[1], names) for name, (v, names) in parts.items()})
