"""Every Lie group geogait moves bodies on, and :func:`get_group`, which finds one by name.

The groups live one per module (issue 26, item 6); this module gathers the
group objects the rest of geogait takes and resolves names and stored
descriptions:

* :class:`~geogait.lie.se2.SE2Group` (singleton :data:`SE2`, module
  :mod:`geogait.lie.se2`): poses ``(..., 3)`` as ``(x, y, theta)``, twists
  ``(v_x, v_y, omega)``;
* :class:`~geogait.lie.se3.SE3Group` (singleton :data:`SE3`, module
  :mod:`geogait.lie.se3`): poses are homogeneous ``(..., 4, 4)`` matrices,
  twists ``(v_x, v_y, v_z, omega_x, omega_y, omega_z)`` (translation first);
* :class:`~geogait.lie.translations.Translations` ``(k)`` (R^k, singleton
  :data:`R1` for the line, module :mod:`geogait.lie.translations`).

The interface they share, :class:`~geogait.lie.base.LieGroup`, its errors and
constants are in :mod:`geogait.lie.base` and re-exported here, so
``from geogait.lie.groups import SE2, LieGroup, get_group`` keeps working.
:func:`get_group` resolves a group object, a name (``"SE2"``, ``"SE3"``,
``"R1"``, ``"R3"``, ...) or the dict of :meth:`LieGroup.to_dict` (used to
store the group in files as JSON).
"""

from __future__ import annotations

import re

from geogait.lie.base import (
    DEFAULT_ROTATION_WEIGHT,
    MEAN_ITERATIONS,
    MEAN_TOL,
    GroupError,
    GroupTypeError,
    LieGroup,
)
from geogait.lie.se2 import SE2, SE2Group
from geogait.lie.se3 import SE3, SE3_ROTATION_ATOL, SE3Group
from geogait.lie.translations import R1, Translations

__all__ = [
    "GroupError",
    "GroupTypeError",
    "LieGroup",
    "SE2Group",
    "SE3Group",
    "Translations",
    "SE2",
    "SE3",
    "R1",
    "get_group",
    "DEFAULT_ROTATION_WEIGHT",
    "MEAN_TOL",
    "MEAN_ITERATIONS",
    "SE3_ROTATION_ATOL",
]


_NAMED = {"SE2": SE2, "SE3": SE3}
_TRANSLATION_NAME = re.compile(r"^R(?:\^)?(\d+)$")


def _from_name(spec: str) -> LieGroup:
    key = spec.strip().upper().replace("(", "").replace(")", "")
    if key in _NAMED:
        return _NAMED[key]
    if key == "R":
        return R1
    m = _TRANSLATION_NAME.match(key)
    if m and int(m.group(1)) >= 1:
        k = int(m.group(1))
        return R1 if k == 1 else Translations(k)
    raise GroupError(
        f"unknown group {spec!r}; use 'SE2', 'SE3' or 'R<k>' (e.g. 'R1', 'R3'), a LieGroup "
        f"such as geogait.lie.groups.SE2, or a dict from LieGroup.to_dict()"
    )


def get_group(spec) -> LieGroup:
    """Resolve a group from a :class:`LieGroup`, a name or a :meth:`LieGroup.to_dict` dict.

    Names are case-insensitive: ``"SE2"`` / ``"SE(2)"``, ``"SE3"``,
    ``"R1"`` / ``"R^1"`` / ``"R"``, ``"R3"``, ....

    Parameters
    ----------
    spec : LieGroup, str or dict
        A group object (returned as it is), a name, or ``{"name": ...}`` as
        written by :meth:`LieGroup.to_dict`.

    Returns
    -------
    LieGroup
        The group (the singletons :data:`SE2`, :data:`SE3`, :data:`R1` for
        their names).

    Raises
    ------
    GroupError
        An unknown name, or a dict without a string ``"name"`` or with other
        keys.
    GroupTypeError
        ``spec`` is of another type.

    Examples
    --------
    >>> get_group("se(2)") is SE2
    True
    >>> get_group({"name": "R3"})
    Translations(3)
    """
    if isinstance(spec, LieGroup):
        return spec
    if isinstance(spec, str):
        return _from_name(spec)
    if isinstance(spec, dict):
        if "name" not in spec or not isinstance(spec["name"], str):
            raise GroupError(
                f"group dict {spec!r} needs a string entry 'name' (e.g. {{'name': 'SE2'}}); "
                f"write it with LieGroup.to_dict()"
            )
        extra = sorted(set(spec) - {"name"})
        if extra:
            raise GroupError(
                f"group dict {spec!r} has unknown key(s) {extra}; LieGroup.to_dict() writes "
                f"only 'name'"
            )
        return _from_name(spec["name"])
    raise GroupTypeError(
        f"group must be a LieGroup, a name such as 'SE2' or 'R1', or a dict from "
        f"LieGroup.to_dict(); got {type(spec).__name__} {spec!r}"
    )
