"""One stage of a fit: its occupancy, its budget, its terms and constraints from the registry.

The paper's quadratures (``occupancy="vertex"`` or ``"face"``) follow the same stages as the signed
distance with their own schedule (:func:`occupancy_model`): their spatial resolution is the spacing of
their dipoles, not a band, so a stage's softness sets the sharpening ``beta`` only; the
kernel gets a core of a quarter of the dipole spacing (the exact sum next to a dipole swings
between 0 and 1 within a fraction of a millimetre, which stopped every stage's line searches
at its budget); the sums are the exact direct ones (the tree code's plan is rebuilt as the
mesh moves, and each rebuild shifts the sum by its approximation error, which failed line
searches near convergence: nlopt code -1 in two of five stages on the 5-slice phantom; at a
fit's sizes the tree is only 1.2-1.3x faster an evaluation); and each stage may use
``QUADRATURE_BUDGET`` times its evaluations, as their objectives are rougher than the signed
distance's.

Which terms a stage has is decided by :data:`meshrecon.fitting.terms.STAGE_TERMS`, each entry
reading the stage's :class:`StageContext`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..dvs.compiled import compiled_available
from ..dvs.occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature
from ..geometry import face_area_vectors
from .blocks import ModesBlock, VerticesBlock
from .objective import Objective
from .optimize import Constraint
from .options import FitOptions, Stage
from .terms import DataTerm, MinThicknessConstraint, stage_terms

__all__ = ["POSITIVE_FRACTION", "dipole_spacing", "occupancy_model", "stage_budget", "StageContext", "stage_objective"]


#: Sharpening of the quadratures: ``beta = max(BETA_MIN, BETA_MM / softness)`` (6, 6, 8, 16, 30
#: over the default stages). Below 6 the soft Dice of a sharpened quadrature barely moves (the
#: similarity stage at the former ``6 / softness`` = 1.5 ended at a loss of 0.499).
QUADRATURE_BETA_MIN = 6.0

QUADRATURE_BETA_MM = 12.0

#: Core radius of the quadratures' kernel, as a fraction of the dipole spacing (see :func:`dipole_spacing`).
CORE_FRACTION = 0.25

#: Evaluation budget of a quadrature stage, in multiples of the stage's ``maxeval``.
QUADRATURE_BUDGET = 4

#: Share of positives in a fit's sample points (the soft Dice's weights make up for it).
POSITIVE_FRACTION = 0.5


def dipole_spacing(V, F, kind: str) -> float:
    """Mean spacing (mm) of a quadrature's dipoles on the mesh: ``sqrt(area / count)``, with
    the vertices (``kind="vertex"``) or the faces (``"face"``) as the dipoles."""
    area = float(np.linalg.norm(face_area_vectors(V, F), axis=1).sum())
    return float(np.sqrt(area / (V.shape[0] if kind == "vertex" else F.shape[0])))


def occupancy_model(kind: str, softness: float, spacing: float | None = None):
    """The occupancy of a stage: signed distance with band ``softness`` mm, or a sharpened quadrature.

    Parameters
    ----------
    kind : {"sdf", "vertex", "face"}
    softness : float
        The stage's softness in mm: the signed distance's band; for a quadrature it sets the
        sharpening ``beta = max(QUADRATURE_BETA_MIN, QUADRATURE_BETA_MM / softness)``.
    spacing : float, optional
        A quadrature's dipole spacing in mm (:func:`dipole_spacing`): its kernel gets a core of
        ``CORE_FRACTION`` of it. None: no core (the paper's kernel).
    """
    if kind == "sdf":
        # the template and its fits are closed (pseudonormal sign); the band profile skips the points
        # that are saturated (see SignedDistance)
        return SignedDistance(tau=softness, sign="pseudonormal", profile="band")
    core = CORE_FRACTION * float(spacing) if spacing is not None else 0.0
    method = "compiled" if compiled_available() else "auto"  # exact sums: one smooth objective (module notes)
    model = (VertexQuadrature(method=method, core=core) if kind == "vertex"
             else FaceQuadrature(method=method, core=core))
    return SoftOccupancy(model, beta=max(QUADRATURE_BETA_MIN, QUADRATURE_BETA_MM / softness))


def stage_budget(options: FitOptions, stage: Stage) -> int:
    """Evaluations a stage may use: its ``maxeval``, times ``QUADRATURE_BUDGET`` for a quadrature."""
    return stage.maxeval * (QUADRATURE_BUDGET if options.occupancy != "sdf" else 1)


@dataclass
class StageContext:
    """What the registry's entries read to decide a stage's terms (:mod:`meshrecon.fitting.terms.registry`).

    Attributes
    ----------
    pre : TemplatePre
    samples : SampleSet
        The stage's sample points.
    options : FitOptions
    stage : Stage
    shape : ModesBlock or VerticesBlock
    pose : PoseBlock or None
        The similarity (GHD stages only).
    base : BaseBlock or None
    shifts : StageShifts or None
        The stage's slice shifts (:mod:`meshrecon.fitting.shifts`).
    base_prior, rim_prior : term or None
        The fit's priors about the basal rim (:mod:`meshrecon.fitting.base_plane`).
    """

    pre: object
    samples: object
    options: FitOptions
    stage: Stage
    shape: object
    pose: object = None
    base: object = None
    shifts: object = None
    base_prior: object = None
    rim_prior: object = None

    @property
    def is_ghd(self) -> bool:
        return isinstance(self.shape, ModesBlock)

    @property
    def has_modes(self) -> bool:
        """A GHD stage whose modes are unknowns (not the similarity stage)."""
        return self.is_ghd and self.shape.free

    @property
    def vertices(self):
        """The vertex-wise model's block, on its stages."""
        return self.shape if isinstance(self.shape, VerticesBlock) else None

    @property
    def mma(self) -> bool:
        return self.options.optimizer == "mma"

    @property
    def cavity_bounds(self):
        """``options.cavity_volume_ml`` where the template has a cavity, else None."""
        return self.options.cavity_volume_ml if self.pre.cavity is not None else None

    @cached_property
    def start(self) -> Objective:
        """The stage's blocks as they start, without terms: where a quadrature's dipole spacing and the
        constraints' feasibility are measured."""
        return Objective(self.shape, self.pose, [], base=self.base)

    @cached_property
    def spacing(self) -> float | None:
        """A quadrature's dipole spacing (mm) on the stage's starting mesh; None for the signed distance."""
        if self.options.occupancy == "sdf":
            return None
        return dipole_spacing(self.start.state(self.start.x0())["V"], self.pre.F, self.options.occupancy)

    def occupancy(self):
        """A new occupancy model of the stage (each data term gets its own)."""
        return occupancy_model(self.options.occupancy, self.stage.softness, self.spacing)

    def feasible(self, constraint) -> bool:
        """Whether ``constraint`` holds where the stage starts (MMA needs a feasible start)."""
        return bool(self.start.constraint(constraint)(self.start.x0())[0] <= 0)

    def bound(self, constraints, penalty) -> tuple[list, list]:
        """A bound's terms and constraints, one rule for every bound: with L-BFGS the ``penalty``; with MMA
        the ``constraints`` in a stage with free modes that starts inside them all, the ``penalty`` in one
        that does not (it brings the start inside first), and neither in the similarity's stage."""
        if not self.mma:
            return [penalty], []
        if not self.has_modes:
            return [], []
        if all(self.feasible(c) for c in constraints):
            return [], list(constraints)
        return [penalty], []


def stage_objective(pre, samples, options: FitOptions, stage: Stage, pose, shape, shifts=None, base=None,
                    base_prior=None, rim_prior=None):
    """The objective (and MMA constraints) of one stage, from its blocks, the options and the
    terms' registry (:data:`meshrecon.fitting.terms.STAGE_TERMS`).

    Returns
    -------
    objective : Objective
    constraints : list of Constraint
    method : str
        The optimiser for this stage (the similarity and the vertex-wise model have no
        constraints, so MMA runs L-BFGS there).
    """
    pose = pose if isinstance(shape, ModesBlock) else None
    ctx = StageContext(pre, samples, options, stage, shape, pose, base, shifts, base_prior, rim_prior)
    terms, cons = stage_terms(ctx)
    objective = Objective(shape, pose, terms, shifts.block if shifts is not None else None, base=base)
    constraints = [Constraint(objective.constraint(c), c.name, tol=1e-4 if isinstance(c, MinThicknessConstraint)
                              else 1e-6) for c in cons]
    method = options.optimizer if (ctx.mma and ctx.has_modes) or not ctx.mma else "lbfgs"
    return objective, constraints, method


def occupancy_record(objective) -> dict:
    """A quadrature stage's sharpening and core (the signed distance's band is its softness)."""
    occ = next((t.occupancy for t in objective.terms if isinstance(t, DataTerm)), None)
    if not isinstance(occ, SoftOccupancy):
        return {}
    return {"beta": round(float(occ.beta), 4), "core_mm": round(float(occ.model.core), 4)}
