import numpy as np
import pytest

import _meshes
from meshrecon import geometry as G
from meshrecon.dipoles import DENSE_MAX_PAIRS, _choose, dipole_sum, dipole_sum_vjp
from meshrecon.testing import check_vjp


@pytest.fixture(scope="module")
def layer(template_2000):
    V, F = template_2000.V, template_2000.F
    M = G.vertex_normals(V, F) * G.mixed_voronoi_areas(V, F)[:, None]
    rng = np.random.default_rng(8)
    Q = rng.uniform(V.min(0) - 10, V.max(0) + 10, (3000, 3))
    return V, M, Q


def test_fmm_agrees_with_dense_at_eps_1e9(layer):
    X, M, Q = layer
    od, of = dipole_sum(X, M, Q, "dense"), dipole_sum(X, M, Q, "fmm", eps=1e-9)
    assert np.abs(od - of).max() <= 1e-6 * np.abs(od).max()
    w = np.random.default_rng(2).standard_normal(Q.shape[0])
    for a, b in zip(dipole_sum_vjp(X, M, Q, w, "dense"), dipole_sum_vjp(X, M, Q, w, "fmm", eps=1e-9)):
        assert np.abs(a - b).max() <= 1e-6 * np.abs(a).max()


@pytest.mark.parametrize("method", ["dense", "fmm"])
@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_vjp_to_sources_and_moments(method, scale, rng):
    X = scale * rng.standard_normal((25, 3))
    M = scale**2 * rng.standard_normal((25, 3))
    Q = scale * 2.0 * rng.standard_normal((30, 3))
    kw = dict(method=method, eps=1e-12)
    full = method == "dense"  # the per-coordinate sweep is the dense path's; FMM gets directions + Taylor
    rx = check_vjp(lambda x: dipole_sum(x, M, Q, **kw), lambda x, w: dipole_sum_vjp(x, M, Q, w, **kw)[0], X, full=full)
    rm = check_vjp(lambda m: dipole_sum(X, m, Q, **kw), lambda m, w: dipole_sum_vjp(X, m, Q, w, **kw)[1], M, full=full)
    rx.raise_if_failed()
    rm.raise_if_failed()


def test_closed_sphere_quadrature_is_an_occupancy():
    V, F = _meshes.icosphere(4)
    M = G.face_area_vectors(V, F)
    X = G.face_centroids(V, F)
    Q = np.array([[0, 0, 0.0], [0.3, -0.2, 0.1], [2.0, 0, 0], [0, -3.0, 1.0]])
    np.testing.assert_allclose(dipole_sum(X, M, Q, "dense"), [1, 1, 0, 0], atol=2e-3)


def test_coincident_query_skips_that_source(rng):
    X, M = rng.standard_normal((6, 3)), rng.standard_normal((6, 3))
    Q = np.vstack([X[2], [5.0, 5, 5]])
    full = dipole_sum(X, M, Q, "dense")
    without = dipole_sum(np.delete(X, 2, 0), np.delete(M, 2, 0), Q[:1], "dense")
    assert np.isfinite(full).all()
    np.testing.assert_allclose(full[0], without[0], rtol=1e-12)
    np.testing.assert_allclose(dipole_sum(X, M, Q, "fmm", eps=1e-12)[0], full[0], rtol=1e-9)


def test_pruning_is_exact_to_round_off(layer):
    X, M, Q = layer
    w = np.exp(-np.linspace(0, 60, Q.shape[0]))  # most weights vanish
    a = dipole_sum_vjp(X, M, Q, w, "dense")
    b = dipole_sum_vjp(X, M, Q, w, "dense", prune=1e-16)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-14 * np.abs(x).max())
    z = dipole_sum_vjp(X, M, Q, np.zeros(Q.shape[0]))
    assert not np.any(z[0]) and not np.any(z[1])


def test_auto_crossover():
    assert _choose("auto", 1000, DENSE_MAX_PAIRS // 1000) == "dense"
    assert _choose("auto", 1000, DENSE_MAX_PAIRS // 1000 + 1) == "fmm"


def test_bad_inputs(rng):
    X, M, Q = rng.standard_normal((4, 3)), rng.standard_normal((4, 3)), rng.standard_normal((5, 3))
    with pytest.raises(ValueError, match="method"):
        dipole_sum(X, M, Q, "gpu")
    with pytest.raises(ValueError, match=r"moments: expected shape \(4, 3\)"):
        dipole_sum(X, M[:3], Q)
    with pytest.raises(ValueError, match="points: expected finite"):
        dipole_sum(X, M, np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="points: expected at least one point"):
        dipole_sum(X, M, np.zeros((0, 3)))
    with pytest.raises(ValueError, match="eps"):
        dipole_sum(X, M, Q, "fmm", eps=0.0)
    with pytest.raises(ValueError, match=r"w: expected shape \(5\)"):
        dipole_sum_vjp(X, M, Q, np.ones(4))
    with pytest.raises(ValueError, match="prune"):
        dipole_sum_vjp(X, M, Q, np.ones(5), prune=-1.0)
