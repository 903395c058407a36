"""Where a hardware trial's data is written: numbered files, a name pattern, a fallback when saving fails.

Internal to :class:`geogait.sources.hardware.source.HardwareTrialSource`,
which inherits :class:`_TrialFiles`; the behaviour (file names, the
fallback directory, :class:`~geogait.sources.hardware.report.TrialSaveWarning`)
is documented there.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Callable

from geogait.sources.hardware.report import ABORTED_SUFFIX, TrialSaveWarning

__all__: list[str] = []


class _TrialFiles:
    """File naming and fail-safe saving of a source with ``save_dir``, ``save_path``, ``fallback_dir``, ``_trial``."""

    save_dir: Path | None
    save_path: str | None
    fallback_dir: Path
    _trial: int

    def _paths(self) -> tuple[Path | None, Path | None]:
        """(complete, aborted) file names of the next trial."""
        if self.save_dir is not None:
            k = self._trial
            while True:
                done = self.save_dir / f"trial_{k:04d}.npz"
                aborted = self.save_dir / f"trial_{k:04d}{ABORTED_SUFFIX}"
                if not done.exists() and not aborted.exists():
                    self._trial = k + 1
                    return done, aborted
                k += 1
        if self.save_path is not None:
            name = self.save_path.format(trial=self._trial)
            self._trial += 1
            done = Path(name)
            stem = done.name[:-4] if done.name.endswith(".npz") else done.name
            return done, done.with_name(stem + ABORTED_SUFFIX)
        self._trial += 1
        return None, None

    def _fallback_path(self, path: Path) -> Path:
        """A free name in ``fallback_dir`` for ``path``'s file (keeps ``.npz``/``.aborted.npz``)."""
        name = path.name
        suffix = next((s for s in (ABORTED_SUFFIX, ".npz") if name.endswith(s)), "")
        base = name[:len(name) - len(suffix)] if suffix else name
        k = 0
        while True:
            candidate = self.fallback_dir / (f"{base}{suffix}" if k == 0 else f"{base}-{k}{suffix}")
            if not candidate.exists():
                return candidate
            k += 1

    def _save(self, path: Path, write: Callable[[Path], None]) -> tuple[Path | None, str | None]:
        """Write with ``write(path)``; on failure, to the fallback location. (saved path, error)."""
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write(path)
            return path, None
        except OSError as exc:
            error = f"saving to {path} failed ({type(exc).__name__}: {exc})"
        fallback = self._fallback_path(path)
        try:
            fallback.parent.mkdir(parents=True, exist_ok=True)
            write(fallback)
        except OSError as exc:
            error += f"; the fallback {fallback} failed too ({type(exc).__name__}: {exc})"
            warnings.warn(TrialSaveWarning(f"HardwareTrialSource: {error}; the trial's data is NOT "
                                           f"on disk"), stacklevel=3)
            return None, error
        warnings.warn(TrialSaveWarning(f"HardwareTrialSource: {error}; saved to {fallback} instead"),
                      stacklevel=3)
        return fallback, error
