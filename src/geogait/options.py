"""Typed option bags: frozen dataclasses that convert to and from plain JSON dicts.

An option bag groups the settings of one stage (the driver, the CSV columns,
the fit, the optimiser's step rule and pooling). It is a frozen dataclass
deriving from :class:`Options`, which gives it :meth:`Options.to_dict`,
:meth:`Options.from_dict` (refusing unknown names with
:class:`~geogait.errors.UnknownOptionError`) and :meth:`Options.differences`,
the comparison that a resumed run's compatibility check is made of.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from geogait.errors import InputError, refuse_unknown

__all__ = ["Options"]


@dataclasses.dataclass(frozen=True)
class Options:
    """Base of geogait's option bags (subclass it as a frozen dataclass).

    Subclasses validate their fields in ``__post_init__`` and raise
    :class:`~geogait.errors.InputError` naming the field.

    Examples
    --------
    >>> import dataclasses
    >>> @dataclasses.dataclass(frozen=True)
    ... class Stride(Options):
    ...     cycles: int = 10
    >>> Stride.from_dict({"cycles": 5}).to_dict()
    {'cycles': 5}
    """

    def to_dict(self) -> dict[str, Any]:
        """The options as a JSON-ready dict (tuples become lists, nested bags dicts).

        Returns
        -------
        dict
            One entry per field.
        """
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Options):
                value = value.to_dict()
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        """Rebuild the options from :meth:`to_dict`'s output.

        Parameters
        ----------
        data : dict
            Field names to values; missing fields take their defaults.

        Returns
        -------
        Options
            An instance of ``cls``.

        Raises
        ------
        InputError
            If ``data`` is not a dict.
        UnknownOptionError
            If ``data`` names a field ``cls`` does not have.
        """
        if not isinstance(data, dict):
            raise InputError(f"{cls.__name__}.from_dict: expected a dict, got {type(data).__name__}")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        refuse_unknown(cls.__name__, data, fields)
        values = {}
        for name, value in data.items():
            if isinstance(value, list):
                value = tuple(value)
            values[name] = value
        return cls(**values)

    def differences(self, other: "Options") -> dict[str, tuple[Any, Any]]:
        """The fields whose values differ between ``self`` and ``other``.

        Parameters
        ----------
        other : Options
            Options of the same class (a resumed run's, say).

        Returns
        -------
        dict
            ``name -> (self's value, other's value)`` for each differing field; empty when they agree.
        """
        mine, theirs = self.to_dict(), other.to_dict()
        return {k: (mine[k], theirs.get(k)) for k in mine if mine[k] != theirs.get(k)}
