"""Plausible-anatomy checks on label inputs, run before a fit.

Wrong headers and wrong label conventions do not crash a fit: they give a confident mesh
of the wrong size or orientation. These checks refuse such inputs with a message that
says what looks wrong and how to override it:

* voxel sizes outside :data:`SPACING_RANGE_MM` (cardiac MRI and CT lie well inside it);
* a myocardium whose world extent is outside :data:`HEART_EXTENT_MM`;
* several inputs of which one has no spatial information (no sform/qform): it cannot
  be placed relative to the others;
* label geometry that contradicts the label roles: in every plane of a stack the cavity
  lies inside the myocardium's convex hull and the right ventricle beside it. When the
  cavity lies outside and the "RV" inside, the labels are swapped (a wrong ``--preset``).
  The hull, not the ring's filled holes: a plane oblique to the long axis (a dense CT or
  resampled volume in scanner axes) cuts the wall near the base and apex as an open C, whose
  holes do not fill; on the real patient's 1 mm truth volumes filled holes held 37-55 % of
  the cavity (the end-systolic one was refused), the hull 100 % (the RV 9-11 %).

Each check costs O(labelled voxels): it never builds a mask of the whole grid.
"""

from __future__ import annotations

import numpy as np

from ..io.volumes import LabelVolume
from ..dvs.sampling import slice_axis

__all__ = [
    "SPACING_RANGE_MM",
    "MAX_SLICE_GAP_MM",
    "HEART_EXTENT_MM",
    "check_spacing",
    "check_spatial_information",
    "check_heart_extent",
    "check_label_geometry",
    "reader_warnings",
]

#: Pixel sizes (mm) accepted by default: 0.1 mm (micro-CT of a small heart) to 20 mm.
SPACING_RANGE_MM = (0.1, 20.0)
#: Largest gap (mm) between the planes of a stack: sparse subsets of a short-axis stack are
#: legitimate inputs, so the slice axis is allowed more than the pixels.
MAX_SLICE_GAP_MM = 60.0
#: Largest world extent of the labelled myocardium (mm) accepted by default: from a small
#: animal's heart to an enlarged human one.
HEART_EXTENT_MM = (5.0, 300.0)


def check_spacing(volume: LabelVolume, allowed=SPACING_RANGE_MM) -> None:
    """Refuse a volume whose pixel size lies outside ``allowed`` (mm).

    The in-plane axes must lie in ``allowed``; the slice axis of a stack in
    ``allowed[0] .. max(allowed[1], MAX_SLICE_GAP_MM)``. A single slice's thickness is not
    checked (a header field with no meaning for the fit).
    """
    lo, hi = allowed
    sp = volume.spacing
    ax = slice_axis(volume)
    top = [max(hi, MAX_SLICE_GAP_MM) if a == ax else hi for a in range(3)]
    axes = [a for a in range(3) if volume.shape[a] > 1 or a != ax]
    bad = [a for a in axes if not lo <= sp[a] <= top[a]]
    if bad:
        found = " x ".join(f"{x:.3g}" for x in sp)
        raise ValueError(
            f"{volume.name}: voxel size {found} mm is outside the plausible range {lo:g}..{hi:g} mm for cardiac "
            "images (wrong units in the header?); pass spacing_range_mm (CLI --spacing-range LO HI) to accept it"
        )


def check_spatial_information(volumes) -> None:
    """With several inputs, every one must carry its orientation (sform or qform)."""
    if len(volumes) < 2:
        return
    for v in volumes:
        if v.affine_source == "pixdim":
            raise ValueError(
                f"{v.name}: has neither sform nor qform, so its position and orientation in the scanner are unknown "
                "and it cannot be combined with the other inputs; fix its header, or fit it alone"
            )


def _world(volume: LabelVolume, value):
    return volume.points_of(int(value))


def check_heart_extent(volumes, myo: int, allowed=HEART_EXTENT_MM) -> float:
    """Refuse a labelled myocardium whose world extent (bounding-box diagonal, mm) is implausible.

    Returns the extent.
    """
    pts = [_world(v, myo) for v in volumes]
    pts = np.concatenate([p for p in pts if p.size]) if any(p.size for p in pts) else np.zeros((0, 3))
    if pts.shape[0] == 0:
        return 0.0
    extent = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    lo, hi = allowed
    if not lo <= extent <= hi:
        raise ValueError(
            f"myocardium (label {myo}): spans {extent:.3g} mm in world space, outside the plausible {lo:g}..{hi:g} mm "
            "(wrong voxel size or units in the header?); pass check=False (CLI --skip-checks) to fit anyway"
        )
    return extent


def _inside_fraction(volume: LabelVolume, myo: int, others: dict) -> dict:
    """Per label in ``others``: (pixels inside the myocardium's convex hull, pixels) over the stack's planes."""
    from skimage.morphology import convex_hull_image

    ax = slice_axis(volume)
    M = volume.indices_of(myo)
    counts = {name: [0, 0] for name in others}
    if M.shape[0] == 0:
        return counts
    O = {name: volume.indices_of(val) for name, val in others.items() if val is not None}
    inplane = [a for a in range(3) if a != ax]
    for k in np.unique(M[:, ax]):
        m2 = M[M[:, ax] == k][:, inplane]
        lo, hi = m2.min(axis=0), m2.max(axis=0)
        grid = np.zeros(hi - lo + 1, bool)
        grid[tuple((m2 - lo).T)] = True
        filled = convex_hull_image(grid) & ~grid
        for name, P in O.items():
            p2 = P[P[:, ax] == k][:, inplane]
            if p2.shape[0] == 0:
                continue
            rel = p2 - lo
            ok = np.all((rel >= 0) & (rel < grid.shape), axis=1)
            inside = np.zeros(p2.shape[0], bool)
            inside[ok] = filled[tuple(rel[ok].T)]
            counts[name][0] += int(inside.sum())
            counts[name][1] += int(p2.shape[0])
    return counts


def check_label_geometry(volumes, myo: int, cavity: int | None, rv: int | None) -> None:
    """Refuse labels whose geometry contradicts their roles (see the module notes).

    Only stacks (two or more planes with myocardium) are examined; in them at least half the
    cavity pixels must lie inside the myocardium's convex hull, plane by plane, and at most
    half the right-ventricle pixels.
    """
    if cavity is None and rv is None:
        return
    tot = {"cavity": [0, 0], "rv": [0, 0]}
    for v in volumes:
        ax = slice_axis(v)
        planes = np.unique(v.indices_of(myo)[:, ax])
        if planes.size < 2:
            continue
        c = _inside_fraction(v, myo, {"cavity": cavity, "rv": rv})
        for name in tot:
            tot[name][0] += c[name][0]
            tot[name][1] += c[name][1]
    frac = {name: (a / b if b else None) for name, (a, b) in tot.items()}
    cav_out = frac["cavity"] is not None and frac["cavity"] < 0.5
    rv_in = frac["rv"] is not None and frac["rv"] > 0.5
    if not (cav_out or rv_in):
        return
    parts = []
    if cav_out:
        parts.append(f"label {cavity} (given as the cavity) lies mostly outside the myocardium's convex hull "
                     f"({100 * frac['cavity']:.0f} % inside)")
    if rv_in:
        parts.append(f"label {rv} (given as the right ventricle) lies mostly inside it ({100 * frac['rv']:.0f} % inside)")
    verdict = "the labels look swapped: " if cav_out and rv_in else "the labels look wrong: "
    raise ValueError(
        verdict + "; ".join(parts) + ". Check --preset / --cavity / --rv (ACDC: myo 2, cavity 3, RV 1; UK Biobank: "
        "myo 2, cavity 1, RV 3); pass check=False (CLI --skip-checks) to fit anyway"
    )


def reader_warnings(volumes) -> list:
    """What the readers did to the inputs (rounding, units, missing orientation), one line each."""
    return [f"{v.name}: {note}" for v in volumes for note in v.notes]
