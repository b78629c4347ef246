"""Occupancy models: value + gradient against the LV template, vs libigl's fast winding number.

For each model and number of points N, one JSON line: seconds for the occupancy, a soft
Dice loss on it and the VJP back to the vertices (best of ``--repeat``), and the ratio to
``igl.fast_winding_number`` (forward only) on the same points, timed in the same run.
A last line per model gives the fitted exponent of time against N.

Run: ``python benchmarks/bench_occupancy.py [--faces 8000] [--points 8000 50000 200000]``.
"""

from __future__ import annotations

import argparse
import json

import igl
import numpy as np
from _timing import best_of

from meshrecon.dvs.dipoles import chosen_method, compiled_info
from meshrecon.dvs.losses import soft_dice_loss
from meshrecon.dvs.occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature
from meshrecon.lv.template import lv_template




def value_and_gradient(model, V, F, P, y):
    o, vjp = model.forward(V, F, P)
    value, g = soft_dice_loss(o, y)
    return value, vjp(g)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--faces", type=int, default=8000)
    ap.add_argument("--points", type=int, nargs="+", default=[8000, 50000, 200000])
    ap.add_argument("--eps", type=float, default=None, help="FMM precision (default: the models' default)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--models", nargs="+", default=["vertex", "face", "sdf"])
    args = ap.parse_args()
    t = lv_template(args.faces)
    V, F = t.V, t.F
    kw = {} if args.eps is None else {"eps": args.eps}
    models = {
        "vertex": SoftOccupancy(VertexQuadrature(**kw), beta=10.0),
        "face": SoftOccupancy(FaceQuadrature(**kw), beta=10.0),
        "sdf": SignedDistance(tau=1.0),
    }
    rng = np.random.default_rng(0)
    lo, hi = V.min(axis=0) - 10.0, V.max(axis=0) + 10.0
    times = {m: [] for m in args.models}
    for n in args.points:
        P = rng.uniform(lo, hi, (n, 3))
        y = (np.asarray(igl.fast_winding_number(V, F, P)) > 0.5).astype(float)
        t_fwn = best_of(lambda: igl.fast_winding_number(V, F, P), max(args.repeat, 3))[0]
        for name in args.models:
            m = models[name]
            sec = best_of(lambda: value_and_gradient(m, V, F, P, y), args.repeat)[0]
            times[name].append(sec)
            inner = getattr(m, "model", m)
            sources = {"vertex": V.shape[0], "face": F.shape[0]}.get(name)
            method = chosen_method(inner.method, sources, n) if sources else "aabb"
            extra = {"fmm": {"eps": getattr(inner, "eps", None)},
                     "compiled": {k: v for k, v in compiled_info().items() if k != "available"}}.get(method, {})
            print(json.dumps({
                "name": f"occupancy_value_and_gradient/{name}",
                "faces": int(F.shape[0]), "vertices": int(V.shape[0]), "points": n,
                "method": method, **extra,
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
