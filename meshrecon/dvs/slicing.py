"""Slicing a mesh by image planes: contours in world mm, and soft 2-D masks with VJP.

``plane_section`` cuts a closed mesh by a plane into closed polylines (for figures and
contour metrics). ``slice_plane`` describes one image plane of a label volume (its
pixel centres in world mm), and ``slice_occupancy`` evaluates any occupancy model on
that pixel grid, giving a differentiable 2-D mask of the mesh in any image plane, so a
loss can be written directly on 2-D slices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_finite_array, as_int_in_range, as_mesh
from ..io.volumes import LabelVolume
from .sampling import slice_axis

__all__ = ["SlicePlane", "plane_section", "slice_plane", "slice_occupancy", "slice_contours"]


def plane_section(V, F, origin, normal) -> list[np.ndarray]:
    """Closed polylines where the plane ``<x - origin, normal> = 0`` cuts the mesh.

    Vertices exactly on the plane count as being on its negative side, so every
    crossing is through an edge interior. For a closed, consistently oriented mesh each
    polyline is closed (the first point is not repeated) and oriented consistently.

    Returns
    -------
    list of (k, 3) float ndarray, world mm
    """
    V, F = as_mesh(V, F)
    o = as_finite_array(origin, "origin", shape=(3,))
    n = as_finite_array(normal, "normal", shape=(3,))
    ln = float(np.linalg.norm(n))
    if ln == 0:
        raise ValueError("normal: expected a non-zero vector")
    d = (V - o) @ (n / ln)
    pos = d > 0
    s = pos[F]
    cnt = s.sum(axis=1)
    faces = np.flatnonzero((cnt == 1) | (cnt == 2))
    if faces.size == 0:
        return []
    # for each crossing face: the half-edge going - -> + (entry) and + -> - (exit)
    nxt = {}
    for f in faces:
        tri = F[f]
        e_in = e_out = None
        for c in range(3):
            a, b = int(tri[c]), int(tri[(c + 1) % 3])
            if not pos[a] and pos[b]:
                e_in = (min(a, b), max(a, b))
            elif pos[a] and not pos[b]:
                e_out = (min(a, b), max(a, b))
        nxt[e_in] = e_out
    def point(e):
        a, b = e
        t = d[a] / (d[a] - d[b])
        return V[a] + t * (V[b] - V[a])
    loops, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        loop, e = [], start
        while e not in seen:
            seen.add(e)
            loop.append(point(e))
            e = nxt.get(e)
            if e is None:  # open surface: the polyline ends at a hole
                break
        loops.append(np.array(loop))
    return loops


@dataclass(frozen=True)
class SlicePlane:
    """One image plane of a label volume.

    Attributes
    ----------
    origin : (3,) world mm of the centre of pixel (0, 0)
    normal : (3,) unit normal
    pixels : (I, J, 3) world mm of every pixel centre
    labels : (I, J) int ndarray
    volume_index, axis, index : int
    """

    origin: np.ndarray
    normal: np.ndarray
    pixels: np.ndarray
    labels: np.ndarray
    axis: int
    index: int

    @property
    def shape(self) -> tuple:
        return tuple(self.labels.shape)


def slice_plane(volume: LabelVolume, index: int, axis: int | None = None) -> SlicePlane:
    """The image plane ``index`` of ``volume`` along ``axis`` (default: its slice axis)."""
    ax = slice_axis(volume) if axis is None else as_int_in_range(axis, "axis", 0, 2)
    k = as_int_in_range(index, "index", 0, volume.shape[ax] - 1)
    others = [a for a in range(3) if a != ax]
    grid = np.indices([volume.shape[a] for a in others]).reshape(2, -1).T
    ijk = np.zeros((grid.shape[0], 3))
    ijk[:, others[0]], ijk[:, others[1]], ijk[:, ax] = grid[:, 0], grid[:, 1], k
    W = volume.voxel_to_world(ijk).reshape(volume.shape[others[0]], volume.shape[others[1]], 3)
    A = volume.affine[:3, :3]
    nrm = np.cross(A[:, others[0]], A[:, others[1]])
    nrm /= np.linalg.norm(nrm)
    lab = np.take(volume.labels, k, axis=ax)
    return SlicePlane(origin=W[0, 0].copy(), normal=nrm, pixels=W, labels=lab, axis=ax, index=k)


def slice_occupancy(V, F, plane: SlicePlane, occupancy):
    """Soft 2-D mask of the mesh on a slice's pixel grid, and its VJP.

    Returns
    -------
    mask : (I, J) float ndarray
    vjp : callable
        ``vjp(G)`` with ``G`` of shape ``(I, J)`` returns the ``(n, 3)`` gradient of
        ``<G, mask>`` with respect to ``V``.
    """
    P = plane.pixels.reshape(-1, 3)
    o, vjp_o = occupancy.forward(V, F, P)
    shape = plane.shape

    def vjp(G):
        G = as_finite_array(G, "G", shape=shape)
        return vjp_o(G.reshape(-1))

    return o.reshape(shape), vjp


def slice_contours(V, F, plane: SlicePlane) -> list[np.ndarray]:
    """Mesh contours on a slice, in world mm and in fractional pixel indices.

    Returns
    -------
    list of (world (k, 3), pixel (k, 2)) tuples
    """
    out = []
    origin, e = plane.origin, plane.pixels
    du = e[1, 0] - origin if plane.shape[0] > 1 else None
    dv = e[0, 1] - origin if plane.shape[1] > 1 else None
    B = np.stack([du if du is not None else np.zeros(3), dv if dv is not None else np.zeros(3)], axis=1)
    for loop in plane_section(V, F, plane.origin, plane.normal):
        uv = np.linalg.lstsq(B, (loop - origin).T, rcond=None)[0].T
        out.append((loop, uv))
    return out
