"""Shared validators for public entry points.

Every public function checks its inputs here, once, before any work is done (and,
importantly, before libigl is called: libigl does not check face indices and crashes
the interpreter on an index out of range). Messages name the argument, what was
expected and what was found.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "as_vertices",
    "as_faces",
    "as_mesh",
    "as_points",
    "as_finite_array",
    "as_positive_float",
    "as_int_in_range",
    "as_choice",
]


def _describe(x) -> str:
    if isinstance(x, np.ndarray):
        return f"array of shape {x.shape} and dtype {x.dtype}"
    return f"{type(x).__name__}"


def as_finite_array(x, name: str, shape: tuple | None = None, dtype=np.float64) -> np.ndarray:
    """Return ``x`` as a C-contiguous float array, checking shape and finiteness.

    Parameters
    ----------
    x : array_like
        The input.
    name : str
        Argument name used in error messages.
    shape : tuple of (int or None), optional
        Expected shape; ``None`` entries match any length.
    dtype : numpy dtype
        Target floating dtype.
    """
    if isinstance(x, (str, bytes)) or x is None:
        raise TypeError(f"{name}: expected a numeric array, got {_describe(x)}")
    try:
        arr = np.asarray(x)
    except Exception as exc:  # pragma: no cover - numpy raises many things
        raise TypeError(f"{name}: expected a numeric array, got {_describe(x)}") from exc
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{name}: expected a numeric array, got {_describe(arr)}")
    if np.issubdtype(arr.dtype, np.complexfloating):
        raise TypeError(f"{name}: expected a real array, got complex dtype {arr.dtype}")
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name}: expected shape {want}, got shape {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=dtype)
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))
        first = tuple(int(i) for i in bad[0])
        raise ValueError(
            f"{name}: expected finite values, found {len(bad)} NaN/inf entries "
            f"(first at index {first})"
        )
    return arr


def as_vertices(V, name: str = "V") -> np.ndarray:
    """Validate vertex positions: ``(n, 3)`` finite floats with ``n >= 1``."""
    arr = as_finite_array(V, name, shape=(None, 3))
    if arr.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one vertex, got an empty (0, 3) array")
    return arr


def as_faces(F, n_vertices: int, name: str = "F") -> np.ndarray:
    """Validate triangle indices: ``(m, 3)`` integers in ``[0, n_vertices)``, ``m >= 1``.

    Float arrays are accepted only when every entry is integral.
    """
    if isinstance(F, (str, bytes)) or F is None:
        raise TypeError(f"{name}: expected an integer array of triangle indices, got {_describe(F)}")
    arr = np.asarray(F)
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
        raise TypeError(f"{name}: expected an integer array of triangle indices, got {_describe(arr)}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (m, 3) of triangles, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one face, got an empty (0, 3) array")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise TypeError(f"{name}: expected integer indices, got non-integral {arr.dtype} values")
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0 or hi >= n_vertices:
        bad = np.argwhere((arr < 0) | (arr >= n_vertices))[0]
        raise ValueError(
            f"{name}: indices must lie in [0, {n_vertices - 1}] for {n_vertices} vertices; "
            f"found {int(arr[bad[0], bad[1]])} in face {int(bad[0])} (range found: {lo}..{hi})"
        )
    return arr


def as_mesh(V, F, vname: str = "V", fname: str = "F") -> tuple[np.ndarray, np.ndarray]:
    """Validate a triangle mesh ``(V, F)``; see :func:`as_vertices` and :func:`as_faces`."""
    V = as_vertices(V, vname)
    F = as_faces(F, V.shape[0], fname)
    return V, F


def as_points(P, name: str = "P", allow_empty: bool = False) -> np.ndarray:
    """Validate query points: ``(N, 3)`` finite floats."""
    arr = as_finite_array(P, name, shape=(None, 3))
    if arr.shape[0] == 0 and not allow_empty:
        raise ValueError(f"{name}: expected at least one point, got an empty (0, 3) array")
    return arr


def as_positive_float(x, name: str, allow_zero: bool = False) -> float:
    """Validate a finite positive real scalar."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise TypeError(f"{name}: expected a real number, got {type(x).__name__}")
    x = float(x)
    if not np.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        want = "a finite number >= 0" if allow_zero else "a finite number > 0"
        raise ValueError(f"{name}: expected {want}, got {x}")
    return x


def as_int_in_range(x, name: str, lo: int, hi: int | None = None) -> int:
    """Validate an integer in ``[lo, hi]`` (``hi=None`` means unbounded)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {type(x).__name__} {x!r}")
    x = int(x)
    if x < lo or (hi is not None and x > hi):
        rng = f"[{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise ValueError(f"{name}: expected an integer in {rng}, got {x}")
    return x


def as_choice(x, name: str, choices) -> str:
    """``x`` if it is one of ``choices``, else a ValueError listing them."""
    choices = tuple(choices)
    if x not in choices:
        raise ValueError(f"{name}: expected one of {', '.join(map(repr, choices))}, got {x!r}")
    return x
