"""Lie groups of body poses: SE(2), SE(3) and translations (DESIGN.md §2).

:mod:`geogait.lie.core` holds the closed-form SE(2)/SE(3) maps on arrays
(exp, log, products, adjoints); :mod:`geogait.lie.groups` the group objects
the rest of geogait takes (:class:`SE2`, :class:`SE3`, :class:`Translations`).
"""

from geogait.lie.core import *  # noqa: F401,F403
from geogait.lie.core import __all__ as _core_all
from geogait.lie.groups import *  # noqa: F401,F403
from geogait.lie.groups import __all__ as _groups_all

__all__ = list(_core_all) + list(_groups_all)
