"""The package's exceptions: one base class, each error also a built-in.

Every exception geogait raises on purpose derives from :class:`GeogaitError`,
so a caller can catch all of them at once, and also from the built-in that
fits it (``ValueError`` for bad data, ``RuntimeError`` for a failed run), so
code that catches built-ins keeps working (the python-control convention,
DESIGN.md §4).
"""

from __future__ import annotations

__all__ = ["GeogaitError", "NotFittedError", "InputError", "InputTypeError", "UnknownOptionError", "refuse_unknown"]


class GeogaitError(Exception):
    """Base class of every exception geogait raises on purpose."""


class NotFittedError(GeogaitError, RuntimeError):
    """An estimator was used before ``fit``; shared by every estimator in the package."""

    @classmethod
    def of(cls, estimator, hint: str = "call fit(...) first") -> "NotFittedError":
        """The error for ``estimator`` used before it was fitted.

        Parameters
        ----------
        estimator : object
            The unfitted estimator; its class name starts the message.
        hint : str, optional
            What to do about it, appended after a semicolon (default ``"call fit(...) first"``).

        Returns
        -------
        NotFittedError
            The error (not raised), with message ``"<Class> is not fitted yet; <hint>"``.
        """
        return cls(f"{type(estimator).__name__} is not fitted yet; {hint}")


class InputError(GeogaitError, ValueError):
    """A bad argument, configuration or data value given to geogait; the message names it and the fix."""


class InputTypeError(GeogaitError, TypeError):
    """An argument of the wrong type given to geogait."""


class UnknownOptionError(GeogaitError, TypeError):
    """A keyword argument or option name that the callable does not take (a misspelling, usually)."""


def refuse_unknown(where: str, given, allowed) -> None:
    """Raise :class:`UnknownOptionError` if ``given`` holds a name not in ``allowed``.

    Parameters
    ----------
    where : str
        The callable or option bag, for the message (``"NoisyGaitDriver"``).
    given : iterable of str
        The names the caller passed.
    allowed : iterable of str
        The names ``where`` takes.

    Raises
    ------
    UnknownOptionError
        Naming the unknown names, the closest known name of each, and every allowed name.
    """
    import difflib

    allowed = sorted(allowed)
    unknown = [name for name in given if name not in allowed]
    if not unknown:
        return
    hints = []
    for name in unknown:
        close = difflib.get_close_matches(name, allowed, n=1)
        hints.append(f"{name!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    raise UnknownOptionError(f"{where}: unknown option{'s' if len(unknown) > 1 else ''} {', '.join(hints)}; "
                             f"it takes {', '.join(allowed) or 'no options'}")
