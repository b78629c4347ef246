"""The compiled dipole kernels (``_dipole_kernels.c``, built at install time): loading them and what they need.

One owner of the C library: :func:`library` loads it once through ctypes (or says it is missing or stale),
and :mod:`meshrecon.dvs.dipoles` (the direct sums) and :mod:`meshrecon.dvs.tree` (the tree code) both call
it from here, so neither imports the other for it.
"""

from __future__ import annotations

import ctypes
import importlib.util
import warnings

import numpy as np

from .._validate import as_positive_float

__all__ = ["library", "compiled_available", "compiled_info", "check_core", "soa"]

_ABI_VERSION = 4  # must match MR_ABI_VERSION in _dipole_kernels.c
_LIB = None


def _load(path: str):
    lib = ctypes.CDLL(path)
    lib.mr_abi_version.restype = ctypes.c_int
    found = int(lib.mr_abi_version())
    if found != _ABI_VERSION:
        raise OSError(f"interface version {found}, expected {_ABI_VERSION}")
    dp, n = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS"), ctypes.c_ssize_t
    c = ctypes.c_double  # the squared core radius, last
    lib.mr_dipole_forward.argtypes = [dp] * 6 + [n] + [dp] * 3 + [n, dp, c]
    lib.mr_dipole_forward.restype = None
    lib.mr_dipole_adjoint.argtypes = [dp] * 6 + [n] + [dp] * 4 + [n, dp, dp, dp, c]
    lib.mr_dipole_adjoint.restype = None
    lib.mr_dipole_points_vjp.argtypes = [dp] * 6 + [n] + [dp] * 4 + [n, dp, c]
    lib.mr_dipole_points_vjp.restype = None
    for name in ("mr_num_threads", "mr_simd_width"):
        getattr(lib, name).argtypes = []
        getattr(lib, name).restype = ctypes.c_int
    return lib


def library():
    """The compiled kernels through ctypes, or ``None`` if they were not built (or are stale)."""
    global _LIB
    if _LIB is None:
        spec = importlib.util.find_spec("meshrecon.dvs._dipole_kernels")
        if spec is None or not spec.origin or not spec.origin.endswith((".so", ".pyd", ".dylib")):
            _LIB = False
        else:
            try:
                _LIB = _load(spec.origin)
            except (OSError, AttributeError) as exc:  # a build from an older source tree
                warnings.warn(f"{spec.origin}: unusable compiled dipole kernels ({exc}); using NumPy/FMM3D. "
                              "Rebuild them with: pip install -e .", RuntimeWarning, stacklevel=3)
                _LIB = False
    return _LIB or None


def compiled_available() -> bool:
    """Whether the compiled direct sums (``method="compiled"``) were built at install time."""
    return library() is not None


def compiled_info() -> dict:
    """How the compiled sums run here: ``available``, ``threads`` (per call) and ``simd_width``
    (doubles a vector: 8 AVX-512, 4 AVX2 + FMA, 1 portable; ``MESHRECON_SIMD`` caps it)."""
    lib = library()
    if lib is None:
        return {"available": False, "threads": 0, "simd_width": 0}
    return {"available": True, "threads": int(lib.mr_num_threads()), "simd_width": int(lib.mr_simd_width())}


def check_core(core) -> float:
    """``core`` (mm) as a float >= 0, else a ValueError naming it."""
    return as_positive_float(core, "core", allow_zero=True)


def soa(A):
    """``(k, 3)`` -> three contiguous columns (the kernels' layout)."""
    T = np.ascontiguousarray(A.T)
    return T[0], T[1], T[2]
