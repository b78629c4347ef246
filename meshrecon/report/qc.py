"""Quality-control flags of a batch's subjects, by explicit rules.

Each rule is one line of :data:`RULES`' logic in :func:`qc_flags` and says why it fired, with the
value and the threshold, so a reader can disagree with a flag without opening the code.
Thresholds:

* :data:`MIN_DICE` — Dice of the mesh on the labelled points (ED or ES) below it: the fit missed
  the labels (the defaults reach 0.95-0.99 on every real case of the benchmark);
* a stage stopped at its evaluation budget (the fit may be improvable);
* :data:`RANGES` — EF, EDV, ESV, LV mass outside broad adult ranges (a swapped ED/ES gives a
  negative EF, a stack of two slices a tiny EDV);
* :data:`MIN_GAR` — the good-angle ratio of the ED mesh below it;
* :data:`MAX_SHIFT_MM` — an estimated breath-hold shift larger than it;
* the subject failed (its reason).
"""

from __future__ import annotations

import json
import math
import os

__all__ = ["MIN_DICE", "MIN_GAR", "MAX_SHIFT_MM", "RANGES", "qc_flags", "phase_facts", "finite_number"]

MIN_DICE = 0.85
MIN_GAR = 0.9
MAX_SHIFT_MM = 5.0
#: (low, high) of the clinical numbers (adult LV; wide on purpose: a flag is a place to look).
RANGES = {"ef_pct": (20.0, 85.0), "edv_ml": (50.0, 400.0), "esv_ml": (10.0, 300.0), "lv_mass_g": (40.0, 300.0)}
_NAMES = {"ef_pct": "EF", "edv_ml": "EDV", "esv_ml": "ESV", "lv_mass_g": "LV mass"}
_UNITS = {"ef_pct": " %", "edv_ml": " ml", "esv_ml": " ml", "lv_mass_g": " g"}


def phase_facts(folder: str) -> dict:
    """What the rules need from one phase's fit folder (its ``report.json``): stages at budget, the
    largest shift, warnings; empty when the report is missing or unreadable."""
    try:
        with open(os.path.join(folder, "report.json"), encoding="utf-8") as fh:
            rep = json.load(fh)
    except (OSError, ValueError):
        return {}
    shifts = [math.sqrt(sum(c * c for c in row["shift_world_mm"])) for row in (rep.get("shifts") or {}).get("slices", [])
              if row.get("shifted")]
    return {"stages_at_budget": list(rep.get("stages_at_budget") or []), "max_shift_mm": max(shifts, default=0.0),
            "warnings": list(rep.get("warnings") or [])}


def finite_number(v):
    """``v`` as a float, or None when it is missing, not a number or not finite (a blank CSV cell)."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def qc_flags(row: dict, phases: dict | None = None) -> list:
    """The reasons one summary row is flagged (empty: not flagged).

    Parameters
    ----------
    row : dict
        A row of the batch's ``summary.csv``.
    phases : dict, optional
        ``{"ed": phase_facts(...), "es": ...}`` of the subject's fit folders.
    """
    if str(row.get("status")) != "ok":
        return [f"failed: {row.get('reason') or 'no reason given'}"]
    out = []
    for phase in ("ed", "es"):
        d = finite_number(row.get(f"dice_{phase}"))
        if d is not None and d < MIN_DICE:
            out.append(f"Dice {phase.upper()} {d:.3f} < {MIN_DICE:g}")
    for key, (lo, hi) in RANGES.items():
        x = finite_number(row.get(key))
        if x is not None and not lo <= x <= hi:
            out.append(f"{_NAMES[key]} {x:.1f}{_UNITS[key]} outside {lo:g}-{hi:g}")
    g = finite_number(row.get("gar"))
    if g is not None and g < MIN_GAR:
        out.append(f"GAR {g:.3f} < {MIN_GAR:g}")
    for phase, facts in (phases or {}).items():
        if facts.get("stages_at_budget"):
            out.append(f"{phase.upper()} stage at its budget: {', '.join(facts['stages_at_budget'])}")
        if facts.get("max_shift_mm", 0.0) > MAX_SHIFT_MM:
            out.append(f"{phase.upper()} slice shift {facts['max_shift_mm']:.1f} mm > {MAX_SHIFT_MM:g}")
    return out
