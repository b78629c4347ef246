"""A simulation-ready myocardium from a fit: tetrahedra, tags, coordinates, fibres, files, a report.

:func:`volume_from_fit` reads a fit folder (``mesh.ply`` with its vertex regions and
``params.npz`` with the pose, which gives the canonical frame: long axis and septum) or a bare
mesh with a ``region`` property (its canonical frame then from the base facets' plane, the
septum unknown: the circumferential angle and the AHA sectors are then relative to an arbitrary
direction, said in the report), and runs :func:`meshrecon.volume.tetmesh.tetrahedralize`,
:func:`~meshrecon.volume.coordinates.ventricular_coordinates` and
:func:`~meshrecon.volume.fibres.ldrb_fibres`, timing each.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .coordinates import CanonicalFrame, VentricularCoordinates, ventricular_coordinates
from .fibres import Fibres, ldrb_fibres
from .tetmesh import FACET_TAGS, TetMesh, tet_quality, tetrahedralize

if TYPE_CHECKING:  # the motion module is imported where a cycle is meshed
    from .motion import MovingTetMesh

__all__ = ["VolumeResult", "CycleVolumeResult", "volume_from_fit", "volume_from_surface", "volume_of_cycle",
           "write_volume_outputs", "is_cycle_folder"]


@dataclass
class VolumeResult:
    mesh: TetMesh
    coords: VentricularCoordinates
    fibres: Fibres | None
    quality: dict
    seconds: dict
    surface_volume_ml: float
    notes: list = field(default_factory=list)

    def report(self) -> dict:
        vol_err = 100.0 * (self.quality["volume_ml"] / self.surface_volume_ml - 1.0)
        return {"quality": self.quality, "surface_volume_ml": round(self.surface_volume_ml, 4),
                "volume_error_pct": round(vol_err, 6), "seconds": {k: round(v, 3) for k, v in self.seconds.items()},
                "facets": {k: int(np.count_nonzero(self.mesh.facet_tags == v)) for k, v in FACET_TAGS.items()},
                "facet_tags": dict(FACET_TAGS), "apex_nodes": int(self.coords.apex_nodes.size),
                "aha_elements": {int(k): int(v) for k, v in zip(*np.unique(self.coords.aha, return_counts=True))},
                "fibres": None if self.fibres is None else {
                    "rule": "LDRB (Bayer et al. 2012), left ventricle",
                    "helix_deg_range": [float(self.fibres.helix_deg.min()), float(self.fibres.helix_deg.max())]},
                "notes": list(self.notes)}


def _frame_of_bare_mesh(V, F, regions):
    """Canonical frame of a mesh without a pose: long axis from the base facets' normal, apex below."""
    from ..lv.clinical import face_regions_from_vertices
    from ..lv.template import REGION_BASE

    fr = face_regions_from_vertices(F, regions)
    base = F[fr == REGION_BASE]
    c = V[np.unique(base)].mean(axis=0)
    n = np.cross(V[base[:, 1]] - V[base[:, 0]], V[base[:, 2]] - V[base[:, 0]]).sum(axis=0)
    z = n / np.linalg.norm(n)  # outward of the base: towards the atria, +z of the canonical frame
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = a - (a @ z) * z
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return CanonicalFrame(R, 1.0, c)


def volume_from_surface(V, F, vertex_regions, frame: CanonicalFrame, edge_mm: float = 1.5, fibres: str = "ldrb",
                        alpha_endo=60.0, alpha_epi=-60.0, beta_endo=0.0, beta_epi=0.0) -> VolumeResult:
    """Tetrahedra, coordinates and fibres of a closed LV surface with template regions."""
    from ..geometry import enclosed_volume
    from ..lv.clinical import face_regions_from_vertices

    if fibres not in ("ldrb", "none"):
        raise ValueError(f"--fibres: expected 'ldrb' or 'none', got {fibres!r}")
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    seconds = {}
    t0 = time.perf_counter()
    tags = face_regions_from_vertices(F, vertex_regions) + 1  # template regions 0/1/2 -> facet ids 1/2/3
    mesh = tetrahedralize(V, F, tags, edge_mm)
    seconds["meshing"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    coords = ventricular_coordinates(mesh, frame)
    seconds["laplace"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fib = None
    if fibres == "ldrb":
        fib = ldrb_fibres(coords.grad_transmural, coords.grad_apicobasal, coords.transmural[mesh.T].mean(axis=1),
                          alpha_endo, alpha_epi, beta_endo, beta_epi, long_axis=frame.R[:, 2])
    seconds["fibres"] = time.perf_counter() - t0
    quality = tet_quality(mesh.X, mesh.T)
    return VolumeResult(mesh, coords, fib, quality, seconds, enclosed_volume(V, F) / 1000.0, list(mesh.notes))


def is_cycle_folder(source) -> bool:
    """Whether ``source`` is the output folder of ``meshrecon cycle`` (it holds ``cycle.npz``)."""
    return os.path.isdir(source) and os.path.isfile(os.path.join(source, "cycle.npz"))


def volume_from_fit(source, edge_mm: float = 1.5, fibres: str = "ldrb", **angles) -> VolumeResult:
    """:func:`volume_from_surface` of a fit folder (``mesh.ply`` + ``params.npz``) or a mesh file."""
    from ..io.meshes import read_mesh
    from ..outputs.folder import MESH_FILE, FitFolder, read_fit_folder

    source = os.fspath(source)
    if os.path.isdir(source):
        if not os.path.isfile(os.path.join(source, MESH_FILE)):
            raise ValueError(f"{source}: expected a fit folder (mesh.ply, params.npz) or a cycle folder (cycle.npz), "
                             f"found neither")
        m = read_fit_folder(source)
        path = os.path.join(source, MESH_FILE)
    else:
        path, mesh = source, read_mesh(source)
        r = mesh.vertex_attributes.get("region")
        m = FitFolder(source, mesh.V, mesh.F, None if r is None else np.asarray(r, np.int64), None)
    if m.regions is None:
        raise ValueError(f"{path}: has no vertex 'region' property (endocardium, epicardium, base); a volume mesh "
                         "needs a meshrecon fit or template")
    regions = m.regions
    notes = []
    if m.pose is not None:
        frame = CanonicalFrame.of_pose(*m.pose)
    else:
        frame = _frame_of_bare_mesh(m.V, m.F, regions)
        notes.append("no params.npz: long axis from the base facets; the septum is unknown, so the circumferential "
                     "angle and the AHA sectors start from an arbitrary direction")
    res = volume_from_surface(m.V, m.F, regions, frame, edge_mm, fibres, **angles)
    res.notes = notes + res.notes
    return res


def write_volume_outputs(result, out_dir: str, formats=("vtu",), force: bool = False) -> dict:
    """Write the files and ``volume.json`` into ``out_dir`` atomically (all or nothing).

    A :class:`CycleVolumeResult` adds ``frames/myocardium_NNN.vtu`` (every frame: the reference's
    tetrahedra at the frame's nodes, with ``displacement`` from the reference and the pushed-forward
    fibres), ``myocardium.pvd`` (the frames as one ParaView time series) and ``cycle_volume.npz``
    (``nodes`` of every frame, ``tets``, ``frames``).
    """
    from ..io.atomic import json_safe, output_folder, write_report
    from .export import write_moving_volume, write_volume

    t0 = time.perf_counter()
    ref = result.reference if isinstance(result, CycleVolumeResult) else result
    with output_folder(out_dir, force=force) as tmp:
        files = write_volume(ref.mesh, ref.coords, ref.fibres, tmp, formats)
        if isinstance(result, CycleVolumeResult):
            files += write_moving_volume(result.motion, ref.coords, ref.fibres, tmp)
        ref.seconds["writing"] = time.perf_counter() - t0
        rep = result.report()
        rep["files"] = sorted(os.path.basename(f) for f in files)
        write_report(os.path.join(tmp, "volume.json"), json_safe(rep))
    return rep


@dataclass
class CycleVolumeResult:
    """The reference frame's :class:`VolumeResult` and the mesh moved through every frame."""

    reference: VolumeResult
    motion: MovingTetMesh
    seconds: dict

    def report(self) -> dict:
        rep = self.reference.report()
        m = self.motion
        rep["cycle"] = {"frames": [int(f) for f in m.frames], "reference_frame": int(m.frames[m.reference_index]),
                        "connectivity": "one: every frame has the reference frame's tetrahedra",
                        "smallest_tet_volume_mm3": m.smallest_tet_volume_mm3,
                        "inverted": int(sum(r["inverted"] for r in m.per_frame)),
                        "min_dihedral_deg": float(min(r["min_dihedral_deg"] for r in m.per_frame)),
                        "per_frame": m.per_frame}
        rep["seconds"].update({k: round(v, 3) for k, v in self.seconds.items()})
        return rep


def volume_of_cycle(source, edge_mm: float = 1.5, fibres: str = "ldrb", exclude_frames=(),
                    **angles) -> CycleVolumeResult:
    """Tetrahedra of the end-diastolic frame of a ``meshrecon cycle`` folder, moved through every frame.

    The reference is the cycle's end-diastolic frame (its ``ed_frame``): coordinates and fibres are
    computed there, and every other frame's nodes follow the fitted surface by
    :func:`meshrecon.volume.motion.move_with_surface`. Every frame's surface is first checked for
    self-intersections (which no tetrahedral mesh can follow); ``exclude_frames`` (frame numbers)
    leaves frames out.
    """
    from ..evaluation.metrics import self_intersections
    from ..io.meshes import read_mesh
    from .motion import move_with_surface

    source = os.fspath(source)
    npz = os.path.join(source, "cycle.npz")
    try:
        with np.load(npz) as c:
            Vs, F, frames = np.asarray(c["vertices"], float), np.asarray(c["faces"], np.int64), c["frames"]
            ed = int(c["ed_frame"])
            poses = [(c["q"][k], float(c["s"][k]), c["t"][k]) for k in range(len(frames))]
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"{npz}: expected the cycle.npz of meshrecon cycle (vertices, faces, frames, ed_frame, "
                         f"q, s, t), could not read it ({exc})") from None
    frames = [int(f) for f in frames]
    if Vs.ndim != 3 or Vs.shape[0] != len(frames) or ed not in frames:
        raise ValueError(f"{npz}: vertices of shape {Vs.shape} for {len(frames)} frames and ED frame {ed}; "
                         "not a cycle")
    exclude = sorted({int(f) for f in exclude_frames})
    unknown = [f for f in exclude if f not in frames]
    if unknown:
        raise ValueError(f"--exclude-frames: {', '.join(map(str, unknown))} not among the cycle's frames "
                         f"({frames[0]}..{frames[-1]})")
    if ed in exclude:
        raise ValueError(f"--exclude-frames: {ed} is the end-diastolic frame, the reference of every other frame")
    keep = [i for i, f in enumerate(frames) if f not in exclude]
    if len(keep) < 2:
        raise ValueError(f"--exclude-frames: leaves {len(keep)} frame(s); a cycle needs at least two")
    Vs, frames, poses = Vs[keep], [frames[i] for i in keep], [poses[i] for i in keep]
    crossing = [(f, n) for f, n in ((f, self_intersections(V, F)) for f, V in zip(frames, Vs)) if n]
    if crossing:
        raise ValueError(f"{source}: the fitted surface intersects itself in frame(s) "
                         + ", ".join(f"{f} ({n} triangle pairs)" for f, n in crossing)
                         + "; no tetrahedral mesh can follow it there. Leave them out with --exclude-frames "
                         + " ".join(str(f) for f, _ in crossing))
    k = frames.index(ed)
    mesh_path = os.path.join(source, "frames", f"mesh_{ed:03d}.ply")
    m = read_mesh(mesh_path)
    if "region" not in m.vertex_attributes:
        raise ValueError(f"{mesh_path}: has no vertex 'region' property; was it written by meshrecon cycle?")
    regions = np.asarray(m.vertex_attributes["region"], np.int64)
    ref = volume_from_surface(Vs[k], F, regions, CanonicalFrame.of_pose(*poses[k]), edge_mm, fibres, **angles)
    t0 = time.perf_counter()
    motion = move_with_surface(ref.mesh, Vs, F, frames, k)
    return CycleVolumeResult(ref, motion, {"motion": time.perf_counter() - t0})
