"""One precompute per template: everything a fit needs that does not depend on the unknowns.

In the spirit of gpytoolbox's ``*_precompute`` objects: built once per fit, validated once
at that boundary, then read by every block and term inside the optimisation loop, whose
kernels trust it and check nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..geometry.topology import mesh_report
from ..ghd.harmonics import HarmonicBasis, harmonic_basis
from ..ghd.laplacian import unweighted_laplacian
from ..lv.cavity import CavityPre, cavity_precompute
from ..lv.template import Template
from .terms import RimGuardPre, ThicknessPre, rim_guard_precompute, thickness_precompute

__all__ = ["TemplatePre", "template_precompute"]


@dataclass(frozen=True)
class TemplatePre:
    """What a fit reads of its template.

    Attributes
    ----------
    template : Template
    basis : HarmonicBasis
        The GHD basis (``n_modes`` modes).
    thickness : ThicknessPre or None
        Endocardial query vertices and epicardial faces (templates with regions).
    cavity : CavityPre or None
        Endocardial map, basal ring and cap of the cavity (templates with regions).
    laplacian : (n, n) sparse matrix
        The unweighted graph Laplacian (the vertex-wise model's regulariser).
    rim_guard : RimGuardPre or None
        The basal rim's guard pairs (templates with regions, a frame and a rim).
    """

    template: Template
    basis: HarmonicBasis
    thickness: ThicknessPre | None
    cavity: CavityPre | None
    laplacian: sp.csr_matrix
    rim_guard: RimGuardPre | None = None

    @property
    def F(self) -> np.ndarray:
        return self.template.F

    @property
    def n_vertices(self) -> int:
        return self.template.n_vertices


def template_precompute(template: Template, n_modes: int) -> TemplatePre:
    """Validate ``template`` once (closed, oriented faces) and build what the fit reads.

    Raises
    ------
    ValueError
        If the template is not a closed mesh: every occupancy model assumes one.
    """
    rep = mesh_report(template.V, template.F)
    if rep.n_boundary_edges:
        raise ValueError(f"template {template.name!r}: has {rep.n_boundary_edges} boundary edges (holes); "
                         "the occupancies need a closed surface")
    regions = template.face_regions is not None and template.vertex_regions is not None
    return TemplatePre(
        template=template,
        basis=harmonic_basis(template.V, template.F, n_modes=min(n_modes, template.n_vertices - 1)),
        thickness=thickness_precompute(template) if regions else None,
        cavity=cavity_precompute(template) if template.face_regions is not None else None,
        laplacian=unweighted_laplacian(template.F, template.n_vertices).tocsr(),
        rim_guard=rim_guard_precompute(template) if regions else None,
    )
