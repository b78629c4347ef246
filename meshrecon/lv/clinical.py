"""Clinical numbers from fitted meshes: volumes, mass, ejection fraction, global strains.

* Cavity volume: the endocardial surface closed by a cap over its basal ring (the
  template's regions make this exact, see :func:`meshrecon.lv.cavity.cavity_mesh`).
* Myocardial volume: the closed wall surface; mass at 1.05 g/ml.
* EDV, ESV, stroke volume and EF from an end-diastole and an end-systole fit of the same
  subject (same template, so vertex ``i`` is the same material point in both).
* Global longitudinal and circumferential strain (GLS, GCS): on every face of a surface,
  the deformation gradient from the ED to the ES triangle stretches the template's
  longitudinal (or circumferential) direction, carried to the ED configuration, by
  ``|F n|``; the engineering strain ``|F n| - 1`` is averaged over the surface, weighted by
  ED area. Endocardial and mid-wall (the mean of the endocardial and epicardial values)
  strains are reported, in percent; shortening is negative.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_finite_array
from ..geometry import enclosed_volume, face_areas
from .template import REGION_BASE, REGION_ENDO, REGION_EPI, Template
from .cavity import cavity_mesh

__all__ = ["MYOCARDIAL_DENSITY_G_PER_ML", "face_regions_from_vertices", "volumes", "face_strains", "strains",
           "clinical_measures"]

MYOCARDIAL_DENSITY_G_PER_ML = 1.05


def face_regions_from_vertices(F, vertex_regions) -> np.ndarray:
    """Face regions of the canonical template from its vertex regions.

    A face is endocardial (epicardial) when all its vertices are; every other face is
    basal. This reproduces the generator's face regions, so a fit saved as PLY (which
    keeps vertex regions) can be measured again.
    """
    r = np.asarray(vertex_regions)[np.asarray(F)]
    out = np.full(r.shape[0], REGION_BASE)
    out[np.all(r == REGION_ENDO, axis=1)] = REGION_ENDO
    out[np.all(r == REGION_EPI, axis=1)] = REGION_EPI
    return out


def _template_for(V, F, vertex_regions, frames=None) -> Template:
    return Template(V=np.asarray(V, float), F=np.asarray(F, np.int64), vertex_regions=np.asarray(vertex_regions),
                    face_regions=face_regions_from_vertices(F, vertex_regions), frames=frames)


def volumes(V, F, vertex_regions) -> dict:
    """Cavity and myocardial volume (ml) and myocardial mass (g) of one fit."""
    t = _template_for(V, F, vertex_regions)
    Vc, Fc = cavity_mesh(t, np.asarray(V, float))
    cav = enclosed_volume(Vc, Fc) / 1000.0
    myo = enclosed_volume(V, F) / 1000.0
    return {"cavity_ml": cav, "myocardium_ml": myo, "myocardial_mass_g": myo * MYOCARDIAL_DENSITY_G_PER_ML}


def _face_directions(V0, F, frames, which: int) -> np.ndarray:
    """Per-face unit direction ``which`` (0 longitudinal, 1 circumferential), tangent to V0."""
    d = frames[F, which].mean(axis=1)
    X = V0[F]
    n = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = d - n * np.sum(d * n, axis=1, keepdims=True)
    ln = np.linalg.norm(d, axis=1, keepdims=True)
    return np.divide(d, ln, out=np.zeros_like(d), where=ln > 1e-9), ln[:, 0] > 1e-9


def _push(Vt, Va, F, d):
    """Carry tangent directions ``d`` from the triangles of Vt to those of Va (unit)."""
    Et = np.stack([Vt[F[:, 1]] - Vt[F[:, 0]], Vt[F[:, 2]] - Vt[F[:, 0]]], axis=2)  # (m, 3, 2)
    Ea = np.stack([Va[F[:, 1]] - Va[F[:, 0]], Va[F[:, 2]] - Va[F[:, 0]]], axis=2)
    return np.einsum("mij,mj->mi", Ea, _solve_2(Et, d))


def _solve_2(E, d):
    """Least-squares 2-vector ``c`` with ``E c = d`` per face (E is 3x2)."""
    G = np.einsum("mki,mkj->mij", E, E)
    r = np.einsum("mki,mk->mi", E, d)
    return np.linalg.solve(G, r[..., None])[..., 0]


def face_strains(V_ed, V, F, frames, template_V, which: int):
    """Engineering strain ``|F d| - 1`` of every face from ED to ``V`` along a template direction.

    ``which``: 0 longitudinal, 1 circumferential (the template's local frames, carried to the
    ED configuration). Returns ``(strain, ok)``: per face, and where the direction is defined.
    """
    d, ok = _face_directions(template_V, F, frames, which)
    d_ed = _push(template_V, V_ed, F, d)  # the direction in the ED configuration
    d_t = _push(template_V, V, F, d)
    return np.linalg.norm(d_t, axis=1) / np.linalg.norm(d_ed, axis=1) - 1.0, ok


def strains(V_ed, V_es, F, vertex_regions, frames, template_V) -> dict:
    """Global longitudinal and circumferential strain (percent) between two fits.

    Parameters
    ----------
    V_ed, V_es : (n, 3) float ndarray
        The same template fitted at end-diastole and end-systole (world mm).
    F : (m, 3) int ndarray
    vertex_regions : (n,) int ndarray
    frames : (n, 3, 3) float ndarray
        The template's local frames (longitudinal, circumferential, radial).
    template_V : (n, 3) float ndarray
        The template the frames belong to.
    """
    V_ed = as_finite_array(V_ed, "V_ed", shape=(None, 3))
    V_es = as_finite_array(V_es, "V_es", shape=V_ed.shape)
    T = as_finite_array(template_V, "template_V", shape=V_ed.shape)
    fr = np.asarray(frames, float)
    freg = face_regions_from_vertices(F, vertex_regions)
    F = np.asarray(F, np.int64)
    out = {}
    for reg, name in ((REGION_ENDO, "endo"), (REGION_EPI, "epi")):
        Fr = F[freg == reg]
        A = face_areas(V_ed, Fr)
        for which, key in ((0, "longitudinal"), (1, "circumferential")):
            e, ok = face_strains(V_ed, V_es, Fr, fr, T, which)
            out[f"{key}_{name}"] = float(np.sum(e[ok] * A[ok]) / np.sum(A[ok]) * 100.0)
    return {
        "gls_endo_pct": out["longitudinal_endo"],
        "gcs_endo_pct": out["circumferential_endo"],
        "gls_midwall_pct": 0.5 * (out["longitudinal_endo"] + out["longitudinal_epi"]),
        "gcs_midwall_pct": 0.5 * (out["circumferential_endo"] + out["circumferential_epi"]),
        "gls_pct": out["longitudinal_endo"],
        "gcs_pct": out["circumferential_endo"],
    }


def clinical_measures(V_ed, V_es, F, vertex_regions, frames=None, template_V=None) -> dict:
    """EDV, ESV, SV, EF, masses and (when frames are given) global strains."""
    ed = volumes(V_ed, F, vertex_regions)
    es = volumes(V_es, F, vertex_regions)
    if ed["cavity_ml"] <= 0:
        raise ValueError(f"V_ed: the cavity volume is {ed['cavity_ml']:.3g} ml; is the mesh inside out?")
    if es["cavity_ml"] > ed["cavity_ml"]:
        raise ValueError(
            f"end-diastole cavity {ed['cavity_ml']:.1f} ml is smaller than end-systole {es['cavity_ml']:.1f} ml; "
            "are --ed and --es swapped? (the ED cavity is the larger)")
    out = {
        "edv_ml": ed["cavity_ml"],
        "esv_ml": es["cavity_ml"],
        "sv_ml": ed["cavity_ml"] - es["cavity_ml"],
        "ef_pct": 100.0 * (ed["cavity_ml"] - es["cavity_ml"]) / ed["cavity_ml"],
        "myocardium_ed_ml": ed["myocardium_ml"],
        "myocardium_es_ml": es["myocardium_ml"],
        "lv_mass_ed_g": ed["myocardial_mass_g"],
    }
    if frames is not None and template_V is not None:
        out.update(strains(V_ed, V_es, F, vertex_regions, frames, template_V))
    return out
