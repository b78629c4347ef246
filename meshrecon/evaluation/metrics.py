"""How good is a mesh: overlap with labels, surface distances, triangle quality.

* :func:`mesh_dice`: 3-D Dice of the inside of a closed mesh (generalized winding
  number at voxel centres, world mm) against a label volume; :func:`slice_dices`: the
  2-D Dice on every image plane of short- and long-axis inputs.
* :func:`surface_distances`: Chamfer (the paper's squared form, eq. 12, and the mean
  distance in mm), Hausdorff (eq. 13) and HD95 between two surfaces: the surfaces are sampled
  uniformly by area with a fixed seed, and Open3D measures the samples' exact distance to the other
  surface. A label volume is turned into its surface by
  marching cubes first (:func:`label_surface`). An empty mesh or reference is an
  error, never a distance of 0.
* :func:`mesh_quality`: GAR, angle range, watertight, manifold, self-intersections
  (Open3D), genus.

:func:`evaluation_report` gathers them as JSON-safe numbers (``None`` with a reason where
a number does not exist).
"""

from __future__ import annotations

import numpy as np

from .._validate import as_int_in_range, as_mesh
from ..geometry import enclosed_volume, good_angle_ratio, surface_points, triangle_angles
from ..io.volumes import LabelVolume
from ..dvs.losses import hard_dice
from ..dvs.rasterize import inside_mask
from ..dvs.sampling import slice_axis
from ..dvs.slicing import slice_plane
from ..geometry.topology import mesh_report

__all__ = [
    "self_intersections",
    "mesh_dice",
    "slice_dices",
    "surface_distances",
    "label_surface",
    "mesh_quality",
    "evaluation_report",
]


def mesh_dice(V, F, volume: LabelVolume, label: int, margin_mm: float = 5.0) -> float:
    """3-D Dice of the inside of a closed mesh against ``volume == label`` at voxel centres.

    Only voxels within ``margin_mm`` of the bounding box of the mesh and the label are
    tested (the others are outside both).
    """
    V, F = as_mesh(V, F)
    target = volume.mask(label)
    P = volume.voxel_centres()
    y = target.reshape(-1)
    lo = np.minimum(V.min(axis=0), P[y].min(axis=0)) - margin_mm
    hi = np.maximum(V.max(axis=0), P[y].max(axis=0)) + margin_mm
    near = np.all((P >= lo) & (P <= hi), axis=1)
    inside = np.zeros(y.shape, bool)
    inside[near] = inside_mask(V, F, P[near])
    return hard_dice(inside, y)


def slice_dices(V, F, volumes, label: int) -> list[dict]:
    """2-D Dice of the mesh on every image plane that holds ``label``.

    Returns a list of ``{"input", "slice", "dice"}``.
    """
    V, F = as_mesh(V, F)
    if isinstance(volumes, LabelVolume):
        volumes = [volumes]
    out = []
    for i, vol in enumerate(volumes):
        ax = slice_axis(vol)
        for k in range(vol.shape[ax]):
            pl = slice_plane(vol, k)
            y = pl.labels.reshape(-1) == int(label)
            if not y.any():
                continue
            inside = inside_mask(V, F, pl.pixels.reshape(-1, 3))
            out.append({"input": vol.name if vol.path else f"input{i}", "slice": k, "dice": hard_dice(inside, y)})
    return out


def label_surface(volume: LabelVolume, label: int):
    """The surface of ``volume == label`` by marching cubes, in world mm, outward.

    The mask is padded by one voxel so the surface closes at the volume border.
    """
    from .baselines import mask_surface

    return mask_surface(volume.mask(label).astype(float), volume.affine, level=0.5)


def _distances_to_mesh(P, V, F) -> np.ndarray:
    """Exact point-to-triangle distances with Open3D's raycasting scene (float32)."""
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F.astype(np.int32)))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(m))
    d = scene.compute_distance(o3d.core.Tensor(np.asarray(P, dtype=np.float32))).numpy().astype(np.float64)
    if d.shape != (P.shape[0],) or not np.all(np.isfinite(d)):
        raise ValueError("surface_distances: Open3D returned no or non-finite distances")
    return d


def surface_distances(V, F, ref_V, ref_F, n_points: int = 20000, seed: int = 0) -> dict:
    """Chamfer, Hausdorff and HD95 between two surfaces (mm).

    Points are sampled uniformly by area on each surface (seeded, :func:`meshrecon.geometry.surface_points`); each
    point's distance to the *other surface* (not to its samples, which would add the
    sampling gap) comes from Open3D's raycasting scene.

    Parameters
    ----------
    V, F : the mesh
    ref_V, ref_F : the reference surface
    n_points : int
        Points sampled on each surface.
    seed : int

    Returns
    -------
    dict with ``chamfer_sq_mm2`` (eq. 12), ``chamfer_mm`` (mean of the two mean
    distances), ``hausdorff_mm`` (eq. 13), ``hd95_mm`` (the larger 95th percentile).
    """
    V, F = as_mesh(V, F, "mesh: vertices", "mesh: faces")
    ref_V, ref_F = as_mesh(ref_V, ref_F, "reference: vertices", "reference: faces")
    n_points = as_int_in_range(n_points, "n_points", 10)
    A = surface_points(V, F, n_points, seed)
    B = surface_points(ref_V, ref_F, n_points, seed + 1)
    dab = _distances_to_mesh(A, ref_V, ref_F)
    dba = _distances_to_mesh(B, V, F)
    return {
        "chamfer_sq_mm2": float(np.mean(dab**2) + np.mean(dba**2)),
        "chamfer_mm": float(0.5 * (dab.mean() + dba.mean())),
        "hausdorff_mm": float(max(dab.max(), dba.max())),
        "hd95_mm": float(max(np.percentile(dab, 95), np.percentile(dba, 95))),
        "n_points": int(n_points),
        "seed": int(seed),
    }


def self_intersections(V, F) -> int:
    """Number of pairs of triangles that intersect, 0 for an embedded surface.

    What can go wrong in a fit that keeps the template's connectivity: a wall folded
    through itself, the endocardium through the epicardium. The same count as Open3D's
    ``get_self_intersecting_triangles``, without importing Open3D
    (:func:`meshrecon.geometry.intersections.self_intersecting_pairs`).
    """
    from ..geometry.intersections import self_intersecting_pairs

    V, F = as_mesh(V, F)
    return int(self_intersecting_pairs(V, F).shape[0])


def mesh_quality(V, F) -> dict:
    """Triangle quality and topology of a mesh."""
    V, F = as_mesh(V, F)
    r = mesh_report(V, F)
    th = np.degrees(triangle_angles(V, F))
    return {
        "gar": good_angle_ratio(V, F),
        "min_angle_deg": float(th.min()),
        "max_angle_deg": float(th.max()),
        "watertight": bool(r.watertight),
        "manifold": bool(r.manifold),
        "self_intersecting": self_intersections(V, F) > 0,
        "genus": r.genus,
        "vertices": int(V.shape[0]),
        "faces": int(F.shape[0]),
    }


def _check_volumetric(truth: LabelVolume, label: int) -> None:
    ijk = truth.indices_of(label)
    for a in range(3):
        n = np.unique(ijk[:, a]).size
        if n < 2:
            raise ValueError(
                f"{truth.name}: label {label} occupies {n} image plane(s) along axis {a}; 3-D Dice and surface "
                "distances need a volume as the truth (compare slices with --slices instead)")


def _check_planes_meet_mesh(V, volumes) -> None:
    """Every slice input must have at least one plane through the mesh (same world frame)."""
    for vol in volumes:
        ax = slice_axis(vol)
        n = vol.affine[:3, ax] / np.linalg.norm(vol.affine[:3, ax])
        origin = vol.affine[:3, 3]
        step = float(vol.affine[:3, ax] @ n)
        h = (V - origin) @ n  # height of the vertices above plane 0
        ks = np.arange(vol.shape[ax]) * step
        gap = np.maximum(h.min() - ks, ks - h.max())
        if np.all(gap > 0):
            raise ValueError(
                f"{vol.name}: none of its {vol.shape[ax]} image plane(s) passes through the mesh (the nearest is "
                f"{gap.min():.1f} mm away); are the slices and the mesh in the same world frame?")


def evaluation_report(V, F, truth: LabelVolume, label: int, slices=None, n_points: int = 20000, seed: int = 0) -> dict:
    """Dice, distances to the truth's surface, and quality, as JSON-safe numbers.

    A mesh whose faces point inward (negative enclosed volume) is evaluated with its faces
    reversed, and ``notes`` says so. A truth that is not a volume (the label in a single
    plane) and slice inputs that do not meet the mesh are refused with a ``ValueError``.
    """
    V, F = as_mesh(V, F)
    truth.mask(label)
    _check_volumetric(truth, label)
    if slices is not None:
        _check_planes_meet_mesh(V, [slices] if isinstance(slices, LabelVolume) else slices)
    notes = []
    if enclosed_volume(V, F) < 0:
        F = np.ascontiguousarray(F[:, ::-1])
        notes.append("the mesh's faces point inward (negative enclosed volume); evaluated with the faces reversed")
    rep = {"dice_3d": mesh_dice(V, F, truth, label)}
    if notes:
        rep["notes"] = notes
    try:
        RV, RF = label_surface(truth, label)
        rep.update(surface_distances(V, F, RV, RF, n_points=n_points, seed=seed))
    except ValueError as exc:
        rep.update({k: None for k in ("chamfer_sq_mm2", "chamfer_mm", "hausdorff_mm", "hd95_mm")})
        rep["distances_unavailable"] = str(exc)
    if slices is not None:
        sd = slice_dices(V, F, slices, label)
        rep["slice_dice"] = sd
        rep["slice_dice_mean"] = float(np.mean([s["dice"] for s in sd])) if sd else None
    rep["quality"] = mesh_quality(V, F)
    return rep
