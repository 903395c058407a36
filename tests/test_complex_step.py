"""Complex-step differentiation through the Stokesian systems.

``A(r + i h e_j).imag / h`` (h = 1e-30) must be dA/dr_j: the systems evaluate
complex shapes with complex-analytic arithmetic.
"""

import warnings

import numpy as np
import pytest

from geogait.systems import (LinkedDragSwimmer, PaddleBoat, PurcellSwimmer, ThreeBranchSwimmer,
                             TwoSliderSwimmer)
from geogait.systems.base import check_shapes

SYSTEMS = {
    "purcell3": PurcellSwimmer(3),
    "purcell5": PurcellSwimmer(5),
    "two_slider": TwoSliderSwimmer(),
    "three_branch": ThreeBranchSwimmer(),
    "paddle1": PaddleBoat(1),
    "paddle2": PaddleBoat(2),
}
H_CS = 1e-30
H_FD = 1e-6


def _shapes(system, seed, size=4):
    r = np.random.default_rng(seed).uniform(-1.2, 1.2, size=(size, system.shape_dim))
    if isinstance(system, TwoSliderSwimmer):
        r = np.abs(r) + 0.1  # its sliders have strictly positive displacements
    return r


def _complex_step(system, r, j):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. ComplexWarning: an imaginary part was dropped
        return system.connection_and_metric(r + 1j * H_CS * np.eye(system.shape_dim)[j])


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_complex_step_matches_central_differences(name):
    sys_ = SYSTEMS[name]
    r = _shapes(sys_, 1)
    for j in range(sys_.shape_dim):
        e = H_FD * np.eye(sys_.shape_dim)[j]
        Ac, Mc = _complex_step(sys_, r, j)
        Ap, Mp = sys_.connection_and_metric(r + e)
        Am, Mm = sys_.connection_and_metric(r - e)
        for cs, fd in ((Ac.imag / H_CS, (Ap - Am) / (2 * H_FD)), (Mc.imag / H_CS, (Mp - Mm) / (2 * H_FD))):
            scale = np.linalg.norm(cs, axis=(-2, -1))
            assert np.all(scale > 1e-6), "a derivative that vanishes tests nothing"
            rel = np.linalg.norm(cs - fd, axis=(-2, -1)) / scale
            assert rel.max() < 1e-6, (name, j, rel.max())


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_real_part_of_complex_evaluation_is_the_real_evaluation(name):
    """The link geometry is elementwise and reproduces the real evaluation bit for bit. The
    connection and metric go through complex BLAS/LAPACK (zgemm, zgesv), whose summation
    order differs from the real kernels', so there the real part agrees to rounding (a few ulp)."""
    sys_ = SYSTEMS[name]
    r = _shapes(sys_, 2)
    A, M = sys_.connection_and_metric(r)
    assert A.dtype == M.dtype == np.float64
    for j in range(sys_.shape_dim):
        Ac, Mc = _complex_step(sys_, r, j)
        assert Ac.dtype == Mc.dtype == np.complex128
        for c, x in ((Ac, A), (Mc, M)):
            scale = np.abs(x).max(axis=(-2, -1), keepdims=True)
            assert np.all(np.abs(c.real - x) <= 4 * np.finfo(float).eps * scale), (name, j)
        if isinstance(sys_, LinkedDragSwimmer):
            frames = sys_.link_frames(check_shapes(r, sys_.shape_dim, "test"))
            frames_c = sys_.link_frames(r + 1j * H_CS * np.eye(sys_.shape_dim)[j])
            for c, x in zip(frames_c, frames):
                np.testing.assert_array_equal(np.real(c), x)


@pytest.mark.parametrize("name", ["purcell3", "three_branch", "paddle2"])
def test_complex_step_of_link_geometry(name):
    """link_frames' own derivatives dp, dbeta are the complex-step derivatives of p, beta."""
    sys_ = SYSTEMS[name]
    r = _shapes(sys_, 3)
    p, beta, dp, dbeta = sys_.link_frames(r)
    for j in range(sys_.shape_dim):
        pc, bc, _, _ = sys_.link_frames(r + 1j * H_CS * np.eye(sys_.shape_dim)[j])
        np.testing.assert_allclose(pc.imag / H_CS, dp[..., j], atol=1e-14)
        np.testing.assert_allclose(np.imag(bc) / H_CS, dbeta[..., j], atol=1e-14)


def test_check_shapes_keeps_complex_and_casts_the_rest_to_float():
    assert check_shapes([1, 2], 2, "t").dtype == np.float64
    assert check_shapes(np.ones(2, dtype=np.float32), 2, "t").dtype == np.float64
    assert check_shapes(np.array([True, False]), 2, "t").dtype == np.float64
    z = check_shapes([1 + 2j, 3], 2, "t")
    assert z.dtype == np.complex128 and z[0] == 1 + 2j
    assert check_shapes(np.ones((3, 2), dtype=np.complex64), 2, "t").dtype == np.complex128
    x = np.ones((3, 2))
    assert check_shapes(x, 2, "t") is x  # no copy of a float array
    for bad in (np.zeros(3, dtype=complex), np.complex128(1.0), np.zeros((2, 3))):
        with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
            check_shapes(bad, 2, "who")
