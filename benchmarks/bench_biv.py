"""Both ventricles: the biventricular fit of every biv-me case scored against biv-me's surfaces, the phantom,
and (``--cycle``) the 25-frame cine's RV and LV function.

One JSON line per case (``biv/CASE``: RV 3-D Dice, RV volume error, RV mean distance and HD95 to biv-me's
RV endocardium, LV Dice of the LV-only and the biventricular fit, GAR, watertightness, the time of both
fits and their ratio), one for the phantom (``biv/phantom``) and one per cine (``biv/CASE``: RVEDV, RVESV,
RVEF and LVEF against the truth). The logic is :mod:`meshrecon.evaluation.biv`.

Run: ``python benchmarks/bench_biv.py [--root ../shared/real] [--cases NAME ...] [--cycle] [--repeat 2]``
"""

from __future__ import annotations

import argparse
import json

from _timing import add_real_root

from meshrecon.evaluation.biv import run_biv_benchmark


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_real_root(ap)
    ap.add_argument("--cases", nargs="+", default=None, help="case names, 'phantom' for the phantom (default: all)")
    ap.add_argument("--cycle", action="store_true", help="also the cine cases (minutes)")
    ap.add_argument("--no-phantom", action="store_true", help="skip the phantom")
    ap.add_argument("--repeat", type=int, default=1, help="time each fit this often, keep the best (default 1)")
    a = ap.parse_args(argv)
    for row in run_biv_benchmark(a.root, a.cases, phantom=not a.no_phantom, cycle=a.cycle, repeat=a.repeat):
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
