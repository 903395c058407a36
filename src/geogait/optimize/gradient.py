"""What the fitted models predict for nearby gaits, their gradients, and the Mahalanobis step (thesis §2.6).

:class:`GaitModel` evaluates parametrised candidate gaits through one gait's
fitted phase-local models (eq. 2.12's connection and eq. 2.14's metric, or
the SUDS model of eq. 4.20 for passive joints);
:func:`finite_difference_gradient` and :func:`chain_gradient` give the
objective's gradient in the parameters; :func:`mahalanobis_step` finds the
step ``alpha`` at which the Mahalanobis distance of eq. 2.22 reaches the
threshold (thesis §2.6.2). The standard errors of measured objectives by
batch means are here too.
"""

from __future__ import annotations

import numpy as np

from geogait.errors import GeogaitError
from geogait.optimize.objectives import LibraryObjective, Objective, as_library
from geogait.optimize.parametrize import GaitParametrization
from geogait.optimize.predict import model_phases, predict_cycle, predict_suds_cycle
from geogait.optimize.steps import DEFAULT_RTOL, DEFAULT_THRESHOLD
from geogait.phase.gait import mahalanobis_distance

__all__ = ["GaitModel", "ModelObjective", "finite_difference_gradient", "chain_gradient", "mahalanobis_step",
           "StepSearchError", "SUDS_MODEL", "DEFAULT_N_PHASES", "DEFAULT_FD_STEP", "MAX_STEP_ALPHA",
           "MOTION_FD_STEP", "SE_BATCHES"]

#: The name in ``FittedModels.extra`` of the SUDS model (eq. 4.20) fitted to trials with passive joints.
SUDS_MODEL = "suds"
#: Phases at which candidate gaits are sampled for prediction and for Z (rectangle rule; 128 resolves
#: the 30-bump gaits' harmonics).
DEFAULT_N_PHASES = 128
#: Step of the central finite-difference gradient in parameter units (radians for amplitudes and bumps).
DEFAULT_FD_STEP = 1e-4
#: Contiguous batches of cycles for the standard error of a trial's objective.
SE_BATCHES = 6
#: Largest step ``alpha`` along a direction that :func:`mahalanobis_step` searches: a direction along
#: which Z(alpha) stays below the threshold up to here does not move the gait (StepSearchError). The
#: other step rules record ``|dp|``, at most 2 MAX_CHECKPOINT_PARAMETER sqrt(P), far below it; so a
#: record's ``step_size`` beyond it was not written by the optimizer.
MAX_STEP_ALPHA = 1e12


class StepSearchError(GeogaitError, RuntimeError):
    """The Mahalanobis step search found no step reaching the threshold along the direction."""



class GaitModel:
    """What one gait's fitted models predict for parametrised candidate gaits.

    ``offset`` is the commanded-minus-estimated phase offset: a gait with
    parameters ``p`` is sampled at commanded phases ``psi_j = 2 pi j / N``,
    which are model phases ``psi_j - offset``, so every cycle starts at the
    commanded gait's phase 0 as it does on the robot and in the oracle.

    ``command`` is ``(command_map, p_base)``: a learned
    :class:`~geogait.optimize.command_map.CommandMap` and the commanded parameters of
    the trial the models were fitted around. Candidates are then evaluated
    at the gait the plant will *execute*, ``theta + L(commanded -
    commanded_base)`` (:meth:`~geogait.optimize.command_map.CommandMap.predict_change`),
    where ``theta`` is the models' own estimate of the executed gait: the
    base gait is predicted exactly where the models are centred. None, or an
    identity map, evaluates the commanded gait.

    A plant with passive joints (thesis §4.1): the parameters are those of
    the actuated joints' gait (:attr:`gait` is the estimate of those joints,
    whose noise bounds the steps), and when the fitted models include a
    :class:`~geogait.models.SUDSModel` (``fitted.extra["suds"]``) the
    passive joints' periodic response, the body motion and the cost are
    predicted through it (:func:`~geogait.optimize.predict.predict_suds_cycle`).

    Parameters
    ----------
    fitted : FittedModels
        One trial's fitted models (:class:`~geogait.models.FittedModels`: gait estimate, connection, metric,
        and ``extra`` models such as ``"suds"``).
    parametrization : GaitParametrization
        The family of the candidate (commanded) gaits.
    offset : float, default 0
        Commanded minus estimated phase, rad.
    n_phases : int, default DEFAULT_N_PHASES (128)
        Phases ``psi_j = 2 pi j / n_phases`` each candidate is sampled at.
    command : tuple of (CommandMap, array_like), optional
        ``(command_map, p_base)`` as above: the learned map and the commanded parameters (P,) of the trial
        the models were fitted around; default None (candidates are evaluated as commanded).
    """

    def __init__(self, fitted, parametrization: GaitParametrization, *, offset: float = 0.0,
                 n_phases: int = DEFAULT_N_PHASES, command=None):
        self.fitted, self.parametrization = fitted, parametrization
        self.gait = getattr(fitted, "command_gait", fitted.gait)
        self.suds = fitted.extra.get(SUDS_MODEL) if getattr(fitted, "extra", None) else None
        self.offset, self.phases = float(offset), model_phases(n_phases)
        self.command = None
        if command is not None and not command[0].is_identity:
            cmap, p_base = command
            psi, phi = self.phases, self.phases - self.offset
            self.command = (cmap, parametrization.shapes(p_base, psi), self.gait(phi),
                            parametrization.phase_derivative(p_base, psi), self.gait.theta.derivative(1)(phi))

    def shapes(self, p):
        """The shapes (..., N, n) and phase derivatives the plant will execute for parameters (..., P).

        Parameters
        ----------
        p : array_like, shape (..., P)
            Commanded parameters; leading axes are a batch.

        Returns
        -------
        tuple of numpy.ndarray
            ``(r, dr)``, each (..., N, n): joint angles (rad) and their phase derivatives (rad per rad).
        """
        psi = self.phases
        r, dr = self.parametrization.shapes(p, psi), self.parametrization.phase_derivative(p, psi)
        if self.command is None:
            return r, dr
        cmap, c0, e0, dc0, de0 = self.command
        return cmap.predict_change(c0, e0, r), cmap.predict_change_derivative(dc0, de0, dr)

    def predict(self, p):
        """:class:`~geogait.optimize.predict.GaitPrediction` of parameters (..., P).

        Parameters
        ----------
        p : array_like, shape (..., P)
            Commanded parameters; leading axes are a batch.

        Returns
        -------
        GaitPrediction
            Body velocity, cost rate, net motion per cycle and metric length of each candidate.
        """
        r, dr = self.shapes(p)
        if self.suds is not None:
            return predict_suds_cycle(self.suds, self.fitted.metric, self.fitted.gait, r, dr,
                                      period=self.fitted.gait.period, phases=self.phases - self.offset,
                                      group=self.fitted.group)[0]
        return predict_cycle(self.fitted.connection, self.fitted.metric, r, dr,
                             period=self.fitted.gait.period, phases=self.phases - self.offset,
                             group=self.fitted.group)


class ModelObjective(GaitModel):
    """The objective of one parametrised gait as the fitted models predict it (see :class:`GaitModel`).

    Parameters
    ----------
    fitted : FittedModels
        One trial's fitted models (:class:`~geogait.models.FittedModels`: gait estimate, connection, metric,
        and ``extra`` models such as ``"suds"``).
    parametrization : GaitParametrization
        The family of the candidate (commanded) gaits.
    objective : Objective
        What is predicted, ``objective(net, cost)``.
    offset : float, default 0
        Commanded minus estimated phase, rad.
    n_phases : int, default DEFAULT_N_PHASES (128)
        Phases ``psi_j = 2 pi j / n_phases`` each candidate is sampled at.
    """

    def __init__(self, fitted, parametrization: GaitParametrization, objective: Objective, *,
                 offset: float = 0.0, n_phases: int = DEFAULT_N_PHASES):
        super().__init__(fitted, parametrization, offset=offset, n_phases=n_phases)
        self.objective = objective

    def __call__(self, p) -> np.ndarray:
        """The predicted objective of parameters ``p``.

        Parameters
        ----------
        p : array_like, shape (..., P)
            Commanded parameters; leading axes are a batch.

        Returns
        -------
        numpy.ndarray, shape (...)
        """
        pred = self.predict(p)
        return self.objective(pred.net, pred.cost)



def finite_difference_gradient(f, p, step: float = DEFAULT_FD_STEP) -> np.ndarray:
    """Central-difference gradient of a batched scalar function ``f`` (..., P) -> (...) at ``p`` (P,).

    Parameters
    ----------
    f : callable
        Candidates (B, P) -> values (B,); called once with all ``2 P`` candidates.
    p : array_like (P,)
        Where the gradient is taken.
    step : float, default 1e-4
        The difference step in parameter units.

    Returns
    -------
    ndarray (P,)
        ``(f(p + h e_i) - f(p - h e_i)) / (2 h)`` for each parameter ``i``.
    """
    p = np.asarray(p, dtype=float)
    E = step * np.eye(p.size)
    values = f(np.concatenate([p + E, p - E]))
    return (values[: p.size] - values[p.size:]) / (2 * step)


#: Step of the central differences of a library objective in a gait's body-frame motion and cost
#: (:func:`chain_gradient`); h_4 is piecewise smooth in the nets on this scale (motions ~0.1-1).
MOTION_FD_STEP = 1e-6


def chain_gradient(library, predict, nets, costs, k: int, p, step: float = DEFAULT_FD_STEP,
                   motion_step: float = MOTION_FD_STEP) -> np.ndarray:
    """Gradient in gait ``k``'s parameters of ``library(nets, costs)`` by the chain rule through its motion.

    ``dL/dp = J_xi^T dL/dxi + J_s^T dL/ds``, with ``xi = log(g_k(p0)^-1 g_k(p))``
    the body-frame change of gait k's net motion, ``s`` its cost, ``J`` their
    central differences in ``p`` (one batched ``predict`` of 2P candidates) and
    ``dL/dxi``, ``dL/ds`` central differences of the library objective in
    ``g_k exp(xi)`` and ``s`` (2 (dim + 1) libraries). To first order it equals
    :func:`finite_difference_gradient` of ``p -> library(..., predict(p), ...)``,
    at (2 dim + 2) instead of 2P evaluations of the library objective.
    ``predict(candidates (B, P)) -> (nets (B, *pose), costs (B,))``.

    Parameters
    ----------
    library : LibraryObjective
        ``library(nets (B, K, *pose), costs (B, K)) -> (B,)``.
    predict : callable
        Candidates (B, P) of gait k -> ``(nets, costs)``.
    nets, costs : ndarray (K, *pose), (K,)
        The library's predicted motions and costs with gait k at ``p``.
    k : int
        The gait whose parameters vary.
    p : array_like (P,)
        Gait k's parameters.
    step, motion_step : float
        Difference steps in the parameters and in the motion (twist) and cost.

    Returns
    -------
    ndarray (P,)
        The gradient of the library objective in gait k's parameters.
    """
    group = library.group
    p = np.asarray(p, dtype=float)
    P = p.size
    E = step * np.eye(P)
    cand_nets, cand_costs = predict(np.concatenate([p + E, p - E]))
    xi = group.log(group.between(nets[k], cand_nets))  # (2P, dim)
    J_xi = (xi[:P] - xi[P:]) / (2 * step)  # (P, dim)
    J_s = (cand_costs[:P] - cand_costs[P:]) / (2 * step)  # (P,)
    dim = group.dim
    twists = motion_step * np.concatenate([np.eye(dim), -np.eye(dim)])  # (2 dim, dim)
    B = 2 * dim + 2
    all_nets = np.broadcast_to(nets, (B,) + nets.shape).copy()
    all_costs = np.broadcast_to(costs, (B,) + costs.shape).copy()
    all_nets[:2 * dim, k] = group.compose(nets[k], group.exp(twists))
    all_costs[2 * dim, k] += motion_step
    all_costs[2 * dim + 1, k] -= motion_step
    values = np.asarray(library(all_nets, all_costs), dtype=float)
    dL_dxi = (values[:dim] - values[dim:2 * dim]) / (2 * motion_step)
    dL_ds = (values[2 * dim] - values[2 * dim + 1]) / (2 * motion_step)
    return J_xi @ dL_dxi + J_s * dL_ds


def mahalanobis_step(parametrization, p0, direction, gait_estimate, *, offset: float = 0.0,
                     threshold: float = DEFAULT_THRESHOLD, rtol: float = DEFAULT_RTOL,
                     n_phases: int = DEFAULT_N_PHASES,
                     max_halvings: int = 60, shapes=None):
    """The step ``alpha`` along ``direction`` with Z(alpha) = threshold (eq. 2.22), by bisection.

    Returns ``(alpha, Z(alpha))``. Z is evaluated at ``n_phases`` model
    phases with ``C(phi)`` from ``gait_estimate.covariance_at``. A zero
    direction gives ``(0.0, 0.0)``. ``shapes(p) -> (N, n)``, when given,
    replaces the parametrization's samples; it samples the commanded phases
    ``psi_j = 2 pi j / N`` (the executed gait of :meth:`GaitModel.shapes`).

    Parameters
    ----------
    parametrization : GaitParametrization
    p0 : array_like (P,)
        The current gait's parameters.
    direction : array_like (P,)
        The step's direction.
    gait_estimate : GaitEstimate
        Its ``covariance_at(phi)`` is C(phi) of eq. 2.22.
    offset : float
        Commanded minus estimated phase.
    threshold, rtol : float
        The target Z and the bisection's relative tolerance.
    n_phases : int
        Phases at which Z is evaluated.
    max_halvings : int
        Bisection steps at most.
    shapes : callable, optional
        Parameters -> executed shapes (N, n) at the commanded phases.

    Returns
    -------
    alpha, z : float
        The step length and Z(alpha).

    Raises
    ------
    StepSearchError
        If Z stays below the threshold up to ``alpha = MAX_STEP_ALPHA``.
    """
    direction = np.asarray(direction, dtype=float)
    if not np.any(direction):
        return 0.0, 0.0
    phi = model_phases(n_phases)
    if shapes is None:  # at commanded phases phi + offset, which are the model phases phi
        Cinv = np.linalg.inv(gait_estimate.covariance_at(phi))  # (N, n, n)
        shapes = lambda q: parametrization.shapes(q, phi + offset)
    else:  # at commanded phases phi, which are the model phases phi - offset
        Cinv = np.linalg.inv(gait_estimate.covariance_at(phi - offset))
    base = shapes(p0)

    def Z(alpha):
        return mahalanobis_distance(shapes(p0 + alpha * direction) - base, Cinv)

    # first guess from the quadratic growth of Z for a parametrization linear in p
    z1 = Z(1.0)
    hi = np.sqrt(threshold / z1) if z1 > 0 else 1.0
    lo = 0.0
    while Z(hi) < threshold:
        lo, hi = hi, 2 * hi
        if hi > MAX_STEP_ALPHA:
            raise StepSearchError("mahalanobis_step: Z(alpha) does not reach the threshold along this direction")
    for _ in range(max_halvings):
        z = Z(hi)
        if abs(z / threshold - 1) <= rtol:
            return hi, z
        mid = 0.5 * (lo + hi)
        if Z(mid) < threshold:
            lo = mid
        else:
            hi = mid
    return hi, Z(hi)


def _finite_rows(library, nets, costs) -> np.ndarray:
    """``library(nets, costs)`` over a batch (B, K, *pose), (B, K); NaN where a candidate's prediction is not finite.

    A SUDS model predicts NaN for candidates whose passive joints would not
    settle (:func:`~geogait.optimize.predict.predict_suds_cycle`); the step rules rank
    them below every finite value.
    """
    nets, costs = np.asarray(nets, dtype=float), np.asarray(costs, dtype=float)
    ok = np.all(np.isfinite(nets.reshape(nets.shape[0], -1)), axis=1) & np.all(np.isfinite(costs.reshape(costs.shape[0], -1)), axis=1)
    if ok.all():
        return library(nets, costs)
    out = np.full(nets.shape[0], np.nan)
    if ok.any():
        out[ok] = library(nets[ok], costs[ok])
    return out


def _library_standard_error(objective: LibraryObjective, nets, lengths, batches: int = SE_BATCHES) -> float:
    """Standard error of a library's measured objective from contiguous batches of each gait's cycles.

    Driver noise is correlated over many cycles, so the scatter of single
    cycles understates the error of their mean; batch means allow for it.
    ``nets[k]`` (c_k, *pose) and ``lengths[k]`` (c_k,) are gait k's cycles.
    Returns 0 when a gait has fewer than 4 cycles.
    """
    b = min(batches, min(len(length) for length in lengths) // 2)
    if b < 2:
        return 0.0
    group = objective.group
    batches_of = [np.array_split(np.arange(len(length)), b) for length in lengths]
    values = np.array([objective(np.stack([group.mean(net[g[j]], axis=0) for net, g in zip(nets, batches_of)]),
                                 np.array([length[g[j]].mean() for length, g in zip(lengths, batches_of)]))
                       for j in range(b)], dtype=float)
    return float(np.std(values, ddof=1) / np.sqrt(b))


def _batch_standard_error(objective, net, length, batches: int = SE_BATCHES) -> float:
    """:func:`_library_standard_error` of one gait's trial."""
    return _library_standard_error(as_library(objective), [np.asarray(net)], [np.asarray(length)], batches)

