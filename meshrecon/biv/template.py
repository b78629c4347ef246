"""A biventricular template: the LV myocardium and a right-ventricular cavity beside it.

The biventricular heart is a documented set of closed surfaces, as biv-me exports it:

* the **LV myocardium** (:func:`meshrecon.lv.template.lv_template`: endocardium, epicardium and
  basal rim, one closed genus-0 shell), whose endocardium closed by its basal cap is the LV
  cavity and whose epicardium closed by its cap is the LV's outer surface;
* the **RV cavity**, the closed RV endocardium (:func:`rv_template`): a crescent against the
  LV's septal side from the base plane down to near the LV's apex, with a flat
  basal face (the tricuspid and pulmonary openings closed by their plane, biv-me's valve caps).

The RV endocardium's septal part lies on the LV epicardium (the septum is the LV wall between
the two cavities); the fit keeps it outside the LV (:mod:`meshrecon.biv.terms`). Where no label
shows the RV free wall, its epicardium is the RV endocardium's free wall moved out by the RV
wall's thickness (:func:`meshrecon.biv.surfaces.rv_epicardium`).

Template coordinates are the LV template's (mm): long axis ``+z`` apex to base, base plane
``z = 0``, septum (towards the RV) ``+x``, and ``+y = z x x``, which is anterior in a heart
whose long axis points from apex to base and whose septal direction points to the RV.

The RV cavity is made as an implicit solid (an ellipsoid beyond the LV's epicardium, under the
base plane), smoothed, contoured (scikit-image's marching cubes) and remeshed isotropically
(gpytoolbox's ``remesh_botsch``): every triangle close to equilateral, GAR 1.0 at the sizes
supported.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from .._validate import as_int_in_range, as_positive_float
from ..geometry.remesh import isotropic_remesh
from ..geometry.topology import mesh_report, oriented_closed_mesh
from ..lv.template import REGION_BASE, REGION_ENDO, REGION_EPI, AnatomicalFrame, LVShape, Template, lv_template

__all__ = [
    "REGION_RV_SEPTUM",
    "REGION_RV_FREE",
    "REGION_RV_BASE",
    "REGION_RV_EPI",
    "BIV_REGION_NAMES",
    "RVShape",
    "BivTemplate",
    "rv_template",
    "biv_template",
    "rv_template_from_recipe",
    "RV_MIN_FACES",
    "CONTACT_MM",
    "RV_MAX_FACES",
]

REGION_RV_SEPTUM, REGION_RV_FREE, REGION_RV_BASE = 3, 4, 5
#: The RV's epicardium (on ``epi.ply`` only: the fitted surfaces are the LV myocardium and the RV cavity).
REGION_RV_EPI = 6
BIV_REGION_NAMES = {REGION_ENDO: "lv_endocardium", REGION_EPI: "lv_epicardium", REGION_BASE: "lv_base",
                    REGION_RV_SEPTUM: "rv_septum", REGION_RV_FREE: "rv_free_wall", REGION_RV_BASE: "rv_base",
                    REGION_RV_EPI: "rv_epicardium"}
RV_MIN_FACES, RV_MAX_FACES = 500, 8000
#: Voxel (mm) and smoothing (mm) of the implicit RV cavity before it is contoured.
_VOXEL_MM, _SMOOTH_MM = 2.0, 1.5
#: A vertex within this distance (mm) of the LV epicardium is septal.
_SEPTAL_MM = 3.0
#: RV vertices within this distance (mm) of the LV's epicardium in the template can meet the LV in a fit.
CONTACT_MM = 15.0


@dataclass(frozen=True)
class RVShape:
    """Dimensions (mm, LV template coordinates) of the canonical RV cavity.

    The cavity is the part of the ellipsoid centred at ``(centre_x, 0, centre_z)`` with
    semi-axes ``(radius_x, radius_y, length)`` that lies outside the LV epicardium (grown by
    ``septal_gap``) and under the base plane ``z = 0``. The defaults, beside the default
    :class:`~meshrecon.lv.template.LVShape`, give a cavity of about 165 ml reaching 85 mm below
    the base, 32 mm deep from the septum to the free wall at the equator and spanning about 130
    degrees of the LV's circumference there: the shape of the RV of the UK Biobank-style and
    biv-me examples at end-diastole seen in the LV's frame.
    """

    centre_x: float = 35.0
    centre_z: float = -8.0
    radius_x: float = 32.0
    radius_y: float = 40.0
    length: float = 80.0
    septal_gap: float = 1.0

    def __post_init__(self):
        for k in ("radius_x", "radius_y", "length", "septal_gap"):
            as_positive_float(getattr(self, k), f"rv_shape.{k}")


@dataclass(frozen=True)
class BivTemplate:
    """The LV myocardium template and the RV cavity template, in one frame.

    Attributes
    ----------
    lv : Template
        The LV myocardium (regions endocardium, epicardium, base).
    rv : Template
        The closed RV cavity (regions :data:`REGION_RV_SEPTUM`, :data:`REGION_RV_FREE`,
        :data:`REGION_RV_BASE`).
    insertions : (2,) int ndarray
        RV vertices at the anterior and inferior RV insertion points (where the free wall meets
        the septum, at the LV's equator).
    contact : (k,) int ndarray
        RV vertices within :data:`CONTACT_MM` of the LV's epicardium in the template: those
        that can meet the LV in a fit (the separation term reads them only).
    """

    lv: Template
    rv: Template
    insertions: np.ndarray
    contact: np.ndarray

    @property
    def n_faces(self) -> int:
        return self.lv.n_faces + self.rv.n_faces

    def mesh(self, V_lv=None, V_rv=None):
        """The two surfaces as one mesh (LV vertices first): ``V, F, vertex_regions``."""
        V_lv = self.lv.V if V_lv is None else np.asarray(V_lv, float)
        V_rv = self.rv.V if V_rv is None else np.asarray(V_rv, float)
        V = np.vstack([V_lv, V_rv])
        F = np.vstack([self.lv.F, self.rv.F + V_lv.shape[0]])
        return V, F, np.concatenate([self.lv.vertex_regions, self.rv.vertex_regions])

    def good_angle_ratio(self) -> float:
        from ..geometry.angles import good_angle_ratio

        V, F, _ = self.mesh()
        return good_angle_ratio(V, F)


def _lv_epi_excess(P, lv: LVShape, grow: float) -> np.ndarray:
    """Approximate signed distance (mm) of points outside the LV epicardial spheroid grown by ``grow``."""
    a, c = lv.epi_radius + grow, lv.epi_length + grow
    q = np.sqrt((P[..., 0] / a) ** 2 + (P[..., 1] / a) ** 2 + ((P[..., 2] + lv.base_height) / c) ** 2)
    return (q - 1.0) * min(a, c)


def _rv_solid(shape: RVShape, lv: LVShape):
    """The RV cavity on a voxel grid: ``(occupancy, origin)``."""
    h = _VOXEL_MM
    pad = 4 * _SMOOTH_MM + 2 * h
    lo = np.array([shape.centre_x - shape.radius_x, -shape.radius_y, shape.centre_z - shape.length]) - pad
    hi = np.array([shape.centre_x + shape.radius_x, shape.radius_y, 0.0]) + pad
    axes = [np.arange(lo[i], hi[i] + h, h) for i in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    outer = (((X - shape.centre_x) / shape.radius_x) ** 2 + (Y / shape.radius_y) ** 2
             + ((Z - shape.centre_z) / shape.length) ** 2)
    P = np.stack([X, Y, Z], axis=-1)
    occ = (outer < 1.0) & (_lv_epi_excess(P, lv, shape.septal_gap) > 0) & (Z < 0.0)
    return occ.astype(np.float64), lo


@lru_cache(maxsize=8)
def _rv_mesh(n_faces: int, shape: RVShape, lv: LVShape):
    from scipy.ndimage import gaussian_filter
    from skimage.measure import marching_cubes

    occ, origin = _rv_solid(shape, lv)
    if occ.sum() == 0:
        raise ValueError(f"rv_shape: the RV ellipsoid {shape} lies inside the LV epicardium; no cavity is left")
    smooth = gaussian_filter(occ, _SMOOTH_MM / _VOXEL_MM)
    V, F, _, _ = marching_cubes(smooth, 0.5, spacing=(_VOXEL_MM,) * 3)
    V = V + origin
    F = np.ascontiguousarray(F[:, ::-1], dtype=np.int32)  # outward
    area = 0.5 * float(np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum())
    edge = np.sqrt(4.0 * area / (np.sqrt(3.0) * n_faces))
    edge *= 1.1  # the remesher's edges come out about 10 % shorter than its target
    for _ in range(3):  # its face count follows the target edge: correct it up to twice
        V2, F2 = isotropic_remesh(V, F, edge, 10, name="rv_template")
        if abs(F2.shape[0] - n_faces) <= 0.03 * n_faces:
            break
        edge *= np.sqrt(F2.shape[0] / n_faces)
    return V2, F2


def _rv_regions(V, F, lv: LVShape):
    """Per-vertex and per-face regions of an RV cavity mesh in template coordinates."""
    from ..geometry.vertices import vertex_normals

    N = vertex_normals(V, F)
    base = (V[:, 2] > -3.0) & (N[:, 2] > 0.7)
    septal = (_lv_epi_excess(V, lv, 0.0) < _SEPTAL_MM) & ~base
    vreg = np.where(base, REGION_RV_BASE, np.where(septal, REGION_RV_SEPTUM, REGION_RV_FREE)).astype(np.int64)
    # a face takes its vertices' majority region (the free wall where all three differ)
    a, b, c = vreg[F].T
    freg = np.where((a == b) | (a == c), a, np.where(b == c, b, REGION_RV_FREE))
    return vreg, freg.astype(np.int64)


def _insertions(V, F, vreg, lv: LVShape) -> np.ndarray:
    """The RV vertices where septum meets free wall nearest the LV equator, at ``+y`` and ``-y``."""
    import igl

    A = igl.adjacency_matrix(np.ascontiguousarray(F, np.int64)).tocsr()
    septal = vreg == REGION_RV_SEPTUM
    free_nbr = (A @ (vreg == REGION_RV_FREE).astype(float)) > 0
    edge = np.flatnonzero(septal & free_nbr)
    z_eq = -lv.base_height
    out = []
    for sign in (1.0, -1.0):
        side = edge[np.sign(V[edge, 1]) == sign]
        if side.size == 0:
            raise RuntimeError("rv_template: the septum has no boundary with the free wall on one side")
        out.append(int(side[np.argmin(np.abs(V[side, 2] - z_eq))]))
    return np.array(out, dtype=np.int64)


def rv_template(n_faces: int = 2000, shape: RVShape | None = None, lv: LVShape | None = None) -> Template:
    """The canonical RV cavity (closed RV endocardium) with about ``n_faces`` triangles.

    Parameters
    ----------
    n_faces : int
        Requested face count, in ``[RV_MIN_FACES, RV_MAX_FACES]`` (the result is within 4 %).
    shape : RVShape, optional
    lv : LVShape, optional
        The LV it lies beside (default: the canonical LV).

    Returns
    -------
    Template
        Outward faces, vertex and face regions, the LV's anatomical frame, ``recipe``.
    """
    n_faces = as_int_in_range(n_faces, "n_faces", RV_MIN_FACES, RV_MAX_FACES)
    shape, lv = shape or RVShape(), lv or LVShape()
    V, F = _rv_mesh(n_faces, shape, lv)
    V, F, notes = oriented_closed_mesh(V.copy(), F.copy(), "rv_template")
    rep = mesh_report(V, F)
    if rep.genus != 0 or rep.n_components != 1:
        raise RuntimeError(f"rv_template: the RV cavity came out with genus {rep.genus} and {rep.n_components} "
                           f"components for {shape}; expected one genus-0 surface")
    vreg, freg = _rv_regions(V, F, lv)
    anatomy = AnatomicalFrame(base_centre=np.zeros(3), long_axis=np.array([0.0, 0.0, 1.0]),
                              septal=np.array([1.0, 0.0, 0.0]),
                              apex=np.array([0.0, 0.0, -(lv.base_height + lv.epi_length)]))
    return Template(V=V, F=F, vertex_regions=vreg, face_regions=freg, anatomy=anatomy, name=f"rv-{F.shape[0]}",
                    notes=tuple(notes),
                    recipe={"generator": "rv_template", "n_faces": n_faces, **asdict(shape),
                            **{f"lv_{k}": v for k, v in asdict(lv).items()}})


def rv_template_from_recipe(recipe: dict) -> Template:
    """The RV template a :attr:`Template.recipe` of :func:`rv_template` describes."""
    recipe = dict(recipe)
    if recipe.pop("generator", None) != "rv_template":
        raise ValueError(f"recipe: unknown template generator in {recipe!r}; expected 'rv_template'")
    n = int(recipe.pop("n_faces"))
    lv = LVShape(**{k[3:]: float(recipe.pop(k)) for k in list(recipe) if k.startswith("lv_")})
    return rv_template(n, RVShape(**{k: float(v) for k, v in recipe.items()}), lv)


def biv_template(lv_faces: int = 2000, rv_faces: int = 2000, lv_shape: LVShape | None = None,
                 rv_shape: RVShape | None = None, lv: Template | None = None) -> BivTemplate:
    """The canonical biventricular template: :func:`lv_template` and :func:`rv_template` beside it.

    ``lv``: an LV template already built (e.g. a fit's), of the shape ``lv_shape``.

    Examples
    --------
    >>> t = biv_template(2000, 2000)
    >>> t.good_angle_ratio() >= 0.95
    True
    """
    lv_shape = lv_shape or LVShape()
    lv = lv_template(lv_faces, lv_shape) if lv is None else lv
    rv = rv_template(rv_faces, rv_shape, lv_shape)
    contact = np.flatnonzero(_lv_epi_excess(rv.V, lv_shape, 0.0) < CONTACT_MM)
    return BivTemplate(lv=lv, rv=rv, insertions=_insertions(rv.V, rv.F, rv.vertex_regions, lv_shape), contact=contact)
