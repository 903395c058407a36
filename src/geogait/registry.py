"""One registry of geogait's named things, shared by the command line and Python.

Every name a user can type — an objective (``"straight"``), a simulated
system, a goal design, a model kind, a model output, a candidate set — is an
entry of one table here, by *kind*. Built-in entries name their target as
``"module:attribute"`` and are imported only when used, so this module
imports nothing of geogait but its errors (it sits below every stage).

Third-party plug-ins register through entry points: a distribution that
declares, in its ``pyproject.toml``,

.. code-block:: toml

    [project.entry-points."geogait.objective"]
    wiggle = "mypackage.objectives:Wiggle"

makes ``"wiggle"`` an objective everywhere (``GaitOptimizer(source, par,
"wiggle")``, ``geogait optimize --objective wiggle``). The group is
``geogait.<kind>`` for each kind of :data:`KINDS`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from geogait.errors import InputError

__all__ = ["KINDS", "Entry", "UnknownNameError", "register", "lookup", "create", "names", "entries",
           "ENTRY_POINT_PREFIX", "DEFAULT_OBJECTIVE"]

#: The kinds of named things, with what each is.
KINDS: dict[str, str] = {
    "objective": "what a gait (or a library of gaits) is optimised for",
    "system": "a simulated system a trial source or a geometry study can be built on",
    "goal_design": "a way to lay out the goals a coverage library must reach",
    "model_kind": "a kind of phase-local model a model file can hold",
    "output": "an output channel a phase-local model can predict",
    "candidate": "a set of candidate models that model selection chooses among",
    "parametrization": "a family of gaits given by a parameter vector",
}

#: Entry-point groups are ``ENTRY_POINT_PREFIX + kind``.
ENTRY_POINT_PREFIX = "geogait."


class UnknownNameError(InputError, KeyError):
    """A name that is not registered for its kind; the message lists the registered names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class Entry:
    """One registered name.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    name : str
        The name users type.
    target : str or object
        The object, or ``"module:attribute"`` naming it (imported on first :meth:`load`).
    description : str
        One line for help texts.
    """

    kind: str
    name: str
    target: Any
    description: str = ""

    def load(self) -> Any:
        """The registered object (importing its module if the target is a ``"module:attribute"`` string).

        Returns
        -------
        object
            The class, function or value registered.
        """
        if not isinstance(self.target, str):
            return self.target
        module, _, attribute = self.target.partition(":")
        value = importlib.import_module(module)
        for part in attribute.split(".") if attribute else ():
            value = getattr(value, part)
        return value


_TABLE: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}
_PLUGINS_LOADED: set[str] = set()


def _builtin(kind: str, name: str, target: str, description: str) -> None:
    _TABLE[kind][name] = Entry(kind, name, target, description)


# -- built-in entries ----------------------------------------------------------------------------------
_builtin("objective", "straight", "geogait.optimize.objectives:StraightEfficiency",
         "efficiency g_x/s of gaits that swim straight: g_x/s - 10 (y^2 + theta^2)")
_builtin("objective", "efficiency", "geogait.optimize.objectives:Efficiency",
         "plain efficiency g_x/s (eq. 2.9; rewards spinning gaits, see docs)")
_builtin("objective", "snake", "geogait.optimize.objectives:snake_objective",
         "displacement per cycle with the five-link snake penalties (thesis §2.9.1)")
_builtin("objective", "forward", "geogait.optimize.objectives:forward_objective",
         "x - y^2 - theta^2 per cycle (thesis §3.9.1)")
_builtin("objective", "coverage", "geogait.coverage.cost:CoverageObjective",
         "a library of gaits whose words cover a set of goals (h_k of eq. 3.2, thesis Ch. III)")

#: The objective used wherever none is named (Python and the command line alike).
DEFAULT_OBJECTIVE = "straight"


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise UnknownNameError(f"unknown registry kind {kind!r}; the kinds are {', '.join(KINDS)}")


def _load_plugins(kind: str) -> None:
    """Register the entry points of group ``geogait.<kind>`` (once per kind)."""
    if kind in _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED.add(kind)
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_PREFIX + kind):
        if ep.name not in _TABLE[kind]:
            _TABLE[kind][ep.name] = Entry(kind, ep.name, ep.value, f"plug-in from {ep.value}")


def register(kind: str, name: str, target: Any, description: str = "", *, replace: bool = False) -> Entry:
    """Register ``target`` as ``name`` of ``kind``.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    name : str
        The name users will type; a non-empty string.
    target : object or str
        The object, or ``"module:attribute"`` naming it.
    description : str, optional
        One line for help texts.
    replace : bool, default False
        Allow replacing an existing entry of the same name.

    Returns
    -------
    Entry
        The new entry.

    Raises
    ------
    InputError
        If the name is empty or already registered and ``replace`` is false.
    UnknownNameError
        If ``kind`` is not a kind of :data:`KINDS`.

    Examples
    --------
    >>> from geogait import registry
    >>> from geogait.optimize.objectives import PenalizedDisplacement
    >>> _ = registry.register("objective", "sideways", lambda: PenalizedDisplacement(w_y=-1.0), replace=True)
    >>> "sideways" in registry.names("objective")
    True
    """
    _check_kind(kind)
    _load_plugins(kind)
    if not isinstance(name, str) or not name:
        raise InputError(f"register: the name must be a non-empty string, got {name!r}")
    if name in _TABLE[kind] and not replace:
        raise InputError(f"register: {kind} {name!r} is already registered; pass replace=True to replace it")
    entry = Entry(kind, name, target, description)
    _TABLE[kind][name] = entry
    return entry


def entries(kind: str) -> dict[str, Entry]:
    """Every entry of ``kind``, by name (built-ins first, then registrations and plug-ins).

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.

    Returns
    -------
    dict of str to Entry
        A copy; changing it changes nothing registered.
    """
    _check_kind(kind)
    _load_plugins(kind)
    return dict(_TABLE[kind])


def names(kind: str) -> tuple[str, ...]:
    """The registered names of ``kind``, in registration order.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.

    Returns
    -------
    tuple of str
    """
    return tuple(entries(kind))


def lookup(kind: str, name: str) -> Any:
    """The object registered as ``name`` of ``kind``.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    name : str
        A registered name.

    Returns
    -------
    object
        The registered class, function or value.

    Raises
    ------
    UnknownNameError
        If ``name`` is not registered; the message lists the registered names.
    """
    table = entries(kind)
    if name not in table:
        import difflib

        close = difflib.get_close_matches(str(name), list(table), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UnknownNameError(f"unknown {kind} {name!r}{hint}; choose one of {', '.join(table)}")
    return table[name].load()


def create(kind: str, name: str, /, **options: Any) -> Any:
    """Call the factory registered as ``name`` of ``kind`` with ``options``.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    name : str
        A registered name.
    **options
        Passed to the factory.

    Returns
    -------
    object
        What the factory returns (an :class:`~geogait.optimize.objectives.Objective` for objectives).

    Raises
    ------
    UnknownNameError
        If ``name`` is not registered.

    Examples
    --------
    >>> from geogait import registry
    >>> type(registry.create("objective", "straight")).__name__
    'StraightEfficiency'
    """
    return lookup(kind, name)(**options)
