"""Real anatomy: every case of ``shared/real/cases.json`` fitted with the defaults, each default-on feature
ablated, and every sparse stack with seeded synthetic breath-hold shifts.

One JSON line per fit (``real/CASE``: setting, 3-D Dice, HD95, GAR, cavity error, seconds, stages
at budget), per case the ablation summary (``real/CASE/ablation``: ``no_harm`` is False when an
ablation beats the default by more than 0.003 Dice), per ED/ES pair the EF error
(``real/KIND/ef``) and per shifted stack the Dice lost and recovered and the shift error
(``real/CASE/shifted``), per case the spread over seeds of the point sampling (``real/CASE/seeds``)
and per dense truth its own fit, the ceiling of the sparse cases (``real/TRUTH/ceiling``). The logic
is :mod:`meshrecon.evaluation.real` (``meshrecon benchmark --real DIR`` runs the same).

Run: ``python benchmarks/bench_real.py [--root ../shared/real] [--cases NAME ...] [--no-ablations]
[--shift-rms 1 2 4] [--seeds 0 1 2] [--sample-seeds 1 2] [--no-ceiling]`` (``--shift-rms`` or
``--sample-seeds`` with no value skips those rows).
"""

from __future__ import annotations

import argparse
import json

from _timing import add_real_root

from meshrecon.evaluation.real import run_real_benchmark


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_real_root(ap)
    ap.add_argument("--cases", nargs="+", default=None, help="case names (default: all)")
    ap.add_argument("--no-ablations", action="store_true", help="the defaults and --shifts none only")
    ap.add_argument("--shift-rms", nargs="*", type=float, default=[1.0, 2.0, 4.0])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="seeds of the synthetic shifts")
    ap.add_argument("--sample-seeds", nargs="*", type=int, default=[1, 2],
                    help="other seeds of the point sampling for every case's default fit (none: skip)")
    ap.add_argument("--no-ceiling", action="store_true", help="skip the fits of the dense truths themselves")
    a = ap.parse_args(argv)
    for row in run_real_benchmark(a.root, a.cases, ablations=not a.no_ablations, shift_rms=tuple(a.shift_rms),
                                  seeds=tuple(a.seeds), sample_seeds=tuple(a.sample_seeds),
                                  ceiling=not a.no_ceiling):
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
