"""Checks of a stored phase-local model's state: what :meth:`PhaseLocalModel.from_state` refuses.

A model file is data, never code, and whatever it holds is checked before a
model is rebuilt from it (issue 25): the configuration's integers within
:data:`MAX_FOURIER_ORDER` and :data:`MAX_N_PHASES`, every fitted array real and
finite, the fit's diagnostics of the sizes the configuration implies, and the
stored covariances symmetric positive semi-definite (:func:`check_covariances`)
with variances that agree with the residual RMS. They live apart from
:mod:`geogait.models.local` so the model class holds the model and this module
the rules a file must obey.
"""

from __future__ import annotations

import numpy as np

from geogait.data.fileio import FileFormatError, state_array
from geogait.phase.gait import phase_grid
from geogait.models._local import LocalFitInfo

__all__ = ["check_covariances", "MAX_FOURIER_ORDER", "MAX_N_PHASES", "COVARIANCE_RTOL", "RESIDUAL_RELATION_RTOL"]

#: Largest Fourier order a model file may declare (issue 25, item 4). A series of order K needs at
#: least 2K + 1 independent samples per cycle to be determined; the recordings geogait models have
#: about 100 samples per cycle (thesis §2.6, eq. 2.18), so K <= 50 is what data can determine, and the
#: defaults are 8 to 12. 1000 leaves a factor of 20 for densely sampled recordings, while an order
#: such as 1e308 (a crafted file) is refused before anything allocates 2K + 1 coefficients per value.
MAX_FOURIER_ORDER = 1000
#: Most phases a model file may declare for its local regressions (issue 25, item 4). Each phase
#: needs ``min_samples_factor`` (3) samples per unknown in its neighbourhood; the default is 48 phases
#: and the thesis's trials hold a few thousand samples, so more than 4096 phases cannot each have
#: their own data.
MAX_N_PHASES = 4096
#: Relative tolerance of the symmetry and positive-semi-definiteness checks of stored covariances:
#: an entry may differ from its transpose, and an eigenvalue may fall below zero, by this fraction of
#: the matrix's largest |eigenvalue|. Rounding in ``(V / w) @ V.T`` (the OLS covariance of
#: :func:`~geogait.models._local.solve_local`) is about P * 2.2e-16 of that (P <= a few hundred
#: unknowns), so 1e-8 leaves a wide margin; a negated or tampered matrix is off by order 1.
COVARIANCE_RTOL = 1e-8
#: Relative tolerance between a stored residual variance and the one its residual RMS gives
#: (:func:`_check_residual_variances`): both come from the same residuals, in sums of a few hundred
#: squares (rounding about 1e-13 relative), so 1e-6 allows for any BLAS while an edited value is off by
#: order 1.
RESIDUAL_RELATION_RTOL = 1e-6


def _info_from_state(info, M: int, k: int, P: int, what: str) -> LocalFitInfo:
    """The fit's diagnostics of a model file, each array checked against the sizes the configuration implies.

    Parameters
    ----------
    info : dict
        The state's ``fitted.info``.
    M, k, P : int
        Phases (``config.n_phases``), outputs and unknowns (from the stored
        design) of the model.
    what : str
        Who reads it, for the message.

    Returns
    -------
    LocalFitInfo

    Raises
    ------
    FileFormatError
        Naming ``fitted.info.<entry>`` when an entry is missing or not an array
        of its shape (``phases``, ``n_samples``, ``radius``, ``rank`` (M,),
        ``residual_rms`` (M, k)), ``n_unknowns`` is not P, the phases are not
        the model's grid, or a count, radius, rank or RMS is out of its range
        (``n_samples`` integers >= 1, ``rank`` integers 0 to P, ``radius`` and
        ``residual_rms`` >= 0).
    """
    fix = "the file was altered or corrupted; re-fit the model"
    if not isinstance(info, dict):
        raise FileFormatError(f"{what}: 'fitted.info' must be a dict, got {type(info).__name__} ({fix})")
    shapes = {"phases": (M,), "n_samples": (M,), "radius": (M,), "rank": (M,), "residual_rms": (M, k)}
    arrays = {}
    for key, shape in shapes.items():
        value = info.get(key)
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "fiu" or value.shape != shape:
            got = (f"shape {value.shape} of dtype {value.dtype}" if isinstance(value, np.ndarray)
                   else type(value).__name__)
            raise FileFormatError(f"{what}: 'fitted.info.{key}' must be an array of shape {shape} ({M} phases"
                                  f"{f', {k} outputs' if len(shape) == 2 else ''}), got {got} ({fix})")
        arrays[key] = value
    n_unknowns = info.get("n_unknowns")
    if isinstance(n_unknowns, bool) or not isinstance(n_unknowns, (int, np.integer)) or n_unknowns != P:
        raise FileFormatError(f"{what}: 'fitted.info.n_unknowns' is {n_unknowns!r}, but the stored design has "
                              f"{P} unknowns ({fix})")
    if not np.allclose(arrays["phases"], phase_grid(M), rtol=0.0, atol=1e-9):
        raise FileFormatError(f"{what}: 'fitted.info.phases' are not the {M} model phases 2 pi m / {M} ({fix})")
    counts, rank = arrays["n_samples"], arrays["rank"]
    rules = (("n_samples", counts.dtype.kind in "iu" and bool(np.all(counts >= 1)), "sample counts >= 1 (integers)"),
             ("rank", rank.dtype.kind in "iu" and bool(np.all((rank >= 0) & (rank <= P))),
              f"ranks from 0 to {P} (integers)"),
             ("radius", bool(np.all(arrays["radius"] >= 0)), "radii >= 0"),
             ("residual_rms", bool(np.all(arrays["residual_rms"] >= 0)), "RMS values >= 0"))
    for key, good, rule in rules:
        if not good:
            raise FileFormatError(f"{what}: 'fitted.info.{key}' must hold {rule} ({fix})")
    return LocalFitInfo(phases=arrays["phases"].astype(float), n_samples=counts, radius=arrays["radius"].astype(float),
                        rank=rank, n_unknowns=int(n_unknowns), residual_rms=arrays["residual_rms"].astype(float))


def _check_residual_variances(S, info: LocalFitInfo, what: str) -> None:
    """Refuse residual covariances whose variances disagree with the fit's residual RMS.

    :func:`~geogait.models._local.solve_local` stores both from the same
    residuals: ``S[m, a, a] = N_m rms[m, a]^2 / max(N_m - P, 1)`` with
    ``N_m`` the samples of phase m. A residual covariance edited since (a
    variance raised, a matrix scaled) breaks that, by far more than the
    rounding :data:`COVARIANCE_RTOL` allows. Raises
    :class:`~geogait.data.fileio.FileFormatError` naming ``fitted.resid_cov``.
    """
    N = info.n_samples.astype(float)[:, None]
    expected = N * info.residual_rms**2 / np.maximum(N - info.n_unknowns, 1.0)
    stored = np.diagonal(S, axis1=1, axis2=2)
    scale = np.maximum(np.max(np.abs(expected), axis=0), np.max(np.abs(stored), axis=0))  # per output
    bad = np.abs(stored - expected) > RESIDUAL_RELATION_RTOL * np.maximum(np.abs(expected), 1e-12 * scale)
    if np.any(bad):
        m, a = (int(x) for x in np.argwhere(bad)[0])
        raise FileFormatError(f"{what}: 'fitted.resid_cov' matrix {m} has the variance {stored[m, a]:.6g} for output "
                              f"{a}, but the fit's residual RMS ('fitted.info.residual_rms' {info.residual_rms[m, a]:.6g}"
                              f" over {int(info.n_samples[m])} samples, {info.n_unknowns} unknowns) gives "
                              f"{expected[m, a]:.6g}; the file was altered or corrupted, re-fit the model")


def _check_config_integers(config, what: str) -> None:
    """Refuse a stored configuration whose ``order`` or ``n_phases`` is not an integer within its bound."""
    if not isinstance(config, dict):
        raise FileFormatError(f"{what}: 'config' must be a dict, got {type(config).__name__}")
    for key, low, high, bound in (("order", 0, MAX_FOURIER_ORDER, "MAX_FOURIER_ORDER"),
                                  ("n_phases", 3, MAX_N_PHASES, "MAX_N_PHASES")):
        value = config.get(key)  # None too: to_state always writes the order it fitted with (an integer)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
            raise FileFormatError(f"{what}: 'config.{key}' must be an integer from {low} to {high} ({bound}), "
                                  f"got {value!r}"[:300] + "; the file was altered or corrupted, re-fit the model")


def _real_array(fitted: dict, key: str, what: str, *, ndim: int) -> np.ndarray:
    """``fitted[key]`` as a finite real float array of ``ndim`` dimensions, else :class:`FileFormatError`."""
    value = fitted.get(key)
    if not isinstance(value, np.ndarray):
        raise FileFormatError(f"{what}: 'fitted.{key}' must be an array, got {type(value).__name__}")
    if value.dtype.kind == "c":
        raise FileFormatError(f"{what}: 'fitted.{key}' holds complex values; a model stores real numbers only "
                              "(the file was altered or corrupted; re-fit the model)")
    return state_array(fitted, key, what=f"{what}: 'fitted'", kind="f", ndim=ndim)


def check_covariances(C, *, name: str, what: str, rtol: float = COVARIANCE_RTOL) -> None:
    """Refuse a stack of covariance matrices that are not real, finite, symmetric and positive semi-definite.

    Parameters
    ----------
    C : ndarray (..., m, m)
        The matrices (one per phase, say).
    name : str
        The entry's name for the message (e.g. ``"fitted.coef_cov"``).
    what : str
        Who reads it, for the message (e.g. ``"StokesConnectionModel.from_state"``).
    rtol : float
        Tolerance of both checks relative to each matrix's largest
        |eigenvalue| (:data:`COVARIANCE_RTOL`).

    Returns
    -------
    None

    Raises
    ------
    FileFormatError
        Naming the entry, the first bad matrix's index and what is wrong:
        complex, NaN or infinite entries, a matrix that is not square or not
        symmetric within ``rtol``, or an eigenvalue below ``-rtol`` times the
        largest |eigenvalue|.
    """
    C = np.asarray(C)
    fix = "the file was altered or corrupted; re-fit the model"
    if C.dtype.kind == "c":
        raise FileFormatError(f"{what}: '{name}' holds complex values; a covariance is real ({fix})")
    if C.dtype.kind not in "fiu":
        raise FileFormatError(f"{what}: '{name}' has dtype {C.dtype}; a covariance is a real float array ({fix})")
    C = C.astype(float)
    if C.ndim < 2 or C.shape[-1] != C.shape[-2]:
        raise FileFormatError(f"{what}: '{name}' has shape {C.shape}; covariances are square matrices ({fix})")
    flat = C.reshape((-1,) + C.shape[-2:])
    finite = np.all(np.isfinite(flat), axis=(1, 2))
    if not finite.all():
        raise FileFormatError(f"{what}: '{name}' holds NaN or infinite values (matrix {int(np.argmin(finite))}); "
                              f"a covariance is finite ({fix})")
    if flat.size == 0:
        return
    # scale each matrix before the checks: no overflow for absurd but finite values
    scale = np.max(np.abs(flat), axis=(1, 2))
    unit = flat / np.where(scale > 0, scale, 1.0)[:, None, None]
    asym = np.max(np.abs(unit - np.swapaxes(unit, 1, 2)), axis=(1, 2))
    if np.any(asym > rtol):
        m = int(np.argmax(asym))
        raise FileFormatError(f"{what}: '{name}' matrix {m} is not symmetric (entries differ from their "
                              f"transpose by {asym[m]:.3g} of the largest entry); a covariance is symmetric ({fix})")
    w = np.linalg.eigvalsh(0.5 * (unit + np.swapaxes(unit, 1, 2)))  # (B, m), ascending
    top = np.max(np.abs(w), axis=1)
    low = w[:, 0] < -rtol * top
    if np.any(low):
        m = int(np.argmax(low))
        raise FileFormatError(f"{what}: '{name}' matrix {m} is not positive semi-definite (smallest eigenvalue "
                              f"{w[m, 0] * scale[m]:.3g} against a largest |eigenvalue| of {top[m] * scale[m]:.3g}); "
                              f"a covariance has no negative variances ({fix})")
