"""The step of one iteration, from the fitted models to the next parameters (thesis §2.6.2).

:class:`StepperMixin` holds the methods of
:class:`~geogait.optimize.optimizer.GaitOptimizer` that turn the models
fitted around the incumbent into the next gait: the gradient of the (library)
objective, the step rule of :mod:`geogait.optimize.steps` inside the
Mahalanobis region of eq. 2.22, the shortening of an implausible step, the
fraction of a coupled library's combined step, and the adaptive trust radius.
"""

from __future__ import annotations

import numpy as np

from geogait.optimize.gradient import (_finite_rows, chain_gradient, finite_difference_gradient,
                                       mahalanobis_step)
from geogait.optimize.result import NonFiniteStepError
from geogait.optimize.steps import (IMPLAUSIBLE_GAIN_FACTOR, IMPLAUSIBLE_GAIN_HALVINGS, exact_distance, natural_step,
                                    parameter_metric, plausible_gain, quasi_newton_step, shape_jacobian,
                                    trust_region_step, whitening)

__all__ = ["StepperMixin", "RADIUS_SHRINK", "RADIUS_GROW", "RHO_FAIL", "RHO_SUCCEED", "GROW_ON_CLEAR_GAIN",
           "RHO_FAIL_GROW", "NOISE_SIGMAS", "BACKTRACK_HALVINGS", "LIBRARY_FRACTIONS", "AUTO_QN_MIN_TRIALS"]

#: Trust-radius rule (:meth:`StepperMixin._radius`): shrink factor, growth factor, and the
#: fractions of the predicted gain below which a step failed / above which it succeeded
#: (the classic trust-region constants, Nocedal & Wright, Algorithm 4.1).
RADIUS_SHRINK, RADIUS_GROW, RHO_FAIL, RHO_SUCCEED = 2.0, 2.0, 0.1, 0.75
#: Grow also when a step realised at least RHO_FAIL_GROW of its predicted gain and that gain is clear
#: of the noise (a model that overpredicts every step by the same factor is no reason to stop growing).
GROW_ON_CLEAR_GAIN, RHO_FAIL_GROW = True, 0.25
#: A shortfall counts as real only beyond this many standard errors of the two trials' difference.
NOISE_SIGMAS = 2.0
#: Halvings tried by ``backtrack=True``.
BACKTRACK_HALVINGS = 6
#: Fractions of a coupled library's combined step (every gait's own step at once) among which the
#: model's best is taken (:attr:`geogait.optimize.objectives.LibraryObjective.coupled`); 0 keeps the library.
LIBRARY_FRACTIONS = (1.0, 0.75, 0.5, 0.25, 0.125, 0.0)
#: "auto" step rule: "trust_region" until the models pool this many trials, "quasi_newton" from then on.
AUTO_QN_MIN_TRIALS = 4


class StepperMixin:
    """The step methods of :class:`~geogait.optimize.optimizer.GaitOptimizer` (see the module docstring)."""

    def _propose(self, P, models, radius, prev_steps, pooled=None):
        """The next parameters from ``P`` (K, P) by the step rule; with the predictions and per-gait step data."""
        K = self.n_gaits
        now = [m.predict(P[k][None]) for k, m in enumerate(models)]
        now_nets = np.concatenate([pr.net for pr in now])  # (K, *pose)
        now_costs = np.concatenate([pr.cost for pr in now])  # (K,)
        if any(m.suds is not None and not np.all(np.isfinite(now_nets[k])) for k, m in enumerate(models)):
            # the SUDS model predicts passive joints that do not settle on the gait that was run: it cannot
            # rank nearby gaits, so no step is taken; the next trial repeats the gait and pools into the models
            nan = float("nan")
            return P.copy(), nan, nan, [0.0] * K, [0.0] * K, [nan] * K

        def library_value(k, candidates):
            """The library objective with gait k at candidate parameters (B, P), the others as they are."""
            pred = models[k].predict(candidates)
            B = candidates.shape[0]
            all_nets = np.broadcast_to(now_nets, (B,) + now_nets.shape).copy()
            all_costs = np.broadcast_to(now_costs, (B, K)).copy()
            all_nets[:, k] = pred.net
            all_costs[:, k] = pred.cost
            return _finite_rows(self.library, all_nets, all_costs)

        predicted = float(self.library(now_nets, now_costs))
        if not np.isfinite(predicted) and np.all(np.isfinite(now_nets)) and np.all(np.isfinite(now_costs)):
            raise NonFiniteStepError(
                f"GaitOptimizer.step: the objective {self.library.name!r} returned {predicted} for the predicted "
                f"motion of the current gait (net {np.round(now_nets, 4).tolist()}, cost "
                f"{np.round(now_costs, 4).tolist()}); nothing was saved. Check the objective")
        def gradient(k, q):
            """The gradient of the library objective in gait k's parameters at q (P,)."""
            if not self.library.chain_gradient:
                return finite_difference_gradient(lambda c: library_value(k, c), q, self.fd_step)
            nets, costs = now_nets, now_costs
            if not np.array_equal(q, P[k]):
                here = models[k].predict(q[None])
                nets, costs = now_nets.copy(), now_costs.copy()
                nets[k], costs[k] = here.net[0], here.cost[0]

            def predict(c):
                pr = models[k].predict(c)
                return pr.net, pr.cost

            return chain_gradient(self.library, predict, nets, costs, k, q, self.fd_step)

        P_next, alphas, zs, grad_norms = P.copy(), [], [], []
        for k in range(K):
            f = lambda c, k=k: library_value(k, c)
            grad = gradient(k, P[k])
            threshold = self.threshold * radius
            prev = None if prev_steps is None else prev_steps[k]
            if self.step_rule == "gradient":
                direction = grad
                if self.momentum and prev is not None and np.any(prev) and np.any(grad):
                    direction = grad / np.linalg.norm(grad) + self.momentum * prev / np.linalg.norm(prev)
                alpha, z = mahalanobis_step(self.parametrization, P[k], direction, models[k].gait,
                                            offset=models[k].offset, threshold=threshold, rtol=self.rtol,
                                            n_phases=self.n_phases,
                                            shapes=None if models[k].command is None
                                            else (lambda q, m=models[k]: m.shapes(q)[0]))
                if self.backtrack and alpha > 0:
                    fractions = 0.5 ** np.arange(BACKTRACK_HALVINGS + 1)  # 1, 1/2, ..., 1/64
                    values = f(P[k][None] + (alpha * fractions)[:, None] * direction)
                    better = np.flatnonzero(values > predicted)
                    alpha = float(alpha * fractions[better[0] if better.size else -1])
                dp = alpha * direction
            else:
                rule = self.step_rule
                if rule == "auto":  # the model's curvature is trusted once it rests on several trials
                    rule = "quasi_newton" if (pooled is not None and pooled[k] >= AUTO_QN_MIN_TRIALS) else "trust_region"
                dp, z = self._metric_step(models[k], P[k], grad, f, predicted, threshold, rule,
                                          lambda q, k=k: gradient(k, q))
                alpha = float(np.linalg.norm(dp))
            P_next[k] = P[k] + dp
            bad = [name for name, v in (("gradient", grad), ("step", dp), ("next parameters", P_next[k]))
                   if not np.all(np.isfinite(v))]
            if not np.isfinite(predicted):
                bad.insert(0, "predicted objective")
            if bad:
                raise NonFiniteStepError(
                    f"GaitOptimizer.step: the model gave a non-finite {', '.join(bad)} for this trial; "
                    "nothing was saved for it. Check the trial (enough cycles? a power channel?) "
                    "or the objective")
            alphas.append(float(alpha))
            zs.append(float(z))
            grad_norms.append(float(np.linalg.norm(grad)))
        if K > 1 and self.library.coupled:
            P_next, alphas, zs = self._library_fraction(P, P_next, models, alphas, zs)
        nxt = [m.predict(P_next[k][None]) for k, m in enumerate(models)]
        predicted_next = float(_finite_rows(self.library, np.concatenate([pr.net for pr in nxt])[None],
                                            np.concatenate([pr.cost for pr in nxt])[None])[0])
        return P_next, predicted, predicted_next, alphas, zs, grad_norms

    def _plausible_step(self, P, P_next, models, predicted, predicted_next, alphas, zs, trial):
        """Shorten a step whose predicted gain is beyond what the trial makes plausible (:func:`~geogait.optimize.steps.plausible_gain`).

        ``trial`` is ``(measured, measured_se, cycles)`` of the round the step
        starts from. The step ``P_next - P`` is halved up to
        :data:`~geogait.optimize.steps.IMPLAUSIBLE_GAIN_HALVINGS` times until the models'
        predicted gain is within the bound for the shortened step's Mahalanobis
        distance (Z scales with the square of the step); if none is, the
        shortest is taken. Returns ``(P_next, predicted_next, alphas, zs,
        note)``; ``note`` is empty, and everything unchanged, when the full step
        is plausible.
        """
        measured, measured_se, cycles = trial
        z_full = float(max(zs)) if zs else 0.0
        gain = predicted_next - predicted
        if not np.isfinite(gain) or gain <= plausible_gain(measured, measured_se, cycles, z_full):
            return P_next, predicted_next, alphas, zs, ""
        fr = 0.5 ** np.arange(1, IMPLAUSIBLE_GAIN_HALVINGS + 1)
        cand = P[None] + fr[:, None, None] * (P_next - P)[None]  # (F, K, P)
        preds = [m.predict(cand[:, k]) for k, m in enumerate(models)]
        nets = np.stack([pr.net for pr in preds], axis=1)
        costs = np.stack([pr.cost for pr in preds], axis=1)
        values = np.asarray(_finite_rows(self.library, nets, costs), dtype=float)
        gains = values - predicted
        limits = np.array([plausible_gain(measured, measured_se, cycles, z_full * f**2) for f in fr])
        ok = np.flatnonzero(np.isfinite(gains) & (gains <= limits))
        pick = int(ok[0]) if ok.size else len(fr) - 1
        f = float(fr[pick])
        scale = limits[0] / IMPLAUSIBLE_GAIN_FACTOR  # the trial's scale at the full step's Z
        note = (f"the model predicted a gain of {gain:.4g} for the full step (Mahalanobis distance {z_full:.3g}), "
                f"more than IMPLAUSIBLE_GAIN_FACTOR = {IMPLAUSIBLE_GAIN_FACTOR:g} times the trial's scale "
                f"{scale:.3g} (the larger of |measured objective| {abs(measured):.3g} and sqrt(Z) times the "
                f"single-cycle scatter {measured_se * np.sqrt(max(cycles, 1)):.3g}); the step was shortened to "
                f"{f:g} of its length (predicted gain {gains[pick]:.4g}")
        note += ")" if ok.size else ", still beyond the trial's scale: check the trial's units and frame)"
        new_next = values[pick]
        return (cand[pick], float(new_next), [a * f for a in alphas], [z * f**2 for z in zs], note)

    def _library_fraction(self, P, P_next, models, alphas, zs):
        """The fraction of the combined step ``P_next - P`` (:data:`LIBRARY_FRACTIONS`) the models predict best.

        Each gait's step was chosen with the other gaits held where they are;
        taken together they can undo each other's gains (two gaits moving onto
        the same goals). A fraction of every step stays inside each gait's
        Mahalanobis limit. Ties go to the longer step.
        """
        fr = np.asarray(LIBRARY_FRACTIONS)
        cand = P[None] + fr[:, None, None] * (P_next - P)[None]  # (F, K, P)
        preds = [m.predict(cand[:, k]) for k, m in enumerate(models)]
        nets = np.stack([pr.net for pr in preds], axis=1)
        costs = np.stack([pr.cost for pr in preds], axis=1)
        values = np.asarray(_finite_rows(self.library, nets, costs), dtype=float)
        values = np.where(np.isfinite(values), values, -np.inf)
        best = int(np.argmax(values))  # first maximum: the longest step among ties
        if fr[best] == 1.0:
            return P_next, alphas, zs
        scale = float(fr[best])
        return cand[best], [a * scale for a in alphas], [z * scale for z in zs]

    def _metric_step(self, model, p0, grad, f, f0, threshold, rule, gradient):
        """A ``"natural"`` or ``"trust_region"`` step (:mod:`geogait.optimize.steps`) within Z <= threshold; ``(dp, Z)``.

        ``gradient(q)`` is the objective's gradient at parameters q (P,).
        """
        psi = model.phases
        shapes = lambda q: model.shapes(q)[0]
        precision = np.linalg.inv(model.gait.covariance_at(psi - model.offset))
        M = parameter_metric(shape_jacobian(shapes, p0, self.fd_step), precision)
        if rule == "natural":
            dp = natural_step(grad, whitening(M), threshold)
        elif rule == "quasi_newton":
            dp, _ = quasi_newton_step(f, gradient, p0, f0, M, threshold)
        else:
            dp, _ = trust_region_step(f, gradient, p0, f0, grad, M, threshold)
        z = exact_distance(shapes, p0, dp, precision)
        if z > threshold * (1 + self.rtol):  # a parametrization nonlinear in p: shrink back onto Z = threshold
            lo, hi = 0.0, 1.0
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if exact_distance(shapes, p0, mid * dp, precision) > threshold:
                    hi = mid
                else:
                    lo = mid
                if hi - lo < 1e-3:
                    break
            dp = lo * dp
            z = exact_distance(shapes, p0, dp, precision)
        return dp, z

    def _radius(self, previous, measured: float, measured_se: float = 0.0, *, reference=None) -> float:
        """Trust-region factor on the threshold, judged by the trial just measured.

        With ``adaptive=True`` the step that led here is judged by its
        realised gain ``d_meas = measured - previous measured`` against its
        predicted gain ``d_pred = previous predicted_next - previous
        predicted``, allowing for the measurements' noise ``sigma`` (standard
        errors of the two trials' objectives, by batch means). The radius
        shrinks :data:`RADIUS_SHRINK` times when the model predicted no gain,
        or when the step fell short (``d_meas < RHO_FAIL d_pred``) by more
        than ``NOISE_SIGMAS sigma``; it grows :data:`RADIUS_GROW` times when
        the gain was realised (``d_meas > RHO_SUCCEED d_pred``) or when
        ``d_pred < sigma``, a step too small for the trial to judge. It stays
        between ``min_radius`` and 1 (the thesis's threshold). ``reference``
        ``(measured, se)`` is the measurement the step is judged against when
        it is not ``previous``'s: the incumbent's, which the step started from
        (after a rejected trial they differ). Without the
        noise allowance (``noise_aware=False``, the classic rule) noisy
        measurements of small steps shrink the radius far more often than
        they grow it.
        """
        if not self.adaptive:
            return 1.0
        if previous is None:
            return self.initial_radius
        gain_pred = previous["predicted_next"] - previous["predicted_objective"]
        ref, ref_se = ((previous["measured_objective"], previous.get("measured_se", 0.0)) if reference is None
                       else reference)
        gain_meas = measured - ref
        sigma = float(np.hypot(ref_se, measured_se)) if self.noise_aware else 0.0
        r = previous["radius"]
        if gain_pred <= 0 or (gain_meas < RHO_FAIL * gain_pred and gain_meas < gain_pred - NOISE_SIGMAS * sigma):
            r = r / RADIUS_SHRINK
        elif (gain_meas > RHO_SUCCEED * gain_pred or gain_pred < sigma
              or (GROW_ON_CLEAR_GAIN and gain_meas > RHO_FAIL_GROW * gain_pred and gain_meas > NOISE_SIGMAS * sigma)):
            r = min(self.max_radius, RADIUS_GROW * r)
        return float(max(r, self.min_radius))
