"""Data sets of phantoms written to disk: the shipped samples, realistic cases and cohorts."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from ...io.volumes import write_labels
from ...ghd.rotation import quaternion_from_axis_angle, rotation_matrix
from .shape import LABELS, end_diastole
from .acquisition import _radial_slice, breath_hold_shifts, cine_lax, cine_stack, dense_stack, lax_slice, sax_stack
from .motion import cardiac_cycle, end_systole

__all__ = ["realistic_case", "write_sample_set", "CINE_SAMPLE", "cohort_subject", "write_phantom_cohort"]


def realistic_case(seed: int, lax: int | None = None, sax_above_mm: float | None = None,
                   shift_mm: float = 0.0) -> dict:
    """A phantom and acquisition geometry like a real scan's, drawn from ``seed``.

    The base tilted 15-30 degrees from the short-axis planes towards a random azimuth, with
    an outflow-tract notch 3-8 mm deep; walls 6-12 mm thick; 6-12 short-axis planes 8-18 mm
    apart covering base to apex (the first 4-10 mm below the base centre), tilted 2-8
    degrees from the true long axis, 1.4-1.8 mm pixels; 2-5 long-axis planes (4-, 2- and
    3-chamber, then planes at random angles), ``lax`` of them if given. ``sax_above_mm``: the
    stack goes on with planes at the same spacing until one is at least that far above the base
    centre (a stack planned to reach above the annulus; the planes below are the same).
    ``shift_mm``: RMS in-plane breath-hold shift of the short-axis slices (:func:`sax_stack`,
    seeded by ``seed``); the long-axis planes stay where their headers say.

    Returns
    -------
    dict
        ``phantom``, ``sax`` (LabelVolume), ``lax`` (list of LabelVolume), ``shifts`` (the
        short-axis slices' true world shifts, :func:`breath_hold_shifts`) and ``geometry`` (the
        drawn numbers, for reports).
    """
    rng = np.random.default_rng(int(seed) + 1000)
    ed = end_diastole()
    wall = float(rng.uniform(6.0, 12.0))
    a, b, c = ed.endo
    ph = replace(ed, epi=(a + wall, b + wall, c + 0.8 * wall), base_tilt_deg=float(rng.uniform(15.0, 30.0)),
                 base_tilt_azimuth_deg=float(rng.uniform(-180.0, 180.0)), notch_mm=float(rng.uniform(3.0, 8.0)),
                 notch_azimuth_deg=float(rng.uniform(20.0, 70.0)))
    n = int(rng.integers(6, 13))
    length = ph.base_height + ph.epi[2]
    spacing = float(np.clip((length - 12.0) / (n - 1), 8.0, 18.0))
    pixel = float(rng.uniform(1.4, 1.8))
    tilt = float(rng.uniform(2.0, 8.0))
    extra = 0 if sax_above_mm is None else max(0, int(np.ceil((float(sax_above_mm) + 6.0) / spacing)))
    sax = sax_stack(ph, n_slices=n + extra, slice_spacing=spacing, pixel=pixel, tilt_deg=tilt, fov=140.0,
                    top_mm=-6.0 + extra * spacing, shift_mm=shift_mm, seed=seed)
    shifts = breath_hold_shifts(ph, n + extra, shift_mm, seed=seed, tilt_deg=tilt)
    k = int(rng.integers(2, 6)) if lax is None else int(lax)
    views = ["4ch", "2ch", "3ch"][: min(k, 3)]
    lax_vols = [lax_slice(ph, v, pixel=pixel) for v in views]
    for j in range(k - len(views)):  # further radial planes at random angles
        ang = float(rng.uniform(0.0, 180.0))
        lax_vols.append(_radial_slice(ph, ang, pixel))
        views.append(f"radial{ang:.0f}")
    geometry = {"sax_planes": n + extra, "sax_spacing_mm": round(spacing, 2), "pixel_mm": round(pixel, 3),
                "stack_tilt_deg": round(tilt, 2), "lax_views": views, "wall_mm": round(wall, 2),
                "base_tilt_deg": round(ph.base_tilt_deg, 2), "notch_mm": round(ph.notch_mm, 2)}
    return {"phantom": ph, "sax": sax, "lax": lax_vols, "shifts": shifts, "geometry": geometry}


def write_sample_set(folder: str, n_slices: int = 5, seed: int = 0, force: bool = False) -> dict:
    """Write the shipped sample set: ED and ES sparse short-axis stacks, 4- and 2-chamber
    slices, the ED dense truth, and a cine (4-D) short-axis stack with 4- and 2-chamber cine
    slices of the dynamic phantom (:data:`CINE_SAMPLE`), as ``.nii.gz`` in ``folder``.
    Returns name -> path."""
    os.makedirs(folder, exist_ok=True)
    ed = end_diastole()
    es = end_systole(ed)
    out = {}
    for name, vol in (
        ("ed_sax", sax_stack(ed, n_slices=n_slices, seed=seed)),
        ("ed_lax_4ch", lax_slice(ed, "4ch")),
        ("ed_lax_2ch", lax_slice(ed, "2ch")),
        ("es_sax", sax_stack(es, n_slices=n_slices, seed=seed)),
        ("es_lax_4ch", lax_slice(es, "4ch")),
        ("es_lax_2ch", lax_slice(es, "2ch")),
        ("ed_dense_truth", dense_stack(ed, spacing=(1.5, 1.5, 1.5))),
    ):
        path = os.path.join(folder, f"{name}.nii.gz")
        write_labels(path, vol.labels, vol.affine, force=force)
        out[name] = path
    from ...io.cine import write_cine

    cycle = cardiac_cycle(ed, CINE_SAMPLE["frames"])
    for name, frames in (("cine_sax", cine_stack(cycle, CINE_SAMPLE["slices"], CINE_SAMPLE["spacing_mm"])),
                         ("cine_lax_4ch", cine_lax(cycle, "4ch")), ("cine_lax_2ch", cine_lax(cycle, "2ch"))):
        path = os.path.join(folder, f"{name}.nii.gz")
        write_cine(path, frames, CINE_SAMPLE["time_step_ms"], force=force)
        out[name] = path
    return out


#: The shipped cine sample: frames of the dynamic phantom (:func:`cardiac_cycle`), short-axis
#: planes and their spacing, time between frames.
CINE_SAMPLE = {"frames": 12, "slices": 8, "spacing_mm": 10.0, "time_step_ms": 70.0}


def cohort_subject(seed: int, ef_range=(35.0, 70.0)) -> tuple:
    """A random subject: ED and ES phantoms of seeded size, pose and ejection fraction.

    Size 0.85-1.15 of the typical adult, the long axis tilted 20-50 degrees in a random
    direction, EF uniform in ``ef_range`` (percent; the radial contraction is solved for it
    at a longitudinal shortening of 10 %). Returns ``(ed, es, ef_pct)``.
    """
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis[2] = 0.0
    R = rotation_matrix(quaternion_from_axis_angle(axis / np.linalg.norm(axis), np.radians(rng.uniform(20, 50))))
    ed = end_diastole(rotation=R, centre=rng.uniform(-20, 20, 3), scale=float(rng.uniform(0.85, 1.15)))
    target = float(rng.uniform(*ef_range))
    lo, hi = 0.3, 1.0
    for _ in range(60):  # EF falls as the radial factor grows
        mid = 0.5 * (lo + hi)
        ef = 100.0 * (1.0 - end_systole(ed, radial=mid, longitudinal=0.9).cavity_volume_ml / ed.cavity_volume_ml)
        lo, hi = (mid, hi) if ef > target else (lo, mid)
    es = end_systole(ed, radial=0.5 * (lo + hi), longitudinal=0.9)
    return ed, es, 100.0 * (1.0 - es.cavity_volume_ml / ed.cavity_volume_ml)


def write_phantom_cohort(folder: str, n_subjects: int, seed: int = 0, n_slices: int = 8, lax: bool = True) -> dict:
    """A synthetic UK-Biobank-style cohort: ``folder/IDnnnn/seg_sa_ED.nii.gz``, ``seg_sa_ES.nii.gz``
    (short-axis stacks, 10 mm apart) and, with ``lax``, ``seg_la_2ch_ED.nii.gz``-style long-axis slices.

    Labels follow UK Biobank (1 cavity, 2 myocardium, 3 RV). Returns ``{subject: (ed, es,
    ef_pct)}``, the truth of every subject (see :func:`cohort_subject`).
    """
    os.makedirs(folder, exist_ok=True)
    ukbb = {"cavity": 1, "myocardium": 2, "rv": 3}
    truth = {}
    for k in range(int(n_subjects)):
        name = f"ID{k + 1:04d}"
        ed, es, ef = cohort_subject(seed * 1000 + k)
        sub = os.path.join(folder, name)
        os.makedirs(sub, exist_ok=True)
        for phase, ph in (("ED", ed), ("ES", es)):
            images = {f"seg_sa_{phase}": sax_stack(ph, n_slices=n_slices, slice_spacing=10.0, seed=k)}
            if lax:
                images.update({f"seg_la_{v}_{phase}": lax_slice(ph, v) for v in ("2ch", "4ch")})
            for fname, v in images.items():
                lab = v.labels.copy()
                for key, val in ukbb.items():  # the phantoms' own values are the same convention
                    lab[v.labels == LABELS[key]] = val
                write_labels(os.path.join(sub, f"{fname}.nii.gz"), lab, v.affine, force=True)
        truth[name] = (ed, es, ef)
    return truth
