"""The vertex-wise baseline's regularisers (Laplacian smoothness, edge lengths) and the Chamfer term."""

import pytest

import _meshes
from meshrecon.fitting.terms import SmoothnessTerm, chamfer_term, edge_term, laplacian_term
from meshrecon.geometry import edge_lengths
from meshrecon.testing import check_gradient

from _terms import FUNCTION_FD, check_term


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_gradients_at_every_scale(deformed, template_small, scale):
    V, F = deformed
    t = template_small
    terms = {
        "chamfer": lambda x: chamfer_term(x, F, scale * (t.V[::3] + 0.3), scale * t.V, t.F),
        "laplacian": lambda x: laplacian_term(x, F, scale * t.V),
        "edges": lambda x: edge_term(x, F, scale * edge_lengths(t.V, t.F)),
    }
    for name, fn in terms.items():
        check_gradient(fn, V * scale, name=name, **FUNCTION_FD).raise_if_failed()


def test_values_on_known_displacements_edges_and_spheres(template_small):
    t = template_small
    # Laplacian of a displacement: blind to translations, quadratic in the displacement
    D = _meshes.deformed_template(t, amplitude=1.0)[0] - t.V
    one = laplacian_term(t.V + D, t.F, t.V)[0]
    assert one > 0 and laplacian_term(t.V + 2 * D + [5.0, -3.0, 1.0], t.F, t.V)[0] == pytest.approx(4 * one)
    # every edge 10 % longer: ((l - l0) / l0)^2 = 0.01 on every edge
    assert edge_term(1.1 * t.V, t.F, edge_lengths(t.V, t.F), weight=2.0)[0] == pytest.approx(0.02)
    assert chamfer_term(t.V, t.F, t.V, t.V, t.F)[0] == pytest.approx(0.0, abs=1e-18)
    # concentric spheres 1 mm apart: every distance is 1 mm (to the polyhedral error), both ways
    S, SF = _meshes.icosphere(4, radius=10.0)
    from meshrecon.geometry import surface_points

    c = chamfer_term(S * 1.1, SF, surface_points(S, SF, 4000, seed=1), S, SF)[0]
    assert c == pytest.approx(2.0, rel=0.03)


def test_the_smoothness_term(pre, template_small):
    term = SmoothnessTerm(pre, template_small.V, 0.5)
    assert term({"V": template_small.V})[0] == 0.0
    check_term(term, {"V": _meshes.deformed_template(template_small)[0]}, "smoothness")
