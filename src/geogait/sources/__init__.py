"""Trial sources: where the optimiser's trials come from (a simulator, recorded files, MuJoCo, a robot).

Every source has ``run(gait, cycles, rng=None, *, seed=None) -> Trajectory``
(:class:`TrialSource`, :mod:`geogait.sources.base`):

- :class:`SimulatedTrialSource` (:mod:`.simulated`): a plant driven along a noisy copy of the gait (eq. 2.18);
- :class:`RecordedTrialSource` (:mod:`.recorded`): trials recorded elsewhere, files or Trajectories;
- :class:`~geogait.sources.mujoco.MuJoCoTrialSource` (:mod:`.mujoco`, needs the ``mujoco`` package);
- :class:`HardwareTrialSource` (:mod:`.hardware`): a robot, through two callables.

The names are imported on first use, so ``import geogait.sources`` imports neither MuJoCo nor the
hardware loop's threads.
"""

import importlib

__all__ = ["TrialSource", "SimulatedTrialSource", "SimulatedTrialError", "RecordedTrialSource",
           "RecordedTrialsExhausted", "HardwareTrialSource", "MuJoCoTrialSource"]

_HOMES = {
    "TrialSource": "geogait.sources.base",
    "SimulatedTrialSource": "geogait.sources.simulated",
    "SimulatedTrialError": "geogait.sources.simulated",
    "RecordedTrialSource": "geogait.sources.recorded",
    "RecordedTrialsExhausted": "geogait.sources.recorded",
    "HardwareTrialSource": "geogait.sources.hardware.source",
    "MuJoCoTrialSource": "geogait.sources.mujoco",
}


def __getattr__(name):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'geogait.sources' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
