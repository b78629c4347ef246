"""Dipole sums (forward + adjoint): compiled direct summation vs the tree code vs FMM3D vs dense NumPy.

For sources on a closed surface (the LV template's vertices, or a finer sphere) and query
points filling its bounding box, one JSON line per (method, sources, points): seconds for
``dipole_sum`` + ``dipole_sum_vjp`` (best of ``--repeat``), the number of source-query
pairs, and the largest relative difference to the first method's result (the exact compiled
sum by default). Where the tree code becomes faster than the compiled direct sum sets
``TREE_MIN_PAIRS`` and ``TREE_MIN_SOURCES``.

Run: ``python benchmarks/bench_dipoles.py [--sources 4000 32000] [--points 50000 200000]``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from _timing import best_of

from meshrecon.dvs import dipoles
from meshrecon.dvs.compiled import compiled_info


def surface_points(n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points on an ellipsoid of LV size (mm) with outward moments of area ``~1 mm^2``."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    axes = np.array([30.0, 30.0, 45.0])
    X = u * axes
    M = u / axes
    M *= (4 * np.pi * 35.0**2 / n) / np.linalg.norm(M, axis=1, keepdims=True)
    return X, M




def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sources", type=int, nargs="+", default=[4000, 32000])
    ap.add_argument("--points", type=int, nargs="+", default=[50000, 200000])
    ap.add_argument("--methods", nargs="+", default=["compiled", "tree", "fmm"])
    ap.add_argument("--eps", type=float, default=dipoles.DEFAULT_EPS)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    info = compiled_info()
    rng = np.random.default_rng(0)
    for ns in args.sources:
        X, M = surface_points(ns, rng)
        for n in args.points:
            Q = rng.uniform(X.min(axis=0) - 10, X.max(axis=0) + 10, (n, 3))
            w = rng.normal(size=n)
            ref = None
            for method in args.methods:
                def run():
                    o = dipoles.dipole_sum(X, M, Q, method, args.eps)
                    return (o, *dipoles.dipole_sum_vjp(X, M, Q, w, method, args.eps))

                sec, out = best_of(run, args.repeat)
                ref = out if ref is None else ref
                diff = max(float(np.abs(a - b).max() / np.abs(b).max()) for a, b in zip(out, ref))
                print(json.dumps({
                    "name": f"dipole_sum+vjp/{method}", "sources": ns, "points": n, "pairs": ns * n,
                    "seconds": round(sec, 4), "max_relative_difference_to_first": float(f"{diff:.2e}"),
                    "eps": args.eps if method == "fmm" else None,
                    "threads": info["threads"] if method in ("compiled", "tree") else 1,
                    "simd_width": info["simd_width"] if method in ("compiled", "tree") else None,
                }), flush=True)


if __name__ == "__main__":
    main()
