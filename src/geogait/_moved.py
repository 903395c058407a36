"""Old import paths of modules that moved into subpackages (issue 26), kept for a deprecation period.

``import geogait.trajectory`` still works and gives :mod:`geogait.data.trajectory`
itself (the same module object, so ``isinstance`` checks agree), with a
:class:`DeprecationWarning` naming the new path. The table is data only: this
module imports nothing of geogait, and an old name is resolved only when
someone imports it.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: Old module path -> the module that now holds its public names. Listed in the README too.
MOVED: dict[str, str] = {
    "geogait.groups": "geogait.lie",
    "geogait.fileio": "geogait.data.fileio",
    "geogait.trajectory": "geogait.data.trajectory",
    "geogait.midline": "geogait.data.midline",
    "geogait.recording": "geogait.data.recording",
    "geogait.sanity": "geogait.data.sanity",
    "geogait.spectra": "geogait.data.spectra",
    "geogait.measure": "geogait.data.measure",
    "geogait.fourier": "geogait.phase.fourier",
    "geogait.periodic": "geogait.phase.periodic",
    "geogait.gait": "geogait.phase.gait",
    "geogait.pipeline": "geogait.models.fitting",
    "geogait.modelfile": "geogait.models.modelfile",
    "geogait.validation": "geogait.models.validation",
    "geogait.geometry.derivatives": "geogait.models.derivatives",
    "geogait.predict": "geogait.optimize.predict",
    "geogait.trials": "geogait.optimize.trials",
    "geogait.steps": "geogait.optimize.steps",
    "geogait.command_map": "geogait.optimize.command_map",
    "geogait.objectives": "geogait.optimize.objectives",
    "geogait.parametrize": "geogait.optimize.parametrize",
    "geogait.oracle": "geogait.optimize.oracle",
    "geogait.runners": "geogait.sources",
    "geogait.mujoco_source": "geogait.sources.mujoco",
    "geogait.hardware": "geogait.sources.hardware",
    "geogait.plotting": "geogait.viz.plotting",
    "geogait.report": "geogait.viz.report",
    "geogait.demo": "geogait.cli.demo",
}


class _MovedLoader(importlib.abc.Loader):
    """Loads an old path as the module at its new path (the same object)."""

    def __init__(self, old: str, new: str):
        self.old, self.new = old, new
        self._real_spec = None

    def create_module(self, spec):
        warnings.warn(f"{self.old} moved to {self.new}; import it from there "
                      f"(the old path will be removed in a later release)", DeprecationWarning, stacklevel=2)
        module = importlib.import_module(self.new)
        self._real_spec = module.__spec__
        return module

    def exec_module(self, module) -> None:
        module.__spec__ = self._real_spec  # the import machinery stamped the old name's spec on it


class _MovedFinder(importlib.abc.MetaPathFinder):
    """Finds the old paths of :data:`MOVED` (and nothing else)."""

    def find_spec(self, fullname, path=None, target=None):
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, _MovedLoader(fullname, new))


def install() -> None:
    """Put the finder of old paths on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
