"""Coverage of goals by library words (eq. 3.2): against a brute-force evaluation, on SE(2) and SE(3)."""

import itertools

import numpy as np
import pytest
from scipy.linalg import expm, logm

from geogait.coverage import CoverageObjective, coverage_cost, library_words
from geogait.lie.groups import SE2, SE3, Translations
from geogait.optimize.objectives import objective_from_dict


def _se3_random(rng, n, scale=0.5):
    out = np.empty((n, 4, 4))
    for i in range(n):
        v = rng.normal(scale=scale, size=6)
        X = np.zeros((4, 4))
        X[:3, 3] = v[:3]
        w = v[3:]
        X[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
        out[i] = expm(X)
    return out


def _random(group, rng, n):
    if group is SE3:
        return _se3_random(rng, n)
    if group is SE2:
        return np.column_stack([rng.normal(scale=0.5, size=(n, 2)), rng.uniform(-3, 3, n)])
    return rng.normal(size=(n, group.dim))


def _as_matrix(group, g):
    """A pose as a homogeneous matrix (SE(2): (x, y, theta) -> 3 x 3; SE(3) poses already are 4 x 4)."""
    if group is SE2:
        x, y, th = g
        return np.array([[np.cos(th), -np.sin(th), x], [np.sin(th), np.cos(th), y], [0.0, 0.0, 1.0]])
    return np.asarray(g, dtype=float)


def _matrix_distance(G, W):
    """sqrt(|v|^2 + (|omega| / pi)^2) of the matrix logarithm (scipy.linalg.logm) of G^-1 W.

    Written from the definition (eq. 3.2 with half a turn weighted like one body
    length), sharing nothing with geogait's closed-form logs.
    """
    X = logm(np.linalg.inv(G) @ W)
    assert np.max(np.abs(np.imag(X))) < 1e-10  # the principal logarithm of a rigid motion is real
    X = np.real(X)
    m = X.shape[0] - 1  # 2 (SE(2)) or 3 (SE(3))
    v = X[:m, m]
    omega = X[1, 0] if m == 2 else np.array([X[2, 1], X[0, 2], X[1, 0]])
    return float(np.sqrt(v @ v + np.sum(np.square(omega)) / np.pi**2))


def _brute_force(group, nets, goals, weights, k):
    """Explicit list of words, plain loops, one word at a time, independent of geogait's group maps.

    SE(2) and SE(3): products of homogeneous matrices (``@``, inverses by
    :func:`numpy.linalg.inv`) and the distance through :func:`scipy.linalg.logm`;
    R^k: sums of vectors and the Euclidean distance.
    """
    if isinstance(group, Translations):
        letters = [np.asarray(g, dtype=float) for g in nets] + [-np.asarray(g, dtype=float) for g in nets]
        compose, distance = np.add, lambda G, W: float(np.linalg.norm(W - G))
        goals = [np.asarray(G, dtype=float) for G in goals]
    else:
        mats = [_as_matrix(group, g) for g in nets]
        letters = mats + [np.linalg.inv(m) for m in mats]
        compose, distance = np.matmul, _matrix_distance
        goals = [_as_matrix(group, G) for G in goals]
    best = np.full(len(goals), np.inf)
    for length in range(1, k + 1):
        for word in itertools.product(range(len(letters)), repeat=length):
            g = letters[word[0]]
            for a in word[1:]:
                g = compose(g, letters[a])
            for i, goal in enumerate(goals):
                best[i] = min(best[i], distance(goal, g))
    return float(np.sum(weights * best) / np.sum(weights))


@pytest.mark.slow
@pytest.mark.parametrize("group", [SE2, SE3, Translations(2)], ids=["SE2", "SE3", "R2"])
def test_coverage_matches_brute_force(group):
    rng = np.random.default_rng(3)
    for K, k in ((1, 3), (2, 2), (3, 2)):
        nets = _random(group, rng, K)
        goals = _random(group, rng, 7)
        weights = rng.uniform(0.1, 2, 7)
        fast = coverage_cost(library_words(nets, k, group), goals, weights, group)
        assert fast == pytest.approx(_brute_force(group, nets, goals, weights, k), abs=1e-12)
        obj = CoverageObjective(goals, weights, n_gaits=K, k=k, group=group)
        assert obj(nets[None], None)[0] == pytest.approx(-fast, abs=1e-15)


def test_word_count_and_monotone_in_k_and_order_invariant():
    rng = np.random.default_rng(0)
    nets = _random(SE2, rng, 3)
    assert library_words(nets, 4, SE2).shape == (1554, 3)  # 6 + 36 + 216 + 1296 (issue 14)
    goals = _random(SE2, rng, 25)
    h = [coverage_cost(library_words(nets, k, SE2), goals, None, SE2) for k in range(1, 5)]
    assert np.all(np.diff(h) <= 1e-15)  # more words can only bring a goal closer
    perm = rng.permutation(25)
    assert coverage_cost(library_words(nets, 3, SE2), goals[perm], None, SE2) == pytest.approx(h[2], abs=1e-14)


def test_soft_minimum_tends_to_the_minimum_and_batches():
    rng = np.random.default_rng(1)
    libs = np.stack([_random(SE3, rng, 2) for _ in range(3)])  # (3 libraries, 2 gaits, 4, 4)
    goals = _random(SE3, rng, 5)
    hard = CoverageObjective(goals, n_gaits=2, k=2, group=SE3).cost(libs)
    soft = CoverageObjective(goals, n_gaits=2, k=2, group=SE3, temperature=1e-4).cost(libs)
    assert hard.shape == (3,)
    assert np.all(soft <= hard + 1e-15) and np.allclose(soft, hard, atol=1e-3)
    one = [CoverageObjective(goals, n_gaits=2, k=2, group=SE3).cost(libs[i]) for i in range(3)]
    np.testing.assert_allclose(hard, one, rtol=0, atol=1e-15)


def test_a_library_that_cannot_move_scores_the_goals_distance_to_the_identity():
    goals = _random(SE2, np.random.default_rng(2), 9)
    h = CoverageObjective(goals, n_gaits=2, k=3).cost(np.zeros((2, 3)))
    assert h == pytest.approx(np.mean(SE2.distance(SE2.identity(), goals)), abs=1e-14)


def test_configuration_round_trip():
    goals = _random(SE2, np.random.default_rng(4), 4)
    obj = CoverageObjective(goals, [1, 2, 3, 4], n_gaits=3, k=2)
    back = objective_from_dict(obj.to_dict())
    assert back.to_dict() == obj.to_dict()
    nets = _random(SE2, np.random.default_rng(5), 3)
    assert back(nets, None) == obj(nets, None)
    with pytest.raises(ValueError, match="weights"):
        CoverageObjective(goals, [1, -1, 1, 1], n_gaits=1)
