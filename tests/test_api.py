"""The public API, policed in python-control's manner (issue 26, item 8; DESIGN.md §4).

Every module under ``src/geogait`` is imported (all but the experiments' private
helpers, ``geogait.experiments._*``) and every public callable it *defines* is
checked: module functions, classes' ``__init__``, public methods (plain, class
and static) and ``__call__``. Public means listed in the module's ``__all__``,
or, for a module without one, a name not starting with ``_``; a name that a
module only re-imports is checked once, where it is defined. The checks:

(a) no mutable default argument (a list, dict, set, bytearray, NumPy array, any
    mutable collection, or an instance of a non-frozen dataclass): one default
    object shared by every call;
(b) every parameter (not ``self``/``cls``) is an entry of the docstring's
    ``Parameters`` (or ``Other Parameters``) section -- the class docstring or
    ``__init__``'s own for a constructor, with the dataclass fields of
    ``Attributes`` also counting for a dataclass's generated ``__init__``; a
    ``*args`` is documented by any ``*name`` entry and a ``**kwargs`` by any
    ``**name`` entry (``**options``); an override without a docstring inherits
    its base's (:func:`inspect.getdoc`);
(c) every callable that takes ``**kwargs`` refuses an unknown keyword with
    :class:`geogait.errors.UnknownOptionError` naming it (never a bare
    ``TypeError``, never silently), before any long work: it is called with
    the smallest valid arguments and one bogus keyword, in a temporary folder,
    with a time limit. A callable that needs arguments is called through the
    explicit table ``RECIPES`` (by qualified name, so that modules can move);
    one missing from the table fails, naming the fix, rather than being
    skipped.

Modules are found on disk, not listed here, so the test follows the code as it
is split and moved; each module is one test per check, whose failure lists all
of that module's violations.
"""

from __future__ import annotations

import collections.abc
import dataclasses
import functools
import importlib
import inspect
import re
import signal
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from geogait.errors import UnknownOptionError

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "geogait"

#: The unknown keyword every ``**kwargs`` callable is called with.
BOGUS = "not_a_geogait_option"
#: Seconds a callable may take to refuse the unknown keyword (it should refuse before working).
REFUSE_WITHIN_S = 20.0
#: Docstring sections whose entries document parameters (numpydoc).
PARAMETER_SECTIONS = ("Parameters", "Other Parameters")
#: ... and for a dataclass's generated ``__init__`` also its fields' section.
FIELD_SECTIONS = ("Attributes",)


# -- discovery -----------------------------------------------------------------------------------

def module_names() -> list[str]:
    """Every importable module of the package, found on disk (experiments' private helpers left out)."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__main__":
            continue
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if len(parts) > 2 and parts[1] == "experiments" and parts[2].startswith("_"):
            continue
        names.append(".".join(parts))
    return names


@dataclasses.dataclass(frozen=True)
class Entry:
    """One public callable: where it is defined, its qualified name, the function, how it is reached."""

    module: str
    qualname: str
    function: object  # the plain function (a classmethod's or staticmethod's underlying one)
    owner: type | None  # the class, for an __init__ or a method
    kind: str  # "function", "init", "method", "classmethod", "staticmethod"


def _public_names(module) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_")]
    return list(names)


def _ours(obj) -> bool:
    return str(getattr(obj, "__module__", "") or "").startswith("geogait")


def _class_entries(module: str, cls: type) -> list[Entry]:
    out = []
    init = vars(cls).get("__init__")
    if inspect.isfunction(init) and _ours(init):
        out.append(Entry(module, f"{cls.__qualname__}.__init__", init, cls, "init"))
    for name, value in vars(cls).items():
        if name.startswith("_") and name != "__call__":
            continue
        kind = {classmethod: "classmethod", staticmethod: "staticmethod"}.get(type(value), "method")
        function = value.__func__ if kind != "method" else value
        if inspect.isfunction(function) and _ours(function):
            out.append(Entry(module, f"{cls.__qualname__}.{name}", function, cls, kind))
    return out


@functools.cache
def public_entries() -> dict[str, tuple[Entry, ...]]:
    """Defining module -> its public callables, over every module (a re-import is counted where defined)."""
    found: dict[str, dict[str, Entry]] = {}
    for name in module_names():
        try:
            module = importlib.import_module(name)
        except Exception:  # noqa: BLE001, S112 - reported by test_every_module_imports
            continue
        for public in _public_names(module):
            obj = getattr(module, public, None)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) or not _ours(obj):
                continue
            entries = ([Entry(obj.__module__, obj.__qualname__, obj, None, "function")] if inspect.isfunction(obj)
                       else _class_entries(obj.__module__, obj))
            for e in entries:
                found.setdefault(e.module, {})[e.qualname] = e
    return {m: tuple(v.values()) for m, v in found.items()}


def entries_of(module: str) -> tuple[Entry, ...]:
    importlib.import_module(module)  # an import error fails the test that asked, with its traceback
    return public_entries().get(module, ())


def _signature(entry: Entry):
    try:
        return inspect.signature(entry.function)
    except (TypeError, ValueError):
        return None


def _named_parameters(entry: Entry, sig) -> list[inspect.Parameter]:
    params = list(sig.parameters.values())
    if entry.kind in ("init", "method", "classmethod") and params:
        params = params[1:]  # self / cls
    return params


# -- (a) mutable defaults ------------------------------------------------------------------------

MUTABLE_TYPES = (list, dict, set, bytearray, np.ndarray, collections.abc.MutableSequence,
                 collections.abc.MutableMapping, collections.abc.MutableSet)


def is_mutable_default(value) -> bool:
    """A default object that one call could change for every later call."""
    if isinstance(value, MUTABLE_TYPES):
        return True
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return not type(value).__dataclass_params__.frozen
    return False


def mutable_default_violations(module: str) -> list[str]:
    out = []
    for entry in entries_of(module):
        sig = _signature(entry)
        if sig is None:
            continue
        for p in _named_parameters(entry, sig):
            if p.default is not p.empty and is_mutable_default(p.default):
                out.append(f"{entry.qualname}: parameter {p.name!r} has a mutable default "
                           f"{type(p.default).__name__} (use None or a tuple/frozen options object)")
    return out


# -- (b) documented parameters ---------------------------------------------------------------------

def docstring_sections(doc: str | None) -> dict[str, list[str]]:
    """numpydoc sections of a cleaned docstring: header -> its lines (a header is a line over a dash rule)."""
    lines = (doc or "").splitlines()
    heads = [i for i in range(len(lines) - 1)
             if lines[i].strip() and re.fullmatch(r"\s*-{3,}\s*", lines[i + 1])]
    sections = {}
    for k, i in enumerate(heads):
        end = heads[k + 1] if k + 1 < len(heads) else len(lines)
        sections.setdefault(lines[i].strip(), []).extend(lines[i + 2:end])
    return sections


def documented_names(doc: str | None, sections=PARAMETER_SECTIONS) -> set[str]:
    """The names of a docstring's parameter entries, with their stars (``x, y : float`` gives x and y)."""
    names = set()
    for title, lines in docstring_sections(doc).items():
        if title not in sections:
            continue
        body = [ln for ln in lines if ln.strip()]
        if not body:
            continue
        indent = min(len(ln) - len(ln.lstrip()) for ln in body)
        for ln in body:
            if len(ln) - len(ln.lstrip()) != indent:
                continue  # a description line
            head = ln.strip().split(":", 1)[0]
            names.update(n.strip() for n in head.split(",") if n.strip())
    return names


def _docs_for(entry: Entry) -> tuple[set[str], str]:
    if entry.kind != "init":
        return documented_names(inspect.getdoc(entry.function)), "its docstring"
    cls = entry.owner
    names = documented_names(inspect.getdoc(cls)) | documented_names(entry.function.__doc__ and
                                                                     inspect.cleandoc(entry.function.__doc__))
    if dataclasses.is_dataclass(cls):
        names |= documented_names(inspect.getdoc(cls), FIELD_SECTIONS)
    return names, f"the docstring of class {cls.__name__} (or of its __init__)"


def undocumented_violations(module: str) -> list[str]:
    out = []
    for entry in entries_of(module):
        sig = _signature(entry)
        if sig is None:
            continue
        params = _named_parameters(entry, sig)
        if not params:
            continue
        names, where = _docs_for(entry)
        missing = []
        for p in params:
            if p.kind is p.VAR_POSITIONAL:
                ok = any(n.startswith("*") and not n.startswith("**") for n in names)
                label = f"*{p.name}"
            elif p.kind is p.VAR_KEYWORD:
                ok = any(n.startswith("**") for n in names)
                label = f"**{p.name}"
            else:
                ok = p.name in names
                label = p.name
            if not ok:
                missing.append(label)
        if missing:
            what = "has no Parameters section" if not names else "does not document " + ", ".join(missing)
            if not names:
                what += f" (parameters: {', '.join(missing)})"
            out.append(f"{entry.qualname}: {where} {what}")
    return out


# -- (c) unknown keywords refused ------------------------------------------------------------------

class Context:
    """Small valid arguments, built on first use; files go to ``folder``."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)

    @functools.cached_property
    def trajectory(self):
        from geogait.systems import PurcellSwimmer, purcell_x_extremal_gait, simulate_gait

        return simulate_gait(PurcellSwimmer(3), purcell_x_extremal_gait(), 8, np.random.default_rng(0)).trajectory()

    @functools.cached_property
    def fitted(self):
        from geogait.models.fitting import fit_models

        return fit_models(self.trajectory)

    @functools.cached_property
    def fit_arrays(self):
        """(phase, r, rdot, body velocity, gait) of the fitted trial, as the models' fit_arrays take them."""
        tr, fm = self.trajectory, self.fitted
        return fm.phase, tr.r, tr.rdot, tr.body_velocity, fm.gait

    @functools.cached_property
    def csv(self):
        path = self.folder / "trial.csv"
        self.trajectory.to_csv(path)
        return path

    @functools.cached_property
    def midline(self):
        """(T, K, 2) frames of a 12-point midline carrying a travelling wave backwards as it swims forwards."""
        t = np.arange(200) / 50.0
        s = np.linspace(0.0, 1.0, 12)
        x = s[None, :] + 0.05 * t[:, None]
        y = 0.08 * np.sin(2 * np.pi * (s[None, :] - t[:, None]))
        return np.stack([x, y], axis=-1)

    @functools.cached_property
    def servo(self):
        from geogait.optimize.parametrize import EllipseBumps
        from geogait.systems import KinematicPlant, PurcellSwimmer, ServoPlant

        par = EllipseBumps(2, 4)
        servo = ServoPlant(KinematicPlant(PurcellSwimmer(3)), time_constant=0.1, max_rate=20.0)
        return servo, par, par.pack(a=[0.8, 0.8], phase=[0.0, 1.3])


def _model(name):
    from geogait import models

    return getattr(models, name)()


#: How to call the ``**kwargs`` callables that need arguments: qualified name -> ctx -> (callable, args, kwargs).
#: The bogus keyword is added to ``kwargs``. Keyed by qualified name, so that a move between modules keeps its row.
RECIPES = {
    "recording_from_midline": lambda c, f: (f, (c.midline,), {"fps": 50.0}),
    "check_recording": lambda c, f: (f, (c.trajectory,), {}),
    "differentiate": lambda c, f: (f, (c.trajectory.t, c.trajectory.r), {}),
    "body_velocity_from_poses": lambda c, f: (f, (c.trajectory.t, c.trajectory.g), {}),
    "run_experiment": lambda c, f: (f, ("fig2_2", "quick"), {}),
    "PhaseLocalModel.with_options": lambda c, f: (_model("StokesConnectionModel").with_options, (), {}),
    "SUDSModel.with_options": lambda c, f: (_model("SUDSModel").with_options, (), {}),
    "StokesConnectionModel.fit_arrays": lambda c, f: (_model("StokesConnectionModel").fit_arrays, c.fit_arrays, {}),
    "StokesMetricModel.fit_arrays": lambda c, f: (
        _model("StokesMetricModel").fit_arrays, c.fit_arrays[:3] + (c.trajectory.cost_rate, c.fit_arrays[4]), {}),
    "SUDSModel.fit_arrays": lambda c, f: (_model("SUDSModel").fit_arrays, c.fit_arrays, {"actuated": (True, False)}),
    "validate": lambda c, f: (f, (c.trajectory,), {}),
    "servo_cycle_motion": lambda c, f: (f, c.servo, {}),
    "servo_true_objective": lambda c, f: (f, c.servo[:2], {}),
    "optimize_servo_oracle": lambda c, f: (f, c.servo, {"maxiter": 1}),
    "Phaser.fit_fundamental": lambda c, f: (_owner(f).fit_fundamental, ([c.trajectory.r],), {}),
    "create": lambda c, f: (f, ("objective", "straight"), {}),
    "SimulatedTrialSource.__init__": lambda c, f: (_owner(f), (_system(),), {}),
    "RecordedTrialSource.__init__": lambda c, f: (_owner(f), ([c.csv],), {}),
    "simulate_gait": lambda c, f: (f, (_system(), _gait(), 2, np.random.default_rng(0)), {}),
    "GaitOptimizer.__init__": lambda c, f: (_owner(f), _optimizer_args(), {"progress": False}),
    "GaitOptimizer.run": lambda c, f: (_owner(f)(*_optimizer_args(), iterations=1, progress=False).run,
                                       (_optimizer_args()[1].reciprocal([0, 1]),), {"seed": 0}),
    "propose": lambda c, f: (f, (c.trajectory,), {}),
    "AskTellMixin.tell": lambda c, f: (_started_optimizer().tell, (c.trajectory,), {}),
    "GaitModelEstimator.fit": lambda c, f: (_owner(f)().fit, (c.trajectory,), {}),
    "GaitModelEstimator.predict": lambda c, f: (_owner(f)().predict, (c.trajectory,), {}),
    "GaitModelEstimator.score": lambda c, f: (_owner(f)().score, (c.trajectory,), {}),
    "fit_models": lambda c, f: (f, (c.trajectory,), {}),
    "HardwareTrialSource.__init__": lambda c, f: (_owner(f), (lambda t, r: None, lambda: None), {"period": 1.0}),
    "MuJoCoTrialSource.__init__": lambda c, f: (_owner(f), _mujoco_args(), {}),
    "NoisyGaitDriver.__init__": lambda c, f: (_owner(f), (_gait(),), {}),
    "NoisyGaitDriver.sample": lambda c, f: (_owner(f)(_gait()).sample, (2, np.random.default_rng(0)), {}),
    "noisy_setpoints": lambda c, f: (f, (_gait(), 2, np.random.default_rng(0)), {"period": 1.0}),
    "driver_options": lambda c, f: (f, ("tests/test_api.py",), {}),
}


def _optimizer_args():
    from geogait.optimize.parametrize import EllipseBumps
    from geogait.sources.runners import SimulatedTrialSource

    return SimulatedTrialSource(_system()), EllipseBumps(2, 4)


def _mujoco_args():
    from geogait.experiments.mujoco_swimmer import swimmer_xml

    return swimmer_xml(3), ["j1", "j2"]


def _started_optimizer():
    """A started optimizer of the 3-link swimmer's gaits, for ``tell`` (which refuses unknown options first)."""
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps

    par = EllipseBumps(2, 0)
    return GaitOptimizer(None, par, "straight", progress=False).start(par.reciprocal([0, 1], 1.0), seed=0)


def _owner(function):
    module = importlib.import_module(function.__module__)
    return getattr(module, function.__qualname__.split(".")[0])


def _system():
    from geogait.systems import PurcellSwimmer

    return PurcellSwimmer(3)


def _gait():
    from geogait.systems import purcell_x_extremal_gait

    return purcell_x_extremal_gait()


def _needs_arguments(sig, skip_first: bool) -> bool:
    params = list(sig.parameters.values())[1 if skip_first else 0:]
    return any(p.default is p.empty and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
               for p in params)


def _default_call(entry: Entry, sig):
    """The callable and its arguments when it needs none (and its class needs none for an instance)."""
    if entry.kind == "function":
        return None if _needs_arguments(sig, False) else (entry.function, (), {})
    cls = entry.owner
    if entry.kind == "init":
        return None if _needs_arguments(sig, True) else (cls, (), {})
    if entry.kind in ("classmethod", "staticmethod"):
        return None if _needs_arguments(sig, entry.kind == "classmethod") else (
            getattr(cls, entry.function.__name__), (), {})
    init = inspect.signature(cls)
    if inspect.isabstract(cls) or _needs_arguments(init, False) or _needs_arguments(sig, True):
        return None
    return getattr(cls(), entry.function.__name__), (), {}


class _TookTooLong(BaseException):
    pass


def _alarm(signum, frame):
    raise _TookTooLong


def refusal(target, args, kwargs) -> str | None:
    """None when ``target(*args, **kwargs, BOGUS=1)`` raises UnknownOptionError naming BOGUS, else what it did."""
    timed = threading.current_thread() is threading.main_thread()
    if timed:
        previous = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, REFUSE_WITHIN_S)
    try:
        target(*args, **kwargs, **{BOGUS: 1})
    except _TookTooLong:
        return f"was still working after {REFUSE_WITHIN_S:g} s (check the keywords first)"
    except UnknownOptionError as exc:
        return None if BOGUS in str(exc) else f"raised UnknownOptionError without naming {BOGUS!r}: {exc}"
    except Exception as exc:  # noqa: BLE001 - the wrong kind of refusal is the finding
        return f"raised {type(exc).__name__} instead of UnknownOptionError: {str(exc)[:160]}"
    else:
        return "accepted the unknown keyword silently"
    finally:
        if timed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
        if "matplotlib.pyplot" in sys.modules:
            sys.modules["matplotlib.pyplot"].close("all")


def unknown_keyword_violations(module: str, ctx: Context) -> list[str]:
    out = []
    for entry in entries_of(module):
        sig = _signature(entry)
        if sig is None or not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
            continue
        recipe = RECIPES.get(entry.qualname)
        try:
            call = recipe(ctx, entry.function) if recipe else _default_call(entry, sig)
        except Exception as exc:  # noqa: BLE001
            out.append(f"{entry.qualname}: its recipe in tests/test_api.py RECIPES failed to build the call "
                       f"({type(exc).__name__}: {exc}); fix the recipe")
            continue
        if call is None:
            out.append(f"{entry.qualname}: takes **kwargs and needs arguments; add how to call it to "
                       "tests/test_api.py RECIPES")
            continue
        problem = refusal(*call)
        if problem:
            out.append(f"{entry.qualname}: given {BOGUS}=1, {problem}")
    return out


# -- the tests ----------------------------------------------------------------------------------------

MODULES = module_names()


@pytest.fixture(scope="module")
def ctx(tmp_path_factory):
    return Context(tmp_path_factory.mktemp("api"))


def _report(module, violations, check):
    assert not violations, f"{module}: {len(violations)} callable(s) {check}:\n  " + "\n  ".join(violations)


def test_the_walk_finds_the_package():
    """Discovery sees the package's stages and their main callables (so an empty walk cannot pass)."""
    assert {"geogait.errors", "geogait.optimize.optimizer", "geogait.data.trajectory"} <= set(MODULES)
    assert not any(m.startswith("geogait.experiments._") for m in MODULES)
    found = {e.qualname for entries in public_entries().values() for e in entries}
    assert {"GaitOptimizer.__init__", "refuse_unknown", "Trajectory.from_csv"} <= found


@pytest.mark.parametrize("module", MODULES)
def test_every_module_imports(module):
    importlib.import_module(module)


@pytest.mark.parametrize("module", MODULES)
def test_no_mutable_defaults(module):
    _report(module, mutable_default_violations(module), "have a mutable default argument")


@pytest.mark.parametrize("module", MODULES)
def test_every_parameter_is_documented(module):
    _report(module, undocumented_violations(module), "leave parameters out of their docstring's Parameters")


@pytest.mark.slow
@pytest.mark.parametrize("module", MODULES)
def test_unknown_keywords_are_refused(module, ctx, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a callable that does work before refusing writes nothing into the checkout
    _report(module, unknown_keyword_violations(module, ctx), "do not refuse an unknown keyword")


def registry_violations() -> list[str]:
    """``registry.create(kind, name, BOGUS=1)`` for every registered factory: each must refuse the keyword.

    ``create`` takes ``**options`` for any factory, so it must refuse a name the factory does not take
    before calling it (the factory's signature tells), whatever else the factory needs.
    """
    from geogait import registry

    out = []
    for kind in registry.KINDS:
        for name in registry.names(kind):
            if not callable(registry.lookup(kind, name)):
                continue
            problem = refusal(functools.partial(registry.create, kind, name), (), {})
            if problem:
                out.append(f"create({kind!r}, {name!r}): given {BOGUS}=1, {problem}")
    return out


def test_the_registry_refuses_unknown_options_for_every_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    violations = registry_violations()
    assert not violations, f"{len(violations)} registered factories:\n  " + "\n  ".join(violations)


# -- the checks themselves ----------------------------------------------------------------------------

def _doc_ok(a, b=(), *args, c=None, **options):
    """A documented function.

    Parameters
    ----------
    a, b : float
        Two.
    *args
        More.
    c : None
        Three.
    **options
        The rest.
    """


def _doc_bad(a, b=None, *, c=None, **kw):
    """A function documenting one of its parameters.

    Parameters
    ----------
    a : float
        One; "b : float" in a description does not count.

    Returns
    -------
    c : float
        A return value is not a parameter.
    """


def test_the_docstring_check_reads_numpydoc_entries():
    ok = Entry("m", "_doc_ok", _doc_ok, None, "function")
    bad = Entry("m", "_doc_bad", _doc_bad, None, "function")
    assert documented_names(inspect.getdoc(_doc_ok)) == {"a", "b", "*args", "c", "**options"}
    assert documented_names(inspect.getdoc(_doc_bad)) == {"a"}
    sig_ok, sig_bad = inspect.signature(_doc_ok), inspect.signature(_doc_bad)
    assert [p.name for p in _named_parameters(ok, sig_ok)] == ["a", "b", "args", "c", "options"]
    names, _ = _docs_for(bad)
    assert {p.name for p in _named_parameters(bad, sig_bad)} - names == {"b", "c", "kw"}


def test_the_mutable_default_check_tells_shared_state_from_values():
    @dataclasses.dataclass
    class Loose:
        x: int = 0

    @dataclasses.dataclass(frozen=True)
    class Frozen:
        x: int = 0

    for value in ([], {}, set(), bytearray(), np.zeros(2), collections.OrderedDict(), Loose()):
        assert is_mutable_default(value), value
    for value in ((), frozenset(), None, 1.0, "x", Frozen(), np.float64(1.0), range(3)):
        assert not is_mutable_default(value), value


def test_the_refusal_check_tells_the_three_answers_apart():
    from geogait.errors import refuse_unknown

    def polite(**options):
        refuse_unknown("polite", options, ["known"])

    def builtin(*, known=None):
        pass

    def silent(**options):
        pass

    assert refusal(polite, (), {}) is None
    assert "TypeError" in refusal(builtin, (), {})
    assert "silently" in refusal(silent, (), {})
