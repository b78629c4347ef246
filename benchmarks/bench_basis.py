"""Time the mixed Laplacian and the graph-harmonic basis on the LV template.

Prints one JSON object per line: name, sizes, seconds (best of ``--repeat`` runs).
Run: ``python benchmarks/bench_basis.py [--faces 8000] [--modes 81] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from _timing import best_of

from meshrecon.ghd.harmonics import laplacian_eigenbasis
from meshrecon.ghd.laplacian import mixed_laplacian
from meshrecon.lv.template import lv_template




def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--faces", type=int, nargs="+", default=[2000, 4000, 8000])
    ap.add_argument("--modes", type=int, default=81)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    for nf in args.faces:
        t = lv_template(nf)
        t_lap, L = best_of(lambda: mixed_laplacian(t.V, t.F), args.repeat)
        t_eig, (w, U) = best_of(lambda: laplacian_eigenbasis(L, args.modes), args.repeat)
        orth = float(np.abs(U.T @ U - np.eye(U.shape[1])).max())
        print(json.dumps({
            "name": "mixed_laplacian+basis",
            "faces": t.n_faces,
            "vertices": t.n_vertices,
            "modes": args.modes,
            "seconds_laplacian": round(t_lap, 4),
            "seconds_basis": round(t_eig, 4),
            "seconds": round(t_lap + t_eig, 4),
            "orthonormality_error": orth,
            "eigenvalue_max": float(w[-1]),
        }), flush=True)


if __name__ == "__main__":
    main()
