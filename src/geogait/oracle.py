"""The yardstick: the best objective a parametrization can reach on the *true* system.

Optimises the same gait parametrization as the data-driven optimizer, but
against a simulator's exact connection and metric (no data, no noise), with
a standard quasi-Newton optimiser (scipy L-BFGS-B) and central
finite-difference gradients evaluated for all parameters in one batch.
For comparison with ground truth only: it reads a simulator.

Straight gaits. Efficiency ``g_x / s`` measures the forward displacement of
one cycle in the body frame at its start. A gait that turns a lot per cycle
can make that number large while circling: on the 3-link swimmer the
unconstrained optimum turns 2.1 rad per cycle, with joint angles past 4 rad
(links passing through each other), at gamma = 0.18, while the best gait
that swims straight reaches 0.112; the data-driven optimizer, climbing the
same objective, finds such turning gaits too. By default the oracle
optimises exactly the optimizer's objective (``straight=False``), as a fair
yardstick must; ``straight=True`` maximises ``gamma - straight_weight (y^2 +
theta^2)`` (body lengths, radians; weight 10) instead and reports the plain
``gamma`` of the gait it finds — the best efficiency of a gait that goes
somewhere.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult, minimize

from .objectives import STRAIGHT_WEIGHT, Efficiency, sidling_turning_penalty
from .optimize import finite_difference_gradient
from .predict import model_phases
from .systems import cycle_motion

__all__ = ["true_objective", "optimize_oracle"]


def true_objective(system, parametrization, objective=None, *, n_phases: int = 128):
    """Batched true objective ``f(p (..., P)) -> (...)`` of parametrised gaits on ``system``."""
    objective = Efficiency() if objective is None else objective
    phi = model_phases(n_phases)

    def f(p):
        motion = cycle_motion(system, parametrization.shapes(p, phi))
        return objective(motion.net, motion.length)

    return f


def optimize_oracle(system, parametrization, starts, objective=None, *, n_phases: int = 128,
                    maxiter: int = 500, fd_step: float = 1e-6, gtol: float = 1e-8,
                    straight: bool = False, straight_weight: float = STRAIGHT_WEIGHT):
    """Maximise the true objective from each start (P,) or (k, P); return the best ``OptimizeResult``.

    ``maxiter=0`` only scores the starts. The result's ``fun`` is the best
    (penalised, when ``straight``) objective
    value, ``objective_value`` the plain objective of that gait, ``net`` its
    net motion per cycle and ``x`` its parameters; ``all`` lists every start's result.
    """
    objective = Efficiency() if objective is None else objective
    plain = true_objective(system, parametrization, objective, n_phases=n_phases)
    if straight:
        phi = model_phases(n_phases)

        def f(p):
            motion = cycle_motion(system, parametrization.shapes(p, phi))
            net = motion.net
            return objective(net, motion.length) - sidling_turning_penalty(net, straight_weight)
    else:
        f = plain
    starts = np.atleast_2d(np.asarray(starts, dtype=float))
    results = []
    for p0 in starts:
        if maxiter == 0:  # no optimisation: just score the starts (used by quick experiment sizes)
            results.append(OptimizeResult(x=p0, fun=float(f(p0[None])[0]), nit=0, message="starts only"))
            continue
        res = minimize(lambda p: -float(f(p[None])[0]), p0, method="L-BFGS-B",
                       jac=lambda p: -finite_difference_gradient(f, p, fd_step),
                       options={"maxiter": maxiter, "gtol": gtol})
        res.fun = -res.fun
        results.append(res)
    best = max(results, key=lambda r: r.fun)
    best.objective_value = float(plain(best.x[None])[0])
    best.net = cycle_motion(system, parametrization.shapes(best.x, model_phases(n_phases))).net
    best.all = results
    return best
