"""Reports a person would rather look at than read: one PNG per optimisation run or fitted model.

:func:`optimization_report` shows, per iteration, the gait in shape space
(the two joints themselves for a 2-joint robot, otherwise the first two
principal components of the final gait), the body path the run's trials
add up to (each iteration's measured mean net motion per cycle, repeated
for its cycles and composed on the group), and the objective against the
cycles of robot data used. For a gait library each gait gets its own
colour: its start (thin) and final (thick) stroke, and the body path of its
final net motion repeated for a few cycles. :func:`model_report` shows a fitted model's
prediction of a held-out trial's body velocity against the measurement,
and Gamma per component (eq. 4.32: 1 is perfect, 0 is no better than the
phase average).
"""

from __future__ import annotations

import numpy as np

from geogait.lie.groups import SE2, get_group
from geogait.viz.plotting import new_figure, save_figure
from geogait.optimize.predict import model_phases

#: Cycles of each library gait's final net motion drawn in the body-path panel.
LIBRARY_PATH_CYCLES = 6

__all__ = ["shape_projection", "body_path", "run_summary", "optimization_report", "model_report", "validation_report"]


def shape_projection(gaits: np.ndarray, reference: np.ndarray | None = None):
    """Project sampled gaits (k, N, n) on 2 axes: the joints if n <= 2, else principal components.

    The components are those of ``reference`` (N, n) (default the last gait),
    centred on its mean. Returns ``(coords (k, N, 2), labels, explained)``
    with ``explained`` the fraction of the reference's variance on the axes.

    Parameters
    ----------
    gaits : array_like, shape (k, N, n)
        ``k`` gaits, each sampled at ``N`` phases (shapes in radians).
    reference : array_like, shape (N, n), optional
        The gait whose principal components give the axes (default ``gaits[-1]``); unused for n <= 2.

    Returns
    -------
    coords : ndarray, shape (k, N, 2)
        The projected gaits (radians; for n = 1 the second coordinate is 0).
    labels : tuple of str
        The two axis labels.
    explained : float
        Fraction of the reference's variance on the two axes (1 for n <= 2).
    """
    gaits = np.asarray(gaits, dtype=float)
    n = gaits.shape[-1]
    if n == 1:
        return np.stack([gaits[..., 0], np.zeros_like(gaits[..., 0])], -1), ("r1 (rad)", ""), 1.0
    if n == 2:
        return gaits, ("r1 (rad)", "r2 (rad)"), 1.0
    ref = gaits[-1] if reference is None else np.asarray(reference, dtype=float)
    mean = ref.mean(axis=0)
    _, sv, vt = np.linalg.svd(ref - mean, full_matrices=False)
    explained = float((sv[:2] ** 2).sum() / max((sv ** 2).sum(), 1e-300))
    return (gaits - mean) @ vt[:2].T, ("PC 1 (rad)", "PC 2 (rad)"), explained


def body_path(net_per_cycle: np.ndarray, cycles_per_trial, group=SE2) -> np.ndarray:
    """World poses (M+1, *pose) after each whole cycle of consecutive trials, from the identity.

    ``net_per_cycle`` (k, *pose) is each trial's mean net motion per cycle and
    ``cycles_per_trial`` (k,) how many cycles it ran (rounded down).

    Parameters
    ----------
    net_per_cycle : array_like, shape (k, *pose_shape)
        Each trial's mean net motion per cycle, a pose in the frame at the cycle's start
        (SE(2): ``(x, y, theta)``, body lengths and radians).
    cycles_per_trial : float or array_like, shape (k,)
        Cycles each trial ran; rounded down, broadcast over the trials.
    group : LieGroup, str or dict, optional
        The group of the poses (default SE(2)).

    Returns
    -------
    ndarray, shape (M + 1, *pose_shape)
        The identity, then the pose after each of the ``M`` whole cycles.
    """
    group = get_group(group)
    net = np.asarray(net_per_cycle, dtype=float).reshape((-1,) + group.pose_shape)
    counts = np.floor(np.broadcast_to(np.asarray(cycles_per_trial, dtype=float), (len(net),))).astype(int)
    steps = np.repeat(net, counts, axis=0)  # poses: cycle k's net motion in its start frame
    start = group.identity((1,))
    if steps.size == 0:
        return start
    return np.concatenate([start, group.cumprod(steps)])


def _plane(g, group) -> np.ndarray:
    """The x, y translation of poses (..., *pose) for plotting (y = 0 on R^1)."""
    xy = group.translation(np.asarray(g, dtype=float))
    if xy.shape[-1] == 1:
        return np.stack([xy[..., 0], np.zeros_like(xy[..., 0])], -1)
    return xy[..., :2]


def run_summary(system, parametrization, objective, result) -> dict:
    """Figures of an optimisation run on a simulated system: measured, predicted and true values per iterate.

    The true (noiseless) net motion, efficiency and objective of every
    iterate come from the simulator's exact cycle reconstruction.

    Parameters
    ----------
    system : StokesianSystem
        The simulated swimmer the run optimised, for the true motion of each iterate.
    parametrization : GaitParametrization
        Maps the run's parameters to shapes (its ``shapes(params, phases)``).
    objective : callable
        ``objective(net, length)``: the objective of net motions (k, 3) per cycle and metric
        lengths (k,), as the run used it.
    result : OptimizationResult
        The run (:class:`~geogait.optimize.optimizer.OptimizationResult`).

    Returns
    -------
    dict
        Plain lists and numbers (JSON-ready): ``iterations``, ``cycles_used``,
        ``measured_objective``, ``predicted_objective``, ``true_efficiency``, ``true_objective``,
        ``true_net_per_cycle``, ``step_size``; with the run's incumbents also the recommended
        and best gaits' true efficiency, the best iteration and the rejected trials.
    """
    from geogait.systems import cycle_motion

    motion = cycle_motion(system, parametrization.shapes(result.params, model_phases(256)))
    extra = {}
    if getattr(result, "incumbents", None) is not None:  # the gait recommended after each trial, and the best
        rec = cycle_motion(system, parametrization.shapes(np.asarray(result.incumbents), model_phases(256)))
        best = cycle_motion(system, parametrization.shapes(np.asarray(result.x)[None], model_phases(256)))
        extra = {"true_efficiency_recommended": rec.efficiency.tolist(),
                 "best_iteration": result.best_iteration, "best_measured_objective": float(result.best_objective),
                 "best_measured_se": float(result.best_se), "best_true_efficiency": float(best.efficiency[0]),
                 "best_true_net_per_cycle": best.net[0].tolist(),
                 "rejected_trials": [i for i, r in enumerate(result.records) if not r.get("accepted", True)]}
    return {**extra, "iterations": int(result.nit), "cycles_used": float(result.cycles_used[-1]),
            "measured_objective": result.measured_objective.tolist(),
            "predicted_objective": result.predicted_objective.tolist(),
            "true_efficiency": motion.efficiency.tolist(),
            "true_objective": np.asarray(objective(motion.net, motion.length)).tolist(),
            "true_net_per_cycle": motion.net.tolist(), "step_size": result.step_size.tolist()}


def optimization_report(result, parametrization, path, *, title: str = "gait optimisation",
                        true_objective=None, true_label: str = "true efficiency (noiseless)", group=SE2) -> str:
    """Write a 2 x 2 PNG of an optimisation run (one gait or a library); return its path.

    ``result`` is a :class:`~geogait.optimize.optimizer.OptimizationResult` (its
    ``params``, ``records``, ``measured_objective``, ``predicted_objective``,
    ``cycles_used``); ``true_objective`` optionally the true value of each
    iterate (k+1,), e.g. on the noiseless simulator; ``group`` that of the
    net motions.

    Parameters
    ----------
    result : OptimizationResult
        The run.
    parametrization : GaitParametrization
        Maps the run's parameters to shapes (its ``shapes(params, phases)``).
    path : str or path-like
        The PNG to write (replaced atomically).
    title : str, optional, keyword-only
        The figure's title (default ``"gait optimisation"``).
    true_objective : array_like, shape (k + 1,), optional, keyword-only
        The true value of each iterate, drawn on a second axis (default None: not drawn).
    true_label : str, optional, keyword-only
        Label of that curve and axis (default ``"true efficiency (noiseless)"``).
    group : LieGroup, str or dict, optional, keyword-only
        The group of the measured net motions (default SE(2)).

    Returns
    -------
    str
        ``path``.
    """
    params = np.asarray(result.params)
    records = result.records
    group = get_group(group)
    library = params.ndim == 3  # (iterations + 1, K, P)
    fig, axes = new_figure(2, 2, figsize=(12, 9))
    colors = _gaits_panel(axes[0, 0], params, parametrization, library)
    _body_path_panel(axes[0, 1], records, colors, library, group)
    _objective_panel(axes[1, 0], result, true_objective, true_label)
    _step_panel(axes[1, 1], result, records, colors, library)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def _gaits_panel(ax, params, parametrization, library: bool):
    """Top left of an optimisation report: the gaits in the shape projection; returns their colours."""
    from matplotlib import colormaps

    phi = model_phases(200)
    if library:
        K = params.shape[1]
        gaits = parametrization.shapes(params[[0, -1]], phi)  # (2, K, N, n)
        coords, labels, explained = shape_projection(gaits.reshape((-1,) + gaits.shape[2:]))
        coords = coords.reshape(gaits.shape[:3] + (2,))
        colors = colormaps["tab10"](np.arange(K) % 10)
        for k in range(K):
            for j, lw in ((0, 0.8), (1, 2.5)):
                xy = coords[j, k]
                ax.plot(np.append(xy[:, 0], xy[0, 0]), np.append(xy[:, 1], xy[0, 1]), color=colors[k], lw=lw,
                        label=f"gait {k + 1}" if j else None)
        ax.legend(fontsize=8)
        title_gaits = "each gait's start (thin) and final (thick) stroke"
    else:
        gaits = parametrization.shapes(params, phi)
        coords, labels, explained = shape_projection(gaits)
        colors = colormaps["viridis"](np.linspace(0, 1, len(params)))
        for k, (xy, c) in enumerate(zip(coords, colors)):
            ax.plot(np.append(xy[:, 0], xy[0, 0]), np.append(xy[:, 1], xy[0, 1]), color=c,
                    lw=2.5 if k in (0, len(params) - 1) else 0.8)
        title_gaits = "gait per iteration, start dark to end yellow"
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_aspect("equal", adjustable="datalim")
    sub = "" if explained == 1.0 else f" ({100 * explained:.0f} % of the final gait's variance)"
    ax.set_title(f"{title_gaits}{sub}", fontsize=10)
    return colors


def _body_path_panel(ax, records, colors, library: bool, group) -> None:
    """Top right of an optimisation report: the body paths of the measured net motions."""
    if library and records:
        final = np.asarray(records[-1]["measured_net"], dtype=float)  # (K, *pose)
        for k in range(len(final)):
            g = _plane(body_path(final[k][None], LIBRARY_PATH_CYCLES, group), group)
            ax.plot(g[:, 0], g[:, 1], "o-", color=colors[k], lw=1.5, ms=3, label=f"gait {k + 1}")
        ax.set_title(f"each gait's last measured net motion, {LIBRARY_PATH_CYCLES} cycles", fontsize=10)
    else:
        nets = np.array([r["measured_net"] for r in records]).reshape((-1,) + group.pose_shape)
        cyc = np.array([r["cycles"] for r in records])
        g = _plane(body_path(nets, cyc, group), group)
        owner = np.repeat(np.arange(len(records)), np.floor(cyc).astype(int))
        for k in range(len(records)):
            idx = np.flatnonzero(owner == k)
            if idx.size:
                seg = g[np.r_[idx, idx[-1] + 1]]
                ax.plot(seg[:, 0], seg[:, 1], color=colors[k], lw=1.5)
        ax.set_title("body path of all trials (measured net motion per cycle)", fontsize=10)
    ax.plot(0.0, 0.0, "ko", ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (body lengths)")
    ax.set_ylabel("y (body lengths)")


def _objective_panel(ax, result, true_objective, true_label: str) -> None:
    """Bottom left of an optimisation report: measured, predicted (and true) objective against cycles used."""
    used = np.asarray(result.cycles_used)
    ax.plot(used, result.measured_objective, "o-", label="measured on the trial", color="tab:blue")
    ax.plot(used, result.predicted_objective, "s--", label="predicted by its model", color="tab:orange", ms=4)
    ax.set_xlabel("cycles of robot data used")
    ax.set_ylabel("objective")
    if true_objective is not None:
        tv = np.asarray(true_objective, dtype=float)
        ax2 = ax.twinx()
        ax2.plot(np.concatenate([[0.0], used])[: tv.size], tv, "k.-", label=true_label)
        ax2.set_ylabel(true_label)
        ax2.legend(loc="lower right", fontsize=8)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("objective against cycles used", fontsize=10)


def _step_panel(ax, result, records, colors, library: bool) -> None:
    """Bottom right of an optimisation report: step sizes and trust radius per iteration."""
    it = np.arange(1, len(records) + 1)
    steps = np.maximum(np.asarray(result.step_size, dtype=float).reshape(len(records), -1), 1e-12)
    for k in range(steps.shape[1]):
        ax.semilogy(it, steps[:, k], "o-", label="step size alpha" + (f", gait {k + 1}" if library else ""),
                    color=colors[k] if library else None)
    ax.semilogy(it, [r["radius"] for r in records], "s--", label="trust radius (fraction of threshold)")
    ax.set_xlabel("iteration")
    ax.legend(fontsize=8)
    ax.set_title("step search", fontsize=10)


def _gamma_panels(axes, comps, gamma, cost_gamma, what: str, header: str) -> None:
    """The right column of a model report: Gamma per component (and cost) as bars, then the numbers."""
    gam = list(gamma) + ([cost_gamma] if cost_gamma is not None else [])
    lab = (list(comps) + ["cost"])[: len(gam)]
    rows = axes.shape[0]
    ax = axes[0, 1]
    ax.bar(lab, gam, color=["tab:blue"] * len(comps) + ["tab:purple"])
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylim(min(0.0, min(gam) - 0.1), 1.05)
    ax.set_title(f"{what} (1 = perfect, 0 = phase average)", fontsize=9)
    for r in range(1, rows):
        axes[r, 1].axis("off")
    axes[min(1, rows - 1), 1].text(0.0, 0.9 if rows > 1 else 0.5,
                                   header + "\n" + "\n".join(f"Gamma {a}: {b:.3f}" for a, b in zip(lab, gam)),
                                   va="top", fontsize=8, family="monospace",
                                   transform=axes[min(1, rows - 1), 1].transAxes)


def model_report(fitted, trajectory, scores, path, *, title: str = "fitted model", cycles_shown: float = 4) -> str:
    """Write a PNG of a model's prediction of ``trajectory`` against its measurement; return its path.

    ``scores`` is :func:`~geogait.models.fitting.score_models` of ``fitted`` on
    ``trajectory``.

    Parameters
    ----------
    fitted : FittedModels
        The fitted model (:func:`~geogait.models.fitting.fit_models`).
    trajectory : Trajectory
        The (held-out) trial it predicts.
    scores : Score
        :func:`~geogait.models.fitting.score_models` of ``fitted`` on ``trajectory`` (read by key:
        ``scores["phase"]``, ``scores["gamma_abs"]`` and, if present, ``"cost_gamma_abs"``).
    path : str or path-like
        The PNG to write (replaced atomically).
    title : str, optional, keyword-only
        The figure's title (default ``"fitted model"``).
    cycles_shown : float, optional, keyword-only
        Cycles of the gait's period drawn from the trial's start (default 4).

    Returns
    -------
    str
        ``path``.
    """
    xi_pred, cost_pred = fitted.predict(trajectory)
    xi = trajectory.body_velocity
    base = fitted.velocity_baseline.predict(scores["phase"])
    t = trajectory.t
    show = t <= t[0] + cycles_shown * fitted.gait.period
    group = fitted.group
    comps = list(group.velocity_names)
    names = [f"{c} ({'rad/s' if group.rotation_mask[i] else 'body lengths/s'})" for i, c in enumerate(comps)]
    rows = len(comps) + (1 if cost_pred is not None and trajectory.cost_rate is not None else 0)
    fig, axes = new_figure(rows, 2, figsize=(13, 2.4 * rows + 1), gridspec_kw={"width_ratios": [3, 1]},
                           squeeze=False)
    for i in range(len(comps)):
        ax = axes[i, 0]
        ax.plot(t[show], xi[show, i], color="0.75", lw=3.5, label="measured")
        ax.plot(t[show], base[show, i], color="tab:green", lw=1, ls=":", label="phase average")
        ax.plot(t[show], xi_pred[show, i], color="tab:red", lw=1.0, label="model")
        ax.set_ylabel(names[i])
        if i == 0:
            ax.legend(fontsize=8, ncol=3, loc="upper right")
    if rows > len(comps):
        ax = axes[rows - 1, 0]
        ax.plot(t[show], trajectory.cost_rate[show], color="0.75", lw=3.5, label="measured")
        ax.plot(t[show], cost_pred[show], color="tab:red", lw=1.2, label="model")
        ax.set_ylabel("cost rate")
    axes[rows - 1, 0].set_xlabel("t (s)")
    _gamma_panels(axes, comps, scores["gamma_abs"], scores.get("cost_gamma_abs"), "Gamma",
                  f"period {fitted.gait.period:.4g} s\n{len(t)} samples held out")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def validation_report(validation, path, *, title: str = "fitted model", cycles_shown: float = 4) -> str:
    """PNG of held-out predictions (:func:`geogait.models.validation.validate`) against the measurement; return its path.

    Left: the measured body velocity, the held-out model prediction and the
    phase average over the first ``cycles_shown`` cycles that were scored
    (gaps between bouts and filled-in samples are breaks in the lines);
    right: Gamma per component.

    Parameters
    ----------
    validation : Validation
        The result of :func:`geogait.models.validation.validate`.
    path : str or path-like
        The PNG to write (replaced atomically).
    title : str, optional, keyword-only
        The figure's title (default ``"fitted model"``).
    cycles_shown : float, optional, keyword-only
        Cycles of the gait's period drawn from the first scored sample (default 4).

    Returns
    -------
    str
        ``path``.
    """
    v = validation
    fitted = v.fitted
    comps = list(fitted.group.velocity_names)
    names = [f"{c} ({'rad/s' if fitted.group.rotation_mask[i] else 'body lengths/s'})" for i, c in enumerate(comps)]
    t = np.asarray(v.t, dtype=float).copy()  # files that each start at t = 0 follow one another on the axis
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        step = float(np.median(np.diff(t)[np.diff(t) > 0]))
        shift = np.zeros_like(t)
        shift[back + 1] = t[back] - t[back + 1] + step
        t = t + np.cumsum(shift)
    first = int(np.flatnonzero(v.scored)[0])
    show = np.flatnonzero(v.scored & (t >= t[first]) & (t <= t[first] + cycles_shown * fitted.gait.period))
    rows = len(comps)
    fig, axes = new_figure(rows, 2, figsize=(13, 2.4 * rows + 1), gridspec_kw={"width_ratios": [3, 1]}, squeeze=False)

    dt = np.diff(t[show])
    breaks = np.flatnonzero((np.diff(show) > 1) | (dt > 1.5 * np.median(dt))) + 1 if show.size > 1 else []

    def broken(y):  # NaN where consecutive shown samples are not neighbours (a gap, a join, a flag)
        y = np.asarray(y, dtype=float).copy()
        y[breaks] = np.nan
        return y

    for i in range(rows):
        ax = axes[i, 0]
        ax.plot(t[show], broken(v.truth[show, i]), color="0.75", lw=3.5, label="measured")
        ax.plot(t[show], broken(v.baseline[show, i]), color="tab:green", lw=1, ls=":", label="phase average")
        ax.plot(t[show], broken(v.prediction[show, i]), color="tab:red", lw=1.0, label="model (held out)")
        ax.set_ylabel(names[i])
        if i == 0:
            ax.legend(fontsize=8, ncol=3, loc="upper right")
    axes[rows - 1, 0].set_xlabel("t (s)")
    _gamma_panels(axes, comps, v.gamma_abs, v.cost_gamma_abs, "held-out Gamma",
                  f"period {fitted.gait.period:.4g} s, {v.cycles:.1f} cycles\n{v.describe()}\n"
                  f"{int(v.scored.sum())} samples scored")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
