"""Model files and checkpoints checked as data, and implausible predicted gains (issue 25, items 3-4).

Findings 5 and 6 of issue 25: model files with broken covariances or absurd
orders went through ``geogait geometry`` with exit 0 (or a NumPy warning), and
tampered checkpoints resumed with exit 0. Each tampering below must now give
exit 2 with a message naming the field, with no NumPy warning (warnings are
errors here). The last tests check the rule that shortens a step whose
predicted gain is far beyond what the trial's own noise makes plausible.
"""

import copy
import json
import shutil
import warnings

import numpy as np
import pytest

from geogait.cli.app import main
from geogait.data.fileio import FileFormatError, load_state, save_state
from geogait.models.modelfile import MODEL_FILE_NAME, load_models, save_models
from geogait.models.local import check_covariances
from geogait.optimize.objectives import CustomObjective, StraightEfficiency
from geogait.optimize.optimizer import GaitOptimizer
from geogait.optimize.parametrize import EllipseBumps
from geogait.models.fitting import fit_models
from geogait.sources.runners import SimulatedTrialSource
from geogait.optimize.steps import IMPLAUSIBLE_GAIN_FACTOR, plausible_gain
from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait, simulate_gait
from geogait.data.trajectory import Trajectory

CONN = ("fields", "connection", "value")


def _run(args, capsys):
    """``geogait ARGS`` in-process with NumPy (and every other) warning an error; (exit code, stderr)."""
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(args)
    return code, capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# model files (finding 5)


@pytest.fixture(scope="module")
def model_state(tmp_path_factory):
    trial = simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 12, np.random.default_rng(0)).trajectory()
    path = tmp_path_factory.mktemp("model") / MODEL_FILE_NAME
    save_models(fit_models(trial), path)
    return path, load_state(path)


def _set(state, path, fn):
    node = state
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = fn(node[path[-1]])


def _one(value):
    """``a`` with one entry (not on the diagonal) replaced by ``value``."""
    def fn(a):
        a = a.copy()
        a[0, 0, 1] = a[0, 1, 0] = value
        return a
    return fn


def _asymmetric(a):
    a = a.copy()
    a[3, 0, 1] += 0.5 * np.abs(a[3]).max()
    return a


TAMPERED_MODELS = {
    "nan_covariance": (CONN + ("fitted", "coef_cov"), _one(np.nan), "coef_cov"),
    "inf_covariance": (CONN + ("fitted", "coef_cov"), _one(np.inf), "coef_cov"),
    "negative_definite_covariance": (CONN + ("fitted", "coef_cov"), lambda a: -a, "coef_cov"),
    "complex_covariance": (CONN + ("fitted", "coef_cov"), lambda a: a + 1j * a, "coef_cov"),
    "covariance_times_1e300": (CONN + ("fitted", "coef_cov"), lambda a: a * 1e300, "coef_cov"),
    "nan_residual_covariance": (CONN + ("fitted", "resid_cov"), lambda a: a * np.nan, "resid_cov"),
    "order_1e308": (CONN + ("config", "order"), lambda v: 1e308, "order"),
    "gait_order_huge_int": (("fields", "gait", "value", "order"), lambda v: 10**308, "gait.order"),
    "coefficients_times_1e300": (CONN + ("fitted", "local"), lambda a: a * 1e300, "local"),
}

TAMPERED_MODELS["asymmetric_covariance"] = (CONN + ("fitted", "coef_cov"), _asymmetric, "coef_cov")

METRIC = ("fields", "metric", "value")


def _raise_variance(a):
    """A residual variance raised (still a valid covariance, but not the one the fit's residuals give)."""
    a = a.copy()
    a[..., 0, -1] += 1.0 + np.abs(a).max()
    return a


# found by benchmarks/fuzz_inputs.py (issue 25, item 4): accepted by `geometry` with exit 0 before
TAMPERED_MODELS.update({
    "metric_order_null": (METRIC + ("config", "order"), lambda v: None, "config.order"),  # model:2063596744
    "metric_residual_variance_raised": (METRIC + ("fitted", "resid_cov"), _raise_variance,
                                        "resid_cov"),  # model:3300367012
    "gait_covariance_negated": (("fields", "gait", "value", "covariance", "coef"), lambda a: -np.abs(a) - 1.0,
                                "covariance.coef"),  # model:1096478541
    "model_gait_covariance_negated": (CONN + ("fitted", "gait", "covariance", "coef"), lambda a: -a,
                                      "covariance.coef"),  # model:1300743184
    "residual_rms_one_row_short": (METRIC + ("fitted", "info", "residual_rms"), lambda a: a[:-1],
                                   "info.residual_rms"),  # model:4049694908
    "n_samples_one_row_short": (CONN + ("fitted", "info", "n_samples"), lambda a: a[:-1], "info.n_samples"),
    "rank_beyond_the_unknowns": (CONN + ("fitted", "info", "rank"), lambda a: a + 100, "info.rank"),
    "velocity_baseline_one_column_short": (("fields", "velocity_baseline", "value", "fitted", "coef"),
                                           lambda a: a[:, :-1], "velocity_baseline"),
    "channels_beyond_the_joints": (("fields", "channels", "value"), lambda a: a + 5, "channels"),
})


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(TAMPERED_MODELS))
def test_a_tampered_model_file_is_refused_by_geometry_naming_the_field(model_state, tmp_path, capsys, case):
    path, state = model_state
    where, fn, field = TAMPERED_MODELS[case]
    bad = copy.deepcopy(state)
    _set(bad, where, fn)
    target = tmp_path / "tampered.npz"
    save_state(target, bad)
    code, err = _run(["geometry", str(target), "--out", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 2, err
    assert "tampered.npz" in err and field in err, err
    assert "Traceback" not in err and "internal error" not in err and "RuntimeWarning" not in err
    assert not (tmp_path / "out" / "model_geometry.json").exists()


@pytest.mark.slow
def test_the_valid_model_file_still_loads_and_geometry_runs_without_warnings(model_state, tmp_path, capsys):
    path, _ = model_state
    models = load_models(path)
    assert models.connection.coef_cov_.shape[0] == models.connection.n_phases
    code, err = _run(["geometry", str(path), "--out", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 0, err
    summary = json.loads((tmp_path / "out" / "model_geometry.json").read_text())
    assert "null" not in json.dumps(summary)  # every standard error finite


@pytest.mark.slow
def test_large_but_accepted_values_give_finite_geometry_without_warnings(model_state, tmp_path, capsys):
    """Values just under MAX_STATE_MAGNITUDE must not overflow in the geometry's products.

    The residual RMS is scaled with the residual covariance (its square root), as a fit of data of that
    scale would store it (the two are checked against each other)."""
    _, state = model_state
    big = copy.deepcopy(state)
    for key in ("local", "coef_cov"):
        _set(big, CONN + ("fitted", key), lambda a: a * (1e59 / np.abs(a).max()))
    factor = 1e59 / np.abs(state["fields"]["connection"]["value"]["fitted"]["resid_cov"]).max()
    _set(big, CONN + ("fitted", "resid_cov"), lambda a: a * factor)
    _set(big, CONN + ("fitted", "info", "residual_rms"), lambda a: a * np.sqrt(factor))
    target = tmp_path / "big.npz"
    save_state(target, big)
    code, err = _run(["geometry", str(target), "--out", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 0, err
    assert "null" not in (tmp_path / "out" / "model_geometry.json").read_text()


def test_check_covariances_accepts_rounding_and_refuses_a_negative_eigenvalue():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(5, 40, 6))
    C = np.einsum("bti,btj->bij", X, X)  # PSD, symmetric up to rounding
    check_covariances(C + 1e-13 * rng.normal(size=C.shape), name="c", what="test")
    singular = np.einsum("bi,bj->bij", X[:, 0], X[:, 0])  # rank one: eigenvalues 0 up to rounding
    check_covariances(singular, name="c", what="test")
    D = C.copy()
    D[2] -= 2 * np.linalg.eigvalsh(C[2])[0] * np.eye(6)  # smallest eigenvalue now negative
    with pytest.raises(FileFormatError, match=r"'c' matrix 2 is not positive semi-definite"):
        check_covariances(D, name="c", what="test")


# ---------------------------------------------------------------------------------------------
# checkpoints (finding 6)

OPTIMIZE = ["optimize", "--cycles", "8", "--bumps", "4", "--seed", "0", "--quiet"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run"
    assert main(OPTIMIZE + ["--iterations", "1", "--out", str(out)]) == 0
    return out


def _copy_run(finished_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    return out


def _edit_checkpoint(out, fn):
    path = out / "checkpoint.json"
    payload = json.loads(path.read_text())
    fn(payload)
    path.write_text(json.dumps(payload))


def _params(value, index=None):
    def fn(payload):
        params = payload["history"]["params"]
        if index is None:
            params[0] = [value] * len(params[0])
        else:
            params[0][index] = value
    return fn


def _phase_offset_null(payload):
    payload["history"]["records"][0]["phase_offset"] = None


def _version_99(payload):
    payload["version"] = 99


def _record(field, fn):
    def edit(payload):
        rec = payload["history"]["records"][0]
        rec[field] = fn(rec[field])
    return edit


def _scaled_net(net):
    return [2.0 * net[0] + 0.01] + net[1:]


TAMPERED_CHECKPOINTS = {
    # found by benchmarks/fuzz_inputs.py (issue 25, item 4): resumed with exit 0 before
    "step_size_1e300": (_record("step_size", lambda v: 1e300), "history.records[0].step_size"),  # 3134769140
    "mahalanobis_limit_1e300": (_record("mahalanobis_limit", lambda v: 1e300),
                                "history.records[0].mahalanobis_limit"),  # checkpoint:1279469263
    "mahalanobis_limit_negative": (_record("mahalanobis_limit", lambda v: -1.0),
                                   "history.records[0].mahalanobis_limit"),  # checkpoint:3325534709
    # every other numeric field of IterationRecord has its rule too
    "mahalanobis_limit_beyond_radius": (_record("mahalanobis_limit", lambda v: 1e3),
                                        "history.records[0].mahalanobis_limit"),
    "radius_beyond_max_radius": (_record("radius", lambda v: 1e3), "history.records[0].radius"),
    "measured_se_negative": (_record("measured_se", lambda v: -1.0), "history.records[0].measured_se"),
    "measured_se_edited": (_record("measured_se", lambda v: 3.0 * v), "history.records[0].measured_se"),
    "predicted_next_1e300": (_record("predicted_next", lambda v: 1e300), "history.records[0].predicted_next"),
    "gradient_norm_negative": (_record("gradient_norm", lambda v: -1.0), "history.records[0].gradient_norm"),
    "phase_offset_shifted": (_record("phase_offset", lambda v: v + 1.0), "history.records[0].phase_offset"),
    "phase_offset_1e6": (_record("phase_offset", lambda v: 1e6), "history.records[0].phase_offset"),
    "measured_net_edited": (_record("measured_net", _scaled_net), "history.records[0].measured_net"),
    "measured_net_one_short": (_record("measured_net", lambda v: v[:-1]), "history.records[0].measured_net"),
    "measured_cost_negative": (_record("measured_cost", lambda v: -v), "history.records[0].measured_cost"),
    "cycles_used_edited": (_record("cycles_used", lambda v: v + 100.0), "history.records[0].cycles_used"),
    "wall_time_negative": (_record("wall_time_s", lambda v: -5.0), "history.records[0].wall_time_s"),
    "best_objective_edited": (_record("best_objective", lambda v: v + 1.0), "history.records[0].best_objective"),
    "best_se_negative": (_record("best_se", lambda v: -1.0), "history.records[0].best_se"),
    "n_pooled_beyond_the_trials": (_record("n_pooled", lambda v: 5), "history.records[0].n_pooled"),
    "step_note_huge": (_record("step_note", lambda v: "x" * 10_000), "history.records[0].step_note"),
    "params_50": (_params(50.0), "history.params[0]"),
    "amplitude_50": (_params(50.0, index=2), "history.params[0]"),  # one amplitude (EllipseBumps: c, a, ...)
    "params_1e6": (_params(1e6), "history.params[0]"),
    "params_1e17": (_params(1e17), "history.params[0]"),
    "phase_offset_null": (_phase_offset_null, "phase_offset"),
    "unknown_version": (_version_99, "version 99"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(TAMPERED_CHECKPOINTS))
def test_a_tampered_checkpoint_is_refused_on_resume_naming_the_field(finished_run, tmp_path, capsys, case):
    fn, field = TAMPERED_CHECKPOINTS[case]
    out = _copy_run(finished_run, tmp_path)
    _edit_checkpoint(out, fn)
    code, err = _run(OPTIMIZE + ["--iterations", "2", "--out", str(out), "--resume"], capsys)
    assert code == 2, err
    assert "checkpoint.json" in err and field in err, err
    assert "Traceback" not in err and "internal error" not in err
    assert len(json.loads((out / "checkpoint.json").read_text())["history"]["records"]) == 1  # nothing ran


def test_every_numeric_record_field_has_a_range_rule():
    """Each field of IterationRecord that holds numbers is range-checked on resume (issue 25, item 4)."""
    from dataclasses import fields

    from geogait.optimize.optimizer import _RECORD_FIELD_RANGES, _RECORD_FIELD_TYPES, IterationRecord

    kinds = {"finite", "number", "net", "gait_finite", "gait_number", "gait_net"}
    numeric = {f.name for f in fields(IterationRecord) if _RECORD_FIELD_TYPES[f.name] in kinds}
    assert numeric - set(_RECORD_FIELD_RANGES) == set()
    assert set(_RECORD_FIELD_TYPES) == {f.name for f in fields(IterationRecord)}


def test_a_run_configuration_of_an_unknown_version_is_refused_on_resume(finished_run, tmp_path, capsys):
    """checkpoint:332208895: run.json with version 99 resumed with exit 0."""
    out = _copy_run(finished_run, tmp_path)
    run_file = out / "run.json"
    payload = json.loads(run_file.read_text())
    payload["version"] = 99
    run_file.write_text(json.dumps(payload))
    code, err = _run(OPTIMIZE + ["--iterations", "2", "--out", str(out), "--resume"], capsys)
    assert code == 2, err
    assert "run.json" in err and "version 99" in err and "versions 1 to 1" in err, err
    assert len(json.loads((out / "checkpoint.json").read_text())["history"]["records"]) == 1  # nothing ran


def test_a_saved_trial_converted_to_degrees_is_refused_on_resume(finished_run, tmp_path, capsys):
    out = _copy_run(finished_run, tmp_path)
    trial_path = out / "checkpoint.json.trials" / "iteration00000_gait0.npz"
    trial = Trajectory.load_npz(trial_path)
    Trajectory(t=trial.t, r=np.rad2deg(trial.r), g=trial.g, cost_rate=trial.cost_rate).save_npz(trial_path)
    code, err = _run(OPTIMIZE + ["--iterations", "2", "--out", str(out), "--resume"], capsys)
    assert code == 2, err
    assert "iteration00000_gait0.npz" in err and "degrees" in err, err


@pytest.mark.slow
def test_a_saved_trial_of_another_run_is_refused_on_resume(finished_run, tmp_path, capsys):
    """A plausible trial that is not the one recorded (here: its cost column doubled, as another unit
    would) passes the measurement checks but refits to another measured objective than the record's."""
    out = _copy_run(finished_run, tmp_path)
    trial_path = out / "checkpoint.json.trials" / "iteration00000_gait0.npz"
    trial = Trajectory.load_npz(trial_path)
    Trajectory(t=trial.t, r=trial.r, g=trial.g, cost_rate=2.0 * trial.cost_rate).save_npz(trial_path)
    code, err = _run(OPTIMIZE + ["--iterations", "1", "--out", str(out), "--resume"], capsys)
    assert code == 2, err
    assert "history.records[0].measured_objective" in err, err


@pytest.mark.slow
def test_the_untouched_checkpoint_still_resumes(finished_run, tmp_path, capsys):
    out = _copy_run(finished_run, tmp_path)
    code, err = _run(OPTIMIZE + ["--iterations", "1", "--out", str(out), "--resume"], capsys)
    assert code == 0, err
    assert json.loads((out / "optimize.json").read_text())["iterations"] == 1


# ---------------------------------------------------------------------------------------------
# implausible predicted gains (item 3, last clause)

PAR = EllipseBumps(2, 4)
P0 = PAR.reciprocal([0, 1], 1.0)


def test_plausible_gain_scales_with_the_noise_and_the_step():
    base = plausible_gain(0.0, 0.001, 16, 1.0)
    assert base == pytest.approx(IMPLAUSIBLE_GAIN_FACTOR * 0.004)
    assert plausible_gain(0.0, 0.001, 16, 100.0) == pytest.approx(10 * base)  # sqrt(Z)
    assert plausible_gain(0.5, 0.001, 16, 1.0) == pytest.approx(IMPLAUSIBLE_GAIN_FACTOR * 0.5)  # the level
    assert plausible_gain(0.0, 0.0, 16, 9.5) == np.inf  # nothing to judge by
    assert plausible_gain(np.nan, 0.001, 16, 9.5) == np.inf


@pytest.fixture(scope="module")
def normal_step():
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), PAR, StraightEfficiency(), iterations=1,
                        cycles=8, progress=False)
    return opt.step(P0, np.random.default_rng(0))


@pytest.mark.slow
def test_a_normal_step_is_not_shortened(normal_step):
    _, rec = normal_step
    assert rec.step_note == ""
    gain = rec.predicted_next - rec.predicted_objective
    assert 0 < gain < plausible_gain(rec.measured_objective, rec.measured_se, 8, rec.mahalanobis_limit)


@pytest.mark.slow
def test_an_implausible_predicted_gain_shortens_the_step_and_is_recorded(normal_step):
    """An objective with a cliff just beyond the trial: the model's full step lands past it and predicts a
    gain of about 1e3, far beyond the trial's scale (~1e-3); the step is halved until the prediction is
    plausible, and the record says why."""
    p_normal, rec_normal = normal_step
    cliff = 0.5 * (rec_normal.predicted_objective + rec_normal.predicted_next)
    straight = StraightEfficiency()

    def with_cliff(net, cost):
        value = straight(net, cost)
        return np.where(value > cliff, 1e3, value)

    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), PAR, CustomObjective(with_cliff, name="cliff"),
                        iterations=1, cycles=8, progress=False)
    p_next, rec = opt.step(P0, np.random.default_rng(0))
    assert rec.measured_objective == pytest.approx(rec_normal.measured_objective)  # the same trial
    assert "IMPLAUSIBLE_GAIN_FACTOR" in rec.step_note and "shortened" in rec.step_note
    assert rec.predicted_next - rec.predicted_objective <= plausible_gain(
        rec.measured_objective, rec.measured_se, 8, rec.mahalanobis_limit)
    assert rec.step_size < rec_normal.step_size
    assert np.linalg.norm(p_next - P0) < np.linalg.norm(p_normal - P0)
    assert json.loads(json.dumps(rec.to_dict()))["step_note"] == rec.step_note  # saved with the checkpoint
