"""The direct kernels of the dipole sums: compiled, NumPy and FMM3D agree, with and without a core."""

import numpy as np
import pytest


from meshrecon.dvs.compiled import compiled_info
from meshrecon.dvs.dipoles import dipole_sum, dipole_sum_points_vjp, dipole_sum_vjp


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            return next(ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name"))
    except (OSError, StopIteration):
        return "unknown CPU"


def test_fmm_agrees_with_dense_at_eps_1e9(layer):
    X, M, Q = layer
    od, of = dipole_sum(X, M, Q, "dense"), dipole_sum(X, M, Q, "fmm", eps=1e-9)
    assert np.abs(od - of).max() <= 1e-6 * np.abs(od).max()
    w = np.random.default_rng(2).standard_normal(Q.shape[0])
    for a, b in zip(dipole_sum_vjp(X, M, Q, w, "dense"), dipole_sum_vjp(X, M, Q, w, "fmm", eps=1e-9)):
        assert np.abs(a - b).max() <= 1e-6 * np.abs(a).max()


@pytest.mark.parametrize("width", ["1", "4", "8"])
def test_compiled_agrees_with_dense_to_rounding(layer, width, monkeypatch):
    # every vector width the CPU has (MESHRECON_SIMD caps it; a cap above the CPU's is ignored),
    # with source and query counts that are not multiples of the vector width (the tails)
    monkeypatch.delenv("MESHRECON_SIMD", raising=False)
    native = compiled_info()["simd_width"]
    if int(width) > native:
        pytest.skip(f"this CPU ({_cpu_name()}) has {native}-wide vectors only: width {width} "
                    f"({'AVX-512' if width == '8' else 'AVX2 + FMA'}) would rerun the narrower code")
    monkeypatch.setenv("MESHRECON_SIMD", width)
    X, M, Q = layer
    X, M, Q = X[:-3], M[:-3], Q[:-5]
    od, oc = dipole_sum(X, M, Q, "dense"), dipole_sum(X, M, Q, "compiled")
    np.testing.assert_allclose(oc, od, rtol=0, atol=1e-13 * np.abs(od).max())
    w = np.random.default_rng(5).standard_normal(Q.shape[0])
    for a, b in zip(dipole_sum_vjp(X, M, Q, w, "dense"), dipole_sum_vjp(X, M, Q, w, "compiled")):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-13 * np.abs(a).max())
    a, b = dipole_sum_points_vjp(X, M, Q, w, "dense"), dipole_sum_points_vjp(X, M, Q, w, "compiled")
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-13 * np.abs(a).max())


@pytest.mark.parametrize("width", ["1", "4", "8"])
def test_core_compiled_agrees_with_dense_to_rounding(layer, width, monkeypatch):
    monkeypatch.delenv("MESHRECON_SIMD", raising=False)
    if int(width) > compiled_info()["simd_width"]:
        pytest.skip(f"this CPU ({_cpu_name()}) has {compiled_info()['simd_width']}-wide vectors only")
    monkeypatch.setenv("MESHRECON_SIMD", width)
    X, M, Q = layer
    X, M, Q = X[:-3], M[:-3], Q[:-5]
    w = np.random.default_rng(7).standard_normal(Q.shape[0])
    od, oc = dipole_sum(X, M, Q, "dense", core=0.7), dipole_sum(X, M, Q, "compiled", core=0.7)
    np.testing.assert_allclose(oc, od, rtol=0, atol=1e-13 * np.abs(od).max())
    for a, b in zip(dipole_sum_vjp(X, M, Q, w, "dense", core=0.7), dipole_sum_vjp(X, M, Q, w, "compiled", core=0.7)):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-13 * np.abs(a).max())
    a, b = dipole_sum_points_vjp(X, M, Q, w, "dense", core=0.7), dipole_sum_points_vjp(X, M, Q, w, "compiled", core=0.7)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-13 * np.abs(a).max())
