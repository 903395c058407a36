"""How :class:`~geogait.optimize.optimizer.GaitOptimizer` takes its options, as helpers of its constructor.

The optimizer is configured by option bags (:class:`~geogait.optimize.steps.StepRule`,
:class:`~geogait.optimize.trials.Pooling`) or by their fields as keywords, by an
objective or its registered name, and by a user callback called in scipy's manner;
the small functions here turn those into what the optimizer keeps (the bag, the
objective, the callback's calling style) and make the bags' fields read-only
attributes of the optimizer. They are kept apart so that
:mod:`geogait.optimize.optimizer` holds the optimizer class; they are private.
"""

from __future__ import annotations

import inspect

import numpy as np

from geogait import registry
from geogait.errors import InputError, InputTypeError

__all__: list[str] = []


def _callback_style(callback) -> str:
    """How to call a user callback, as scipy decides it.

    ``"keyword"``: it has a parameter named ``intermediate_result`` (scipy's
    rule), called as ``callback(intermediate_result=result)``; ``"legacy"``:
    it takes two positional arguments, called as ``callback(iteration,
    record)`` (the form of earlier versions); otherwise ``"positional"``:
    ``callback(result)``.
    """
    try:
        params = inspect.signature(callback).parameters
    except (TypeError, ValueError):
        return "positional"
    if "intermediate_result" in params:
        return "keyword"
    required = [p for p in params.values()
                if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty]
    return "legacy" if len(required) >= 2 else "positional"


def _option_bag(cls, bag, keywords: dict, name: str, init):
    """The option bag ``cls`` from ``bag`` (an instance or its dict) or, without one, from the old keywords.

    ``init`` is :meth:`GaitOptimizer.__init__`, whose defaults say which keywords were left alone.

    Keywords left at their defaults may go with a bag; a keyword set to
    something else alongside a bag is refused (which one would win?).
    """
    defaults = cls()
    if bag is None:
        coerced = {k: (bool(v) if isinstance(getattr(defaults, k), bool) and isinstance(v, (bool, np.bool_, int))
                       else v) for k, v in keywords.items()}
        return cls(**coerced)
    if isinstance(bag, dict):
        bag = cls.from_dict(bag)
    if not isinstance(bag, cls):
        raise InputTypeError(f"GaitOptimizer: {name} must be a {cls.__name__} (or its dict), got {type(bag).__name__}")
    blank = inspect.signature(init).parameters
    clash = sorted(k for k, v in keywords.items() if not _same(v, blank[k].default))
    if clash:
        raise InputError(f"GaitOptimizer: give {', '.join(clash)} inside {name}={cls.__name__}(...) or as "
                         f"keywords, not both")
    return bag


def _same(a, b) -> bool:
    try:
        return bool(a == b) and type(a) is type(b) or (a is None and b is None)
    except (TypeError, ValueError):
        return False


def _objective(objective):
    """The objective: as given, looked up by name in :mod:`geogait.registry`, or the registry's default."""
    if objective is None:
        objective = registry.DEFAULT_OBJECTIVE
    if isinstance(objective, str):
        return registry.create("objective", objective)
    return objective


def _bag_property(bag: str, name: str):
    """A read-only attribute of :class:`GaitOptimizer` that reads field ``name`` of option bag ``bag``."""
    return property(lambda self: getattr(getattr(self, bag), name),
                    doc=f"``{bag}.{name}`` (read-only; construct a new optimizer to change it).")
