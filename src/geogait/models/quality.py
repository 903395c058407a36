"""How good is a model? Gamma (eq. 4.32 and the RMS form of §4.2.4) and Delta.

Gamma compares a model's prediction error with that of a baseline — the
"phase-only" prediction that knows nothing but the phase (a Fourier series
of the observed quantity over phase, :class:`PhaseAverageModel`):

* absolute-error form (eq. 4.32): ``Gamma = 1 - sum|pred - truth| / sum|base - truth|``;
* RMS form (§4.2.4): ``Gamma^k = 1 - rms(pred^k - truth^k) / rms(base^k - truth^k)``.

``Gamma = 1`` is a perfect prediction, 0 no better than the phase average,
negative worse. ``Delta = Gamma_p - Gamma_s`` compares two models.
Every function works per component (last axis) over samples (first axis).
"""

from __future__ import annotations

import numpy as np

from geogait.errors import InputError, NotFittedError
from geogait.phase.fourier import FourierSeries
from geogait.data.fileio import state_array

__all__ = ["gamma_abs", "gamma_rms", "gamma_delta", "PhaseAverageModel"]


def _arrays(pred, truth, base):
    pred, truth, base = (np.asarray(x, dtype=float) for x in (pred, truth, base))
    if not (pred.shape == truth.shape == base.shape):
        raise InputError(f"gamma: prediction {pred.shape}, truth {truth.shape} and baseline "
                         f"{base.shape} must have the same shape")
    return pred, truth, base


def gamma_abs(pred, truth, base) -> np.ndarray:
    """Eq. 4.32 per component: 1 - sum|pred - truth| / sum|base - truth|.

    Parameters
    ----------
    pred : array_like (T, k) or (T,)
        The model's predictions, samples along the first axis.
    truth : array_like
        The measured values, of ``pred``'s shape.
    base : array_like
        The baseline's (phase average's) predictions, of ``pred``'s shape.

    Returns
    -------
    ndarray (k,) or float
        Gamma per component (last axis): 1 perfect, 0 no better than the
        baseline, negative worse.

    Raises
    ------
    InputError
        If the three shapes differ.
    """
    pred, truth, base = _arrays(pred, truth, base)
    return 1.0 - np.abs(pred - truth).sum(axis=0) / np.abs(base - truth).sum(axis=0)


def gamma_rms(pred, truth, base) -> np.ndarray:
    """§4.2.4 per component: 1 - rms(pred - truth) / rms(base - truth).

    Parameters
    ----------
    pred : array_like (T, k) or (T,)
        The model's predictions, samples along the first axis.
    truth : array_like
        The measured values, of ``pred``'s shape.
    base : array_like
        The baseline's (phase average's) predictions, of ``pred``'s shape.

    Returns
    -------
    ndarray (k,) or float
        Gamma per component (last axis): 1 perfect, 0 no better than the
        baseline, negative worse.

    Raises
    ------
    InputError
        If the three shapes differ.
    """
    pred, truth, base = _arrays(pred, truth, base)
    return 1.0 - np.sqrt(np.mean((pred - truth) ** 2, axis=0) / np.mean((base - truth) ** 2, axis=0))


def gamma_delta(gamma_p, gamma_s) -> np.ndarray:
    """Delta = Gamma_p - Gamma_s (§4.2.4).

    Parameters
    ----------
    gamma_p : array_like
        Gamma of the model compared (e.g. the perturbed-Stokes model).
    gamma_s : array_like
        Gamma of the reference model (e.g. the Stokes model), broadcastable.

    Returns
    -------
    ndarray
        The difference; positive where ``gamma_p`` is the better one.
    """
    return np.asarray(gamma_p, dtype=float) - np.asarray(gamma_s, dtype=float)


#: Fourier order of the phase-average baseline: enough for the gaits' harmonics, far fewer
#: coefficients than the samples of a 30-cycle trial.
PHASE_AVERAGE_ORDER = 10


class PhaseAverageModel:
    """The zeroth-order phase model: a Fourier series of a quantity over phase (the Gamma baseline).

    Parameters
    ----------
    order : int
        Order of the Fourier series over phase (non-negative integer;
        default :data:`PHASE_AVERAGE_ORDER`, 10).

    Raises
    ------
    InputError
        If ``order`` is not a non-negative integer.
    """

    kind = "PhaseAverageModel"

    def __init__(self, order: int = PHASE_AVERAGE_ORDER):
        if int(order) != order or order < 0:
            raise InputError(f"PhaseAverageModel: order must be a non-negative integer, got {order!r}")
        self.order = int(order)

    def fit(self, phase, values) -> "PhaseAverageModel":
        """Fit the series to ``values`` (T,) or (T, k) at phases (T,).

        Parameters
        ----------
        phase : array_like (T,)
            Phase of each sample, radians.
        values : array_like (T,) or (T, k)
            The quantity to average over phase; a 1-D ``values`` makes
            :meth:`predict` return (...).

        Returns
        -------
        PhaseAverageModel
            ``self``, fitted.
        """
        values = np.asarray(values, dtype=float)
        self.scalar_ = values.ndim == 1
        self.series_ = FourierSeries.fit(phase, values, self.order)
        return self

    def predict(self, phase, r=None, rdot=None, rddot=None) -> np.ndarray:
        """The phase average at phases (...): (...) or (..., k).

        Parameters
        ----------
        phase : array_like (...)
            Phases, radians.
        r, rdot, rddot : optional
            Ignored: the phase average knows nothing but the phase (they let
            it stand in for a model's ``predict``).

        Returns
        -------
        ndarray (...) or (..., k)

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        """
        if not hasattr(self, "series_"):
            raise NotFittedError.of(self, "call fit(phase, values) first")
        out = self.series_(np.asarray(phase, dtype=float))
        return out[..., 0] if self.scalar_ else out

    def to_state(self) -> dict:
        """Configuration and fitted coefficients (no pickle); :meth:`from_state` rebuilds it."""
        fitted = None
        if hasattr(self, "series_"):
            fitted = {"scalar": bool(self.scalar_), "coef": self.series_.coef}
        return {"kind": self.kind, "config": {"order": self.order}, "fitted": fitted}

    @classmethod
    def from_state(cls, state) -> "PhaseAverageModel":
        """Rebuild a model written by :meth:`to_state`.

        Parameters
        ----------
        state : dict
            What :meth:`to_state` returned.

        Returns
        -------
        PhaseAverageModel
            Fitted if the state holds coefficients.

        Raises
        ------
        InputError
            If the state is not a PhaseAverageModel's or its series' order is not the configured one.
        FileFormatError
            If the stored coefficients are not a real 2-D array.
        """
        if not isinstance(state, dict) or state.get("kind") != cls.kind:
            raise InputError(f"{cls.__name__}.from_state: not a {cls.kind} state")
        model = cls(**state["config"])
        if state.get("fitted") is not None:
            model.series_ = FourierSeries(state_array(state["fitted"], "coef", what=f"{cls.__name__}.from_state: "
                                                      "'fitted'", kind="f", ndim=2))
            model.scalar_ = bool(state["fitted"]["scalar"])
            if model.series_.order != model.order:
                raise InputError(f"{cls.__name__}.from_state: series of order {model.series_.order}, "
                                 f"configured order {model.order}")
        return model
