import numpy as np
import pytest

import _meshes
from meshrecon.ghd.harmonics import harmonic_basis, laplacian_eigenbasis, load_basis, save_basis
from meshrecon.ghd.laplacian import mixed_laplacian


@pytest.fixture(scope="module")
def basis2000(template_2000):
    return harmonic_basis(template_2000.V, template_2000.F)


def test_default_is_81_orthonormal_sorted_modes(basis2000, template_2000):
    b = basis2000
    assert b.n_modes == 81 and b.U.shape == (template_2000.n_vertices, 81)
    np.testing.assert_allclose(b.U.T @ b.U, np.eye(81), atol=1e-12)
    assert np.all(np.diff(b.eigenvalues) >= -1e-12)
    assert abs(b.eigenvalues[0]) < 1e-10
    u0 = b.U[:, 0]
    np.testing.assert_allclose(u0, np.full_like(u0, 1 / np.sqrt(u0.size)), atol=1e-10)


def test_eigen_equation_residual(basis2000):
    b = basis2000
    L = mixed_laplacian(b.V0, b.F, **{k: b.options[k] for k in ("lambda_norm", "lambda_unw", "normalize")})
    R = L @ b.U - b.U * b.eigenvalues
    assert np.abs(R).max() < 1e-9


def test_sparse_shift_invert_matches_dense(template_2000):
    L = mixed_laplacian(template_2000.V, template_2000.F)
    w, _ = laplacian_eigenbasis(L, 30)
    wd = np.linalg.eigvalsh(L.toarray())[:30]
    np.testing.assert_allclose(w, wd, atol=1e-10)


def test_deterministic(template_small):
    a = harmonic_basis(template_small.V, template_small.F, n_modes=16)
    b = harmonic_basis(template_small.V, template_small.F, n_modes=16)
    np.testing.assert_array_equal(a.U, b.U)
    assert a.basis_id == b.basis_id


def test_sphere_eigenvalues_come_in_strips_of_2k_minus_1():
    V, F = _meshes.icosphere(3)
    w = harmonic_basis(V, F, n_modes=36).eigenvalues
    for k in range(1, 6):
        start, stop = (k - 1) ** 2, k**2  # strip k holds modes start..stop-1
        spread = w[stop - 1] - w[start]
        gap = w[stop] - w[stop - 1]
        assert gap > 2 * spread, (k, w[start : stop + 1])


def test_wave_number_and_mode_count(template_small):
    assert harmonic_basis(template_small.V, template_small.F, wave_number=4).n_modes == 16
    with pytest.raises(ValueError, match="n_modes"):
        harmonic_basis(template_small.V, template_small.F, n_modes=10**6)
    with pytest.raises(TypeError, match="n_modes"):
        harmonic_basis(template_small.V, template_small.F, n_modes=2.5)


def test_save_load_round_trip(tmp_path, template_small):
    b = harmonic_basis(template_small.V, template_small.F, n_modes=9)
    p = tmp_path / "basis.npz"
    save_basis(b, p)
    c = load_basis(p)
    np.testing.assert_array_equal(c.U, b.U)
    assert c.basis_id == b.basis_id and c.options == b.options
    assert [f.name for f in tmp_path.iterdir()] == ["basis.npz"]  # no temporary left behind


def test_load_rejects_bad_files(tmp_path, template_small):
    with pytest.raises(ValueError, match=".npz"):
        save_basis(harmonic_basis(template_small.V, template_small.F, n_modes=4), tmp_path / "b.txt")
    p = tmp_path / "junk.npz"
    p.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a readable"):
        load_basis(p)
    q = tmp_path / "other.npz"
    np.savez(q, U=np.eye(3))
    with pytest.raises(ValueError, match="missing arrays"):
        load_basis(q)
    b = harmonic_basis(template_small.V, template_small.F, n_modes=4)
    r = tmp_path / "tampered.npz"
    np.savez(r, V0=b.V0, F=b.F, U=b.U * 2, eigenvalues=b.eigenvalues, options="{}", basis_id=b.basis_id)
    with pytest.raises(ValueError, match="basis id mismatch"):
        load_basis(r)
