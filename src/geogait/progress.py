"""Progress of long work: an injectable reporter, a real bar in a terminal, quiet in CI and pipes.

A reporter has three methods: ``start(total, description)``, ``update(done,
message)`` (``done`` units of ``total`` finished; ``message`` a short status
such as the current objective) and ``close()``. :func:`get_reporter` turns
the ``progress=`` argument of long-running functions into one:

* ``True`` / ``"auto"`` — a tqdm bar on stderr when stderr is a terminal and
  the ``CI`` environment variable is unset; otherwise one line per update
  (so logs and piped output keep a readable record);
* ``"bar"``, ``"lines"`` — that one, regardless of the terminal;
* ``False`` / ``None`` — nothing;
* any object with the three methods — used as it is.
"""

from __future__ import annotations

import os
import sys
from typing import Protocol, runtime_checkable

from geogait.errors import InputTypeError

__all__ = ["ProgressReporter", "NoProgress", "LineProgress", "BarProgress", "get_reporter"]


@runtime_checkable
class ProgressReporter(Protocol):
    """What a reporter is: any object with ``start``, ``update`` and ``close`` (see the module docstring)."""

    def start(self, total: int, description: str) -> None:
        """Begin reporting a piece of work.

        Parameters
        ----------
        total : int
            The number of units of work to be done (e.g. iterations).
        description : str
            A short name of the work, shown before the count.
        """
        ...

    def update(self, done: int, message: str) -> None:
        """Report how far the work has got.

        Parameters
        ----------
        done : int
            Units of ``total`` finished so far (cumulative, not an increment).
        message : str
            A short status, such as the current objective value.
        """
        ...

    def close(self) -> None:
        """End reporting (release a bar, if any)."""
        ...


class NoProgress:
    """Reports nothing."""

    def start(self, total, description):
        """Do nothing.

        Parameters
        ----------
        total : int
            The number of units of work to be done (e.g. iterations).
        description : str
            A short name of the work, shown before the count.
        """

    def update(self, done, message):
        """Do nothing.

        Parameters
        ----------
        done : int
            Units of ``total`` finished so far (cumulative, not an increment).
        message : str
            A short status, such as the current objective value.
        """

    def close(self):
        pass


class LineProgress:
    """One line per update, ``description done/total: message``, to a stream (stderr by default).

    Parameters
    ----------
    stream : file-like, optional
        Where the lines are printed; None (default) means ``sys.stderr`` at the time of each update.
    """

    def __init__(self, stream=None):
        self.stream = stream

    def start(self, total, description):
        """Remember the total and the description for the lines to come; prints nothing.

        Parameters
        ----------
        total : int
            The number of units of work to be done (e.g. iterations).
        description : str
            A short name of the work, shown before the count.
        """
        self.total, self.description = int(total), str(description)

    def update(self, done, message):
        """Print one line ``description done/total: message``, flushed.

        Parameters
        ----------
        done : int
            Units of ``total`` finished so far (cumulative, not an increment).
        message : str
            A short status, such as the current objective value.
        """
        print(f"{self.description} {done}/{self.total}: {message}", file=self.stream or sys.stderr, flush=True)

    def close(self):
        pass


class BarProgress:
    """A tqdm progress bar (stderr by default) whose postfix is the latest message.

    Parameters
    ----------
    stream : file-like, optional
        Where the bar is drawn; None (default) means ``sys.stderr``.
    """

    def __init__(self, stream=None):
        self.stream, self.bar = stream, None

    def start(self, total, description):
        """Open a tqdm bar of ``total`` steps labelled ``description``.

        Parameters
        ----------
        total : int
            The number of units of work to be done (e.g. iterations).
        description : str
            A short name of the work, shown before the count.
        """
        from tqdm.auto import tqdm

        self.bar = tqdm(total=int(total), desc=str(description), file=self.stream or sys.stderr,
                        dynamic_ncols=True, leave=True)
        self.done = 0

    def update(self, done, message):
        """Advance the bar to ``done`` and show ``message`` as its postfix (nothing before ``start``).

        Parameters
        ----------
        done : int
            Units of ``total`` finished so far (cumulative, not an increment).
        message : str
            A short status, such as the current objective value.
        """
        if self.bar is None:
            return
        self.bar.update(int(done) - self.done)
        self.done = int(done)
        self.bar.set_postfix_str(str(message), refresh=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _interactive(stream) -> bool:
    stream = stream or sys.stderr
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty()) and not os.environ.get("CI")


def get_reporter(progress, stream=None) -> ProgressReporter:
    """The reporter for a ``progress=`` argument; see the module docstring.

    Parameters
    ----------
    progress : bool, str, None or reporter
        ``True`` or ``"auto"`` (a bar in an interactive terminal outside CI, lines otherwise),
        ``"bar"``, ``"lines"``, ``False`` or None (no reporting), or an object with ``start``,
        ``update`` and ``close`` methods, returned as it is.
    stream : file-like, optional
        Where a bar or lines are written; None (default) means ``sys.stderr``.

    Returns
    -------
    ProgressReporter
        A :class:`NoProgress`, :class:`LineProgress`, :class:`BarProgress` or ``progress`` itself.

    Raises
    ------
    InputTypeError
        If ``progress`` is none of these.
    """
    if progress is None or progress is False:
        return NoProgress()
    if progress is True or progress == "auto":
        return BarProgress(stream) if _interactive(stream) else LineProgress(stream)
    if progress == "bar":
        return BarProgress(stream)
    if progress == "lines":
        return LineProgress(stream)
    if all(callable(getattr(progress, m, None)) for m in ("start", "update", "close")):
        return progress
    raise InputTypeError(f"progress must be True, False, 'auto', 'bar', 'lines' or an object with "
                    f"start/update/close methods, got {progress!r}")
