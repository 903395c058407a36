"""The old module paths (before the subpackages of issue 26) still import, as the moved modules themselves."""

import importlib
import sys
import warnings

import pytest

from geogait._moved import MOVED


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_path_is_the_new_module_with_a_deprecation_warning(old):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=MOVED[old].replace(".", r"\.")):
        module = importlib.import_module(old)
    new = importlib.import_module(MOVED[old])
    assert module is new
    assert new.__spec__.name == MOVED[old]  # the alias does not rename the real module
    for name in getattr(new, "__all__", ()):
        assert hasattr(module, name), f"{old}.{name}"


def test_the_old_paths_name_modules_that_exist_and_are_not_shadowed():
    for old, new in MOVED.items():
        assert importlib.util.find_spec(new) is not None, new
        parent, _, leaf = old.rpartition(".")
        # the old path must not also be a real module, or the alias would never be used
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            spec = None
            for finder in sys.meta_path:
                if type(finder).__name__ == "_MovedFinder":
                    continue
                find = getattr(finder, "find_spec", None)
                if find is None:
                    continue
                spec = find(old, importlib.import_module(parent).__path__)
                if spec is not None:
                    break
        assert spec is None, f"{old} is a real module again; drop it from MOVED"


#: The public names of the single-module ``geogait.cli`` before issue 26.
OLD_CLI_NAMES = ("main", "load_trial", "OBJECTIVES", "CommandFailed", "OutputLocked", "output_lock",
                 "MAX_SETPOINT_RATE", "MAX_TABLE_SETPOINTS", "MIN_THRESHOLD", "MAX_THRESHOLD", "MAX_BUMPS",
                 "MIN_BUMPS", "LOCK_FILE_NAME", "RUN_FILE_NAME", "STARTUP_HANDSHAKE_ENV", "Terminated",
                 "remove_stale_temp_files", "EXIT_TERMINATED")


def test_the_command_line_package_keeps_the_names_of_the_old_module():
    import geogait.cli as cli
    import geogait.cli.app as app

    for name in OLD_CLI_NAMES:
        assert getattr(cli, name) is getattr(app, name), name
    assert set(OLD_CLI_NAMES) == set(cli.__all__)
