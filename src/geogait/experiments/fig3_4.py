"""Fig. 3.4: the motions the two unconventional swimmers reach in 1..5 gait cycles.

Each system has three hand-selected gaits (§3.4.2), so six letters: the
gaits and the gaits run backwards (their inverses). A word of ``l`` letters
moves the body by the product of its letters' net motions per cycle
(§3.5: the gaits share a base point, so cycles compose by group
multiplication). For each system we compute

* the exact net motion (x, y, theta) of each gait per cycle
  (:func:`~geogait.systems.cycle_motion`, midpoint chords);
* the end poses of all words of 1..k letters (``6 + 36 + ... + 6^k``);
* the coverage cost h_k (eq. 3.2, :func:`~geogait.coverage.coverage_cost`)
  against the 125 equally weighted goals of §3.6.1, for every k.

The two-slider swimmer (eq. 3.3, :class:`~geogait.systems.TwoSliderSwimmer`)
uses the three quarter-disc gaits of :mod:`.fig3_3` (radii
:data:`~geogait.experiments.fig3_3.RADII`, clockwise). As :mod:`.fig3_3`
reports, with eq. 3.3 as printed these gaits net no rotation (to rounding),
so every word of the two-slider is a pure translation: it reaches only
theta = 0 poses, all close to one line (the three gaits translate almost
along the same diagonal), and h_k cannot fall below the rotation part of
the goals' distances, ``mean |theta_i| / pi`` (0.6 for the §3.6.1 grid).

The three-branch swimmer (:class:`~geogait.systems.ThreeBranchSwimmer`)
uses eqs. 3.4–3.6,

    r_{mod(k,3)+1} = sin(phi),  r_{mod(k+1,3)+1} = 1 - cos(phi),  r_{mod(k+2,3)+1} = -1 + cos(phi),

k = 1, 2, 3, phi in [0, 2 pi). Gait k+1 is gait k with every branch's
angle handed on to the next branch, i.e. gait k seen from a body turned by
120 degrees; so the three nets share their rotation and translation length
and their translation directions are 120 degrees apart.

The figure: one panel per system with the (x, y) end points of all words,
coloured by length as in the thesis (1 black, 2 green, 3 blue, 4 magenta,
5 cyan; longer words drawn first, underneath), the six letters as arrows
from the origin, and an inset at the scale of the goal box (|x|, |y| <= 1);
a third panel with h_k of both systems.

``quick``: words of up to 4 letters, coarser gait sampling (every third
point of the two-slider's path, 128 phases for the three-branch);
``full``: up to 5 letters, every point / 2048 phases.
"""

from __future__ import annotations

import time

import numpy as np

from geogait.coverage import coverage_cost, grid_goals, library_letters, library_words
from geogait.lie.core import se2_compose
from geogait.systems import ThreeBranchSwimmer, TwoSliderSwimmer, cycle_motion
from geogait.experiments._common import DEFAULT_OUT, check_size, new_figure, write_outputs
from geogait.experiments.fig3_3 import RADII, quarter_disc_gait

NAME = "fig3_4"
SIZES = {
    "quick": {"k": 4, "two_slider_stride": 3, "three_branch_samples": 128},
    "full": {"k": 5, "two_slider_stride": 1, "three_branch_samples": 2048},
}
#: Colours of words of 1..5 letters (Fig. 3.4's caption).
LENGTH_COLORS = ("black", "green", "blue", "magenta", "cyan")
#: Poses closer than this (in x, y and theta) count as one when counting distinct poses.
DISTINCT_TOL = 1e-9
#: Letter names: the three gaits, then their inverses (the order of library_letters).
LETTER_NAMES = ("g1", "g2", "g3", "g1^-1", "g2^-1", "g3^-1")


# --- gaits -----------------------------------------------------------------------------------

def three_branch_gait(k: int, phi) -> np.ndarray:
    """Shapes (..., 3) of the three-branch gait gamma_k (eqs. 3.4–3.6, k = 1, 2, 3) at phases phi.

    Parameters
    ----------
    k : {1, 2, 3}
        Which of the three gaits.
    phi : array_like
        Phases, radians; one cycle is ``[0, 2 pi)``.

    Returns
    -------
    numpy.ndarray, shape ``phi.shape + (3,)``
        Joint angles, radians.

    Raises
    ------
    ValueError
        If ``k`` is not 1, 2 or 3.
    """
    if k not in (1, 2, 3):
        raise ValueError(f"three_branch_gait: k must be 1, 2 or 3, got {k!r}")
    phi = np.asarray(phi, dtype=float)
    r = np.zeros(phi.shape + (3,))
    # the thesis's 1-based r_{mod(k, 3) + 1} is the 0-based r[k % 3]
    r[..., k % 3] = np.sin(phi)
    r[..., (k + 1) % 3] = 1.0 - np.cos(phi)
    r[..., (k + 2) % 3] = -1.0 + np.cos(phi)
    return r


def three_branch_cycles(n_samples: int) -> list[np.ndarray]:
    """The three gaits sampled at ``n_samples`` phases on [0, 2 pi): a list of (N, 3) closed paths.

    Parameters
    ----------
    n_samples : int
        Phases per cycle, equally spaced from 0 (the closing point is not repeated).

    Returns
    -------
    list of numpy.ndarray
        Three closed paths of joint angles (N, 3), radians: gamma_1, gamma_2, gamma_3.
    """
    phi = 2 * np.pi * np.arange(int(n_samples)) / n_samples
    return [three_branch_gait(k, phi) for k in (1, 2, 3)]


def _keep_corners(path: np.ndarray, rho: float, stride: int) -> np.ndarray:
    """Every ``stride``-th point of a quarter-disc path, always keeping its two corners (on the axes at rho)."""
    if stride == 1:
        return path
    norm = np.hypot(path[:, 0], path[:, 1])
    corner = np.isclose(path.min(axis=1), 0.0, atol=1e-12) & np.isclose(norm, rho, atol=1e-12)
    keep = (np.arange(len(path)) % stride == 0) | corner
    return path[keep]


def two_slider_cycles(stride: int = 1) -> list[np.ndarray]:
    """The three clockwise quarter-disc gaits of :mod:`.fig3_3` (one per radius), subsampled by ``stride``.

    Parameters
    ----------
    stride : int, default 1
        Keep every ``stride``-th point (and always the two corners on the axes); 1 keeps them all.

    Returns
    -------
    list of numpy.ndarray
        Three closed paths of slider positions (N, 2), radii ``RADII`` (0.5, 1.0, 1.5).
    """
    return [_keep_corners(quarter_disc_gait(rho), rho, int(stride)) for rho in RADII]


def backwards(cycle) -> np.ndarray:
    """The closed path ``cycle`` (N, n) run backwards from the same base point: r_0, r_{N-1}, ..., r_1.

    (``cycle[::-1]`` would start at r_{N-1}, a different point of the loop, whose net motion is a
    conjugate of the inverse, not the inverse.)

    Parameters
    ----------
    cycle : array_like, shape (N, n)
        A closed path of shapes, its closing point not repeated.

    Returns
    -------
    numpy.ndarray, shape (N, n)
        The same points in reverse order after the base point.
    """
    cycle = np.asarray(cycle)
    return np.concatenate([cycle[:1], cycle[:0:-1]], axis=0)


def gait_nets(system, cycles) -> np.ndarray:
    """Exact net motions (K, 3) per cycle of the closed paths ``cycles``.

    Parameters
    ----------
    system : StokesianSystem
        The swimmer (e.g. :class:`~geogait.systems.TwoSliderSwimmer`).
    cycles : sequence of array_like
        Closed paths of shapes, (N, n) each, as :func:`geogait.geometry.cycle_motion` takes them.

    Returns
    -------
    numpy.ndarray, shape (K, 3)
        Net body-frame motion ``(x, y, theta)`` of one cycle of each path: the swimmer's length
        unit and radians.
    """
    return np.array([cycle_motion(system, c).net for c in cycles])


# --- words and coverage ----------------------------------------------------------------------

def word_lengths(n_letters: int, k: int) -> np.ndarray:
    """Length of each word in :func:`~geogait.coverage.library_words` order: 1 (x n), 2 (x n^2), ...

    Parameters
    ----------
    n_letters : int
        Number of letters ``n`` (twice the library's gaits: each gait and its inverse).
    k : int
        Longest word, in letters.

    Returns
    -------
    numpy.ndarray of int, shape (W,)
        The length of each word, ``W = n + n^2 + ... + n^k``.
    """
    return np.repeat(np.arange(1, k + 1), [n_letters ** l for l in range(1, k + 1)])


def distinct_pose_count(poses, tol: float = DISTINCT_TOL) -> int:
    """Number of distinct poses (x, y, theta) among ``poses`` (W, 3), up to ``tol`` (theta wrapped).

    Parameters
    ----------
    poses : array_like, shape (W, 3)
        Poses ``(x, y, theta)``: length units and radians.
    tol : float, default ``DISTINCT_TOL`` (1e-9)
        Poses whose coordinates round to the same multiple of ``tol`` count as one.

    Returns
    -------
    int
        The number of distinct poses.
    """
    p = np.asarray(poses, dtype=float).copy()
    p[:, 2] = (p[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return int(len(np.unique(np.round(p / tol).astype(np.int64), axis=0)))


def reachability(nets, k: int, goals) -> dict:
    """Words of 1..k letters of the library ``nets`` (K, 3) and their coverage of ``goals`` (a GoalSet).

    Returns the words (W, 3), their lengths, h_1..h_k, the number of words of each
    length and the number of distinct poses reached within 1..k letters.

    Parameters
    ----------
    nets : array_like, shape (K, 3)
        Net motions ``(x, y, theta)`` of the library's gaits (length units, radians).
    k : int
        Longest word, in letters.
    goals : GoalSet
        Goals and weights (e.g. :func:`geogait.coverage.grid_goals`).

    Returns
    -------
    dict
        ``words`` (W, 3), ``lengths`` (W,), ``h_k`` (k coverage costs ``h_1..h_k``),
        ``words_per_length`` and ``distinct_poses_within`` (k each).

    Raises
    ------
    RuntimeError
        If ``h_j`` grows with ``j`` (words of at most ``j`` letters include the shorter ones, so it cannot).
    """
    nets = np.asarray(nets, dtype=float)
    words = library_words(nets, k)
    lengths = word_lengths(2 * len(nets), k)
    h = [float(coverage_cost(words[lengths <= j], goals.goals, goals.weights)) for j in range(1, k + 1)]
    if np.any(np.diff(h) > 1e-12):  # words of <= j letters include those of <= j - 1
        raise RuntimeError(f"fig3_4: h_k increased with k: {h}")
    return {
        "words": words, "lengths": lengths, "h_k": h,
        "words_per_length": [int(np.sum(lengths == j)) for j in range(1, k + 1)],
        "distinct_poses_within": [distinct_pose_count(words[lengths <= j]) for j in range(1, k + 1)],
    }


# --- figure ----------------------------------------------------------------------------------

def _plot_reach(ax, title, reach, letters, goals):
    words, lengths = reach["words"], reach["lengths"]
    k = int(lengths.max())
    for j in range(k, 0, -1):  # longest first, so the short words stay on top
        sel = lengths == j
        ax.scatter(words[sel, 0], words[sel, 1], s=max(2.0, 14.0 / j), color=LENGTH_COLORS[j - 1],
                   lw=0, zorder=4 if j == 1 else 2, label=f"{j} step{'s' if j > 1 else ''} ({sel.sum()} words)")
    span = np.abs(words[:, :2]).max()
    for i, (x, y, th) in enumerate(letters):
        ax.annotate("", xy=(x, y), xytext=(0, 0), zorder=5,
                    arrowprops=dict(arrowstyle="-|>", color="black", lw=1.0, shrinkA=0, shrinkB=0,
                                    ls="-" if i < len(letters) // 2 else (0, (3, 2))))
        # name at the tip, pushed off to the left of the arrow (they may be collinear)
        n = np.array([-y, x]) / max(np.hypot(x, y), 1e-300)
        ax.annotate(LETTER_NAMES[i], (x, y), xytext=tuple(9 * n), textcoords="offset points", fontsize=7,
                    ha="center", va="center", zorder=6,
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))
    table = "\n".join(f"{LETTER_NAMES[i]:>3}: x {x:+.4f}  y {y:+.4f}  th {th:+.3g}"
                      for i, (x, y, th) in enumerate(letters[:len(letters) // 2]))
    ax.text(0.98, 0.98, "net per cycle\n" + table, transform=ax.transAxes, ha="right", va="top", fontsize=6.5,
            family="monospace", zorder=7, bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9))
    ax.plot(0, 0, "o", ms=4, mfc="white", mec="black", zorder=6)
    lim = 1.12 * span
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (body lengths)")
    ax.set_ylabel("y (body lengths)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="lower right", markerscale=2.5, framealpha=0.85)
    # the goals of §3.6.1 live in a box ten times larger: show it at true scale in an inset
    ins = ax.inset_axes([0.055, 0.695, 0.27, 0.27])
    box = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]])
    ins.plot(box[:, 0], box[:, 1], color="0.5", lw=1)
    ins.scatter(goals.goals[:, 0], goals.goals[:, 1], s=6, color="0.6", marker="s", lw=0)
    for j in range(k, 0, -1):
        sel = lengths == j
        ins.scatter(words[sel, 0], words[sel, 1], s=1, color=LENGTH_COLORS[j - 1], lw=0)
    ins.set_xlim(-1.15, 1.15)
    ins.set_ylim(-1.15, 1.15)
    ins.set_aspect("equal")
    ins.set_xticks([-1, 0, 1])
    ins.set_yticks([-1, 0, 1])
    ins.tick_params(labelsize=6, pad=1)
    ins.set_title("goal box (grey), true scale", fontsize=7, pad=2)
    ins.set_zorder(8)


def run(size: str = "quick", *, out_dir=DEFAULT_OUT, seed: int = 0, jobs: int = 1, backend=None) -> dict:
    """Reachable motions and h_k of the two-slider and three-branch swimmers (Fig. 3.4); see the module doc.

    ``seed``, ``jobs`` and ``backend`` are accepted for the common signature; nothing here is random
    or worth parallelising.

    Parameters
    ----------
    size : {"quick", "full"}, default "quick"
        ``"quick"`` is the small run the test suite makes; ``"full"`` uses the thesis's trial counts
        (this module's ``SIZES``).
    out_dir : str or os.PathLike, default ``geogait-out/experiments``
        Folder that receives ``fig3_4.png`` and ``fig3_4.json``; created if missing.
    seed : int, default 0
        Recorded in the JSON; not used (nothing here is random).
    jobs : int, default 1
        Accepted for the common experiment signature; not used (nothing here is worth parallelising).
    backend : str or None, default None
        Accepted for the common experiment signature; not used (nothing here is worth parallelising).

    Returns
    -------
    dict
        The figures written to ``fig3_4.json``, with the paths ``png`` and ``json`` and the wall time
        ``wall_time_s`` (seconds) added.

    Raises
    ------
    ValueError
        If ``size`` is not ``"quick"`` or ``"full"``.
    RuntimeError
        If a coverage cost ``h_k`` grows with ``k`` (a check of the computation).
    """
    check_size(size)
    cfg = SIZES[size]
    started = time.perf_counter()
    k = cfg["k"]
    goals = grid_goals()

    systems = {
        "two_slider": (TwoSliderSwimmer(), two_slider_cycles(cfg["two_slider_stride"])),
        "three_branch": (ThreeBranchSwimmer(), three_branch_cycles(cfg["three_branch_samples"])),
    }
    reaches, figures = {}, {"seed": seed, "size": size, "k_max": k, "n_goals": len(goals),
                            "letter_names": list(LETTER_NAMES), "length_colors": list(LENGTH_COLORS)}
    # the identity alone, and the floor of any library whose letters do not rotate
    h_identity = float(coverage_cost(np.zeros((1, 3)), goals.goals, goals.weights))
    wrapped = (goals.goals[:, 2] + np.pi) % (2 * np.pi) - np.pi
    theta_floor = float(np.abs(wrapped) @ goals.weights / goals.weights.sum() / np.pi)
    figures["h_identity_only"] = h_identity
    figures["h_floor_without_rotation"] = theta_floor

    for name, (system, cycles) in systems.items():
        nets = gait_nets(system, cycles)
        letters = library_letters(nets)
        reach = reachability(nets, k, goals)
        reaches[name] = (reach, letters)
        figures[name] = {
            "system": repr(system),
            "samples_per_cycle": [len(c) for c in cycles],
            "nets": nets, "letters": letters,
            "translation_length": np.hypot(nets[:, 0], nets[:, 1]),
            "translation_direction_deg": np.degrees(np.arctan2(nets[:, 1], nets[:, 0])),
            "rotation": nets[:, 2],
            "h_k": reach["h_k"],
            "words_per_length": reach["words_per_length"],
            "distinct_poses": reach["distinct_poses_within"][-1],
            "distinct_poses_within_k": reach["distinct_poses_within"],
            "max_reach_xy": float(np.hypot(reach["words"][:, 0], reach["words"][:, 1]).max()),
            "max_abs_rotation": float(np.abs(reach["words"][:, 2]).max()),
        }
    ts = figures["two_slider"]
    ts["radii"] = RADII
    ts["max_abs_gait_rotation"] = float(np.abs(ts["nets"][:, 2]).max())
    ts["gaits_net_no_rotation"] = bool(ts["max_abs_gait_rotation"] < 1e-9)
    tb = figures["three_branch"]
    # 3-fold symmetry: gait k+1 = gait k seen from a body turned by 120 degrees
    rot120 = np.array([[np.cos(2 * np.pi / 3), -np.sin(2 * np.pi / 3)], [np.sin(2 * np.pi / 3), np.cos(2 * np.pi / 3)]])
    nets_tb = np.asarray(tb["nets"])
    tb["symmetry_error"] = float(max(np.abs(nets_tb[(i + 1) % 3, :2] - rot120 @ nets_tb[i, :2]).max()
                                     for i in range(3)) + np.ptp(nets_tb[:, 2]))
    # running a gait backwards inverts its net motion
    back = {name: gait_nets(system, [backwards(c) for c in cycles]) for name, (system, cycles) in systems.items()}
    for name in systems:
        figures[name]["backward_nets"] = back[name]
        figures[name]["forward_backward_error"] = float(np.abs(
            se2_compose(np.asarray(figures[name]["nets"]), back[name])).max())
    figures["h_k_non_increasing"] = bool(all(np.all(np.diff(figures[n]["h_k"]) <= 1e-12) for n in systems))
    figures["notes"] = _notes(ts, tb, k, h_identity, theta_floor)
    fig = _plot(figures, reaches, goals, k, h_identity, theta_floor)
    return write_outputs(NAME, figures, fig, out_dir, started=started)


def _notes(ts: dict, tb: dict, k: int, h_identity: float, theta_floor: float) -> list[str]:
    """The findings the figure shows, in words (two-slider ``ts``, three-branch ``tb``)."""
    return [
        f"two-slider: the quarter-disc gaits (radii {list(RADII)}) net rotations "
        f"{', '.join(f'{t:.1e}' for t in ts['nets'][:, 2])} rad per cycle, i.e. none (eq. 3.3 as printed; "
        "see fig3_3), contradicting §3.4.2.1's 'the larger the radius, the greater the turn'.",
        "two-slider: so every word is a pure translation (theta = 0): of the 125 goals only the 25 with "
        "theta = 0 can be approached (the other 100 stay at least |theta_i|/pi away), so h_k can never fall "
        "below mean|theta_i|/pi = "
        f"{theta_floor:.3f} however many letters are used; its reach is a thin band along the "
        f"~{np.mean(ts['translation_direction_deg']):.0f} degree diagonal along which all three gaits translate.",
        "two-slider: its words commute, so many coincide: the distinct poses within k letters are the integer "
        "combinations n1 g1 + n2 g2 + n3 g3 with |n1| + |n2| + |n3| <= k "
        f"({ts['distinct_poses']} for k = {k}, against {sum(ts['words_per_length'])} words).",
        "three-branch: its three nets have the same rotation and translation length, directions 120 degrees "
        "apart (3-fold symmetry); rotations of both signs are reachable, up to k times the gait's.",
        f"both systems' words stay far inside the goal box (|x|, |y| <= 1, |theta| <= pi; the longest reach is "
        f"{max(ts['max_reach_xy'], tb['max_reach_xy']):.2f} body lengths), so h_k falls only slowly from the "
        f"identity-only cost {h_identity:.3f}; the goals with theta = -pi and theta = pi are the same "
        "poses, so the grid weights 25 poses twice.",
    ]


def _plot(figures: dict, reaches: dict, goals, k: int, h_identity: float, theta_floor: float):
    """The three panels: both swimmers' reach and their h_k against k."""
    fig, axes = new_figure(1, 3, figsize=(18, 6.2))
    _plot_reach(axes[0], f"two-slider swimmer (quarter-disc gaits, rho = {', '.join(map(str, RADII))}):\n"
                f"words of 1..{k} cycles, (x, y) end points; all reach theta = 0",
                *reaches["two_slider"], goals)
    _plot_reach(axes[1], f"three-branch swimmer (eqs. 3.4-3.6):\nwords of 1..{k} cycles, (x, y) end points "
                "(theta projected out)", *reaches["three_branch"], goals)
    ax = axes[2]
    ks = np.arange(1, k + 1)
    for name, label, color in (("two_slider", "two-slider", "tab:red"), ("three_branch", "three-branch", "tab:blue")):
        ax.plot(ks, figures[name]["h_k"], "o-", color=color, label=label)
        for kk, hv in zip(ks, figures[name]["h_k"]):
            ax.annotate(f"{hv:.3f}", (kk, hv), xytext=(0, 6 if name == "two_slider" else -12),
                        textcoords="offset points", ha="center", fontsize=7, color=color)
    ax.axhline(h_identity, color="0.3", ls=":", label=f"identity only ({h_identity:.3f})")
    ax.axhline(theta_floor, color="tab:red", ls="--", lw=0.8,
               label=f"floor for letters without rotation ({theta_floor:.2f})")
    ax.set_xticks(ks)
    ax.set_xlabel("k (longest word, cycles)")
    ax.set_ylabel("h_k: weighted mean distance to the nearest word (eq. 3.2)")
    ax.set_title("coverage of the 125 goals of §3.6.1", fontsize=10)
    lo = min(theta_floor, *figures["three_branch"]["h_k"], *figures["two_slider"]["h_k"])
    ax.set_ylim(lo - 0.05, h_identity + 0.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(0.0, 0.1))
    fig.tight_layout()
    return fig
