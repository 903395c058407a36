"""The ``geogait`` command line."""

from geogait.cli.app import main

__all__ = ["main"]
