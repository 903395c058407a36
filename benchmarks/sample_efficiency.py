"""Benchmark: sample efficiency of gait optimisation on the noisy 3- and 9-link swimmers (issue 12).

Run: ``python3 benchmarks/sample_efficiency.py --jobs 2`` (3- and 9-link, 5
seeds, the default methods below), ``--quick`` for a small version (3-link,
1 seed, geogait rows 300 cycles, baselines 3000, no 15-cycle variant; about
15 s), ``--links 3`` for one swimmer, ``--seeds N``, ``--methods ...``
(default ``geogait thesis cma-es cma-es-ellipse``; ``random`` is available),
``--variant NAME='{"cycles": 10}'`` for geogait variants, ``--plant servo``
for the servo test plant, ``--start reference`` to start every method from
the reference stroke, ``--pilot`` for the step-size pilot of the baselines
(see below). Prints tables and a summary of the issue's targets, and writes
``benchmarks/results/sample_efficiency[_servo][_reference][_quick].json``
(everything: configuration, per-seed curves, ratios, targets) and a PNG
beside it (fraction of the oracle against cumulative cycles, log axis).
Needs ``cma``: ``pip install -e ".[bench]"``.

Question: how many cycles of robot data does each method need before the
gait it recommends reaches a given fraction of the best efficiency the
parametrization allows?

Setting (as in :mod:`geogait.experiments._optim`): Purcell swimmer
``PurcellSwimmer(n)``, gaits ``EllipseBumps(n - 1, 30)`` (P = 33 (n - 1)
parameters) unless a method says otherwise, the noisy robot of eq. 2.18
(``eta = 0.025``, ``alpha = 0.05``, 100 samples per cycle), start
``par.reciprocal(joints, 1.0)`` (3-link joints (0, 1); 9-link one pair per
seed from ``JOINTS_9``, the same start for every method within a seed).
Every method maximises :class:`~geogait.optimize.objectives.StraightEfficiency`
``g_x / s - 10 (y^2 + theta^2)`` as *measured* on the noisy robot. The
score is the plain efficiency ``g_x / s`` of each method's currently
recommended gait on the *true* (noiseless) plant as a fraction of the
oracle's (the best straight gait of the 30-bump parametrization,
``_optim.oracle``: loaded from ``--oracle-dir``, default
``benchmarks/results/``, or computed there when absent: minutes for the
3-link, about half an hour for the 9-link). Every method is scored the same
way, each in its own parametrization (an ellipse-only gait is the 30-bump
gait with zero bumps: the same gait, the same score). As the score is the
plain efficiency of a gait chosen for the straight objective, a gait that
turns a little can score slightly above 1.

Methods (one row each; "geogait rows" are geogait and its variants, the
others are baselines):

geogait
    :class:`~geogait.optimize.optimizer.GaitOptimizer` (its defaults; 30 cycles per
    trial, ``--geogait-budget`` 900 cycles). Recommended gait after k
    trials: row k of ``result.incumbents`` (the gait the optimizer would
    recommend), or of ``result.params`` (its iterates) for an optimizer
    without incumbents; the other is reported too ("last proposal").
    ``--geogait-cycles 30 15`` (the default outside ``--quick``) adds a
    row ``geogait-15`` with 15-cycle trials.
geogait variants (``--variant NAME=JSON``, repeatable)
    A JSON object of options: ``cycles`` (per trial) and ``n_bumps`` (bumps
    per joint of the parametrization, 0 for the ellipse alone) are the
    benchmark's, every other key goes to GaitOptimizer. All geogait rows
    (and thesis) share the budget in cycles: iterations = budget / cycles.
thesis
    ``GaitOptimizer(..., **THESIS_RULE)``: the thesis's rule (§2.6.2) in the
    same run, same seeds, same starts, 30-cycle trials.
cma-es
    ``cma.CMAEvolutionStrategy(start, sigma0)`` over the 30-bump
    parametrization with its default population (3-link 16, 9-link 20),
    ask/tell, minimising minus the measured objective. Each candidate is
    *run on the robot* for ``--cma-cycles`` (3) whole cycles and measured
    as a robot would (see :func:`robot_measure`). Recommended gait: the
    distribution mean ``es.mean`` after each generation (scored on the true
    plant, never on noisy data). Budget ``--baseline-budget`` (default 20 x
    geogait's).
cma-es-ellipse
    The same over the ellipse alone, ``EllipseBumps(n - 1, 0)`` (3 (n - 1)
    parameters: 6 on the 3-link, 24 on the 9-link; default population 9 /
    13), ``--sigma0-ellipse`` (0.3, from its pilot below): CMA-ES given its
    best parametrization, not only geogait's.
random
    Random search: Gaussian perturbation of the incumbent (fixed scale
    ``--rs-scale``, 0.01 rad), each candidate measured like a CMA-ES
    candidate. The incumbent's *estimate* is the mean of all its
    measurements so far; after every ``RS_REMEASURE`` (4) candidates that
    did not replace it, the incumbent is run and measured once more, so a
    candidate accepted on a lucky measurement is pulled back towards its
    true value and soon replaced (against winner's-curse lock-in). A
    candidate whose measurement beats the estimate is run once more
    (confirmation) and accepted if the mean of its two measurements still
    beats it. (With single measurements, candidates slightly worse than the
    incumbent were accepted almost as often as better ones and the search
    drifted downhill faster: on the 3-link at scale 0.02 and 3000 cycles, two
    seeds ended at 0.22 / 0.11 of the oracle without confirmation, 0.37 /
    0.33 with it. It still drifts: the objective measured over 3 cycles is
    noisy, see the measurement noise figure.) All these runs count towards
    the budget.
    Recommended gait: the incumbent.

Robot-style measurement of a candidate: the driver starts half a sample
before commanded phase 0 and runs until the commanded phase completes the
requested number of cycles; cycles are cut at the commanded phase's
multiples of 2 pi (the robot's controller knows its own phase, so no Phaser
is needed) and :func:`geogait.data.measure.per_cycle_motion` gives each cycle's
net motion and metric length ``int sqrt(power) dt``; the measured objective
is that of the mean net motion and mean length, exactly as the optimizer
measures its trials. Every candidate starts with the driver's offset drawn
from its stationary law (a fresh trial), and the robot is charged the whole
duration it ran (``cycles + 0.01`` cycles), transitions between gaits free
(as they are for geogait's trials). Geogait rows are charged the same way:
the robot time of each trial over the nominal period (:class:`ChargingSource`),
not the optimizer's own count, which divides by each trial's estimated period.

Servo test plant (``--plant servo``): ``ServoPlant(KinematicPlant(
PurcellSwimmer(n)), time_constant=0.1 period, max_rate=R)``, R from
``SERVO_MAX_RATE`` (3-link 1.0, 9-link 0.6 rad per time unit; the period is
2 pi time units), chosen so that the rate limit binds on part of the
reference stroke's cycle: 37 / 35 % of it on the 3-link's two joints, 0-51 %
(mean 30 %) on the 9-link's eight. Every method runs on that plant (geogait
through ``SimulatedTrialSource(servo)``, CMA-ES and random-search
candidates through ``plant.run(t, r).trajectory()``). The servo starts on
its set-point, not in the gait's steady state, so every trial and every
candidate measurement gets ``--settle-cycles`` (2 on this plant) free
lead-in cycles, neither charged nor seen: without them a 3-cycle
measurement is a third start-up transient (at the servo oracle's gait a
noise-free one reads a straight objective of 0.047 instead of 0.108). Its
oracle is on the *executed* gait: L-BFGS-B over commanded 30-bump gaits,
each scored by the straight efficiency of the servo's noise-free periodic
steady state for it (:func:`geogait.optimize.oracle.optimize_servo_oracle`, the
set-points streamed at 100 per cycle as the driver does), from the
reference stroke, the reciprocal start and a serpenoid; cached as
``oracle_straight_servo_<n>link_30bumps.json`` with the servo's
configuration (a cache of another servo is refused). Every method's
recommended commanded gait is scored on that steady state too. 3-link: the
servo oracle's executed efficiency is 0.1084 (the three starts agree on the
straight objective to 1e-6; 88 iterations, 43 s), its command is at the
rate limit on 63 % of the cycle; the reference stroke executes at 0.0961
(0.887 of that oracle; straight objective 0.0935), 0.58 rad RMS from its
command. The 9-link servo oracle is not cached: one gradient takes about
6 s, so 300 iterations from three starts would take about 1.5 hours.

``--start reference``: every method starts from the reference stroke, the
kinematic oracle's gait (efficiency 0.112 on the ideal 3-link plant; an
ellipse-only method starts from its least-squares ellipse). The issue's
targets behind the servo: from the reference start no geogait row ends
worse than it started (10 seeds; the true straight objective at start and
end is reported per seed), and from the reciprocal start the median reaches
85 % of the servo plant's oracle within 900 cycles.

Figures: per method and swimmer, the fraction of the oracle against
cumulative cycles (median, min and max over seeds on a log grid, and at
``REPORT_CYCLES``); the cycles at which the recommended gait first reaches
50/60/70/80/87/90/95 % of the oracle (per seed, and the median over seeds
with unreached seeds counted as infinite; "> B" when the median is not
reached within the budget B); the fraction at geogait's budget for every
method (same-budget comparison); the true straight objective at the start
and the end per seed; the ratio table: median cycles to 80 / 87 / 90 % of
each baseline over each geogait row (the best geogait row, fewest median
cycles to 90 %, then 87 %, 80 %, is named; ">= x" when the baseline's
median is not reached within its budget, "<= x" when geogait's is not,
"start" when a start already reaches it); the noise of one
``--cma-cycles`` measurement at the oracle's gait; and the targets of issue
12 that apply to the run's plant and start, each with the measured figure
and PASS / MISS (n/a when not measurable, e.g. a budget shorter than the
target's): 9-link median >= 90 % within 900 cycles and >= 60 % within 90;
3-link >= 95 % within 300 cycles in 9 of 10 seeds and median >= 80 % within
60; the servo targets above; geogait's best row ahead of cma-es and of
cma-es-ellipse in cycles to 90 % (MISS unless shown); and the issue's
cma-es-ellipse anchor on the 3-link (87 % after about 190 cycles, 90 %
after about 1000) beside the measured medians. "Within X cycles" means the
fraction of the gait a run recommends after X cycles.

Step-size pilot (``--pilot``; the baselines in ``--methods``,
``--pilot-sigmas``, ``--pilot-budget``, ``--seeds``, default 2): each
baseline for each step size, median fraction of the oracle at geogait's
budget and at the pilot budget, median cycles to 87 / 90 %. Results that
set the defaults (3-cycle measurements, kinematic plant):

* 3-link, 3000 cycles, sigma 0.02 / 0.05 / 0.1 / 0.2: CMA-ES 0.77 / 0.65 /
  0.49 / 0.18 (at 900 cycles 0.45 / 0.58 / 0.47 / 0.26); random search
  0.34 / 0.20 / 0.04 / -0.01.
* 3-link, 9000 cycles, sigma 0.01 / 0.02 / 0.05: CMA-ES 0.81 / 0.79 / 0.79;
  random search 0.44 / 0.31 / 0.14.
* 9-link, 3000 cycles, sigma 0.01 / 0.02 / 0.05 / 0.1: CMA-ES 0.09 / 0.20 /
  0.26 / 0.14; random search 0.09 / 0.12 / 0.07 / 0.00.
* CMA-ES on the 3-link, sigma 0.05, 9000 cycles, with 1 / 3 / 10 cycles per
  candidate: 0.73 / 0.79 / 0.69.
* cma-es-ellipse, 3-link, 3000 cycles, 8 seeds, sigma 0.1 / 0.2 / 0.3 / 0.5
  / 1.0: 0.883 / 0.867 / 0.899 / 0.945 / 0.969 (at 900 cycles 0.870 / 0.849
  / 0.880 / 0.901 / 0.908); median cycles to 87 %: 501 / 542 / 636 / 433 /
  745, to 90 %: > 3000 for 0.1-0.3, 731 / 853 for 0.5 / 1.0.
* cma-es-ellipse, 3-link, 9000 cycles, 4 seeds, sigma 0.3 / 0.5 / 1.0:
  0.963 / 0.945 / 0.949 (at 900 cycles 0.887 / 0.901 / 0.924); to 87 %: 379
  / 474 / 731 cycles, to 90 %: 637 / 772 / 813.
* cma-es-ellipse, 9-link, 3000 cycles, 3 seeds, sigma 0.1 / 0.3 / 0.5 /
  1.0: 0.733 / 0.769 / 0.609 / 0.281 (at 900 cycles 0.570 / 0.542 / 0.266 /
  0.049); 9000 cycles, sigma 0.1 / 0.3: 0.834 / 0.838, to 87 %: 7787 /
  4107, to 90 %: > 9000 / 5986.

Hence ``sigma0 = 0.05`` for CMA-ES over 30 bumps (best early on both
swimmers, as good as any later; it adapts its step anyway), 0.3 for CMA-ES
over the ellipse (best at the longest budgets on both swimmers; 0.5 and 1.0
are better at 3000 cycles on the 3-link, but fall far behind on the 9-link) and
0.01 for random search (best at the longest pilot budget, 9000 cycles on
the 3-link; 0.02 is better at 3000 cycles on both swimmers, but larger
steps drift downhill sooner). The issue's anchor for cma-es-ellipse on the
3-link (87 % after about 190 cycles, 90 % after about 1000) is not
reproduced at any step size: the median reaches 87 % after 380-750 cycles
and 90 % after 640-850 where it does within the budget (the ellipse alone
allows 0.993 of the 30-bump oracle, 0.1113).

Caveat of the robot measurement: at the driver's 100 samples per cycle the
measured cost (central-difference shape velocities in the power) under-counts
the fast wiggles of strongly bumped gaits (by 7 % for random bumps of 0.05
rad on the 3-link); the smooth gaits the oracle finds measure within 0.3 % of the
truth. This is the same power channel geogait's trials carry.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import inspect
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from geogait.experiments import _optim
from geogait.experiments._common import _to_jsonable
from geogait.data.measure import per_cycle_motion
from geogait.optimize.objectives import StraightEfficiency
from geogait.optimize.optimizer import THESIS_RULE, GaitOptimizer
from geogait.optimize.oracle import SERVO_SAMPLES_PER_CYCLE, SERVO_SUBSTEPS, optimize_servo_oracle, servo_cycle_motion
from geogait.phase.phaser import PHASER_MIN_CYCLES
from geogait.optimize.predict import model_phases
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import KinematicPlant, NoisyGaitDriver, PurcellSwimmer, ServoPlant, simulate
from geogait.systems.driver import DEFAULT_PERIOD
from geogait.systems.plants import servo_periodic_steady_state

THRESHOLDS = (0.5, 0.6, 0.7, 0.8, 0.87, 0.9, 0.95)
RATIO_THRESHOLDS = (0.8, 0.87, 0.9)  # thresholds of the ratio table (baseline / geogait cycles to reach)
JOINTS_3 = [(0, 1)]
JOINTS_9 = [(0, 1), (1, 6), (3, 4), (2, 5), (4, 7)]  # one per seed, cycled
METHODS = ("geogait", "thesis", "cma-es", "cma-es-ellipse", "random")
DEFAULT_METHODS = ("geogait", "thesis", "cma-es", "cma-es-ellipse")
DEFAULT_SIGMA0 = 0.05  # radians; CMA-ES over 30 bumps: the best of the pilot on the 3- and 9-link (module docstring)
DEFAULT_SIGMA0_ELLIPSE = 0.3  # radians; CMA-ES over the ellipse alone: the best of its pilot (module docstring)
DEFAULT_RS_SCALE = 0.01  # radians; random search: the best of the pilot at its longest budget
PILOT_SIGMAS = (0.02, 0.05, 0.1, 0.2)
PILOT_BUDGET = 3000
RS_REMEASURE = 4  # random search re-measures its incumbent after every 4 candidates that did not replace it
SAMPLES_PER_CYCLE = 100
N_BUMPS = 30  # bumps per joint of the main parametrization (the oracle's)
REPORT_CYCLES = (30, 60, 90, 300, 900, 2700, 9000, 18000)  # cycle counts of the printed curve table
#: Servo test plant (issue 12): time constant as a fraction of the driver's period, and the joint-rate
#: limit per swimmer in radians per time unit (the driver's period is 2 pi time units, so 1 rad per time
#: unit is 2 pi rad per cycle), chosen so that the limit binds on part of the reference stroke's cycle
#: (the kinematic oracle's gait; fraction of the steady-state cycle at the limit, per joint):
#: 3-link 1.0: 37 / 35 % (0.8 would bind on 73 / 54 %, 1.2 on 6 / 20 %);
#: 9-link 0.6: 38 / 41 / 26 / 8 / 51 / 35 / 0 / 43 % (its stroke is smoother: 1.0 never binds, 0.7 on 0-27 %).
#: 1.2 on the 3-link: with 1.0 the limit binds on over a third of the cycle and the phase-local
#: model's design is rank-deficient wherever it binds (the joint velocity has no spread there), so the
#: model's predictions fail (held-out Gamma < -5); the issue-12 note reports that case too
#: (run with SERVO_MAX_RATE[3] = 1.0).
SERVO_TIME_CONSTANT = 0.1
SERVO_MAX_RATE = {3: 1.2, 9: 0.6}
#: Cycles per trial of the thesis's rule (§2.7: 30).
THESIS_CYCLES = 30
#: Free lead-in cycles before every trial and candidate measurement on the servo plant: the servo starts
#: on its set-point (y_0 = u_0), not in the gait's steady state, and at the servo oracle's gait (63 % of
#: the cycle at the limit) a noise-free 3-cycle measurement reads a straight objective of 0.047 with no
#: lead-in, 0.1086 after 1 cycle and 0.1080 after 2 (steady state 0.1079).
SERVO_SETTLE_CYCLES = 2
PLANTS = ("kinematic", "servo")
STARTS = ("reciprocal", "reference")
#: GaitOptimizer arguments a variant may not set: the benchmark sets them (budget, progress) or they
#: name the problem itself.
RESERVED_OPTIONS = ("self", "source", "parametrization", "objective", "iterations", "progress", "checkpoint",
                    "callback")
RESULTS_DIR = Path(__file__).parent / "results"


def _require_cma():
    try:
        import cma
    except ImportError:
        sys.exit("sample_efficiency: CMA-ES comes from the 'cma' package, which is not installed; "
                 'install the benchmark extra with  pip install -e ".[bench]"  (or pip install cma)')
    return cma


def joints_for(n_links: int, seed_index: int) -> tuple[int, int]:
    pairs = JOINTS_3 if n_links == 3 else JOINTS_9
    return pairs[seed_index % len(pairs)]


# -- the robot ---------------------------------------------------------------
def servo_max_rate(n_links: int) -> float:
    """The servo's joint-rate limit for the ``n_links`` swimmer (SERVO_MAX_RATE)."""
    if n_links not in SERVO_MAX_RATE:
        raise SystemExit(f"sample_efficiency: no servo rate limit is calibrated for the {n_links}-link swimmer "
                         f"(SERVO_MAX_RATE has {sorted(SERVO_MAX_RATE)}); add one that binds on part of its "
                         "reference stroke's cycle (servo_limit_fraction)")
    return SERVO_MAX_RATE[n_links]


def make_servo(system) -> ServoPlant:
    """The servo test plant of issue 12 in front of a Purcell ``system`` (SERVO_TIME_CONSTANT, SERVO_MAX_RATE)."""
    return ServoPlant(KinematicPlant(system), time_constant=SERVO_TIME_CONSTANT * DEFAULT_PERIOD,
                      max_rate=servo_max_rate(system.shape_dim + 1))


def servo_limit_fraction(servo: ServoPlant, par, p, *, substeps: int = 16) -> np.ndarray:
    """Fraction of the steady-state cycle each joint of ``servo`` spends at its rate limit, for command ``p``.

    The servo is at its limit while the error to its target exceeds ``tau max_rate``.
    """
    phi = 2 * np.pi * np.arange(SERVO_SAMPLES_PER_CYCLE) / SERVO_SAMPLES_PER_CYCLE
    u = par.shapes(np.asarray(p, dtype=float), phi)
    y = servo_periodic_steady_state(servo, u, DEFAULT_PERIOD, substeps=substeps)
    target = np.repeat(np.roll(u, -1, axis=0), substeps, axis=0)
    return np.mean(np.abs(target - y) > servo.time_constant * servo.max_rate, axis=0)


def robot_measure(system, par, p, cycles: int, rng, objective, *, eta: float = _optim.ETA,
                  alpha: float = _optim.ALPHA, samples_per_cycle: int = SAMPLES_PER_CYCLE, plant=None,
                  settle: float = 0):
    """Run gait ``p`` on the noisy robot for ``cycles`` whole cycles and measure it.

    Returns ``(measured objective, measured efficiency, cycles charged)``; see
    the module docstring. With ``eta = 0`` this is a noiseless robot. With a
    ``plant`` (e.g. the servo) the set-points go through
    ``plant.run(t, r).trajectory()`` instead of ``simulate(system, t, r)``.
    ``settle`` whole cycles run first, neither measured nor charged (the
    transition into the gait, free as for every method).
    """
    driver = NoisyGaitDriver(par.gait(p), eta=eta, alpha=alpha, samples_per_cycle=samples_per_cycle)
    half = 0.5 * 2 * np.pi / samples_per_cycle
    rec = driver.sample(cycles + settle + 0.25, rng, phase0=-half - 2 * np.pi * settle)
    ends = np.flatnonzero(rec.phase >= 2 * np.pi * cycles)
    stop = int(ends[0]) + 1 if ends.size else rec.t.size  # the robot stops once the last cycle is complete
    t, r, phase = rec.t[:stop], rec.r[:stop], rec.phase[:stop]
    if plant is None:
        sim = simulate(system, t, r)
        g, cost = sim.g, sim.power
    else:
        tr = plant.run(t, r).trajectory()
        g, cost = tr.g, tr.cost_rate
    first = 0
    if settle:  # measure from the last sample before the commanded phase passes 0
        first = max(int(np.flatnonzero(np.maximum.accumulate(phase) >= 0)[0]) - 1, 0)
    net, length = per_cycle_motion(t[first:], g[first:], cost[first:], phase[first:])
    mean_net, mean_len = net.mean(axis=0), length.mean()
    return (float(objective(mean_net, mean_len)), float(mean_net[0] / mean_len),
            float((t[-1] - t[first]) / driver.period))


def convert_params(p, src, dst) -> np.ndarray:
    """Parameters of the same (or the nearest) gait in parametrization ``dst``, from ``src``'s ``p``.

    Same bump count: unchanged; from the ellipse alone: exact (zero bumps);
    otherwise the least-squares fit of ``dst`` to the gait's shapes.
    """
    p = np.asarray(p, dtype=float)
    if dst.n_bumps == src.n_bumps:
        return p.copy()
    if src.n_bumps == 0:
        c, a, phase, _ = src.unpack(p)
        return dst.pack(c=c, a=a, phase=phase)
    phi = model_phases(512)
    return dst.fit(phi, src.shapes(p, phi))


def _parametrization(task):
    return _optim.parametrization_for(task["n_links"], task.get("n_bumps", N_BUMPS))


def _plant(task, system):
    """The plant of the task's robot: None for the bare (kinematic) swimmer, else the servo."""
    return make_servo(system) if task.get("plant", "kinematic") == "servo" else None


def _setup(task):
    """(system, parametrization, start parameters) of a task."""
    n = task["n_links"]
    system, par = PurcellSwimmer(n), _parametrization(task)
    if task.get("start", "reciprocal") == "reference":
        p0 = convert_params(task["reference"], _optim.parametrization_for(n, N_BUMPS), par)
    else:
        p0 = par.reciprocal(task["joints"], 1.0)
    return system, par, p0


def score_gaits(task, par, params) -> dict:
    """True net motion, cost, efficiency and straight objective of commanded gaits (k, P).

    Kinematic plant: the gait itself on the noiseless simulator; servo: the
    gait the servo executes in its noise-free periodic steady state.
    """
    system = PurcellSwimmer(task["n_links"])
    plant = _plant(task, system)
    params = np.atleast_2d(np.asarray(params, dtype=float))
    if plant is None:
        true = _optim.score_true(system, par, params)
        net, cost = np.asarray(true["net"]), np.asarray(true["cost"])
    else:
        chunks = [servo_cycle_motion(plant, par, params[i:i + 256]) for i in range(0, params.shape[0], 256)]
        net = np.concatenate([m.net for m in chunks])
        cost = np.concatenate([m.length for m in chunks])
    return {"net": net, "cost": cost, "efficiency": net[:, 0] / cost, "straight": StraightEfficiency()(net, cost)}


# -- the methods -------------------------------------------------------------
class ChargingSource:
    """A trial source that runs ``settle`` free cycles before each trial and records the time charged.

    Every method is charged the time its robot ran over the driver's nominal
    period (CMA-ES and random search in :func:`robot_measure`, geogait here),
    not the optimizer's own cycle count, which divides by the *estimated*
    period of each trial (off by up to about 1 % on a 10-cycle trial). The
    ``settle`` lead-in cycles (the transition into the gait, free for every
    method) are cut from the trajectory the optimizer sees.
    """

    def __init__(self, source, settle: float = 0):
        self.source, self.settle, self.charged = source, float(settle), []

    @property
    def period(self) -> float:
        return self.source.period

    def run(self, gait, cycles, rng):
        trajectory = self.source.run(gait, cycles + self.settle, rng)
        if self.settle:
            first = int(np.searchsorted(trajectory.t, trajectory.t[0] + (self.settle - 1e-9) * self.period))
            trajectory = trajectory[first:]
        self.charged.append(float(trajectory.duration / self.source.period))
        return trajectory

    def __repr__(self):
        return f"ChargingSource({self.source!r}, settle={self.settle:g})"


def run_geogait(task) -> dict:
    """GaitOptimizer (options ``task["options"]``); (cycles, recommended parameters) after every trial."""
    system, par, p0 = _setup(task)
    plant = _plant(task, system)
    source = ChargingSource(SimulatedTrialSource(system if plant is None else plant, eta=task["eta"],
                                                 alpha=task["alpha"]), settle=task.get("settle", 0))
    iterations = max(1, int(round(task["budget"] / task["cycles"])))
    opt = GaitOptimizer(source, par, StraightEfficiency(), iterations=iterations, cycles=task["cycles"],
                        progress=False, **task.get("options", {}))
    res = opt.run(p0, seed=task["seed"])
    estimated = np.asarray(res.cycles_used, dtype=float)
    charged = np.cumsum(source.charged)
    if charged.size == estimated.size:  # one trial per iteration: charge each iteration its trial
        used = charged
    else:  # several trials in some iterations: the optimizer's own count, rescaled to the time charged
        used = estimated * (charged[-1] / estimated[-1])
    cycles = np.concatenate([[0.0], used])
    incumbents = getattr(res, "incumbents", None)
    params = np.asarray(res.params if incumbents is None else incumbents, dtype=float)
    if params.shape[0] == cycles.size - 1:  # one row per trial, without the start
        params = np.concatenate([p0[None], params])
    out = {"cycles": cycles, "params": params, "measured": np.concatenate([[np.nan], res.measured_objective]),
           "recommended": "iterates" if incumbents is None else "incumbents", "estimated_cycles": estimated,
           "trials": int(charged.size)}
    if incumbents is not None:
        out["proposals"] = np.asarray(res.params, dtype=float)
    return out


def run_cma(task) -> dict:
    """CMA-ES on robot-measured objectives; (cycles, es.mean) after every generation."""
    cma = _require_cma()
    system, par, p0 = _setup(task)
    plant = _plant(task, system)
    objective = StraightEfficiency()
    rng = np.random.default_rng([task["seed"], 2])
    es = cma.CMAEvolutionStrategy(p0, task["sigma0"], {"seed": 1 + task["seed"], "verbose": -9})
    used, cycles, means, best_measured = 0.0, [0.0], [p0.copy()], [np.nan]
    while used < task["budget"]:
        X = es.ask()
        values = []
        for x in X:
            f, _, c = robot_measure(system, par, np.asarray(x), task["cycles"], rng, objective,
                                    eta=task["eta"], alpha=task["alpha"], plant=plant, settle=task.get("settle", 0))
            values.append(-f)
            used += c
        es.tell(X, values)
        cycles.append(used)
        means.append(np.array(es.mean, dtype=float))
        best_measured.append(-min(values))
    return {"cycles": np.array(cycles), "params": np.array(means), "measured": np.array(best_measured),
            "popsize": int(es.popsize), "final_sigma": float(es.sigma)}


def run_random(task) -> dict:
    """Random search with re-measured incumbent and confirmed acceptances; see the module docstring.

    Returns the cumulative cycles and the incumbent at every change, the
    incumbent estimate each accepted candidate had to beat (``measured``,
    last entry: the final incumbent's estimate) and the mean measurement
    it won with (``accepted_measurement``).
    """
    system, par, p0 = _setup(task)
    plant = _plant(task, system)
    objective = StraightEfficiency()
    rng = np.random.default_rng([task["seed"], 3])
    measure = lambda p: robot_measure(system, par, p, task["cycles"], rng, objective, eta=task["eta"],
                                      alpha=task["alpha"], plant=plant, settle=task.get("settle", 0))
    x = p0.copy()
    f, _, used = measure(x)
    samples = [f]  # every measurement of the incumbent
    cycles, params, estimate, won = [0.0], [x.copy()], [], []
    runs, since = 1, 0  # robot runs; candidates tried since the incumbent was last measured
    while used < task["budget"]:
        if since == RS_REMEASURE:
            f, _, c = measure(x)
            samples.append(f)
            used, runs, since = used + c, runs + 1, 0
            continue
        cand = x + task["sigma0"] * rng.standard_normal(x.size)
        f, _, c = measure(cand)
        used, runs, since = used + c, runs + 1, since + 1
        bar = float(np.mean(samples))
        cand_samples = [f]
        if f > bar and task.get("confirm", True) and used < task["budget"]:
            f2, _, c = measure(cand)  # confirmation run: accept on the mean of two measurements
            used, runs = used + c, runs + 1
            cand_samples.append(f2)
        if np.mean(cand_samples) > bar:
            estimate.append(bar)
            won.append(float(np.mean(cand_samples)))
            x, samples, since = cand, cand_samples, 0
            cycles.append(used)
            params.append(x.copy())
    cycles.append(used)
    params.append(x.copy())
    return {"cycles": np.array(cycles), "params": np.array(params),
            "measured": np.array(estimate + [float(np.mean(samples))]),
            "accepted_measurement": np.array(won), "accepted": len(won), "robot_runs": runs}


RUNNERS = {"geogait": run_geogait, "cma-es": run_cma, "random": run_random}


def run_task(task) -> dict:
    """Run one (swimmer, method, seed) and score its recommended gaits on the true plant."""
    t0 = time.perf_counter()
    out = RUNNERS[task["runner"]](task)
    par = _parametrization(task)
    params = out.pop("params")
    true = score_gaits(task, par, params)
    out["efficiency"] = true["efficiency"]
    out["straight"] = true["straight"]
    out["final_params"] = params[-1]
    if "proposals" in out:  # geogait with incumbents: its last proposals too, for comparison
        proposals = out.pop("proposals")
        out["proposal_efficiency"] = score_gaits(task, par, proposals)["efficiency"]
    out["wall_time_s"] = time.perf_counter() - t0
    out["task"] = task
    return out


# -- summaries ---------------------------------------------------------------
def step_values(cycles, values, grid, rtol=1e-3):
    """Value of the step curve (cycles_i, values_i) at each grid point: the last i with cycles_i <= c.

    ``rtol`` forgives the estimated cycle counts a little (geogait's 30 trials
    of 30 cycles may add up to 900.02); NaN before the first and after the last point.
    """
    cycles, grid = np.asarray(cycles, dtype=float), np.asarray(grid, dtype=float)
    idx = np.searchsorted(cycles, grid * (1 + rtol), side="right") - 1
    out = np.where(idx >= 0, np.asarray(values, dtype=float)[np.maximum(idx, 0)], np.nan)
    return np.where(grid > cycles[-1] * (1 + rtol), np.nan, out)


def cycles_to_reach(cycles, fraction, threshold):
    """First cumulative cycle count at which the recommended gait reaches ``threshold`` (None if never)."""
    hit = np.flatnonzero(np.asarray(fraction) >= threshold)
    return float(np.asarray(cycles)[hit[0]]) if hit.size else None


def _median_reach(values):
    arr = np.array([np.inf if v is None else v for v in values], dtype=float)
    m = float(np.median(arr))
    return None if not np.isfinite(m) else m


def _bands(key, curves):
    """Median, min and max over seeds (axis 0), NaN where no seed has a value (beyond every budget)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
        return {f"{key}_median": np.nanmedian(curves, axis=0), f"{key}_min": np.nanmin(curves, axis=0),
                f"{key}_max": np.nanmax(curves, axis=0)}


def _rank(m, family):
    order = {"geogait": 0, "thesis": 2, "cma-es": 3, "cma-es-ellipse": 4, "random": 5}
    return (order.get(m, 1 if family == "geogait" else 6), m)  # geogait variants after geogait


def ratio(baseline, geogait, baseline_budget, geogait_budget) -> dict:
    """Ratio of median cycles to reach, baseline / geogait, or a bound when one median is not reached.

    No ratio when either start already reaches the threshold (0 cycles).
    """
    if geogait == 0 or baseline == 0:
        return {"ratio": None, "lower_bound": None, "upper_bound": None, "note": "reached at the start"}
    if geogait is not None and baseline is not None:
        return {"ratio": baseline / max(geogait, 1e-9), "lower_bound": None, "upper_bound": None, "note": ""}
    if geogait is not None:
        return {"ratio": None, "lower_bound": baseline_budget / max(geogait, 1e-9), "upper_bound": None,
                "note": "baseline median not reached within its budget"}
    if baseline is not None:
        return {"ratio": None, "lower_bound": None, "upper_bound": baseline / max(geogait_budget, 1e-9),
                "note": "geogait median not reached within its budget"}
    return {"ratio": None, "lower_bound": None, "upper_bound": None, "note": "neither median reached"}


def _fmt_ratio(r) -> str:
    if r["note"] == "reached at the start":
        return "start"
    if r["ratio"] is not None:
        return f"{r['ratio']:.1f}x"
    if r["lower_bound"] is not None:
        return f">= {r['lower_bound']:.1f}x"
    if r["upper_bound"] is not None:
        return f"<= {r['upper_bound']:.1f}x"
    return "n/a"


def summarise(runs: list[dict], oracle_eff: float, geogait_budget: float, grid) -> dict:
    """Per-method curves, threshold cycles and same-budget fractions of one swimmer's runs."""
    out = {}
    family = {r["task"]["method"]: r["task"].get("family", r["task"]["runner"]) for r in runs}
    for method in sorted(family, key=lambda m: _rank(m, family[m])):
        mine = [r for r in runs if r["task"]["method"] == method]
        mine.sort(key=lambda r: r["task"]["seed_index"])
        fr = [r["efficiency"] / oracle_eff for r in mine]
        curves = np.array([step_values(r["cycles"], f, grid) for r, f in zip(mine, fr)])
        marks = np.array([step_values(r["cycles"], f, REPORT_CYCLES) for r, f in zip(mine, fr)])
        reach = {f"{th:g}": [cycles_to_reach(r["cycles"], f, th) for r, f in zip(mine, fr)] for th in THRESHOLDS}
        at_budget = [float(step_values(r["cycles"], f, [geogait_budget])[0]) for r, f in zip(mine, fr)]
        budgets = [float(r["cycles"][-1]) for r in mine]
        task = mine[0]["task"]
        start = [float(r["straight"][0]) for r in mine]
        final = [float(r["straight"][-1]) for r in mine]
        out[method] = {
            "family": family[method], "runner": task["runner"], "options": task.get("options"),
            "n_bumps": task.get("n_bumps", N_BUMPS), "n_params": int(mine[0]["final_params"].size),
            "seeds": [r["task"]["seed"] for r in mine], "joints": [list(r["task"]["joints"]) for r in mine],
            "cycles_per_trial": task["cycles"], "sigma0": task.get("sigma0"),
            "budget_cycles": budgets,
            **_bands("fraction", curves), "fraction_per_seed": curves,
            "report_cycles": REPORT_CYCLES, **_bands("fraction_at_report_cycles", marks),
            "fraction_at_report_cycles_per_seed": marks,
            "cycles_to_reach": reach,
            "cycles_to_reach_median": {k: _median_reach(v) for k, v in reach.items()},
            "fraction_at_geogait_budget": at_budget,
            "fraction_at_geogait_budget_median": float(np.median(at_budget)),
            "final_fraction": [float(f[-1]) for f in fr],
            "best_fraction": [float(np.max(f)) for f in fr],
            "start_true_straight_objective": start,
            "final_true_straight_objective": final,
            "ends_no_worse": [e >= s for s, e in zip(start, final)],
            "wall_time_s": [r["wall_time_s"] for r in mine],
        }
        if task["runner"] == "geogait":
            out[method]["recommended"] = mine[0].get("recommended", "iterates")
            if "proposal_efficiency" in mine[0]:
                out[method]["final_proposal_fraction"] = [float(r["proposal_efficiency"][-1] / oracle_eff)
                                                          for r in mine]
        if task["runner"] == "cma-es":
            out[method]["popsize"] = mine[0]["popsize"]
            out[method]["final_sigma"] = [r["final_sigma"] for r in mine]
        if task["runner"] == "random":
            out[method]["accepted"] = [r["accepted"] for r in mine]
            out[method]["robot_runs"] = [r["robot_runs"] for r in mine]
            # winner's curse: the incumbent's measured estimate minus its true objective, at the end
            out[method]["final_estimate_minus_true"] = [float(r["measured"][-1] - r["straight"][-1]) for r in mine]
    ref = out.get("geogait")
    if ref is not None:  # every other row against the default geogait, at every threshold
        for method, s in out.items():
            if method != "geogait":
                s["ratio_to_geogait"] = {
                    th: ratio(s["cycles_to_reach_median"][th], ref["cycles_to_reach_median"][th],
                              min(s["budget_cycles"]), min(ref["budget_cycles"]))
                    for th in (f"{t:g}" for t in THRESHOLDS)}
    return out


def best_geogait(methods: dict) -> str | None:
    """The geogait row (default or variant) with the fewest median cycles to 90 %, then 87 %, 80 %, final."""
    rows = [m for m, d in methods.items() if d["family"] == "geogait"]
    if not rows:
        return None
    inf = lambda v: np.inf if v is None else v
    key = lambda m: tuple(inf(methods[m]["cycles_to_reach_median"][f"{t:g}"]) for t in (0.9, 0.87, 0.8)) + (
        -float(np.median(methods[m]["final_fraction"])),)
    return min(rows, key=key)


def ratio_table(methods: dict) -> dict:
    """Cycles-to-reach ratios of every baseline over geogait's best row and over each geogait row."""
    best = best_geogait(methods)
    if best is None:
        return {}
    table = {"best_geogait": best, "thresholds": [f"{t:g}" for t in RATIO_THRESHOLDS], "vs": {}}
    for g, gd in methods.items():
        if gd["family"] != "geogait":
            continue
        table["vs"][g] = {
            b: {f"{t:g}": ratio(bd["cycles_to_reach_median"][f"{t:g}"], gd["cycles_to_reach_median"][f"{t:g}"],
                                min(bd["budget_cycles"]), min(gd["budget_cycles"])) for t in RATIO_THRESHOLDS}
            for b, bd in methods.items() if bd["family"] != "geogait"}
    return table


def _fraction_at(d, cycles):
    """Per-seed fraction of the oracle at ``cycles`` (one of REPORT_CYCLES; NaN beyond a run's budget)."""
    return np.asarray(d["fraction_at_report_cycles_per_seed"], dtype=float)[:, REPORT_CYCLES.index(cycles)]


def evaluate_targets(swimmers: dict, cfg: dict) -> list[dict]:
    """The issue's targets that apply to this run's plant and start, with the measured figure and PASS/MISS.

    "Within X cycles" is the fraction of the oracle of the gait each run
    recommends after X cycles (what a user stopping there gets).
    """
    out = []

    def add(n, method, target, measured, ok, note=""):
        out.append({"swimmer": n, "method": method, "target": target, "measured": measured,
                    "status": "n/a" if ok is None else ("PASS" if ok else "MISS"), "note": note})

    for n, s in swimmers.items():
        methods = s["methods"]
        rows = [m for m, d in methods.items() if d["family"] == "geogait"]
        best = s.get("ratios", {}).get("best_geogait")
        for m in rows:
            d = methods[m]
            label = m + (" (best)" if m == best and len(rows) > 1 else "")
            nseeds = len(d["seeds"])
            if cfg["plant"] == "kinematic" and cfg["start"] == "reciprocal":
                if n == "9":
                    for c, th in ((900, 0.9), (90, 0.6)):
                        v = _fraction_at(d, c)
                        med = float(np.median(v)) if np.all(np.isfinite(v)) else None
                        add(n, label, f"median >= {th:.0%} within {c} cycles",
                            "not run that long" if med is None else f"{med:.3f}", None if med is None else med >= th)
                if n == "3":
                    v = _fraction_at(d, 300)
                    if np.all(np.isfinite(v)):
                        hits = int(np.sum(v >= 0.95))
                        add(n, label, ">= 95% within 300 cycles in 9 of 10 seeds", f"{hits} of {nseeds} seeds",
                            hits >= 0.9 * nseeds, "" if nseeds >= 10 else f"only {nseeds} seeds run")
                    else:
                        add(n, label, ">= 95% within 300 cycles in 9 of 10 seeds", "not run that long", None)
                    v = _fraction_at(d, 60)
                    med = float(np.median(v)) if np.all(np.isfinite(v)) else None
                    add(n, label, "median >= 80% within 60 cycles",
                        "not run that long" if med is None else f"{med:.3f}", None if med is None else med >= 0.8)
            if cfg["plant"] == "servo" and cfg["start"] == "reference":
                pairs = ", ".join(f"{a:.4f}->{b:.4f}" for a, b in zip(d["start_true_straight_objective"],
                                                                      d["final_true_straight_objective"]))
                ok = all(d["ends_no_worse"])
                add(n, label, f"never ends worse than the reference start ({nseeds} seeds; target 10)",
                    f"{sum(d['ends_no_worse'])} of {nseeds} no worse: {pairs}", ok,
                    "" if nseeds >= 10 else f"only {nseeds} seeds run")
            if cfg["plant"] == "servo" and cfg["start"] == "reciprocal":
                v = _fraction_at(d, 900)
                med = float(np.median(v)) if np.all(np.isfinite(v)) else None
                add(n, label, "median >= 85% of the servo oracle within 900 cycles",
                    "not run that long" if med is None else f"{med:.3f}", None if med is None else med >= 0.85)
        if best is not None:
            for b in ("cma-es", "cma-es-ellipse"):
                if b in methods:
                    r = s["ratios"]["vs"][best][b]["0.9"]
                    ahead = (r["ratio"] is not None and r["ratio"] > 1) or (r["lower_bound"] is not None
                                                                            and r["lower_bound"] > 1)
                    note = ""
                    if r["upper_bound"] is not None and r["upper_bound"] > 1:
                        note = "not shown: geogait's median did not reach 90% within its budget"
                    shown = r["ratio"] is not None or r["lower_bound"] is not None or r["upper_bound"] is not None
                    add(n, best, f"ahead of {b} (cycles to 90%, {b} / geogait > 1)", _fmt_ratio(r),
                        ahead if shown else None, note or r["note"])
        if n == "3" and "cma-es-ellipse" in methods and cfg["plant"] == "kinematic" and cfg["start"] == "reciprocal":
            med = methods["cma-es-ellipse"]["cycles_to_reach_median"]
            fmt = lambda v: "not reached" if v is None else f"{v:.0f}"
            add(n, "cma-es-ellipse", "issue's anchor: 87% after ~190 cycles, 90% after ~1000 (median)",
                f"87%: {fmt(med['0.87'])}, 90%: {fmt(med['0.9'])}", None, "reference figure, not a target")
    return out


def measurement_noise(n_links, oracle_params, cycles, *, eta, alpha, plant_name="kinematic", settle=0,
                      repeats=40, seed=12345) -> dict:
    """Spread of one ``cycles``-cycle robot measurement at the oracle's gait."""
    task = {"n_links": n_links, "plant": plant_name}
    system, par = PurcellSwimmer(n_links), _optim.parametrization_for(n_links)
    plant = _plant(task, system)
    rng = np.random.default_rng(seed)
    p = np.asarray(oracle_params, dtype=float)
    vals = np.array([robot_measure(system, par, p, cycles, rng, StraightEfficiency(), eta=eta, alpha=alpha,
                                   plant=plant, settle=settle)[:2] for _ in range(repeats)])
    true = score_gaits(task, par, p[None])
    return {"cycles": cycles, "repeats": repeats, "settle_cycles": settle,
            "straight_mean": float(vals[:, 0].mean()), "straight_sd": float(vals[:, 0].std(ddof=1)),
            "efficiency_mean": float(vals[:, 1].mean()), "efficiency_sd": float(vals[:, 1].std(ddof=1)),
            "true_straight": float(true["straight"][0]), "true_efficiency": float(true["efficiency"][0])}


# -- oracles -----------------------------------------------------------------
def load_or_compute_oracle(n_links: int, oracle_dir: Path, extra_starts=()) -> tuple[dict, str]:
    path = Path(oracle_dir) / f"oracle_straight_{n_links}link_30bumps.json"
    if path.exists():
        return json.loads(path.read_text()), f"loaded {path}"
    par = _optim.parametrization_for(n_links)
    starts = [par.reciprocal((0, 1), 1.0), _optim.serpenoid_start(par), *extra_starts]
    slow = "about half an hour" if n_links >= 9 else "a few minutes"
    print(f"oracle for the {n_links}-link swimmer not found at {path}; computing it now "
          f"(L-BFGS-B, 300 iterations from {len(starts)} starts: {slow}; cached for later runs)...", flush=True)
    t0 = time.perf_counter()
    out = _optim.oracle(n_links, np.array(starts), out_dir=oracle_dir, maxiter=300)
    return out, f"computed in {time.perf_counter() - t0:.0f} s, saved to {path}"


def servo_config(n_links: int) -> dict:
    """What a cached servo oracle of the ``n_links`` swimmer must match."""
    return {"time_constant": SERVO_TIME_CONSTANT * DEFAULT_PERIOD, "max_rate": servo_max_rate(n_links),
            "period": DEFAULT_PERIOD, "samples_per_cycle": SERVO_SAMPLES_PER_CYCLE, "substeps": SERVO_SUBSTEPS,
            "n_bumps": N_BUMPS}


def load_or_compute_servo_oracle(n_links: int, oracle_dir: Path, extra_starts=(), *,
                                 maxiter: int = 300) -> tuple[dict, str]:
    """Best straight efficiency of a commanded 30-bump gait executed through the servo (cached).

    L-BFGS-B on the executed steady state (:func:`geogait.optimize.oracle.optimize_servo_oracle`) from the
    kinematic oracle's gait (the reference stroke), the reciprocal start, a serpenoid and ``extra_starts``.
    """
    path = Path(oracle_dir) / f"oracle_straight_servo_{n_links}link_30bumps.json"
    if path.exists():
        saved = json.loads(path.read_text())
        if saved.get("servo") != _to_jsonable(servo_config(n_links)):
            raise SystemExit(f"sample_efficiency: {path} is the oracle of another servo ({saved.get('servo')}, "
                             f"this run's is {servo_config(n_links)}); delete it or pass another --oracle-dir")
        return saved, f"loaded {path}"
    reference, _ = load_or_compute_oracle(n_links, oracle_dir)
    par = _optim.parametrization_for(n_links)
    starts = [np.asarray(reference["params"]), par.reciprocal((0, 1), 1.0), _optim.serpenoid_start(par),
              *extra_starts]
    print(f"servo oracle for the {n_links}-link swimmer not found at {path}; computing it now (L-BFGS-B on "
          f"the executed gait, {maxiter} iterations from {len(starts)} starts; cached for later runs)...", flush=True)
    t0 = time.perf_counter()
    servo = make_servo(PurcellSwimmer(n_links))
    res = optimize_servo_oracle(servo, par, np.array(starts), maxiter=maxiter, straight=True,
                                samples_per_cycle=SERVO_SAMPLES_PER_CYCLE, substeps=SERVO_SUBSTEPS)
    out = _to_jsonable({"efficiency": res.objective_value, "net": res.net, "params": res.x, "iterations": res.nit,
                        "message": str(res.message), "starts_efficiency": [float(r.fun) for r in res.all],
                        "servo": servo_config(n_links), "wall_time_s": time.perf_counter() - t0,
                        "limit_fraction": servo_limit_fraction(servo, par, res.x)})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out))
    return out, f"computed in {time.perf_counter() - t0:.0f} s, saved to {path}"


# -- output ------------------------------------------------------------------
_jsonable = _to_jsonable  # plain JSON types: arrays to lists, non-finite floats to None


def _fmt_cycles(v, budget=None):
    if v is None:
        return f"> {budget:.0f}" if budget is not None else "-"
    return f"{v:.0f}"


def print_tables(summary: dict, cfg: dict) -> None:
    w = max([14] + [len(m) for s in summary["swimmers"].values() for m in s["methods"]])
    for n_links, s in summary["swimmers"].items():
        methods = s["methods"]
        print(f"\n=== {n_links}-link swimmer, {cfg['plant']} plant, {cfg['start']} start: oracle efficiency "
              f"{s['oracle_efficiency']:.4f} ({s['oracle_source']}) ===")
        noise = s["measurement_noise"]
        print(f"one {noise['cycles']}-cycle robot measurement at the oracle gait: straight objective "
              f"{noise['straight_mean']:.4f} +- {noise['straight_sd']:.4f} (true {noise['true_straight']:.4f}), "
              f"efficiency {noise['efficiency_mean']:.4f} +- {noise['efficiency_sd']:.4f} "
              f"(sd = {noise['straight_sd'] / s['oracle_efficiency'] * 100:.1f} % of the oracle)")
        print(f"{'method':{w}s} {'P':>4s} {'cyc/run':>7s} {'budget':>7s} "
              f"{'@' + str(int(cfg['geogait_budget'])) + ' med [min,max]':>22s}"
              f" {'final med':>9s} {'best med':>9s}   cycles to reach (median over seeds)")
        head = "".join(f"{th * 100:>8g}%" for th in THRESHOLDS)
        print(f"{'':{w + 66}s}{head}")
        for m, d in methods.items():
            at = d["fraction_at_geogait_budget"]
            reach = "".join(f"{_fmt_cycles(d['cycles_to_reach_median'][f'{th:g}'], min(d['budget_cycles'])):>9s}"
                            for th in THRESHOLDS)
            print(f"{m:{w}s} {d['n_params']:>4d} {d['cycles_per_trial']:>7g} {min(d['budget_cycles']):>7.0f} "
                  f"{np.median(at):>8.3f} [{min(at):.3f},{max(at):.3f}] {np.median(d['final_fraction']):>9.3f} "
                  f"{np.median(d['best_fraction']):>9.3f}  {reach}")
        print("fraction of the oracle at cumulative cycles, median [min, max] over seeds:")
        print(f"{'':{w}s}" + "".join(f"{c:>19d}" for c in REPORT_CYCLES))
        for m, d in methods.items():
            cells = []
            for med, lo, hi in zip(d["fraction_at_report_cycles_median"], d["fraction_at_report_cycles_min"],
                                   d["fraction_at_report_cycles_max"]):
                cells.append(f"{'-':>19s}" if not np.isfinite(med) else f"{f'{med:.3f} [{lo:.2f},{hi:.2f}]':>19s}")
            print(f"{m:{w}s}" + "".join(cells))
        print("per seed, cycles to reach (None = not within budget):")
        for m, d in methods.items():
            per = "  ".join(f"{float(th) * 100:g}%: {[None if v is None else round(v) for v in vals]}"
                            for th, vals in d["cycles_to_reach"].items() if float(th) >= 0.8)
            print(f"  {m:{w}s} joints {d['joints']}: {per}")
        print("true straight objective of the recommended gait, start -> end per seed:")
        for m, d in methods.items():
            pairs = "  ".join(f"{a:.4f}->{b:.4f}" for a, b in zip(d["start_true_straight_objective"],
                                                                  d["final_true_straight_objective"]))
            extra = ""
            if "final_proposal_fraction" in d:
                extra = f"  (last proposal: {np.round(d['final_proposal_fraction'], 3).tolist()} of the oracle)"
            print(f"  {m:{w}s} {pairs}{extra}")
        table = s.get("ratios")
        if table:
            print(f"ratio of median cycles to reach, baseline / geogait (best geogait row: {table['best_geogait']}):")
            for g, row in table["vs"].items():
                for b, r in row.items():
                    cells = "  ".join(f"{float(th) * 100:g}%: {_fmt_ratio(v):>9s}" for th, v in r.items())
                    print(f"  {b:>{w}s} / {g:{w}s} {cells}")
        for m, d in methods.items():
            if d["runner"] == "cma-es":
                print(f"  {m}: P = {d['n_params']}, popsize {d['popsize']}, sigma0 {d['sigma0']}, final sigma "
                      f"{[round(v, 4) for v in d['final_sigma']]}")
            if d["runner"] == "random":
                print(f"  {m}: scale {d['sigma0']}, accepted {d['accepted']} of {d['robot_runs']} robot runs, "
                      f"final incumbent estimate - true objective "
                      f"{[round(v, 4) for v in d['final_estimate_minus_true']]}")
    print("\n=== targets (issue 12) ===")
    if not summary["targets"]:
        print("  none apply to this configuration")
    for t in summary["targets"]:
        note = f"  [{t['note']}]" if t["note"] else ""
        print(f"  {t['status']:4s}  {t['swimmer']}-link {t['method']:{w}s} {t['target']}: {t['measured']}{note}")


def plot(summary: dict, grid, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sw = summary["swimmers"]
    fig, axes = plt.subplots(1, len(sw), figsize=(6.2 * len(sw), 4.4), squeeze=False)
    colours = {"geogait": "C0", "thesis": "C1", "cma-es": "C3", "cma-es-ellipse": "C4", "random": "C7"}
    spare = iter(["C2", "C5", "C6", "C8", "C9"] * 4)
    for ax, (n_links, s) in zip(axes[0], sw.items()):
        for m, d in s["methods"].items():
            if m not in colours:
                colours[m] = next(spare)
            med = np.asarray(d["fraction_median"], dtype=float)
            ok = np.isfinite(med)
            label = f"{m} (P = {d['n_params']}, {d['cycles_per_trial']:g} cycles/run)"
            ax.plot(np.asarray(grid)[ok], med[ok], color=colours[m], label=label)
            ax.fill_between(np.asarray(grid)[ok], np.asarray(d["fraction_min"], float)[ok],
                            np.asarray(d["fraction_max"], float)[ok], color=colours[m], alpha=0.2, lw=0)
        for th in (0.9, 0.95):
            ax.axhline(th, color="k", ls=":", lw=0.8)
        ax.axvline(summary["config"]["geogait_budget"], color="k", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("cumulative cycles of robot data")
        ax.set_ylabel("true efficiency / oracle efficiency")
        ax.set_title(f"{n_links}-link swimmer, {summary['config']['plant']} plant, {summary['config']['start']} "
                     f"start (oracle {s['oracle_efficiency']:.4f}); median, min-max over "
                     f"{len(next(iter(s['methods'].values()))['seeds'])} seeds", fontsize=8)
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


# -- driver ------------------------------------------------------------------
def geogait_rows(cfg) -> list[tuple[str, str, dict]]:
    """(row name, family, task fields) of every GaitOptimizer run per swimmer and seed."""
    rows = []
    c0 = cfg["geogait_cycles"][0]
    methods = cfg["methods"]
    if "geogait" in methods:
        rows.append(("geogait", "geogait", {"cycles": c0, "n_bumps": N_BUMPS, "options": {}}))
        for c in cfg["geogait_cycles"][1:]:
            rows.append((f"geogait-{c:g}", "geogait", {"cycles": c, "n_bumps": N_BUMPS, "options": {}}))
    for name, spec in cfg.get("variants", {}).items():
        spec = dict(spec)
        cycles, n_bumps = spec.pop("cycles", c0), spec.pop("n_bumps", N_BUMPS)
        rows.append((name, "geogait", {"cycles": cycles, "n_bumps": n_bumps, "options": spec}))
    if "thesis" in methods:
        rows.append(("thesis", "baseline", {"cycles": THESIS_CYCLES, "n_bumps": N_BUMPS, "options": dict(THESIS_RULE)}))
    return rows


def make_tasks(links, n_seeds, cfg) -> list[dict]:
    methods = cfg.get("methods", ("geogait", "cma-es", "random"))
    cfg = {"methods": methods, "plant": "kinematic", "start": "reciprocal", "references": {}, "variants": {},
           "sigma0_ellipse": DEFAULT_SIGMA0_ELLIPSE, **cfg}
    tasks = []
    for n in links:
        for i in range(n_seeds):
            base = {"n_links": n, "seed_index": i, "seed": 1000 * n + i, "joints": joints_for(n, i),
                    "eta": cfg["eta"], "alpha": cfg["alpha"], "plant": cfg["plant"], "start": cfg["start"],
                    "settle": cfg.get("settle_cycles", 0)}
            if cfg["start"] == "reference":
                base["reference"] = list(map(float, cfg["references"][n]))
            for name, family, fields in geogait_rows(cfg):
                tasks.append({**base, "method": name, "runner": "geogait", "family": family,
                              "budget": cfg["geogait_budget"], **fields})
            for m, runner, n_bumps, sigma in (("cma-es", "cma-es", N_BUMPS, cfg["sigma0"]),
                                              ("cma-es-ellipse", "cma-es", 0, cfg["sigma0_ellipse"]),
                                              ("random", "random", N_BUMPS, cfg["rs_scale"])):
                if m in methods:
                    tasks.append({**base, "method": m, "runner": runner, "family": "baseline", "n_bumps": n_bumps,
                                  "cycles": cfg["cma_cycles"], "budget": cfg["baseline_budget"], "sigma0": sigma})
    # longest first, for load balance across workers
    cost = lambda t: t["n_links"] * (t["budget"] / 900 if t["runner"] != "geogait" else 1.0)
    return sorted(tasks, key=cost, reverse=True)


def run_all(tasks, jobs: int) -> list[dict]:
    from joblib import Parallel, delayed

    t0 = time.perf_counter()
    out = []
    gen = Parallel(n_jobs=jobs, return_as="generator")(delayed(run_task)(t) for t in tasks)
    for k, r in enumerate(gen):
        t = r["task"]
        print(f"[{k + 1}/{len(tasks)}] {t['n_links']}-link {t['method']:14s} seed {t['seed']} joints {t['joints']}: "
              f"{r['cycles'][-1]:.0f} cycles, final true efficiency {r['efficiency'][-1]:.4f} "
              f"({r['wall_time_s']:.0f} s; {time.perf_counter() - t0:.0f} s elapsed)", flush=True)
        out.append(r)
    return out


def references(links, oracle_dir: Path) -> dict:
    """The reference stroke of each swimmer: the kinematic oracle's 30-bump parameters."""
    return {n: np.asarray(load_or_compute_oracle(n, oracle_dir)[0]["params"], dtype=float) for n in links}


def oracle_for(n, plant_name, oracle_dir, extra=()):
    if plant_name == "servo":
        return load_or_compute_servo_oracle(n, oracle_dir, extra)
    return load_or_compute_oracle(n, oracle_dir, extra)


def pilot(args) -> None:
    """Same-budget and final fractions of each baseline in ``--methods`` for each sigma0 in ``--pilot-sigmas``."""
    _require_cma()
    oracle_dir = Path(args.oracle_dir)
    baselines = [m for m in args.methods if m in ("cma-es", "cma-es-ellipse", "random")]
    if not baselines:
        sys.exit("sample_efficiency --pilot: --methods names no baseline with a step size "
                 "(cma-es, cma-es-ellipse, random)")
    cfg = {"eta": _optim.ETA, "alpha": _optim.ALPHA, "geogait_cycles": [30.0], "geogait_budget": args.geogait_budget,
           "cma_cycles": args.cma_cycles, "baseline_budget": args.pilot_budget, "methods": baselines,
           "plant": args.plant, "start": args.start, "settle_cycles": args.settle_cycles}
    if args.start == "reference":
        cfg["references"] = references(args.links, oracle_dir)
    tasks = []
    for sigma in args.pilot_sigmas:
        for t in make_tasks(args.links, args.seeds or 2, {**cfg, "sigma0": sigma, "sigma0_ellipse": sigma,
                                                           "rs_scale": sigma}):
            tasks.append({**t, "method": f"{t['method']}@{sigma:g}"})
    runs = run_all(tasks, args.jobs)
    print(f"\npilot ({args.plant} plant, {args.start} start): fraction of the oracle at {args.geogait_budget:g} "
          f"and at {args.pilot_budget:g} cycles, and cycles to 87 / 90 % (median over seeds)")
    for n in args.links:
        oracle, _ = oracle_for(n, args.plant, oracle_dir)
        for name in sorted({r["task"]["method"] for r in runs if r["task"]["n_links"] == n}):
            mine = [r for r in runs if r["task"]["n_links"] == n and r["task"]["method"] == name]
            fr = [r["efficiency"] / oracle["efficiency"] for r in mine]
            at = [step_values(r["cycles"], f, [args.geogait_budget])[0] for r, f in zip(mine, fr)]
            fin = [f[-1] for f in fr]
            reach = [_fmt_cycles(_median_reach([cycles_to_reach(r["cycles"], f, th) for r, f in zip(mine, fr)]),
                                 args.pilot_budget) for th in (0.87, 0.9)]
            print(f"  {n}-link {name:20s} @{args.geogait_budget:g}: {np.median(at):.3f}   "
                  f"@{args.pilot_budget:g}: {np.median(fin):.3f}  (per seed {np.round(fin, 3).tolist()})  "
                  f"to 87 %: {reach[0]}, to 90 %: {reach[1]}")


def _variant(text: str):
    """``NAME=JSON`` of ``--variant`` -> (name, options)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"--variant {text!r}: expected NAME='{{\"cycles\": 10}}' (a name, '=', "
                                         "a JSON object of options)")
    try:
        options = json.loads(spec)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"--variant {name}: {spec!r} is not JSON ({exc})") from None
    if not isinstance(options, dict):
        raise argparse.ArgumentTypeError(f"--variant {name}: options must be a JSON object, got {spec!r}")
    allowed = set(inspect.signature(GaitOptimizer.__init__).parameters) - set(RESERVED_OPTIONS)
    unknown = sorted(set(options) - allowed - {"cycles", "n_bumps"})
    if unknown:
        raise argparse.ArgumentTypeError(
            f"--variant {name}: unknown option(s) {unknown}; 'cycles' and 'n_bumps' are the benchmark's, the "
            f"others go to GaitOptimizer, which takes {sorted(allowed - {'cycles'})}")
    if "n_bumps" in options and (not isinstance(options["n_bumps"], int) or options["n_bumps"] < 0):
        raise argparse.ArgumentTypeError(f"--variant {name}: n_bumps must be an integer >= 0, "
                                         f"got {options['n_bumps']!r}")
    if "cycles" in options:
        c = options["cycles"]
        if not isinstance(c, (int, float)) or isinstance(c, bool) or (
                c < PHASER_MIN_CYCLES and "phaser" not in options.get("fit_options", {})):
            raise argparse.ArgumentTypeError(f"--variant {name}: cycles {c!r}: Phaser needs at least "
                                             f"{PHASER_MIN_CYCLES} cycles per trial")
    return name, options


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tag", default="", help="suffix of the output file names (e.g. 3link), so that runs "
                    "of different --links do not overwrite each other")
    ap.add_argument("--quick", action="store_true",
                    help="3-link, 1 seed, geogait 300 cycles, baselines 3000 (under a minute)")
    ap.add_argument("--links", type=int, nargs="+", default=None, help="swimmers (default: 3 9; quick 3)")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per swimmer and method (default 5; quick 1)")
    ap.add_argument("--jobs", type=int, default=1, help="joblib workers (default 1)")
    ap.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS), choices=METHODS,
                    help="methods to run (default: %(default)s)")
    ap.add_argument("--variant", type=_variant, action="append", default=[], metavar="NAME=JSON",
                    help="a geogait variant, e.g. geogait-10='{\"cycles\": 10}' or geogait-ell='{\"n_bumps\": 0}': "
                         "'cycles' (per trial) and 'n_bumps' (of the parametrization) are the benchmark's, "
                         "other keys go to GaitOptimizer; repeatable")
    ap.add_argument("--plant", choices=PLANTS, default="kinematic",
                    help="the robot: the bare swimmer, or the swimmer behind the servo (default %(default)s)")
    ap.add_argument("--settle-cycles", type=float, default=None,
                    help="free lead-in cycles before every trial and measurement, not charged (default: "
                         f"{SERVO_SETTLE_CYCLES} on the servo plant, 0 on the kinematic one)")
    ap.add_argument("--start", choices=STARTS, default="reciprocal",
                    help="start gait: the reciprocal one, or the reference stroke (the kinematic oracle's "
                         "gait) (default %(default)s)")
    ap.add_argument("--oracle-dir", default=str(RESULTS_DIR), help="where oracle_straight_[servo_]<n>link_30bumps"
                    ".json is read from, or computed into when absent (default: %(default)s)")
    ap.add_argument("--geogait-budget", type=float, default=None,
                    help="cycles of every GaitOptimizer run (default 900 = 30 x 30; quick 300)")
    ap.add_argument("--geogait-cycles", type=float, nargs="+", default=None,
                    help="cycles per geogait trial; more than one value adds variants (default: 30 15; quick 30)")
    ap.add_argument("--baseline-budget", type=float, default=None,
                    help="cycles for CMA-ES and random search (default 20 x the geogait budget; quick 3000)")
    ap.add_argument("--cma-cycles", type=int, default=3, help="whole cycles per CMA-ES / random-search candidate (default 3)")
    ap.add_argument("--sigma0", type=float, default=DEFAULT_SIGMA0,
                    help="CMA-ES initial step over 30 bumps, radians (default %(default)s)")
    ap.add_argument("--sigma0-ellipse", type=float, default=DEFAULT_SIGMA0_ELLIPSE,
                    help="CMA-ES initial step over the ellipse alone, radians (default %(default)s)")
    ap.add_argument("--rs-scale", type=float, default=DEFAULT_RS_SCALE,
                    help="random-search perturbation scale, radians (default %(default)s)")
    ap.add_argument("--pilot", action="store_true",
                    help="compare step sizes of the baselines in --methods (2 seeds) and exit")
    ap.add_argument("--pilot-sigmas", type=float, nargs="+", default=list(PILOT_SIGMAS),
                    help="sigma0 / scale values of --pilot (default: %(default)s)")
    ap.add_argument("--pilot-budget", type=float, default=PILOT_BUDGET,
                    help="cycles per baseline run in --pilot (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.links is None:
        args.links = [3] if args.quick else [3, 9]
    if args.settle_cycles is None:
        args.settle_cycles = float(SERVO_SETTLE_CYCLES) if args.plant == "servo" else 0.0
    if args.settle_cycles < 0 or args.settle_cycles != int(args.settle_cycles):
        ap.error(f"--settle-cycles {args.settle_cycles:g}: a whole number of cycles >= 0")
    if args.geogait_budget is None:
        args.geogait_budget = 300.0 if args.quick else 900.0
    if args.geogait_cycles is None:
        args.geogait_cycles = [30.0] if args.quick else [30.0, 15.0]
    if args.baseline_budget is None:
        args.baseline_budget = 3000.0 if args.quick else 20 * args.geogait_budget
    for c in args.geogait_cycles:
        if c < PHASER_MIN_CYCLES:
            ap.error(f"--geogait-cycles {c:g}: Phaser needs at least {PHASER_MIN_CYCLES} cycles per trial")
    if args.cma_cycles < 1:
        ap.error("--cma-cycles must be >= 1")
    bad = [n for n in args.links if n < 3]
    if bad:
        ap.error(f"--links {bad}: the Purcell swimmer needs at least 3 links")
    if args.plant == "servo" and any(n not in SERVO_MAX_RATE for n in args.links):
        ap.error(f"--plant servo --links {args.links}: the servo's rate limit is calibrated for "
                 f"{sorted(SERVO_MAX_RATE)} links only (SERVO_MAX_RATE)")
    names = [name for name, _ in args.variant]
    taken = set(METHODS) | {f"geogait-{c:g}" for c in args.geogait_cycles[1:]}
    clash = sorted({n for n in names if n in taken or names.count(n) > 1})
    if clash:
        ap.error(f"--variant {clash}: each variant needs its own name, not a method's or another variant's")
    args.variants = dict(args.variant)
    args.methods = list(dict.fromkeys(args.methods))
    return args


def main(argv=None) -> dict:
    args = parse_args(argv)
    if args.pilot:
        pilot(args)
        return {}
    _require_cma()
    from _results import save

    n_seeds = args.seeds or (1 if args.quick else 5)
    cfg = {"eta": _optim.ETA, "alpha": _optim.ALPHA, "geogait_budget": args.geogait_budget,
           "geogait_cycles": args.geogait_cycles, "baseline_budget": args.baseline_budget,
           "methods": args.methods, "variants": args.variants, "thesis_rule": dict(THESIS_RULE),
           "plant": args.plant, "start": args.start, "settle_cycles": args.settle_cycles,
           "servo": {str(n): servo_config(n) for n in args.links} if args.plant == "servo" else None,
           "cma_cycles": args.cma_cycles, "sigma0": args.sigma0, "sigma0_ellipse": args.sigma0_ellipse,
           "rs_scale": args.rs_scale, "rs_remeasure_every": RS_REMEASURE, "seeds": n_seeds, "links": args.links,
           "quick": args.quick, "samples_per_cycle": SAMPLES_PER_CYCLE, "thresholds": THRESHOLDS, "jobs": args.jobs,
           "command": " ".join(["python3", "benchmarks/sample_efficiency.py", *(sys.argv[1:] if argv is None else argv)])}
    oracle_dir = Path(args.oracle_dir)
    # the 9-link oracle takes half an hour: say so before anything else runs
    for n in args.links:
        kin = oracle_dir / f"oracle_straight_{n}link_30bumps.json"
        if not kin.exists() and n >= 9:
            when = "now" if args.start == "reference" else "after the runs"
            print(f"note: no cached {n}-link oracle in {oracle_dir}; it will be computed {when} "
                  "(about half an hour); pass --oracle-dir to use a cached one", flush=True)
    t0 = time.perf_counter()
    if args.start == "reference":
        cfg["references"] = references(args.links, oracle_dir)
    tasks = make_tasks(args.links, n_seeds, cfg)
    cfg.pop("references", None)
    print(f"{len(tasks)} runs on {args.jobs} worker(s), {args.plant} plant, {args.start} start: geogait rows "
          f"{args.geogait_budget:g} cycles ({', '.join(f'{c:g}' for c in args.geogait_cycles)} per trial), "
          f"baselines {args.baseline_budget:g} cycles ({args.cma_cycles} per candidate, sigma0 {args.sigma0:g} / "
          f"ellipse {args.sigma0_ellipse:g}, scale {args.rs_scale:g})", flush=True)
    runs = run_all(tasks, args.jobs)
    grid = np.unique(np.concatenate([np.geomspace(10, max(args.baseline_budget, args.geogait_budget) * 1.02, 90),
                                     [args.geogait_budget]]))
    summary = {"benchmark": "sample efficiency: true efficiency / oracle vs cumulative cycles of noisy robot data",
               "config": cfg, "grid_cycles": grid, "swimmers": {}}
    for n in args.links:
        mine = [r for r in runs if r["task"]["n_links"] == n]
        geo = [r for r in mine if r["task"].get("family") == "geogait" and r["task"].get("n_bumps") == N_BUMPS]
        best = max(geo, key=lambda r: r["straight"][-1]) if geo else None
        extra = [] if best is None else [best["final_params"]]  # the best geogait final is one more oracle start
        oracle, source = oracle_for(n, args.plant, oracle_dir, extra)
        noise = measurement_noise(n, oracle["params"], args.cma_cycles, eta=cfg["eta"], alpha=cfg["alpha"],
                                  plant_name=args.plant, settle=args.settle_cycles)
        methods = summarise(mine, float(oracle["efficiency"]), args.geogait_budget, grid)
        entry = {"oracle_efficiency": float(oracle["efficiency"]), "oracle_source": source,
                 "measurement_noise": noise, "methods": methods}
        if args.plant == "servo":
            servo, par = make_servo(PurcellSwimmer(n)), _optim.parametrization_for(n)
            ref = np.asarray(load_or_compute_oracle(n, oracle_dir)[0]["params"], dtype=float)
            entry["servo_limit_fraction"] = {"reference_stroke": servo_limit_fraction(servo, par, ref),
                                             "servo_oracle": servo_limit_fraction(servo, par, oracle["params"])}
            entry["reference_stroke_executed"] = {k: float(np.ravel(v)[0]) for k, v in score_gaits(
                {"n_links": n, "plant": "servo"}, par, ref[None]).items() if k in ("efficiency", "straight")}
        entry["ratios"] = ratio_table(methods)
        summary["swimmers"][str(n)] = entry
    summary["targets"] = evaluate_targets(summary["swimmers"], cfg)
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["load_average"] = os.getloadavg()
    print_tables(summary, cfg)
    print(f"\ntotal {summary['wall_time_s']:.0f} s on {args.jobs} worker(s); command: {cfg['command']}")
    name = "sample_efficiency" + ("_servo" if args.plant == "servo" else "") + (
        "_reference" if args.start == "reference" else "") + ("_quick" if args.quick else "") + (
        f"_{args.tag}" if args.tag else "")
    out = save(name, _jsonable(summary))
    plot(summary, grid, out.with_suffix(".png"))
    return summary


if __name__ == "__main__":
    main()
