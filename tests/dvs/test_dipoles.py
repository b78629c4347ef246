import numpy as np
import pytest

import _meshes
from meshrecon.dvs import compiled
from meshrecon import geometry as G

from meshrecon.dvs.compiled import compiled_available, compiled_info
from meshrecon.dvs.dipoles import (
    DENSE_MAX_PAIRS,
    chosen_method,
    dipole_sum,
    dipole_sum_points_vjp,
    dipole_sum_vjp,
)
from meshrecon.testing import check_gradient, check_vjp


@pytest.mark.parametrize("method", ["dense", "compiled", "fmm"])
def test_points_vjp(layer, method):
    """The pull-back to the query points: gradient-checked, and FMM against dense."""
    X, M, Q = layer
    X, M, Q = X[::7], M[::7], Q[:40]
    w = np.random.default_rng(3).standard_normal(Q.shape[0])

    def f(P):
        return float(w @ dipole_sum(X, M, P, "dense")), dipole_sum_points_vjp(X, M, P, w, method, eps=1e-12)

    check_gradient(f, Q, name=f"points_vjp/{method}", rel_step=1e-6, full=True).raise_if_failed()


@pytest.mark.parametrize("method", ["dense", "compiled", "fmm"])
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
    np.testing.assert_allclose(dipole_sum(X, M, Q, "compiled"), full, rtol=1e-13)
    w = np.array([0.7, -1.3])
    for a, b in zip(dipole_sum_vjp(X, M, Q, w, "dense"), dipole_sum_vjp(X, M, Q, w, "compiled")):
        assert np.isfinite(b).all()
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-14 * np.abs(a).max())


def test_pruning_is_exact_to_round_off(layer):
    X, M, Q = layer
    w = np.exp(-np.linspace(0, 60, Q.shape[0]))  # most weights vanish
    a = dipole_sum_vjp(X, M, Q, w, "dense")
    b = dipole_sum_vjp(X, M, Q, w, "dense", prune=1e-16)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-14 * np.abs(x).max())
    z = dipole_sum_vjp(X, M, Q, np.zeros(Q.shape[0]))
    assert not np.any(z[0]) and not np.any(z[1])


def test_auto_crossover(monkeypatch):
    assert chosen_method("auto", 1000, 10**4) == "compiled"
    assert chosen_method("auto", 8000, 10**6) == "tree"  # above TREE_MIN_PAIRS and TREE_MIN_SOURCES
    assert chosen_method("auto", 10**6, 10**6) == "tree"  # the tree also beats FMM3D at these sizes
    assert chosen_method("dense", 10**6, 10**6) == "dense"
    monkeypatch.setattr(compiled, "_LIB", False)  # as if installed without a C compiler
    assert not compiled_available() and compiled_info() == {"available": False, "threads": 0, "simd_width": 0}
    assert chosen_method("auto", 1000, DENSE_MAX_PAIRS // 1000) == "dense"
    assert chosen_method("auto", 1000, DENSE_MAX_PAIRS // 1000 + 1) == "fmm"
    with pytest.raises(RuntimeError, match="compiled dipole kernels.*not built.*C compiler"):
        dipole_sum(np.zeros((2, 3)), np.ones((2, 3)), np.ones((1, 3)), "compiled")


def test_the_sums_refuse_bad_methods_shapes_points_and_precisions(rng):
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


# ---- the regularised kernel (core > 0) ---------------------------------------------------


def test_core_is_the_regularised_kernel_by_its_formula(rng):
    X, M, Q = rng.standard_normal((6, 3)), rng.standard_normal((6, 3)), rng.standard_normal((4, 3))
    c = 0.4
    r = X[None] - Q[:, None]
    ref = np.einsum("qsk,sk,qs->q", r, M, (np.einsum("qsk,qsk->qs", r, r) + c * c) ** -1.5) / (4 * np.pi)
    for method in ("dense", "compiled", "tree"):
        np.testing.assert_allclose(dipole_sum(X, M, Q, method, core=c), ref, rtol=1e-6 if method == "tree" else 1e-13)
    # a core bounds the sum at a source (the Gauss kernel skips a coincident pair; here it is finite and 0 by symmetry)
    on = dipole_sum(X, M, X[:1], "compiled", core=c)
    assert np.isfinite(on).all()


@pytest.mark.parametrize("method", ["dense", "compiled", "tree"])
def test_core_vjps_are_gradient_checked(method, rng):
    X, M = 3 * rng.standard_normal((40, 3)), rng.standard_normal((40, 3))
    Q = 3 * rng.standard_normal((60, 3))
    kw = dict(method=method, core=0.8)
    full = method == "dense"
    check_vjp(lambda x: dipole_sum(x, M, Q, **kw), lambda x, w: dipole_sum_vjp(x, M, Q, w, **kw)[0], X,
              full=full).raise_if_failed()
    check_vjp(lambda m: dipole_sum(X, m, Q, **kw), lambda m, w: dipole_sum_vjp(X, m, Q, w, **kw)[1], M,
              full=full).raise_if_failed()
    check_vjp(lambda p: dipole_sum(X, M, p, **kw), lambda p, w: dipole_sum_points_vjp(X, M, p, w, **kw), Q,
              full=full).raise_if_failed()


def test_core_leaves_the_far_field_and_tames_the_near_field(template_2000):
    V, F = template_2000.V, template_2000.F
    X, M = G.face_centroids(V, F), G.face_area_vectors(V, F)
    c = np.asarray(V.mean(axis=0))
    far = c + np.array([[400.0, 0, 0], [0, 500.0, 0], [0, 0, -450.0]])
    # an open patch (a closed surface's far field cancels to rounding): relative change O(c^2 / r^2)
    a, b = dipole_sum(X[:300], M[:300], far, "compiled"), dipole_sum(X[:300], M[:300], far, "compiled", core=1.0)
    np.testing.assert_allclose(b, a, rtol=1e-4)
    near = X[:50] + 0.01 * M[:50] / np.linalg.norm(M[:50], axis=1, keepdims=True)  # 10 um off each face centre
    assert np.abs(dipole_sum(X, M, near, "compiled")).max() > 100  # the Gauss kernel's spike
    assert np.abs(dipole_sum(X, M, near, "compiled", core=1.0)).max() < 2


def test_core_refuses_fmm_and_bad_values(rng):
    X, M, Q = rng.standard_normal((4, 3)), rng.standard_normal((4, 3)), rng.standard_normal((5, 3))
    with pytest.raises(ValueError, match="method='fmm': FMM3D has no regularised kernel, got core=0.5"):
        dipole_sum(X, M, Q, "fmm", core=0.5)
    for bad in (-1.0, np.nan, "1"):
        with pytest.raises((ValueError, TypeError), match="core"):
            dipole_sum(X, M, Q, core=bad)
    assert chosen_method("fmm", 4, 5, core=0.0) == "fmm"


def test_core_auto_never_picks_fmm(monkeypatch):
    monkeypatch.setattr(compiled, "_LIB", False)  # without the compiled kernel
    assert chosen_method("auto", 1000, DENSE_MAX_PAIRS // 1000 + 1) == "fmm"
    assert chosen_method("auto", 1000, DENSE_MAX_PAIRS // 1000 + 1, core=1.0) == "dense"
