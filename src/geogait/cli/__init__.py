"""The ``geogait`` command line: :func:`main` (the ``geogait`` entry point), one module per command.

See :mod:`geogait.cli.app` for the commands, exit codes and safety rules.
"""

from geogait.cli.app import main

__all__ = ["main"]
