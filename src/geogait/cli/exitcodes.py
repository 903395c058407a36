"""Exit codes of the ``geogait`` command and the two failures it names itself."""

from __future__ import annotations

import signal

from geogait.errors import GeogaitError

__all__ = ['CommandFailed', 'OutputLocked', 'EXIT_OK', 'EXIT_FAILED', 'EXIT_USAGE', 'EXIT_INTERRUPTED', 'EXIT_TERMINATED']

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


#: Exit code after SIGTERM: 128 + 15, what a shell reports for a process that SIGTERM ended.
EXIT_TERMINATED = 128 + int(signal.SIGTERM)


class CommandFailed(GeogaitError):
    """The computation failed on input that was read correctly (exit code 1)."""


class OutputLocked(GeogaitError, RuntimeError):
    """Another geogait process is writing into the same output folder (exit code 2)."""
