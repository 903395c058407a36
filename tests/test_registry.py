"""The one registry of named things (issue 26 item 3): built-ins of every kind, the old tables as live views,
the CLI's choices, objective names and serialisation kinds, and plug-ins through real entry points."""

import ast
import textwrap
from pathlib import Path

import numpy as np
import pytest

from geogait import registry
from geogait.errors import GeogaitError, InputError

SRC = Path(__file__).resolve().parents[1] / "src" / "geogait"


def test_every_built_in_entry_loads_and_is_documented():
    for kind in registry.KINDS:
        assert registry.names(kind), kind
        for name, entry in registry.entries(kind).items():
            assert entry.description, (kind, name)
            assert registry.lookup(kind, name) is entry.load()


def test_objective_names_and_serialisation_kinds_both_resolve():
    """The CLI's "straight" and to_dict's "straight_efficiency" name the same class, through two kinds."""
    from geogait.optimize.objectives import Objective, objective_from_dict

    obj = registry.create("objective", "straight")
    kind = obj.to_dict()["kind"]
    assert kind == "straight_efficiency"
    assert registry.lookup("objective_kind", kind) is type(obj)
    for name in ("straight", "efficiency", "snake", "forward"):
        o = registry.create("objective", name)
        assert isinstance(o, Objective)
        assert objective_from_dict(o.to_dict()).to_dict() == o.to_dict()
    assert registry.DEFAULT_OBJECTIVE in registry.names("objective")


def test_the_coverage_objective_is_rebuilt_through_the_registry():
    from geogait.coverage import CoverageObjective, grid_goals
    from geogait.optimize.objectives import OBJECTIVE_KINDS, objective_from_dict

    goals = grid_goals()
    obj = CoverageObjective(goals.goals, goals.weights, n_gaits=2, k=2)
    back = objective_from_dict(obj.to_dict())
    assert isinstance(back, CoverageObjective) and back.to_dict() == obj.to_dict()
    assert OBJECTIVE_KINDS["coverage"] is CoverageObjective


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names)


def test_no_circle_through_objectives_and_the_registry_sits_below_everything():
    """objectives.py reaches the coverage objective by name (a lazy registry string), never by an import; the
    registry itself imports only the standard library and geogait.errors (also inside functions)."""
    assert not [m for m in _imports(SRC / "optimize" / "objectives.py") if m.startswith("geogait.coverage")]
    assert {m for m in _imports(SRC / "registry.py") if m.startswith("geogait")} <= {"geogait.errors"}


def test_the_old_tables_are_live_views_of_the_registry():
    from geogait.coverage import GOAL_DESIGNS, GoalSet, goal_design, grid_goals
    from geogait.systems.suds import SUDS_SYSTEMS, SudsCase

    assert list(SUDS_SYSTEMS) == list(registry.names("suds_system"))
    for name, factory in SUDS_SYSTEMS.items():
        case = factory()
        assert isinstance(case, SudsCase) and case.name == name
    assert set(GOAL_DESIGNS) == {"grid", "hardware-grid", "wedge", "lateral-right", "lateral-left"}
    for name in GOAL_DESIGNS:
        assert isinstance(goal_design(name), GoalSet) and goal_design(name).name == name
    right, left = goal_design("lateral-right").goals, goal_design("lateral-left").goals
    np.testing.assert_array_equal(right[:, 1], -left[:, 1])  # mirror images
    registry.register("goal_design", "test-one-goal", lambda: GoalSet([[0.5, 0.0, 0.0]], [1.0], name="test-one-goal"))
    try:
        assert "test-one-goal" in GOAL_DESIGNS and len(goal_design("test-one-goal")) == 1
    finally:
        registry.unregister("goal_design", "test-one-goal")
    assert "test-one-goal" not in GOAL_DESIGNS
    assert len(goal_design("grid")) == len(grid_goals()) == 125


def test_model_tables_agree_with_the_registry():
    """The model kinds, outputs and candidates registered by name are the objects of the models' own tables."""
    import geogait.models  # noqa: F401 - registers every built-in model kind
    from geogait.models.local import MODEL_KINDS, OUTPUT_CHANNELS
    from geogait.models.selection import CANDIDATE_FACTORIES

    for kind, cls in MODEL_KINDS.items():
        assert registry.lookup("model_kind", kind) is cls and cls.kind == kind
    for name, func in OUTPUT_CHANNELS.items():
        assert registry.lookup("output", name) is func
    for outputs, table in CANDIDATE_FACTORIES.items():
        assert registry.lookup("candidate", outputs) is table


def test_systems_come_from_the_registry_with_the_same_numbers():
    from geogait.geometry.study import geometry_system
    from geogait.systems import PurcellSwimmer, TwoSliderSwimmer

    system, extent = geometry_system("purcell")
    r = np.array([[0.3, -0.7], [1.1, 0.2]])
    np.testing.assert_array_equal(system.connection(r), PurcellSwimmer(3).connection(r))
    assert extent == 3.0
    assert isinstance(registry.create("system", "purcell", n_links=5), PurcellSwimmer)
    assert isinstance(registry.create("system", "two-slider"), TwoSliderSwimmer)
    with pytest.raises(InputError, match="unknown system"):
        geometry_system("no-such-system")


def test_unknown_names_are_errors_that_list_the_choices():
    with pytest.raises(registry.UnknownNameError) as exc:
        registry.lookup("objective", "straigth")
    assert isinstance(exc.value, GeogaitError) and isinstance(exc.value, KeyError)
    assert "'straight'" in str(exc.value) and "coverage" in str(exc.value)  # did-you-mean and the list
    with pytest.raises(registry.UnknownNameError, match="kinds are"):
        registry.names("colour")
    with pytest.raises(InputError, match="already registered"):
        registry.register("objective", "straight", object)
    with pytest.raises(InputError, match="non-empty"):
        registry.register("objective", "", object)


def test_create_refuses_an_option_the_factory_does_not_take():
    """create checks the keywords against the factory's signature before calling it (issue 26 item 8)."""
    from geogait.errors import UnknownOptionError

    with pytest.raises(UnknownOptionError, match="weigth.*did you mean 'weight'") as exc:
        registry.create("objective", "straight", weigth=2.0)
    assert "objective 'straight'" in str(exc.value)
    assert registry.create("objective", "straight", weight=2.0).to_dict()["weight"] == 2.0
    registry.register("objective", "_api_probe", lambda **options: options)
    try:  # a factory taking **kwargs is called as it is: it refuses (or takes) its own names
        assert registry.create("objective", "_api_probe", anything=1) == {"anything": 1}
    finally:
        registry.unregister("objective", "_api_probe")


def test_the_cli_takes_its_choices_from_the_registry():
    from geogait.cli.app import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    for command in ("propose", "optimize"):
        action = next(a for a in sub[command]._actions if a.dest == "objective")
        assert tuple(action.choices) == registry.names("objective")
    for command in ("simulate", "optimize"):
        action = next(a for a in sub[command]._actions if a.dest == "system")
        assert tuple(action.choices) == registry.names("system")


PLUGIN = '''
from geogait.optimize.objectives import PenalizedDisplacement


class Wiggle(PenalizedDisplacement):
    """x - 2 y^2 - theta^2 / 2 per cycle (a test plug-in)."""

    name = kind = "wiggle"

    def __init__(self, group="SE2"):
        super().__init__(w_y=2.0, w_theta=0.5, group=group)

    def params(self):
        return {}
'''


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """A distribution installed for this test only: a module and a ``*.dist-info`` whose entry points register
    the objective ``wiggle`` (by name, for users and the CLI; by kind, for checkpoints)."""
    (tmp_path / "geogait_wiggle_plugin.py").write_text(PLUGIN)
    info = tmp_path / "geogait_wiggle-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: geogait-wiggle\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent("""\
        [geogait.objective]
        wiggle = geogait_wiggle_plugin:Wiggle

        [geogait.objective_kind]
        wiggle = geogait_wiggle_plugin:Wiggle
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    registry.reload_plugins()
    yield
    monkeypatch.undo()
    registry.reload_plugins()


@pytest.mark.slow
def test_a_plug_in_objective_works_in_python_and_on_the_command_line(plugin, tmp_path):
    from geogait.cli.app import build_parser, main
    from geogait.optimize.objectives import objective_from_dict

    assert "wiggle" in registry.names("objective")
    obj = registry.create("objective", "wiggle")
    assert type(obj).__name__ == "Wiggle"
    from geogait.optimize.objectives import PenalizedDisplacement

    net = np.array([[0.0, 0.0, 0.0], [0.1, 0.3, 0.2], [-0.4, 0.1, -1.0]])
    np.testing.assert_array_equal(obj(net, None), PenalizedDisplacement(w_y=2.0, w_theta=0.5)(net, None))
    assert obj(net, None)[0] == 0.0
    back = objective_from_dict(obj.to_dict())
    assert type(back) is type(obj) and back.to_dict() == obj.to_dict()
    args = build_parser().parse_args(["optimize", "--objective", "wiggle"])
    assert args.objective == "wiggle"
    out = tmp_path / "run"
    assert main(["optimize", "--objective", "wiggle", "--iterations", "1", "--cycles", "8", "--bumps", "4",
                 "--out", str(out), "--quiet"]) == 0
    assert (out / "final_gait.json").exists()


def test_plug_ins_are_gone_after_the_distribution_is(plugin):
    assert "wiggle" in registry.names("objective")


def test_after_the_plug_in_fixture_the_table_is_back():
    assert "wiggle" not in registry.names("objective")


def test_create_names_the_options_a_factory_needs():
    """The registered objective "coverage" needs goals and a library size: create binds the options to the
    factory's signature and says so (it used to be CoverageObjective's raw TypeError about 'goals')."""
    from geogait.optimize.optimizer import GaitOptimizer
    from geogait.optimize.parametrize import EllipseBumps

    with pytest.raises(InputError, match=r"objective 'coverage'.* needs goals=\.\.\., n_gaits=\.\.\.") as exc:
        registry.create("objective", "coverage")
    message = str(exc.value)
    assert not isinstance(exc.value, TypeError)
    assert "CoverageObjective(goals" in message and "geogait optimize --objective coverage" in message
    assert "library of gaits" in message  # what the entry is: its description
    with pytest.raises(InputError, match=r"needs n_gaits=\.\.\."):
        registry.create("objective", "coverage", goals=np.zeros((1, 3)))
    assert registry.create("objective", "coverage", goals=np.zeros((1, 3)), n_gaits=2).n_gaits == 2
    with pytest.raises(InputError, match="needs goals=") as exc:
        GaitOptimizer(None, EllipseBumps(2, 4), "coverage")
    assert not isinstance(exc.value, TypeError)
    from geogait.errors import UnknownOptionError

    with pytest.raises(UnknownOptionError, match="gaols"):  # unknown names are still refused first
        registry.create("objective", "coverage", gaols=np.zeros((1, 3)))


def test_reload_plugins_restores_an_unregistered_built_in():
    """unregister removes a built-in until reload_plugins, which puts it back in its place; explicit
    registrations survive the reload."""
    before = registry.names("objective")
    removed = registry.unregister("objective", "forward")
    registry.register("objective", "_probe_kept", object)
    try:
        assert "forward" not in registry.names("objective")
        registry.reload_plugins("objective")
        assert registry.names("objective") == before + ("_probe_kept",)
        assert registry.entries("objective")["forward"] == removed
        assert type(registry.create("objective", "forward")).__name__ == type(removed.load()()).__name__
        registry.unregister("system", "paddle-boat")
        registry.reload_plugins()  # every kind
        assert "paddle-boat" in registry.names("system")
    finally:
        registry.unregister("objective", "_probe_kept")
        if "forward" not in registry.names("objective"):
            registry.register("objective", "forward", removed.target, removed.description)


def test_create_on_a_table_entry_says_it_is_not_a_factory():
    with pytest.raises(InputError, match="not a factory.*registry.lookup"):
        registry.create("candidate", "body_velocity")
    assert "stokes" in registry.lookup("candidate", "body_velocity")
