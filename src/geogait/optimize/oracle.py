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

Plants between the command and the body. Behind a position servo
(:class:`~geogait.systems.ServoPlant`: lag, rate limit) the robot does not
execute the gait it is commanded, so the best *commanded* gait is not the
best gait of the bare system. :func:`optimize_servo_oracle` maximises the
same objectives over commanded parameters, each scored on the executed
gait: the servo's noise-free periodic steady state for that command
(:func:`~geogait.systems.plants.servo_periodic_steady_state`, the set-points
streamed at the driver's rate), vectorised over a batch of candidates.

Plants with passive joints (SUDS, thesis §4.1). The parameters are the
*actuated* joints' gait; the passive joints answer it through their force
balance. :func:`optimize_passive_oracle` scores each candidate on the
plant's noise-free periodic response
(:meth:`~geogait.systems.PassiveJointPlant.periodic_response`) at the
driver's period, the net motion and cost from the same chords the plant's
poses use.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult, minimize

from geogait.errors import InputError, InputTypeError, refuse_unknown
from geogait.optimize.objectives import STRAIGHT_WEIGHT, Efficiency, sidling_turning_penalty
from geogait.optimize.optimizer import finite_difference_gradient
from geogait.optimize.predict import model_phases
from geogait.systems import KinematicPlant, PassiveJointPlant, ServoPlant, cycle_motion
from geogait.systems.simulate import CycleMotion, chord_steps
from geogait.systems.driver import DEFAULT_PERIOD
from geogait.systems.plants import servo_periodic_steady_state

__all__ = ["true_objective", "optimize_oracle", "servo_executed_shapes", "servo_cycle_motion",
           "servo_true_objective", "optimize_servo_oracle", "SERVO_SAMPLES_PER_CYCLE", "SERVO_SUBSTEPS",
           "passive_cycle_motion", "passive_true_objective", "optimize_passive_oracle"]

#: Set-points per cycle streamed to a servo: the default of :class:`~geogait.systems.NoisyGaitDriver`,
#: so the oracle's servo sees the command as the simulated robot's does.
SERVO_SAMPLES_PER_CYCLE = 100
#: Executed samples per set-point interval. On the 3-link reference stroke behind the servo of
#: benchmarks/sample_efficiency.py the efficiency of 2 substeps is within 1e-4 (relative) of the
#: continuous path (16 substeps); 1 substep is 3e-5 off in net motion, 1e-3 in efficiency.
SERVO_SUBSTEPS = 2


def true_objective(system, parametrization, objective=None, *, n_phases: int = 128):
    """Batched true objective ``f(p (..., P)) -> (...)`` of parametrised gaits on ``system``.

    Parameters
    ----------
    system : StokesianSystem
        The simulated system (:mod:`geogait.systems`) whose exact connection and metric score the gaits.
    parametrization : GaitParametrization
        The gait family (:mod:`geogait.optimize.parametrize`); ``parametrization.shapes(p, phi)`` gives the
        joint angles (rad) of parameters ``p`` at phases ``phi``.
    objective : Objective, optional
        What is maximised, ``objective(net, length)`` (:mod:`geogait.optimize.objectives`); default
        :class:`~geogait.optimize.objectives.Efficiency` (``g_x / s``).
    n_phases : int, default 128
        Samples of one cycle, at the phases ``2 pi j / n_phases`` (:func:`~geogait.optimize.predict.model_phases`).

    Returns
    -------
    callable
        ``f(p)``: parameters (..., P) -> objective (...) of each gait's net motion and metric length per cycle.
    """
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

    Parameters
    ----------
    system : StokesianSystem
        The simulated system (:mod:`geogait.systems`) whose exact connection and metric score the gaits.
    parametrization : GaitParametrization
        The gait family (:mod:`geogait.optimize.parametrize`); ``parametrization.shapes(p, phi)`` gives the
        joint angles (rad) of parameters ``p`` at phases ``phi``.
    starts : array_like, shape (P,) or (k, P)
        The parameter vector(s) to start from; each is optimised and the best result returned.
    objective : Objective, optional
        What is maximised, ``objective(net, length)`` (:mod:`geogait.optimize.objectives`); default
        :class:`~geogait.optimize.objectives.Efficiency` (``g_x / s``).
    n_phases : int, default 128
        Samples of one cycle, at the phases ``2 pi j / n_phases``.
    maxiter : int, default 500
        L-BFGS-B iterations per start; 0 only scores the starts.
    fd_step : float, default 1e-6
        Step of the central finite differences of the gradient, in parameter units.
    gtol : float, default 1e-8
        L-BFGS-B's projected-gradient tolerance.
    straight : bool, default False
        Maximise ``objective - straight_weight (y^2 + theta^2)`` of the net motion instead of the objective.
    straight_weight : float, default STRAIGHT_WEIGHT (10)
        Weight of that penalty, per body length^2 and rad^2.

    Returns
    -------
    scipy.optimize.OptimizeResult
        The best start's result, with ``objective_value``, ``net`` (x, y, theta) and ``all`` added.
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
    best = _maximise(f, starts, maxiter=maxiter, fd_step=fd_step, gtol=gtol)
    best.objective_value = float(plain(best.x[None])[0])
    best.net = cycle_motion(system, parametrization.shapes(best.x, model_phases(n_phases))).net
    return best


def _maximise(f, starts, *, maxiter, fd_step, gtol) -> OptimizeResult:
    """L-BFGS-B on ``-f`` from each start (batched central-difference gradients); the best result.

    The result's ``fun`` is the maximum found and ``all`` lists every start's result.
    """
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
    best.all = results
    return best


# -- behind a servo ------------------------------------------------------------------
#: The keywords of :func:`servo_executed_shapes` that the servo functions forward as ``**options``.
_SERVO_OPTIONS = ("period", "samples_per_cycle", "substeps")


def _refuse_servo_options(who, options):
    refuse_unknown(who, options, _SERVO_OPTIONS)


def _servo_system(servo, who):
    if not isinstance(servo, ServoPlant):
        raise InputTypeError(f"{who}: servo must be a ServoPlant, got {type(servo).__name__}")
    if not isinstance(servo.plant, KinematicPlant):
        raise InputError(f"{who}: the servo must drive a KinematicPlant (every joint executed as the servo "
                         f"outputs it), got {servo.plant!r}")
    return servo.plant.system


def servo_executed_shapes(servo, parametrization, p, *, period: float = DEFAULT_PERIOD,
                          samples_per_cycle: int = SERVO_SAMPLES_PER_CYCLE,
                          substeps: int = SERVO_SUBSTEPS) -> np.ndarray:
    """The executed cycle (..., samples_per_cycle * substeps, n) of commanded parameters ``p`` (..., P).

    The command is sampled at ``samples_per_cycle`` phases ``2 pi k / N``
    (time ``k period / N``) and streamed to ``servo``; the result is the
    servo's periodic steady state, starting at the commanded phase 0.

    Parameters
    ----------
    servo : ServoPlant
        The position servo (lag, rate limit) in front of a :class:`~geogait.systems.KinematicPlant`.
    parametrization : GaitParametrization
        The gait family (:mod:`geogait.optimize.parametrize`); ``parametrization.shapes(p, phi)`` gives the
        joint angles (rad) of parameters ``p`` at phases ``phi``.
    p : array_like, shape (..., P)
        Commanded gait parameters; leading axes are a batch.
    period : float, default DEFAULT_PERIOD (2 pi)
        Duration of one cycle, in the simulator's time units.
    samples_per_cycle : int, default SERVO_SAMPLES_PER_CYCLE (100)
        Set-points streamed per cycle (the driver's rate).
    substeps : int, default SERVO_SUBSTEPS (2)
        Executed samples per set-point interval.

    Returns
    -------
    numpy.ndarray, shape (..., samples_per_cycle * substeps, n)
        Executed joint angles (rad) of one cycle of the steady state.

    Raises
    ------
    InputTypeError
        If ``servo`` is not a :class:`~geogait.systems.ServoPlant`.
    InputError
        If the servo does not drive a :class:`~geogait.systems.KinematicPlant`.
    PlantError
        If the servo does not settle into a periodic steady state
        (:func:`~geogait.systems.plants.servo_periodic_steady_state`).
    """
    _servo_system(servo, "servo_executed_shapes")
    phi = 2 * np.pi * np.arange(int(samples_per_cycle)) / int(samples_per_cycle)
    return servo_periodic_steady_state(servo, parametrization.shapes(np.asarray(p, dtype=float), phi), period,
                                       substeps=substeps)


def servo_cycle_motion(servo, parametrization, p, **options):
    """Net motion per cycle and metric length of the executed steady state of commanded ``p`` (..., P).

    A :class:`~geogait.systems.CycleMotion`; ``options`` as :func:`servo_executed_shapes`.

    Parameters
    ----------
    servo : ServoPlant
        The position servo in front of a :class:`~geogait.systems.KinematicPlant`.
    parametrization : GaitParametrization
        The gait family (:mod:`geogait.optimize.parametrize`); ``parametrization.shapes(p, phi)`` gives the
        joint angles (rad) of parameters ``p`` at phases ``phi``.
    p : array_like, shape (..., P)
        Commanded gait parameters; leading axes are a batch.
    **options
        ``period``, ``samples_per_cycle``, ``substeps`` of :func:`servo_executed_shapes`; any other name
        raises :class:`~geogait.errors.UnknownOptionError`.

    Returns
    -------
    CycleMotion
        ``net`` (..., 3): x, y (body lengths), theta (rad) per cycle; ``length`` (...): metric length.

    Raises
    ------
    UnknownOptionError
        If ``options`` holds a name :func:`servo_executed_shapes` does not take.
    """
    _refuse_servo_options("servo_cycle_motion", options)
    system = _servo_system(servo, "servo_cycle_motion")
    return cycle_motion(system, servo_executed_shapes(servo, parametrization, p, **options))


def servo_true_objective(servo, parametrization, objective=None, *, straight: bool = False,
                         straight_weight: float = STRAIGHT_WEIGHT, **options):
    """Batched ``f(p (..., P)) -> (...)``: the objective of the gait ``servo`` executes for command ``p``.

    ``straight=True`` subtracts the sidling-and-turning penalty as
    :func:`optimize_oracle` does; ``options`` as :func:`servo_executed_shapes`.

    Parameters
    ----------
    servo : ServoPlant
        The position servo in front of a :class:`~geogait.systems.KinematicPlant`.
    parametrization : GaitParametrization
        The gait family (:mod:`geogait.optimize.parametrize`); ``parametrization.shapes(p, phi)`` gives the
        joint angles (rad) of parameters ``p`` at phases ``phi``.
    objective : Objective, optional
        What is maximised, ``objective(net, length)`` (:mod:`geogait.optimize.objectives`); default
        :class:`~geogait.optimize.objectives.Efficiency` (``g_x / s``).
    straight : bool, default False
        Subtract ``straight_weight (y^2 + theta^2)`` of the executed net motion.
    straight_weight : float, default STRAIGHT_WEIGHT (10)
        Weight of that penalty, per body length^2 and rad^2.
    **options
        ``period``, ``samples_per_cycle``, ``substeps`` of :func:`servo_executed_shapes`; any other name
        raises :class:`~geogait.errors.UnknownOptionError`.

    Returns
    -------
    callable
        ``f(p)``: commanded parameters (..., P) -> objective (...) of the executed gaits.

    Raises
    ------
    UnknownOptionError
        If ``options`` holds a name :func:`servo_executed_shapes` does not take.
    """
    _refuse_servo_options("servo_true_objective", options)
    objective = Efficiency() if objective is None else objective
    _servo_system(servo, "servo_true_objective")

    def f(p):
        motion = servo_cycle_motion(servo, parametrization, p, **options)
        value = objective(motion.net, motion.length)
        return value - sidling_turning_penalty(motion.net, straight_weight) if straight else value

    return f


def optimize_servo_oracle(servo, parametrization, starts, objective=None, *, maxiter: int = 500,
                          fd_step: float = 1e-6, gtol: float = 1e-8, straight: bool = False,
                          straight_weight: float = STRAIGHT_WEIGHT, **options):
    """Maximise the objective of the *executed* gait over commanded parameters, from each start.

    As :func:`optimize_oracle`, with every candidate scored on the servo's
    noise-free periodic steady state (``options``: ``period``,
    ``samples_per_cycle``, ``substeps`` of :func:`servo_executed_shapes`).
    The result's ``x`` is the best commanded gait, ``fun`` its (penalised,
    when ``straight``) objective, ``objective_value`` the plain objective of
    its executed gait, ``net`` the executed gait's net motion per cycle.

    Parameters
    ----------
    servo : ServoPlant
        The position servo in front of a :class:`~geogait.systems.KinematicPlant`.
    parametrization : GaitParametrization
        The gait family (:mod:`geogait.optimize.parametrize`); ``parametrization.shapes(p, phi)`` gives the
        joint angles (rad) of parameters ``p`` at phases ``phi``.
    starts : array_like, shape (P,) or (k, P)
        The commanded parameter vector(s) to start from.
    objective : Objective, optional
        What is maximised, ``objective(net, length)`` (:mod:`geogait.optimize.objectives`); default
        :class:`~geogait.optimize.objectives.Efficiency` (``g_x / s``).
    maxiter : int, default 500
        L-BFGS-B iterations per start; 0 only scores the starts.
    fd_step : float, default 1e-6
        Step of the central finite differences of the gradient, in parameter units.
    gtol : float, default 1e-8
        L-BFGS-B's projected-gradient tolerance.
    straight : bool, default False
        Maximise the objective minus ``straight_weight (y^2 + theta^2)`` of the executed net motion.
    straight_weight : float, default STRAIGHT_WEIGHT (10)
        Weight of that penalty, per body length^2 and rad^2.
    **options
        ``period``, ``samples_per_cycle``, ``substeps`` of :func:`servo_executed_shapes`; any other name
        raises :class:`~geogait.errors.UnknownOptionError`.

    Returns
    -------
    scipy.optimize.OptimizeResult
        The best start's result, with ``objective_value``, ``net`` and ``all`` added.

    Raises
    ------
    UnknownOptionError
        If ``options`` holds a name :func:`servo_executed_shapes` does not take (before any work).
    """
    _refuse_servo_options("optimize_servo_oracle", options)
    f = servo_true_objective(servo, parametrization, objective, straight=straight,
                             straight_weight=straight_weight, **options)
    best = _maximise(f, starts, maxiter=maxiter, fd_step=fd_step, gtol=gtol)
    best.objective_value = float(servo_true_objective(servo, parametrization, objective, **options)(best.x[None])[0])
    best.net = servo_cycle_motion(servo, parametrization, best.x, **options).net
    return best


# -- with passive joints ---------------------------------------------------------------
#: Phases of the oracle's periodic passive response: the trapezoid rule's error in the passive angles of
#: the 3-link and 9-link cases of geogait.systems.suds is below 1e-9 rad against a Radau time integration
#: at 256 (scratch check; tests/test_periodic.py checks 1e-6).
PASSIVE_N_PHASES = 256


def passive_cycle_motion(plant, parametrization, p, *, period: float = DEFAULT_PERIOD,
                         n_phases: int = PASSIVE_N_PHASES) -> CycleMotion:
    """Net motion per cycle and metric length of the periodic response to the actuated gait ``p`` (..., P).

    The length counts the body's and the dampers' dissipation, as the plant's
    cost rate does: ``ds^2 = dr^T (M + D) dr`` on each chord.

    Parameters
    ----------
    plant : PassiveJointPlant
        The plant with passive (sprung, damped) joints (thesis §4.1).
    parametrization : GaitParametrization
        The family of the *actuated* joints' gait (angles in rad).
    p : array_like, shape (..., P)
        Actuated gait parameters; leading axes are a batch.
    period : float, default DEFAULT_PERIOD (2 pi)
        Duration of one cycle, in the simulator's time units (the passive response depends on it).
    n_phases : int, default PASSIVE_N_PHASES (256)
        Phases of the periodic response, ``2 pi j / n_phases``.

    Returns
    -------
    CycleMotion
        ``net`` (..., *pose_shape) per cycle in the plant's group and ``length`` (...).

    Raises
    ------
    InputTypeError
        If ``plant`` is not a :class:`~geogait.systems.PassiveJointPlant`.
    """
    if not isinstance(plant, PassiveJointPlant):
        raise InputTypeError(f"passive_cycle_motion: plant must be a PassiveJointPlant, got {type(plant).__name__}")
    phi = model_phases(n_phases)
    p = np.asarray(p, dtype=float)
    r, _ = plant.periodic_response(parametrization.shapes(p, phi), parametrization.phase_derivative(p, phi), period)
    closed = np.concatenate([r, r[..., :1, :]], axis=-2)
    step, ds = chord_steps(plant.system, closed)
    dp = np.diff(closed[..., plant.passive], axis=-2)
    ds = np.sqrt(ds ** 2 + np.einsum("...i,ij,...j->...", dp, plant.damping, dp))
    group = plant.group
    return CycleMotion(net=group.product(group.exp(step), axis=-1 - len(group.pose_shape)), length=ds.sum(axis=-1))


def passive_true_objective(plant, parametrization, objective=None, *, period: float = DEFAULT_PERIOD,
                           n_phases: int = PASSIVE_N_PHASES):
    """Batched ``f(p (..., P)) -> (...)``: the objective of the actuated gait ``p`` on the passive plant.

    Parameters
    ----------
    plant : PassiveJointPlant
        The plant with passive (sprung, damped) joints (thesis §4.1).
    parametrization : GaitParametrization
        The family of the *actuated* joints' gait (angles in rad).
    objective : Objective, optional
        What is maximised, ``objective(net, length)`` (:mod:`geogait.optimize.objectives`); default
        :class:`~geogait.optimize.objectives.Efficiency` (``g_x / s``).
    period : float, default DEFAULT_PERIOD (2 pi)
        Duration of one cycle, in the simulator's time units (the passive response depends on it).
    n_phases : int, default PASSIVE_N_PHASES (256)
        Phases of the periodic response, ``2 pi j / n_phases``.

    Returns
    -------
    callable
        ``f(p)``: actuated parameters (..., P) -> objective (...) of the periodic response.
    """
    objective = Efficiency() if objective is None else objective

    def f(p):
        motion = passive_cycle_motion(plant, parametrization, p, period=period, n_phases=n_phases)
        return objective(motion.net, motion.length)

    return f


#: Weight of the quadratic penalty on actuated angles beyond ``max_angle`` (per rad^2, mean over phases).
ANGLE_PENALTY = 10.0


def optimize_passive_oracle(plant, parametrization, starts, objective=None, *, period: float = DEFAULT_PERIOD,
                            n_phases: int = PASSIVE_N_PHASES, maxiter: int = 500, fd_step: float = 1e-6,
                            gtol: float = 1e-8, max_angle: float | None = None):
    """Maximise the objective of the passive plant's response over the actuated gait, from each start.

    As :func:`optimize_oracle`; the result's ``x`` is the best actuated gait,
    ``fun`` (and ``objective_value``) its objective and ``net`` its net motion
    per cycle. ``max_angle`` (rad) keeps the actuated joints within
    ``|r_u| <= max_angle`` by a quadratic penalty (:data:`ANGLE_PENALTY`)
    on the excess: the Purcell models let links pass through each other, and
    without it the optimum may bend a joint past pi.

    Parameters
    ----------
    plant : PassiveJointPlant
        The plant with passive (sprung, damped) joints (thesis §4.1).
    parametrization : GaitParametrization
        The family of the *actuated* joints' gait (angles in rad).
    starts : array_like, shape (P,) or (k, P)
        The actuated parameter vector(s) to start from.
    objective : Objective, optional
        What is maximised, ``objective(net, length)`` (:mod:`geogait.optimize.objectives`); default
        :class:`~geogait.optimize.objectives.Efficiency` (``g_x / s``).
    period : float, default DEFAULT_PERIOD (2 pi)
        Duration of one cycle, in the simulator's time units (the passive response depends on it).
    n_phases : int, default PASSIVE_N_PHASES (256)
        Phases of the periodic response, ``2 pi j / n_phases``.
    maxiter : int, default 500
        L-BFGS-B iterations per start; 0 only scores the starts.
    fd_step : float, default 1e-6
        Step of the central finite differences of the gradient, in parameter units.
    gtol : float, default 1e-8
        L-BFGS-B's projected-gradient tolerance.
    max_angle : float, optional
        Bound (rad) on ``|r_u|`` of the actuated joints, kept by the penalty; default none.

    Returns
    -------
    scipy.optimize.OptimizeResult
        The best start's result, with ``objective_value``, ``net`` and ``all`` added.

    Raises
    ------
    InputError
        If ``max_angle`` is not a positive finite angle.
    """
    f = passive_true_objective(plant, parametrization, objective, period=period, n_phases=n_phases)
    g = f
    if max_angle is not None:
        if not (np.isfinite(max_angle) and max_angle > 0):
            raise InputError(f"optimize_passive_oracle: max_angle must be a positive angle, got {max_angle!r}")
        phi = model_phases(n_phases)

        def g(p):
            excess = np.maximum(np.abs(parametrization.shapes(p, phi)) - max_angle, 0.0)
            return f(p) - ANGLE_PENALTY * np.mean(excess ** 2, axis=(-2, -1))
    best = _maximise(g, starts, maxiter=maxiter, fd_step=fd_step, gtol=gtol)
    best.fun = best.objective_value = float(f(np.asarray(best.x)[None])[0])
    best.net = passive_cycle_motion(plant, parametrization, best.x, period=period, n_phases=n_phases).net
    return best
