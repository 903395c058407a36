"""Units and frames of a whole recording that look wrong: period, travel, direction, the cost's scale.

:func:`check_plausibility` judges a recording as a whole by heuristics (each
message says what it assumed and names the fix): a gait period outside
:data:`PLAUSIBLE_PERIOD` (time in milliseconds or minutes), a net travel per
cycle or per radian of joint motion no body reaches (poses not in body
lengths), a direction of travel that disagrees with the heading (a mirrored
or swapped frame, a reversed heading, a joint in the heading's column), and
an implied metric outside :data:`PLAUSIBLE_METRIC` (the cost in other units).
Cycles are counted by the shapes' spectra
(:func:`geogait.data.spectra.spectral_cycles`). It is part of the one
recording check, :func:`geogait.data.sanity.check_recording`.
"""

from __future__ import annotations

import math

import numpy as np

from geogait.data.spectra import TREND_CYCLES, spectral_cycles

__all__ = [
    "PLAUSIBLE_PERIOD",
    "PLAUSIBLE_CYCLE_TRAVEL",
    "PLAUSIBLE_TRAVEL_PER_RADIAN",
    "PLAUSIBLE_METRIC",
    "FRAME_MIN_CYCLES",
    "FRAME_CONSISTENCY",
    "FRAME_MIN_TURN",
    "FRAME_HANDEDNESS_MARGIN",
    "FRAME_LOST_TURN",
    "FRAME_LOST_SHARE",
    "check_plausibility",
]

#: Plausible period of a gait cycle, seconds (low, high). Fast rhythmic locomotion: cockroaches
#: run at about 25 strides/s and small fish beat their tails at 20-30 Hz, robots' servo-driven gaits
#: stay below 10 Hz; 50 Hz (0.02 s) is beyond them (wing beats are flight, not a gait of geogait's
#: models). Slow: C. elegans undulates at about 0.3-2 Hz, snails' pedal waves and slow robots take
#: tens of seconds; 10 minutes per cycle (600 s) is beyond them. A 1 s gait logged in milliseconds
#: has a "period" of 1000; a 1 s gait logged in minutes one of 0.017.
PLAUSIBLE_PERIOD = (0.02, 600.0)
#: Most plausible net travel per cycle, body lengths. Low-Reynolds swimmers travel about 0.1 body
#: lengths per cycle (the 3-link swimmer's x-extremal gait: 0.11), undulators on a substrate up to
#: about one wavelength (< 1 body length), galloping animals 2-5 body lengths per stride (a
#: cheetah's 7 m stride at 1.3 m of body); 10 is beyond all of them: the poses are not in body
#: lengths (cm or mm of a robot measured in metres of body, ...).
PLAUSIBLE_CYCLE_TRAVEL = 10.0
#: Most plausible net travel per radian of joint motion, body lengths per radian (the median over
#: cycles of the net displacement over the summed joint path ``sum |dr|`` of that cycle). A joint that
#: turns by 1 rad moves a point at distance L from it by L; the body frame sits in the middle of the
#: body (the middle link, the centroid), at most half a body length from any joint, so one radian of
#: shape change moves it by at most half a body length relative to the rest of the body, and by less
#: against the ground (the simulated 3-link swimmer travels 0.010 body lengths per radian, the real worm
#: trial 0.026). This is a heuristic: poses 10 times too large on a swimmer are not caught (50 are).
PLAUSIBLE_TRAVEL_PER_RADIAN = 0.5
#: Plausible implied metric ``sum(cost) / sum(|rdot|^2)`` (cost units per (rad/s)^2), a heuristic. The
#: efficiency objectives set displacement in body lengths against the metric path length
#: ``integral sqrt(rdot' M rdot) dt`` (eq. 2.9), and the straight objective's penalty 10 (y^2 + theta^2)
#: is weighed against that efficiency, so their balance assumes the metric of a normalised body (unit
#: length, drag of order 1 per unit length, thesis §2.5.2: link rotations cost L^3/12; the simulated
#: 3-link swimmer's implied metric is 0.0098, a 5-link one's about 0.004). A metric more than 100 x
#: beyond that on either side (1e-5 .. 1) is a cost in other units (mW instead of W, or an
#: un-normalised power) and shifts the penalties' balance by sqrt(100) = 10.
PLAUSIBLE_METRIC = (1e-5, 1.0)
#: Fewest whole cycles (by the shapes' spectra) before the frame rules judge the direction of travel:
#: with fewer, a consistent direction can arise by chance from the noise of a gait that hardly moves.
#: Five, so that the real worm trial of ``../shared/data`` (about 8 undulations, 5 by the spectra of its
#: principal modes) is judged.
FRAME_MIN_CYCLES = 5
#: Circular resultant length (0 .. 1) of the per-cycle travel directions, relative to the heading,
#: above which they count as consistent (a gait that moves: the 3-link swimmer's 30 cycles give 0.99;
#: five random directions exceed 0.8 with a probability of about 3 %, six of about 1.4 %, by simulation).
FRAME_CONSISTENCY = 0.8
#: Fewest radians the mean heading must turn across cycles before the handedness rule can tell a
#: right- from a left-handed frame (both agree for a body that never turns).
FRAME_MIN_TURN = 0.5
#: How much more consistent the left-handed reading of the travel directions must be than the
#: right-handed one (difference of resultant lengths) before the frame is called left-handed.
FRAME_HANDEDNESS_MARGIN = 0.2
#: The heading has lost the direction of travel (theta is not the heading: a joint in its column) when
#: the travel direction turns by at least this much (radians) from the first to the last third of the
#: cycles ...
FRAME_LOST_TURN = 1.0
#: ... while the heading turns by less than this share of it (a body's heading turns with its travel).
FRAME_LOST_SHARE = 0.25


def _cycles_of(trajectory):
    """``(cycles, period)`` of one bout by its shapes' spectra (:func:`geogait.data.spectra.spectral_cycles`)."""
    r = np.asarray(trajectory.r, dtype=float)
    if r.shape[0] < 8 or not np.any(np.std(r, axis=0) > 0):
        return 0, math.nan
    cycles = int(spectral_cycles([r], slowest=TREND_CYCLES))
    return cycles, (float(trajectory.duration) / cycles if cycles > 0 else math.nan)


def _per_cycle(trajectory, cycles: int, period: float):
    """Per whole cycle of an SE(2) bout: net displacement (2,), mean heading, summed joint path."""
    t = np.asarray(trajectory.t, dtype=float)
    g = np.asarray(trajectory.g, dtype=float)
    r = np.asarray(trajectory.r, dtype=float)
    edges = t[0] + period * np.arange(cycles + 1)
    x, y = np.interp(edges, t, g[:, 0]), np.interp(edges, t, g[:, 1])
    cut = np.searchsorted(t, edges)
    path = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(r, axis=0), axis=1))])
    out = []
    for k in range(cycles):
        a, b = int(cut[k]), int(min(cut[k + 1], t.shape[0] - 1))
        if b - a < 2:
            continue
        h = float(np.angle(np.mean(np.exp(1j * g[a:b + 1, 2]))))
        out.append((np.array([x[k + 1] - x[k], y[k + 1] - y[k]]), h, float(path[b] - path[a])))
    return out


def check_plausibility(data, *, forward: bool = True, midline: bool = False) -> list[str]:
    """Units and frames of a recording that look wrong: a list of messages, each naming the fix.

    These are heuristics (each message says what it assumed); none raises for
    the data (use :func:`check_trajectory` for impossible values). The cycles
    are counted by the shapes' spectra (:func:`geogait.data.spectra.spectral_cycles`),
    per bout; bouts of fewer than two cycles are not judged.

    * **Time units**: a period outside :data:`PLAUSIBLE_PERIOD` (time in
      milliseconds, or in minutes).
    * **Length units** (SE(2)): a median net travel per cycle above
      :data:`PLAUSIBLE_CYCLE_TRAVEL` body lengths, or above
      :data:`PLAUSIBLE_TRAVEL_PER_RADIAN` body lengths per radian of joint
      motion.
    * **Frames** (SE(2), at least :data:`FRAME_MIN_CYCLES` cycles): per cycle,
      the direction of the net displacement against the mean heading. If, as
      the heading turns across cycles (by at least :data:`FRAME_MIN_TURN`),
      the direction of travel turns the opposite way (the sum of the two
      angles is consistent, :data:`FRAME_CONSISTENCY`, their difference is
      not), the frame is left-handed (y negated, or x and y swapped). With
      ``forward`` (the body is meant to move forward), a consistent offset
      near +-90 degrees (x and y swapped, or theta offset by 90 degrees) or
      near 180 degrees (moving backwards: heading reversed, or a midline's
      points tail-first) is reported too.
    * **Cost units**: an implied metric ``sum(cost) / sum(|rdot|^2)`` outside
      :data:`PLAUSIBLE_METRIC`.

    Parameters
    ----------
    data : Trajectory, Recording or sequence of Trajectory
        One trial, or the bouts of one data set.
    forward : bool
        Whether the body is meant to move forward along its heading, so that
        a consistent sideways or backwards travel is reported (default True;
        an optimiser or a gait library that moves sideways on purpose passes
        False).
    midline : bool
        The poses come from midline points (the messages name the midline
        options: ``--fps``, ``--forward``).

    Returns
    -------
    list of str
        The findings (empty for plausible data).

    Raises
    ------
    InputError
        If ``data`` is not a trajectory or bouts of one data set.
    """
    from geogait.data.recording import as_bouts  # local: recording imports the trajectory module

    bouts = as_bouts(data, "check_plausibility")
    found: list[str] = []
    counted = [(b, *_cycles_of(b)) for b in bouts]
    judged = [(b, c, p) for b, c, p in counted if c >= 2 and math.isfinite(p) and p > 0]
    if not judged:
        return found
    duration = sum(float(b.duration) for b, _, _ in judged)
    cycles = sum(c for _, c, _ in judged)
    period = duration / cycles
    found.extend(_period_findings(period, cycles, duration, midline))
    if bouts[0].group.name == "SE2":
        stats = [s for b, c, p in judged for s in _per_cycle(b, c, p)]
        if stats:
            found.extend(_travel_findings(stats, midline))
            found.extend(_frame_findings(stats, forward, midline))
    low, high = PLAUSIBLE_PERIOD
    if low <= period <= high:  # rdot in wrong time units: no metric
        found.extend(_cost_scale_findings(judged))
    return found


def _period_findings(period: float, cycles: int, duration: float, midline: bool) -> list[str]:
    """The time-units rule of :func:`check_plausibility`: a period outside :data:`PLAUSIBLE_PERIOD`."""
    time_fix = ("give --fps with the frame rate, or --time-scale with the seconds per time unit of the file"
                if midline else "multiply t by the seconds per time unit (geogait fit/propose --time-scale)")
    low, high = PLAUSIBLE_PERIOD
    if period > high:
        return [f"the gait's period is about {period:.4g} s ({cycles} cycles in {duration:.4g} time units), "
                f"slower than any gait ({low:g} to {high:g} s, PLAUSIBLE_PERIOD): is time in milliseconds? "
                f"{time_fix}, e.g. 0.001 for ms"]
    if period < low:
        return [f"the gait's period is about {period:.4g} s ({cycles} cycles in {duration:.4g} time units), "
                f"faster than any gait ({low:g} to {high:g} s, PLAUSIBLE_PERIOD): is time in minutes? "
                f"{time_fix}, e.g. 60 for minutes"]
    return []


def _travel_findings(stats, midline: bool) -> list[str]:
    """The length-units rules of :func:`check_plausibility` on per-cycle ``(displacement, heading, path)``."""
    travel = np.array([float(np.hypot(*d)) for d, _, _ in stats])
    path = np.array([jp for _, _, jp in stats])
    length_fix = ("--length-scale with the file's length units per body length (default for midlines: "
                  "body)" if midline else "divide x and y by the body length in the file's units "
                  "(geogait fit/propose --length-scale)")
    per_cycle = float(np.median(travel))
    with np.errstate(divide="ignore", invalid="ignore"):
        per_radian = float(np.median(np.where(path > 0, travel / np.where(path > 0, path, 1.0), np.inf)))
    if per_cycle > PLAUSIBLE_CYCLE_TRAVEL:
        return [f"the body travels {per_cycle:.4g} body lengths per cycle (median over {len(stats)} "
                f"cycles), more than any gait ({PLAUSIBLE_CYCLE_TRAVEL:g}, PLAUSIBLE_CYCLE_TRAVEL): are "
                f"the poses in body lengths? {length_fix}"]
    if per_radian > PLAUSIBLE_TRAVEL_PER_RADIAN:
        return [f"the body travels {per_radian:.4g} body lengths per radian of joint motion (median "
                f"over {len(stats)} cycles), more than a body's own shape change can move it "
                f"({PLAUSIBLE_TRAVEL_PER_RADIAN:g}, PLAUSIBLE_TRAVEL_PER_RADIAN): are the poses in "
                f"body lengths? {length_fix}"]
    return []


def _cost_scale_findings(judged) -> list[str]:
    """The cost-units rule of :func:`check_plausibility`: an implied metric outside :data:`PLAUSIBLE_METRIC`."""
    cost = [b.cost_rate for b, _, _ in judged]
    if not all(c is not None for c in cost):
        return []
    c = np.concatenate([np.asarray(x, dtype=float) for x in cost])
    v2 = np.concatenate([np.sum(np.asarray(b.rdot, dtype=float) ** 2, axis=1) for b, _, _ in judged])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        metric = float(np.sum(c) / np.sum(v2))
    lo_m, hi_m = PLAUSIBLE_METRIC
    if math.isfinite(metric) and metric > 0 and not lo_m <= metric <= hi_m:
        return [f"the cost's scale disagrees with the shape velocities: the implied metric "
                f"sum(cost)/sum(|rdot|^2) is {metric:.3g}, outside {lo_m:g} to {hi_m:g} "
                f"(PLAUSIBLE_METRIC, a heuristic for a normalised body; the efficiency objectives weigh "
                f"sqrt(cost) against body lengths): is the cost in other units (mW instead of W)? "
                f"multiply the cost by a scale (geogait fit/propose --cost-scale, e.g. 0.001 for mW)"]
    return []


def _frame_findings(stats, forward: bool, midline: bool) -> list[str]:
    """The frame rules of :func:`check_plausibility` on per-cycle ``(displacement, heading, path)``."""
    if len(stats) < FRAME_MIN_CYCLES:
        return []
    d = np.array([s[0] for s in stats])
    h = np.array([s[1] for s in stats])
    psi = np.arctan2(d[:, 1], d[:, 0])
    moving = np.hypot(d[:, 0], d[:, 1]) > 0
    if moving.sum() < FRAME_MIN_CYCLES:
        return []
    psi, h = psi[moving], h[moving]
    right = np.mean(np.exp(1j * (psi - h)))  # constant for a right-handed frame: travel turns with the heading
    left = np.mean(np.exp(1j * (psi + h)))  # constant for a mirrored frame: travel turns against it
    turn = float(np.ptp(np.unwrap(h)))
    n = int(moving.sum())
    if turn >= FRAME_MIN_TURN and abs(left) >= FRAME_CONSISTENCY and abs(left) > abs(right) + FRAME_HANDEDNESS_MARGIN:
        fix = ("the points' x and y look swapped or one axis mirrored: swap them back or negate one" if midline
               else "negate y, or swap x and y back")
        return [f"the direction of travel turns opposite to the heading across {n} cycles (the heading turns by "
                f"{turn:.3g} rad; travel and heading agree as a mirror image, consistency {abs(left):.2f} against "
                f"{abs(right):.2f}): the frame looks left-handed (y negated, or x and y swapped); {fix}"]
    third = max(1, n // 3)
    first, last = np.mean(np.exp(1j * psi[:third])), np.mean(np.exp(1j * psi[-third:]))
    travel_turn = float(np.angle(last * np.conj(first)))
    heading_turn = float(np.angle(np.mean(np.exp(1j * h[-third:])) * np.conj(np.mean(np.exp(1j * h[:third])))))
    # a body that goes somewhere, not noise: each third holds FRAME_MIN_CYCLES consistent travel directions
    steady = third >= FRAME_MIN_CYCLES and min(abs(first), abs(last)) >= FRAME_CONSISTENCY
    if steady and abs(travel_turn) >= FRAME_LOST_TURN and abs(heading_turn) < FRAME_LOST_SHARE * abs(travel_turn):
        return [f"the direction of travel turns by {travel_turn:+.3g} rad from the first to the last third of the "
                f"{n} cycles while the heading turns by only {heading_turn:+.3g} rad: is the theta column the "
                f"body's heading? (a joint angle in the theta column, or theta and a joint swapped); fix the "
                f"columns"]
    if not forward or abs(right) < FRAME_CONSISTENCY:
        return []
    offset = float(np.degrees(np.angle(right)))
    if 45.0 < abs(offset) < 135.0:
        return [f"the body travels at {offset:+.0f} degrees to its heading (median over {n} cycles, consistency "
                f"{abs(right):.2f}); for a body that moves forward they agree: x and y swapped, or theta offset by "
                f"{'+' if offset < 0 else '-'}90 degrees? swap x and y, or "
                f"{'add' if offset < 0 else 'subtract'} pi/2 to theta (if the gait really moves sideways, pass "
                f"--travel any)"]
    if abs(offset) >= 135.0:
        fix = ("the points look tail-first: give --forward last" if midline
               else "the heading looks reversed: add pi to theta")
        return [f"the body travels backwards, at {offset:+.0f} degrees to its heading (median over {n} cycles, "
                f"consistency {abs(right):.2f}); {fix} (if the gait really swims backwards, pass --travel any)"]
    return []
