"""The report helpers: the body path composes cycles on SE(2); the shape projection keeps planar gaits intact."""

import numpy as np
import pytest

from geogait.lie.core import se2_compose
from geogait.viz.report import body_path, shape_projection


def test_body_path_composes_each_cycles_motion_in_its_start_frame():
    nets = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, np.pi / 2], [0.2, 0.0, 0.0]])
    g = body_path(nets, [3, 1, 2.7])  # 2.7 cycles count as 2
    assert g.shape == (1 + 3 + 1 + 2, 3)
    np.testing.assert_allclose(g[3], [0.3, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(g[4], [0.3, 0.0, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(g[-1], [0.3, 0.4, np.pi / 2], atol=1e-12)  # after the turn it swims along +y
    # the same as composing the steps one at a time
    h = np.zeros(3)
    for step in np.repeat(nets, [3, 1, 2], axis=0):
        h = se2_compose(h, step)
    np.testing.assert_allclose(g[-1], h, atol=1e-12)


def test_shape_projection_of_a_planar_gait_keeps_its_geometry():
    rng = np.random.default_rng(0)
    phi = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    plane = np.stack([1.5 * np.cos(phi), 0.5 * np.sin(phi)], -1)
    basis, _ = np.linalg.qr(rng.standard_normal((5, 2)))  # an orthonormal 2-plane in 5 joints
    gaits = (plane @ basis.T + 0.3)[None]
    xy, labels, explained = shape_projection(gaits)
    assert explained == pytest.approx(1.0) and labels[0].startswith("PC 1")
    d = lambda a: np.linalg.norm(a[:, None] - a[None], axis=-1)
    np.testing.assert_allclose(d(xy[0]), d(plane), atol=1e-9)  # distances in the plane are preserved
    assert np.ptp(xy[0][:, 0]) == pytest.approx(3.0, rel=1e-6)  # the long axis comes first
    two, labels2, e2 = shape_projection(plane[None])
    assert labels2 == ("r1 (rad)", "r2 (rad)") and e2 == 1.0 and np.array_equal(two[0], plane)


def test_body_path_on_other_groups():
    """On R^1 the path is the running sum of the cycles' displacements; on SE(3) a screw's repeated steps
    climb its axis: k steps of a twist are exp(k xi)."""
    from geogait.lie.groups import SE3, Translations

    g = body_path(np.array([[0.1], [-0.3]]), [2, 1], Translations(1))
    np.testing.assert_allclose(g[:, 0], [0.0, 0.1, 0.2, -0.1], atol=1e-15)
    xi = np.array([0.1, 0.0, 0.05, 0.0, 0.0, 0.3])  # a screw about z
    path = body_path(SE3.exp(xi)[None], [4], SE3)
    np.testing.assert_allclose(path[-1], SE3.exp(4 * xi), atol=1e-12)
    assert path.shape == (5, 4, 4)


def test_new_figure_passes_subplots_options_and_refuses_unknown_ones():
    """Figure.subplots's own keywords reach it; any other is refused by name (UnknownOptionError, not
    matplotlib's TypeError), before a figure is made."""
    from geogait.errors import UnknownOptionError
    from geogait.viz.plotting import new_figure

    fig, axes = new_figure(2, 3, figsize=(4, 3), squeeze=False, gridspec_kw={"width_ratios": [3, 1, 1]})
    assert axes.shape == (2, 3) and tuple(fig.get_size_inches()) == (4, 3)
    _, ax = new_figure(1, 2, sharey=True)
    assert ax[0].get_shared_y_axes().joined(ax[0], ax[1])
    with pytest.raises(UnknownOptionError, match=r"'sqeeze' \(did you mean 'squeeze'\?\).*gridspec_kw"):
        new_figure(1, 1, sqeeze=False)
