"""Checks of the numbers on a command line and of what a command writes; limits every command shares."""

from __future__ import annotations

import contextlib
import math
import numbers

from geogait.errors import InputError
from geogait.cli.exitcodes import CommandFailed

__all__ = ['MAX_SETPOINT_RATE', 'MAX_TABLE_SETPOINTS', 'MIN_THRESHOLD', 'MAX_THRESHOLD', 'MAX_BUMPS', 'MIN_BUMPS', 'MAX_MESSAGE_CHARS']

#: Highest set-point rate ``propose --rate`` accepts, Hz. Joint servo loops of robot controllers run at
#: 1-10 kHz (hobby servos take 50-330 Hz, EtherCAT drives typically 1-8 kHz); a table faster than
#: the servo loop only repeats set-points, and 1e9 Hz asked for 13.6 GB (issue 11).
MAX_SETPOINT_RATE = 10_000.0


#: Most set-points ``propose`` writes in one table: 10^7 rows is 1000 s at the 10 kHz maximum, or
#: over two days at the 50 Hz default, and some 200-600 MB of CSV for 2-5 joints; a robot plays a
#: longer run by repeating the one-cycle table.
MAX_TABLE_SETPOINTS = 10_000_000


#: Bounds of the Mahalanobis step threshold (thesis §2.6.2 uses 9.5, a mean squared distance of
#: about 3 noise standard deviations). Beyond 100 (10 standard deviations) the step leaves the
#: region the trial explored and the local model is extrapolated (``--threshold 1e12`` proposed
#: 1166 rad, issue 11); below 1e-6 the step is lost in rounding.
MIN_THRESHOLD, MAX_THRESHOLD = 1e-6, 100.0


#: Most bumps per joint of a gait (``--bumps`` or a gait file); the thesis uses 30, and a crafted
#: gait file asking for 10^9 would exhaust memory before any check.
MAX_BUMPS = 1000


#: Fewest bumps per joint of ``--bumps``: the gaits of the commands are ellipse + bumps with the default
#: overlap 2 (each phase covered by two bumps, thesis eq. 2.20), which needs at least two bumps.
MIN_BUMPS = 2


#: Longest error message printed (characters): a message is one paragraph, never a chunk of a file.
MAX_MESSAGE_CHARS = 1200


def _finite(name: str, value, *, low=None, high=None, low_open=True, what="") -> float:
    """``value`` as a finite float within (low, high]; InputError naming the option otherwise."""
    v = float(value)
    ok = math.isfinite(v)
    if ok and low is not None:
        ok = v > low if low_open else v >= low
    if ok and high is not None:
        ok = v <= high
    if not ok:
        rng = (f"{'above' if low_open else 'at least'} {low:g}" if low is not None else "") + \
              (" and " if low is not None and high is not None else "") + \
              (f"at most {high:g}" if high is not None else "")
        raise InputError(f"{name} must be a finite number{' ' + rng if rng else ''}{what}, got {_num(value)}")
    return v


def _num(value) -> str:
    """A number for a message: ``{:.6g}`` (never a NumPy repr such as ``np.float64(0.5)``); others as repr."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return _short(repr(value), 200)
    return f"{float(value):.6g}"


def _require_finite(values: dict, what: str) -> None:
    """Refuse (exit 1) to write ``values`` if a number in them is NaN or infinite.

    ``None`` is allowed (a quantity that does not exist, e.g. the cost model
    of a trial without cost); NaN means the data could not be fitted, and an
    output file must never carry it silently.
    """
    bad = []

    def walk(v, key):
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, f"{key}.{k}" if key else str(k))
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                walk(x, f"{key}[{i}]")
        elif isinstance(v, (int, float)) and not isinstance(v, bool) or hasattr(v, "dtype"):
            import numpy as np

            arr = np.asarray(v, dtype=float) if not isinstance(v, (int, float)) else np.asarray(float(v))
            if not np.all(np.isfinite(arr)):
                bad.append(key)

    walk(values, "")
    if bad:
        shown = ", ".join(bad[:6]) + (f" and {len(bad) - 6} more" if len(bad) > 6 else "")
        raise CommandFailed(f"{what}: {shown} came out NaN or infinite; the data could not be fitted "
                            "(too few or too irregular cycles, an absurd value, a constant cost?). "
                            "Nothing was written")


def _check_bumps(where: str, n_bumps, low: int = 1) -> None:
    """Refuse a number of bumps per joint outside ``low .. MAX_BUMPS`` (``--bumps``: ``low=MIN_BUMPS``)."""
    if isinstance(n_bumps, bool) or not isinstance(n_bumps, int) or not low <= n_bumps <= MAX_BUMPS:
        why = (f" (the bumps of the ellipse + bumps gait overlap {MIN_BUMPS}-fold, so each joint needs at least "
               f"{MIN_BUMPS})" if low == MIN_BUMPS else "")
        shown = (f"an integer of {len(str(abs(n_bumps)))} digits" if isinstance(n_bumps, int)
                 and abs(n_bumps) >= 10 ** 15 else _short(repr(n_bumps), 60))
        raise InputError(f"{where}: bumps per joint must be an integer from {low} to {MAX_BUMPS}{why}, "
                         f"got {shown}")


def _json_kind(v) -> str:
    return {dict: "object", list: "list", str: "string", bool: "boolean", type(None): "null",
            int: "number", float: "number"}.get(type(v), type(v).__name__)


def _short(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` cut to ``limit`` characters (a message never carries a chunk of a file)."""
    text = str(text)
    return text if len(text) <= limit else text[:limit] + f"... [{len(text) - limit} more characters]"


@contextlib.contextmanager
def _computing(what: str):
    """Report estimation failures on valid input as :class:`CommandFailed` (exit 1), not as bad input.

    Errors that say the input is bad (a wrong argument, a malformed file, an
    implausible measurement, a checkpoint of another run) pass through
    unchanged: they are exit 2.
    """
    import numpy as np

    from geogait.data.fileio import FileFormatError

    passthrough = (InputError, FileFormatError, _measurement_error(), _checkpoint_error(), _trajectory_error())
    try:
        yield
    except passthrough:
        raise
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        raise CommandFailed(f"{what}: {exc}") from exc


def _measurement_error():
    from geogait.data.sanity import MeasurementError

    return MeasurementError


def _checkpoint_error():
    from geogait.optimize.optimizer import CheckpointError

    return CheckpointError


def _trajectory_error():
    from geogait.data.trajectory import TrajectoryError

    return TrajectoryError


def _print(msg, quiet=False):
    if not quiet:
        print(msg, flush=True)


def _check_cycles(cycles, name="--cycles"):
    from geogait.phase.phaser import PHASER_MIN_CYCLES

    if not (math.isfinite(cycles) and PHASER_MIN_CYCLES <= cycles <= 1e6):
        raise InputError(f"{name} must be between {PHASER_MIN_CYCLES} (Phaser needs them) and 1e6, "
                         f"got {_num(cycles)}")
