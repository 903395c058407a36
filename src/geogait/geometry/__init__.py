"""Geometry of the local connection: vector fields, curvature, body frames and extremal gaits.

The pictures and tools of Hatton & Choset's geometric gait analysis, for any
system with a known connection (:mod:`geogait.systems`) and — along the gait
it was fitted on — for a data-driven phase-local model (:mod:`.data`):

* :mod:`.derivatives`: shape derivatives of ``A(r)`` (complex step or central differences);
* :mod:`.curvature`: ``dA``, the local Lie bracket and ``DA`` (thesis eqs. 2.5-2.8);
* :mod:`.fields`: connection vector fields and curvature over a 2-D slice;
* :mod:`.frames`: minimum-perturbation body frames;
* :mod:`.extremal`: zero-level-set extremal gaits and enclosed curvature integrals.
"""

from geogait.geometry.curvature import Curvature, curvature, exterior_derivative, local_lie_bracket
from geogait.models.derivatives import connection_jacobian
from geogait.geometry.extremal import ExtremalGait, ExtremalGaitError, enclosed_integral, extremal_gait, zero_level_loop
from geogait.geometry.fields import ShapeSlice, SliceFields, slice_fields
from geogait.geometry.frames import BodyFrameChange, ReframedSystem, minimum_perturbation_frame, reframe_fields

__all__ = [
    "Curvature", "curvature", "exterior_derivative", "local_lie_bracket", "connection_jacobian",
    "ShapeSlice", "SliceFields", "slice_fields", "BodyFrameChange", "ReframedSystem",
    "minimum_perturbation_frame", "reframe_fields", "ExtremalGait", "ExtremalGaitError",
    "enclosed_integral", "extremal_gait", "zero_level_loop",
]
