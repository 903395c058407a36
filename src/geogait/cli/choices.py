"""The names a command line offers: objectives, simulated systems, goal designs (from :mod:`geogait.registry`)."""

from __future__ import annotations


from geogait.errors import InputError
from geogait import registry

__all__ = ['objective_names', 'objective_help', 'make_objective', 'system_names', 'CLI_HELP', 'OBJECTIVES', 'LINKED_SYSTEMS', 'MAX_LINKS']

#: Help texts of the command line where they say more than the registry's line (the options they take).
CLI_HELP = {"coverage": "a library of --gaits gaits whose words of up to --words letters cover --goals "
                        "(h_k of eq. 3.2, thesis Ch. III); --locked-iterations locks the largest joint "
                        "afterwards and recovers (§3.8)"}
#: The objectives a command line offers, as the registry had them when this module was imported (a view
#: kept for scripts; the parsers ask :func:`objective_names`, which sees later registrations too).
OBJECTIVES = registry.names("objective")
#: Systems that ``simulate`` and ``optimize`` build with ``--links``.
LINKED_SYSTEMS = ("purcell",)
#: Most links of ``--links`` (links of the Purcell swimmer).
MAX_LINKS = 50


def objective_names() -> tuple:
    """The names ``--objective`` accepts: the registry's objectives (built-ins and plug-ins).

    Returns
    -------
    tuple of str
    """
    return registry.names("objective")


def _objective_table() -> dict:
    """``name -> (factory, help text)`` of every objective of the registry."""
    return {name: (entry.load, CLI_HELP.get(name, entry.description))
            for name, entry in registry.entries("objective").items()}


def objective_help() -> str:
    """``name: description; ...`` of the objectives, for the help of ``propose`` and ``optimize``.

    Returns
    -------
    str
    """
    return "; ".join(f"{k}: {v[1]}" for k, v in _objective_table().items())


def make_objective(name: str):
    """The single-gait objective ``name`` of the registry, built with its defaults.

    Parameters
    ----------
    name : str
        A name of :func:`objective_names` other than ``"coverage"`` (a library: ``optimize`` builds it).

    Returns
    -------
    Objective

    Raises
    ------
    InputError
        For ``"coverage"``, which needs goals and a library size.
    """
    if name == "coverage":
        raise InputError("--objective coverage optimises a library of gaits: use it with `geogait optimize` "
                         f"(--gaits, --goals, --words); choose one of {', '.join(n for n in objective_names() if n != 'coverage')} here")
    return registry.create("objective", name)


def system_names() -> tuple:
    """The names ``--system`` accepts: the registry's systems.

    Returns
    -------
    tuple of str
    """
    return registry.names("system")


def _goal_designs():
    return registry.view("goal_design")


def _system(name: str, links: int):
    """The system ``name`` of the registry; ``links`` is the Purcell swimmer's number of links."""
    if name in LINKED_SYSTEMS:
        if not 2 <= links <= MAX_LINKS:
            raise InputError(f"--links must be between 2 and {MAX_LINKS} (links of the Purcell swimmer), got {links}")
        return registry.create("system", name, n_links=links)
    return registry.create("system", name)
