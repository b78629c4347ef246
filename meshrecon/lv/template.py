"""A canonical left-ventricle myocardium template, made procedurally, and user templates.

The canonical LV is a truncated, thick-walled prolate-spheroidal cup: the epicardium and
the endocardium are half-spheroids (beyond their equator up to the base plane), joined by
a flat annular basal rim. As a closed surface it is a topological sphere (genus 0),
oriented outward from the myocardial wall: epicardial normals point away from the
cavity, endocardial normals into the cavity, rim normals towards the base.

Template coordinates (millimetres): the long axis is ``+z`` from apex to base, the base
plane is ``z = 0`` with the base centre at the origin, and the septal direction is ``+x``.

The mesh is a surface of revolution of one profile curve (epicardial meridian, rim,
endocardial meridian) cut into rings one triangle-height apart, each ring holding
``round(2 pi r / h)`` vertices, consecutive rings stitched by angle. Every triangle is
then close to equilateral: GAR >= 0.95 at every supported resolution.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field

import numpy as np

from .._validate import as_int_in_range, as_positive_float
from ..geometry.angles import good_angle_ratio
from ..geometry.topology import oriented_closed_mesh

__all__ = [
    "REGION_ENDO",
    "REGION_EPI",
    "REGION_BASE",
    "REGION_NAMES",
    "LVShape",
    "AnatomicalFrame",
    "Template",
    "lv_template",
    "load_template",
    "cavity_mesh",
    "CavityPre",
    "cavity_precompute",
    "closed_region_precompute",
    "spheroid_cap_volume",
    "template_from_recipe",
    "MIN_FACES",
    "MAX_FACES",
]

REGION_ENDO, REGION_EPI, REGION_BASE = 0, 1, 2
REGION_NAMES = {REGION_ENDO: "endocardium", REGION_EPI: "epicardium", REGION_BASE: "base"}
MIN_FACES, MAX_FACES = 500, 20000


def spheroid_cap_volume(a: float, b: float, c: float, h: float) -> float:
    """Volume (mm^3) of the spheroid with semi-axes ``(a, b, c)`` centred ``h`` below the
    plane ``z = 0``, under that plane (the LV cavity or wall closed by its base plane)."""
    return float(np.pi * a * b / (c * c) * (c * c * (h + c) - (h**3 + c**3) / 3.0))


@dataclass(frozen=True)
class LVShape:
    """Dimensions (mm) of the canonical LV; defaults are a typical adult at end-diastole.

    Each wall is a prolate spheroid with equatorial radius ``*_radius`` and long
    semi-axis ``*_length``, both centred ``base_height`` below the base plane.
    Defaults give a cavity of about 140 ml and a myocardium of about 110 ml (116 g),
    with walls 8 mm thick at the equator and 6 mm at the apex.
    """

    endo_radius: float = 27.0
    endo_length: float = 70.0
    epi_radius: float = 35.0
    epi_length: float = 76.0
    base_height: float = 15.0

    def __post_init__(self):
        for k in ("endo_radius", "endo_length", "epi_radius", "epi_length", "base_height"):
            as_positive_float(getattr(self, k), f"shape.{k}")
        if not (self.epi_radius > self.endo_radius and self.epi_length > self.endo_length):
            raise ValueError(
                "shape: the epicardium must enclose the endocardium "
                f"(epi {self.epi_radius}x{self.epi_length} mm, endo {self.endo_radius}x{self.endo_length} mm)"
            )
        if self.base_height >= self.endo_length:
            raise ValueError(
                f"shape.base_height: must be below endo_length ({self.endo_length} mm), got {self.base_height}"
            )

    @property
    def cavity_volume_ml(self) -> float:
        """Analytic cavity volume (endocardium closed by the base plane), ml."""
        return spheroid_cap_volume(self.endo_radius, self.endo_radius, self.endo_length, self.base_height) / 1000.0

    @property
    def myocardial_volume_ml(self) -> float:
        """Analytic wall volume, ml."""
        epi = spheroid_cap_volume(self.epi_radius, self.epi_radius, self.epi_length, self.base_height)
        return epi / 1000.0 - self.cavity_volume_ml

    def base_radius(self, wall: str) -> float:
        a, c = (self.endo_radius, self.endo_length) if wall == "endo" else (self.epi_radius, self.epi_length)
        return float(a * np.sqrt(1.0 - (self.base_height / c) ** 2))


@dataclass(frozen=True)
class AnatomicalFrame:
    """An LV frame in mm: of a template (its own coordinates) or of labels (world).

    Attributes
    ----------
    base_centre : (3,) ndarray
    long_axis : (3,) ndarray
        Unit vector, apex to base.
    septal : (3,) ndarray
        Unit vector towards the septum (the right ventricle).
    apex : (3,) ndarray or None
        Where the template's apex is (templates).
    radius : float or None
        Mean myocardium distance from the long axis (labels).
    axial_range : (float, float) or None
        Extent of the myocardium along the axis, relative to ``base_centre`` (labels).
    notes : tuple of str
        How the frame was found (labels).
    """

    base_centre: np.ndarray
    long_axis: np.ndarray
    septal: np.ndarray
    apex: np.ndarray | None = None
    radius: float | None = None
    axial_range: tuple | None = None
    notes: tuple = field(default_factory=tuple)


@dataclass(frozen=True)
class Template:
    """A template mesh with optional regions, local frames and anatomical frame.

    Attributes
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray
        Outward-oriented faces.
    vertex_regions, face_regions : (n,), (m,) int ndarray or None
        ``REGION_ENDO``, ``REGION_EPI`` or ``REGION_BASE``. Vertices on the two base
        circles belong to their wall (endo/epi); faces are unambiguous.
    frames : (n, 3, 3) float ndarray or None
        ``frames[v, 0]`` longitudinal (apex to base), ``frames[v, 1]`` circumferential
        (counter-clockwise about the long axis), ``frames[v, 2]`` radial (transmural,
        away from the cavity).
    anatomy : AnatomicalFrame or None
    shape : LVShape or None
        The analytic shape of a procedural template.
    recipe : dict or None
        How a procedural template was made (``lv_template``'s arguments), so a fit's outputs
        can rebuild it exactly: :func:`template_from_recipe`.
    """

    V: np.ndarray
    F: np.ndarray
    vertex_regions: np.ndarray | None = None
    face_regions: np.ndarray | None = None
    frames: np.ndarray | None = None
    anatomy: AnatomicalFrame | None = None
    shape: LVShape | None = None
    name: str = "lv"
    notes: tuple = field(default_factory=tuple)
    recipe: dict | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.V.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.F.shape[0])

    def good_angle_ratio(self) -> float:
        return good_angle_ratio(self.V, self.F)


# --- profile curve --------------------------------------------------------------------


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


def _segments(shape: LVShape) -> list[_Segment]:
    h = shape.base_height
    _, re, ze, se = _meridian(shape.epi_radius, shape.epi_length, h)
    _, ri, zi, si = _meridian(shape.endo_radius, shape.endo_length, h)
    R_epi, R_endo = re[-1], ri[-1]
    rr = np.linspace(R_epi, R_endo, 201)
    rim = _Segment(rr, np.zeros_like(rr), np.abs(rr - R_epi), REGION_BASE, False)
    return [_Segment(re, ze, se, REGION_EPI, False), rim, _Segment(ri, zi, si, REGION_ENDO, True)]


# --- rings and stitching ----------------------------------------------------------------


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


def _build(shape: LVShape, h: float):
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


def lv_template(n_faces: int = 4000, shape: LVShape | None = None) -> Template:
    """The canonical LV myocardium template with about ``n_faces`` triangles.

    Parameters
    ----------
    n_faces : int
        Requested face count, in ``[MIN_FACES, MAX_FACES]``; the result is within a few
        percent of it (rings hold whole numbers of vertices).
    shape : LVShape, optional
        Dimensions in mm (default: typical adult end-diastole).

    Returns
    -------
    Template

    Examples
    --------
    >>> t = lv_template(2000)
    >>> t.good_angle_ratio() >= 0.95
    True
    """
    n_faces = as_int_in_range(n_faces, "n_faces", MIN_FACES, MAX_FACES)
    shape = shape or LVShape()
    segs = _segments(shape)
    area = 0.0
    for seg in segs:
        t = np.linspace(0, seg.length, 2001)
        r, *_ = seg.at(t)
        area += float(np.trapezoid(2 * np.pi * r, t))
    h = np.sqrt(4 * area / (np.sqrt(3) * n_faces))
    best = None
    for _ in range(6):
        built = _build(shape, h)
        m = built[1].shape[0]
        if best is None or abs(m - n_faces) < abs(best[1].shape[0] - n_faces):
            best = built
        if abs(m - n_faces) <= 0.01 * n_faces:
            break
        h *= np.sqrt(m / n_faces)
    V, F, vreg, freg, tang, phi = best
    V, F, notes = oriented_closed_mesh(V, F, "lv_template")
    if notes:  # the construction orients outward by design
        raise RuntimeError("lv_template: construction produced inward faces: " + "; ".join(notes))
    ez = np.array([0.0, 0.0, 1.0])
    anatomy = AnatomicalFrame(
        apex=np.array([0.0, 0.0, -(shape.base_height + shape.epi_length)]),
        base_centre=np.zeros(3),
        long_axis=ez,
        septal=np.array([1.0, 0.0, 0.0]),
    )
    return Template(
        V=V,
        F=F,
        vertex_regions=vreg.astype(np.int64),
        face_regions=freg.astype(np.int64),
        frames=_frames(V, tang, vreg, phi),
        anatomy=anatomy,
        shape=shape,
        name=f"lv-{F.shape[0]}",
        recipe={"generator": "lv_template", "n_faces": n_faces, **asdict(shape)},
    )


def template_from_recipe(recipe: dict) -> Template:
    """The template a :attr:`Template.recipe` describes (``ValueError`` for an unknown one)."""
    recipe = dict(recipe)
    if recipe.pop("generator", None) != "lv_template":
        raise ValueError(f"recipe: unknown template generator in {recipe!r}; expected 'lv_template'")
    n_faces = int(recipe.pop("n_faces"))
    return lv_template(n_faces, LVShape(**{k: float(v) for k, v in recipe.items()}))


def load_template(path) -> Template:
    """Read and validate a user template mesh (OBJ, PLY, OFF or STL).

    The mesh must have finite coordinates, triangles only, indices in range, no
    degenerate or duplicate faces, no unreferenced vertices, and be closed, manifold and
    consistently oriented. A fully inward-oriented mesh is flipped (``Template.notes``
    says so); anything else is refused with a ``ValueError`` naming the problem.
    Per-vertex ``region`` values stored in a PLY file are kept.
    """
    from ..io.meshes import read_mesh

    mesh = read_mesh(path)
    name = os.path.basename(os.fspath(path))
    V, F, notes = oriented_closed_mesh(mesh.V, mesh.F, name)
    vreg = mesh.vertex_attributes.get("region")
    if vreg is not None:
        vreg = np.asarray(np.round(vreg), dtype=np.int64)
        bad = set(np.unique(vreg).tolist()) - set(REGION_NAMES)
        if bad:
            raise ValueError(f"{name}: vertex property 'region' has values {sorted(bad)}; expected 0, 1 or 2")
    return Template(V=V, F=F, vertex_regions=vreg, name=os.path.splitext(name)[0], notes=tuple(notes))


@dataclass(frozen=True)
class CavityPre:
    """What the closed cavity of a template is made of (built once by :func:`cavity_precompute`).

    Attributes
    ----------
    endo : (k,) int ndarray
        Template vertex indices of the endocardium; the cavity mesh's vertices ``0..k-1``.
    loop : (b,) int ndarray
        The endocardial basal ring, as indices into ``endo``.
    faces : (mc, 3) int ndarray
        Outward-oriented cavity faces on ``endo`` plus the cap centre (index ``k``).
    """

    endo: np.ndarray
    loop: np.ndarray
    faces: np.ndarray

    def vertices(self, V) -> np.ndarray:
        """``(k + 1, 3)`` cavity vertices of a mesh with the template's connectivity."""
        E = V[self.endo]
        return np.vstack([E, E[self.loop].mean(axis=0)])

    def vertices_vjp(self, G, n: int) -> np.ndarray:
        """``(n, 3)`` cotangent on the mesh vertices of a cotangent ``G`` on :meth:`vertices`."""
        out = np.zeros((n, 3))
        out[self.endo] += G[:-1]
        out[self.endo[self.loop]] += G[-1] / self.loop.size  # the cap centre is the mean of the ring
        return out


def cavity_precompute(template: Template) -> CavityPre:
    """The endocardial map, basal ring and cap of a template's cavity (validated once)."""
    return closed_region_precompute(template, REGION_ENDO, flip=True)


def closed_region_precompute(template: Template, region: int, flip: bool = False) -> CavityPre:
    """One region of a template (e.g. the epicardium) closed by a fan over its basal ring.

    ``flip``: reverse the region's faces (the endocardium faces the myocardium; its cavity
    faces out of the blood pool). The fan is oriented consistently with the region's faces.
    """
    import igl

    what = REGION_NAMES.get(region, f"region {region}")
    if template.face_regions is None:
        raise ValueError(f"template {template.name!r}: has no face regions; closing the {what} needs them")
    part = template.F[template.face_regions == region]
    used = np.unique(part)
    remap = np.full(template.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    Fe = remap[part][:, ::-1] if flip else remap[part]
    loop = np.asarray(igl.boundary_loop(np.ascontiguousarray(Fe)), dtype=np.int64) if part.size else np.zeros(0, int)
    if loop.size < 3:
        raise ValueError(f"template {template.name!r}: the {what} has no basal boundary loop")
    c = used.size
    fan = np.stack([loop, np.roll(loop, -1), np.full(loop.size, c)], axis=1)
    # orient the fan consistently with the region's faces: a boundary edge (a, b) of Fe must
    # appear as (b, a) in the cap
    edges = {(int(x), int(y)) for f in Fe for x, y in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    if (int(fan[0, 0]), int(fan[0, 1])) in edges:
        fan = fan[:, [1, 0, 2]]
    return CavityPre(endo=used, loop=loop, faces=np.vstack([Fe, fan]))


def cavity_mesh(template: Template, V=None, pre: CavityPre | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The closed LV cavity: endocardial faces, flipped to face out of the cavity, closed
    by a fan from the centroid of the endocardial basal ring (the mitral/aortic plane).

    Parameters
    ----------
    template : Template
        Must carry face regions (the procedural LV does).
    V : (n, 3) float ndarray, optional
        Deformed vertex positions with the template's connectivity (default: the template).
    pre : CavityPre, optional
        :func:`cavity_precompute` of the template, built here if not given.

    Returns
    -------
    Vc : (k + 1, 3) ndarray
        The endocardial vertices, then the cap centre.
    Fc : (mc, 3) int ndarray
        Outward-oriented faces; ``enclosed_volume(Vc, Fc)`` is the cavity volume.
    """
    pre = cavity_precompute(template) if pre is None else pre
    V = template.V if V is None else np.asarray(V, dtype=np.float64)
    if V.shape != template.V.shape:
        raise ValueError(f"V: expected shape {template.V.shape}, got {V.shape}")
    return pre.vertices(V), pre.faces
