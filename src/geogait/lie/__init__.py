"""Lie groups of body poses: SE(2), SE(3) and translations (DESIGN.md §2), one module per group.

* :mod:`geogait.lie.base`: the :class:`LieGroup` interface every group
  implements, its errors (:class:`GroupError`, :class:`GroupTypeError`) and
  the input checks the maps share;
* :mod:`geogait.lie.se2`: planar rigid motions, the closed-form ``se2_*``
  maps on arrays and the group object :data:`SE2`;
* :mod:`geogait.lie.se3`: spatial rigid motions, the ``se3_*`` maps and
  :data:`SE3`;
* :mod:`geogait.lie.translations`: R^k (:class:`Translations`, :data:`R1`);
* :mod:`geogait.lie.taylor`: the Taylor-safe coefficients of the exp/log maps
  (private);
* :mod:`geogait.lie.groups`: :func:`get_group` (a group from a name or a
  stored dict) and the group objects; :mod:`geogait.lie.core`: the array
  maps under their old import path.

This package re-exports every public name of :mod:`geogait.lie.core` and
:mod:`geogait.lie.groups`.
"""

from geogait.lie.core import *  # noqa: F401,F403
from geogait.lie.core import __all__ as _core_all
from geogait.lie.groups import *  # noqa: F401,F403
from geogait.lie.groups import __all__ as _groups_all

__all__ = list(dict.fromkeys(list(_core_all) + list(_groups_all)))
