"""The real-anatomy benchmark: every case of a ``cases.json`` folder fitted and scored against its dense truth.

A folder of real label maps (the project's is ``shared/real/``, see its README) lists its cases
in ``cases.json``: input files (relative to the folder), the truth label map, the label values
and the truth volumes. :func:`run_real_benchmark` fits every single-frame case

* with the defaults, and with every default-on feature turned off in turn (:data:`ABLATIONS`):
  a default is kept only if no ablation beats it on any real case (``no_harm``); where "auto" left
  the slice-shift correction off, ``shifts_none`` is the default's own fit (``same_fit_as``), not a refit;
* for every sparse stack, with seeded synthetic breath-hold shifts of the short-axis slices
  (:func:`meshrecon.fitting.misregistration.random_slice_shifts`, whole pixels, so the truth
  of the shift is exact), fitted with the defaults and uncorrected (``shifts="none"``): the
  share of the Dice the shifts cost that the correction recovers, and the shift error;

* with the defaults and other seeds of the point sampling (``sample_seeds``): how far a fit moves
  with nothing but the sampling changed (``real/CASE/seeds``);
* the dense truth itself, fitted with the defaults where no case already is it (``real/TRUTH/ceiling``):
  what the template and its modes can reach with every voxel shown, the ceiling of the sparse cases;

and yields one JSON-safe row per fit: 3-D Dice of the myocardium against the dense truth,
HD95 (mm) against the truth's marching-cubes surface, GAR, cavity error (%), seconds, the
stages that ran out of evaluations; then one row per ED/ES pair (EF error, points) and per
case the ablation summary. ``benchmarks/bench_real.py`` and ``meshrecon benchmark --real DIR``
print the rows as JSON lines.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import replace

import numpy as np

from ..dvs.sampling import is_stack
from ..geometry import good_angle_ratio
from ..io.volumes import read_labels
from .metrics import label_surface, mesh_dice, surface_distances

__all__ = ["ABLATIONS", "read_cases", "run_real_benchmark", "fit_case", "score_fit", "NO_HARM_TOLERANCE"]

#: Every default-on feature and the options that turn it off.
ABLATIONS = {
    "shifts_none": {"shifts": "none"},
    "base_none": {"base": "none"},
    "capacity_fixed": {"modes": 49, "max_points": 16000},
    "thickness_off": {"thickness_mm": 0.0},
    "quality_off": {"quality_weight": 0.0},
    "cavity_off": {"cavity_weight": 0.0},
    "rim_guard_off": {"rim_guard_weight": 0.0},
}
#: A default may fall below an ablation by at most this much Dice on any unshifted real case.
NO_HARM_TOLERANCE = 0.003
#: Surface samples for the HD95 of a benchmark row.
HD_POINTS = 10000


def read_cases(root) -> list:
    """The cases of ``root/cases.json``, every path made absolute; a clear error if anything is missing."""
    root = os.path.abspath(os.fspath(root))
    path = os.path.join(root, "cases.json")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{root}: expected a folder with cases.json (the real-anatomy cases), found none")
    with open(path) as fh:
        cases = json.load(fh).get("cases")
    if not isinstance(cases, list) or not cases:
        raise ValueError(f"{path}: expected a 'cases' list, found {type(cases).__name__}")
    out = []
    for c in cases:
        c = dict(c)
        c["inputs"] = [os.path.join(root, p) for p in c["inputs"]]
        if "truth" in c:
            c["truth"] = os.path.join(root, c["truth"])
        for p in c["inputs"] + ([c["truth"]] if "truth" in c else []):
            if not os.path.isfile(p):
                raise FileNotFoundError(f"{path}: case {c.get('name')!r} names {p}, which does not exist")
        out.append(c)
    return out


class _Truths:
    """Each truth file read once, with its myocardium's surface."""

    def __init__(self):
        self._vol, self._surf = {}, {}

    def volume(self, path):
        if path not in self._vol:
            self._vol[path] = read_labels(path)
        return self._vol[path]

    def surface(self, path, label):
        key = (path, int(label))
        if key not in self._surf:
            self._surf[key] = label_surface(self.volume(path), label)
        return self._surf[key]


def _options(case, **overrides):
    from ..fitting import FitOptions

    lab = case["labels"]
    return replace(FitOptions(myo=lab["myo"], cavity=lab.get("cavity"), rv=lab.get("rv")), **overrides)


def fit_case(volumes, case, **overrides):
    """Fit ``volumes`` with the case's labels and ``overrides`` of the default options; ``(result, seconds)``."""
    from ..fitting import fit_labels

    t0 = time.perf_counter()
    r = fit_labels(volumes, _options(case, **overrides))
    return r, time.perf_counter() - t0


def _same_as_default(setting, default) -> bool:
    """Whether ``setting`` is ``shifts_none`` and the ``default`` fit (a result, or None before it) had no
    slice shifts: "auto" left the correction off, so the uncorrected fit is the same computation."""
    return setting == "shifts_none" and default is not None and default.shifts is None


def score_fit(r, case, truths: _Truths) -> dict:
    """Dice, HD95, GAR and cavity error of a fit of ``case`` against its truth."""
    from ..fitting.terms import cavity_volume

    myo = case["labels"]["myo"]
    T = truths.volume(case["truth"])
    RV, RF = truths.surface(case["truth"], myo)
    sd = surface_distances(r.V, r.F, RV, RF, n_points=HD_POINTS)
    cav = cavity_volume(r.V, r.template)[0] / 1000.0
    truth_cav = case.get("truth_cavity_ml")
    return {"dice_3d": round(mesh_dice(r.V, r.F, T, myo), 4), "hd95_mm": round(sd["hd95_mm"], 2),
            "gar": round(good_angle_ratio(r.V, r.F), 4), "cavity_ml": round(cav, 2),
            "cavity_error_pct": round(100.0 * (cav - truth_cav) / truth_cav, 2) if truth_cav else None,
            "stages_at_budget": [s["name"] for s in r.stages if not s["converged"]],
            "shift_rms_mm": r.shifts["rms_mm"] if r.shifts else None,
            "sampling_seed": int(r.options.seed)}  # another than asked: a refit after a lost plane


def _shift_error(r, true: dict, stack_index: int, gauge: bool):
    """RMS (mm) of estimated minus true world shift over the stack's shifted slices (the mean and linear
    trend removed from both without a long-axis reference: a stack alone cannot show them)."""
    if r.shifts is None:
        return None
    rows = [(row, (i, k)) for row, (i, _, k) in zip(r.shifts["slices"], r.samples.slices)
            if i == stack_index and row["shifted"]]
    if not rows:
        return None
    k = np.array([key[1] for _, key in rows], float)
    err = np.array([row["shift_world_mm"] for row, _ in rows]) - np.array([true[int(kk)] for kk in k])
    if gauge and k.size > 2:
        X = np.vander(k - k.mean(), 2)
        err = err - X @ np.linalg.lstsq(X, err, rcond=None)[0]
    return round(float(np.sqrt(np.mean(np.sum(err**2, axis=1)))), 3)


def run_real_benchmark(root, names=None, ablations=True, shift_rms=(1.0, 2.0, 4.0), seeds=(0, 1, 2),
                       sample_seeds=(), ceiling=False):
    """Yield the benchmark's rows (module notes) for the cases of ``root`` (``names``: a subset).

    ``ablations`` False fits the defaults and ``shifts="none"`` only; ``shift_rms`` empty skips the
    shifted stacks; ``sample_seeds`` (e.g. ``(1, 2)``) refits every case's defaults with those seeds of
    the point sampling (``FitOptions.seed``); ``ceiling`` fits the cases' dense truths themselves.
    """
    from ..fitting.misregistration import random_slice_shifts, shift_slices

    truths = _Truths()
    cases = [c for c in read_cases(root) if c.get("kind", "frame") != "cycle"
             and (names is None or c["name"] in names)]
    if names is not None:
        missing = sorted(set(names) - {c["name"] for c in cases})
        if missing:
            raise ValueError(f"cases: {', '.join(missing)} not in {root}/cases.json")
    settings = {"default": {}, **(ABLATIONS if ablations else {"shifts_none": ABLATIONS["shifts_none"]})}
    results, inputs = {}, {}
    for case in cases:
        vols = inputs[case["name"]] = [read_labels(p) for p in case["inputs"]]
        default_fit = None  # settings begin with "default"
        for setting, over in settings.items():
            if _same_as_default(setting, default_fit):
                row = {**results[(case["name"], "default")], "setting": setting, "same_fit_as": "default"}
            else:
                r, sec = fit_case(vols, case, **over)
                default_fit = r if setting == "default" else default_fit
                row = {"name": f"real/{case['name']}", "case": case["name"], "setting": setting,
                       "inputs": len(vols), **score_fit(r, case, truths), "seconds": round(sec, 2)}
            results[(case["name"], setting)] = row
            yield row
        best = max((results[(case["name"], s)] for s in settings if s != "default"), key=lambda x: x["dice_3d"])
        default = results[(case["name"], "default")]
        yield {"name": f"real/{case['name']}/ablation", "case": case["name"], "default_dice": default["dice_3d"],
               **{f"{s}_dice": results[(case["name"], s)]["dice_3d"] for s in settings if s != "default"},
               "best_ablation": best["setting"], "best_ablation_dice": best["dice_3d"],
               "no_harm": bool(default["dice_3d"] >= best["dice_3d"] - NO_HARM_TOLERANCE)}
    yield from _ef_rows(cases, results, settings)
    if sample_seeds:
        for case in cases:
            dice = [results[(case["name"], "default")]["dice_3d"]]
            for sd in sample_seeds:
                r, sec = fit_case(inputs[case["name"]], case, seed=int(sd))
                dice.append(score_fit(r, case, truths)["dice_3d"])
            yield {"name": f"real/{case['name']}/seeds", "case": case["name"],
                   "seeds": [_options(case).seed, *map(int, sample_seeds)],
                   "dice_3d": dice, "min": min(dice), "max": max(dice), "mean": round(float(np.mean(dice)), 4)}
    if ceiling:
        yield from _ceiling_rows(cases, truths)
    for case in cases:
        vols = inputs[case["name"]]
        stack = next((i for i, v in enumerate(vols) if is_stack(v)), None)
        if stack is None or not shift_rms:
            continue
        lax = len(vols) > 1
        clean = results[(case["name"], "default")]["dice_3d"]
        for rms in shift_rms:
            for seed in seeds:
                true = random_slice_shifts(vols[stack], rms, seed)
                moved = list(vols)
                moved[stack] = shift_slices(vols[stack], true)
                applied = float(np.sqrt(np.mean([float(d @ d) for d in true.values()])))
                rows = {}
                for setting in ("default", "shifts_none"):
                    if _same_as_default(setting, rows.get("default", (None,))[0]):
                        rows[setting] = rows["default"]
                    else:
                        r, sec = fit_case(moved, case, **settings[setting])
                        rows[setting] = (r, {**score_fit(r, case, truths), "seconds": round(sec, 2)})
                lost = clean - rows["shifts_none"][1]["dice_3d"]
                gained = rows["default"][1]["dice_3d"] - rows["shifts_none"][1]["dice_3d"]
                yield {"name": f"real/{case['name']}/shifted", "case": case["name"], "shift_rms_mm": rms,
                       "seed": seed, "applied_rms_mm": round(applied, 3), "reference": "lax" if lax else "none",
                       "dice_clean": clean, "dice_uncorrected": rows["shifts_none"][1]["dice_3d"],
                       "dice_corrected": rows["default"][1]["dice_3d"],
                       "recovered_pct": round(100.0 * gained / lost, 1) if lost > 0.002 else None,
                       "shift_error_mm": _shift_error(rows["default"][0], true, stack, gauge=not lax),
                       "estimated_rms_mm": rows["default"][1]["shift_rms_mm"],
                       "sampling_seeds": {k: v[1]["sampling_seed"] for k, v in rows.items()},
                       "seconds": rows["default"][1]["seconds"]}


def _ceiling_rows(cases, truths):
    """Each truth of ``cases`` fitted with the defaults (once, and not where a case's one input is that truth)."""
    done = {c["inputs"][0] for c in cases if len(c["inputs"]) == 1}
    for case in cases:
        path = case.get("truth")
        if path is None or path in done:
            continue
        done.add(path)
        r, sec = fit_case([truths.volume(path)], case)
        stem = os.path.relpath(path, os.path.dirname(os.path.dirname(path))).split(".nii")[0]
        yield {"name": f"real/{stem}/ceiling",
               "truth": os.path.basename(path), "like": case["name"], **score_fit(r, case, truths),
               "seconds": round(sec, 2)}


def _ef_rows(cases, results, settings):
    """EF error of every ED/ES pair of one subject and one kind of input."""
    by_key = {}
    for c in cases:
        if c.get("phase") in ("ED", "ES"):
            key = (c["subject"], c["name"].replace(f"_{c['phase']}_", "_"))
            by_key.setdefault(key, {})[c["phase"]] = c
    for (subject, kind), pair in sorted(by_key.items()):
        if set(pair) != {"ED", "ES"}:
            continue
        ed, es = pair["ED"], pair["ES"]
        truth_ef = 100.0 * (1.0 - es["truth_cavity_ml"] / ed["truth_cavity_ml"])
        for s in settings:
            a, b = results[(ed["name"], s)]["cavity_ml"], results[(es["name"], s)]["cavity_ml"]
            ef = 100.0 * (1.0 - b / a)
            yield {"name": f"real/{kind}/ef", "pair": kind, "setting": s, "edv_ml": a, "esv_ml": b,
                   "ef_pct": round(ef, 2), "truth_ef_pct": round(truth_ef, 2), "ef_error": round(ef - truth_ef, 2)}
