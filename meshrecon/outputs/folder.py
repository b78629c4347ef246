"""Reading a fit folder back: the one owner of its format with :func:`meshrecon.outputs.fit.write_fit_outputs`.

A fit folder holds ``mesh.ply`` (the fitted mesh in world mm with the template's per-vertex ``region``;
a biventricular fit's holds both surfaces, the RV's with regions 3-5, :meth:`FitFolder.part`),
``report.json`` and ``params.npz`` (pose ``q, s, t``, GHD coefficients ``phi``, the rim's ``base_lift``,
``basis_id``, ``template``, ``faces``, ``model`` and the template's ``template_recipe``).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np

__all__ = ["FitFolder", "read_fit_folder", "PARAMS_FILE", "MESH_FILE"]

MESH_FILE, PARAMS_FILE = "mesh.ply", "params.npz"
#: The first RV region value (:data:`meshrecon.biv.template.REGION_RV_SEPTUM`): a biventricular fit's
#: ``mesh.ply`` holds the LV myocardium (regions 0-2) and the RV cavity (3-5).
RV_REGION_FIRST = 3


@dataclass
class FitFolder:
    """What a fit folder holds.

    Attributes
    ----------
    path : str
    V, F : ndarray
        The fitted mesh (world mm).
    regions : (n,) int ndarray or None
        The template's per-vertex region (0 endocardium, 1 epicardium, 2 base).
    params : dict or None
        The arrays of ``params.npz`` (None when the folder has none).
    """

    path: str
    V: np.ndarray
    F: np.ndarray
    regions: np.ndarray | None
    params: dict | None

    @property
    def pose(self):
        """``(q, s, t)`` of the fit's similarity, or None without ``params.npz``."""
        if self.params is None:
            return None
        return np.asarray(self.params["q"], float), float(self.params["s"]), np.asarray(self.params["t"], float)

    @property
    def is_biv(self) -> bool:
        """Whether the folder is a biventricular fit's (``mesh.ply`` holds the LV and the RV cavity)."""
        return self.regions is not None and bool(np.any(self.regions >= RV_REGION_FIRST))

    def part(self, which: str):
        """``(V, F, regions)`` of one surface of a biventricular fit: ``"lv"`` (the LV myocardium) or
        ``"rv"`` (the closed RV cavity); of a single-surface fit, ``"lv"`` is the whole mesh."""
        if which not in ("lv", "rv"):
            raise ValueError(f"which: expected 'lv' or 'rv', got {which!r}")
        if not self.is_biv:
            if which == "rv":
                raise ValueError(f"{self.path}: not a biventricular fit (no RV regions in {MESH_FILE}); fit with "
                                 "--template biv")
            return self.V, self.F, self.regions
        keep = (self.regions >= RV_REGION_FIRST) if which == "rv" else (self.regions < RV_REGION_FIRST)
        remap = np.full(self.V.shape[0], -1, np.int64)
        remap[keep] = np.arange(int(keep.sum()))
        F = remap[self.F[np.all(keep[self.F], axis=1)]]
        return self.V[keep], F, self.regions[keep]

    def template(self):
        """The (LV) template the fit used, rebuilt from its recipe (None if the folder records none)."""
        from ..lv.template import template_from_recipe

        recipe = str(self.params.get("template_recipe", "")) if self.params is not None else ""
        if not recipe:
            return None
        recipe = json.loads(recipe)
        return template_from_recipe(recipe["lv"] if "lv" in recipe else recipe)

    def rv_template(self):
        """The RV template of a biventricular fit (its vertices are kept in ``params.npz`` as ``rv_template_V``:
        contouring and remeshing make the RV's construction depend on library versions); None if absent."""
        from ..lv.template import Template

        if self.params is None or "rv_template_V" not in self.params or not self.is_biv:
            return None
        _, F, reg = self.part("rv")
        V = np.asarray(self.params["rv_template_V"], float)
        if V.shape != (reg.size, 3):
            raise ValueError(f"{self.path}: params.npz's rv_template_V has shape {V.shape}; the RV in {MESH_FILE} has "
                             f"{reg.size} vertices")
        return Template(V=V, F=F, vertex_regions=reg, name="rv")


def read_fit_folder(folder, need_regions: str | None = None) -> FitFolder:
    """Read a fit folder (the module notes).

    Parameters
    ----------
    folder : str or PathLike
    need_regions : str, optional
        What the caller needs the vertex regions for: without them, a ValueError saying so.

    Raises
    ------
    ValueError
        If ``mesh.ply`` is missing, has no regions when they are needed, or ``params.npz`` is unreadable.
    """
    from ..io.meshes import read_mesh

    folder = os.fspath(folder)
    path = os.path.join(folder, MESH_FILE)
    if not os.path.isfile(path):
        raise ValueError(f"{folder}: expected a fit folder ({MESH_FILE}, {PARAMS_FILE}), found no {MESH_FILE}")
    m = read_mesh(path)
    regions = m.vertex_attributes.get("region")
    if regions is None and need_regions:
        raise ValueError(f"{path}: has no vertex 'region' property; {need_regions} need a meshrecon fit")
    params = None
    ppath = os.path.join(folder, PARAMS_FILE)
    if os.path.exists(ppath):
        try:
            with np.load(ppath) as p:
                params = {k: p[k] for k in p.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"{ppath}: not a readable fit parameter file ({exc})") from exc
    return FitFolder(folder, m.V, m.F, None if regions is None else np.asarray(regions, np.int64), params)
