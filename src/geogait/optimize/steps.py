"""Step rules on a fitted model: how far and where a step may go, given what the trial explored.

The data vouch for a step as far as the trial's own noise explored around
the gait: the Mahalanobis distance of eq. 2.22, ``Z(dp) = mean_j
(theta_j(p + dp) - theta_j(p))^T C_j^-1 (...)``, may reach the threshold
``R`` and no further (thesis §2.6.2). Three rules choose the step inside
that region:

``"gradient"``
    The thesis's rule: along the model's gradient ``g`` (optionally with
    momentum), scaled until ``Z = R`` (:func:`geogait.optimize.optimizer.mahalanobis_step`).
``"natural"``
    The solution of the trust-region subproblem for the *linearised*
    objective, ``max g^T dp`` s.t. ``dp^T M dp <= R`` with ``M = mean_j
    J_j^T C_j^-1 J_j`` (J the Jacobian of the gait's shape samples in the
    parameters): ``dp = sqrt(R / g^T M^+ g) M^+ g``, the steepest ascent in
    the Mahalanobis metric. It moves the gait most where the trial explored
    most and ignores parameter directions that do not change the gait.
``"trust_region"``
    The subproblem on the model itself: maximise the model's predicted
    objective inside ``dp^T M dp <= R`` by a line search along the gradient
    followed by a few gradient steps scaled back into the region
    (:func:`trust_region_step`). Near the optimum the model's maximum lies
    inside the region and the step stops there instead of overshooting to the
    boundary.

Everything is batched: every candidate of a line search, and the ``2 P``
candidates of a finite-difference gradient, are predicted in one call.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from geogait.errors import InputError
from geogait.options import Options
from geogait.phase.gait import mahalanobis_distance

__all__ = ["StepRule", "DEFAULT_THRESHOLD", "DEFAULT_RTOL", "DEFAULT_MIN_RADIUS", "DEFAULT_MAX_RADIUS",
           "DEFAULT_INITIAL_RADIUS", "DEFAULT_MOMENTUM", "DEFAULT_STEP_RULE", "STEP_RULES", "shape_jacobian", "parameter_metric", "whitening", "natural_step",
           "trust_region_step", "quasi_newton_step", "TR_INNER_ITERATIONS", "TR_LINE_FRACTIONS", "METRIC_RCOND",
           "plausible_gain", "IMPLAUSIBLE_GAIN_FACTOR", "IMPLAUSIBLE_GAIN_HALVINGS"]

STEP_RULES = ("gradient", "natural", "trust_region", "quasi_newton", "auto")
#: L-BFGS iterations of the ``"quasi_newton"`` subproblem (early stopping keeps its first steps gradient-like).
QN_ITERATIONS = 15
#: Weight of the exterior penalty that keeps the ``"quasi_newton"`` iterates inside the region.
QN_PENALTY = 1e3
#: Projected natural-gradient iterations of the trust-region subproblem after its first line search.
TR_INNER_ITERATIONS = 3
#: Fractions of the trust radius (in the whitened coordinates) tried by each line search.
TR_LINE_FRACTIONS = (1.0, 0.7, 0.5, 0.35, 0.25, 0.125, 0.0625)
#: Eigenvalues of the parameter metric below this fraction of the largest are its null space
#: (parameter directions that do not change the gait, e.g. an offset and the sum of the bumps).
METRIC_RCOND = 1e-9
#: A step's predicted gain is implausible beyond this many times the trial's own scale of the
#: objective (:func:`plausible_gain`; issue 25, item 3). Over a step of Mahalanobis distance Z the
#: gait moves by about sqrt(Z) of the trial's noise (Z is a mean squared distance, eq. 2.22), and one
#: noise's worth of gait change moves the objective by about the scatter of single cycles, so a model
#: that is right to first order predicts a gain of order sqrt(Z) times that scatter (or of order the
#: objective itself when its level, not the noise, sets the scale). Normal runs predict up to about
#: 15 times that (the seeded Purcell runs of tests/test_optimize.py, test_experiments_opt.py and
#: test_pooling_steps.py; the largest are first steps from the reciprocal gait, whose objective is
#: below its noise); 100 leaves a margin of about seven, and refuses gains of 100 times the trial's
#: scale, as a model fitted on data in wrong units or frames predicts (a gain of 1.84 on a measured
#: -0.014, issue 25, item 4).
IMPLAUSIBLE_GAIN_FACTOR = 100.0
#: Halvings of a step whose predicted gain is implausible (:meth:`geogait.optimize.optimizer.GaitOptimizer.step`):
#: after four, Z is at most 1/256 of the limit (0.15 for the default 9.5 x 4), inside the trial's own
#: noise, where the data sampled the model directly.
IMPLAUSIBLE_GAIN_HALVINGS = 4


def shape_jacobian(shapes, p0, step: float) -> np.ndarray:
    """Central-difference Jacobian ``d shapes / d p`` (N, n, P) of a batched ``shapes(p (B, P)) -> (B, N, n)``.

    Parameters
    ----------
    shapes : callable
        Parameters (B, P) -> joint angles (B, N, n) at the model phases; called once with ``2 P`` candidates.
    p0 : array_like, shape (P,)
        Where the Jacobian is taken.
    step : float
        The difference step, in parameter units.

    Returns
    -------
    numpy.ndarray, shape (N, n, P)
        Radians of joint angle per parameter unit.
    """
    p0 = np.asarray(p0, dtype=float)
    P = p0.size
    E = step * np.eye(P)
    s = shapes(np.concatenate([p0 + E, p0 - E]))
    return np.moveaxis((s[:P] - s[P:]) / (2 * step), 0, -1)


def parameter_metric(jacobian, precision) -> np.ndarray:
    """``M = mean_j J_j^T C_j^-1 J_j`` (P, P): eq. 2.22's Z of a small step is ``dp^T M dp``.

    Parameters
    ----------
    jacobian : numpy.ndarray, shape (N, n, P)
        ``d shapes / d p`` at the model phases (:func:`shape_jacobian`).
    precision : numpy.ndarray, shape (N, n, n)
        ``C_j^-1``: the inverse covariances of the gait estimate at each phase (per rad^2).

    Returns
    -------
    numpy.ndarray, shape (P, P)
    """
    N, n, P = jacobian.shape
    weighted = np.matmul(precision, jacobian)  # (N, n, P): C_j^-1 J_j
    return jacobian.reshape(N * n, P).T @ weighted.reshape(N * n, P) / N


def whitening(M, rcond: float = METRIC_RCOND) -> np.ndarray:
    """``W`` (P, r) with ``W^T M W = I_r`` on the range of ``M``: ``dp = W q`` has ``Z ~ |q|^2``.

    Parameters
    ----------
    M : numpy.ndarray, shape (P, P)
        The parameter metric (:func:`parameter_metric`); symmetrised before use.
    rcond : float, default METRIC_RCOND (1e-9)
        Eigenvalues below this fraction of the largest are its null space, left out.

    Returns
    -------
    numpy.ndarray, shape (P, r)
        ``r`` the rank kept; (P, 0) when ``M`` has no positive eigenvalue.
    """
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    keep = w > rcond * max(w[-1], 0.0)
    if not np.any(keep):
        return np.zeros((M.shape[0], 0))
    return V[:, keep] / np.sqrt(w[keep])


def natural_step(grad, W, radius: float) -> np.ndarray:
    """The linear subproblem's solution ``dp = W q``, ``q = sqrt(radius) W^T g / |W^T g|`` (P,).

    Parameters
    ----------
    grad : array_like, shape (P,)
        The model objective's gradient in the parameters.
    W : numpy.ndarray, shape (P, r)
        The whitening of the parameter metric (:func:`whitening`).
    radius : float
        The trust radius: the Mahalanobis distance Z (eq. 2.22) the step may reach.

    Returns
    -------
    numpy.ndarray, shape (P,)
        Zeros when the whitened gradient is zero or not finite.
    """
    g = W.T @ np.asarray(grad, dtype=float)
    norm = np.linalg.norm(g)
    if norm == 0 or not np.isfinite(norm):
        return np.zeros(W.shape[0])
    return W @ (np.sqrt(radius) * g / norm)


def trust_region_step(f, grad_of, p0, f0: float, grad0, M, radius: float, *,
                      iterations: int = TR_INNER_ITERATIONS, fractions=TR_LINE_FRACTIONS):
    """Approximately maximise the batched model objective ``f`` over ``dp^T M dp <= radius``.

    ``grad_of(p)`` is the model objective's gradient in the parameters. A
    line search along the gradient (all ``fractions`` of the distance to the
    region's boundary in one batch), then up to ``iterations`` further
    gradient steps from the point found, each scaled back into the region
    and kept only if the model predicts a gain. The search directions are
    the plain gradients, as in the thesis's rule: the parametrization's
    smooth basis then damps the high harmonics of a noisy model gradient,
    where the Mahalanobis-steepest direction (:func:`natural_step`) spends
    the region on them. Returns ``(dp, predicted value at p0 + dp)``;
    ``dp = 0`` when no candidate beats ``f0``.

    Parameters
    ----------
    f : callable
        The batched model objective, parameters (B, P) -> predicted values (B,).
    grad_of : callable
        ``grad_of(p (P,)) -> (P,)``, the model objective's gradient.
    p0 : array_like, shape (P,)
        The current gait's parameters.
    f0 : float
        The model's value at ``p0``.
    grad0 : array_like, shape (P,)
        The gradient at ``p0``.
    M : numpy.ndarray, shape (P, P)
        The parameter metric: ``Z(dp) ~ dp^T M dp``.
    radius : float
        The trust radius, in units of Z.
    iterations : int, default TR_INNER_ITERATIONS (3)
        Gradient steps after the first line search.
    fractions : sequence of float, default TR_LINE_FRACTIONS
        Fractions of the distance to the region's boundary tried by each line search.

    Returns
    -------
    tuple
        ``(dp (P,), predicted value at p0 + dp)``.
    """
    p0 = np.asarray(p0, dtype=float)
    fr = np.asarray(fractions, dtype=float)[:, None]
    z = lambda d: np.einsum("...p,pq,...q->...", d, M, d)
    dp, fq, g = np.zeros_like(p0), float(f0), np.asarray(grad0, dtype=float)
    for it in range(iterations + 1):
        zg = z(g)
        if not (np.isfinite(zg) and zg > 0):
            break
        reach = np.sqrt(radius / zg)  # the boundary along g, from p0 (first search) or the point found
        cand = dp[None] + reach * fr * g[None]
        zc = z(cand)
        cand = cand * np.minimum(1.0, np.sqrt(radius / np.maximum(zc, 1e-300)))[:, None]
        values = np.asarray(f(p0[None] + cand), dtype=float)
        values = np.where(np.isfinite(values), values, -np.inf)
        best = int(np.argmax(values))
        if not values[best] > fq:
            break
        dp, fq = cand[best], float(values[best])
        if it < iterations:
            g = np.asarray(grad_of(p0 + dp), dtype=float)
    return dp, fq


def quasi_newton_step(f, grad_of, p0, f0: float, M, radius: float, *, iterations: int = QN_ITERATIONS,
                      penalty: float = QN_PENALTY):
    """Maximise the model objective over ``dp^T M dp <= radius`` by a few L-BFGS iterations from ``dp = 0``.

    The region enters as an exterior penalty ``penalty |f0| max(0, Z/R - 1)^2``;
    the result is scaled back onto the region if it ends outside. L-BFGS
    builds the objective's curvature from its gradients, so on a ridge (the
    3-link swimmer near its optimum) it follows the ridge where a gradient
    step stalls. Returns ``(dp, predicted value)``, ``dp = 0`` without a gain.

    Parameters
    ----------
    f : callable
        The batched model objective, parameters (B, P) -> predicted values (B,).
    grad_of : callable
        ``grad_of(p (P,)) -> (P,)``, the model objective's gradient.
    p0 : array_like, shape (P,)
        The current gait's parameters.
    f0 : float
        The model's value at ``p0``.
    M : numpy.ndarray, shape (P, P)
        The parameter metric: ``Z(dp) ~ dp^T M dp``.
    radius : float
        The trust radius, in units of Z.
    iterations : int, default QN_ITERATIONS (15)
        L-BFGS-B iterations.
    penalty : float, default QN_PENALTY (1e3)
        Weight of the exterior penalty, relative to ``|f0|``.

    Returns
    -------
    tuple
        ``(dp (P,), predicted value at p0 + dp)``.
    """
    from scipy.optimize import minimize

    p0 = np.asarray(p0, dtype=float)
    scale = max(abs(float(f0)), 1e-12)

    def fun(dp):
        z = dp @ M @ dp
        excess = max(0.0, z / radius - 1.0)
        val = -float(np.asarray(f(p0[None] + dp[None]))[0]) / scale + penalty * excess**2
        g = -np.asarray(grad_of(p0 + dp), dtype=float) / scale + penalty * 2 * excess * (2 * M @ dp) / radius
        return (val if np.isfinite(val) else 1e300), np.where(np.isfinite(g), g, 0.0)

    res = minimize(fun, np.zeros_like(p0), jac=True, method="L-BFGS-B", options={"maxiter": int(iterations)})
    dp = np.asarray(res.x, dtype=float)
    z = dp @ M @ dp
    if z > radius:
        dp = dp * np.sqrt(radius / z)
    value = float(np.asarray(f(p0[None] + dp[None]))[0])
    if not value > f0:
        return np.zeros_like(p0), float(f0)
    return dp, value


def exact_distance(shapes, p0, dp, precision) -> float:
    """Eq. 2.22's Z between the gaits ``p0 + dp`` and ``p0`` (``shapes(p (B, P)) -> (B, N, n)``)."""
    s = shapes(np.stack([p0 + dp, p0]))
    return float(mahalanobis_distance(s[0] - s[1], precision))


def plausible_gain(measured: float, measured_se: float, cycles: float, z: float, *,
                   factor: float = IMPLAUSIBLE_GAIN_FACTOR) -> float:
    """The largest gain of the objective a step of Mahalanobis distance ``z`` may claim from a trial.

    ``factor * max(|measured|, sqrt(max(z, 1)) * measured_se * sqrt(cycles))``:
    the scatter of single cycles' objective (the standard error of the
    trial's mean times the square root of its cycles), times the noise
    multiples the step moves the gait by (``sqrt(Z)``, at least one), or the
    objective's own level if that is larger (see :data:`IMPLAUSIBLE_GAIN_FACTOR`).

    Parameters
    ----------
    measured : float
        The trial's measured objective.
    measured_se : float
        Its standard error (batch means).
    cycles : float
        Cycles of the trial the objective was measured on.
    z : float
        The step's Mahalanobis distance (eq. 2.22).
    factor : float
        :data:`IMPLAUSIBLE_GAIN_FACTOR`.

    Returns
    -------
    float
        The bound; ``inf`` when the trial gives no scale to judge by (a
        non-finite measurement, or zero objective and zero noise).

    Raises
    ------
    None
    """
    values = (measured, measured_se, cycles, z)
    if not all(np.isfinite(v) for v in values):
        return float("inf")
    noise = abs(float(measured_se)) * np.sqrt(max(float(cycles), 1.0))
    scale = max(abs(float(measured)), np.sqrt(max(float(z), 1.0)) * noise)
    return float(factor * scale) if scale > 0 else float("inf")


# --------------------------------------------------------------------------
# the step rule's options
# --------------------------------------------------------------------------

#: Mahalanobis threshold of the step (thesis §2.6.2).
DEFAULT_THRESHOLD = 9.5
#: Relative tolerance of the bisection on Z(alpha) = threshold (thesis §2.6.2).
DEFAULT_RTOL = 0.05
#: Floor of the adaptive trust radius, as a fraction of the threshold (keeps a run from freezing).
DEFAULT_MIN_RADIUS = 1e-3
#: Ceiling of the adaptive trust radius, as a multiple of the threshold: steps whose gains the
#: trials confirm may grow past the single trial's threshold up to this factor (1: the thesis's cap).
DEFAULT_MAX_RADIUS = 16.0
#: The adaptive radius of the first step, as a multiple of the threshold.
DEFAULT_INITIAL_RADIUS = 4.0
#: Weight of the previous step's unit vector in the heavy-ball direction (0: the thesis's gradient).
DEFAULT_MOMENTUM = 0.5
#: Step rule ("auto": "trust_region" until the models pool a few trials, "quasi_newton" from then on).
DEFAULT_STEP_RULE = "auto"


def _positive_number(name: str, value, *, strict: bool = True) -> float:
    """``value`` as a float that is finite and positive (``strict``) or non-negative; else InputError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"StepRule: {name} must be a number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and (value > 0 if strict else value >= 0)):
        raise InputError(f"StepRule: {name} must be {'positive' if strict else '>= 0'}, got {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class StepRule(Options):
    """How :class:`~geogait.optimize.optimizer.GaitOptimizer` steps (thesis §2.6.2 and issue 12's additions).

    Parameters
    ----------
    step_rule : str, default "auto"
        One of :data:`STEP_RULES`: ``"gradient"`` (the thesis's step to the
        boundary Z = threshold, eq. 2.22), ``"natural"``, ``"trust_region"``,
        ``"quasi_newton"``, or ``"auto"`` (trust region until the models pool
        several trials, then quasi-Newton).
    threshold : float, default 9.5
        The Mahalanobis threshold of a step (eq. 2.22, thesis §2.6.2).
    rtol : float, default 0.05
        Relative tolerance of the bisection on ``Z(alpha) = threshold``.
    adaptive : bool, default True
        An adaptive trust radius on the threshold (False: the thesis's fixed threshold).
    noise_aware : bool, default True
        Judge a step's realised gain against the trials' standard errors.
    min_radius : float, default 1e-3
        Floor of the adaptive radius, a fraction of the threshold in (0, 1].
    max_radius : float, default 16
        Ceiling of the adaptive radius, a multiple of the threshold (>= 1).
    initial_radius : float or None, default None
        The first step's radius; None: ``min(4, max_radius)``. Between
        ``min_radius`` and ``max_radius``.
    momentum : float, default 0.5
        Heavy-ball weight of the previous step's direction (``"gradient"`` rule; 0: the thesis's).
    reject : bool, default True
        Undo a step whose trial measured worse than the best gait beyond its noise.
    backtrack : bool, default False
        Halve a ``"gradient"`` step (at most 6 times) until the model predicts an improvement.

    Raises
    ------
    InputError
        Naming the field whose value is out of range or of the wrong kind.

    Examples
    --------
    >>> rule = StepRule(step_rule="gradient", adaptive=False, momentum=0.0)
    >>> StepRule.from_dict(rule.to_dict()) == rule
    True
    >>> rule.initial_radius
    4.0
    """

    step_rule: str = DEFAULT_STEP_RULE
    threshold: float = DEFAULT_THRESHOLD
    rtol: float = DEFAULT_RTOL
    adaptive: bool = True
    noise_aware: bool = True
    min_radius: float = DEFAULT_MIN_RADIUS
    max_radius: float = DEFAULT_MAX_RADIUS
    initial_radius: float | None = None
    momentum: float = DEFAULT_MOMENTUM
    reject: bool = True
    backtrack: bool = False

    def __post_init__(self):
        if self.step_rule not in STEP_RULES:
            raise InputError(f"StepRule: step_rule must be one of {list(STEP_RULES)}, got {self.step_rule!r}")
        for name in ("adaptive", "noise_aware", "reject", "backtrack"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                raise InputError(f"StepRule: {name} must be True or False, got {value!r}")
            object.__setattr__(self, name, bool(value))
        for name in ("threshold", "rtol"):
            object.__setattr__(self, name, _positive_number(name, getattr(self, name)))
        min_radius = _positive_number("min_radius", self.min_radius)
        if min_radius > 1:
            raise InputError(f"StepRule: min_radius must be in (0, 1], got {self.min_radius!r}")
        max_radius = _positive_number("max_radius", self.max_radius)
        if max_radius < 1:
            raise InputError(f"StepRule: max_radius must be >= 1, got {self.max_radius!r}")
        momentum = _positive_number("momentum", self.momentum, strict=False)
        initial = min(DEFAULT_INITIAL_RADIUS, max_radius) if self.initial_radius is None else self.initial_radius
        initial = _positive_number("initial_radius", initial)
        if not (min_radius <= initial <= max_radius):
            raise InputError(f"StepRule: initial_radius must be between min_radius and max_radius, "
                             f"got {self.initial_radius!r}")
        for name, value in (("min_radius", min_radius), ("max_radius", max_radius), ("momentum", momentum),
                            ("initial_radius", initial)):
            object.__setattr__(self, name, value)
