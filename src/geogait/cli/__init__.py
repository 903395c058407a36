"""The ``geogait`` command line: one module per command, ``main`` in :mod:`geogait.cli.app`.

The public names of the former single-module ``geogait.cli`` (before issue 26)
are re-exported here from the modules they now live in.
"""

from geogait.cli.app import (EXIT_TERMINATED, LOCK_FILE_NAME, MAX_BUMPS, MAX_SETPOINT_RATE, MAX_TABLE_SETPOINTS,
                             MAX_THRESHOLD, MIN_BUMPS, MIN_THRESHOLD, OBJECTIVES, RUN_FILE_NAME, STARTUP_HANDSHAKE_ENV,
                             CommandFailed, OutputLocked, Terminated, load_trial, main, output_lock,
                             remove_stale_temp_files)

__all__ = ["main", "load_trial", "OBJECTIVES", "CommandFailed", "OutputLocked", "output_lock", "MAX_SETPOINT_RATE",
           "MAX_TABLE_SETPOINTS", "MIN_THRESHOLD", "MAX_THRESHOLD", "MAX_BUMPS", "MIN_BUMPS", "LOCK_FILE_NAME",
           "RUN_FILE_NAME", "STARTUP_HANDSHAKE_ENV", "Terminated", "remove_stale_temp_files", "EXIT_TERMINATED"]
