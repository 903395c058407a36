"""Atomic writes: an interrupted or failed write never leaves a truncated file behind.

A run that is interrupted, or fails half-way, must never leave a truncated
result, checkpoint or model file behind (DESIGN.md §5: "a failed trial ...
never corrupts saved results"). :func:`atomic_writer`, :func:`atomic_write`
and :func:`atomic_path` write to a temporary file in the target's directory,
flush and ``fsync`` it, and ``os.replace`` it onto the target, which is atomic
on POSIX and Windows. On any error (including ``KeyboardInterrupt``) the
target is left as it was and the temporary file is removed. Only a hard kill
(SIGKILL, power loss) can leave a temporary file behind; it is a hidden file
named ``.<stem>-<random>.tmp<suffix>``.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path

__all__ = ["atomic_path", "atomic_writer", "atomic_write"]


def _fsync_dir(directory: Path) -> None:
    """Make the rename itself durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path):
    """Context manager yielding a temporary ``Path`` to write; on success it replaces ``path``.

    For writers that want a file name rather than a file object
    (``Figure.savefig``, which picks the format from the suffix, so the
    temporary name keeps ``path``'s suffix). The temporary file is created
    (empty, with the usual permissions under the umask, or the existing
    target's permissions) in ``path``'s directory, which must exist. On leaving
    the block normally it is fsynced and moved onto ``path`` with
    ``os.replace``; if the block raises, the target is untouched and the
    temporary file is removed. A symbolic link at ``path`` is followed (the file
    it points to is replaced).

    Parameters
    ----------
    path : path-like
        The file to replace (its directory must exist).

    Yields
    ------
    pathlib.Path
        The temporary file to write, in ``path``'s directory, with its suffix.
    """
    path = Path(os.fspath(path))
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    directory = path.parent
    mode = None
    with contextlib.suppress(OSError):
        mode = os.stat(path).st_mode & 0o7777
    while True:
        tmp = directory / f".{path.stem}-{secrets.token_hex(6)}.tmp{path.suffix}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:  # pragma: no cover - 48 random bits collided
            continue
        os.close(fd)
        break
    try:
        if mode is not None:
            os.chmod(tmp, mode)
        yield tmp
        fd = os.open(tmp, os.O_RDWR)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(directory)


@contextlib.contextmanager
def atomic_writer(path, mode: str = "w", *, encoding: str = "utf-8", newline: str | None = None):
    """Context manager yielding an open file whose content replaces ``path`` atomically on success.

    ``mode`` is ``"w"`` (text, ``encoding`` and ``newline`` as for ``open``)
    or ``"wb"`` (bytes). See :func:`atomic_path` for what happens on errors::

        with atomic_writer("out.csv", newline="") as fh:
            csv.writer(fh).writerows(rows)

    Parameters
    ----------
    path : path-like
        The file to replace (its directory must exist).
    mode : str
        ``"w"`` (text) or ``"wb"`` (bytes).
    encoding : str
        The text encoding (text mode).
    newline : str, optional
        As for :func:`open` (text mode; ``""`` for the csv module).

    Yields
    ------
    file object
        The open temporary file.

    Raises
    ------
    ValueError
        ``mode`` is not ``"w"`` or ``"wb"``.
    """
    if mode not in ("w", "wt", "wb"):
        raise ValueError(f"atomic_writer: mode must be 'w' (text) or 'wb' (bytes), got {mode!r}")
    with atomic_path(path) as tmp:
        if "b" in mode:
            with open(tmp, "wb") as fh:
                yield fh
        else:
            with open(tmp, "w", encoding=encoding, newline=newline) as fh:
                yield fh


def atomic_write(path, data: str | bytes, *, encoding: str = "utf-8") -> None:
    """Write ``data`` (text, encoded with ``encoding``, or bytes) to ``path`` atomically.

    Parameters
    ----------
    path : path-like
        The file to replace (its directory must exist).
    data : str or bytes
        The whole content.
    encoding : str
        The encoding of text ``data``.

    Raises
    ------
    TypeError
        ``data`` is neither text nor bytes.
    """
    if isinstance(data, str):
        data = data.encode(encoding)
    elif not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"atomic_write: data must be str or bytes, got {type(data).__name__}")
    with atomic_writer(path, "wb") as fh:
        fh.write(data)
