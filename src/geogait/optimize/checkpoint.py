"""Checkpoints of an optimisation run: what is saved, and everything checked before a resume trusts it.

A checkpointed run (``GaitOptimizer(..., checkpoint=path)``) writes, after
every iteration, its trials beside the checkpoint (``<checkpoint>.trials/``,
for pooling) and then the checkpoint: the run's configuration (objective,
parametrization, the step-rule and pooling option bags), its history, the
random generator's state and the run's seed. On resume
(:meth:`CheckpointMixin.load_checkpoint`) every field is checked, the saved
trials are fitted again and must reproduce what was recorded, and a
configuration that differs names each differing option with both values.
:class:`CheckpointMixin` holds these methods of
:class:`~geogait.optimize.optimizer.GaitOptimizer`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from geogait.data.fileio import read_json, write_json
from geogait.optimize.gradient import MAX_STEP_ALPHA, _library_standard_error
from geogait.optimize.parametrize import MAX_CHECKPOINT_PARAMETER, parametrization_to_dict
from geogait.optimize.result import CheckpointError, IterationRecord
from geogait.optimize.trials import RunMemory

__all__ = ["CheckpointMixin", "CHECKPOINT_VERSION", "MAX_RECORD_MAGNITUDE", "MAX_STEP_NOTE_CHARS",
           "TRIAL_REPLAY_RTOL"]

#: 3: the run's trials are saved beside the checkpoint (``<checkpoint>.trials/``) for pooling.
CHECKPOINT_VERSION = _CHECKPOINT_VERSION = 3
#: Largest |value| of a checkpoint record's objective-like numbers (objectives, predictions, standard
#: errors, gradient norms, costs, net motions, cycles, seconds; issue 25, item 4). On resume they enter
#: squares and products of two (the radius rule's hypot of standard errors, predicted over measured
#: gains, the report's log-scale plots); below 1e100 those stay far from float64's overflow at 1.8e308
#: (1e300 printed "overflow encountered in exp"), while the numbers of any real run, in body lengths,
#: radians, seconds and the objective's units, are smaller by dozens of orders of magnitude.
MAX_RECORD_MAGNITUDE = 1e100
#: Longest ``step_note`` of a checkpoint record (characters): a note is one sentence of a few hundred
#: characters (:meth:`GaitOptimizer._plausible_step`), never a chunk of a file.
MAX_STEP_NOTE_CHARS = 2000
#: Relative tolerance with which a saved trial, fitted again on resume, must reproduce the cycles and
#: the measured objective its iteration recorded. The fits are deterministic (the same data give the
#: same numbers, bit for bit, with one BLAS thread, which the run pins); 1e-6 allows for a checkpoint
#: written by an earlier version with another thread count, while a trial file that was edited
#: (converted to degrees, swapped with another) is off by far more.
TRIAL_REPLAY_RTOL = 1e-6


def _restore_state(saved, template):
    """A bit generator's saved state with arrays restored to the template's dtypes."""
    if isinstance(template, dict):
        if not isinstance(saved, dict) or saved.get("bit_generator", template.get("bit_generator")) != template.get(
                "bit_generator", saved.get("bit_generator")):
            got = saved.get("bit_generator") if isinstance(saved, dict) else saved
            raise CheckpointError(f"GaitOptimizer: the checkpoint's random generator {got!r} "
                                  f"is not the one given ({template.get('bit_generator')!r})")
        return {k: _restore_state(v, template[k]) if k in template else v for k, v in saved.items()}
    if isinstance(template, np.ndarray):
        return np.asarray(saved, dtype=template.dtype)
    return saved


#: per-gait fields (a list of K values for a library) are marked with ``gait_``.
_RECORD_FIELD_TYPES = {
    "measured_objective": "number", "measured_se": "number", "predicted_objective": "number",
    "predicted_next": "number", "step_size": "gait_finite", "mahalanobis_limit": "gait_finite",
    "gradient_norm": "gait_number", "phase_offset": "gait_finite", "regularised": "gait_bool",
    "radius": "finite", "cycles": "finite", "measured_net": "gait_net", "measured_cost": "gait_number",
    "cycles_used": "number", "wall_time_s": "number", "accepted": "bool", "incumbent": "int",
    "n_pooled": "gait_int", "model": "gait_model", "best": "int", "best_objective": "number",
    "best_se": "number", "step_note": "note",
}

#: The plausible range of each numeric field of a saved record, ``(low, high, low_open, what)``, checked on
#: resume after its type (issue 25, item 4); null (NaN) passes where the type allows it (``_M`` is
#: :data:`MAX_RECORD_MAGNITUDE`). Beyond these, :meth:`GaitOptimizer._restore_memory` checks the
#: fields that the saved trials determine against those trials fitted again (``measured_objective``,
#: ``measured_se``, ``cycles``, ``measured_net``, ``measured_cost``, ``phase_offset``, ``best_objective``,
#: ``best_se``, ``cycles_used``), :meth:`GaitOptimizer._check_record_bounds` the fields that the run's
#: settings bound (``radius`` within ``min_radius`` to ``max_radius``, ``mahalanobis_limit`` within the
#: record's radius times the threshold), and the integer fields are iteration indices (``incumbent``,
#: ``best``: -1 to i) and trial counts (``n_pooled``: 0 to i + 1 trials so far).
_M = MAX_RECORD_MAGNITUDE
_RECORD_FIELD_RANGES = {
    "measured_objective": (-_M, _M, False, "an objective value"),
    "measured_se": (0, _M, False, "a standard error"),
    "predicted_objective": (-_M, _M, False, "an objective value"),
    "predicted_next": (-_M, _M, False, "an objective value"),
    "step_size": (0, MAX_STEP_ALPHA, False, "a step length"),
    "mahalanobis_limit": (0, _M, False, "a Mahalanobis distance"),
    "gradient_norm": (0, _M, False, "a gradient norm"),
    "phase_offset": (-MAX_CHECKPOINT_PARAMETER, MAX_CHECKPOINT_PARAMETER, False,
                     "a phase offset in radians"),
    "radius": (0, _M, True, "a trust radius"),
    "cycles": (0, _M, True, "a number of cycles"),
    "measured_net": (-_M, _M, False, "a net motion per cycle"),
    "measured_cost": (0, _M, False, "a metric length per cycle"),
    "cycles_used": (0, _M, False, "a number of cycles"),
    "wall_time_s": (0, _M, False, "a time in seconds"),
    "best_objective": (-_M, _M, False, "an objective value"),
    "best_se": (0, _M, False, "a standard error"),
}


def _record_error(where: str, i: int, name: str, v, expected: str) -> CheckpointError:
    """The one message for a record field that fails its check (the value shortened)."""
    shown = repr(v)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return CheckpointError(f"{where}: history.records[{i}].{name} is {shown}, not {expected}; the checkpoint was "
                           "altered or damaged: restore it, or start again in another --out")


def _check_record_fields(d, i: int, n_gaits: int, is_library: bool, where: str) -> None:
    """Refuse a checkpoint's iteration record ``i`` whose fields lack, have the wrong types or implausible values.

    Parameters
    ----------
    d : dict
        The record as read from the checkpoint's JSON.
    i : int
        Its index in ``history.records`` (0-based).
    n_gaits : int
        Gaits of the run (per-gait fields of a library hold one value each).
    is_library : bool
        Whether per-gait fields are lists (a library) or single values.
    where : str
        The checkpoint, for the message.

    Returns
    -------
    None

    Raises
    ------
    CheckpointError
        Naming the file and ``history.records[i].<field>`` when a required
        field (one without a default in :class:`IterationRecord`) is missing,
        a field is not of its type in :data:`_RECORD_FIELD_TYPES`
        (``phase_offset: null`` is refused: an offset is always a finite
        number), a number is outside its range in
        :data:`_RECORD_FIELD_RANGES` (magnitudes within
        :data:`MAX_RECORD_MAGNITUDE`), an iteration index is not between -1
        and ``i``, ``n_pooled`` exceeds the ``i + 1`` trials so far, or
        ``step_note`` is longer than :data:`MAX_STEP_NOTE_CHARS`.
    """
    import math

    if not isinstance(d, dict):
        raise CheckpointError(f"{where} has a malformed iteration record history.records[{i}] "
                              f"(a {type(d).__name__}, not a JSON object)")
    required = [f.name for f in dataclasses.fields(IterationRecord)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    missing = [name for name in required if name not in d]
    if missing:
        raise CheckpointError(f"{where}: history.records[{i}] lacks {missing}; the checkpoint was altered or "
                              "damaged: restore it, or start again in another --out")

    def is_number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    def ok(kind, v):
        if kind == "finite":
            return is_number(v) and math.isfinite(v)
        if kind == "number":
            return v is None or (is_number(v) and not math.isinf(v))
        if kind == "bool":
            return isinstance(v, bool)
        if kind == "int":
            return isinstance(v, int) and not isinstance(v, bool) and -1 <= v <= i
        if kind == "net":
            return isinstance(v, list) and len(v) > 0 and all(is_number(x) and math.isfinite(x) for x in v)
        if kind == "model":
            return isinstance(v, dict)
        if kind == "note":
            return isinstance(v, str) and len(v) <= MAX_STEP_NOTE_CHARS
        if kind == "count":
            return _count_ok(v) and v <= i + 1
        return True

    def in_range(name, x):
        low, high, low_open, _ = _RECORD_FIELD_RANGES[name]
        items = x if isinstance(x, list) else [x]  # a pose's components
        return all(y is None or math.isnan(y) or ((y > low if low_open else y >= low) and y <= high) for y in items)

    expected = {"finite": "a finite number", "number": "a number or null", "bool": "true or false",
                "int": f"an iteration index from -1 to {i}", "net": "a pose (a list of finite numbers)",
                "model": "a JSON object", "note": f"a string of at most MAX_STEP_NOTE_CHARS = {MAX_STEP_NOTE_CHARS} "
                                                  "characters",
                "count": f"a count of trials from 0 to {i + 1} (the trials so far)"}
    for name, kind in _RECORD_FIELD_TYPES.items():
        if name not in d:
            continue
        v = d[name]
        per_gait = kind.startswith("gait_")
        base = kind[5:] if per_gait else kind
        if per_gait and base == "int":
            base = "count"
        values = (v if is_library else [v]) if per_gait else [v]
        per = f" ({n_gaits} values, one per gait)" if per_gait and is_library else ""
        if per_gait and is_library and not (isinstance(v, list) and len(v) == n_gaits):
            raise _record_error(where, i, name, v, expected[base] + per)
        if not all(ok(base, x) for x in values):
            raise _record_error(where, i, name, v, expected[base] + per)
        if name in _RECORD_FIELD_RANGES and not all(in_range(name, x) for x in values):
            low, high, low_open, noun = _RECORD_FIELD_RANGES[name]
            bound = {MAX_RECORD_MAGNITUDE: "MAX_RECORD_MAGNITUDE", MAX_STEP_ALPHA: "MAX_STEP_ALPHA",
                     MAX_CHECKPOINT_PARAMETER: "MAX_CHECKPOINT_PARAMETER"}[high]
            span = (f"above {low:g} and at most {bound} = {high:g}" if low_open
                    else f"from {low:g} to {bound} = {high:g}")
            raise _record_error(where, i, name, v, f"{noun} {span}{per}")


def _count_ok(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 0


class CheckpointMixin:
    """The checkpoint methods of :class:`~geogait.optimize.optimizer.GaitOptimizer` (saving, loading, checking)."""

    def config(self) -> dict:
        """What identifies a run: the objective, the parametrization and the step and pooling options.

        Returns
        -------
        dict
            ``objective``, ``parametrization`` (by configuration), ``n_gaits``,
            ``cycles`` and ``options`` (``{"step": StepRule.to_dict(),
            "pooling": Pooling.to_dict()}``), as JSON-ready values.
        """
        try:
            par = parametrization_to_dict(self.parametrization)
        except TypeError:  # a user's own parametrization: its repr is all there is
            par = {"repr": repr(self.parametrization)}
        return {"objective": self.objective.to_dict(), "parametrization": par, "n_gaits": self.n_gaits,
                "cycles": self.cycles, "options": {"step": self.step_options.to_dict(), "pooling": self.pooling.to_dict()}}

    def _save(self, history, rng):
        payload = {"format": "geogait-checkpoint", "version": _CHECKPOINT_VERSION, "config": self.config(),
                   "history": {"params": history["params"],
                               "records": [r.to_dict() if isinstance(r, IterationRecord) else r
                                           for r in history["records"]]},
                   "rng_state": rng.bit_generator.state, "seed": history.get("seed")}
        self.checkpoint.parent.mkdir(parents=True, exist_ok=True)
        write_json(self.checkpoint, payload, indent=None, nonfinite="null")

    def load_checkpoint(self, rng: np.random.Generator | None = None):
        """Read and check :attr:`checkpoint` as ``run(resume=True)`` will; return ``(history, rng_state)``.

        Everything is validated before the run touches it: the format, the
        run's configuration (objective, parametrization, number of gaits), the
        records (every field's type and plausible range, :func:`_check_record_fields`
        and :meth:`_check_record_bounds`), every iterate's shape and finiteness, and the random state
        against ``rng``'s bit generator (default PCG64). A damaged, crafted or
        foreign file raises :class:`CheckpointError` (or
        :class:`~geogait.data.fileio.FileFormatError` for broken JSON) naming it.

        Parameters
        ----------
        rng : numpy.random.Generator, optional
            The generator the run will continue with; the saved random state must be of its bit generator.
            Default a new PCG64 generator (``numpy.random.default_rng()``).

        Returns
        -------
        tuple
            ``(history, rng_state)``: the saved history (``records``, ``params``, ...) and the bit
            generator's state to continue from.

        Raises
        ------
        CheckpointError
            If the file's format, configuration, records, iterates or random state do not fit this run.
        FileFormatError
            If the file is not valid JSON.
        """
        where = f"GaitOptimizer: checkpoint {self.checkpoint}"
        state = self._load()
        rng = np.random.default_rng() if rng is None else rng
        try:
            for i, q in enumerate(state["history"]["params"]):
                self._check_saved_params(self._as_library_params(q), i)
            rng_state = _restore_state(state["rng_state"], rng.bit_generator.state)
            np.random.Generator(type(rng.bit_generator)()).bit_generator.state = rng_state  # a dry run
            cycles = np.array([float(r["cycles"]) for r in state["history"]["records"]])
            if not np.all(np.isfinite(cycles) & (cycles >= 0)):
                raise CheckpointError(f"{where} records a non-finite or negative number of cycles")
        except CheckpointError as exc:
            raise CheckpointError(f"{where}: {exc}") from None
        except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError) as exc:
            raise CheckpointError(f"{where} holds parameters, records or a random state that do not fit this run "
                                  f"({type(exc).__name__}: {str(exc)[:200]}); it is damaged or from another run: "
                                  "restore it, or use another checkpoint path") from None
        return state["history"], rng_state

    def _check_saved_params(self, P, i: int) -> None:
        """Refuse iterate ``i`` (K, P) of a checkpoint beyond :data:`MAX_CHECKPOINT_PARAMETER` or plausibility.

        Every gait of it must pass the check the optimizer applies before every
        trial (:meth:`_check_gait`: :func:`~geogait.sources.hardware.source.check_plausible_gait`
        with ``limits``). Raises :class:`CheckpointError` naming the file and
        ``history.params[i]`` (:meth:`load_checkpoint` adds the file).
        """
        from geogait.sources.hardware.source import PlausibilityError

        field = f"history.params[{i}]"
        top = float(np.max(np.abs(P))) if P.size else 0.0
        if top > MAX_CHECKPOINT_PARAMETER:
            j = int(np.argmax(np.abs(P).reshape(-1)))
            raise CheckpointError(f"{field} holds the parameter {P.reshape(-1)[j]:.6g} (index {j}), beyond "
                                  f"the plausible |parameter| <= MAX_CHECKPOINT_PARAMETER = "
                                  f"{MAX_CHECKPOINT_PARAMETER:g} rad; the checkpoint was altered or damaged: restore "
                                  "it, or start again in another --out")
        for k in range(self.n_gaits):
            try:
                self._check_gait(self.parametrization.gait(P[k]), k)
            except PlausibilityError as exc:
                raise CheckpointError(f"{field} is not a gait this optimizer would run ({exc}); the "
                                      "checkpoint was altered or damaged: restore it, or start again in another "
                                      "--out") from None

    def _load(self):
        payload = read_json(self.checkpoint, what="GaitOptimizer checkpoint")
        where = f"GaitOptimizer: checkpoint {self.checkpoint}"
        if not isinstance(payload, dict) or "history" not in payload:
            raise CheckpointError(f"{where} is not a geogait checkpoint")
        version = payload.get("version")
        if (payload.get("format") == "geogait-checkpoint" and isinstance(version, int)
                and not isinstance(version, bool) and version > _CHECKPOINT_VERSION):
            raise CheckpointError(f"{where} has version {version}, which this geogait does not know (it reads "
                                  f"checkpoint version {_CHECKPOINT_VERSION}); it was written by a newer geogait "
                                  "or altered: resume it with the geogait that wrote it, or start again")
        if payload.get("format") != "geogait-checkpoint" or payload.get("version") != _CHECKPOINT_VERSION:
            raise CheckpointError(f"{where} has format {payload.get('format')!r} version {payload.get('version')!r}, "
                                  f"not geogait-checkpoint version {_CHECKPOINT_VERSION} (checkpoints of earlier "
                                  "versions lack what this version needs: a run's configuration, or its saved "
                                  "trials; finish that run with the version that wrote it, or start again)")
        saved, mine = payload.get("config"), self.config()
        if saved != mine:
            for key in ("objective", "parametrization", "n_gaits", "cycles"):
                if not isinstance(saved, dict) or saved.get(key) != mine.get(key):
                    raise CheckpointError(f"{where} was written for {key} "
                                          f"{None if not isinstance(saved, dict) else saved.get(key)}, "
                                          f"not {mine.get(key)}; use another checkpoint path")
            self._check_saved_options(saved.get("options"), where)
        seed = payload.get("seed")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise CheckpointError(f"{where} records the seed {seed!r}, not a whole number >= 0 or null; the "
                                  "checkpoint was altered or damaged: restore it, or start again in another --out")
        history = payload["history"]
        if not (isinstance(history, dict) and isinstance(history.get("params"), list)
                and isinstance(history.get("records"), list) and len(history["params"]) == len(history["records"]) + 1):
            raise CheckpointError(f"{where} has a malformed history (params and records do not match)")
        for i, r in enumerate(history["records"]):
            _check_record_fields(r, i, self.n_gaits, self.is_library, where)
            self._check_record_bounds(r, i, where)
        try:
            records = [IterationRecord.from_dict(r) for r in history["records"]]
        except (CheckpointError, TypeError) as exc:
            raise CheckpointError(f"{where} has a malformed iteration record ({exc})") from None
        if "rng_state" not in payload:
            raise CheckpointError(f"{where} has no random state")
        return {"history": {"params": history["params"], "records": records, "seed": seed},
                "rng_state": payload["rng_state"]}

    def _check_saved_options(self, saved, where: str) -> None:
        """Refuse a checkpoint whose step-rule or pooling options differ from this optimizer's, naming each.

        A checkpoint of an earlier version (no ``options``) is not checked.
        Raises :class:`CheckpointError` listing every differing option with
        the checkpoint's value and this optimizer's.
        """
        if saved is None:
            return
        from geogait.errors import GeogaitError
        from geogait.optimize.steps import StepRule
        from geogait.optimize.trials import Pooling

        if not isinstance(saved, dict):
            raise CheckpointError(f"{where} has malformed options {saved!r}; restore it, or use another checkpoint path")
        differing = []
        for key, cls, mine in (("step", StepRule, self.step_options), ("pooling", Pooling, self.pooling)):
            try:
                theirs = cls.from_dict(saved.get(key, {}))
            except (GeogaitError, TypeError) as exc:
                raise CheckpointError(f"{where} has malformed {key} options ({exc}); restore it, or use another "
                                      "checkpoint path") from None
            differing += [f"{name} = {was!r} (this optimizer: {now!r})"
                          for name, (now, was) in mine.differences(theirs).items()]
        if differing:
            raise CheckpointError(f"{where} was written with other options: {'; '.join(differing)}; construct the "
                                  "optimizer with the checkpoint's options to resume it, or use another checkpoint path")
    # -- the trials of a checkpointed run ---------------------------------------
    @property
    def trials_dir(self) -> Path | None:
        """Where a checkpointed run keeps its trials (``<checkpoint>.trials/``), for pooling after a resume."""
        return None if self.checkpoint is None else self.checkpoint.with_name(self.checkpoint.name + ".trials")

    def _trial_path(self, iteration: int, k: int) -> Path:
        return self.trials_dir / f"iteration{iteration:05d}_gait{k}.npz"

    def _save_trials(self, iteration: int, trials) -> None:
        self.trials_dir.mkdir(parents=True, exist_ok=True)
        for k, trial in enumerate(trials):
            trial.trajectory.save_npz(self._trial_path(iteration, k))

    def _restore_memory(self, history) -> RunMemory:
        """Rebuild a run's memory from its checkpoint and saved trials (the fits are deterministic).

        Each iteration's trials are checked (:meth:`_check_saved_trial`) and
        fitted again, and the record's fields that they determine must come out
        as recorded (:meth:`_check_replay`, :meth:`_check_replay_memory`);
        otherwise :class:`CheckpointError` names the field.
        """
        from geogait.data.trajectory import Trajectory

        memory = RunMemory()
        records = history["records"]
        total_cycles = 0.0
        for i, rec in enumerate(records):
            P = self._as_library_params(history["params"][i])
            trials = []
            for k in range(self.n_gaits):
                path = self._trial_path(i, k)
                if not path.exists():
                    raise CheckpointError(f"GaitOptimizer: checkpoint {self.checkpoint} needs the trial {path}, "
                                          "which is missing (the run pools its earlier trials); restore the "
                                          f"{self.trials_dir.name} directory beside the checkpoint, or start again")
                trajectory = Trajectory.load_npz(path)
                self._check_saved_trial(trajectory, path, P[k], i, k, trials_so_far=memory.rounds)
                trials.append(self._trial_data(P[k], trajectory, memory))
            self._check_replay(trials, rec, i)
            memory.add(P, trials, rec["measured_objective"], rec["measured_se"])
            if rec.get("accepted", True):
                memory.accepted.append(i)
            total_cycles += float(rec["cycles"])
            self._check_replay_memory(memory, rec, i, total_cycles)
        if records:
            last = records[-1]
            inc = int(last.get("incumbent", len(records) - 1))
            memory.incumbent = inc if 0 <= inc < len(records) else len(records) - 1
            memory.last_step = (self._as_library_params(history["params"][-1])
                                - memory.params[memory.incumbent])
            memory.last_record = last
        return memory

    def _check_saved_trial(self, trajectory, path, params, i: int, k: int, *, trials_so_far) -> None:
        """Refuse a saved trial file that is not what iteration ``i`` of this run recorded for gait ``k``.

        Checked before the trial is fitted again: its actuated joints are the
        parametrization's (count) and the same as those of the run's earlier
        trials of gait ``k`` (the actuated mask); it passes
        :func:`geogait.data.sanity.check_trajectory` (a finding that a column looks
        like degrees is refused too: the run wrote its trials in radians). Raises
        :class:`CheckpointError` naming the file.
        """
        import warnings

        from geogait.data.sanity import MeasurementError, MeasurementWarning, check_trajectory

        where = f"GaitOptimizer: checkpoint {self.checkpoint}: the saved trial {path}"
        fix = ("the trial file was altered or belongs to another run: restore the "
               f"{self.trials_dir.name} directory beside the checkpoint, or start again in another --out")
        n_u = int(np.sum(trajectory.actuated_mask))
        if n_u != self.parametrization.shape_dim:
            raise CheckpointError(f"{where} has {n_u} actuated joints, but the run's gaits command "
                                  f"{self.parametrization.shape_dim}; {fix}")
        if trials_so_far:
            first = trials_so_far[0][k].trajectory
            if not np.array_equal(first.actuated_mask, trajectory.actuated_mask):
                raise CheckpointError(f"{where} has actuated joints {np.flatnonzero(trajectory.actuated_mask).tolist()} "
                                      f"of {trajectory.shape_dim}, but the run's first trial has "
                                      f"{np.flatnonzero(first.actuated_mask).tolist()} of {first.shape_dim}; {fix}")
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", MeasurementWarning)
                findings = check_trajectory(trajectory, warn=False)
        except MeasurementError as exc:
            raise CheckpointError(f"{where} does not pass the measurement checks ({exc}); {fix}") from None
        degrees = [f for f in findings if "degree" in str(f).lower()]
        if degrees:
            raise CheckpointError(f"{where} looks converted to degrees ({degrees[0]}); {fix}")

    def _check_replay(self, trials, rec, i: int) -> None:
        """Refuse saved trials that, fitted again, do not give what iteration ``i`` recorded of them.

        The fits are deterministic, so a resumed run refits its saved trials to
        the very numbers it recorded (within :data:`TRIAL_REPLAY_RTOL`): the
        cycles, the measured objective and its standard error, each gait's mean
        net motion and metric length per cycle. A trial file edited since (a
        column converted to degrees or scaled, a trial of another run), or a
        record edited since, does not. Raises :class:`CheckpointError` naming
        the field ``history.records[i].<field>``.
        """
        cycles = float(sum(t.trajectory.duration / t.fitted.gait.period for t in trials))
        group = self.library.group
        nets = np.stack([group.mean(t.nets, axis=0) for t in trials])
        lengths = np.array([t.lengths.mean() for t in trials])
        with np.errstate(all="ignore"):
            measured = float(self.library(nets, lengths))
            measured_se = _library_standard_error(self.library, [t.nets for t in trials],
                                                  [t.lengths for t in trials])
        fix = (f"the saved trials in {self.trials_dir} were altered or belong to another run, or the record was "
               "altered: restore them, or start again in another --out")
        one = (lambda a: a) if self.is_library else (lambda a: a[0])
        scale = abs(measured) if np.isfinite(measured) else 0.0
        for name, now, then, atol in (
                ("cycles", cycles, rec["cycles"], 1e-12),
                ("measured_objective", measured, rec["measured_objective"], 1e-12),
                ("measured_se", measured_se, rec["measured_se"], 1e-12 + TRIAL_REPLAY_RTOL * scale),
                ("measured_net", one(nets), rec["measured_net"], TRIAL_REPLAY_RTOL * float(np.max(np.abs(nets)))),
                ("measured_cost", one(lengths), rec["measured_cost"], 1e-12)):
            now = np.asarray(now, dtype=float)
            try:
                then = np.asarray(then, dtype=float)
            except (TypeError, ValueError):  # ragged lists of a library's poses
                then = np.array([np.nan])
            if then.shape != now.shape:
                raise CheckpointError(f"GaitOptimizer: checkpoint {self.checkpoint}: history.records[{i}].{name} "
                                      f"has shape {then.shape}, but the saved trials of iteration {i} give "
                                      f"{now.shape} ({'one value per gait' if self.is_library else 'a pose'} of "
                                      f"the group {group.name}); the checkpoint was altered or damaged: restore it, "
                                      "or start again in another --out")
            if not np.allclose(now, then, rtol=TRIAL_REPLAY_RTOL, atol=max(atol, 1e-12), equal_nan=True):
                shown = lambda a: f"{float(a):.9g}" if a.ndim == 0 else str(np.round(a, 9).tolist())
                raise CheckpointError(f"GaitOptimizer: checkpoint {self.checkpoint}: the saved trials of iteration "
                                      f"{i} give {name} {shown(now)} when fitted again, but "
                                      f"history.records[{i}].{name} is {shown(then)}; {fix}")

    def _check_replay_memory(self, memory, rec, i: int, total_cycles: float) -> None:
        """Refuse record ``i``'s fields that the run's memory, rebuilt up to iteration ``i``, determines otherwise.

        ``phase_offset`` is the offset of the incumbent's trial of each gait,
        ``best_objective`` and ``best_se`` the pooled estimate
        (:meth:`_estimate`) of the round ``best``, and ``cycles_used`` the
        cycles of iterations 0 to ``i``; each must be what the run recorded
        (within :data:`TRIAL_REPLAY_RTOL`). Raises :class:`CheckpointError`
        naming ``history.records[i].<field>``.
        """
        checks = []
        inc = int(rec["incumbent"])
        if 0 <= inc <= i:
            offsets = [float(t.offset) for t in memory.rounds[inc]]
            checks.append(("phase_offset", offsets if self.is_library else offsets[0], 1e-9))
        best = int(rec["best"])
        if 0 <= best <= i:
            value, se = self._estimate(memory, best)
            checks += [("best_objective", value, 1e-12), ("best_se", se, 1e-12 + TRIAL_REPLAY_RTOL * abs(value))]
        checks.append(("cycles_used", total_cycles, 1e-9))
        for name, now, atol in checks:
            then = np.asarray(rec[name], dtype=float)
            now = np.asarray(now, dtype=float)
            if name == "cycles_used" and np.isnan(then):
                continue  # not recorded (a record of GaitOptimizer.step, not of run)
            if then.shape != now.shape or not np.allclose(now, then, rtol=TRIAL_REPLAY_RTOL, atol=atol,
                                                          equal_nan=True):
                raise CheckpointError(f"GaitOptimizer: checkpoint {self.checkpoint}: history.records[{i}].{name} is "
                                      f"{np.round(then, 9).tolist()}, but the saved trials of iterations 0 to {i} "
                                      f"give {np.round(now, 9).tolist()}; the checkpoint or its trials were altered: "
                                      "restore them, or start again in another --out")

    def _check_record_bounds(self, d, i: int, where: str) -> None:
        """Refuse record ``i``'s ``radius`` and ``mahalanobis_limit`` beyond what this optimizer's settings allow.

        The adaptive radius stays between ``min_radius`` and ``max_radius``
        (1 without adaptation), and each gait's step reaches a Mahalanobis
        distance of at most the record's radius times ``threshold``, within the
        bisection's ``rtol`` (:func:`mahalanobis_step`,
        :meth:`_metric_step`; shortened steps reach less). Called after
        :func:`_check_record_fields` (the types are right). Raises
        :class:`CheckpointError` naming the file and the field.
        """
        slack = 1 + 1e-9
        low, high = min(self.min_radius, 1.0), max(self.max_radius, 1.0)
        radius = float(d["radius"])
        if not low / slack <= radius <= high * slack:
            raise _record_error(where, i, "radius", d["radius"], f"a trust radius from min_radius = {low:g} to "
                                                                  f"max_radius = {high:g} of this optimizer")
        top = radius * self.threshold * (1 + self.rtol) * slack
        limits = d["mahalanobis_limit"] if self.is_library else [d["mahalanobis_limit"]]
        if any(z > top for z in limits):
            raise _record_error(where, i, "mahalanobis_limit", d["mahalanobis_limit"],
                                f"a Mahalanobis distance from 0 to the record's radius {radius:g} times the "
                                f"threshold {self.threshold:g} (within rtol {self.rtol:g}): at most {top:.6g}")

