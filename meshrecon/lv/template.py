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
from .procedural import _build, _frames, _segments
from .regions import REGION_BASE, REGION_ENDO, REGION_EPI, REGION_NAMES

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
    "spheroid_cap_volume",
    "template_from_recipe",
    "MIN_FACES",
    "MAX_FACES",
]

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


# --- rings and stitching ----------------------------------------------------------------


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


