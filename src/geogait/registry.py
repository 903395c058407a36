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

Objectives have two kinds: ``"objective"`` holds the names users type
(``"straight"``, a factory with defaults), ``"objective_kind"`` the classes by
the ``kind`` their ``to_dict`` writes (``"straight_efficiency"``), which
:func:`geogait.optimize.objectives.objective_from_dict` rebuilds checkpoints
from (so a plug-in objective that should survive a checkpoint registers both).
The old module-level tables (``SUDS_SYSTEMS``, ``GOAL_DESIGNS``,
``OBJECTIVE_KINDS``, ``GEOMETRY_SYSTEMS``) are live views (:func:`view`).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from geogait.errors import InputError, refuse_unknown

__all__ = ["KINDS", "Entry", "UnknownNameError", "register", "lookup", "create", "names", "entries",
           "describe", "view", "RegistryView", "reload_plugins", "unregister", "ENTRY_POINT_PREFIX", "DEFAULT_OBJECTIVE"]

#: The kinds of named things, with what each is.
KINDS: dict[str, str] = {
    "objective": "what a gait (or a library of gaits) is optimised for, by the name users type",
    "objective_kind": "an objective class by the 'kind' its to_dict writes (checkpoints, run files)",
    "system": "a simulated system a trial source or a geometry study can be built on",
    "suds_system": "a SUDS example of thesis §4.1.5: a plant with passive joints and its drive",
    "goal_design": "a way to lay out the goals a coverage library must reach",
    "model_kind": "a kind of phase-local model a model file can hold, by its 'kind'",
    "output": "an output channel a phase-local model can predict: trajectory -> (values, names)",
    "candidate": "a set of candidate models that model selection chooses among, by output channel",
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
        The object, or ``"module:attribute"`` naming it (imported on first :meth:`load`); the attribute
        may be dotted (``"module:Class.method"``) and end in one item of a mapping
        (``"module:TABLE[key]"``).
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
        attribute, _, item = attribute.partition("[")
        value = importlib.import_module(module)
        for part in attribute.split(".") if attribute else ():
            value = getattr(value, part)
        return value[item.rstrip("]")] if item else value


_TABLE: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}
_PLUGINS_LOADED: set[str] = set()
_FROM_PLUGINS: set[tuple[str, str]] = set()
#: The built-in entries, by kind, in order: :func:`reload_plugins` restores those :func:`unregister` removed.
_BUILTINS: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}


def _builtin(kind: str, name: str, target: str, description: str) -> None:
    _TABLE[kind][name] = _BUILTINS[kind][name] = Entry(kind, name, target, description)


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

# the kinds Objective.to_dict writes; each target has from_dict(spec) (objective_from_dict calls it)
_builtin("objective_kind", "efficiency", "geogait.optimize.objectives:Efficiency", "g_x / s (eq. 2.9)")
_builtin("objective_kind", "straight_efficiency", "geogait.optimize.objectives:StraightEfficiency",
         "g_x / s - w (y^2 + theta^2)")
_builtin("objective_kind", "penalized_displacement", "geogait.optimize.objectives:PenalizedDisplacement",
         "weighted net displacement per cycle with penalties")
_builtin("objective_kind", "sum_over_gaits", "geogait.optimize.objectives:SumOverGaits",
         "one gait objective summed over a library")
_builtin("objective_kind", "coverage", "geogait.coverage.cost:CoverageObjective", "coverage h_k (eq. 3.2)")

_builtin("system", "purcell", "geogait.systems.purcell:PurcellSwimmer",
         "N-link Purcell swimmer (thesis §2.5.2; n_links=3 by default)")
_builtin("system", "two-slider", "geogait.systems.novel:TwoSliderSwimmer", "two-slider swimmer (thesis §3.4.2.1)")
_builtin("system", "three-branch", "geogait.systems.novel:ThreeBranchSwimmer", "three-branch swimmer")
_builtin("system", "paddle-boat", "geogait.systems.paddle:PaddleBoat", "paddle boat (thesis §4.2.3), Stokesian")

_builtin("suds_system", "linear-passive", "geogait.systems.suds:linear_passive_case",
         "§4.1.5.1: linear passive swimmer on R^1")
_builtin("suds_system", "pushmepullyou", "geogait.systems.suds:pushmepullyou_case", "§4.1.5.2: pushmepullyou")
_builtin("suds_system", "purcell3-passive", "geogait.systems.suds:purcell3_passive_case",
         "§4.1.5.3: 3-link Purcell swimmer, one joint driven, one passive")
_builtin("suds_system", "purcell9-passive", "geogait.systems.suds:purcell9_passive_case",
         "§4.1.5.3: 9-link Purcell swimmer, joints 0, 1 driven, joints 2-7 passive")

_builtin("goal_design", "grid", "geogait.coverage.goals:grid_goals", "the 125 goals of §3.6.1")
_builtin("goal_design", "hardware-grid", "geogait.coverage.goals:hardware_grid_goals", "the goals of §3.9.1")
_builtin("goal_design", "wedge", "geogait.coverage.goals:wedge_goals", "a wedge of goals ahead")
_builtin("goal_design", "lateral-right", "geogait.coverage.goals:lateral_right_goals", "goals to the right")
_builtin("goal_design", "lateral-left", "geogait.coverage.goals:lateral_left_goals", "goals to the left")

_builtin("model_kind", "PhaseLocalModel", "geogait.models.local:PhaseLocalModel", "phase-local regression")
_builtin("model_kind", "PhaseAverageModel", "geogait.models.quality:PhaseAverageModel",
         "phase average (the Gamma = 0 reference)")
_builtin("model_kind", "StokesConnectionModel", "geogait.models.stokes:StokesConnectionModel",
         "connection, eqs. 2.12-2.13")
_builtin("model_kind", "StokesMetricModel", "geogait.models.stokes:StokesMetricModel", "metric, eq. 2.14")
_builtin("model_kind", "SUDSModel", "geogait.models.suds:SUDSModel", "SUDS, eq. 4.20")
_builtin("model_kind", "PerturbedStokesModel", "geogait.models.perturbed:PerturbedStokesModel",
         "perturbed Stokes, §4.2")

_builtin("output", "body_velocity", "geogait.models.local:_body_velocity",
         "body velocity xi = g^-1 gdot")
_builtin("output", "cost_rate", "geogait.models.local:_cost_rate", "cost rate (power)")
_builtin("output", "passive_rdot", "geogait.models.local:_passive_rdot",
         "velocities of the passive joints")

_builtin("candidate", "body_velocity", "geogait.models.selection:BODY_VELOCITY_CANDIDATES",
         "connection candidates: stokes, quadratic")
_builtin("candidate", "cost_rate", "geogait.models.selection:COST_RATE_CANDIDATES",
         "metric candidates: metric, metric_derivative")

_builtin("parametrization", "EllipseBumps", "geogait.optimize.parametrize:EllipseBumps",
         "ellipse + compactly supported cosine bumps (eqs. 2.19-2.21)")
_builtin("parametrization", "BasePointBumps", "geogait.optimize.parametrize:BasePointBumps",
         "the base-point form (eqs. 3.10-3.12)")
_builtin("parametrization", "FourierStroke", "geogait.optimize.parametrize:FourierStroke",
         "a truncated Fourier series per joint")

#: The objective used wherever none is named (Python and the command line alike).
DEFAULT_OBJECTIVE = "straight"


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise UnknownNameError(f"unknown registry kind {kind!r}; the kinds are {', '.join(KINDS)}")


def _load_plugins(kind: str) -> None:
    """Register the entry points of group ``geogait.<kind>`` (once per kind; :func:`reload_plugins` again).

    A plug-in never replaces a built-in or an explicit :func:`register` of the same name.
    """
    if kind in _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED.add(kind)
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_PREFIX + kind):
        if ep.name not in _TABLE[kind]:
            _TABLE[kind][ep.name] = Entry(kind, ep.name, ep.value, f"plug-in from {ep.value}")
            _FROM_PLUGINS.add((kind, ep.name))


def reload_plugins(kind: str | None = None) -> None:
    """Forget the plug-ins read so far, restore the built-ins, and read the entry points again on next use.

    Entry points are read once per kind, on first use; a distribution installed
    while Python runs (a notebook) is seen after this call. A built-in entry
    removed by :func:`unregister` is back after it (in its place, before
    registrations and plug-ins); an explicit :func:`register` is kept, one
    that replaced a built-in too.

    Parameters
    ----------
    kind : str, optional
        Only this kind (a key of :data:`KINDS`); default every kind.

    Raises
    ------
    UnknownNameError
        If ``kind`` is not a kind of :data:`KINDS`.
    """
    kinds = list(KINDS) if kind is None else [kind]
    for k in kinds:
        _check_kind(k)
        for name in [n for (kk, n) in _FROM_PLUGINS if kk == k]:
            _TABLE[k].pop(name, None)
            _FROM_PLUGINS.discard((k, name))
        table = _TABLE[k]
        restored = {name: table.get(name, entry) for name, entry in _BUILTINS[k].items()}
        restored.update((name, entry) for name, entry in table.items() if name not in restored)
        table.clear()
        table.update(restored)
        _PLUGINS_LOADED.discard(k)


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
    >>> _ = registry.unregister("objective", "sideways")
    """
    _check_kind(kind)
    _load_plugins(kind)
    if not isinstance(name, str) or not name:
        raise InputError(f"register: the name must be a non-empty string, got {name!r}")
    if name in _TABLE[kind] and not replace:
        raise InputError(f"register: {kind} {name!r} is already registered; pass replace=True to replace it")
    entry = Entry(kind, name, target, description)
    _TABLE[kind][name] = entry
    _FROM_PLUGINS.discard((kind, name))  # registered explicitly: kept by reload_plugins
    return entry


def unregister(kind: str, name: str) -> Entry:
    """Remove ``name`` of ``kind`` (a built-in, a registration or a plug-in); returns the entry removed.

    A removed built-in comes back with :func:`reload_plugins` (or a new :func:`register`); a removed plug-in
    comes back with :func:`reload_plugins` while its distribution is installed; a removed registration is
    gone until it is registered again.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    name : str
        A registered name.

    Returns
    -------
    Entry
        The entry removed (``register(kind, name, entry.target, entry.description)`` restores it).

    Raises
    ------
    UnknownNameError
        If ``name`` is not registered.
    """
    if name not in entries(kind):
        lookup(kind, name)  # raises, listing the names
    _FROM_PLUGINS.discard((kind, name))
    return _TABLE[kind].pop(name)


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
    UnknownOptionError
        If ``options`` holds a name the factory's signature does not take (checked before the call; a
        factory that takes ``**kwargs`` itself is left to refuse its own unknown names).
    InputError
        If ``options`` lack a parameter the factory requires (``create("objective", "coverage")`` needs
        ``goals`` and ``n_gaits``), or cannot otherwise be bound to its signature; the message names the
        missing options and what the entry is (checked before the call).

    Examples
    --------
    >>> from geogait import registry
    >>> type(registry.create("objective", "straight")).__name__
    'StraightEfficiency'
    """
    factory = lookup(kind, name)
    if not callable(factory):
        raise InputError(f"the {kind} {name!r} is a {type(factory).__name__}, not a factory: nothing to create; "
                         f"registry.lookup({kind!r}, {name!r}) gives it")
    _check_options(kind, name, factory, options)
    return factory(**options)


#: How to build an entry that needs options :func:`create` was not given, other than by calling its factory.
_NEEDS_HINTS: dict[tuple[str, str], str] = {
    ("objective", "coverage"): "or use geogait optimize --objective coverage (--gaits, --goals, --words)",
}


def _factory_name(factory: Any) -> str:
    return getattr(factory, "__qualname__", None) or getattr(factory, "__name__", None) or type(factory).__name__


def _check_options(kind: str, name: str, factory: Any, options: Mapping[str, Any]) -> None:
    """Check ``options`` against ``factory``'s signature before the call.

    A name the factory cannot take by keyword raises :class:`UnknownOptionError` (unless it takes
    ``**kwargs``: it refuses for itself); a missing required parameter, or options that cannot be
    bound, raise :class:`InputError` naming them (``"coverage"`` needs ``goals`` and ``n_gaits``),
    not the factory's own TypeError. A factory whose signature cannot be read is called as it is.
    """
    import inspect

    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return
    params = sig.parameters.values()
    if options and not any(p.kind is p.VAR_KEYWORD for p in params):
        refuse_unknown(f"{kind} {name!r}", options,
                       [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)])
    try:
        sig.bind(**options)
        return
    except TypeError as exc:
        reason = str(exc)
    what = _TABLE[kind][name].description if name in _TABLE[kind] else ""
    what = f" ({what})" if what else ""
    missing = [p.name for p in params
               if p.default is p.empty and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) and p.name not in options]
    call = _factory_name(factory)
    if missing:
        positional = [p for p in missing if sig.parameters[p].kind is not inspect.Parameter.KEYWORD_ONLY]
        keyword = [f"{p}=..." for p in missing if p not in positional]
        shown = ", ".join(positional + keyword + ["..."])
        hint = _NEEDS_HINTS.get((kind, name), "")
        raise InputError(f"the {kind} {name!r}{what} needs {', '.join(f'{p}=...' for p in missing)}; build it "
                         f"as {call}({shown})" + (f" {hint}" if hint else ""))
    raise InputError(f"the {kind} {name!r}{what} cannot be built from these options ({reason}); build it as "
                     f"{call}(...)")


def describe(kind: str, name: str) -> str:
    """The one-line description of ``name`` of ``kind`` (for help texts).

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    name : str
        A registered name.

    Returns
    -------
    str

    Raises
    ------
    UnknownNameError
        If ``name`` is not registered.
    """
    table = entries(kind)
    if name not in table:
        lookup(kind, name)  # raises, listing the names
    return table[name].description


class RegistryView(Mapping):
    """A read-only mapping ``name -> registered object`` of one kind, always current.

    The old module-level tables (``SUDS_SYSTEMS``, ``GOAL_DESIGNS``,
    ``OBJECTIVE_KINDS``, ...) are views of the registry: a name registered
    later, or by a plug-in, appears in them too.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.
    """

    def __init__(self, kind: str):
        _check_kind(kind)
        self.kind = kind

    def __getitem__(self, name):
        if not isinstance(name, str) or name not in entries(self.kind):
            raise KeyError(name)
        return lookup(self.kind, name)

    def __iter__(self):
        return iter(names(self.kind))

    def __len__(self):
        return len(names(self.kind))

    def __repr__(self):
        return f"RegistryView({self.kind!r}: {', '.join(names(self.kind))})"


def view(kind: str) -> RegistryView:
    """A live read-only mapping of the names of ``kind`` to their objects (:class:`RegistryView`).

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`.

    Returns
    -------
    RegistryView

    Raises
    ------
    UnknownNameError
        If ``kind`` is not a kind of :data:`KINDS`.

    Examples
    --------
    >>> from geogait import registry
    >>> "grid" in registry.view("goal_design")
    True
    """
    return RegistryView(kind)
