"""The one error path of the command line: classifying failures, SIGTERM, the start-up test hook."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from pathlib import Path

from geogait.errors import GeogaitError, InputError
from geogait.cli.checks import _short
from geogait.cli.exitcodes import CommandFailed, EXIT_FAILED, EXIT_USAGE, OutputLocked

__all__ = ['Terminated', 'STARTUP_HANDSHAKE_ENV']

#: Internal test hook, not a user setting. Only honoured when the environment variable is set (and
#: non-empty); nothing in geogait sets it, only ``tests/test_cli_safety.py`` does, in the environment of
#: a child process. Its value is ``"R,W"``, two file descriptors the child inherited: at the very start
#: of :func:`main`, before the numerical stack is imported, ``main`` writes one line to W, closes it,
#: and blocks reading one byte from R, so the test can send SIGINT at a point of start-up it knows,
#: without timing (and check the exit code 130). A malformed value is bad input (exit 2). Unset, the
#: hook costs one ``os.environ`` lookup and does nothing.
STARTUP_HANDSHAKE_ENV = "GEOGAIT_STARTUP_HANDSHAKE"


def _startup_handshake() -> None:
    """The test hook of :data:`STARTUP_HANDSHAKE_ENV` (no effect unless it is set)."""
    spec = os.environ.get(STARTUP_HANDSHAKE_ENV)
    if not spec:
        return
    try:
        rfd, wfd = (int(v) for v in spec.split(","))
    except ValueError:
        raise InputError(f"{STARTUP_HANDSHAKE_ENV} must be two file descriptors 'R,W', got {spec!r}") from None
    os.write(wfd, b"starting\n")
    os.close(wfd)
    os.read(rfd, 1)  # blocks until the test writes a byte or closes its end
    os.close(rfd)


def _command_warning(command: str):
    """``warnings.showwarning`` for a command: a warning is one line on stderr, ``geogait CMD: warning: ...``."""
    from geogait.phase.phaser import PhasePeriodWarning

    def show(message, category, filename, lineno, file=None, line=None):
        hint = (" (here: --expected-period with the cycle's period in seconds, and --section-channel on a joint "
                "at that period)" if issubclass(category, PhasePeriodWarning) else "")
        print(f"geogait {command}: warning: {_short(str(message), 600)}{hint}", file=sys.stderr, flush=True)
    return show


#: Functions that read input files: a MemoryError or OverflowError raised under one of them comes from
#: what a file declares (a crafted size, an absurd number), so it is an input fault (exit 2), not a
#: computation that failed. geogait's readers by name, and the NumPy, SciPy and standard-library
#: modules that parse npy/npz, MATLAB, zip, JSON and CSV files by the ends of their file names.
_READER_FUNCTIONS = frozenset({
    "read_json", "load_state", "load_npz", "from_csv", "load_trial", "_read_trial", "read_points", "read_modes",
    "read_library", "load_models", "_read_params", "_read_goals", "_read_midline", "_read_midline_file",
    "_read_dataset", "load_checkpoint", "_check_checkpoint", "_check_run_config", "read_bounded"})


_READER_MODULES = (("numpy", "format.py"), ("numpy", "npyio.py"), ("numpy", "_npyio_impl.py"),
                   ("scipy", "io"), ("", "zipfile.py"), ("json", "decoder.py"), ("", "csv.py"))


#: Names of a reader's argument that hold the file read (for the message).
_PATH_LOCALS = ("path", "file", "filename", "fname", "checkpoint", "run_file", "spec")


def _input_fault(exc: BaseException):
    """An :class:`InputError` for a MemoryError / OverflowError raised while a file was read, else None.

    "Unable to allocate 713 TiB" while NumPy reads a member that declares 10^12
    elements is the file's fault, not a computation that ran out of memory:
    it is reported as bad input (exit 2) naming the file when the reader's
    frame says which, never as exit 1.
    """
    if not isinstance(exc, (MemoryError, OverflowError)):
        return None
    reading, where = False, None
    tb = exc.__traceback__
    while tb is not None:
        code = tb.tb_frame.f_code
        parts = Path(code.co_filename).parts
        if code.co_name in _READER_FUNCTIONS and "geogait" in parts:
            reading = True
            if where is None:
                for name in _PATH_LOCALS:
                    value = tb.tb_frame.f_locals.get(name)
                    if isinstance(value, (str, os.PathLike)) and not isinstance(value, bool):
                        where = os.fspath(value)
                        break
        elif any((not pkg or pkg in parts) and (code.co_filename.endswith(os.sep + end) or end in parts)
                 for pkg, end in _READER_MODULES):
            reading = True
        tb = tb.tb_next
    if not reading:
        return None
    what = f"reading {where}" if where else "reading the input"
    if isinstance(exc, MemoryError):
        text = f"{what} asks for more memory than this machine has ({_short(str(exc) or 'MemoryError', 200)})"
        why = "the file declares an absurd size: it is crafted or damaged; check or re-create it"
    else:
        text = f"{what} met a number beyond the float range ({_short(str(exc), 200)})"
        why = "the file holds an absurd value: it is crafted or damaged; check or re-create it"
    err = InputError(f"{text}; {why}")
    err.__cause__ = exc
    return err


def _classify(exc: BaseException):
    """``(exit code, label, expected)`` of an exception that ended a command."""
    failed = [CommandFailed, FloatingPointError, MemoryError]
    with contextlib.suppress(Exception):
        from geogait.models import ModelFitError
        from geogait.phase.phaser import PhaserError

        failed += [ModelFitError, PhaserError]
    if isinstance(exc, MemoryError):
        return EXIT_FAILED, "failed: out of memory (ask for less: fewer cycles, a lower rate)", True
    if isinstance(exc, OutputLocked):
        return EXIT_USAGE, "error", True
    if isinstance(exc, tuple(failed)):
        return EXIT_FAILED, "failed", True
    if isinstance(exc, GeogaitError):
        return (EXIT_FAILED, "failed", True) if isinstance(exc, RuntimeError) else (EXIT_USAGE, "error", True)
    if isinstance(exc, (ValueError, TypeError, OSError)):
        return EXIT_USAGE, "error", True
    return EXIT_FAILED, "internal error", False


def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror and not str(exc).startswith("no such file"):
        where = exc.filename if exc.filename is not None else ""
        return f"{exc.strerror}{': ' + str(where) if where else ''}"
    text = str(exc).strip() or type(exc).__name__
    return _short(" ".join(text.split("\n\n")[:1]).strip())


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived while a command ran (exit code 143).

    A subclass of ``KeyboardInterrupt``, so a termination unwinds like Ctrl-C:
    an atomic write in progress removes its temporary file, the optimizer
    keeps its checkpoint, a hardware trial stops sending and holds the robot,
    and the output folder's lock is released. (Without a handler SIGTERM
    ends the process at once and leaves those behind.)
    """


def _on_sigterm(signum, frame):
    raise Terminated(f"terminated by signal {signum}")


def _install_sigterm():
    """Turn SIGTERM into :class:`Terminated` while :func:`main` runs; returns the previous handler (or None)."""
    try:
        return signal.signal(signal.SIGTERM, _on_sigterm)
    except (ValueError, OSError, AttributeError):  # not the main thread, or no SIGTERM on this platform
        return None
