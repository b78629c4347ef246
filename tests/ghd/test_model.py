import numpy as np
import pytest

from meshrecon.ghd import GHDParams, ghd_vertices, ghd_vertices_vjp, project_displacement
from meshrecon.ghd.harmonics import harmonic_basis
from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix
from meshrecon.testing import check_vjp


@pytest.fixture(scope="module")
def basis(template_small):
    return harmonic_basis(template_small.V, template_small.F, n_modes=16)


def _random_params(basis, rng, scale=1.0):
    return GHDParams(
        phi=scale * rng.standard_normal((basis.n_modes, 3)),
        q=rng.standard_normal(4),
        s=0.8 + 0.4 * rng.random(),
        t=scale * rng.standard_normal(3),
    )


def test_identity_gives_template(basis):
    np.testing.assert_array_equal(ghd_vertices(basis, GHDParams.identity(basis.n_modes)), basis.V0)


def test_similarity_only(basis):
    p = GHDParams.identity(basis.n_modes)
    p.q = quaternion_from_axis_angle([1.0, 2.0, 0.5], 0.7)
    p.s, p.t = 1.3, np.array([10.0, -5.0, 2.0])
    R = rotation_matrix(p.q)
    np.testing.assert_allclose(ghd_vertices(basis, p), 1.3 * basis.V0 @ R.T + p.t, atol=1e-12)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_vjp_to_all_parameters(basis, rng, scale):
    # scale the template and the parameters together: a basis on coordinates of that size
    b = type(basis)(V0=basis.V0 * scale / 40.0, F=basis.F, U=basis.U, eigenvalues=basis.eigenvalues, options=basis.options)
    p = _random_params(b, rng, scale)
    K = b.n_modes

    def forward(x):
        return ghd_vertices(b, GHDParams.from_vector(x, K))

    def vjp(x, G):
        return ghd_vertices_vjp(b, GHDParams.from_vector(x, K), G).to_vector()

    # per-coordinate scales: coefficients and translation in mm, quaternion and scale unitless
    S = GHDParams(np.full((K, 3), scale), np.ones(4), 1.0, np.full(3, scale)).to_vector()
    rep = check_vjp(forward, vjp, p.to_vector(), full=True, scale=S)
    rep.raise_if_failed()


def test_projection_recovers_coefficients(basis, rng):
    phi = rng.standard_normal((basis.n_modes, 3))
    np.testing.assert_allclose(project_displacement(basis, basis.U @ phi), phi, atol=1e-12)


def test_vector_round_trip_and_shape_errors(basis, rng):
    p = _random_params(basis, rng)
    x = p.to_vector()
    assert x.shape == (3 * basis.n_modes + 8,)
    np.testing.assert_array_equal(GHDParams.from_vector(x, basis.n_modes).to_vector(), x)
    with pytest.raises(ValueError, match=r"x: expected shape"):
        GHDParams.from_vector(x[:-1], basis.n_modes)
    bad = GHDParams(np.zeros((3, 3)), p.q, 1.0, p.t)
    with pytest.raises(ValueError, match="params.phi"):
        ghd_vertices(basis, bad)
    with pytest.raises(ValueError, match="params.s"):
        ghd_vertices(basis, GHDParams(p.phi, p.q, float("nan"), p.t))
    with pytest.raises(ValueError, match="G: expected shape"):
        ghd_vertices_vjp(basis, p, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="D: expected shape"):
        project_displacement(basis, np.zeros((2, 3)))
