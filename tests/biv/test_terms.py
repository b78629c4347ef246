"""The separation of the RV from the LV: value against the analytic depth inside a sphere, gradient checks."""

import numpy as np
import pytest

import _meshes
from meshrecon.biv.terms import SeparationTerm, separation_penalty
from meshrecon.testing import check_gradient

FD = dict(rel_step=1e-7, taylor_rel_step=1e-4, full=False, n_directions=6)


def _points(scale, seed=0):
    """Points in a shell round the unit sphere (scaled): some inside, some outside, none on it."""
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((60, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    r = np.where(rng.random(60) < 0.5, rng.uniform(0.6, 0.9, 60), rng.uniform(1.1, 1.4, 60))
    return scale * r[:, None] * d


def test_separation_is_the_mean_squared_depth_inside():
    V, F = _meshes.icosphere(4, 10.0)
    P = _points(10.0)
    value, _ = separation_penalty(P, V, F)
    r = np.linalg.norm(P, axis=1)
    # the polyhedron's faces lie inside the sphere by at most 0.03 mm at this level
    depth = np.maximum(10.0 - r, 0.0)
    assert value == pytest.approx(np.mean(depth**2), rel=0.02)
    assert separation_penalty(P[r > 10.5], V, F)[0] == 0.0
    v2, _ = separation_penalty(P, V, F, margin=1.0, scale=2.0)
    assert v2 == pytest.approx(np.mean(np.maximum(11.0 - r, 0.0) ** 2) / 4.0, rel=0.02)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_separation_gradient(scale):
    V, F = _meshes.icosphere(3, scale)
    P = _points(scale, seed=1)
    rep = check_gradient(lambda x: separation_penalty(x, V, F, margin=0.05 * scale, scale=scale), P,
                         name=f"separation/{scale}", **FD)
    rep.raise_if_failed()


def test_separation_term_reads_the_vertices():
    V, F = _meshes.icosphere(3, 20.0)
    term = SeparationTerm(V, F, weight=0.5)
    P = _points(20.0, seed=2)
    value, cot = term({"V": P})
    assert set(cot) == {"V"} and value == pytest.approx(0.5 * separation_penalty(P, V, F)[0])
    check_gradient(lambda x: (term({"V": x})[0], term({"V": x})[1]["V"]), P, name="SeparationTerm", **FD).raise_if_failed()


def test_a_wrong_separation_gradient_fails_the_check():
    V, F = _meshes.icosphere(3, 1.0)
    P = _points(1.0, seed=3)
    rep = check_gradient(lambda x: (separation_penalty(x, V, F)[0], 0.9 * separation_penalty(x, V, F)[1]), P,
                         name="wrong", **FD)
    assert not rep.passed
