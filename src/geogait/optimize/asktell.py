"""Ask/tell: a user's own robot loop drives :class:`~geogait.optimize.optimizer.GaitOptimizer` (pycma's manner).

::

    opt = GaitOptimizer(source, par, "straight", iterations=10).start(p0, seed=1)
    while not opt.done:
        proposal = opt.ask()                 # the gait to run next (params, gait, predicted, set-points)
        trajectory = my_robot.run(proposal)  # the user's own trial, a geogait Trajectory
        opt.tell(trajectory)                 # fit, measure, step; checkpoint when a round is complete
    result = opt.result()

:meth:`AskTellMixin.start` begins (or, with ``resume=True``, resumes from the
checkpoint) a run; :meth:`AskTellMixin.ask` returns the next
:class:`~geogait.optimize.proposal.Proposal`; :meth:`AskTellMixin.tell` takes
the trial that ran it. A library of K gaits asks for its K gaits one after
another; the step is taken when the round's K trials are told.
:meth:`GaitOptimizer.run` is this loop with the source's ``run`` as the
robot, so both reach the same numbers from the same seed and trials.

Every computation of ``tell`` (and of ``run``) runs with the BLAS pinned to
one thread (:func:`one_blas_thread`): a multithreaded BLAS sums in an order
that depends on the thread count, the last bits of the least-squares fits
then differ, and comparisons of noisy estimates (accept or reject a trial,
the radius rule, the best gait, a coverage library's nearest word) amplify
them into different paths. With one thread a seed gives the same run on any
machine setting.
"""

from __future__ import annotations

import copy
import dataclasses
import numbers
import time
from dataclasses import dataclass

import numpy as np

from geogait.errors import GeogaitError, InputError, InputTypeError, refuse_unknown
from geogait.optimize.proposal import Proposal
from geogait.optimize.result import (NonFiniteStepError, OptimizationResult, Status, completion_status,
                                     make_result)
from geogait.optimize.trials import RunMemory
from geogait.threads import one_blas_thread

__all__ = ["AskTellMixin", "AskTellError", "RunState", "one_blas_thread", "DEFAULT_SETPOINT_RATE"]

#: Set-point rate (Hz) of the table :meth:`AskTellMixin.ask` makes when the joint limits are known
#: (the default rate of :class:`~geogait.sources.hardware.source.HardwareTrialSource` and ``geogait propose``).
DEFAULT_SETPOINT_RATE = 50.0


class AskTellError(GeogaitError, RuntimeError):
    """``ask``/``tell`` called out of order (before ``start``, ``tell`` without ``ask``, after a failure)."""


@dataclass
class RunState:
    """Where a started run stands: its memory and history, its generator, the round under way.

    ``p`` is the parameters of the round to run next ((P,), or (K, P) for a
    library), ``pending`` the trials of that round told so far, ``asked`` the
    proposal handed out and not yet told, ``t0`` when the round's first gait
    was asked, ``status`` a failure or interruption (None while all is well).

    Attributes
    ----------
    memory : RunMemory
        The run's trials so far (:class:`~geogait.optimize.trials.RunMemory`).
    history : dict
        ``records`` (the :class:`~geogait.optimize.result.IterationRecord` of each round) and ``params``
        (the parameters each round ran: the proposed ones, or those given to ``tell``), as checkpoints store them.
    rng : numpy.random.Generator
        The run's generator (trial noise).
    seed : int or None
        The seed the generator was made from; None when the caller gave a generator.
    p : numpy.ndarray, shape (P,) or (K, P)
        Parameters of the round to run next.
    pending : list, default []
        Trials of that round told so far.
    asked : Proposal or None, default None
        The proposal handed out and not yet told.
    asked_for : tuple or None, default None
        The ``(rate, period)`` its set-point table was made for (None: made by :meth:`GaitOptimizer.run`).
    cycles_used : float, default 0
        Cycles of every trial so far.
    t0 : float or None, default None
        :func:`time.perf_counter` when the round's first gait was asked (seconds).
    status : Status or None, default None
        A failure or interruption; None while all is well.
    failure : BaseException or None, default None
        The exception behind a failed ``status``.
    """

    memory: RunMemory
    history: dict
    rng: np.random.Generator
    seed: int | None
    p: np.ndarray
    pending: list = dataclasses.field(default_factory=list)
    asked: Proposal | None = None
    asked_for: tuple | None = None
    cycles_used: float = 0.0
    t0: float | None = None
    status: Status | None = None
    failure: BaseException | None = None


def _check_seed(seed, where: str) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InputError(f"{where}: seed must be a whole number >= 0, got {seed!r}")
    return int(seed)


def _snapshot(state: RunState) -> dict:
    """What a tell may change of ``state`` (undone by :func:`_restore` when the tell fails)."""
    memory = state.memory
    return {"n_rounds": len(memory.rounds), "incumbent": memory.incumbent, "last_step": memory.last_step,
            "last_record": memory.last_record, "accepted": list(memory.accepted),
            "command_map": copy.deepcopy(memory.command_map), "pending": list(state.pending),
            "asked": state.asked, "asked_for": state.asked_for, "p": state.p,
            "params": list(state.history["params"]), "n_records": len(state.history["records"]),
            "cycles_used": state.cycles_used, "t0": state.t0, "status": state.status}


def _restore(state: RunState, saved: dict) -> None:
    """Put ``state`` back as :func:`_snapshot` found it (in place: the memory and history are the run's own)."""
    memory, n = state.memory, saved["n_rounds"]
    for name in ("rounds", "params", "measured", "measured_se"):
        del getattr(memory, name)[n:]
    memory.accepted[:] = saved["accepted"]
    memory.incumbent, memory.last_step = saved["incumbent"], saved["last_step"]
    memory.last_record, memory.command_map = saved["last_record"], saved["command_map"]
    for cache in (memory.precision, memory.shapes, memory.same):  # keyed by round indices: forget the undone
        for key in [key for key in cache if key[0] >= n or (cache is memory.same and key[1] >= n)]:
            del cache[key]
    state.pending[:] = saved["pending"]
    state.history["params"][:] = saved["params"]
    del state.history["records"][saved["n_records"]:]
    state.asked, state.asked_for, state.p = saved["asked"], saved["asked_for"], saved["p"]
    state.cycles_used, state.t0, state.status = saved["cycles_used"], saved["t0"], saved["status"]


class AskTellMixin:
    """The ask/tell methods of :class:`~geogait.optimize.optimizer.GaitOptimizer` (see the module docstring)."""

    _state: RunState | None = None

    def start(self, p0=None, *, seed: int | None = None, rng: np.random.Generator | None = None,
              resume: bool = False, **unknown):
        """Begin a run at ``p0`` (or resume the checkpoint's); returns the optimizer, for chaining.

        Parameters
        ----------
        p0 : array_like (P,) or (K, P), optional
            The start's parameters (a library's K gaits); not needed when resuming.
        seed : int, optional
            Seed of the run's generator (:attr:`rng`); drawn from fresh entropy
            and recorded when neither ``seed`` nor ``rng`` is given.
        rng : numpy.random.Generator, optional
            The run's generator instead (its seed is then not known: None is recorded).
        resume : bool, default False
            Continue the run of :attr:`checkpoint` when it exists (its start,
            history and generator state replace ``p0`` and the generator's state).
        **unknown
            Refused: any other keyword raises :class:`~geogait.errors.UnknownOptionError` naming it.

        Returns
        -------
        GaitOptimizer
            ``self``.

        Raises
        ------
        InputError
            Both ``seed`` and ``rng``, a bad seed, no ``p0`` for a new run, or parameters of the wrong shape.
        UnknownOptionError
            An unknown keyword.
        CheckpointError
            A checkpoint that is damaged or belongs to another run.
        """
        refuse_unknown("GaitOptimizer.start", unknown, ("seed", "rng", "resume"))
        return self._start(p0, seed=seed, rng=rng, resume=resume, where="GaitOptimizer.start")

    def _start(self, p0, *, seed, rng, resume, where):
        """:meth:`start` (``where`` names the public method in messages: ``start`` or ``run``)."""
        if rng is not None and seed is not None:
            raise InputError(f"{where}: give rng or seed, not both")
        if rng is None:
            seed = int(np.random.SeedSequence().entropy) if seed is None else _check_seed(seed, where)
            rng = np.random.default_rng(seed)
        elif not isinstance(rng, np.random.Generator):
            raise InputTypeError(f"{where}: rng must be a numpy.random.Generator, got {type(rng).__name__}")
        memory = RunMemory()
        if resume and self.checkpoint is not None and self.checkpoint.exists():
            history, rng_state = self.load_checkpoint(rng)
            memory = self._restore_memory(history)
            rng.bit_generator.state = rng_state
            p = np.asarray(history["params"][-1], dtype=float)
            seed = history.get("seed")
        else:
            if p0 is None:
                raise InputError(f"{where}: give the start's parameters p0 (or resume=True with an "
                                 "existing checkpoint)")
            p = self._as_library_params(p0)
            p = p[0] if not self.is_library else p
            history = {"params": [p.tolist()], "records": [], "seed": seed}
        cycles_used = float(sum(r["cycles"] for r in history["records"]))
        self._state = RunState(memory=memory, history=history, rng=rng, seed=seed, p=p, cycles_used=cycles_used)
        return self

    def _require_state(self, where: str) -> RunState:
        state = self._state
        if state is None:
            raise AskTellError(f"GaitOptimizer.{where}: the run has not started; call start(p0, seed=...) first")
        if state.failure is not None:
            raise AskTellError(f"GaitOptimizer.{where}: the run failed at iteration {len(state.history['records'])} "
                               f"({type(state.failure).__name__}: {state.failure}); start again, or resume from "
                               "the checkpoint with start(resume=True)") from state.failure
        return state

    @property
    def rng(self) -> np.random.Generator:
        """The started run's random generator (a simulated trial may draw its noise from it).

        Returns
        -------
        numpy.random.Generator

        Raises
        ------
        AskTellError
            Before :meth:`start`.
        """
        return self._require_state("rng").rng

    @property
    def nit(self) -> int:
        """Iterations (complete rounds of trials) told so far; 0 before :meth:`start`.

        Returns
        -------
        int
        """
        return 0 if self._state is None else len(self._state.history["records"])

    @property
    def done(self) -> bool:
        """True once the run has told ``iterations`` rounds (:meth:`ask` still works beyond).

        Returns
        -------
        bool
        """
        return self.nit >= self.iterations

    def ask(self, *, rate: float = DEFAULT_SETPOINT_RATE, period: float | None = None, **unknown) -> Proposal:
        """The next gait to run, as a :class:`~geogait.optimize.proposal.Proposal`.

        Asking again before :meth:`tell` with the same ``rate`` and ``period``
        returns the same proposal (nothing is computed or drawn twice); with
        others, the same gait with a table made for them (nothing is drawn).
        The gait is checked against plausibility and ``limits`` first, as
        :meth:`run` does before every trial, at ``period`` when it is given
        (the table's), else at the source's period.

        Parameters
        ----------
        rate : float, default 50
            Set-point rate (Hz) of the proposal's table (made only when ``limits`` are known).
        period : float, optional
            Seconds per cycle of that table, and the period at which the
            gait's joint speeds are checked; default the source's ``period``
            (no table when neither is known).
        **unknown
            Refused: any other keyword raises :class:`~geogait.errors.UnknownOptionError` naming it.

        Returns
        -------
        Proposal
            ``params`` (P,) of the gait to run (gait ``details["gait_index"]``
            of a library's round), ``gait`` (phase -> joint angles), ``predicted``
            (the models' objective for it; None before the first step), the
            periodic, clamped set-point table ``times``/``setpoints`` when the
            limits are known (:func:`~geogait.sources.hardware.setpoints.periodic_clamp`),
            ``iteration`` and step ``details``.

        Raises
        ------
        AskTellError
            Before :meth:`start`, or after a failed step.
        PlausibilityError
            If the gait is beyond plausibility or the limits (at ``period`` when it is given).
        UnknownOptionError
            An unknown keyword.
        """
        refuse_unknown("GaitOptimizer.ask", unknown, ("rate", "period"))
        state = self._require_state("ask")
        wanted = (rate, period)
        if state.asked is None or state.asked_for is None or state.asked_for != wanted:
            state.asked = self._make_proposal(state, rate=rate, period=period, table=True)
            state.asked_for = wanted
            if state.t0 is None:
                state.t0 = time.perf_counter()
        return state.asked

    def _make_proposal(self, state: RunState, *, rate: float = DEFAULT_SETPOINT_RATE, period=None,
                       table: bool = True) -> Proposal:
        k = len(state.pending)
        params = self._as_library_params(state.p)[k]
        gait = self.parametrization.gait(params)
        self._check_gait(gait, k, period=None if period is None else float(period))
        records = state.history["records"]
        details = {"gait_index": k, "n_gaits": self.n_gaits}
        predicted = None
        if records:
            last = records[-1]
            predicted = float(last["predicted_next"])
            details.update(radius=float(last["radius"]), step_note=last["step_note"],
                           from_iteration=int(last["incumbent"]))
            if not self.is_library:
                details.update(step_size=float(last["step_size"]), mahalanobis_limit=float(last["mahalanobis_limit"]))
        times = setpoints = None
        if table and self.limits is not None:
            period = getattr(self.source, "period", None) if period is None else period
            if period is not None:
                times, setpoints = self._setpoints(gait, float(period), float(rate))
        return Proposal(params=params, gait=gait, predicted=predicted, times=times, setpoints=setpoints,
                        iteration=len(records), details=details)

    def _setpoints(self, gait, period: float, rate: float):
        """One cycle of ``gait`` as a periodic set-point table, clamped so that it is safe when repeated."""
        from geogait.sources.hardware.setpoints import periodic_clamp, periodic_rows, setpoint_table

        rows = periodic_rows(period, rate)
        times, raw = setpoint_table(gait, period=period, rate=rate, cycles=1, periodic=True)
        return times, periodic_clamp(raw, period / rows, self.limits)

    def tell(self, trajectory, params=None, **unknown):
        """Take the trial that ran a gait; after a round's last gait, take the step.

        A tell is all or nothing: if anything in it fails (a check, a fit, the
        step, the checkpoint, a ``KeyboardInterrupt``), the run is left as it
        was before the call (the trial, its round, the commanded -> executed
        map, the pending :meth:`ask`), and the exception is raised.

        The trial is recorded under the parameters it ran: with ``params``
        that differ from the asked gait's (the user's robot ran another gait),
        those parameters replace the asked ones in the run's memory, its
        history (``result().params``, ``x``) and its checkpoint, so a resumed
        run replays what was run. The step that led to the asked gait is then
        judged (the trust radius) by the trial of the gait that ran.

        Parameters
        ----------
        trajectory : Trajectory
            The recorded trial (:class:`~geogait.data.trajectory.Trajectory`),
            with the actuated joints of the parametrization and the same
            joints (actuated mask) as the run's earlier trials of that gait.
        params : array_like (P,), optional
            The parameters of the gait it ran; default those of the last :meth:`ask`.
        **unknown
            Refused: any other keyword raises :class:`~geogait.errors.UnknownOptionError` naming it.

        Returns
        -------
        IterationRecord or None
            The iteration's record once the round is complete (for a single
            gait, every tell), else None.

        Raises
        ------
        AskTellError
            Before :meth:`start`, without a pending :meth:`ask` and without
            ``params``, or after a failed step.
        InputTypeError, InputError
            A ``trajectory`` that is not a Trajectory, with another number of
            actuated joints or other joints than the earlier trials, or
            ``params`` of the wrong shape.
        UnknownOptionError
            An unknown keyword.
        MeasurementError, ModelFitError, NonFiniteStepError
            As :meth:`run` raises them for the same trial (nothing of the trial is kept;
            a failed step also marks the run failed).
        """
        from geogait.models import ModelFitError
        from geogait.optimize.gradient import StepSearchError

        refuse_unknown("GaitOptimizer.tell", unknown, ("trajectory", "params"))
        state = self._require_state("tell")
        params = self._told_params(state, params)
        self._check_told_trial(state, trajectory)
        undo = _snapshot(state)
        stepping = False
        try:
            with one_blas_thread():
                trial = self._trial_data(params, trajectory, state.memory)
            self._use_told_params(state, params)
            state.pending.append(trial)
            state.asked = state.asked_for = None
            if len(state.pending) < self.n_gaits:
                return None
            trials, state.pending = state.pending, []
            P = np.stack([t.params for t in trials])
            stepping = True
            with one_blas_thread():
                p_next, record = self._finish_round(P, trials, state.memory)
            stepping = False
            return self._record_round(state, p_next, record)
        except BaseException as exc:
            _restore(state, undo)
            if stepping and isinstance(exc, (ModelFitError, NonFiniteStepError, StepSearchError)):
                state.status, state.failure = Status.MODEL_FAILURE, exc
            raise

    def _check_told_trial(self, state: RunState, trajectory) -> None:
        """Refuse, before anything is kept, a trial that is not a Trajectory of the run's joints."""
        from geogait.data.trajectory import Trajectory

        if not isinstance(trajectory, Trajectory):
            raise InputTypeError(f"GaitOptimizer.tell: the trial must be a geogait Trajectory, got "
                                 f"{type(trajectory).__name__}")
        n_u = int(np.sum(trajectory.actuated_mask))
        if n_u != self.parametrization.shape_dim:
            raise InputError(f"GaitOptimizer.tell: the trial has {n_u} actuated joints, but the gaits command "
                             f"{self.parametrization.shape_dim}; tell the trial of the asked gait")
        k = len(state.pending)
        if state.memory.rounds:  # as a resumed run checks its saved trials (CheckpointMixin._check_saved_trial)
            first = state.memory.rounds[0][k].trajectory
            if not np.array_equal(first.actuated_mask, trajectory.actuated_mask):
                raise InputError(f"GaitOptimizer.tell: the trial has actuated joints "
                                 f"{np.flatnonzero(trajectory.actuated_mask).tolist()} of {trajectory.shape_dim}, "
                                 f"but the run's first trial has {np.flatnonzero(first.actuated_mask).tolist()} of "
                                 f"{first.shape_dim}; every trial of a run must record the same joints")

    def _use_told_params(self, state: RunState, params) -> None:
        """Record the told gait's parameters as the round's (state and history), when they differ from the asked."""
        k = len(state.pending)
        P = self._as_library_params(state.p)
        if np.array_equal(P[k], params):
            return
        P = P.copy()
        P[k] = params
        state.p = P if self.is_library else P[0]
        state.history["params"][-1] = state.p.tolist()

    def _told_params(self, state: RunState, params) -> np.ndarray:
        if params is None:
            if state.asked is None:
                raise AskTellError("GaitOptimizer.tell: no gait was asked for; call ask() first, or pass the "
                                   "parameters of the gait the trial ran as params=")
            return state.asked.params
        params = np.asarray(params, dtype=float)
        want = (self.parametrization.n_params,)
        if params.shape != want:
            raise InputError(f"GaitOptimizer.tell: params must have shape {want} (one gait's parameters), "
                             f"got {params.shape}")
        return self.parametrization.check(params)

    def _record_round(self, state: RunState, p_next, record):
        """Complete the round: the record's totals, the history, the checkpoint; the record."""
        state.cycles_used += record.cycles
        wall = time.perf_counter() - state.t0 if state.t0 is not None else float("nan")
        record = dataclasses.replace(record, cycles_used=state.cycles_used, wall_time_s=wall)
        state.memory.last_record = record
        state.history["records"].append(record)
        state.history["params"].append(p_next.tolist())
        state.p, state.t0 = p_next, None
        if state.failure is None:
            state.status = None  # a run continued after a stop or an interruption is under way again
        if self.checkpoint is not None:
            iteration = len(state.history["records"]) - 1
            self._save_trials(iteration, state.memory.rounds[iteration])  # before the checkpoint that refers to them
            self._save(state.history, state.rng)
        return record

    def result(self, status: Status | None = None) -> OptimizationResult:
        """The result of the run so far (:class:`~geogait.optimize.result.OptimizationResult`).

        Parameters
        ----------
        status : Status, optional
            Override the status; default: the failure or interruption if one
            happened, else IN_PROGRESS before ``iterations`` rounds and the
            completion status (COMPLETED, CONVERGED or STALLED) after.

        Returns
        -------
        OptimizationResult

        Raises
        ------
        AskTellError
            Before :meth:`start`.
        """
        state = self._state
        if state is None:
            raise AskTellError("GaitOptimizer.result: the run has not started; call start(p0) or run(p0) first")
        if status is None:
            status = state.status
        if status is None:
            records = state.history["records"]
            status = (completion_status(records, self.min_radius) if len(records) >= self.iterations
                      else Status.IN_PROGRESS)
        return make_result(state.history, status=status, seed=state.seed)
