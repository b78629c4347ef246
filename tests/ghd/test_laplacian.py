import igl
import numpy as np
import pytest
import scipy.sparse.linalg as spla

import _meshes
from meshrecon.ghd import laplacian as lap


@pytest.mark.parametrize(
    "build",
    [
        lambda V, F: lap.cotangent_laplacian(V, F),
        lambda V, F: lap.inverse_edge_length_laplacian(V, F),
        lambda V, F: lap.unweighted_laplacian(F, V.shape[0]),
        lambda V, F: lap.mixed_laplacian(V, F),
    ],
    ids=["cot", "inverse_edge", "unweighted", "mixed"],
)
def test_symmetric_with_constant_null_space_and_psd(build, template_small):
    V, F = template_small.V, template_small.F
    L = build(V, F)
    assert abs(L - L.T).max() < 1e-12
    assert np.abs(L @ np.ones(V.shape[0])).max() < 1e-10
    lo = spla.eigsh(L, k=1, sigma=-0.5, which="LM")[0][0]
    assert lo > -1e-9


def test_cotangent_is_negated_libigl():
    V, F = _meshes.bumpy_sphere()
    assert abs(lap.cotangent_laplacian(V, F) + igl.cotmatrix(V, F)).max() < 1e-14


def test_inverse_edge_length_weights():
    V, F = _meshes.tetrahedron()
    L = lap.inverse_edge_length_laplacian(V, F, relative=False).toarray()
    assert L[0, 1] == pytest.approx(-1.0)
    assert L[1, 2] == pytest.approx(-1 / np.sqrt(2))
    assert L[0, 0] == pytest.approx(3.0)


def test_unweighted_is_degree_minus_adjacency():
    V, F = _meshes.icosphere(0)
    L = lap.unweighted_laplacian(F, 12).toarray()
    np.testing.assert_allclose(np.diag(L), 5.0)
    assert set(np.unique(L[~np.eye(12, dtype=bool)])) == {-1.0, 0.0}


def test_mixed_is_scale_invariant_and_is_the_weighted_sum():
    V, F = _meshes.bumpy_sphere()
    L1, L2 = lap.mixed_laplacian(V, F), lap.mixed_laplacian(100 * V, F)
    assert abs(L1 - L2).max() < 1e-10
    ref = lap.cotangent_laplacian(V, F) + 0.3 * lap.inverse_edge_length_laplacian(V, F) + 0.2 * lap.unweighted_laplacian(F, V.shape[0])
    assert abs(lap.mixed_laplacian(V, F, 0.3, 0.2) - ref).max() < 1e-12


def test_symmetric_normalisation_has_unit_diagonal():
    V, F = _meshes.bumpy_sphere()
    Ln = lap.mixed_laplacian(V, F, normalize=True)
    np.testing.assert_allclose(Ln.diagonal(), 1.0)
    assert abs(Ln - Ln.T).max() < 1e-12


def test_the_laplacians_refuse_bad_weights_indices_and_degenerate_meshes():
    V, F = _meshes.tetrahedron()
    with pytest.raises(ValueError, match="lambda_norm"):
        lap.mixed_laplacian(V, F, lambda_norm=-1.0)
    with pytest.raises(ValueError, match="indices must lie in"):
        lap.cotangent_laplacian(V, np.array([[0, 1, 7]]))
    with pytest.raises(ValueError, match="coincide"):
        lap.inverse_edge_length_laplacian(np.zeros((4, 3)), F)
    import scipy.sparse as sp

    with pytest.raises(ValueError, match="positive diagonal"):
        lap.symmetric_normalized(sp.csr_matrix((3, 3)))
