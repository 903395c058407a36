"""The output folder of a command: its lock, stale temporary files, and gait files written there."""

from __future__ import annotations

import contextlib
import os
import re
import socket
import sys
from pathlib import Path

from geogait.errors import InputError
from geogait.cli.checks import _require_finite
from geogait.cli.exitcodes import CommandFailed, OutputLocked

__all__ = ['remove_stale_temp_files', 'output_lock', 'LOCK_FILE_NAME', 'TEMP_FILE_PATTERN', 'TEMP_SEARCH_DEPTH', 'TEMP_SEARCH_ENTRIES']

#: Lock file of an output folder in use (holds the writer's pid and host).
LOCK_FILE_NAME = ".geogait.lock"


def _read_lock(lock: Path):
    """``(pid, host)`` recorded in a lock file, or ``(None, None)`` if it is empty or unreadable."""
    try:
        with open(lock, encoding="utf-8", errors="replace") as fh:
            fields = fh.read(256).split()
        return int(fields[0]), (fields[1] if len(fields) > 1 else None)
    except (OSError, ValueError, IndexError):
        return None, None


#: The name :func:`geogait.data.fileio.atomic_path` gives a temporary file: ``.<stem>-<12 hex digits>.tmp<suffix>``.
TEMP_FILE_PATTERN = re.compile(r"\A\..*-[0-9a-f]{12}\.tmp(\.[^./\\]+)?\Z")


#: Folder levels below an output folder searched for stale temporary files: the output folder, its stage
#: folders (``before/``, ``after/`` of a coverage run) and their checkpoints' ``.trials/`` folders.
TEMP_SEARCH_DEPTH = 3


#: Most directory entries looked at in that search (a huge folder is not walked whole at every run).
TEMP_SEARCH_ENTRIES = 100_000


def remove_stale_temp_files(folder, *, before: float) -> list:
    """Delete geogait's own temporary files in ``folder`` that are older than ``before``; returns their paths.

    A write through :mod:`geogait.data.fileio` goes to a temporary file that is
    renamed onto the target, or removed if the write fails or is interrupted;
    only a hard kill (SIGKILL, a power cut) leaves one behind. The next run
    that takes the folder's lock (:func:`output_lock`) calls this: no other
    geogait run can be writing there then, so a temporary file last modified
    before the lock was taken is stale. Only regular files whose names match
    :data:`TEMP_FILE_PATTERN` are removed (never a symbolic link, never
    another program's file), in ``folder`` and up to
    :data:`TEMP_SEARCH_DEPTH` levels below it (looking at no more than
    :data:`TEMP_SEARCH_ENTRIES` entries).

    Parameters
    ----------
    folder : str or os.PathLike
        The output folder.
    before : float
        A time (``time.time()`` seconds): files modified at or after it are kept.

    Returns
    -------
    list of Path
        The files removed.

    Raises
    ------
    None
        Files that cannot be read or removed are left alone.
    """
    import stat

    removed, seen = [], 0
    pending = [(Path(folder), 0)]
    while pending and seen < TEMP_SEARCH_ENTRIES:
        here, depth = pending.pop()
        try:
            entries = list(os.scandir(here))
        except OSError:
            continue
        for entry in entries:
            seen += 1
            if seen > TEMP_SEARCH_ENTRIES:
                break
            try:
                info = entry.stat(follow_symlinks=False)
            except OSError:
                continue
            if stat.S_ISDIR(info.st_mode):
                if depth + 1 <= TEMP_SEARCH_DEPTH:
                    pending.append((Path(entry.path), depth + 1))
            elif stat.S_ISREG(info.st_mode) and TEMP_FILE_PATTERN.match(entry.name) and info.st_mtime < before:
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def _file_lock(path: Path):
    """A non-blocking :class:`filelock.FileLock` on ``path`` (an OS lock, ``flock``), without the soft
    fallback where the filelock version offers it (a soft lock is the stale-lock race this avoids)."""
    import filelock

    try:
        return filelock.FileLock(str(path), timeout=0, fallback_to_soft=False)
    except TypeError:  # an older filelock has no soft fallback to switch off
        return filelock.FileLock(str(path), timeout=0)


def _refused(folder: Path, lock: Path, left) -> OutputLocked:
    """The :class:`OutputLocked` of a folder whose lock another process holds (naming it if it can be read)."""
    pid, host = _read_lock(lock)
    if pid is None:
        pid, host = left
    here = host is None or host == socket.gethostname()
    who = ("a process whose lock cannot be read" if pid is None else
           f"process {pid}" + ("" if here else f" on host {host}"))
    return OutputLocked(f"{folder} is in use by another geogait run ({who}; lock file {lock}). Wait for it "
                        f"to finish or choose another --out; if no geogait run is writing there, delete "
                        f"{lock}")


def _take(folder: Path, lock: Path):
    """Take the OS lock of ``lock``; returns the held :class:`filelock.FileLock` and what the file said before."""
    import filelock

    left = _read_lock(lock)  # a previous holder's "<pid> <host>", read before this process opens the file
    held = _file_lock(lock)
    try:
        held.acquire(timeout=0)
    except filelock.Timeout:
        raise _refused(folder, lock, left) from None
    except OSError as exc:
        raise InputError(f"cannot create the lock file {lock} in the output folder: {exc.strerror}; "
                         "choose a writable --out") from None
    try:  # the lock file says who holds it (for the message of a refused second run)
        fd = os.open(lock, os.O_WRONLY | os.O_TRUNC)
    except FileNotFoundError:  # the previous holder removed the file as this process locked it: not ours
        held.release()
        raise _refused(folder, lock, left) from None
    try:
        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
    finally:
        os.close(fd)
    return held, left


@contextlib.contextmanager
def output_lock(folder, *, command: str = "geogait", note=None):
    """Hold the OS lock of ``folder/.geogait.lock`` while the block runs; :class:`OutputLocked` if another run holds it.

    The lock is a :class:`filelock.FileLock` (``flock`` on an open file):
    the kernel decides between two racing writers, and the lock dies with its
    process, so a run that was killed (even with SIGKILL) never blocks the
    next one, and there is no stale-lock takeover to race over. The file
    holds ``"<pid> <host>"`` of the holder, for the message of a refused
    run. A lock file that a killed run left behind is reused, and ``note``
    (default: a line on stderr) says so. On leaving (also after Ctrl-C or
    SIGTERM, which unwind to here), the lock file is removed while still
    locked and then released, and the folder too if this call created it
    and it is empty. Once the lock is taken, the temporary files of earlier
    runs that were killed before they could remove them are deleted
    (:func:`remove_stale_temp_files`), with a note.

    Parameters
    ----------
    folder : str or os.PathLike
        The output folder (created if missing).
    command : str, default "geogait"
        The command, for the default note (``geogait CMD: note: ...``).
    note : callable, optional
        ``note(message)`` for what the lock did (a lock file reused, temporary files removed).

    Yields
    ------
    Path
        The lock file.

    Raises
    ------
    OutputLocked
        If another process holds the lock (exit code 2).
    InputError
        If the lock file cannot be created (a folder that is not writable).
    """
    import time

    folder = Path(folder)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK_FILE_NAME
    note = note or (lambda msg: print(f"geogait {command}: note: {msg}", file=sys.stderr, flush=True))
    try:
        held, (left_pid, _) = _take(folder, lock)
    except BaseException:
        if created:  # a command that failed before writing leaves no empty folder behind
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
    try:
        if left_pid is not None and left_pid != os.getpid():
            note(f"took over the stale lock {lock} of process {left_pid}, which no longer holds it")
        try:
            taken = os.stat(lock).st_mtime  # the file system's clock, as the temporary files' times
        except OSError:  # pragma: no cover - the lock file vanished at once
            taken = time.time()
        stale = remove_stale_temp_files(folder, before=min(taken, time.time()))
        if stale:
            shown = ", ".join(p.name for p in stale[:3]) + (f" and {len(stale) - 3} more" if len(stale) > 3 else "")
            note(f"removed {len(stale)} temporary file{'s' if len(stale) > 1 else ''} that an interrupted earlier "
                 f"run left in {folder} ({shown})")
        yield lock
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)  # removed while still locked: a process that opens it now finds another file
        held.release()
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()


def _output_folder(args):
    """The folder a command writes into (and locks), or None (``simulate`` and ``plan`` write one file atomically)."""
    return None if args.command in ("simulate", "plan") or not getattr(args, "out", None) else Path(args.out)


def _write_gait(path, par, p, **extra):
    """Write a gait file (JSON: parametrization, params and ``extra`` notes), atomically.

    The parameters and every number in ``extra`` must be finite: a gait file
    with NaN could not be played, and a NaN note is a result that could not
    be computed (:class:`CommandFailed`, exit 1, nothing written).
    """
    import numpy as np

    from geogait.data.fileio import write_json
    from geogait.optimize.parametrize import parametrization_to_dict

    p = np.asarray(p, dtype=float)
    if not np.all(np.isfinite(p)):
        raise CommandFailed(f"cannot write the gait file {path}: the computed gait parameters came out NaN or "
                            "infinite (the model of the trial gave no usable step)")
    _require_finite(extra, f"cannot write the gait file {path}")
    spec = {"parametrization": parametrization_to_dict(par), "params": p.tolist(), **extra}
    write_json(path, spec, indent=1, nonfinite="error")
