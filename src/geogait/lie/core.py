"""The closed-form SE(2)/SE(3) maps on arrays, gathered under their old import path.

The functions live with their group since issue 26 (one file per group):
:mod:`geogait.lie.se2` (``wrap_angle``, ``se2_*``), :mod:`geogait.lie.se3`
(``so3_hat``, ``se3_*``) and :mod:`geogait.lie.base` (the errors and the
input checks ``checked_array``, ``time_axis``, ``checked_weight``). This module
re-exports them unchanged, so ``from geogait.lie.core import se2_exp`` keeps
working; new code imports from the group's module or from :mod:`geogait.lie`.
"""

from __future__ import annotations

from geogait.lie.base import (
    GroupError,
    GroupTypeError,
    checked_array,
    checked_weight,
    time_axis,
)
from geogait.lie.se2 import (
    se2_adjoint,
    se2_compose,
    se2_cumprod,
    se2_distance,
    se2_exp,
    se2_from_matrix,
    se2_inverse,
    se2_log,
    se2_matrix,
    se2_product,
    wrap_angle,
)
from geogait.lie.se3 import (
    se3_adjoint,
    se3_compose,
    se3_cumprod,
    se3_exp,
    se3_inverse,
    se3_log,
    se3_product,
    so3_hat,
)

__all__ = [
    "GroupError",
    "GroupTypeError",
    "wrap_angle",
    "se2_exp",
    "se2_log",
    "se2_compose",
    "se2_inverse",
    "se2_adjoint",
    "se2_matrix",
    "se2_from_matrix",
    "se2_cumprod",
    "se2_product",
    "se2_distance",
    "se3_exp",
    "se3_log",
    "se3_compose",
    "se3_inverse",
    "se3_adjoint",
    "se3_product",
    "se3_cumprod",
    "so3_hat",
    "checked_array",
    "time_axis",
    "checked_weight",
]
