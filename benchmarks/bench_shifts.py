"""Breath-hold shift correction on the phantoms: shift errors, 3-D Dice with and without it, seconds.

One JSON line per case: 5 or 9 short-axis slices (16 / 9 mm apart), without or with two
long-axis slices, seeded in-plane shifts of 0, 1, 2 and 4 mm RMS (``meshrecon.lv.phantoms.
breath_hold_shifts``). Each case is fitted without correction (``shifts="none"``) and with
it (``shifts="inplane"``); the unshifted stack fitted without correction is the reference.

* ``shift_error_mm``: RMS over the slices of estimated minus true shift (world, in-plane).
  With long-axis slices the shifts are absolute. Without them, a common shift and a
  linear trend along the stack are the heart's position and tilt and cannot be told from
  the slices alone: the fit sets them to zero (the gauge), and the error is measured after
  removing them from both (``shift_error_gauge``: "mean+trend" or "none").
* ``dice_3d_*``: against the dense truth (2 mm voxels). Without long-axis slices,
  ``dice_3d_with_gauge_aligned`` compares the corrected mesh moved back by the true shifts'
  unobservable part (their mean and linear trend along the stack, applied to every vertex
  at its height: a translation and a shear), i.e. the shape recovered up to what no
  method can see from the stack alone; with them it equals ``dice_3d_with``.

Run: ``python benchmarks/bench_shifts.py [--slices 5 9] [--rms 0 1 2 4]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from meshrecon.evaluation.metrics import mesh_dice
from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.lv.phantoms import breath_hold_shifts, dense_stack, end_diastole, lax_slice, sax_stack
from meshrecon.outputs import fit_report


def gauge_part(stack, true, slices=None):
    """The mean and linear trend of ``true`` (per-slice world shifts, one row per slice of ``slices``,
    default every slice of ``stack``) along ``stack``, as a function of world position: the part of
    the shifts a stack alone cannot reveal."""
    A = stack.affine
    k = np.arange(true.shape[0]) if slices is None else np.asarray(slices, float)
    mid = k.mean()
    step = np.linalg.norm(A[:3, 2])
    coef = np.linalg.lstsq(np.vander(k - mid, 2), true, rcond=None)[0]

    def at(V):
        kv = (V - A[:3, 3]) @ (A[:3, 2] / step) / step
        return np.vander(kv - mid, 2) @ coef
    return at


def _fit(vols, shifts):
    t0 = time.perf_counter()
    r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, shifts=shifts))
    return r, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slices", nargs="+", type=int, default=[5, 9])
    ap.add_argument("--rms", nargs="+", type=float, default=[0.0, 1.0, 2.0, 4.0])
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    ed = end_diastole()
    truth = dense_stack(ed, spacing=(2.0, 2.0, 2.0))
    for n in args.slices:
        spacing = 16.0 if n <= 5 else 9.0
        for lax in (False, True):
            extra = [lax_slice(ed, "4ch"), lax_slice(ed, "2ch")] if lax else []
            ref, _ = _fit([sax_stack(ed, n_slices=n, slice_spacing=spacing)] + extra, "none")
            dice_ref = mesh_dice(ref.V, ref.F, truth, 2)
            for rms in args.rms:
                vols = [sax_stack(ed, n_slices=n, slice_spacing=spacing, shift_mm=rms, seed=args.seed)] + extra
                true = breath_hold_shifts(ed, n, rms, seed=args.seed)
                plain, t_plain = _fit(vols, "none")
                corr, t_corr = _fit(vols, "inplane")
                est = np.array([row["shift_world_mm"] for row in corr.shifts["slices"][:n]])
                err = est - true
                aligned = corr.V
                if not lax:  # remove the unobservable mean and trend (see the module notes)
                    X = np.vander(np.arange(n) - (n - 1) / 2.0, 2)
                    err = err - X @ np.linalg.lstsq(X, err, rcond=None)[0]
                    aligned = corr.V - gauge_part(vols[0], true)(corr.V)
                print(json.dumps({
                    "name": f"shifts/sax{n}" + ("+lax2" if lax else ""), "slices": n, "lax": lax,
                    "rms_true_mm": round(float(np.sqrt(np.mean(np.sum(true**2, axis=1)))), 3),
                    "shift_error_mm": round(float(np.sqrt(np.mean(np.sum(err**2, axis=1)))), 3),
                    "shift_error_gauge": "none" if lax else "mean+trend",
                    "dice_3d_unshifted": round(dice_ref, 4),
                    "dice_3d_without": round(mesh_dice(plain.V, plain.F, truth, 2), 4),
                    "dice_3d_with": round(mesh_dice(corr.V, corr.F, truth, 2), 4),
                    "dice_3d_with_gauge_aligned": round(mesh_dice(aligned, corr.F, truth, 2), 4),
                    "prior_sigma_mm": corr.shifts["sigma_mm"],
                    "seconds_without": round(t_plain, 2), "seconds_with": round(t_corr, 2),
                    "time_ratio": round(t_corr / t_plain, 2),
                    "evaluations_without": fit_report(plain)["evaluations"],
                    "evaluations_with": fit_report(corr)["evaluations"],
                }), flush=True)


if __name__ == "__main__":
    main()
