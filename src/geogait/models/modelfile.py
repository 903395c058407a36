"""Model files without pickle: save and load :class:`geogait.models.fitted.FittedModels`.

``geogait fit`` used to write ``model.pkl``, a pickle: loading a model file
from someone else could run arbitrary code. A model file is now one ``.npz``
written by :func:`geogait.data.fileio.save_state` (arrays as ``.npy`` members, the
rest as one JSON text member) and read with ``np.load(allow_pickle=False)``
only (issue 10, item 6).

Layout of the state (format tag :data:`MODEL_FILE_FORMAT`, version
:data:`MODEL_FILE_VERSION`)::

    {"kind": "FittedModels", "format": "geogait-models", "version": 1,
     "fields": {<field name>: <entry>, ...}}

with one entry per field of the ``FittedModels`` dataclass (iterated with
``dataclasses.fields``, so a new field needs no edit here), each one of

* ``{"type": "none"}``                         — ``None``;
* ``{"type": "array", "value": ndarray}``      — a bool or numeric array;
* ``{"type": "group", "value": {...}}``        — a Lie group, from ``LieGroup.to_dict()``;
* ``{"type": "object", "value": {...}}``       — an object's ``to_state()`` (with its ``"kind"``);
* ``{"type": "list" | "tuple", "items": [entry, ...]}`` — a list or tuple of entries (a gait library);
* ``{"type": "dict", "items": {str: entry, ...}}``     — a dict of entries (``FittedModels.extra``);
* ``{"type": "value", "value": ...}``          — a JSON scalar (bool, int, float, str).

Objects are rebuilt by their ``"kind"`` through an explicit whitelist
(:func:`readers`): the package's own kinds (``FourierSeries``, ``Phaser``,
``GaitEstimate``) and the model kinds registered in
``geogait.models.MODEL_KINDS`` (rebuilt by ``geogait.models.model_from_state``).
Nothing is imported or called by a name read from the file.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from geogait.data.fileio import PICKLE_MAGIC, ZIP_MAGIC, FileFormatError, StateTypeError, load_state, save_state

__all__ = ["save_models", "load_models", "readers", "check_model_data", "MODEL_FILE_FORMAT", "MODEL_FILE_VERSION",
           "MODEL_FILE_NAME", "MAX_STATE_MAGNITUDE", "MAX_STATE_INTEGER"]

#: format tag of a model file (inside the state; the container is a geogait state file)
MODEL_FILE_FORMAT = "geogait-models"
#: version of the model-file layout; :func:`load_models` refuses newer versions
MODEL_FILE_VERSION = 1
#: the name ``geogait fit`` gives its model file
MODEL_FILE_NAME = "model.npz"

_ENTRY_TYPES = ("none", "array", "group", "object", "list", "tuple", "dict", "value")

#: Largest |value| a model file may hold in any array or number (issue 25, item 4). The geometry's
#: standard error (``geogait.geometry.data``) multiplies four stored values (J S U J) and sums over
#: the (k P)^2 coefficient pairs; with every factor at most 1e60 the products stay below 1e240,
#: about 1e68 below float64's overflow at 1.8e308. No fitted quantity of a robot or an animal in any
#: units comes near (a cost in nanowatts of a kilowatt robot is 1e12, squared 1e24), so a larger value
#: is a tampered or corrupted file, not data.
MAX_STATE_MAGNITUDE = 1e60
#: Largest integer a model file may hold (counts, indices, orders, events): 2**31 - 1. Every count
#: a fit produces is far below it (samples of a recording, cycles, phases); a larger one is crafted
#: and would overflow the int32 index types of NumPy's and the platform's C code.
MAX_STATE_INTEGER = 2**31 - 1
#: Scalar entries that may be NaN: the gait estimate's ``n_cycles`` (unknown for an estimate built
#: from a user's gait, :class:`geogait.phase.gait.GaitEstimate`).
_NONFINITE_SCALARS = frozenset({"n_cycles"})
#: Integer entries with a bound of their own beyond :data:`MAX_STATE_INTEGER`, by key.
_INTEGER_BOUNDS = {"order": "MAX_FOURIER_ORDER", "n_phases": "MAX_N_PHASES"}


def readers() -> dict:
    """The whitelist ``kind -> from_state`` of objects a model file may contain.

    The package's own serialisable kinds, plus every model kind registered in
    ``geogait.models.MODEL_KINDS`` (``register_model`` adds to it; each is
    rebuilt by ``geogait.models.model_from_state``).
    """
    from geogait.phase.fourier import FourierSeries
    from geogait.phase.gait import GaitEstimate
    from geogait.phase.phaser import Phaser

    table = {"FourierSeries": FourierSeries.from_state, "Phaser": Phaser.from_state,
             "GaitEstimate": GaitEstimate.from_state}
    from geogait import models

    for kind in models.MODEL_KINDS:
        table.setdefault(kind, models.model_from_state)
    return table


# ---------------------------------------------------------------------------------------------
# saving


def save_models(fitted, path) -> None:
    """Write fitted models (a ``FittedModels``) to ``path`` as a pickle-free ``.npz``, atomically.

    Every field is stored by :func:`_encode` (arrays, ``None``, groups,
    objects with ``to_state()``, lists of those, JSON values); a field of any
    other type raises :class:`geogait.data.fileio.StateTypeError` naming it. The
    file is written at ``path`` exactly (by convention ``model.npz``); read
    it with :func:`load_models`.

    Parameters
    ----------
    fitted : FittedModels
        The fit to store (:func:`geogait.models.fitting.fit_models`).
    path : str or path-like
        The file to write (by convention ``model.npz``).

    Returns
    -------
    None

    Raises
    ------
    StateTypeError
        If ``fitted`` is not a ``FittedModels`` or a field has a type that cannot be stored.
    """
    from geogait import __version__
    from geogait.models.fitted import FittedModels

    if not isinstance(fitted, FittedModels):
        raise StateTypeError(f"save_models: expected FittedModels, got {type(fitted).__name__}")
    fields = {f.name: _encode(getattr(fitted, f.name), f"FittedModels.{f.name}")
              for f in dataclasses.fields(FittedModels)}
    save_state(path, {"kind": "FittedModels", "format": MODEL_FILE_FORMAT, "version": MODEL_FILE_VERSION,
                      "geogait_version": __version__, "fields": fields})


def _encode(value, where: str) -> dict:
    from geogait.lie.groups import LieGroup

    if value is None:
        return {"type": "none"}
    if isinstance(value, np.ndarray):
        return {"type": "array", "value": value}
    if isinstance(value, LieGroup):
        return {"type": "group", "value": value.to_dict()}
    if hasattr(value, "to_state"):
        state = value.to_state()
        if not isinstance(state, dict) or not isinstance(state.get("kind"), str):
            raise StateTypeError(f"save_models: {where}.to_state() must return a dict with a 'kind' string")
        if state["kind"] not in readers():
            raise StateTypeError(f"save_models: {where} is of kind {state['kind']!r}, which load_models cannot "
                                 "rebuild; register it with geogait.models.register_model")
        return {"type": "object", "value": state}
    if isinstance(value, (list, tuple)):
        return {"type": "tuple" if isinstance(value, tuple) else "list",
                "items": [_encode(v, f"{where}[{i}]") for i, v in enumerate(value)]}
    if isinstance(value, dict):
        bad_keys = [k for k in value if not isinstance(k, str)]
        if bad_keys:
            raise StateTypeError(f"save_models: {where} has a key {bad_keys[0]!r}; keys must be str")
        return {"type": "dict", "items": {k: _encode(v, f"{where}[{k!r}]") for k, v in value.items()}}
    if isinstance(value, (bool, int, float, str, np.bool_, np.integer, np.floating)):
        return {"type": "value", "value": value}
    raise StateTypeError(f"save_models: {where} is a {type(value).__name__}, which a model file cannot hold "
                         "(it needs to_state() and from_state(), or to be an array, a group or a plain value)")


# ---------------------------------------------------------------------------------------------
# loading


def load_models(path):
    """Read a model file written by :func:`save_models`; returns a ``FittedModels``.

    Never unpickles and never runs code from the file: a pickle (an old
    ``model.pkl``) is recognised by its first byte and refused with a message
    to re-run ``geogait fit``; the container is checked by
    :func:`geogait.data.fileio.load_state`; objects are rebuilt only through
    :func:`readers`, and each one validates its arrays. Every problem raises
    :class:`geogait.data.fileio.FileFormatError` naming the file.

    Parameters
    ----------
    path : str or path-like
        A model file written by :func:`save_models`.

    Returns
    -------
    FittedModels

    Raises
    ------
    FileFormatError
        For a pickle, a file that is not a geogait model file, or any entry
        that does not check out.
    """
    from geogait.models.fitted import FittedModels

    name = os.fspath(path)
    with open(name, "rb") as fh:
        head = fh.read(4)
    if head.startswith(PICKLE_MAGIC):
        raise FileFormatError(
            f"model file {name!r} is a pickle (an old model.pkl): the model-file format changed to a "
            "pickle-free .npz, and the file was not loaded, since loading a pickle can run arbitrary code; "
            "re-run `geogait fit` to write model.npz")
    if not head.startswith(ZIP_MAGIC):
        raise FileFormatError(f"model file {name!r} is not a geogait model file (not an .npz archive); "
                              "write one with `geogait fit`")
    state = load_state(name, what="model file")

    def bad(reason):
        return FileFormatError(f"model file {name!r} {reason}")

    if state.get("kind") != "FittedModels" or state.get("format") != MODEL_FILE_FORMAT:
        raise bad(f"is a geogait state file but not a model file (format {MODEL_FILE_FORMAT!r} missing)")
    version = state.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= MODEL_FILE_VERSION:
        raise bad(f"has model-file version {version!r}; this geogait reads versions 1 to {MODEL_FILE_VERSION} "
                  "(upgrade geogait, or re-run `geogait fit`)")
    stored = state.get("fields")
    if not isinstance(stored, dict):
        raise bad("has no fields")
    known = {f.name: f for f in dataclasses.fields(FittedModels)}
    unknown = sorted(set(stored) - set(known))
    if unknown:
        raise bad(f"has fields {unknown} this geogait does not know (written by a newer geogait?)")
    check_model_data(stored, name)
    table = readers()
    kwargs = {}
    for field_name, f in known.items():
        if field_name not in stored:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise bad(f"lacks the field {field_name!r}; re-run `geogait fit`")
            continue
        kwargs[field_name] = _decode(stored[field_name], table, bad, field_name)
    try:
        fitted = FittedModels(**kwargs)
    except (ValueError, TypeError) as exc:
        raise bad(f"holds inconsistent models ({exc})") from None
    _check_sizes(fitted, bad)
    return fitted


def _check_sizes(fitted, bad) -> None:
    """Refuse a model file whose top-level arrays do not fit the sizes its models imply (issue 25, item 4).

    ``channels`` are the Phaser's ``n_channels`` distinct shape indices below
    the gait's ``shape_dim``; ``phase`` is one phase per training sample (a
    1-D array); ``actuated``, when stored, is a mask of ``shape_dim`` booleans;
    the phase-average baselines average as many values as the connection and
    metric models predict; every model's gait estimate has the gait's
    ``shape_dim``. Raises
    :class:`FileFormatError` (``bad`` adds the file) naming the field.
    """
    n = fitted.gait.shape_dim
    channels = np.asarray(fitted.channels)
    n_channels = getattr(fitted.phaser, "n_channels", None)
    if (channels.ndim != 1 or channels.dtype.kind not in "iu" or (n_channels is not None and channels.size != n_channels)
            or channels.size == 0 or np.unique(channels).size != channels.size
            or np.any(channels < 0) or np.any(channels >= n)):
        raise bad(f"field channels holds {_shown(channels.tolist())}, not the Phaser's {n_channels} distinct shape "
                  f"indices from 0 to {n - 1} (shape (n_channels,) integers); the file was altered or corrupted, "
                  "re-run `geogait fit`")
    phase = np.asarray(fitted.phase)
    if phase.ndim != 1 or phase.dtype.kind != "f" or phase.size == 0:
        raise bad(f"field phase has shape {phase.shape} of dtype {phase.dtype}, not one phase per training sample "
                  "(a 1-D float array); the file was altered or corrupted, re-run `geogait fit`")
    if fitted.actuated is not None:
        act = np.asarray(fitted.actuated)
        if act.dtype.kind != "b" or act.shape != (n,):
            raise bad(f"field actuated has shape {act.shape} of dtype {act.dtype}, not a mask of the gait's {n} "
                      "joints (booleans); the file was altered or corrupted, re-run `geogait fit`")
    for name, baseline, model in (("velocity_baseline", fitted.velocity_baseline, fitted.connection),
                                  ("cost_baseline", fitted.cost_baseline, fitted.metric)):
        series, beta = getattr(baseline, "series_", None), getattr(model, "beta_", None)
        if series is not None and beta is not None and series.dim != beta.shape[1]:
            raise bad(f"field {name} is a phase average of {series.dim} values, but the "
                      f"{'connection' if name == 'velocity_baseline' else 'metric'} model predicts {beta.shape[1]}; "
                      "the file was altered or corrupted, re-run `geogait fit`")
    models = [("connection", fitted.connection), ("metric", fitted.metric)]
    models += [(f"extra[{k!r}]", m) for k, m in (fitted.extra or {}).items()]
    for name, model in models:
        gait = getattr(model, "gait_", None)
        if gait is not None and getattr(gait, "shape_dim", n) != n:
            raise bad(f"field {name} has a gait estimate of {gait.shape_dim} joints, but the gait has {n}; the "
                      "file was altered or corrupted, re-run `geogait fit`")


def check_model_data(fields: dict, name: str = "model file") -> None:
    """Check every number of a model file's stored fields as data, before any object is rebuilt.

    Parameters
    ----------
    fields : dict
        The ``"fields"`` entry of a model file's state (as :func:`geogait.data.fileio.load_state`
        returns it): entries ``{"type": ..., "value"/"items": ...}`` of :func:`save_models`.
    name : str
        The file's name, for the messages.

    Returns
    -------
    None

    Raises
    ------
    FileFormatError
        Naming the file and the field (a dotted path such as
        ``connection.fitted.coef_cov``) when an array holds complex values,
        NaN or infinities (only the gait estimate's ``n_cycles`` may be NaN),
        or a magnitude beyond :data:`MAX_STATE_MAGNITUDE`; when an integer is
        beyond :data:`MAX_STATE_INTEGER`; or when an ``order`` or ``n_phases``
        entry is not an integer within
        :data:`geogait.models.local.MAX_FOURIER_ORDER` /
        :data:`~geogait.models.local.MAX_N_PHASES`. Covariances are checked
        further (symmetric, positive semi-definite) by the models' ``from_state``.
    """
    if not isinstance(fields, dict):
        return
    checker = _DataCheck(name)
    for field_name, e in fields.items():
        checker.entry(e, field_name, field_name)


class _DataCheck:
    """The walk of :func:`check_model_data` over a model file's entries, raising at the first bad number."""

    def __init__(self, name: str):
        from geogait.models import local

        self.name = name
        self.bounds = {"order": (0, local.MAX_FOURIER_ORDER), "n_phases": (3, local.MAX_N_PHASES)}

    def bad(self, path, reason) -> FileFormatError:
        fix = "the file was altered or corrupted; re-run `geogait fit` to write a new model file"
        return FileFormatError(f"model file {self.name!r}: field {path} {reason}; {fix}")

    def number(self, value, path, key):
        if isinstance(value, bool):
            return
        if key in self.bounds and value is not None:
            low, high = self.bounds[key]
            if not isinstance(value, int) or not low <= value <= high:
                raise self.bad(path, f"must be an integer from {low} to {high} ({_INTEGER_BOUNDS[key]}), "
                                     f"got {_shown(value)}")
        if isinstance(value, int):
            if abs(value) > MAX_STATE_INTEGER:
                raise self.bad(path, f"is the integer {_shown(value)}, beyond MAX_STATE_INTEGER = {MAX_STATE_INTEGER}")
        elif isinstance(value, float):
            if not np.isfinite(value):
                if key not in _NONFINITE_SCALARS or not np.isnan(value):
                    raise self.bad(path, f"is {value!r}; it must be finite")
            elif abs(value) > MAX_STATE_MAGNITUDE:
                raise self.bad(path, f"is {value:.6g}, beyond the plausible magnitude MAX_STATE_MAGNITUDE = "
                                     f"{MAX_STATE_MAGNITUDE:g}")

    def array(self, value, path):
        if value.dtype.kind == "c":
            raise self.bad(path, "holds complex values; a model file holds real numbers only")
        if value.dtype.kind == "f" and value.size:
            finite = np.isfinite(value)
            if not finite.all():
                idx = np.unravel_index(int(np.argmin(finite)), value.shape)
                raise self.bad(path, f"holds {float(value[idx])!r} at index {list(map(int, idx))}; it must be finite")
            top = float(np.max(np.abs(value)))
            if top > MAX_STATE_MAGNITUDE:
                raise self.bad(path, f"holds a value of magnitude {top:.6g}, beyond the plausible "
                                     f"MAX_STATE_MAGNITUDE = {MAX_STATE_MAGNITUDE:g}")
        elif value.dtype.kind in "iu" and value.size:
            top = int(np.max(np.abs(value.astype(np.float64))))
            if top > MAX_STATE_INTEGER:
                raise self.bad(path, f"holds the integer {top}, beyond MAX_STATE_INTEGER = {MAX_STATE_INTEGER}")

    def plain(self, value, path, key):
        """A nested to_state() dict / list / array / scalar."""
        if isinstance(value, np.ndarray):
            self.array(value, path)
        elif isinstance(value, dict):
            for k, v in value.items():
                self.plain(v, f"{path}.{k}", k)
        elif isinstance(value, list):
            for i, v in enumerate(value):
                self.plain(v, f"{path}[{i}]", key)
        elif isinstance(value, (int, float)) or value is None:
            self.number(value, path, key)

    def entry(self, e, path, key):
        if not isinstance(e, dict):
            return  # malformed entries are named by _decode
        kind = e.get("type")
        if kind in ("list", "tuple") and isinstance(e.get("items"), list):
            for i, v in enumerate(e["items"]):
                self.entry(v, f"{path}[{i}]", key)
        elif kind == "dict" and isinstance(e.get("items"), dict):
            for k, v in e["items"].items():
                self.entry(v, f"{path}[{k!r}]", k)
        elif kind in ("array", "object", "value", "group") and "value" in e:
            self.plain(e["value"], path, key)


def _shown(value) -> str:
    """``repr(value)``, shortened for a message (a crafted integer may have hundreds of digits)."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


def _decode(entry, table, bad, where):
    if not isinstance(entry, dict) or entry.get("type") not in _ENTRY_TYPES:
        raise bad(f"has a malformed entry at {where}")
    kind = entry["type"]
    if kind == "none":
        return None
    if kind in ("list", "tuple"):
        items = entry.get("items")
        if not isinstance(items, list):
            raise bad(f"has a malformed {kind} at {where}")
        out = [_decode(v, table, bad, f"{where}[{i}]") for i, v in enumerate(items)]
        return tuple(out) if kind == "tuple" else out
    if kind == "dict":
        items = entry.get("items")
        if not isinstance(items, dict):
            raise bad(f"has a malformed dict at {where}")
        return {k: _decode(v, table, bad, f"{where}[{k!r}]") for k, v in items.items()}
    if "value" not in entry:
        raise bad(f"has a malformed entry at {where} (no value)")
    value = entry["value"]
    if kind == "array":
        if not isinstance(value, np.ndarray):
            raise bad(f"has {type(value).__name__} where an array was expected at {where}")
        return value
    if kind == "value":
        if not isinstance(value, (bool, int, float, str)):
            raise bad(f"has a {type(value).__name__} where a plain value was expected at {where}")
        return value
    if kind == "group":
        from geogait.lie.groups import get_group

        if not isinstance(value, dict):
            raise bad(f"has a malformed group at {where}")
        try:
            return get_group(value)
        except (ValueError, TypeError) as exc:
            raise bad(f"has an unknown group at {where} ({exc})") from None
    # an object, rebuilt only through the whitelist
    obj_kind = value.get("kind") if isinstance(value, dict) else None
    reader = table.get(obj_kind) if isinstance(obj_kind, str) else None
    if reader is None:
        raise bad(f"has an object of unknown kind {obj_kind!r} at {where}; known kinds: {sorted(table)}")
    try:
        return reader(value)
    except FileFormatError as exc:
        raise bad(f"has an invalid {obj_kind} at {where}: {exc}") from None
    except (ValueError, TypeError, KeyError, IndexError, AttributeError) as exc:
        # from_state of a model checks its arrays and raises ValueError; a crafted state may also lack
        # keys or carry wrong types, which surface here as KeyError or TypeError
        raise bad(f"has an invalid {obj_kind} at {where} ({type(exc).__name__}: {exc})") from None
