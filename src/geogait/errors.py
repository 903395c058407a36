"""The package's exceptions: one base class, each error also a built-in.

Every exception geogait raises on purpose derives from :class:`GeogaitError`,
so a caller can catch all of them at once, and also from the built-in that
fits it (``ValueError`` for bad data, ``RuntimeError`` for a failed run), so
code that catches built-ins keeps working (the python-control convention,
DESIGN.md §4).
"""

from __future__ import annotations

__all__ = ["GeogaitError", "NotFittedError", "InputError", "InputTypeError"]


class GeogaitError(Exception):
    """Base class of every exception geogait raises on purpose."""


class NotFittedError(GeogaitError, RuntimeError):
    """An estimator was used before ``fit``; shared by every estimator in the package."""

    @classmethod
    def of(cls, estimator, hint: str = "call fit(...) first") -> "NotFittedError":
        return cls(f"{type(estimator).__name__} is not fitted yet; {hint}")


class InputError(GeogaitError, ValueError):
    """A bad argument, configuration or data value given to geogait; the message names it and the fix."""


class InputTypeError(GeogaitError, TypeError):
    """An argument of the wrong type given to geogait."""
