"""Thesis Fig. 2.2: data-driven Floquet analysis of a Hopf oscillator with system noise.

A few trajectories of the Hopf normal form with additive system noise,

    dz = ((1 + i omega) z - |z|^2 z) dt + sigma dW,      z = x + i y,

started off the cycle (radii 0.2–1.8), converge to the noisy unit circle.
The figure shows, left to right: the trajectories in state space; their
time series; vector-field samples (velocities by Savitzky–Golay
differentiation of the samples); the limit cycle estimated as a Fourier
series of the phase that :class:`geogait.phase.phaser.Phaser` assigns to every
sample; and the isochrons (surfaces of constant phase): samples coloured by
estimated phase, each joined by a thin black line to the point of the
estimated cycle with the same phase. For this oscillator (no amplitude–phase
coupling) the true asymptotic phase is ``arg z`` and the isochrons are
radial lines; the JSON records how well the estimate matches both.

Figures in the JSON: ``phase_rms_error_rad`` (circular RMS of estimated minus
true phase after removing one constant offset, ``phase_offset_rad``, in
radians), ``isochron_max_abs_slope_rad_per_unit_radius`` (largest slope of the
polar angle of the samples against their radius within 12 narrow bands of
estimated phase: 0 for exactly radial isochrons), ``cycles_seen``, the
estimated and true period, the noise level ``sigma`` and the sizes.
"""

from __future__ import annotations

import time

import numpy as np

from geogait.phase.fourier import FourierSeries
from geogait.phase.phaser import Phaser
from geogait.data.trajectory import differentiate
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, write_outputs

NAME = "fig2_2"

#: size -> (trajectories, cycles per trajectory)
SIZES = {"quick": (3, 30), "full": (6, 60)}
SIGMA = 0.1              # system-noise level (state units / sqrt(time))
OMEGA = 2 * np.pi        # angular frequency on the cycle: period 1 time unit
SAMPLES_PER_CYCLE = 100
SUBSTEPS = 10            # Euler–Maruyama steps per sample
N_ISOCHRONS = 12


def simulate_hopf(n_trajectories: int, cycles: float, rng: np.random.Generator, *,
                  sigma: float = SIGMA, omega: float = OMEGA, shear: float = 0.0,
                  samples_per_cycle: int = SAMPLES_PER_CYCLE, substeps: int = SUBSTEPS,
                  z0=None) -> tuple[np.ndarray, np.ndarray]:
    """Euler–Maruyama sample paths of a (possibly non-uniform) Hopf oscillator.

    Integrates ``dz = (z (1 - |z|^2) + i (omega + shear sin(arg z)) z) dt +
    sigma (dW_1 + i dW_2)`` with ``substeps`` steps per sample, each a
    rotation by the angular drift (exact for ``shear = 0``) followed by an
    Euler–Maruyama step of the radial drift and the noise. The split keeps the
    noise-free cycle at radius 1 and the rotation independent of the radius
    (plain Euler–Maruyama would inflate the cycle by ``omega^2 dt / 4``,
    about 1 %, and couple rotation speed to radius). ``shear = 0``
    is the Hopf normal form; ``0 < |shear| < omega`` makes the phase velocity
    depend on the angle while keeping the isochrons radial (the angle's
    dynamics do not involve the radius), see :func:`hopf_true_phase`.
    Initial states ``z0`` (n,) default to radii uniform in [0.2, 1.8] and
    uniform angles. Returns sample times (T,) and states ``z`` (T, n)
    (complex), ``T = round(cycles * samples_per_cycle) + 1``.

    Parameters
    ----------
    n_trajectories : int
        Number of independent sample paths ``n``.
    cycles : float
        Length of each path in cycles of the noise-free oscillation (periods ``2 pi / omega``).
    rng : numpy.random.Generator
        Draws the initial states (when ``z0`` is None) and the noise increments.
    sigma : float, default ``SIGMA`` (0.1)
        System-noise level, in state units per square root of time.
    omega : float, default ``OMEGA`` (``2 pi``)
        Angular frequency on the cycle, rad per unit time (the default gives a period of 1).
    shear : float, default 0.0
        Angle-dependent part of the phase velocity, rad per unit time; ``|shear| < omega``.
    samples_per_cycle : int, default ``SAMPLES_PER_CYCLE`` (100)
        Samples per noise-free period; the sample interval is ``2 pi / omega / samples_per_cycle``.
    substeps : int, default ``SUBSTEPS`` (10)
        Integration steps per sample interval.
    z0 : array_like of complex, shape (n,), optional
        Initial states; None draws them as described above.

    Returns
    -------
    t : numpy.ndarray, shape (T,)
        Sample times, in the time unit of ``omega``, starting at 0.
    z : numpy.ndarray of complex, shape (T, n)
        The states at the sample times.

    Raises
    ------
    TypeError
        If ``rng`` is not a ``numpy.random.Generator``.
    ValueError
        If ``|shear| >= omega`` (no oscillation).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError("simulate_hopf: rng must be a numpy.random.Generator")
    if not abs(shear) < omega:
        raise ValueError(f"simulate_hopf: need |shear| < omega for an oscillation, got {shear!r}")
    dt_sample = 2 * np.pi / omega / samples_per_cycle
    dt = dt_sample / substeps
    n_samples = int(round(cycles * samples_per_cycle)) + 1
    if z0 is None:
        z = rng.uniform(0.2, 1.8, n_trajectories) * np.exp(1j * rng.uniform(0, 2 * np.pi, n_trajectories))
    else:
        z = np.asarray(z0, dtype=complex).reshape(n_trajectories)
    out = np.empty((n_samples, n_trajectories), dtype=complex)
    out[0] = z
    kick = sigma * np.sqrt(dt)
    rotation = np.exp(1j * omega * dt)
    for k in range(1, n_samples):  # an SDE is sequential in time; trajectories are vectorised
        dW = rng.standard_normal((substeps, 2, n_trajectories))
        for j in range(substeps):
            if shear:
                z = z * np.exp(1j * (omega + shear * z.imag / np.abs(z)) * dt)
            else:
                z = z * rotation
            z = z + z * (1.0 - (z.real**2 + z.imag**2)) * dt + kick * (dW[j, 0] + 1j * dW[j, 1])
        out[k] = z
    return dt_sample * np.arange(n_samples), out


def hopf_true_phase(z, *, omega: float = OMEGA, shear: float = 0.0) -> np.ndarray:
    """True asymptotic phase (unwrapped along axis 0) of states ``z`` of :func:`simulate_hopf`.

    The angle obeys ``d(arg z)/dt = omega + shear sin(arg z)`` whatever the
    radius, so the asymptotic phase is a function of ``arg z`` alone (radial
    isochrons): ``phi(a) = w_eff * int_0^a da' / (omega + shear sin a')`` with
    ``w_eff`` such that one turn of ``a`` is one turn of ``phi``. For
    ``shear = 0`` it is ``arg z`` itself.

    Parameters
    ----------
    z : array_like of complex, shape (T, ...)
        States of :func:`simulate_hopf`, time along axis 0.
    omega : float, default ``OMEGA`` (``2 pi``)
        Angular frequency the states were simulated with, rad per unit time.
    shear : float, default 0.0
        The simulation's ``shear``, rad per unit time.

    Returns
    -------
    numpy.ndarray, shape of ``z``
        The asymptotic phase in radians, unwrapped along axis 0.
    """
    angle = np.unwrap(np.angle(np.asarray(z)), axis=0)
    if shear == 0:
        return angle
    grid = np.linspace(0.0, 2 * np.pi, 4097)
    rate = 1.0 / (omega + shear * np.sin(grid))
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(grid))])
    cum *= 2 * np.pi / cum[-1]
    turns = np.floor(angle / (2 * np.pi))
    return 2 * np.pi * turns + np.interp(angle - 2 * np.pi * turns, grid, cum)


def circular_rms(estimate, truth) -> tuple[float, float]:
    """Circular RMS of ``estimate - truth - offset`` and the offset (circular mean difference).

    Both may be arrays or lists of arrays (pooled); radians.

    Parameters
    ----------
    estimate : array_like or list of array_like
        Estimated phases, radians.
    truth : array_like or list of array_like
        True phases, radians, as many samples as ``estimate`` in the same order.

    Returns
    -------
    rms : float
        Circular RMS error after removing the offset, radians.
    offset : float
        The circular mean of ``estimate - truth``, radians in ``[-pi, pi]``.
    """
    est = np.concatenate([np.ravel(e) for e in (estimate if isinstance(estimate, list) else [estimate])])
    tru = np.concatenate([np.ravel(t) for t in (truth if isinstance(truth, list) else [truth])])
    diff = est - tru
    offset = float(np.angle(np.mean(np.exp(1j * diff))))
    err = np.angle(np.exp(1j * (diff - offset)))
    return float(np.sqrt(np.mean(err**2))), offset


def isochron_lines(z: np.ndarray, phase: np.ndarray, n: int = N_ISOCHRONS, width: float = 0.05):
    """Estimated isochrons: straight lines (in polar form) through samples of equal estimated phase.

    For each of ``n`` equally spaced phases, the samples ``z`` (N,) (complex)
    whose estimated ``phase`` (N,) lies within ``width`` rad of it are fitted
    by ``arg z = a0 + slope * |z|``. Returns a list of dicts with the phase,
    ``a0``, ``slope`` (rad per unit radius; 0 = radial) and the radius range,
    for the phases with at least 10 samples spanning at least 0.2 in radius.

    Parameters
    ----------
    z : numpy.ndarray of complex, shape (N,)
        Oscillator states.
    phase : numpy.ndarray, shape (N,)
        Estimated phase of each state, radians (wrapped here to ``[0, 2 pi)``).
    n : int, default ``N_ISOCHRONS`` (12)
        Number of equally spaced phases to fit an isochron at.
    width : float, default 0.05
        Half-width, radians, of the band of phase around each of them.

    Returns
    -------
    list of dict
        One per fitted phase: ``phase`` (rad), ``a0`` (rad), ``slope`` (rad per unit radius), ``r_min``
        and ``r_max`` (the radius range of its samples).
    """
    lines = []
    wrapped = np.mod(phase, 2 * np.pi)
    for centre in 2 * np.pi * np.arange(n) / n:
        sel = np.abs(np.angle(np.exp(1j * (wrapped - centre)))) < width
        if sel.sum() < 10:
            continue
        r = np.abs(z[sel])
        ref = np.angle(np.mean(z[sel]))
        a = ref + np.angle(z[sel] * np.exp(-1j * ref))
        if np.ptp(r) < 0.2:
            continue
        slope, a0 = np.polyfit(r, a, 1)
        lines.append({"phase": float(centre), "a0": float(a0), "slope": float(slope),
                      "r_min": float(r.min()), "r_max": float(r.max())})
    return lines


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Reproduce Fig. 2.2; write ``fig2_2.png`` and ``fig2_2.json`` into ``out_dir``.

    ``quick``: 3 trajectories of 30 cycles (about a second); ``full``: 6
    trajectories of 60 cycles. ``jobs`` and ``backend`` are accepted for the
    common experiment signature (the run is a single small simulation).

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig2_2.png`` and ``fig2_2.json``; created if missing.
    seed : int, default 0
        Seed of ``numpy.random.default_rng``, which draws the initial states and the noise of
        every trajectory.
    jobs : int, default 1
        Accepted for the common experiment signature; not used (the run is a single small simulation).
    backend : str or None, default None
        Accepted for the common experiment signature; not used (the run is a single small simulation).

    Returns
    -------
    dict
        The figures written to ``fig2_2.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``.
    """
    started = time.perf_counter()
    check_size(size)
    n_traj, cycles = SIZES[size]
    rng = np.random.default_rng(seed)
    t, Z = simulate_hopf(n_traj, cycles, rng)
    trials = [np.column_stack([Z[:, i].real, Z[:, i].imag]) for i in range(n_traj)]

    phaser = Phaser().fit(trials)
    phases = phaser.phase(trials)
    truth = [hopf_true_phase(Z[:, i]) for i in range(n_traj)]
    rms, offset = circular_rms(phases, truth)

    # estimated limit cycle as a function of phase (Fourier fit of the samples)
    all_phase = np.concatenate(phases)
    all_xy = np.concatenate(trials)
    cycle = FourierSeries.fit(all_phase, all_xy, order=5)
    velocities = [differentiate(t, tr, "savgol", window=11, polyorder=3) for tr in trials]
    z_all = np.concatenate([Z[:, i] for i in range(n_traj)])
    isochrons = isochron_lines(z_all, all_phase)
    slopes = np.array([line["slope"] for line in isochrons])
    period_est = float(phaser.samples_per_cycle * (t[1] - t[0]))

    figures = {
        "seed": seed, "size": size, "n_trajectories": n_traj, "cycles_per_trajectory": cycles,
        "samples_per_cycle": SAMPLES_PER_CYCLE, "euler_maruyama_substeps": SUBSTEPS,
        "sigma": SIGMA, "omega_rad_per_s": OMEGA,
        "phase_rms_error_rad": rms, "phase_offset_rad": offset,
        "cycles_seen": phaser.cycles_seen, "period_estimated_s": period_est, "period_true_s": 2 * np.pi / OMEGA,
        "isochron_slopes_rad_per_unit_radius": slopes,
        "isochron_max_abs_slope_rad_per_unit_radius": float(np.max(np.abs(slopes))) if slopes.size else None,
        "isochron_rms_slope_rad_per_unit_radius": float(np.sqrt(np.mean(slopes**2))) if slopes.size else None,
        "phaser": repr(phaser),
    }
    fig = _plot(t, trials, velocities, phases, truth, offset, cycle, isochrons, rms)
    return write_outputs(NAME, figures, fig, out_dir, started=started)


def _plot(t, trials, velocities, phases, truth, offset, cycle, isochrons, rms):
    import matplotlib.colors as mcolors

    fig, axs = new_figure(2, 3, figsize=(15, 9.5))
    ax = axs.ravel()
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    n_traj = len(trials)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
    lim = 1.05 * max(np.abs(tr).max() for tr in trials)

    # (a) state space
    for i in range(n_traj):
        ax[0].plot(trials[i][:, 0], trials[i][:, 1], lw=0.4, color=colors[i % 6], alpha=0.8)
        ax[0].plot(*trials[i][0], "o", color=colors[i % 6], ms=7, mec="k", label=f"trajectory {i + 1} start")
    ax[0].plot(circle.real, circle.imag, "k--", lw=1, label="noise-free cycle")
    ax[0].set(title="(a) trajectories converge to the cycle", xlabel="x", ylabel="y", aspect="equal",
              xlim=(-lim, lim), ylim=(-lim, lim))
    ax[0].legend(loc="upper right", fontsize=7, framealpha=0.6)

    # (b) time series (first 5 cycles; x solid, y dotted)
    show = t <= 5.0
    for i in range(n_traj):
        ax[1].plot(t[show], trials[i][show, 0], color=colors[i % 6], lw=1.2)
        ax[1].plot(t[show], trials[i][show, 1], color=colors[i % 6], lw=1.2, ls=":")
    ax[1].set(title="(b) time series (x solid, y dotted; first 5 s)", xlabel="time (s)", ylabel="x, y")

    # (c) vector-field samples
    for i in range(n_traj):
        step = 5
        ax[2].quiver(trials[i][::step, 0], trials[i][::step, 1], velocities[i][::step, 0],
                     velocities[i][::step, 1], color=colors[i % 6], angles="xy", scale_units="xy",
                     scale=30, width=0.0025, alpha=0.7)
    ax[2].set(title="(c) vector-field samples (Savitzky–Golay d/dt)", xlabel="x", ylabel="y",
              aspect="equal", xlim=(-lim, lim), ylim=(-lim, lim))

    # (d) estimated limit cycle vs phase
    grid = np.linspace(0, 2 * np.pi, 300)
    wrapped = [np.mod(p, 2 * np.pi) for p in phases]
    for i in range(n_traj):
        ax[3].plot(wrapped[i][::2], trials[i][::2, 0], ".", ms=1.5, color="tab:blue", alpha=0.25)
        ax[3].plot(wrapped[i][::2], trials[i][::2, 1], ".", ms=1.5, color="tab:red", alpha=0.25)
    fit = cycle(grid)
    ax[3].plot(grid, fit[:, 0], color="navy", lw=2.2, label="x(phase), Fourier fit")
    ax[3].plot(grid, fit[:, 1], color="darkred", lw=2.2, label="y(phase), Fourier fit")
    ax[3].set(title="(d) limit cycle as a function of estimated phase", xlabel="estimated phase (rad)",
              ylabel="x, y (dots: samples)", xlim=(0, 2 * np.pi))
    ax[3].legend(loc="lower left", fontsize=8)

    # (e) the phase map: each sample joined to the cycle point of equal phase
    xy = np.concatenate(trials)
    ph = np.concatenate(wrapped)
    off_cycle = np.abs(np.hypot(xy[:, 0], xy[:, 1]) - 1.0) + 0.02  # favour samples away from the cycle
    pick = np.random.default_rng(1).choice(xy.shape[0], size=min(500, xy.shape[0]), replace=False,
                                           p=off_cycle / off_cycle.sum())
    on_cycle = cycle(ph[pick])
    segments = np.stack([xy[pick], on_cycle], axis=1)
    from matplotlib.collections import LineCollection

    ax[4].add_collection(LineCollection(segments, colors="k", linewidths=0.5, alpha=0.7))
    norm = mcolors.Normalize(0, 2 * np.pi)
    sc = ax[4].scatter(xy[pick, 0], xy[pick, 1], c=ph[pick], s=8, cmap="twilight", norm=norm, zorder=3)
    curve = cycle(grid)
    ax[4].plot(curve[:, 0], curve[:, 1], color="0.3", lw=1.5)
    ax[4].set(title="(e) phase map: sample -> cycle point of equal phase", xlabel="x", ylabel="y",
              aspect="equal", xlim=(-lim, lim), ylim=(-lim, lim))
    fig.colorbar(sc, ax=ax[4], label="estimated phase (rad)", fraction=0.046)

    # (f) isochrons: samples coloured by phase and the fitted lines of 12 phases
    ax[5].scatter(xy[::3, 0], xy[::3, 1], c=ph[::3], s=1.5, cmap="twilight", norm=norm)
    for line in isochrons:
        r = np.linspace(line["r_min"], line["r_max"], 20)
        a = line["a0"] + line["slope"] * r
        ax[5].plot(r * np.cos(a), r * np.sin(a), "k-", lw=1.3)
    ax[5].plot(curve[:, 0], curve[:, 1], color="0.3", lw=1)
    slopes = np.array([line["slope"] for line in isochrons])
    ax[5].set(title=f"(f) isochrons of {len(isochrons)} estimated phases\n"
                    f"(RMS tilt {np.sqrt(np.mean(slopes**2)):.3f} rad per unit radius; 0 = radial)",
              xlabel="x", ylabel="y", aspect="equal", xlim=(-lim, lim), ylim=(-lim, lim))
    ax[5].plot(0, 0, "k+", ms=10)

    fig.suptitle("Fig. 2.2: data-driven Floquet analysis of a Hopf oscillator with system noise "
                 f"({n_traj} trajectories, sigma = {SIGMA}); Phaser phase error {rms:.3f} rad RMS")
    fig.tight_layout()
    return fig
