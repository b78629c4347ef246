"""The canonical LV's mesh, made procedurally: a surface of revolution of one profile curve (epicardial
meridian, rim, endocardial meridian) cut into rings one triangle-height apart, each ring holding
``round(2 pi r / h)`` vertices, consecutive rings stitched by angle. Every triangle is then close to
equilateral: GAR >= 0.95 at every supported resolution.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from .regions import REGION_BASE, REGION_ENDO, REGION_EPI

__all__ = []  # the builder of :func:`meshrecon.lv.template.lv_template`, private


def _meridian(a: float, c: float, h: float, n: int = 4001):
    """Spheroid meridian (centre ``h`` below the base plane) from the apex to ``z = 0``."""
    ub = np.arccos(-h / c)
    u = np.linspace(0.0, ub, n)
    r, z = a * np.sin(u), -h - c * np.cos(u)
    ds = np.hypot(np.diff(r), np.diff(z))
    s = np.concatenate([[0.0], np.cumsum(ds)])
    return u, r, z, s


@dataclass
class _Segment:
    r: np.ndarray
    z: np.ndarray
    s: np.ndarray
    region: int
    reverse: bool  # traversed base-to-apex (the endocardium)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def at(self, t: np.ndarray):
        """Points and unit tangents (in traversal direction) at arc lengths ``t``."""
        s = self.s
        tt = self.length - t if self.reverse else t
        r, z = np.interp(tt, s, self.r), np.interp(tt, s, self.z)
        eps = 1e-6 * self.length
        r2, z2 = np.interp(tt + eps, s, self.r), np.interp(tt + eps, s, self.z)
        r1, z1 = np.interp(tt - eps, s, self.r), np.interp(tt - eps, s, self.z)
        tr, tz = r2 - r1, z2 - z1
        if self.reverse:
            tr, tz = -tr, -tz
        nrm = np.hypot(tr, tz)
        return r, z, tr / nrm, tz / nrm


def _segments(shape) -> list[_Segment]:
    h = shape.base_height
    _, re, ze, se = _meridian(shape.epi_radius, shape.epi_length, h)
    _, ri, zi, si = _meridian(shape.endo_radius, shape.endo_length, h)
    R_epi, R_endo = re[-1], ri[-1]
    rr = np.linspace(R_epi, R_endo, 201)
    rim = _Segment(rr, np.zeros_like(rr), np.abs(rr - R_epi), REGION_BASE, False)
    return [_Segment(re, ze, se, REGION_EPI, False), rim, _Segment(ri, zi, si, REGION_ENDO, True)]


def _stitch(a_idx, a_phi, b_idx, b_phi) -> list[tuple[int, int, int]]:
    """Triangles between ring a (earlier in the profile) and ring b, outward-oriented."""
    na, nb = len(a_idx), len(b_idx)
    if na == 1:
        return [(a_idx[0], b_idx[(k + 1) % nb], b_idx[k]) for k in range(nb)]
    if nb == 1:
        return [(a_idx[i], a_idx[(i + 1) % na], b_idx[0]) for i in range(na)]
    pa = np.concatenate([a_phi, [a_phi[0] + 2 * np.pi]])
    pb = np.concatenate([b_phi, [b_phi[0] + 2 * np.pi]])
    tris, i, k = [], 0, 0
    while i < na or k < nb:
        if k == nb or (i < na and pa[i + 1] <= pb[k + 1]):
            tris.append((a_idx[i % na], a_idx[(i + 1) % na], b_idx[k % nb]))
            i += 1
        else:
            tris.append((a_idx[i % na], b_idx[(k + 1) % nb], b_idx[k % nb]))
            k += 1
    return tris


def _build(shape, h: float):
    segs = _segments(shape)
    dz = h * np.sqrt(3.0) / 2.0
    rings = []  # (r, z, tr, tz, region_of_vertices, segment index)
    for si, seg in enumerate(segs):
        nint = max(1, int(round(seg.length / dz)))
        t = np.linspace(0.0, seg.length, nint + 1)
        r, z, tr, tz = seg.at(t)
        for j in range(nint + 1):
            if j == 0 and si > 0:
                continue  # the junction ring belongs to the previous segment
            reg = seg.region
            if seg.region == REGION_BASE and j == nint:
                reg = REGION_ENDO  # endocardial base circle
            rings.append((r[j], z[j], tr[j], tz[j], reg, si))
    # pole rings have zero radius
    pos, idx_rings, phi_rings, tang, vreg = [], [], [], [], []
    count = 0
    for j, (r, z, tr, tz, reg, si) in enumerate(rings):
        if r < 1e-9 * h:
            n = 1
            phi = np.zeros(1)
            r = 0.0
        else:
            n = max(5, int(round(2 * np.pi * r / h)))
            phi = 2 * np.pi * (np.arange(n) + 0.5 * (j % 2)) / n
        pos.append(np.stack([r * np.cos(phi), r * np.sin(phi), np.full(n, z)], axis=1))
        idx_rings.append(np.arange(count, count + n))
        phi_rings.append(phi)
        tang.append(np.repeat([[tr, tz]], n, axis=0))
        vreg.append(np.full(n, reg))
        count += n
    V = np.concatenate(pos)
    tris, freg = [], []
    for j in range(len(rings) - 1):
        t = _stitch(idx_rings[j], phi_rings[j], idx_rings[j + 1], phi_rings[j + 1])
        tris += t
        freg += [segs[rings[j + 1][5]].region] * len(t)
    phi_v = np.concatenate(phi_rings)
    return V, np.array(tris, dtype=np.int64), np.concatenate(vreg), np.array(freg), np.concatenate(tang), phi_v


def _frames(V, tang, vreg, phi):
    """Longitudinal, circumferential and radial unit vectors per vertex."""
    n = V.shape[0]
    rho = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], axis=1)
    circ = np.stack([-np.sin(phi), np.cos(phi), np.zeros(n)], axis=1)
    tr, tz = tang[:, 0], tang[:, 1]
    # profile tangent runs apex->base on the epicardium, outward->inward on the rim and
    # base->apex on the endocardium; longitudinal means apex->base everywhere.
    sign = np.where(vreg == REGION_ENDO, -1.0, 1.0)
    lon = sign[:, None] * (tr[:, None] * rho + tz[:, None] * np.array([0.0, 0.0, 1.0]))
    rim = vreg == REGION_BASE
    lon[rim] = [0.0, 0.0, 1.0]
    rad = np.cross(circ, lon)
    return np.stack([lon, circ, rad], axis=1)
