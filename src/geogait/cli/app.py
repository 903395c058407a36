"""The ``geogait`` command line: the user's loop from a trial to the next gait.

Commands (``geogait COMMAND --help`` for each):

* ``demo`` — the main job: optimise the 3-link swimmer's gait in simulation.
* ``simulate`` — record a noisy simulated trial to CSV or ``.npz`` (example data).
* ``fit DATA`` — phase a recorded trial, fit the connection and metric models,
  score them on held-out data, save them.
* ``propose DATA`` — from a recorded trial, the next gait as a set-point table
  a robot can play (one offline step of the optimiser: :func:`geogait.optimize.propose.propose`).
* ``optimize`` — a whole optimisation run against a simulated swimmer, with
  ``--resume``.
* ``plan LIBRARY`` — the letters of a coverage library that reach a distant pose.
* ``geometry SYSTEM|MODEL`` — connection vector fields, curvature and extremal
  gaits of a built-in system, or the curvature a fitted model implies along its gait.
* ``reproduce FIGURE`` — a reproduction of one of the thesis's figures.

Exit codes a script can rely on: 0 success; 1 the computation failed on valid
input (phase or model could not be estimated from the data, a fit gave a
non-finite number), or an unexpected internal error; 2 bad usage or invalid
input (message on stderr); 130 interrupted (an optimisation's checkpoint is
kept; ``--resume`` continues it); 143 terminated (SIGTERM, handled like an interrupt). Every failure is one short message on
stderr, never a traceback; the global option ``--debug`` adds the traceback.

Safety of what is written for a robot (``propose``): the set-point table is
always clamped, by default to limits taken from the recorded trial (each
joint's recorded range widened by :data:`geogait.sources.hardware.source.LIMIT_MARGIN`
radians, its peak recorded speed times :data:`geogait.sources.hardware.source.RATE_FACTOR`),
printed and written to ``params.json``; ``--joint-limits`` / ``--max-rate``
override them. The table is clamped as a periodic table
(:func:`geogait.sources.hardware.setpoints.periodic_clamp`:
the step from its last row back to row 0 is within the limits and the rate
too), so it may be repeated cycle after cycle; its first row is not
rate-limited from wherever the robot stands, so the robot must be brought to
row 0 at no more than the rate limit before the table is played
(:class:`geogait.sources.hardware.source.HardwareTrialSource` ramps there itself). Limits
and gaits beyond physical plausibility (:func:`geogait.sources.hardware.source.check_plausible_limits`,
:func:`geogait.sources.hardware.source.check_plausible_gait`) are refused (exit 2), as are
set-point rates above :data:`MAX_SETPOINT_RATE` and tables longer than
:data:`MAX_TABLE_SETPOINTS`.

Recorded trials are checked by :func:`geogait.data.sanity.check_recording` after
reading, the same check in ``fit`` and ``propose`` (impossible data: exit 2;
suspicious data, such as angles that look like degrees, time that looks like
milliseconds or a mirrored frame: a warning on stderr naming the fix, e.g.
``--time-scale``, ``--length-scale``, ``--cost-scale``). ``propose`` takes its
default limits from the ``cmd_`` columns only if they pass the same checks and
hold no isolated glitch (:func:`geogait.data.sanity.limits_trajectory`). No output file holds NaN: a number that
could not be computed is exit 1.

Every file the commands write goes through :mod:`geogait.data.fileio` (atomic:
an interrupted command never leaves a half-written file); the model file of
``fit`` is ``model.npz``, arrays plus JSON without pickle
(:mod:`geogait.models.modelfile`), so a model file from someone else cannot run code.
A command that writes into an output folder holds the OS lock of
``<out>/.geogait.lock`` (:func:`geogait.cli.output.output_lock`, through
``filelock``; the file names the holder's pid) while it runs, so two runs cannot
mix their files; the lock dies with its process, so a killed run never blocks
the next. ``optimize`` records its configuration in ``<out>/run.json`` and
``--resume`` refuses a different one.

The package is one module per command (:data:`COMMANDS`: ``demo``, ``simulate``,
``fit``, ``propose``, ``optimize`` with ``library`` for coverage, ``plan``,
``geometry``, ``reproduce``; each has ``add_parser(sub)`` and ``cmd_<name>(args)``),
and modules for what they share: :mod:`~geogait.cli.exitcodes`,
:mod:`~geogait.cli.checks` (numbers, finite outputs), :mod:`~geogait.cli.reading`
(trials, data sets, gait files), :mod:`~geogait.cli.output` (the lock, gait files),
:mod:`~geogait.cli.runfile` (``run.json``), :mod:`~geogait.cli.choices` (names from
:mod:`geogait.registry`), :mod:`~geogait.cli.options` and :mod:`~geogait.cli.failures`
(the one error path). This module keeps :func:`main` and :func:`build_parser`, and
re-exports the names scripts and tests used from it.

Module-level imports of the command line are the standard library and
:mod:`geogait.errors` / :mod:`geogait.registry` only: the numerical stack is
imported inside the commands, so an interrupt during start-up is handled
(exit 130) like one during the computation.

Internal test hook: :data:`STARTUP_HANDSHAKE_ENV` (``GEOGAIT_STARTUP_HANDSHAKE``).
When that environment variable is set to ``"R,W"`` (two inherited file
descriptors), :func:`main` first writes a line to W and waits for a byte on R,
before anything else is imported, so that the tests can interrupt start-up at a
known point without relying on timing. It is honoured only when the variable is
set; nothing sets it outside the tests, and it is not a user setting.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import traceback
import warnings

import geogait.cli.demo as demo
import geogait.cli.fit as fit
import geogait.cli.geometry as geometry
import geogait.cli.optimize as optimize
import geogait.cli.plan as plan
import geogait.cli.propose as propose
import geogait.cli.reproduce as reproduce
import geogait.cli.simulate as simulate
from geogait.cli.checks import (MAX_BUMPS, MAX_SETPOINT_RATE, MAX_TABLE_SETPOINTS, MAX_THRESHOLD, MIN_BUMPS,  # noqa: F401
                                MIN_THRESHOLD, _finite)
from geogait.cli.choices import OBJECTIVES, make_objective  # noqa: F401
from geogait.cli.exitcodes import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_TERMINATED, EXIT_USAGE,  # noqa: F401
                                   CommandFailed, OutputLocked)
from geogait.cli.failures import (STARTUP_HANDSHAKE_ENV, Terminated, _classify, _command_warning, _describe,  # noqa: F401
                                  _input_fault, _install_sigterm, _startup_handshake)
from geogait.cli.library import _read_goals  # noqa: F401
from geogait.cli.options import EPILOG, _add_debug
from geogait.cli.output import LOCK_FILE_NAME, _output_folder, output_lock, remove_stale_temp_files  # noqa: F401
from geogait.cli.propose import _periodic_clamp  # noqa: F401
from geogait.cli.reading import load_trial  # noqa: F401
from geogait.cli.runfile import RUN_FILE_NAME  # noqa: F401
from geogait.errors import InputError  # noqa: F401

__all__ = ["main", "build_parser", "load_trial", "OBJECTIVES", "CommandFailed", "OutputLocked", "output_lock",
           "MAX_SETPOINT_RATE", "MAX_TABLE_SETPOINTS", "MIN_THRESHOLD", "MAX_THRESHOLD", "MAX_BUMPS",
           "MIN_BUMPS", "LOCK_FILE_NAME", "RUN_FILE_NAME", "STARTUP_HANDSHAKE_ENV", "Terminated",
           "remove_stale_temp_files", "EXIT_TERMINATED", "COMMANDS"]

#: The commands, in the order of ``geogait --help``: each module has ``add_parser(sub)`` and ``cmd_<name>(args)``.
COMMANDS = (demo, simulate, fit, propose, optimize, plan, geometry, reproduce)


def build_parser() -> argparse.ArgumentParser:
    """The parser of the ``geogait`` command: one sub-parser per module of :data:`COMMANDS`.

    Returns
    -------
    argparse.ArgumentParser
        Its sub-parsers set ``func`` to the command's ``cmd_<name>``.
    """
    from geogait.sources.hardware.source import LIMIT_MARGIN, RATE_FACTOR

    parser = argparse.ArgumentParser(
        prog="geogait", formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=EPILOG.format(margin=LIMIT_MARGIN, factor=RATE_FACTOR),
        description="Data-driven geometric gait optimisation: from a few dozen noisy cycles of one gait, "
        "estimate phase, fit a phase-local model of the connection and cost, and propose a better gait.")
    _add_debug(parser, default=False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Run the command line; returns the exit code (see the module docstring).

    Every failure ends here, in one place: a short message on stderr and the
    documented exit code (2 bad usage or input, 1 could not fit or compute,
    130 interrupted); an exception that is not one of the expected kinds is
    reported as an internal error with a pointer to ``--debug``, which prints
    the traceback too. Argument errors of argparse (and ``--help``) raise
    ``SystemExit`` as usual. SIGTERM unwinds like Ctrl-C (:class:`Terminated`:
    temporary files removed, checkpoint kept, lock released) and exits 143.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code: 0 done, 2 bad usage or input, 1 could not fit or compute, 130 interrupted,
        143 terminated.

    Raises
    ------
    SystemExit
        From argparse, for an argument error or ``--help``.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    command, debug = None, "--debug" in argv
    previous = _install_sigterm()
    try:
        _startup_handshake()
        parser = build_parser()
        args = parser.parse_args(argv)
        command, debug = args.command, bool(getattr(args, "debug", False))
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        folder = _output_folder(args)
        with (output_lock(folder, command=f"{args.command}") if folder is not None else contextlib.nullcontext()), \
                warnings.catch_warnings():
            warnings.showwarning = _command_warning(args.command)
            args.func(args)
        return EXIT_OK
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        print(f"geogait{' ' + command if command else ''}: {'terminated' if terminated else 'interrupted'}"
              + (" (the checkpoint is kept; rerun with --resume)" if command == "optimize" else ""),
              file=sys.stderr, flush=True)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    except SystemExit:
        raise
    except Exception as exc:  # the one error path: classify, one message, the documented code
        exc = _input_fault(exc) or exc  # out of memory or overflow while a file was read: the file's fault
        code, label, expected = _classify(exc)
        if debug:
            traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
        name = f"geogait {command}" if command else "geogait"
        msg = _describe(exc)
        if not expected:
            msg = f"{type(exc).__name__}: {msg}. This is a bug in geogait" + (
                "" if debug else "; rerun with --debug for the traceback and report it")
        print(f"{name}: {label}: {msg}", file=sys.stderr, flush=True)
        return code
    finally:
        if previous is not None:
            with contextlib.suppress(ValueError, OSError):
                signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
