"""Real recordings (issue 17): gaps filled or split into bouts, whole-record phasing, cross-validation by
cycles, the floor on cycles, and the worm recording from the raw file to a fitted model in one command."""

import json
from pathlib import Path

import numpy as np
import pytest

from geogait.cli.app import main
from geogait.errors import InputError
from geogait.models.fitting import fit_models, join_phases
from geogait.data.recording import Recording, recording_from_csv, split_into_bouts, trajectory_from_midline
from geogait.sources.runners import SimulatedTrialSource
from geogait.systems import PurcellSwimmer
from geogait.data.trajectory import Trajectory
from geogait.models.validation import cycle_folds, validate

WORM = Path(__file__).resolve().parents[2] / "shared" / "data" / "wt2_cb4853_short"
needs_worm = pytest.mark.skipif(not (WORM / "short_worm_features.mat").exists(), reason="the worm recording is absent")


def _circle(phi):
    return np.stack([np.sin(phi), np.cos(phi)], -1)


@pytest.fixture(scope="module")
def trial():
    return SimulatedTrialSource(PurcellSwimmer(3)).run(_circle, 12, np.random.default_rng(0))


def _drop(trial, missing):
    r, g, c = trial.r.copy(), trial.g.copy(), trial.cost_rate.copy()
    r[missing], g[missing], c[missing] = np.nan, np.nan, np.nan
    return r, g, c


def _runs_of(n, length, share, rng, margin=10):
    """A (n,) mask with about ``share`` of the frames missing in runs of ``length``, at random places."""
    miss = np.zeros(n, dtype=bool)
    starts = rng.choice(np.arange(margin, n - margin - length, length + 2), size=int(share * n / length),
                        replace=False)
    for s in starts:
        miss[s:s + length] = True
    return miss


def test_short_gaps_are_filled_by_a_spline_and_flagged_with_their_neighbours():
    t = np.linspace(0.0, 10.0, 201)
    r = np.stack([t ** 3 - 2 * t, np.sin(t)], -1)  # a cubic is filled exactly by the spline
    g = np.stack([0.1 * t, 0 * t, np.angle(np.exp(1j * 0.9 * t))], -1)  # a wrapped heading
    miss = np.zeros(t.size, dtype=bool)
    miss[50:55] = True
    truth_r, truth_theta = r.copy(), 0.9 * t
    r[miss], g[miss] = np.nan, np.nan
    (bout,), report = split_into_bouts(t, r, g, max_gap=5)
    assert report["filled"] == 5 and report["missing"] == 5 and len(report["bout_samples"]) == 1
    np.testing.assert_allclose(bout.r[miss, 0], truth_r[miss, 0], rtol=1e-9)  # exact for the cubic
    assert np.abs(bout.r[miss, 1] - truth_r[miss, 1]).max() < 1e-4
    assert np.abs(bout.g[miss, 2] - truth_theta[miss]).max() < 1e-4  # unwrapped before filling
    flagged = np.flatnonzero(bout.interpolated)
    assert flagged.tolist() == list(range(49, 56))  # the gap and one neighbour each side


def test_long_gaps_and_ragged_ends_split_and_trim_the_record(trial):
    n = trial.n_samples
    miss = np.zeros(n, dtype=bool)
    miss[:3] = True  # missing at the start: dropped
    miss[300:340] = True  # a long gap: a join
    miss[500:506] = True  # a short one: filled
    miss[n - 20:n - 8] = True  # leaves an 8-sample bout at the end, shorter than Phaser takes: dropped
    (a, b), report = split_into_bouts(trial.t, *_drop(trial, miss)[:2], max_gap=8)
    assert a.t[0] == trial.t[3] and a.t[-1] == trial.t[299] and b.t[0] == trial.t[340] and b.t[-1] == trial.t[n - 21]
    assert a.interpolated is None and b.interpolated.sum() == 8
    assert report["dropped_bouts"] == 1 and report["dropped_samples"] == 8
    # velocities are each bout's own: the bout's first body velocity is not taken across the join
    alone = Trajectory(t=trial.t[340:n - 20], r=trial.r[340:n - 20], g=trial.g[340:n - 20])
    np.testing.assert_allclose(b.body_velocity[:150], alone.body_velocity[:150], atol=1e-12)


def test_no_bout_left_is_a_clear_refusal():
    t = np.arange(40.0)
    r = np.where(np.arange(40)[:, None] % 10 < 5, np.nan, 1.0) * np.ones((40, 2))
    with pytest.raises(InputError, match="no run of at least"):
        split_into_bouts(t, r, np.zeros((40, 3)), max_gap=2)


def test_joined_phases_keep_each_phase_modulo_a_turn_and_increase():
    rng = np.random.default_rng(3)
    phases = [np.cumsum(rng.uniform(0.01, 0.1, 300)) + rng.uniform(-50, 50) for _ in range(4)]
    joined = join_phases(phases)
    assert (np.diff(joined) > 0).all()
    np.testing.assert_allclose(np.cos(joined), np.cos(np.concatenate(phases)), atol=1e-9)
    np.testing.assert_allclose(np.sin(joined), np.sin(np.concatenate(phases)), atol=1e-9)
    starts = np.cumsum([0] + [p.size for p in phases])[1:-1]
    assert (joined[starts] - joined[starts - 1] > 2 * np.pi).all()  # a cycle never spans a join


def test_cycle_folds_are_contiguous_blocks_of_whole_cycles():
    phase = np.linspace(0.3, 0.3 + 2 * np.pi * 11.5, 2000)
    fold = cycle_folds(phase, 5)
    assert (np.diff(fold) >= 0).all() and set(fold.tolist()) == set(range(5))
    cycle = np.floor((phase - phase[0]) / (2 * np.pi))
    for c in np.unique(cycle):
        assert np.unique(fold[cycle == c]).size == 1  # a cycle is never cut between folds
    sizes = [np.unique(cycle[fold == k]).size for k in range(5)]
    assert max(sizes) - min(sizes) <= 1
    with pytest.raises(InputError, match="one cycle per fold"):
        cycle_folds(phase[:300], 5)


def test_fit_on_bouts_matches_the_fit_on_the_whole_record(trial):
    """The same trial cut into three bouts at two long gaps: one Phaser over all bouts, the gait and the
    connection come out as from the whole record (the gaps lose only the cut samples)."""
    whole = fit_models(trial)
    miss = np.zeros(trial.n_samples, dtype=bool)
    miss[400:430] = True
    miss[800:830] = True
    bouts, _ = split_into_bouts(trial.t, *_drop(trial, miss), max_gap=10)
    assert len(bouts) == 3
    parts = fit_models(bouts)
    assert parts.phase.size == sum(b.n_samples for b in bouts)
    assert parts.gait.period == pytest.approx(whole.gait.period, rel=0.01)
    phi = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    shift = np.angle(np.mean(np.exp(1j * (whole.phase[:100] - parts.phase[:100]))))  # zero phase may move
    assert np.abs(parts.gait.theta(phi - shift) - whole.gait.theta(phi)).max() < 0.05
    xi_w = whole.connection.predict(whole.phase, trial.r, trial.rdot)
    xi_p = parts.connection.predict(whole.phase - shift, trial.r, trial.rdot)
    assert np.sqrt(np.mean((xi_w - xi_p) ** 2)) < 0.1 * np.sqrt(np.mean(xi_w ** 2))


@pytest.mark.slow
def test_gaps_of_a_fifth_of_the_frames_cost_little_gamma(trial):
    """Issue 17: 20 % of the frames removed in runs of 5 (as on the worm): the cross-validated Gamma of the
    fitted model stays within 0.05 of the gap-free record's."""
    full = validate(trial, scheme="kfold")
    miss = _runs_of(trial.n_samples, 5, 0.2, np.random.default_rng(4))
    assert 0.19 < miss.mean() < 0.21
    bouts, report = split_into_bouts(trial.t, *_drop(trial, miss))
    assert len(bouts) == 1 and report["filled"] == miss.sum()
    gappy = validate(bouts, scheme="kfold")
    assert np.abs(gappy.gamma_abs - full.gamma_abs).max() < 0.05, (gappy.gamma_abs, full.gamma_abs)
    assert abs(gappy.cost_gamma_abs - full.cost_gamma_abs) < 0.05
    assert not gappy.scored[np.concatenate([b.interpolated for b in bouts])].any()  # filled samples not scored


@pytest.mark.slow
def test_kfold_scores_every_cycle_once_and_tail_the_last_ones(trial):
    k = validate(trial, scheme="kfold", folds=4)
    assert k.scored.all() and set(k.fold.tolist()) == {0, 1, 2, 3}
    assert np.isfinite(k.prediction).all() and k.gamma_abs.min() > 0.5
    tail = validate(trial, scheme="tail", fraction=0.25)
    assert not tail.scored[:trial.n_samples // 2].any() and tail.scored[-10:].all()
    assert 0.2 < tail.scored.mean() < 0.3
    assert validate(trial).scheme == "kfold"  # 12 cycles: short, cross-validated by default


def test_csv_with_blank_and_nan_cells_reads_as_bouts(trial, tmp_path):
    path = tmp_path / "gappy.csv"
    trial.to_csv(path)
    lines = path.read_text().splitlines()
    for i in range(101, 104):  # line i is sample i - 1
        cells = lines[i].split(",")
        cells[4] = ""
        lines[i] = ",".join(cells)
    for i in range(501, 541):
        cells = lines[i].split(",")
        cells[1] = "nan"
        lines[i] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    rec = recording_from_csv(path)
    assert isinstance(rec, Recording) and [b.n_samples for b in rec.bouts] == [500, trial.n_samples - 540]
    assert rec.report["filled"] == 3 and rec.bouts[0].cost_rate is not None
    np.testing.assert_allclose(rec.bouts[1].r, trial.r[540:])
    with pytest.raises(Exception, match="NaN|nan"):
        Trajectory.from_csv(path)  # a plain Trajectory still refuses missing samples


def test_interpolated_flags_survive_csv_npz_and_slicing(tmp_path):
    t = np.arange(60) * 0.05
    flags = np.zeros(60, dtype=bool)
    flags[20:27] = True
    traj = Trajectory(t=t, r=np.sin(t)[:, None], g=np.stack([t, 0 * t, 0 * t], -1), interpolated=flags)
    traj.to_csv(tmp_path / "a.csv")
    traj.save_npz(tmp_path / "a.npz")
    for back in (Trajectory.from_csv(tmp_path / "a.csv"), Trajectory.load_npz(tmp_path / "a.npz")):
        np.testing.assert_array_equal(back.interpolated, flags)
        assert back.shape_dim == 1  # the flag column is not a joint
    assert traj.slice(30, None).interpolated is None and traj.slice(0, 25).interpolated.sum() == 5
    np.testing.assert_array_equal(traj.measured_mask, ~flags)


@pytest.mark.slow
def test_too_short_a_record_is_refused_with_its_cycles_and_the_floor(tmp_path, capsys):
    data = tmp_path / "short.csv"
    assert main(["simulate", "--links", "3", "--cycles", "6", "--out", str(data), "--quiet"]) == 0
    assert main(["fit", str(data), "--out", str(tmp_path / "f"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "about 6.0 cycles" in err and "at least 7" in err and "--min-cycles" in err, err
    assert not (tmp_path / "f" / "fit.json").exists()
    assert main(["fit", str(data), "--out", str(tmp_path / "g"), "--quiet", "--min-cycles", "5"]) == 0
    assert "--min-cycles 5 is below" in capsys.readouterr().err
    fit = json.loads((tmp_path / "g" / "fit.json").read_text())
    assert fit["holdout_scheme"] == "kfold" and fit["cycles"] == pytest.approx(6, abs=0.3)


@pytest.mark.slow
def test_several_files_of_one_gait_are_one_data_set(tmp_path):
    files = []
    for seed in (1, 2):
        files.append(tmp_path / f"trial{seed}.csv")
        assert main(["simulate", "--links", "3", "--cycles", "6", "--seed", str(seed), "--out", str(files[-1]),
                     "--quiet"]) == 0
    assert main(["fit", *map(str, files), "--out", str(tmp_path / "f"), "--quiet"]) == 0
    fit = json.loads((tmp_path / "f" / "fit.json").read_text())
    assert fit["bouts"] == 2 and fit["cycles"] == pytest.approx(12, abs=0.5)
    assert min(fit["gamma_abs"].values()) > 0.5


def _hand_counted_period():
    """The worm's undulation period counted from the raw skeleton, independently of geogait: the bend
    between segments 10 and 20 (5-frame moving average, gaps bridged linearly) crosses its mean upward once
    per cycle; period = (last - first crossing) / (crossings - 1)."""
    import scipy.io

    sk = scipy.io.loadmat(WORM / "short_worm_features.mat", squeeze_me=True, struct_as_record=False)["worm"]
    x, y = (np.asarray(v, float).T for v in (sk.posture.skeleton.x, sk.posture.skeleton.y))
    t = np.arange(x.shape[0]) / 30.03  # the README's frame rate
    ang = [np.arctan2(y[:, i + 1] - y[:, i], x[:, i + 1] - x[:, i]) for i in (10, 20)]
    bend = np.angle(np.exp(1j * (ang[1] - ang[0])))
    ok = np.isfinite(bend)
    tt = t[:np.flatnonzero(ok)[-1] + 1]
    b = np.interp(tt, t[ok], bend[ok])
    b = np.convolve(b - b.mean(), np.ones(5) / 5, mode="same")
    up = tt[np.flatnonzero((b[:-1] < 0) & (b[1:] >= 0))]
    up = up[np.concatenate([[True], np.diff(up) > 0.5])]  # chatter within half a second is one crossing
    return (up[-1] - up[0]) / (up.size - 1), up.size


@needs_worm
@pytest.mark.slow
def test_the_worm_recording_fits_in_one_command(tmp_path):
    """Issue 17: raw WT2 file -> fitted model in one command; Phaser's period within 5 % of the hand count;
    the cross-validated model beats the phase average on at least two of v_x, v_y, omega."""
    out = tmp_path / "worm"
    assert main(["fit", str(WORM / "short_worm_features.mat"), "--modes", str(WORM / "eigenWorms_N2.mat"),
                 "--n-modes", "4", "--out", str(out), "--quiet"]) == 0
    fit = json.loads((out / "fit.json").read_text())
    period, crossings = _hand_counted_period()
    assert crossings >= 7
    assert fit["period_s"] == pytest.approx(period, rel=0.05)
    assert fit["holdout_scheme"] == "kfold" and 7 <= fit["cycles"] <= 9
    assert sum(v > 0 for v in fit["gamma_abs"].values()) >= 2, fit["gamma_abs"]
    assert (out / "fit.png").stat().st_size > 10_000 and (out / "model.npz").exists()


@needs_worm
def test_a_midline_without_modes_is_refused_with_the_fix(tmp_path, capsys):
    assert main(["fit", str(WORM / "short_worm_features.mat"), "--out", str(tmp_path / "w"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "48 tangent angles" in err and "--modes" in err and "Traceback" not in err


def test_trajectory_from_midline_is_the_swimmers_own_trial():
    """Link end points of a simulated 3-link swimmer, with a short gap, import to its poses and joint angles."""
    traj = SimulatedTrialSource(PurcellSwimmer(3)).run(_circle, 3, np.random.default_rng(5))
    x, y, th = traj.g.T
    a1, a2 = traj.r.T
    # middle link (length 1/3) centred at (x, y) along th; joint i+1 angle = link i+1 - link i
    L = 1.0 / 3.0
    ang = np.stack([th - a1, th, th + a2], -1)
    c = np.stack([x, y], -1)
    p1 = c - 0.5 * L * np.stack([np.cos(th), np.sin(th)], -1)
    p2 = c + 0.5 * L * np.stack([np.cos(th), np.sin(th)], -1)
    p0 = p1 - L * np.stack([np.cos(ang[:, 0]), np.sin(ang[:, 0])], -1)
    p3 = p2 + L * np.stack([np.cos(ang[:, 2]), np.sin(ang[:, 2])], -1)
    points = np.stack([p0, p1, p2, p3], 1)
    points[100:104] = np.nan
    back = trajectory_from_midline(points, t=traj.t, origin="middle", heading="middle", shape="joint",
                                   length_scale=None, toward="last")
    keep = np.ones(traj.n_samples, dtype=bool)
    keep[100:104] = False
    np.testing.assert_allclose(back.r[keep], traj.r[keep], atol=1e-9)
    np.testing.assert_allclose(back.g[keep, :2], traj.g[keep, :2], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (back.g[keep, 2] - traj.g[keep, 2]))), 0.0, atol=1e-9)
    step = np.abs(np.diff(traj.r, axis=0)).mean()  # a frame's motion: the filled frames are far closer
    assert back.interpolated.sum() == 6 and np.abs(back.r[~keep] - traj.r[~keep]).max() < 0.3 * step
    points[200:260] = np.nan
    with pytest.raises(InputError, match="2 bouts"):
        trajectory_from_midline(points, t=traj.t, origin="middle", heading="middle", shape="joint")


def _biped(strides=30, noise=0.05, seed=0, samples=100):
    """Hip angles at the stride frequency, knees with a strong component at twice it and a weak one at it."""
    rng = np.random.default_rng(seed)
    n = strides * samples
    t = np.arange(n) * (1.0 / samples)
    phi = 2 * np.pi * t + 0.05 * np.cumsum(rng.standard_normal(n)) / np.sqrt(samples)
    r = np.stack([0.4 * np.sin(phi), -0.4 * np.sin(phi),
                  0.6 * np.sin(2 * phi) + 0.15 * np.sin(phi + 0.5), 0.6 * np.sin(2 * phi + np.pi) - 0.15 * np.sin(phi)], -1)
    r = r + noise * rng.standard_normal(r.shape)
    g = np.stack([0.5 * t, 0 * t, 0 * t], -1)
    return Trajectory(t=t, r=r, g=g), phi


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_a_biped_is_phased_by_stride_not_by_step(seed):
    """Issue 17: knees flex twice per stride and swing more than the hips; the phase runs once per stride."""
    import warnings

    traj, phi = _biped(seed=seed)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fitted = fit_models(traj)
    cycles = np.ptp(fitted.phase) / (2 * np.pi)
    true = np.ptp(phi) / (2 * np.pi)
    harmonic = [w for w in caught if "harmonic" in type(w.message).__name__.lower()]
    assert abs(cycles - true) < 1.0 or harmonic, (cycles, true)
    assert abs(cycles - true) < 1.0  # and here it is fixed, not just warned about
    assert fitted.gait.period == pytest.approx(1.0, rel=0.03)


def test_joined_bouts_count_their_own_cycles_not_the_joins(trial):
    """The joins add whole turns to the joined phase; the gait's cycle count is the bouts' own advance."""
    miss = np.zeros(trial.n_samples, dtype=bool)
    for start in range(230, trial.n_samples - 100, 250):  # long gaps: bouts of about 2.3 cycles
        miss[start:start + 20] = True
    bouts, _ = split_into_bouts(trial.t, *_drop(trial, miss), max_gap=10)
    assert len(bouts) >= 4
    fitted = fit_models(bouts)
    ends = np.cumsum([b.n_samples for b in bouts])[:-1]
    own = sum(np.ptp(p) * b.n_samples / (b.n_samples - 1) for p, b in zip(np.split(fitted.phase, ends), bouts))
    assert fitted.gait.n_cycles == pytest.approx(own / (2 * np.pi), rel=0.02)
    assert fitted.gait.n_cycles < np.ptp(fitted.phase) / (2 * np.pi) - len(bouts) + 1  # not the joined span
    assert fitted.gait.period == pytest.approx(fit_models(trial).gait.period, rel=0.02)


def test_filled_samples_are_not_scored_on_a_held_out_trial(trial):
    """score_models scores the measured samples only: junk in the flagged samples changes nothing."""
    from geogait.models.fitting import score_models

    fitted = fit_models(trial.slice(0, 800))
    test = trial.slice(800, None)
    flags = np.zeros(test.n_samples, dtype=bool)
    flags[50:60] = True
    junk_g = test.g.copy()
    junk_g[51:59, :2] += 5.0  # inside the flags, with a flagged neighbour each side
    clean = Trajectory(t=test.t, r=test.r, g=test.g, cost_rate=test.cost_rate, interpolated=flags)
    junk = Trajectory(t=test.t, r=test.r, g=junk_g, cost_rate=test.cost_rate, interpolated=flags)
    a, b = score_models(fitted, clean), score_models(fitted, junk)
    np.testing.assert_allclose(a["gamma_abs"], b["gamma_abs"], rtol=1e-12)
    unflagged = score_models(fitted, Trajectory(t=test.t, r=test.r, g=junk_g, cost_rate=test.cost_rate))
    assert unflagged["gamma_abs"].min() < a["gamma_abs"].min() - 0.1  # the junk would have counted


def test_a_wider_differentiator_flags_more_neighbours_and_old_flags_are_kept(trial, tmp_path):
    from geogait.data.trajectory import SavitzkyGolay

    miss = np.zeros(trial.n_samples, dtype=bool)
    miss[400:405] = True
    (bout,), _ = split_into_bouts(trial.t, *_drop(trial, miss), differentiation=SavitzkyGolay(window=11))
    assert np.flatnonzero(bout.interpolated).tolist() == list(range(395, 410))  # 5 each side of the gap
    path = tmp_path / "bout.csv"
    bout.to_csv(path)  # a file written from a bout keeps its flags when read as a recording again
    (again,), _ = split_into_bouts(trial.t, *_drop(trial, miss))
    rec = recording_from_csv(path)
    np.testing.assert_array_equal(rec.bouts[0].interpolated, bout.interpolated)
    assert again.interpolated.sum() == 7


@pytest.mark.slow
def test_fit_refuses_mismatched_files_and_mixed_hold_out_options(trial, tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    trial.to_csv(a, shape_names=["head", "tail"])
    trial.to_csv(b, shape_names=["tail", "head"])
    assert main(["fit", str(a), str(b), "--out", str(tmp_path / "f"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "['tail', 'head']" in err and "['head', 'tail']" in err and "same order" in err, err
    assert main(["fit", str(a), "--holdout", str(a), "--folds", "3", "--out", str(tmp_path / "f"), "--quiet"]) == 2
    assert "--holdout" in capsys.readouterr().err
    assert main(["fit", str(a), "--holdout-scheme", "kfold", "--holdout-fraction", "0.3", "--out",
                 str(tmp_path / "f"), "--quiet"]) == 2
    assert main(["fit", str(a), "--expected-period", "0.01", "--out", str(tmp_path / "f"), "--quiet"]) == 2
    assert "--expected-period 0.01 s" in capsys.readouterr().err
    assert not (tmp_path / "f" / "fit.json").exists()


def test_a_record_with_almost_nothing_measured_is_refused_clearly(trial, tmp_path, capsys):
    miss = np.zeros(trial.n_samples, dtype=bool)
    miss[1::2] = True  # every other frame lost: each measured frame is next to a gap
    r, g, c = _drop(trial, miss)
    bouts, _ = split_into_bouts(trial.t, r, g, c)
    with pytest.raises(InputError, match="only 0 of"):
        fit_models(bouts)


@pytest.mark.slow
def test_a_held_out_file_with_gaps_is_scored_on_its_measured_bouts(trial, tmp_path):
    fit_part, held = tmp_path / "fit.csv", tmp_path / "held.csv"
    trial.slice(0, 800).to_csv(fit_part)
    rest = trial.slice(800, None)
    miss = np.zeros(rest.n_samples, dtype=bool)
    miss[200:230] = True  # a long gap: two bouts of about two cycles
    miss[60:63] = True  # a short one: filled, not scored
    rest.to_csv(held)
    lines = held.read_text().splitlines()
    for i in np.flatnonzero(miss):
        cells = lines[i + 1].split(",")
        cells[1] = ""
        lines[i + 1] = ",".join(cells)
    held.write_text("\n".join(lines) + "\n")
    assert main(["fit", str(fit_part), "--holdout", str(held), "--out", str(tmp_path / "f"), "--quiet"]) == 0
    fit = json.loads((tmp_path / "f" / "fit.json").read_text())
    assert "(2 bouts)" in fit["held_out"] and "holdout_gaps" in fit["reading"]
    assert min(fit["gamma_abs"].values()) > 0.5


def test_the_shortest_bout_is_the_phase_estimators_floor_defined_in_the_data_stage():
    """recording.py no longer imports the phase stage; the floor it keeps must still be the phaser's."""
    import ast
    import pathlib

    import geogait.data.recording as recording
    from geogait.data.checks import MIN_PHASE_SAMPLES
    from geogait.data.recording import MIN_BOUT_SAMPLES
    from geogait.phase.phaser import MIN_SAMPLES

    assert MIN_BOUT_SAMPLES == MIN_PHASE_SAMPLES == MIN_SAMPLES
    tree = ast.parse(pathlib.Path(recording.__file__).read_text())
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert not {m for m in modules if m.startswith(("geogait.phase", "geogait.models", "geogait.data.midline"))}


def test_recording_from_csv_takes_the_column_options_as_one_bag(trial, tmp_path):
    from geogait.data.csvfile import CsvColumns

    path = tmp_path / "renamed.csv"
    trial.to_csv(path, shape_names=["hip", "knee"])
    text = path.read_text().replace("t,x,y,theta", "time,px,py,yaw", 1)
    lines = text.splitlines()
    lines[50] = ",".join([lines[50].split(",")[0]] + ["nan"] * (len(lines[50].split(",")) - 1))
    path.write_text("\n".join(lines) + "\n")
    cols = CsvColumns(time="time", x="px", y="py", theta="yaw")
    by_bag = recording_from_csv(path, columns=cols)
    by_keywords = recording_from_csv(path, time="time", x="px", y="py", theta="yaw")
    assert by_bag.shape_names == by_keywords.shape_names == ("hip", "knee")
    assert by_bag.report == by_keywords.report and by_bag.report["filled"] == 1
    np.testing.assert_array_equal(by_bag.bouts[0].r, by_keywords.bouts[0].r)
    np.testing.assert_array_equal(by_bag.bouts[0].r[np.arange(trial.n_samples) != 49], np.delete(trial.r, 49, 0))
    text = repr(by_bag)
    assert text.startswith("Recording(1 bout(s)") and "1 filled in" in text and len(text) < 200
