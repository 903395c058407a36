"""Suite-wide settings and the fixtures several test modules share.

Under pytest-xdist (the README's test command runs ``-n auto``) each worker
keeps its BLAS to one thread, so that two workers on a 2-core machine do not
oversubscribe it. This is a speed setting only: no test depends on the
thread count. It must be set before NumPy loads its BLAS, hence here at import
(and nothing here imports NumPy or geogait at module level).

The shared fixtures (issue 26, item 8) build, once per test process, what
several modules used to rebuild each for itself: the fitted 12-cycle trial of
the 3-link swimmer, its model file, a trial CSV as ``geogait simulate`` writes
it, a one-iteration optimiser checkpoint and a finished one-iteration
``geogait optimize`` run. The built objects are session-scoped and private
(``_..._once``); each test gets its own copy (a deep copy of an object, a copy
of a file or folder in its ``tmp_path``), so a test that changes what it got
cannot change what the next test sees.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import shutil
from pathlib import Path

import pytest

if os.environ.get("PYTEST_XDIST_WORKER"):
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

#: The shared trial: the 3-link Purcell swimmer on its x-extremal gait, 12 noisy cycles, seed 0.
TRIAL_CYCLES, TRIAL_SEED = 12, 0
#: The shared ``geogait simulate`` CSV: 20 cycles, seed 1 (the default 3-link swimmer, with cost).
CSV_ARGS = ("simulate", "--cycles", "20", "--seed", "1", "--quiet")
#: The shared ``geogait optimize`` run (resume it with ``RUN_ARGS + ("--iterations", "2", "--resume")``).
RUN_ARGS = ("optimize", "--cycles", "8", "--bumps", "4", "--seed", "0", "--quiet")
#: The shared Python run: 3-link swimmer, EllipseBumps(2, 10) from its reciprocal start, 10 cycles, seed 0.
CHECKPOINT_BUMPS, CHECKPOINT_CYCLES, CHECKPOINT_SEED = 10, 10, 0


def swimmer_trial_fresh():
    """The shared trial, built anew (``simulate_gait(...).trajectory()``)."""
    import numpy as np

    from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait, simulate_gait

    return simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), TRIAL_CYCLES,
                         np.random.default_rng(TRIAL_SEED)).trajectory()


@pytest.fixture(scope="session")
def _swimmer_trial_once():
    return swimmer_trial_fresh()


@pytest.fixture
def swimmer_trial(_swimmer_trial_once):
    """A copy of the 12-cycle trial of the 3-link swimmer on its x-extremal gait (seed 0), with its power."""
    return copy.deepcopy(_swimmer_trial_once)


@pytest.fixture(scope="session")
def _swimmer_fit_once(_swimmer_trial_once):
    from geogait.models.fitting import fit_models

    return fit_models(_swimmer_trial_once)


@pytest.fixture
def swimmer_fit(_swimmer_fit_once):
    """A copy of ``fit_models(swimmer_trial)``."""
    return copy.deepcopy(_swimmer_fit_once)


@pytest.fixture(scope="session")
def _swimmer_model_file_once(_swimmer_fit_once, tmp_path_factory):
    from geogait.models.modelfile import save_models

    path = tmp_path_factory.mktemp("shared-model") / "model.npz"
    save_models(_swimmer_fit_once, path)
    return path


@pytest.fixture
def swimmer_model_file(_swimmer_model_file_once, tmp_path):
    """A copy, in the test's ``tmp_path``, of the model file of ``swimmer_fit`` (``save_models``)."""
    path = tmp_path / _swimmer_model_file_once.name
    shutil.copyfile(_swimmer_model_file_once, path)
    return path


def _cli(argv):
    from geogait.cli.app import main

    code = main(list(argv))
    assert code == 0, f"geogait {' '.join(argv)} exited {code}"


@pytest.fixture(scope="session")
def _simulated_csv_once(tmp_path_factory):
    path = tmp_path_factory.mktemp("shared-csv") / "trial.csv"
    _cli(CSV_ARGS + ("--out", str(path)))
    return path


@pytest.fixture
def simulated_csv(_simulated_csv_once, tmp_path):
    """A copy, in ``tmp_path``, of the CSV ``geogait simulate --cycles 20 --seed 1`` writes (with cost)."""
    path = tmp_path / _simulated_csv_once.name
    shutil.copyfile(_simulated_csv_once, path)
    return path


@dataclasses.dataclass(frozen=True)
class SharedRun:
    """A finished run: the arguments it was started with and the folder (a copy) it wrote."""

    argv: tuple
    folder: Path


@pytest.fixture(scope="session")
def _cli_optimize_run_once(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shared-run") / "run"
    _cli(RUN_ARGS + ("--iterations", "1", "--out", str(folder)))
    return folder


@pytest.fixture
def cli_optimize_run(_cli_optimize_run_once, tmp_path):
    """A copy, in ``tmp_path / "run"``, of a finished one-iteration ``geogait optimize`` run and its arguments."""
    folder = tmp_path / "run"
    shutil.copytree(_cli_optimize_run_once, folder)
    return SharedRun(RUN_ARGS, folder)


def checkpoint_optimizer(checkpoint, iterations=1):
    """The shared Python run's optimiser, writing ``checkpoint``; run it with ``.run(start, seed=0)``."""
    from geogait.optimize.objectives import StraightEfficiency
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.sources.runners import SimulatedTrialSource
    from geogait.systems import PurcellSwimmer

    par = EllipseBumps(2, CHECKPOINT_BUMPS)
    opt = GaitOptimizer(SimulatedTrialSource(PurcellSwimmer(3)), par, StraightEfficiency(), iterations=iterations,
                        cycles=CHECKPOINT_CYCLES, progress=False, checkpoint=checkpoint)
    return opt, par, par.reciprocal([0, 1], 1.0)


@pytest.fixture(scope="session")
def _checkpoint_once(tmp_path_factory):
    path = tmp_path_factory.mktemp("shared-checkpoint") / "ck.json"
    opt, _, start = checkpoint_optimizer(path)
    opt.run(start, seed=CHECKPOINT_SEED)
    return path


@pytest.fixture
def optimizer_checkpoint(_checkpoint_once, tmp_path):
    """(path, payload): a copy in ``tmp_path`` of a one-iteration run's checkpoint (see ``checkpoint_optimizer``)."""
    path = tmp_path / _checkpoint_once.name
    shutil.copyfile(_checkpoint_once, path)
    trials = _checkpoint_once.with_name(_checkpoint_once.name + ".trials")  # the run's saved trials
    if trials.is_dir():
        shutil.copytree(trials, path.with_name(path.name + ".trials"))
    return path, json.loads(path.read_text())
