import signal

import numpy as np
import pytest

from meshrecon.fitting.optimize import Constraint, minimize

A = np.diag([1.0, 10.0, 100.0])


def quad(x):
    return 0.5 * x @ A @ x - x.sum(), A @ x - 1.0


@pytest.mark.parametrize("method", ["lbfgs", "mma", "scipy"])
def test_minimises_a_quadratic(method):
    r = minimize(quad, np.zeros(3), method=method)
    np.testing.assert_allclose(r.x, [1.0, 0.1, 0.01], atol=1e-5)
    assert r.success and r.status > 0 and r.nfev == len(r.history)
    assert r.as_dict()["method"] == method


def test_mma_respects_a_real_constraint():
    c = Constraint(lambda x: (x[0] - 0.5, np.array([1.0, 0.0, 0.0])), "x0<=0.5")
    r = minimize(quad, np.zeros(3), method="mma", constraints=[c])
    assert r.x[0] <= 0.5 + 1e-6 and r.x[0] == pytest.approx(0.5, abs=1e-4)
    assert "x0<=0.5" in r.constraint_values


class Boom(RuntimeError):
    pass


def test_exception_in_objective_surfaces_as_itself_with_lbfgs():
    calls = []

    def f(x):
        calls.append(1)
        if len(calls) == 4:
            raise Boom("objective failed")
        return quad(x)

    with pytest.raises(Boom, match="objective failed"):
        minimize(f, np.zeros(3), method="lbfgs")


def test_ctrl_c_inside_the_objective_surfaces_as_keyboard_interrupt():
    calls = []

    def f(x):
        calls.append(1)
        if len(calls) == 3:
            signal.raise_signal(signal.SIGINT)  # what Ctrl-C does
        return quad(x)

    # the default Ctrl-C handler, whatever state earlier tests left (this tests minimize, not them)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            r = minimize(f, np.zeros(3), method="lbfgs")
            pytest.fail(f"minimize returned after {len(calls)} calls ({r.message}); previous SIGINT handler {previous!r}")
    finally:
        signal.signal(signal.SIGINT, previous)
    assert len(calls) == 3  # the run stopped at once


def test_nan_is_not_success():
    with pytest.raises(FloatingPointError, match="evaluation 1"):
        minimize(lambda x: (float("nan"), np.zeros_like(x)), np.zeros(3))


def test_unchanged_start_is_not_converged():
    r = minimize(lambda x: (1.0, np.zeros_like(x)), np.ones(2), method="lbfgs")
    assert not r.success and "nothing improved" in r.message


def test_keeps_the_best_point_and_records_maxeval():
    r = minimize(quad, np.full(3, 5.0), method="lbfgs", maxeval=3)
    assert r.fun == min(r.history) and r.status == 5 and not r.success


def test_bad_arguments():
    with pytest.raises(ValueError, match="method"):
        minimize(quad, np.zeros(3), method="adam")
    with pytest.raises(ValueError, match="only method 'mma'"):
        minimize(quad, np.zeros(3), constraints=[Constraint(lambda x: (0.0, x))])
    with pytest.raises(ValueError, match="finite"):
        minimize(quad, np.array([np.nan, 0, 0]))
    with pytest.raises(ValueError, match="gradient has shape"):
        minimize(lambda x: (0.0, np.zeros(2)), np.zeros(3))
