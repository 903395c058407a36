"""Model kinds: the whitelist of classes a model file may name, and the rebuild of any of them.

A model file names its class by :attr:`~geogait.models.PhaseLocalModel.kind`;
only kinds registered here (:func:`register_model`, the registry's kind
``"model_kind"``) are ever built from a file (:func:`model_from_state`), so a
file cannot make geogait instantiate an arbitrary class. Kept apart from
:mod:`geogait.models.local`, which re-exports these names, because the
whitelist concerns every model class, not only the phase-local one.
"""

from __future__ import annotations

from geogait import registry
from geogait.errors import InputError, InputTypeError

__all__ = ["MODEL_KINDS", "register_model", "model_from_state"]


#: Model kinds a model file may name, by :attr:`PhaseLocalModel.kind` (a whitelist; see :func:`model_from_state`):
#: the registry's kind ``"model_kind"``, a live read-only view.
MODEL_KINDS = registry.view("model_kind")


def register_model(cls):
    """Let model files name ``cls`` (a class with ``kind``, ``to_state`` and ``from_state``); a decorator.

    Parameters
    ----------
    cls : type
        The model class; registered in :mod:`geogait.registry` under ``cls.kind``.

    Returns
    -------
    type
        ``cls``.

    Raises
    ------
    InputTypeError
        If ``cls`` has no ``kind`` or ``from_state``.
    InputError
        If another class holds the kind.
    """
    kind = getattr(cls, "kind", None)
    if not isinstance(kind, str) or not hasattr(cls, "from_state"):
        raise InputTypeError(f"register_model: {cls!r} needs a kind and from_state")
    existing = registry.entries("model_kind").get(kind)
    if existing is not None and existing.target is not cls \
            and existing.target != f"{cls.__module__}:{cls.__qualname__}":  # a built-in names its class lazily
        taken = existing.target if isinstance(existing.target, str) else existing.target.__name__
        raise InputError(f"register_model: the kind {kind!r} is taken by {taken}")
    registry.register("model_kind", kind, cls, existing.description if existing else "", replace=True)
    return cls


def model_from_state(state: dict):
    """Rebuild any registered model from its :meth:`~PhaseLocalModel.to_state` dict.

    Only registered kinds are built (:data:`MODEL_KINDS`); a state that does not
    fit its kind (missing or mistyped entries) raises
    :class:`~geogait.data.fileio.FileFormatError` naming what is wrong.

    Parameters
    ----------
    state : dict
        What a model's ``to_state()`` returned; its ``"kind"`` names the class.

    Returns
    -------
    object
        The model of that kind, fitted if the state holds a fit.

    Raises
    ------
    FileFormatError
        For an unregistered kind or a state that does not fit its kind.
    """
    from geogait.data.fileio import FileFormatError

    kind = state.get("kind") if isinstance(state, dict) else None
    if kind not in MODEL_KINDS:
        raise FileFormatError(f"model_from_state: unknown model kind {kind!r}; known: {sorted(MODEL_KINDS)}")
    try:
        return MODEL_KINDS[kind].from_state(state)
    except FileFormatError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise FileFormatError(f"model_from_state: a {kind} state that does not fit its kind "
                              f"({type(exc).__name__}: {exc})") from None
