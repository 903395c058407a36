"""What a hardware trial reports: the trial report, the abort exception, the file-name suffix of aborted trials.

These are shared by :class:`geogait.sources.hardware.source.HardwareTrialSource`
(which raises and records them) and by
:class:`geogait.sources.recorded.RecordedTrialSource` (which skips files of
aborted trials when it reads a directory), so they live apart from the
trial loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from geogait.data.trajectory import Trajectory
from geogait.errors import GeogaitError

__all__ = ["ABORTED_SUFFIX", "TrialReport", "TrialAborted", "TrialSaveWarning"]

#: File-name suffix of the partial record of an aborted trial; readers of a
#: directory of trials (:class:`geogait.sources.recorded.RecordedTrialSource`) skip these.
ABORTED_SUFFIX = ".aborted.npz"


class TrialSaveWarning(UserWarning):
    """A trial's file could not be written where configured; it went to the fallback location."""


@dataclass(frozen=True)
class TrialReport:
    """What happened during one hardware trial (``HardwareTrialSource.last_report``).

    Attributes
    ----------
    path : Path or None
        File the trial's data was written to (None when saving is off or failed).
    aborted : str or None
        None for a complete trial, else the reason (see :class:`TrialAborted`).
    n_setpoints : int
        Set-points planned for the trial.
    n_sent : int
        Set-points actually sent.
    n_skipped : int
        Set-points not sent because the loop fell behind (the next due one was
        sent instead; the clamp's rate limit still holds per unit time).
    n_clamped : int
        Set-points the safety clamp changed.
    n_samples : int
        Samples kept.
    n_duplicates : int
        Samples dropped because their time stamp was not newer than the last
        kept one (duplicates or out of order).
    n_invalid : int
        Samples dropped because they held NaN or infinite values.
    wall_time : float
        Duration of the trial on the host's clock, seconds.
    n_ramp : int
        Set-points of the pre-trial ramp sent (from the robot's reported
        joint angles to the gait's first set-point; not part of ``n_sent``).
    n_implausible : int
        Samples dropped by the measurement sanity checks (a joint or pose
        jump faster than physically plausible, or an absurd angle).
    save_error : str or None
        Why saving to the configured location failed (the data then went to
        the fallback location, ``path``), else None.
    """

    path: Path | None
    aborted: str | None
    n_setpoints: int
    n_sent: int
    n_skipped: int
    n_clamped: int
    n_samples: int
    n_duplicates: int
    n_invalid: int
    wall_time: float
    n_ramp: int = 0
    n_implausible: int = 0
    save_error: str | None = None


class TrialAborted(GeogaitError, RuntimeError):
    """A hardware trial stopped early; the data recorded so far was saved.

    Attributes
    ----------
    reason : str
        ``"abort"`` (signalled), ``"timeout"`` (no new sample, or a callback
        blocked, for ``timeout`` seconds), ``"error"`` (a callback raised),
        ``"interrupted"`` (KeyboardInterrupt), ``"too few samples"``,
        ``"implausible"`` (too many implausible measurements in a row),
        ``"invalid"`` (too many unusable measurements, NaN or infinite, in a row),
        ``"no state"`` (no valid joint angles before the trial: nothing was
        sent), ``"refused"`` (the pre-trial ramp would take longer than
        :data:`MAX_RAMP_DURATION`: nothing was sent) or ``"hung"`` (a
        callback of an earlier trial is still blocked: nothing was called).
        For ``"error"`` and ``"interrupted"`` the original exception is
        ``__cause__``.
    path : Path or None
        The ``.aborted.npz`` file holding the samples so far (None when no
        save location was configured, nothing was sent, or writing failed
        also at the fallback location). With at least
        :data:`~geogait.data.trajectory.MIN_SAMPLES` samples it is a
        ``Trajectory.save_npz`` file, otherwise a plain ``.npz`` of the arrays
        ``t``, ``r``, ``g``, ``commanded`` (and ``cost_rate``; ``actuated``
        when some joints are passive).
    trajectory : Trajectory or None
        The partial trajectory (None with too few samples).
    n_samples : int
        Samples recorded before the abort.
    report : TrialReport
        Counts of set-points and samples.

    Parameters
    ----------
    message : str
        The error message.
    reason : str
        Why the trial stopped (one of the reasons under Attributes); keyword-only, as are the rest.
    path : Path or None
        The ``.aborted.npz`` file of the samples so far, or None.
    trajectory : Trajectory or None
        The partial trajectory, or None with too few samples.
    n_samples : int
        Samples recorded before the abort.
    report : TrialReport
        Counts of set-points and samples.
    """

    def __init__(self, message: str, *, reason: str, path: Path | None,
                 trajectory: Trajectory | None, n_samples: int, report: TrialReport):
        super().__init__(message)
        self.reason, self.path, self.trajectory = reason, path, trajectory
        self.n_samples, self.report = int(n_samples), report

    def __reduce__(self):  # keyword-only fields: pickle (e.g. across joblib workers) explicitly
        return (_rebuild_trial_aborted, (str(self), self.reason, self.path, self.trajectory,
                                         self.n_samples, self.report))


def _rebuild_trial_aborted(message, reason, path, trajectory, n_samples, report):
    return TrialAborted(message, reason=reason, path=path, trajectory=trajectory,
                        n_samples=n_samples, report=report)
