"""Gait optimisation on a MuJoCo swimmer (extra ``geogait[mujoco]``).

A 5-link swimmer (capsules, total length 1 m, hinge joints about z, a planar
root: slide x, slide y, hinge z) in MuJoCo's ellipsoid fluid model with the
density and viscosity of water, its 4 joints driven by MuJoCo position
servos (:class:`~geogait.sources.mujoco.MuJoCoTrialSource`, ``control =
"actuators"``), set-points with the thesis's noise per cycle (eq. 2.18,
:func:`~geogait.systems.noisy_setpoints`), 100 samples per 1 s cycle, the
pose the mean frame of the links (centres of mass, circular mean heading),
cost rate the servo power ``sum |tau qdot|``.

The data-driven optimizer (:class:`~geogait.optimize.optimizer.GaitOptimizer`, default
rule) maximises §3.9.1's :func:`~geogait.optimize.objectives.forward_objective`
(``x - y^2 - theta^2`` per cycle; with the fixed period, forward speed with a
penalty on sidling and turning) from a small travelling wave (amplitude
:data:`START_AMPLITUDE`, one wave per body), in an ellipse + bumps
parametrization (:data:`N_BUMPS` bumps per joint). ``full``: 30 iterations
of 10 cycles, 300 cycles in all; ``quick``: 3 iterations of 10 cycles.

Reported (``mujoco_swimmer.json``): the tracking error of the servos (RMS of
executed minus commanded joint angle, radians) and the mean power (W) of every
optimisation trial and of the evaluations; and the forward speed (body
lengths per second; the body is 1 m long) of the start gait, of the
optimiser's best gait and of a hand-set serpenoid (amplitude
:data:`SERPENOID_AMPLITUDE` rad, one wave per body) on the same model,
each evaluated on a noiseless trial of :data:`EVAL_CYCLES` cycles after
:data:`EVAL_SETTLE` cycles of settling. Speed is the mean net displacement
per cycle along the body's x axis at the start of each cycle, divided by the
period.

Note (checked, not assumed): MuJoCo's fluid model is not Stokesian. Its
linear (viscous) term is isotropic per body, so at low Reynolds number the
swimmer barely moves with any gait, and at the density of water the forces
are quadratic and inertial: a reciprocal stroke moves the swimmer (the
scallop theorem does not hold), which is why the optimisation starts from a
small travelling wave rather than from the thesis's reciprocal stroke.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from geogait.sources.hardware.source import SetpointClampWarning
from geogait.lie.core import se2_compose, se2_inverse
from geogait.optimize.objectives import forward_objective
from geogait.optimize.optimizer import GaitOptimizer
from geogait.optimize.parametrize import EllipseBumps
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, task_rng, write_outputs

NAME = "mujoco_swimmer"
SIZES = {"quick": {"iterations": 3, "cycles": 10, "eval_cycles": 4},
         "full": {"iterations": 30, "cycles": 10, "eval_cycles": 10}}

#: Links of the swimmer and its length (m); 1 m, so that metres are body lengths (DESIGN.md §2).
N_LINKS, BODY_LENGTH = 5, 1.0
#: Capsule radius (m): a slender body, 1:25 radius to length.
LINK_RADIUS = 0.02
#: Fluid: water at about 20 C, density 1000 kg/m^3 and dynamic viscosity 1.0e-3 Pa s (CRC Handbook).
WATER_DENSITY, WATER_VISCOSITY = 1000.0, 1.0e-3
#: Servo gains (N m/rad, N m s/rad): kp makes the servo's bandwidth (sqrt(kp / I) ~ 100 rad/s for
#: the tail's inertia with its added mass) far above the gait's 2 pi rad/s; kv / kp = 5 ms keeps
#: the damping lag (kv qdot / kp) below 0.02 rad for joint speeds up to 4 rad/s (measured RMS
#: tracking error about 0.007 rad per 0.3 rad of amplitude).
SERVO_KP, SERVO_KV = 200.0, 1.0
#: Joint range (rad) of the model's limited hinges: +-1 rad (57 degrees) per joint.
JOINT_RANGE = 1.0
#: Physics timestep (s) with the implicitfast integrator, which MuJoCo recommends with fluid forces.
TIMESTEP = 0.002
#: Period (s) and samples per cycle.
PERIOD, SAMPLES_PER_CYCLE = 1.0, 100
#: Bumps per joint of the ellipse + bumps parametrization (eqs. 2.19-2.21).
N_BUMPS = 10
#: The optimiser's start: a travelling wave of this amplitude (rad), one wave per body.
START_AMPLITUDE = 0.25
#: The hand-set comparison: a serpenoid of this amplitude (rad), one wave per body (the
#: amplitude of the thesis's 9-link serpenoid, fig. 2.4).
SERPENOID_AMPLITUDE = 0.6
#: Evaluation: noiseless cycles measured, after settling cycles (the servo and the body's momentum).
EVAL_CYCLES, EVAL_SETTLE = 10, 2


def swimmer_xml(n_links: int = N_LINKS, *, length: float = BODY_LENGTH, radius: float = LINK_RADIUS,
                density: float = WATER_DENSITY, viscosity: float = WATER_VISCOSITY, kp: float = SERVO_KP,
                kv: float = SERVO_KV, joint_range: float = JOINT_RANGE, timestep: float = TIMESTEP) -> str:
    """MJCF of the N-link swimmer: links ``link0`` (tail, -x) .. ``link{N-1}`` (head, +x), joints ``j1..j{N-1}``.

    Gravity is off (a neutrally buoyant swimmer in the plane); each capsule
    interacts with the fluid through MuJoCo's ellipsoid model; joint ``j_i``
    joins link ``i-1`` to link ``i`` and carries the position servo
    ``servo_i``; each link has a site ``mid_i`` at its centre.

    Parameters
    ----------
    n_links : int, default ``N_LINKS`` (5)
        Number of links ``N``.
    length : float, default ``BODY_LENGTH`` (1.0)
        Body length, m, split equally between the links.
    radius : float, default ``LINK_RADIUS`` (0.02)
        Capsule radius, m.
    density : float, default ``WATER_DENSITY`` (1000.0)
        Fluid density, kg/m^3.
    viscosity : float, default ``WATER_VISCOSITY`` (1.0e-3)
        Fluid dynamic viscosity, Pa s.
    kp : float, default ``SERVO_KP`` (200.0)
        Position-servo stiffness, N m/rad.
    kv : float, default ``SERVO_KV`` (1.0)
        Position-servo damping, N m s/rad.
    joint_range : float, default ``JOINT_RANGE`` (1.0)
        Each hinge is limited to ``[-joint_range, joint_range]``, rad.
    timestep : float, default ``TIMESTEP`` (0.002)
        Physics timestep, s.

    Returns
    -------
    str
        The model's MJCF.
    """
    seg = length / n_links
    opened = []
    for i in range(n_links):
        pos = f"{-length / 2:g} 0 0" if i == 0 else f"{seg:g} 0 0"
        joint = ('<joint name="root_x" type="slide" axis="1 0 0"/>'
                 '<joint name="root_y" type="slide" axis="0 1 0"/>'
                 '<joint name="root_yaw" type="hinge" axis="0 0 1"/>') if i == 0 else (
            f'<joint name="j{i}" type="hinge" axis="0 0 1" limited="true" '
            f'range="{-joint_range:g} {joint_range:g}"/>')
        opened.append(f'<body name="link{i}" pos="{pos}">{joint}'
                      f'<geom type="capsule" fromto="0 0 0 {seg:g} 0 0" size="{radius:g}" fluidshape="ellipsoid"/>'
                      f'<site name="mid{i}" pos="{seg / 2:g} 0 0"/>')
    bodies = "".join(opened) + "</body>" * n_links
    servos = "".join(f'<position name="servo{i}" joint="j{i}" kp="{kp:g}" kv="{kv:g}"/>' for i in range(1, n_links))
    return (f'<mujoco model="swimmer{n_links}"><compiler angle="radian"/>'
            f'<option timestep="{timestep:g}" gravity="0 0 0" density="{density:g}" viscosity="{viscosity:g}" '
            f'integrator="implicitfast"/><worldbody>{bodies}</worldbody><actuator>{servos}</actuator></mujoco>')


def make_source(xml: str | None = None, *, eta=None, n_links: int = N_LINKS):
    """The experiment's trial source on ``xml`` (default :func:`swimmer_xml`); ``eta=0`` for noiseless trials.

    Parameters
    ----------
    xml : str, optional
        MJCF of the swimmer, with links ``link0..link{N-1}`` and joints ``j1..j{N-1}`` as
        :func:`swimmer_xml` writes them; None builds ``swimmer_xml(n_links)``.
    eta : float, optional
        Set-point noise magnitude of eq. 2.18 (:class:`~geogait.sources.mujoco.MuJoCoTrialSource`'s
        ``eta``); None is the thesis's noise per cycle, 0 none.
    n_links : int, default ``N_LINKS`` (5)
        Number of links of the swimmer.

    Returns
    -------
    MuJoCoTrialSource
        Trials of period ``PERIOD`` (1 s) at ``SAMPLES_PER_CYCLE`` (100) samples per cycle, the pose
        that of the links' centre of mass, lengths in body lengths.
    """
    from geogait.sources.mujoco import MuJoCoTrialSource

    return MuJoCoTrialSource(swimmer_xml(n_links) if xml is None else xml, [f"j{i}" for i in range(1, n_links)],
                             chain=[f"link{i}" for i in range(n_links)], point="com", period=PERIOD,
                             samples_per_cycle=SAMPLES_PER_CYCLE, eta=eta, body_length=BODY_LENGTH)


def travelling_wave(par: EllipseBumps, amplitude: float, waves: float = 1.0) -> np.ndarray:
    """Parameters of ``r_i = amplitude sin(phi + 2 pi waves i / n)``: the wave runs head to tail (towards +x).

    Parameters
    ----------
    par : EllipseBumps
        The parametrization; ``n`` is its ``shape_dim``.
    amplitude : float
        Amplitude of every joint, rad.
    waves : float, default 1.0
        Waves along the body.

    Returns
    -------
    numpy.ndarray, shape (par.n_params,)
        The packed parameters (no bumps).
    """
    n = par.shape_dim
    return par.pack(a=np.full(n, amplitude), phase=2 * np.pi * waves * np.arange(n) / n)


def cycle_nets(trajectory, samples_per_cycle: int = SAMPLES_PER_CYCLE) -> np.ndarray:
    """Net motion (k, 3) of each whole cycle, ``g_a^-1 g_b`` in the body frame at its start.

    Parameters
    ----------
    trajectory : Trajectory
        A trial whose cycles start at sample 0.
    samples_per_cycle : int, default ``SAMPLES_PER_CYCLE`` (100)
        Samples per cycle.

    Returns
    -------
    numpy.ndarray, shape (k, 3)
        ``(x, y, theta)`` of each whole cycle: body lengths and radians.
    """
    idx = np.arange(0, trajectory.t.size, samples_per_cycle)
    g = trajectory.g[idx]
    return se2_compose(se2_inverse(g[:-1]), g[1:])


def evaluate(source, gait, cycles: int, rng) -> dict:
    """Forward speed, net motion per cycle, tracking error and power of ``gait`` on ``source`` (noiseless).

    The first ``EVAL_SETTLE`` (2) cycles settle the servo and the body and are not measured.

    Parameters
    ----------
    source : MuJoCoTrialSource
        The source to run on (e.g. ``make_source(eta=0.0)``).
    gait : callable
        The gait, phase (rad) to joint angles (rad).
    cycles : int
        Cycles measured after the settling ones.
    rng : numpy.random.Generator
        Passed to ``source.run``.

    Returns
    -------
    dict
        ``speed`` (body lengths per second), ``net_per_cycle`` and its ``net_per_cycle_sd`` (body
        lengths, rad), ``tracking_rms`` and ``tracking_max`` (rad), ``mean_power`` (W), the clamped
        set-points and clamp warnings, and the ``trajectory``.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SetpointClampWarning)
        traj = source.run(gait, EVAL_SETTLE + cycles, rng)
    nets = cycle_nets(traj)[EVAL_SETTLE:]
    keep = traj.t >= EVAL_SETTLE * source.period
    rep = source.last_report
    err = (traj.r - traj.commanded)[keep]
    return {"speed": float(nets[:, 0].mean() / source.period), "net_per_cycle": nets.mean(0),
            "net_per_cycle_sd": nets.std(0), "tracking_rms": float(np.sqrt(np.mean(err ** 2))),
            "tracking_max": float(np.abs(err).max()), "mean_power": float(traj.cost_rate[keep].mean()),
            "clamped_setpoints": rep.clamped, "clamp_warnings": sum(issubclass(w.category, SetpointClampWarning)
                                                                    for w in caught),
            "trajectory": traj}


class _ReportingSource:
    """The source, keeping each trial's :class:`~geogait.sources.mujoco.MuJoCoTrialReport` and clamp warnings."""

    def __init__(self, source):
        self.source, self.reports, self.clamp_warnings = source, [], 0

    @property
    def period(self) -> float:
        return self.source.period

    def run(self, gait, cycles, rng):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SetpointClampWarning)
            traj = self.source.run(gait, cycles, rng)
        self.clamp_warnings += sum(issubclass(w.category, SetpointClampWarning) for w in caught)
        self.reports.append(self.source.last_report)
        return traj


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None,
        progress: bool = False) -> dict:
    """Optimise the MuJoCo swimmer's gait; write mujoco_swimmer.png and .json; return the figures.

    ``jobs`` and ``backend`` are accepted for the common signature; the
    study is one sequential optimisation.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``mujoco_swimmer.png`` and ``mujoco_swimmer.json``; created if missing.
    seed : int, default 0
        Seed: the optimisation draws from ``task_rng(seed, 0)`` and the evaluations of the start,
        optimised and serpenoid gaits from ``task_rng(seed, 1)`` to ``task_rng(seed, 3)``.
    jobs : int, default 1
        Accepted for the common experiment signature; not used (the study is one sequential optimisation).
    backend : str or None, default None
        Accepted for the common experiment signature; not used (the study is one sequential optimisation).
    progress : bool, default False
        Show the optimizer's progress bar.

    Returns
    -------
    dict
        The figures written to ``mujoco_swimmer.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``.
    """
    check_size(size)
    started = time.perf_counter()
    cfg = SIZES[size]
    par = EllipseBumps(N_LINKS - 1, N_BUMPS)
    p_start = travelling_wave(par, START_AMPLITUDE)
    p_serp = travelling_wave(par, SERPENOID_AMPLITUDE)
    source = _ReportingSource(make_source())
    opt = GaitOptimizer(source, par, forward_objective(), iterations=cfg["iterations"], cycles=cfg["cycles"],
                        progress=progress)
    t_opt = time.perf_counter()
    res = opt.run(p_start, rng=task_rng(seed, 0))
    opt_wall = time.perf_counter() - t_opt
    clean = make_source(eta=0.0)
    evals = {name: evaluate(clean, par.gait(p), cfg["eval_cycles"], task_rng(seed, 1 + k))
             for k, (name, p) in enumerate((("start", p_start), ("optimised", res.x), ("serpenoid", p_serp)))}
    reports = source.reports
    figures = {
        "seed": seed, "size": size, "iterations": int(res.nit), "cycles_per_trial": cfg["cycles"],
        "cycles_total": float(res.cycles_used[-1]) if res.nit else 0.0,
        "model": {"n_links": N_LINKS, "body_length_m": BODY_LENGTH, "link_radius_m": LINK_RADIUS,
                  "fluid_density_kg_m3": WATER_DENSITY, "fluid_viscosity_Pa_s": WATER_VISCOSITY,
                  "servo_kp_Nm_per_rad": SERVO_KP, "servo_kv_Nms_per_rad": SERVO_KV,
                  "joint_range_rad": JOINT_RANGE, "timestep_s": TIMESTEP, "period_s": PERIOD,
                  "samples_per_cycle": SAMPLES_PER_CYCLE, "noise": "thesis eq. 2.18 per cycle (noisy_setpoints)"},
        "objective": "forward_objective: x - y^2 - theta^2 per cycle (body lengths, rad)",
        "parametrization": repr(par), "start_amplitude_rad": START_AMPLITUDE,
        "serpenoid_amplitude_rad": SERPENOID_AMPLITUDE,
        "units": "speed in body lengths per second (= m/s), power in W, tracking error in rad",
        "measured_objective": res.measured_objective, "predicted_objective": res.predicted_objective,
        "accepted": [bool(r["accepted"]) for r in res.records], "best_iteration": res.best_iteration,
        "trial_tracking_rms": [r.tracking_rms for r in reports],
        "trial_tracking_max": [r.tracking_max for r in reports],
        "trial_mean_power": [r.mean_power for r in reports],
        "trial_clamped_setpoints": [r.clamped for r in reports], "trial_clamp_warnings": source.clamp_warnings,
        "trial_simulation_wall_s": float(sum(r.wall_time_s for r in reports)),
        "optimisation_wall_s": opt_wall,
        "evaluation_cycles": cfg["eval_cycles"], "evaluation_settle_cycles": EVAL_SETTLE,
        "speed": {k: v["speed"] for k, v in evals.items()},
        "evaluation": {k: {kk: vv for kk, vv in v.items() if kk != "trajectory"} for k, v in evals.items()},
        "best_params": res.x, "start_params": p_start,
    }
    figures["optimised_faster_than_start"] = bool(evals["optimised"]["speed"] > evals["start"]["speed"])
    figures["optimised_over_serpenoid"] = evals["optimised"]["speed"] / evals["serpenoid"]["speed"]
    fig = _plot(res, reports, evals, par, p_start, p_serp)
    return write_outputs(NAME, figures, fig, out_dir, started=started)


def _plot(res, reports, evals, par, p_start, p_serp):
    fig, ax = new_figure(2, 2, figsize=(13, 9))
    colors = {"start": "tab:gray", "optimised": "tab:red", "serpenoid": "teal"}
    it = np.arange(1, res.nit + 1)
    a = ax[0, 0]
    a.plot(it, np.asarray(res.measured_objective) / PERIOD, "o-", color="k", label="measured (noisy trial)")
    a.plot(it, np.asarray(res.predicted_objective) / PERIOD, "x--", color="tab:blue", label="model's prediction")
    for name in ("start", "serpenoid"):
        a.axhline(evals[name]["speed"], color=colors[name], ls=":", label=f"{name}, noiseless")
    a.axhline(evals["optimised"]["speed"], color=colors["optimised"], ls=":", label="optimiser's best, noiseless")
    a.set_xlabel("iteration (10 cycles each)")
    a.set_ylabel("objective per second (body lengths/s)")
    a.set_title("[A] forward objective (x - y^2 - theta^2) per cycle / period")
    a.legend(fontsize=7)
    a = ax[0, 1]
    for name, ev in evals.items():
        g = ev["trajectory"].g
        a.plot(g[:, 0], g[:, 1], color=colors[name], lw=1.2, label=f"{name}: {ev['speed']:.3f} BL/s")
        a.plot(g[0, 0], g[0, 1], "o", color=colors[name], ms=4)
    a.set_aspect("equal")
    a.set_xlabel("x (body lengths)")
    a.set_ylabel("y (body lengths)")
    a.set_title("[B] path of the mean link frame (noiseless evaluation)")
    a.legend(fontsize=7)
    a = ax[1, 0]
    phi = np.linspace(0, 2 * np.pi, 200)
    for name, p in (("start", p_start), ("optimised", res.x), ("serpenoid", p_serp)):
        r = par.shapes(p, phi)
        for j in range(r.shape[1]):
            a.plot(phi, r[:, j] + 2.2 * j, color=colors[name], lw=1.2, label=name if j == 0 else None)
    a.set_xlabel("phase (rad)")
    a.set_ylabel("joint angle + 2.2 j (rad), joints j = 0..3 from tail")
    a.set_title("[C] gaits: commanded joint angles over one cycle")
    a.legend(fontsize=7)
    a = ax[1, 1]
    traj = evals["optimised"]["trajectory"]
    sel = traj.t < EVAL_SETTLE * PERIOD + 2 * PERIOD
    a.plot(traj.t[sel], traj.commanded[sel, -1], color="k", lw=1.5, label="commanded (head joint)")
    a.plot(traj.t[sel], traj.r[sel, -1], color="tab:red", lw=1.0, ls="--", label="executed (head joint)")
    a.set_xlabel("time (s)")
    a.set_ylabel("angle (rad)")
    rms = [r.tracking_rms for r in reports]
    a.set_title(f"[D] tracking, optimised gait; trials' RMS error {np.mean(rms):.4f} rad, "
                f"mean power {np.mean([r.mean_power for r in reports]):.3g} W")
    a2 = a.twinx()
    a2.plot(traj.t[sel], traj.cost_rate[sel], color="tab:orange", lw=0.8, alpha=0.7, label="power")
    a2.set_ylabel("servo power sum |tau qdot| (W)", color="tab:orange")
    a.legend(fontsize=7, loc="upper left")
    fig.suptitle("MuJoCo 5-link swimmer in water: data-driven gait optimisation (forward objective)")
    fig.tight_layout()
    return fig
