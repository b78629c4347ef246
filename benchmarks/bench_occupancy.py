"""Occupancy models: value + gradient against the LV template, vs libigl's fast winding number.

For each model and number of points N, one JSON line: seconds for the occupancy, a soft
Dice loss on it and the VJP back to the vertices (best of ``--repeat``), and the ratio to
``igl.fast_winding_number`` (forward only) on the same points, timed in the same run.
The quadratures are timed with the exact direct sums (``vertex/compiled``, ``face/compiled``)
and with the tree code (``vertex/tree``, ``face/tree``); a tree row also reports its error
against the direct sum: ``relative_error_value`` (``max|o_tree - o| / max|o|`` of the
unsharpened quadrature, a fresh plan) and ``relative_error_gradient`` (``|g_tree - g| / |g|`` of
the loss gradient to the vertices). As in a fit, the mesh is validated once (closed,
manifold) and the timed calls skip that check. A last line per model gives the fitted
exponent of time against N.

Run: ``python benchmarks/bench_occupancy.py [--faces 8000] [--points 8000 50000 200000]``.
"""

from __future__ import annotations

import argparse
import json

import igl
import numpy as np
from _timing import best_of

from meshrecon.dvs import dipoles
from meshrecon.dvs.compiled import compiled_info
from meshrecon.dvs.dipoles import DEFAULT_THETA
from meshrecon.dvs.losses import soft_dice_loss
from meshrecon.dvs.occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature
from meshrecon.lv.template import lv_template




def value_and_gradient(model, V, F, P, y):
    o, vjp = model.trusted_forward(V, F, P)  # validated once in main(), as a fit's precompute does
    value, g = soft_dice_loss(o, y)
    return value, vjp(g)


def tree_errors(V, F, P, y, beta):
    """Errors of the tree rows against the exact direct sums (a fresh plan each)."""
    out = {}
    for name, cls in (("vertex", VertexQuadrature), ("face", FaceQuadrature)):
        dipoles._PLANS.clear()
        exact, tree = cls(method="compiled"), cls(method="tree")
        o_e, o_t = exact.trusted_forward(V, F, P)[0], tree.trusted_forward(V, F, P)[0]
        g_e = value_and_gradient(SoftOccupancy(exact, beta=beta), V, F, P, y)[1]
        g_t = value_and_gradient(SoftOccupancy(tree, beta=beta), V, F, P, y)[1]
        out[name] = {"relative_error_value": float(f"{np.abs(o_t - o_e).max() / np.abs(o_e).max():.3e}"),
                     "relative_error_gradient": float(f"{np.linalg.norm(g_t - g_e) / np.linalg.norm(g_e):.3e}")}
    return out


MODELS = ["vertex/compiled", "vertex/tree", "face/compiled", "face/tree", "sdf"]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--faces", type=int, default=8000)
    ap.add_argument("--points", type=int, nargs="+", default=[8000, 50000, 200000])
    ap.add_argument("--eps", type=float, default=None, help="FMM precision (default: the models' default)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--models", nargs="+", default=MODELS, choices=MODELS)
    args = ap.parse_args()
    t = lv_template(args.faces)
    V, F = t.V, t.F
    SignedDistance().forward(V, F, V[:1])  # validates the mesh once
    kw = {} if args.eps is None else {"eps": args.eps}
    beta = 10.0
    models = {
        "vertex/compiled": SoftOccupancy(VertexQuadrature(method="compiled", **kw), beta=beta),
        "vertex/tree": SoftOccupancy(VertexQuadrature(method="tree", **kw), beta=beta),
        "face/compiled": SoftOccupancy(FaceQuadrature(method="compiled", **kw), beta=beta),
        "face/tree": SoftOccupancy(FaceQuadrature(method="tree", **kw), beta=beta),
        "sdf": SignedDistance(tau=1.0, sign="pseudonormal"),
    }
    rng = np.random.default_rng(0)
    lo, hi = V.min(axis=0) - 10.0, V.max(axis=0) + 10.0
    times = {m: [] for m in args.models}
    for n in args.points:
        P = rng.uniform(lo, hi, (n, 3))
        y = (np.asarray(igl.fast_winding_number(V, F, P)) > 0.5).astype(float)
        t_fwn = best_of(lambda: igl.fast_winding_number(V, F, P), max(args.repeat, 3))[0]
        errors = tree_errors(V, F, P, y, beta) if any(m.endswith("/tree") for m in args.models) else {}
        info = {k: v for k, v in compiled_info().items() if k != "available"}
        for name in args.models:
            m = models[name]
            # each timed call builds its tree (no reuse between repeats)
            sec = best_of(lambda: (dipoles._PLANS.clear(), value_and_gradient(m, V, F, P, y)), args.repeat)[0]
            times[name].append(sec)
            kind, _, method = name.partition("/")
            extra = dict(info) if method else {"method": "aabb"}
            if method == "tree":
                extra.update(theta=DEFAULT_THETA, **errors[kind])
            print(json.dumps({
                "name": f"occupancy_value_and_gradient/{name}",
                "faces": int(F.shape[0]), "vertices": int(V.shape[0]), "points": n,
                **({"method": method} if method else {}), **extra,
                "seconds": round(sec, 4), "seconds_fast_winding_number": round(t_fwn, 4),
                "ratio_to_fast_winding_number": round(sec / t_fwn, 2),
            }), flush=True)
    if len(args.points) > 1:
        for name, ts in times.items():
            slope = float(np.polyfit(np.log(args.points), np.log(ts), 1)[0])
            print(json.dumps({"name": f"occupancy_scaling/{name}", "points": args.points,
                              "seconds": [round(s, 4) for s in ts], "fitted_exponent": round(slope, 3)}), flush=True)


if __name__ == "__main__":
    main()
