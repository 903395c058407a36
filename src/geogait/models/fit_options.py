"""The fit's option bag: :class:`FitOptions` (issue 26, item 4).

The settings of the estimation stage that are not objects (the Phaser and
the models are objects handed to
:class:`~geogait.models.estimator.GaitModelEstimator`): the gait extraction
of thesis §2.3 (:func:`~geogait.phase.gait.extract_gait`), the Phaser's
minimum number of cycles, the Poincaré-section joint and the recording check.
Every quantity carries its unit: seconds, cycles, radians, or the index of one
of the user's joints (a column of the trajectory's ``r``).
"""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np

from geogait.errors import InputError
from geogait.options import Options
from geogait.phase.gait import DEFAULT_BANDWIDTH, DEFAULT_COV_ORDER, DEFAULT_FLOOR, DEFAULT_N_BINS, DEFAULT_ORDER

__all__ = ["FitOptions", "GAIT_OPTION_NAMES"]

#: The fields of :class:`FitOptions` that are keyword arguments of :func:`~geogait.phase.gait.extract_gait`.
GAIT_OPTION_NAMES = ("order", "n_bins", "cov_order", "period", "bandwidth", "floor", "differentiation", "cycles")


def _integer(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"FitOptions: {name} must be an integer >= {minimum}, got {value!r}")


def _positive(name, value, *, allow_none, allow_zero=False):
    if value is None and allow_none:
        return
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and np.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"FitOptions: {name} must be a finite number {bound}"
                         f"{' or None' if allow_none else ''}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class FitOptions(Options):
    """Options of the fit of one trial (gait extraction, phase floor, section joint, check).

    Parameters
    ----------
    order : int
        Fourier order of the gait fits (default 8, :data:`geogait.phase.gait.DEFAULT_ORDER`).
    n_bins : int
        Phase bins of the noise covariance C(phi) (default 32).
    cov_order : int
        Fourier order of C(phi) over phase (default 2).
    period : float or None
        The gait's period in seconds when known; None (default): 2 pi over the mean phase rate.
    bandwidth : float
        Length of the HAC taper in cycles (default 4).
    floor : float
        Relative eigenvalue floor of C(phi) (default 1e-3, dimensionless).
    differentiation : str
        How shape velocities are computed when missing (``"central"``, ``"savgol"``).
    cycles : float or None
        Cycles the samples span when the phase jumps over samples (joined bouts); None: from the phase.
    min_cycles : float or None
        The Phaser's fewest cycles (:data:`geogait.phase.phaser.PHASER_MIN_CYCLES` when None).
    section_joint : int or None
        Index of the joint (a column of the trajectory's ``r``, from 0) whose upward zero crossing is
        the Poincaré section (phase 0); it must be one of the oscillating joints. None (default): the
        phase choice of :mod:`geogait.phase.choice` picks it.
    check : bool
        Run the recording check (:func:`geogait.data.sanity.ensure_checked`) first (default True).

    Raises
    ------
    InputError
        Naming the field, for a value of the wrong kind or out of range.
    UnknownOptionError
        From :meth:`from_dict`, for a name that is not a field.

    Examples
    --------
    >>> opts = FitOptions(order=6, min_cycles=4.0)
    >>> FitOptions.from_dict(opts.to_dict()) == opts
    True
    >>> opts.gait_kwargs()["order"]
    6
    """

    order: int = DEFAULT_ORDER
    n_bins: int = DEFAULT_N_BINS
    cov_order: int = DEFAULT_COV_ORDER
    period: float | None = None
    bandwidth: float = DEFAULT_BANDWIDTH
    floor: float = DEFAULT_FLOOR
    differentiation: str = "central"
    cycles: float | None = None
    min_cycles: float | None = None
    section_joint: int | None = None
    check: bool = True

    def __post_init__(self):
        _integer("order", self.order, 1)
        _integer("n_bins", self.n_bins, 1)
        _integer("cov_order", self.cov_order, 0)
        _positive("period", self.period, allow_none=True)
        _positive("bandwidth", self.bandwidth, allow_none=False, allow_zero=True)
        _positive("floor", self.floor, allow_none=False, allow_zero=True)
        _positive("cycles", self.cycles, allow_none=True)
        _positive("min_cycles", self.min_cycles, allow_none=True)
        if not isinstance(self.differentiation, str):
            raise InputError(f"FitOptions: differentiation must be a method name ('central', 'savgol'), got "
                             f"{type(self.differentiation).__name__}")
        if self.section_joint is not None:
            _integer("section_joint", self.section_joint, 0)
        if not isinstance(self.check, (bool, np.bool_)):
            raise InputError(f"FitOptions: check must be True or False, got {self.check!r}")

    def gait_kwargs(self) -> dict:
        """Keyword arguments of :func:`~geogait.phase.gait.extract_gait` (None-valued ones left out).

        Returns
        -------
        dict
            ``period`` and ``cycles`` are present only when set, so the fit can fill them in for joined bouts.
        """
        return {name: getattr(self, name) for name in GAIT_OPTION_NAMES if getattr(self, name) is not None}

    def summary(self) -> str:
        """The options that differ from the defaults, on one line.

        Returns
        -------
        str
        """
        changed = FitOptions().differences(self)
        return "FitOptions(" + ", ".join(f"{k}={v[1]!r}" for k, v in changed.items()) + ")"
