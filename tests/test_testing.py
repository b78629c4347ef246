"""The gradient-check harness itself: it must pass right gradients and fail wrong ones."""

import numpy as np
import pytest

from meshrecon.testing import check_gradient, check_vjp


def cubic(x):
    return float(np.sum(x**3) + np.sum(x[:-1] * x[1:])), 3 * x**2 + np.r_[x[1:], 0] + np.r_[0, x[:-1]]


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_right_gradient_passes_with_numbers(scale):
    x = scale * np.linspace(0.5, 1.5, 7)
    rep = check_gradient(cubic, x, full=True)
    assert rep.passed, str(rep)
    assert rep.max_rel_error < 1e-8
    assert rep.coordinate_max_rel_error < 1e-8
    assert rep.taylor_slope == pytest.approx(2.0, abs=0.1)
    assert "PASSED" in str(rep) and "Taylor slopes" in str(rep)


def test_slightly_wrong_gradient_fails_every_test():
    x = np.linspace(0.5, 1.5, 7)
    rep = check_gradient(lambda z: (cubic(z)[0], cubic(z)[1] * 1.0001), x, full=True)
    assert not rep.passed
    assert any("directional" in f for f in rep.failures)
    assert any("per-coordinate" in f for f in rep.failures)
    with pytest.raises(AssertionError, match="FAILED"):
        rep.raise_if_failed()


def test_grossly_wrong_gradient_has_taylor_slope_one():
    x = np.linspace(0.5, 1.5, 7)
    rep = check_gradient(lambda z: (cubic(z)[0], cubic(z)[1] * 1.5), x)
    assert rep.taylor_slope == pytest.approx(1.0, abs=0.2)
    assert any("Taylor" in f for f in rep.failures)


def test_single_wrong_coordinate_is_located():
    x = np.linspace(0.5, 1.5, 7)

    def bad(z):
        v, g = cubic(z)
        g = g.copy()
        g[4] += 1e-3
        return v, g

    rep = check_gradient(bad, x, full=True)
    assert not rep.passed
    assert any("flat index 4" in f for f in rep.failures)


def test_linear_function_is_reported_as_linear():
    a = np.arange(1.0, 6.0)
    rep = check_gradient(lambda z: (float(a @ z), a.copy()), np.ones(5))
    assert rep.passed and rep.taylor_linear
    assert "linear" in str(rep)


def test_nonfinite_gradient_fails():
    rep = check_gradient(lambda z: (float(z @ z), np.full_like(z, np.nan)), np.ones(3))
    assert not rep.passed


def test_gradient_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="gradient has shape"):
        check_gradient(lambda z: (0.0, np.zeros(2)), np.ones(3))


def test_check_vjp_of_a_matrix_map():
    A = np.random.default_rng(4).standard_normal((5, 3))

    def forward(x):
        return np.tanh(A @ x)

    def vjp(x, w):
        return A.T @ (w * (1 - np.tanh(A @ x) ** 2))

    assert check_vjp(forward, vjp, np.array([0.1, -0.2, 0.3]), full=True).passed
    assert not check_vjp(forward, lambda x, w: vjp(x, w)[::-1], np.array([0.1, -0.2, 0.3])).passed


def test_two_dimensional_variables_keep_their_shape():
    X = np.arange(6.0).reshape(3, 2) + 1
    rep = check_gradient(lambda Z: (float(np.sum(Z**2)), 2 * Z), X)
    assert rep.passed and rep.size == 6
