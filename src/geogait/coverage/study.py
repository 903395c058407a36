"""Optimising a gait library for coverage, and recovering after a joint locks (thesis §3.6–3.8).

Each iteration runs each of the K gaits for its own noisy trial, fits its
phase-local model, predicts every gait's net motion as a function of its
parameters, and steps all gaits together up the gradient of ``-h_k``
(:class:`~geogait.coverage.CoverageObjective`), each with its own
Mahalanobis-limited step (eq. 2.22) — :class:`~geogait.optimize.optimizer.GaitOptimizer`
with a library objective and :data:`COVERAGE_RULE`. The gradient goes
through the gaits' net motions (:func:`~geogait.optimize.optimizer.chain_gradient`) and
uses the hard minimum over words: h_k is piecewise smooth, and its central
difference at a point is the gradient of the word nearest each goal (a
subgradient), which ``benchmarks/coverage_gradient.py`` compares with soft minima.

Gaits are :func:`library_parametrization`: the base-point form of eqs.
3.10–3.12 with the base point ``b`` shared by all gaits, so that cycles start
and end at the same shape and words compose by group multiplication (§3.5).
We share it by holding it at the start's base point (the straight body,
``r(0) = 0``, for the §3.7 sine starts): tying a free ``b`` across gaits
would couple the gaits' separate Mahalanobis steps.

Joint locking (§3.8): after the first stage, the joint with the largest
amplitude in the best library is locked at its base-point value (a
:class:`~geogait.systems.LockedJointSystem`: no channel, no noise) and the
library, without that joint's parameters (:func:`~geogait.optimize.parametrize.drop_joint`),
is optimised again on the remaining joints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from geogait.errors import GeogaitError, InputError
from geogait.lie.groups import DEFAULT_ROTATION_WEIGHT
from geogait.optimize.parametrize import (BasePointBumps, MaskedParametrization, drop_joint, largest_amplitude_joint)
from geogait.coverage.cost import CoverageObjective
from geogait.coverage.goals import GoalSet

__all__ = ["COVERAGE_RULE", "LIBRARY_BUMPS", "LIBRARY_OVERLAP", "SINE_AMPLITUDE", "library_parametrization",
           "sine_start", "true_library_nets", "LibraryStage", "optimize_library"]

#: Optimizer options of a coverage run: the thesis's gradient direction with the Mahalanobis step
#: (eq. 2.22; one chain-rule gradient per gait, no model search, which with h_k in the loop costs
#: several times more per iteration), our adaptive radius, pooling and rejection (the GaitOptimizer
#: defaults); no command map (a simulated kinematic plant executes what it is told, plus noise).
COVERAGE_RULE = {"step_rule": "gradient", "command_map": False}
#: N_o and f of eqs. 3.10–3.12 (§3.6.2: N_o = 18, f = 3). In our bump convention (see
#: :mod:`geogait.optimize.parametrize`) this keeps 15 bumps per joint, not the thesis's 16.
LIBRARY_BUMPS, LIBRARY_OVERLAP = 18, 3.0
#: Amplitude (rad) of the §3.7 initial sines; the thesis gives none. 1 rad as the Chapter II
#: reciprocal starts (:meth:`geogait.optimize.parametrize.EllipseBumps.reciprocal`).
SINE_AMPLITUDE = 1.0


def library_parametrization(shape_dim: int, *, n_bumps: int = LIBRARY_BUMPS, overlap: float = LIBRARY_OVERLAP,
                            base_point=None) -> MaskedParametrization:
    """Base-point gaits (eqs. 3.10–3.12) of ``shape_dim`` joints with the base point held at ``base_point``
    (default the origin of shape space): ``c``, ``a`` and the bumps are free.

    Parameters
    ----------
    shape_dim : int
        The number of joints (shape variables).
    n_bumps : int, default :data:`LIBRARY_BUMPS` (18), keyword-only
        ``N_o`` of eqs. 3.10–3.12: bumps per joint before those whose support
        covers phase 0 are dropped.
    overlap : float, default :data:`LIBRARY_OVERLAP` (3.0), keyword-only
        ``f``, the number of bumps covering each phase
        (:func:`~geogait.optimize.parametrize.bump_basis`).
    base_point : array_like (shape_dim,), optional, keyword-only
        The shape ``b = r(0)`` every gait starts and ends at, radians
        (default the straight body, all zeros).

    Returns
    -------
    MaskedParametrization
        Over :class:`~geogait.optimize.parametrize.BasePointBumps`, with
        ``b`` held at ``base_point``.

    Raises
    ------
    InputError
        If ``base_point`` is not ``shape_dim`` finite numbers.
    ValueError
        For sizes :class:`~geogait.optimize.parametrize.BasePointBumps` refuses
        (``shape_dim`` not a positive integer, ``overlap`` not in ``(0, n_bumps]``).
    """
    base = BasePointBumps(int(shape_dim), n_bumps, overlap)
    n = base.shape_dim
    b = np.zeros(n) if base_point is None else np.asarray(base_point, dtype=float)
    if b.shape != (n,) or not np.all(np.isfinite(b)):
        raise InputError(f"library_parametrization: base_point must be {n} finite numbers, got {base_point!r}")
    free = np.ones(base.n_params, dtype=bool)
    free[n:2 * n] = False
    return MaskedParametrization(base, free, base.pack(b=b))


def sine_start(par: MaskedParametrization, n_gaits: int, rng: np.random.Generator,
               amplitude: float = SINE_AMPLITUDE):
    """The §3.7 start: each gait a sine on a random joint, distinct while there are joints enough.

    Returns ``(q (K, Q), joints (K,))`` with ``q`` the free parameters of ``par``.
    "The stimulated joint was distinct for each gait", except that with fewer
    joints than gaits joints repeat (the 3-link swimmer: one gait repeated).

    Parameters
    ----------
    par : MaskedParametrization
        The library's parametrization (:func:`library_parametrization`).
    n_gaits : int
        K, the number of gaits.
    rng : numpy.random.Generator
        Draws the joints.
    amplitude : float, default :data:`SINE_AMPLITUDE` (1.0)
        Amplitude of each sine, radians (the ``a`` coefficient of its joint).

    Returns
    -------
    q : ndarray (K, Q)
        The free parameters of the K gaits.
    joints : ndarray (K,) of int
        The joint each gait stimulates.
    """
    n = par.shape_dim
    joints = rng.permutation(n)[:n_gaits]
    if n < n_gaits:
        joints = np.concatenate([joints, rng.integers(0, n, n_gaits - n)])
    a = amplitude * np.eye(n)[joints]  # (K, n)
    full = np.stack([par.base.pack(a=ai) for ai in a])
    return par.restrict(full), joints


def true_library_nets(system, par, params, n_steps: int = 512) -> np.ndarray:
    """Exact net motions per cycle (K, *pose) of the gaits ``params`` (K, P) on ``system`` (no noise).

    Parameters
    ----------
    system : StokesianSystem
        The simulated system.
    par : GaitParametrization
        The parametrization of ``params`` (its ``gait(p)`` is a callable of
        phase).
    params : array_like (K, P)
        One parameter vector per gait.
    n_steps : int, default 512
        Samples per cycle of the exact reconstruction
        (:func:`~geogait.systems.gait_motion`), at least 3.

    Returns
    -------
    ndarray (K, *pose)
        Each gait's net motion per cycle (on SE(2) ``(x, y, theta)``, body
        lengths and radians).
    """
    from geogait.systems import gait_motion

    return np.stack([gait_motion(system, par.gait(p), n_steps).net for p in np.asarray(params, dtype=float)])


@dataclass(frozen=True)
class LibraryStage:
    """One stage of a library optimisation (before or after a joint locked).

    ``h_measured[i]`` is h_k of the mean measured net motions of iteration i's
    trials; ``h_true[i]`` the exact h_k of the gaits run in iteration i;
    ``params`` (nit + 1, K, P) the free parameters run (the last: proposed);
    ``best`` (K, P) the recommended library and ``best_nets`` its exact nets.

    Attributes
    ----------
    system : StokesianSystem
        The system of the stage (a :class:`~geogait.systems.LockedJointSystem`
        after a joint locked).
    parametrization : MaskedParametrization
        The library's parametrization in this stage.
    h_measured : ndarray (nit,)
        Per iteration, h_k of the mean measured net motions of its trials
        (body lengths).
    h_true : ndarray (nit,)
        Per iteration, the exact h_k of the gaits run (body lengths; NaN
        without exact motions).
    params : ndarray (nit + 1, K, P)
        The free parameters of each iteration's gaits; the last row is the
        proposal after the last iteration.
    best : ndarray (K, P)
        The recommended library.
    best_nets : ndarray (K, *pose)
        Its exact net motions per cycle.
    h_best : float
        Its exact h_k (body lengths).
    result : object
        The optimizer's result (:meth:`~geogait.optimize.optimizer.GaitOptimizer.run`).
    """

    system: object
    parametrization: MaskedParametrization
    h_measured: np.ndarray
    h_true: np.ndarray
    params: np.ndarray
    best: np.ndarray
    best_nets: np.ndarray
    h_best: float
    result: object

    def to_dict(self) -> dict:
        return {"system": repr(self.system), "shape_dim": self.parametrization.shape_dim,
                "h_measured": self.h_measured.tolist(), "h_true": self.h_true.tolist(),
                "best": self.best.tolist(), "best_nets": self.best_nets.tolist(), "h_best": self.h_best,
                "best_full": self.parametrization.expand(self.best).tolist()}


def _stage(system, par, objective, q0, *, iterations, cycles, seed, checkpoint, progress, eta, alpha,
           options, scored) -> LibraryStage:
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.sources.runners import SimulatedTrialSource

    source = SimulatedTrialSource(system, record_cost=False, eta=eta, alpha=alpha)
    opt = GaitOptimizer(source, par, scored, iterations=iterations, cycles=cycles, checkpoint=checkpoint,
                        progress=progress, **{**COVERAGE_RULE, **(options or {})})
    res = opt.run(q0, seed=seed, resume=checkpoint is not None)
    params = np.asarray(res.params, dtype=float)
    h_true = np.array([objective.cost(true_library_nets(system, par, q)) for q in params[:-1]])
    best_nets = true_library_nets(system, par, res.x)
    measured = np.array([objective.cost(np.asarray(r["measured_net"], dtype=float)) for r in res.records])
    return LibraryStage(system=system, parametrization=par, h_measured=measured,
                        h_true=h_true, params=params, best=np.asarray(res.x), best_nets=best_nets,
                        h_best=float(objective.cost(best_nets)), result=res)


def _checkpoint_iterations(path: Path) -> int:
    """Iterations recorded in an optimizer checkpoint (0 when there is none)."""
    from geogait.data.fileio import read_json

    if not path.exists():
        return 0
    data = read_json(path, what="checkpoint")
    try:
        return len(data["history"]["records"])
    except (KeyError, TypeError):
        raise InputError(f"{path} is not a geogait checkpoint (no history.records)") from None


def optimize_library(system, goals: GoalSet, *, n_gaits: int = 3, k: int = 4, iterations: int = 30,
                     locked_iterations: int = 0, cycles: float = 30, seed: int = 0, out=None, progress=False,
                     eta: float = 0.025, alpha: float = 0.05, rotation_weight: float = DEFAULT_ROTATION_WEIGHT,
                     temperature: float | None = None, start=None, options: dict | None = None,
                     keep_first_stage: bool = False) -> dict:
    """Optimise a library of ``n_gaits`` gaits on a simulated ``system`` for coverage of ``goals`` (§3.6–3.8).

    ``iterations`` rounds of K trials of ``cycles`` cycles from ``start``
    (free parameters (K, Q) of :func:`library_parametrization`; default the
    §3.7 sines, drawn from ``seed``); then, if ``locked_iterations > 0``, the
    largest-amplitude joint is locked and the library optimised for that many
    rounds more. With ``out`` each stage checkpoints into ``out/before`` and
    ``out/after`` and a repeated call resumes. ``options`` override
    :data:`COVERAGE_RULE` and the other :class:`~geogait.optimize.optimizer.GaitOptimizer`
    options. Returns ``{"before": LibraryStage, "after": LibraryStage or None,
    "locked_joint", "locked_value", "start_joints", "objective"}``. With
    ``keep_first_stage=True`` a locked stage that fails (a trial that cannot
    be phased or fitted) is recorded as ``"after_error"`` and the first
    stage is still returned (a study keeps the run); otherwise it raises.

    Parameters
    ----------
    system : StokesianSystem
        The simulated system; it must move on the goals' group.
    goals : GoalSet
        The weighted goal motions (:mod:`geogait.coverage.goals`).
    n_gaits : int, default 3, keyword-only
        K, the library's size.
    k : int, default 4, keyword-only
        The longest word of the coverage cost, in letters (cycles).
    iterations : int, default 30, keyword-only
        Rounds of K trials of the first stage, at least 1.
    locked_iterations : int, default 0, keyword-only
        Rounds after the largest-amplitude joint is locked; 0 skips the
        locked stage.
    cycles : float, default 30, keyword-only
        Cycles per trial.
    seed : int, default 0, keyword-only
        Seeds the start's sines and the first stage's trials (the locked
        stage's with ``seed + 1``).
    out : str or path, optional, keyword-only
        Checkpoint folder (``out/before``, ``out/after``); a repeated call
        resumes from it.
    progress : bool or reporter, default False, keyword-only
        The optimizer's progress display (:class:`~geogait.optimize.optimizer.GaitOptimizer`).
    eta : float, default 0.025, keyword-only
        Noise magnitude of the simulated shape driver (eq. 2.18), 1/sqrt(time).
    alpha : float, default 0.05, keyword-only
        Attraction rate of the driver's deviation back to the gait (eq. 2.18), 1/time.
    rotation_weight : float, default :data:`~geogait.lie.groups.DEFAULT_ROTATION_WEIGHT` (1/pi), keyword-only
        Body lengths per radian of rotation in the coverage distance.
    temperature : float, optional, keyword-only
        A soft-minimum temperature (body lengths) for the objective the
        optimizer climbs; the reported h_k always uses the hard minimum.
        None (default): hard minimum throughout.
    start : array_like (K, Q), optional, keyword-only
        The free parameters of the starting library (default the §3.7 sines
        of :func:`sine_start`).
    options : dict, optional, keyword-only
        :class:`~geogait.optimize.optimizer.GaitOptimizer` keywords, over
        :data:`COVERAGE_RULE`.
    keep_first_stage : bool, default False, keyword-only
        Keep the first stage when the locked stage fails (``"after_error"``)
        instead of raising.

    Returns
    -------
    dict
        ``"before"`` and ``"after"`` (:class:`LibraryStage`, ``"after"`` None
        without a locked stage), ``"locked_joint"``, ``"locked_value"``
        (the held joint angle), ``"start_joints"`` (None with ``start``), ``"objective"``
        (the hard-minimum :class:`~geogait.coverage.CoverageObjective`), and
        possibly ``"after_error"``.

    Raises
    ------
    InputError
        For goals that are not a GoalSet, a bad count, a system on another
        group than the goals, or a checkpoint folder whose locked stage
        started from a first stage of another length.
    GeogaitError
        What a trial, a fit or the optimizer raises (a failed locked stage
        only without ``keep_first_stage``).
    """
    _check_library_request(system, goals, iterations=iterations, locked_iterations=locked_iterations,
                           n_gaits=n_gaits, k=k)
    objective, scored = _library_objectives(goals, n_gaits, k, rotation_weight, temperature)
    par = library_parametrization(system.shape_dim)
    q0, start_joints = _library_start(par, n_gaits, seed, start)
    out = None if out is None else Path(out)
    _check_resumable(out, iterations, locked_iterations)
    run = {"cycles": cycles, "progress": progress, "eta": eta, "alpha": alpha, "options": options, "scored": scored}
    before = _stage(system, par, objective, q0, iterations=iterations, seed=seed,
                    checkpoint=None if out is None else out / "before" / "checkpoint.json", **run)
    result = {"before": before, "after": None, "locked_joint": None, "locked_value": None,
              "start_joints": None if start_joints is None else start_joints.tolist(), "objective": objective}
    if locked_iterations == 0:
        return result
    return _locked_stage(result, system, par, objective, before, iterations=locked_iterations, seed=seed, out=out,
                         keep_first_stage=keep_first_stage, **run)


def _check_library_request(system, goals, *, iterations, locked_iterations, n_gaits, k) -> None:
    """Refuse goals that are not a GoalSet, a bad count or a system on another group than the goals."""
    if not isinstance(goals, GoalSet):
        raise InputError(f"optimize_library: goals must be a GoalSet (geogait.coverage.goals), "
                         f"got {type(goals).__name__}")
    for name, v, low in (("iterations", iterations, 1), ("locked_iterations", locked_iterations, 0),
                         ("n_gaits", n_gaits, 1), ("k", k, 1)):
        if isinstance(v, bool) or int(v) != v or v < low:
            raise InputError(f"optimize_library: {name} must be an integer >= {low}, got {v!r}")
    if system.group is not goals.group:
        raise InputError(f"optimize_library: {system!r} moves on {system.group!r} but the goals are on "
                         f"{goals.group!r}")


def _library_objectives(goals, n_gaits, k, rotation_weight, temperature):
    """The hard-minimum coverage objective that is reported, and the (maybe soft) one the optimizer climbs."""
    objective = CoverageObjective(goals.goals, goals.weights, n_gaits=n_gaits, k=k, group=goals.group,
                                  rotation_weight=rotation_weight)
    scored = objective if temperature is None else CoverageObjective(
        goals.goals, goals.weights, n_gaits=n_gaits, k=k, group=goals.group, rotation_weight=rotation_weight,
        temperature=temperature)
    return objective, scored


def _library_start(par, n_gaits, seed, start):
    """The starting free parameters (K, Q) and the sines' joints (None for a given ``start``)."""
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(0,)))
    start_joints = None
    if start is None:
        q0, start_joints = sine_start(par, n_gaits, rng)
    else:
        q0 = np.asarray(start, dtype=float)
    return q0, start_joints


def _check_resumable(out, iterations, locked_iterations) -> None:
    """Refuse to resume a locked stage that started from a first stage of another length."""
    if out is not None and locked_iterations and (out / "after" / "checkpoint.json").exists():
        done = _checkpoint_iterations(out / "before" / "checkpoint.json")
        if done != iterations:
            raise InputError(f"optimize_library: the locked stage in {out / 'after'} started from a first stage of "
                             f"{done} iterations, not {iterations}; its joint and start would differ. Keep "
                             f"iterations={done}, or remove {out / 'after'} to redo the locked stage")


def _locked_stage(result, system, par, objective, before, *, iterations, seed, out, keep_first_stage,
                  **run) -> dict:
    """Lock the first stage's largest-amplitude joint and optimise the reduced library; fill ``result``."""
    from geogait.systems import LockedJointSystem

    full = par.expand(before.best)
    joint = largest_amplitude_joint(par.base, full)
    _, reduced_full, value = drop_joint(par.base, full, joint)
    locked = LockedJointSystem(system, joint, value)
    reduced = library_parametrization(locked.shape_dim, base_point=np.delete(par.values[par.shape_dim:2 * par.shape_dim],
                                                                             joint))
    result.update(locked_joint=int(joint), locked_value=float(value))
    try:
        after = _stage(locked, reduced, objective, reduced.restrict(reduced_full), iterations=iterations,
                       seed=int(seed) + 1, checkpoint=None if out is None else out / "after" / "checkpoint.json",
                       **run)
    except GeogaitError as exc:
        if not keep_first_stage:
            raise
        result["after_error"] = f"{type(exc).__name__}: {exc}"
        return result
    result["after"] = after
    return result
