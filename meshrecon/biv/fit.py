"""Fit both ventricles: the LV myocardium as the LV-only fit does, then the RV cavity beside it.

1. **LV**: :func:`meshrecon.fitting.fit.fit_labels`'s stages, unchanged (the biventricular
   fit's LV is the LV-only fit of the same inputs and options).
2. **RV**: the RV cavity template (:func:`meshrecon.biv.template.rv_template`) starts where the
   LV's similarity puts it (both templates share one frame), then runs the same continuation of
   stages (a similarity stage, then more and more GHD modes with a sharper occupancy) on its own
   basis, with

       f_RV(x) = DiceLoss(occupancy(V_RV(x), P), RV labels) + w_s Separation(V_RV(x); LV outer surface)
                 + w_q AngleQuality(V_RV(x)) [+ mode prior]

   The sample points ``P`` are the RV label's, moved by the slice shifts the LV fit estimated
   (the same images, the same misregistration). The LV is held: the separation term keeps the
   RV endocardium outside the LV's closed outer surface (:mod:`meshrecon.biv.terms`).

The RV's free wall has no label in the usual segmentations (UK Biobank, ACDC, M&Ms); its
epicardium is the endocardium moved out by :data:`RV_WALL_MM` (a prior,
:func:`meshrecon.biv.surfaces.rv_epicardium`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..dvs.sampling import sample_labels
from ..ghd.harmonics import HarmonicBasis, harmonic_basis
from ..ghd.model import GHDParams, similarity
from ..fitting.align import initial_pose
from ..fitting.blocks import ModesBlock, PoseBlock
from ..fitting.objective import Objective
from ..fitting.stages import POSITIVE_FRACTION, dipole_spacing, occupancy_model, stage_budget
from ..fitting.terms import AngleQualityTerm, DataTerm, ModePriorTerm
from ..fitting.optimize import Constraint, minimize
from ..fitting.options import FTOL_REL, FitOptions, Stage
from ..fitting.result import FitResult
from .template import RV_MIN_FACES, BivTemplate, biv_template
from .surfaces import lv_outer_surface
from .terms import SEPARATION_WEIGHT, SeparationTerm
from .wall import RVWallBlock, WallBandConstraint, WallDataTerm, free_wall_weights, thickness_fields

__all__ = ["RV_WALL_MM", "RV_FACES", "RV_POINTS", "RV_QUALITY", "RV_MARGIN_MM", "RVFit", "BivResult", "fit_biv",
           "fit_rv", "rv_basis", "rv_samples", "fit_rv_wall", "wall_objective", "WallFit", "WALL_STAGES", "rv_faces_for",
           "rv_stage_objective"]

#: The RV free wall's thickness (mm) where no label shows it: the centre of the default band of
#: ``FitOptions.rv_wall_mm`` (3-4 mm, a typical adult's).
RV_WALL_MM = 3.5
#: The RV's stages sample this share of the LV stages' points (the RV's evaluations cost as much a
#: point as the LV's; the biventricular fit is to take at most twice the LV-only fit's time).
RV_POINTS = 0.5
#: The RV template's face count, as a share of the LV template's: half, about 3.5 mm edges on an
#: adult RV (its evaluations cost as much a face as the LV's).
RV_FACES = 0.5
#: The RV's stages may use this share of the LV stages' evaluation budgets.
RV_BUDGET = 0.6
#: The RV's triangle-quality weight, in multiples of the LV's (``FitOptions.quality_weight``).
RV_QUALITY = 6.0
#: Negatives of the RV label are sampled this far (mm) round its positives: the RV cavity has no
#: wall around it in the labels to stop it growing where nothing is sampled.
RV_MARGIN_MM = 40.0


@dataclass
class RVFit:
    """The fitted RV cavity: vertices in world mm, the template's faces, how it was obtained."""

    V: np.ndarray
    F: np.ndarray
    basis: HarmonicBasis
    params: GHDParams
    samples: object
    stages: list
    seconds: float
    wall: object = None


@dataclass
class WallFit:
    """The fitted RV free wall: the thickness field's unknowns, per-vertex thickness (mm), how it was obtained."""

    t0: float
    c: np.ndarray
    thickness: np.ndarray
    weights: np.ndarray
    band: tuple
    samples: object
    stages: list
    seconds: float
    constraint_values: dict


@dataclass
class BivResult:
    """A biventricular fit: the LV-only fit's result and the RV cavity beside it.

    Attributes
    ----------
    lv : FitResult
        The LV myocardium, exactly as :func:`~meshrecon.fitting.fit.fit_labels` fits it.
    rv : RVFit
        The closed RV endocardium (world mm).
    template : BivTemplate
    rv_label : int
    rv_wall_mm : float
        The RV free wall's thickness where no label shows it (the centre of ``FitOptions.rv_wall_mm``).
    rv_myo_label : int or None
        The RV myocardium's label, when the free wall was fitted (``rv.wall``).
    """

    lv: FitResult
    rv: RVFit
    template: BivTemplate
    rv_label: int
    rv_wall_mm: float = RV_WALL_MM
    warnings: list = field(default_factory=list)
    rv_myo_label: int | None = None

    @property
    def seconds(self) -> float:
        return self.lv.seconds + self.rv.seconds + (self.rv.wall.seconds if self.rv.wall is not None else 0.0)

    def rv_thickness(self):
        """The RV free wall's thickness (mm): the fitted field per RV vertex, or the prior (a number)."""
        return self.rv.wall.thickness if self.rv.wall is not None else self.rv_wall_mm


def rv_samples(volumes, lv: FitResult, rv_label: int, margin_mm: float = RV_MARGIN_MM):
    """The sample points of a label (the RV cavity's), moved by the slice shifts the LV fit ``lv``
    estimated (same images, same misregistration): each slice's points go to where its content really was."""
    s = sample_labels(volumes, rv_label, margin_mm=margin_mm, seed=lv.options.seed)
    shifts = lv.slice_shifts()
    if not shifts:
        return s
    shift = np.array([shifts.get((i, k), np.zeros(3)) for i, _, k in s.slices]).reshape(-1, 3)
    return replace(s, points=s.points - shift[s.slice_ids])


def rv_stage_objective(F, basis: HarmonicBasis, samples, options: FitOptions, stage: Stage, pose: PoseBlock,
                       modes: ModesBlock, outer, contact=None) -> Objective:
    """The RV's objective of one stage (module notes): data, separation from the LV, quality, prior."""
    spacing = None
    if options.occupancy != "sdf":  # the dipoles' spacing on the stage's starting mesh
        start = Objective(modes, pose, [])
        spacing = dipole_spacing(start.state(start.x0())["V"], F, options.occupancy)
    terms = [DataTerm(samples, occupancy_model(options.occupancy, stage.softness, spacing), F),
             SeparationTerm(outer[0], outer[1], SEPARATION_WEIGHT, idx=contact)]
    if modes.free and options.quality_weight > 0:
        terms.append(AngleQualityTerm(F, RV_QUALITY * options.quality_weight))
    if modes.free and options.shape_prior:
        terms.append(ModePriorTerm(options.shape_prior))
    return Objective(modes, pose, terms)


def _rv_problem(basis, samples, options, k: int, stage: Stage, pose: PoseBlock, phi):
    n = basis.n_modes if stage.modes < 0 else min(stage.modes, basis.n_modes)
    pose.free = stage.modes == 0 or bool(stage.pose)
    modes = ModesBlock(basis, phi, n, free=stage.modes != 0)
    sub = samples.subsample(max(1, int(round(RV_POINTS * stage.max_points))), options.seed + k,
                            positive_fraction=POSITIVE_FRACTION)
    return modes, sub


def _stage_record(st: Stage, samples, res, **extra) -> dict:
    """What an RV or wall stage did, for the report (``extra``: e.g. its modes, after its name)."""
    return {"name": st.name, **extra, "points": samples.n_points, "softness_mm": st.softness, "n_evals": res.nfev,
            "code": res.status, "converged": res.success, "seconds": round(res.seconds, 3),
            "loss_start": round(float(res.history[0]), 6) if res.history else None, "loss_end": round(float(res.fun), 6)}


def _centroid_offset(samples, V) -> np.ndarray:
    """How far (mm) the RV label's positive points' centroid is from the mesh's (the RV's start moves by it)."""
    pos = samples.labels > 0.5
    w = samples.weights[pos]
    return (samples.points[pos] * w[:, None]).sum(axis=0) / w.sum() - V.mean(axis=0)


def _start(template: BivTemplate, lv: FitResult, samples, basis):
    """The RV's cold start: the labels' anatomical frame, as the LV's (:func:`~meshrecon.fitting.align.initial_pose`),
    moved so that the cavity's centroid is the RV label's, undeformed."""
    q, s, t = initial_pose(template.lv, lv.frame)
    t = t + _centroid_offset(samples, similarity(template.rv.V, q, s, t))
    return GHDParams(np.zeros((basis.n_modes, 3)), q, s, t)


def rv_basis(template: BivTemplate, n_modes: int) -> HarmonicBasis:
    """The RV template's GHD basis (at most ``n_modes`` modes)."""
    return harmonic_basis(template.rv.V, template.rv.F, n_modes=min(int(n_modes), template.rv.n_vertices - 1))


def fit_rv(template: BivTemplate, lv: FitResult, samples, options: FitOptions, start: GHDParams | None = None,
           stages=None, basis: HarmonicBasis | None = None, before=None) -> RVFit:
    """Fit the RV cavity template to the RV samples beside the fitted (held) LV.

    Parameters
    ----------
    template : BivTemplate
    lv : FitResult
        The fitted LV (held).
    samples : SampleSet
        :func:`rv_samples`.
    options : FitOptions
        The LV fit's resolved options (modes, stages, weights).
    start : GHDParams, optional
        The RV's start (e.g. the previous frame's RV); default the cold start: the labels'
        anatomical frame, as the LV's (:func:`~meshrecon.fitting.align.initial_pose`), not the LV's
        final pose (the LV's labels hardly fix its turn about its own long axis), centred on the
        RV label.
    stages : sequence of Stage, optional
        Default ``options.stages``.
    basis : HarmonicBasis, optional
        :func:`rv_basis` (built here if not given).
    before : callable, optional
        ``before(k, stage, objective)`` sees every stage's objective at its start (the gradient checks).
    """
    t0 = time.perf_counter()
    rv = template.rv
    basis = rv_basis(template, options.modes) if basis is None else basis
    outer = lv_outer_surface(lv.template, lv.V)
    p = _start(template, lv, samples, basis) if start is None else start
    if np.shape(p.phi) != (basis.n_modes, 3):
        raise ValueError(f"start: expected RV coefficients of shape {(basis.n_modes, 3)}, got {np.shape(p.phi)}")
    pose = PoseBlock(p.q, p.s, p.t, lv.frame.radius or 30.0)
    phi = np.array(p.phi, float)
    records = []
    for k, st in enumerate(options.stages if stages is None else stages):
        modes, sub = _rv_problem(basis, samples, options, k, st, pose, phi)
        objective = rv_stage_objective(rv.F, basis, sub, options, st, pose, modes, outer, template.contact)
        if before is not None:
            before(k, st, objective)
        res = minimize(objective, objective.x0(), method="lbfgs",
                       maxeval=max(10, int(round(RV_BUDGET * stage_budget(options, st)))), ftol_rel=FTOL_REL,
                       progress=f"rv {st.name}" if options.progress else False)
        objective.update(res.x)
        phi = modes.phi
        records.append(_stage_record(st, sub, res, modes=basis.n_modes if st.modes < 0 else min(st.modes, basis.n_modes)))
    params = GHDParams(phi, pose.q.copy(), pose.s, pose.t.copy())  # the pose block keeps q normalised
    V = similarity(basis.V0 + basis.U @ phi, pose.q, pose.s, pose.t)
    return RVFit(V=V, F=rv.F, basis=basis, params=params, samples=samples, stages=records,
                 seconds=time.perf_counter() - t0)


def rv_faces_for(lv_faces: int) -> int:
    """The RV template's default face count beside an LV template of ``lv_faces`` (:data:`RV_FACES`)."""
    return max(RV_MIN_FACES, int(round(RV_FACES * lv_faces)))


def fit_biv(volumes, options: FitOptions, rv_faces: int | None = None, lv=None) -> BivResult:
    """Fit both ventricles to label volumes with an LV myocardium, LV cavity and RV cavity label.

    Parameters
    ----------
    volumes : LabelVolume or sequence of LabelVolume
    options : FitOptions
        ``options.rv`` is the RV cavity's label value (required); ``template`` is ``"biv"`` (or
        ``"lv"``); the LV part runs with these options as the LV-only fit would, on the canonical LV.
    rv_faces : int, optional
        The RV template's face count (default: :func:`rv_faces_for` the LV template's).
    lv : FitResult, optional
        The LV-only fit of these volumes with these options (``fit_labels(volumes, options)``,
        ``template="lv"``), when it exists already: the RV is fitted around it instead of
        fitting the LV again (the biventricular fit's LV is that fit exactly).

    Returns
    -------
    BivResult
    """
    from ..fitting.fit import fit_labels
    from ..io.volumes import LabelVolume

    volumes = [volumes] if isinstance(volumes, LabelVolume) else list(volumes)
    if options.rv is None:
        raise ValueError("rv: the biventricular fit needs the RV cavity's label value (--rv V, FitOptions.rv); "
                         "got none")
    if options.model != "ghd":
        raise ValueError(f"model: the biventricular fit is a GHD fit; got {options.model!r}")
    if options.template not in ("lv", "biv"):
        raise ValueError(f"template: the biventricular fit uses the canonical LV beside its RV ('biv'); got "
                         f"{options.template!r}")
    if lv is None:
        lv = fit_labels(volumes, replace(options, template="lv"))
    else:
        _check_lv_fit(lv, volumes, replace(options, template="lv"))
    template = biv_template(rv_faces=rv_faces or rv_faces_for(lv.template.n_faces), lv=lv.template)
    rv = fit_rv(template, lv, rv_samples(volumes, lv, options.rv), lv.options)
    if options.rv_myo is not None:
        rv.wall = fit_rv_wall(template, rv, rv_samples(volumes, lv, options.rv_myo, options.margin_mm), options)
    return BivResult(lv=lv, rv=rv, template=template, rv_label=int(options.rv), warnings=list(lv.warnings),
                     rv_wall_mm=float(np.mean(options.rv_wall_mm)),
                     rv_myo_label=None if options.rv_myo is None else int(options.rv_myo))


def _check_lv_fit(lv, volumes, options: FitOptions) -> None:
    """Refuse an ``lv`` that is not an LV-only fit with ``options`` of as many inputs as ``volumes``."""
    from ..fitting.result import FitResult

    if not isinstance(lv, FitResult):
        raise TypeError(f"lv: expected the LV-only fit (a FitResult from fit_labels), got {type(lv).__name__}")
    # the fit records what it chose where these options leave the choice to it (None), and the sampling
    # seed a lost-plane refit kept
    diff = sorted(f.name for f in fields(options) if f.name != "seed" and getattr(options, f.name) is not None
                  and getattr(lv.options, f.name) != getattr(options, f.name))
    if diff:
        raise ValueError(f"lv: that fit was made with other options than these ({', '.join(diff)} differ); "
                         "fit the LV with the same options, or pass no lv")
    if len(lv.inputs) != len(volumes):
        raise ValueError(f"lv: that fit read {len(lv.inputs)} input(s), these are {len(volumes)}")


#: The free wall's stages (with an RV myocardium label): its soft Dice at a band of 1 mm, then 0.4 mm.
WALL_STAGES = (Stage("rv-wall", -1, 1.0, 6000, 40), Stage("rv-wall-fine", -1, 0.4, 10000, 40))


def wall_objective(template: BivTemplate, rv: RVFit, samples, options: FitOptions, stage: Stage, wall):
    """The free wall's objective of one stage and its band constraints: the RV endocardium held, the
    thickness field free (:mod:`meshrecon.biv.wall`)."""
    p = rv.params
    modes = ModesBlock(rv.basis, p.phi, 0, free=False)
    pose = PoseBlock(p.q, p.s, p.t, 1.0, free=False)
    data = WallDataTerm(samples, occupancy_model("sdf", stage.softness), template.rv.F)
    objective = Objective.of_blocks([modes, pose, wall], [data])
    idx = np.flatnonzero(wall.w > 0.5)
    lo, hi = (float(v) for v in options.rv_wall_mm)
    cons = [WallBandConstraint(wall, idx, lo, upper=False), WallBandConstraint(wall, idx, hi, upper=True)]
    return objective, [Constraint(objective.constraint(c), c.name, tol=1e-4) for c in cons]


def fit_rv_wall(template: BivTemplate, rv: RVFit, samples, options: FitOptions, before=None) -> WallFit:
    """Fit the RV free wall's thickness field to the RV myocardium's samples (MMA, the band constraints).

    ``before(k, stage, objective, constraints)``, if given, sees every stage's problem at its start.
    """
    t0 = time.perf_counter()
    lo, hi = (float(v) for v in options.rv_wall_mm)
    weights = free_wall_weights(template.rv.F, template.rv.vertex_regions)
    wall = RVWallBlock(template.rv.F, weights, thickness_fields(rv.basis), 0.5 * (lo + hi))
    records, values = [], {}
    for k, st in enumerate(WALL_STAGES):
        sub = samples.subsample(st.max_points, options.seed + 100 + k, positive_fraction=POSITIVE_FRACTION)
        objective, cons = wall_objective(template, rv, sub, options, st, wall)
        if before is not None:
            before(k, st, objective, cons)
        res = minimize(objective, objective.x0(), method="mma", maxeval=st.maxeval, ftol_rel=FTOL_REL, constraints=cons)
        objective.update(res.x)
        values = dict(res.constraint_values or {})
        records.append(_stage_record(st, sub, res))
    return WallFit(t0=wall.t0, c=wall.c.copy(), thickness=wall.thickness(), weights=weights, band=(lo, hi),
                   samples=samples, stages=records, seconds=time.perf_counter() - t0, constraint_values=values)
