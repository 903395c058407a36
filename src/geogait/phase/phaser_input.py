"""Errors, limits and input checks of the Phaser (:mod:`geogait.phase.phaser`).

The checks run once, in the public methods of
:class:`~geogait.phase.phaser.Phaser`; the algorithm's steps
(:mod:`geogait.phase.protophase`, :mod:`geogait.phase.sections`,
:mod:`geogait.phase.spectrum`) take arrays and check nothing.

Units: the Phaser works per sample. A period is given in seconds when the
Phaser knows its sampling interval (its ``dt`` option, or the time axis of
the :class:`~geogait.data.trajectory.Trajectory` objects it is fitted to),
and in samples otherwise; channels are named by their index among the
user's joints (:func:`section_column`).
"""

from __future__ import annotations

import numbers

import numpy as np

from geogait.errors import GeogaitError, NotFittedError

__all__ = ["PhaserError", "PhaserNotFittedError", "MIN_SAMPLES", "MIN_SAMPLES_PER_CYCLE", "PHASER_MIN_CYCLES",
           "check_options", "check_trials", "section_column"]

#: fewest samples a trial may have (fit and phase)
MIN_SAMPLES = 16
#: fewest samples per cycle for the Hilbert protophase to mean anything
MIN_SAMPLES_PER_CYCLE = 6
#: fewest cycles a Phaser fit accepts (the default ``min_cycles``): with fewer, the ``2 * order``
#: density coefficients of the corrections and the section offsets are too noisy to improve on the
#: raw protophase (see :class:`~geogait.phase.phaser.Phaser`); the one minimum-cycles rule of phase
#: estimation, which the optimizer also applies to its trials
PHASER_MIN_CYCLES = 7
#: two sampling intervals (seconds) agree within this relative difference
DT_RTOL = 1e-6


class PhaserError(GeogaitError, ValueError):
    """Bad input to, or a failed fit of, :class:`~geogait.phase.phaser.Phaser` (a ``ValueError``)."""


class PhaserNotFittedError(NotFittedError, PhaserError):
    """A :class:`~geogait.phase.phaser.Phaser` was used before :meth:`~geogait.phase.phaser.Phaser.fit`.

    Both the package's one "not fitted" error (:class:`geogait.errors.NotFittedError`)
    and a :class:`PhaserError`, so either ``except`` catches it.
    """


def _is_int(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _positive(value) -> bool:
    return (not isinstance(value, (bool, np.bool_)) and isinstance(value, numbers.Real) and np.isfinite(value)
            and value > 0)


def check_channels(channels) -> tuple | None:
    """``channels`` as a tuple of distinct joint indices (or ``None``).

    Parameters
    ----------
    channels : sequence of int or None
        The joints a Phaser reads.

    Returns
    -------
    tuple of int or None

    Raises
    ------
    PhaserError
        For anything but distinct non-negative integers (at least one).
    """
    if channels is None:
        return None
    values = list(np.asarray(channels).ravel()) if isinstance(channels, np.ndarray) else channels
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise PhaserError(f"Phaser: channels must be a sequence of joint indices or None, got {channels!r}")
    values = list(values)
    if not values or not all(_is_int(c) and c >= 0 for c in values) or len(set(values)) != len(values):
        raise PhaserError(f"Phaser: channels must be distinct non-negative joint indices (at least one), "
                          f"got {channels!r}")
    return tuple(int(c) for c in values)


def section_column(section_channel, channels) -> int:
    """The column (of the data the Phaser is given) that holds the joint ``section_channel``.

    Parameters
    ----------
    section_channel : int or None
        An index among the user's joints; ``None`` means the first column.
    channels : tuple of int or None
        The joints the columns hold (``None``: column ``i`` is joint ``i``).

    Returns
    -------
    int

    Raises
    ------
    PhaserError
        When the joint is not among ``channels``.
    """
    if section_channel is None:
        return 0
    if channels is None:
        return int(section_channel)
    if section_channel not in channels:
        raise PhaserError(f"Phaser: section_channel={section_channel} is not among the joints the Phaser reads "
                          f"(channels={list(channels)}); choose one of them")
    return channels.index(section_channel)


def check_options(order, section_channel, section_direction, section_level, lowpass, highpass, weighted,
                  min_cycles, expected_period, adaptive_highpass, dt) -> None:
    """Validate the options of :class:`~geogait.phase.phaser.Phaser`.

    Parameters
    ----------
    order, section_channel, section_direction, section_level, lowpass, highpass, weighted, min_cycles, \
expected_period, adaptive_highpass, dt
        The Phaser's options of those names (documented there).

    Raises
    ------
    PhaserError
        Naming the first option out of its range, its value and the range.
    """
    if not _is_int(order) or order < 1:
        raise PhaserError(f"Phaser: order must be an integer >= 1, got {order!r}")
    if section_channel is not None and (not _is_int(section_channel) or section_channel < 0):
        raise PhaserError(
            f"Phaser: section_channel must be a non-negative integer (a joint index) or None (the first "
            f"channel), got {section_channel!r}")
    if section_direction not in ("up", "down"):
        raise PhaserError(
            f"Phaser: section_direction must be 'up' or 'down', got {section_direction!r}")
    if section_level is not None and not (isinstance(section_level, numbers.Real)
                                          and np.isfinite(section_level)):
        raise PhaserError(
            f"Phaser: section_level must be a finite number or None, got {section_level!r}")
    if lowpass is not None and not _positive(lowpass):
        raise PhaserError(
            f"Phaser: lowpass must be a positive multiple of the fundamental frequency "
            f"or None, got {lowpass!r}")
    if highpass is not None and not (_positive(highpass) and highpass < 1):
        raise PhaserError(
            f"Phaser: highpass must be a fraction of the fundamental frequency in (0, 1) "
            f"or None, got {highpass!r}")
    if not isinstance(weighted, (bool, np.bool_)):
        raise PhaserError(f"Phaser: weighted must be True or False, got {weighted!r}")
    if not (isinstance(min_cycles, numbers.Real) and np.isfinite(min_cycles) and min_cycles >= 1):
        raise PhaserError(f"Phaser: min_cycles must be a number >= 1, got {min_cycles!r}")
    if dt is not None and not _positive(dt):
        raise PhaserError(f"Phaser: dt must be the sampling interval in seconds (a positive number) or None, "
                          f"got {dt!r}")
    if expected_period is not None:
        unit = "seconds (dt is given)" if dt is not None else "seconds, or samples for bare arrays without dt"
        if not _positive(expected_period):
            raise PhaserError(f"Phaser: expected_period must be a positive period in {unit}, or None (estimate "
                              f"it from the data), got {expected_period!r}")
        if dt is not None:
            expected_samples(expected_period, dt, "Phaser")
    if not isinstance(adaptive_highpass, (bool, np.bool_)):
        raise PhaserError(f"Phaser: adaptive_highpass must be True or False, got {adaptive_highpass!r}")


def expected_samples(expected_period: float, dt: float | None, who: str) -> float:
    """``expected_period`` in samples: ``expected_period / dt`` (seconds), or itself without ``dt``.

    Parameters
    ----------
    expected_period : float
        Seconds with ``dt``, samples without.
    dt : float or None
        Seconds per sample.
    who : str
        The caller, for the message.

    Returns
    -------
    float

    Raises
    ------
    PhaserError
        When it is under :data:`MIN_SAMPLES_PER_CYCLE` samples.
    """
    samples = float(expected_period) if dt is None else float(expected_period) / float(dt)
    if not samples >= MIN_SAMPLES_PER_CYCLE:
        if dt is None:
            raise PhaserError(
                f"{who}: expected_period={expected_period:g} is read in samples (the data have no time axis: "
                f"bare arrays and no dt); it must be >= {MIN_SAMPLES_PER_CYCLE} samples per cycle. For a "
                "period in seconds pass dt=<seconds per sample> or fit Trajectory objects")
        raise PhaserError(
            f"{who}: expected_period={expected_period:g} s is {samples:.3g} samples at dt={dt:g} s; it must be "
            f"at least {MIN_SAMPLES_PER_CYCLE} samples per cycle (give the cycle's period in seconds)")
    return samples


def _is_trajectory(item) -> bool:
    """Does ``item`` look like a :class:`~geogait.data.trajectory.Trajectory` (a time axis ``t`` and shapes ``r``)?"""
    return not isinstance(item, np.ndarray) and hasattr(item, "t") and hasattr(item, "r")


def _trajectory_columns(item, i: int, channels, who: str) -> np.ndarray:
    """The shape columns of the Trajectory ``item`` that the Phaser reads (``channels``, or all)."""
    r = np.asarray(item.r, dtype=float)
    if channels is None:
        return r
    if r.ndim != 2 or max(channels) >= r.shape[1]:
        raise PhaserError(f"Phaser.{who}: trajectory {i} has {r.shape[1] if r.ndim == 2 else 0} joints but the "
                          f"Phaser reads joints {list(channels)}")
    return r[:, np.asarray(channels)]  # as a pipeline slices its oscillating channels: same layout, same bits


def check_trials(trials, who: str, n_channels: int | None, channels=None, dt: float | None = None):
    """The trials as float arrays, and the sampling interval their time axes show.

    Parameters
    ----------
    trials : array (T, n), Trajectory, or a list of them
        Arrays hold the columns the Phaser reads (``len(channels)`` of them
        when it has ``channels``); a Trajectory's columns ``channels`` of its
        shapes ``r`` are taken (all of them without ``channels``).
    who : str
        The method, for messages.
    n_channels : int or None
        The number of columns the data must have (a fitted Phaser's), or ``None``.
    channels : tuple of int, optional
        The joints the Phaser reads.
    dt : float, optional
        The Phaser's own sampling interval (seconds); trajectories must agree with it.

    Returns
    -------
    tuple
        ``(list of float arrays (T_i, n), was_single, dt)``; ``dt`` is the median
        time step of the trajectories (seconds), the given ``dt`` when there are
        none, ``None`` when neither is known.

    Raises
    ------
    PhaserError
        On anything but finite (T, n) data of at least :data:`MIN_SAMPLES`
        samples with the same channels, or trajectories at another sampling interval than ``dt``.
    """
    single = isinstance(trials, np.ndarray) or _is_trajectory(trials) or (
        isinstance(trials, (list, tuple)) and len(trials) > 0
        and all(isinstance(v, numbers.Real) for v in trials))
    items = [trials] if single else list(trials) if isinstance(trials, (list, tuple)) else None
    if items is None:
        raise PhaserError(
            f"Phaser.{who}: expected an array (T, n), a Trajectory or a list of them, "
            f"got {type(trials).__name__}")
    if len(items) == 0:
        raise PhaserError(f"Phaser.{who}: got an empty list of trials; give at least one (T, n) array")
    out, steps = [], []
    for i, item in enumerate(items):
        if _is_trajectory(item):
            steps.append(np.diff(np.asarray(item.t, dtype=float)))
            x = _trajectory_columns(item, i, channels, who)
        else:
            x = np.asarray(item, dtype=float)
        out.append(_check_array(x, i, who, n_channels, out[0].shape[1] if out else None, channels))
    found = dt
    if steps:
        found = float(np.median(np.concatenate(steps)))
        if not found > 0:
            raise PhaserError(f"Phaser.{who}: the trajectories' time axes do not increase")
        if dt is not None and abs(found - dt) > DT_RTOL * dt:
            raise PhaserError(f"Phaser.{who}: the trajectories are sampled every {found:.6g} s but the Phaser's "
                              f"dt is {dt:.6g} s; resample them or give the Phaser their dt")
    return out, single, found


def _check_array(x: np.ndarray, i: int, who: str, n_channels, first, channels) -> np.ndarray:
    """Trial ``i`` as a finite (T, n) array with the expected number of columns; raises :class:`PhaserError`."""
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise PhaserError(
            f"Phaser.{who}: trial {i} has shape {x.shape}; expected (T, n) with time first "
            "(pass several trials as a list of (T_i, n) arrays)")
    bad = ~np.isfinite(x)
    if bad.any():
        t, c = np.argwhere(bad)[0]
        raise PhaserError(
            f"Phaser.{who}: trial {i} contains NaN or inf (first at sample {t}, channel {c}); "
            "remove or interpolate the bad samples first")
    if x.shape[0] < MIN_SAMPLES:
        raise PhaserError(
            f"Phaser.{who}: trial {i} has only {x.shape[0]} samples; at least {MIN_SAMPLES} "
            "are needed (give longer trials)")
    if n_channels is not None and x.shape[1] != n_channels:
        raise PhaserError(
            f"Phaser.{who}: trial {i} has {x.shape[1]} channels but the fitted Phaser has {n_channels}; "
            "every trial must have the same channels (columns)")
    if n_channels is None and channels is not None and x.shape[1] != len(channels):
        raise PhaserError(
            f"Phaser.{who}: trial {i} has {x.shape[1]} columns but the Phaser reads {len(channels)} joints "
            f"(channels={list(channels)}); pass those columns (r[:, channels]) or the Trajectory")
    if n_channels is None and channels is None and first is not None and x.shape[1] != first:
        raise PhaserError(
            f"Phaser.{who}: trial {i} has {x.shape[1]} channels but trial 0 has {first}; "
            "every trial must have the same channels (columns)")
    return x
