"""Model files without pickle: exact round trips, and crafted files that cannot run code."""

import dataclasses
import io
import os
import pickle
import zipfile

import numpy as np
import pytest

from geogait.data.fileio import FileFormatError, StateTypeError, load_state, save_state
from geogait.models.modelfile import MODEL_FILE_NAME, load_models, readers, save_models
from geogait.models.fitting import FittedModels, fit_models
from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait, simulate_gait
from geogait.data.trajectory import Trajectory


class MakesMarker:
    """Unpickling this object creates the directory ``path``: a stand-in for arbitrary code."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (os.mkdir, (self.path,))


@pytest.fixture(scope="module")
def trials():
    sw, gait = PurcellSwimmer(3), purcell_x_extremal_gait()
    return [simulate_gait(sw, gait, cycles, np.random.default_rng(seed)).trajectory()
            for cycles, seed in ((12, 0), (8, 1))]


@pytest.fixture(scope="module")
def fitted(trials):
    return fit_models(trials[0])


@pytest.fixture
def model_file(fitted, tmp_path):
    path = tmp_path / MODEL_FILE_NAME
    save_models(fitted, path)
    return path


def test_round_trip_predicts_bit_identically_on_a_new_trial(fitted, model_file, trials):
    loaded = load_models(model_file)
    new = trials[1]
    assert np.array_equal(loaded.phase_of(new), fitted.phase_of(new))
    xi_a, cost_a = loaded.predict(new)
    xi_b, cost_b = fitted.predict(new)
    assert np.array_equal(xi_a, xi_b) and np.array_equal(cost_a, cost_b)
    phase = fitted.phase_of(new)
    assert np.array_equal(loaded.velocity_baseline.predict(phase), fitted.velocity_baseline.predict(phase))
    assert np.array_equal(loaded.cost_baseline.predict(phase), fitted.cost_baseline.predict(phase))
    phi = np.linspace(-3, 40, 101)
    assert np.array_equal(loaded.gait.covariance_at(phi), fitted.gait.covariance_at(phi))
    assert np.array_equal(loaded.gait.theta_dot(phi), fitted.gait.theta_dot(phi))
    assert np.array_equal(loaded.channels, fitted.channels) and loaded.channels.dtype == fitted.channels.dtype
    assert np.array_equal(loaded.phase, fitted.phase)
    for f in dataclasses.fields(FittedModels):  # every field came back, of the same type
        assert type(getattr(loaded, f.name)) is type(getattr(fitted, f.name)), f.name


def test_none_fields_round_trip(trials, tmp_path):
    tr = trials[0]
    no_cost = fit_models(Trajectory(t=tr.t, r=tr.r, g=tr.g))
    assert no_cost.metric is None and no_cost.cost_baseline is None
    save_models(no_cost, tmp_path / "m.npz")
    loaded = load_models(tmp_path / "m.npz")
    assert loaded.metric is None and loaded.cost_baseline is None
    assert np.array_equal(loaded.predict(trials[1])[0], no_cost.predict(trials[1])[0])


def test_the_file_is_plain_arrays_and_json(model_file):
    with zipfile.ZipFile(model_file) as zf:
        names = zf.namelist()
    assert "__state__.npy" in names and all(n == "__state__.npy" or n[0] == "a" for n in names)
    with np.load(model_file, allow_pickle=False) as npz:  # every member loads with pickle disabled
        assert all(npz[k].dtype.kind in "biufcU" for k in npz.files)


def test_save_models_refuses_other_objects(fitted, tmp_path):
    with pytest.raises(StateTypeError, match="expected FittedModels"):
        save_models({"phaser": fitted.phaser}, tmp_path / "m.npz")
    odd = dataclasses.replace(fitted, extra={"notes": object()})
    with pytest.raises(StateTypeError, match=r"FittedModels.extra\['notes'\] is a object"):
        save_models(odd, tmp_path / "m.npz")
    assert not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize("name", ["model.pkl", "model.npz"])
def test_a_crafted_pickle_cannot_run_code(tmp_path, name):
    payload = pickle.dumps({"format": "geogait-fitted-models-1", "models": MakesMarker(tmp_path / "marker")})
    probe = tmp_path / "probe"
    pickle.loads(pickle.dumps(MakesMarker(probe)))  # such a payload does run code when unpickled ...
    assert probe.is_dir()
    crafted = tmp_path / name
    crafted.write_bytes(payload)
    with pytest.raises(FileFormatError, match=r"is a pickle .*format changed.*re-run `geogait fit`"):
        load_models(crafted)
    assert not (tmp_path / "marker").exists()  # ... but load_models never unpickles it


def _rewrite(model_file, out, replace: dict):
    """Copy the zip ``model_file`` to ``out`` with some members' bytes replaced."""
    with zipfile.ZipFile(model_file) as src, zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            dst.writestr(name, replace.get(name, src.read(name)))


def test_an_object_array_in_a_model_file_cannot_run_code(model_file, tmp_path):
    marker = tmp_path / "marker"
    evil = np.empty(3, dtype=object)
    evil[:] = [MakesMarker(marker)] * 3
    buf = io.BytesIO()
    np.save(buf, evil, allow_pickle=True)
    crafted = tmp_path / "crafted.npz"
    _rewrite(model_file, crafted, {"a0.npy": buf.getvalue()})
    with pytest.raises(FileFormatError, match="crafted.npz"):
        load_models(crafted)
    assert not marker.exists()


@pytest.mark.parametrize("keep", [0.2, 0.5, 0.9])
def test_a_truncated_model_file_is_refused_naming_it(model_file, tmp_path, keep):
    data = model_file.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(FileFormatError, match=r"model file .*cut\.npz'"):
        load_models(cut)


def _edited(model_file, tmp_path, edit):
    state = load_state(model_file)
    edit(state)
    path = tmp_path / "edited.npz"
    save_state(path, state)
    return path


def _set(keys, value):
    def edit(state):
        node = state
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return edit


@pytest.mark.slow
@pytest.mark.parametrize("edit, match", [
    (_set(["fields", "phaser", "value", "kind"], "builtins.eval"), "unknown kind 'builtins.eval'"),
    (_set(["fields", "connection", "value", "kind"], "os.system"), "unknown kind 'os.system'"),
    (_set(["fields", "phaser", "value", "config", "order"], "ten"), "invalid Phaser at phaser"),
    (_set(["fields", "gait", "value", "period"], [1.0]), "invalid GaitEstimate at gait"),
    (_set(["fields", "gait", "type"], "module"), "malformed entry at gait"),
    (_set(["fields", "channels", "value"], "0"), "where an array was expected at channels"),
    (_set(["fields", "group", "value"], {"name": "SE7"}), "unknown group"),
    (_set(["fields", "backdoor"], {"type": "none"}), "fields \\['backdoor'\\]"),
    (_set(["version"], 2), "model-file version 2"),
    (_set(["format"], "something-else"), "not a model file"),
    (lambda s: s["fields"].pop("gait"), "lacks the field 'gait'"),
    (_set(["fields", "connection", "value", "fitted", "local"], np.zeros((2, 2, 2))), "invalid"),
])
def test_edited_model_files_are_refused(model_file, tmp_path, edit, match):
    with pytest.raises(FileFormatError, match=match):
        load_models(_edited(model_file, tmp_path, edit))


def test_objects_are_rebuilt_only_through_the_whitelist():
    table = readers()
    assert {"FourierSeries", "Phaser", "GaitEstimate", "PhaseAverageModel"} <= set(table)
    assert all(callable(f) for f in table.values())
    assert not any("." in kind for kind in table)  # kinds are names in a table, not import paths


def test_a_foreign_file_is_refused(tmp_path):
    (tmp_path / "notes.npz").write_text("hello")
    with pytest.raises(FileFormatError, match="not a geogait model file"):
        load_models(tmp_path / "notes.npz")
    save_state(tmp_path / "state.npz", {"kind": "Something"})
    with pytest.raises(FileFormatError, match="not a model file"):
        load_models(tmp_path / "state.npz")
