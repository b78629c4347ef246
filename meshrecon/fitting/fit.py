"""Fit a template to label slices: alignment, then coarse-to-fine optimisation of parameter blocks.

The objective of every stage is a sum of terms on what the blocks produce
(:mod:`meshrecon.fitting.objective`):

    f(x) = DiceLoss(occupancy(V(x), P(x)), labels) + w_t Thickness(V(x)) + prior(x) [+ ...]

``V(x)`` is the GHD model (mode coefficients and a similarity, paper eqs. 1 and 2) or,
for the paper's "Coord" baseline, the vertex positions with a Laplacian regulariser;
``P(x)`` are the sample points, moved by per-slice in-plane shifts when breath-hold
misregistration is corrected (:mod:`meshrecon.fitting.shifts`).

The fit runs coarse to fine (:data:`~meshrecon.fitting.options.DEFAULT_STAGES`): a
similarity stage, then more and more modes with a sharper occupancy and more sample
points. Everything is deterministic for a given seed.

The paper's quadratures (``occupancy="vertex"`` or ``"face"``) follow the same stages with
their own schedule (:func:`occupancy_model`): their spatial resolution is the spacing of
their dipoles, not a band, so a stage's softness sets the sharpening ``beta`` only; the
kernel gets a core of a quarter of the dipole spacing (the exact sum next to a dipole swings
between 0 and 1 within a fraction of a millimetre, which stopped every stage's line searches
at its budget); the sums are the exact direct ones (the tree code's plan is rebuilt as the
mesh moves, and each rebuild shifts the sum by its approximation error, which failed line
searches near convergence: nlopt code -1 in two of five stages on the 5-slice phantom; at a
fit's sizes the tree is only 1.2-1.3x faster an evaluation); and each stage may use
``QUADRATURE_BUDGET`` times its evaluations, as their objectives are rougher than the signed
distance's.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..dvs.compiled import compiled_available
from ..dvs.occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature
from ..geometry import face_area_vectors
from ..dvs.sampling import sample_labels
from ..ghd.model import GHDParams, similarity
from ..lv.template import LVShape, Template, load_template, lv_template
from .align import anatomical_frame, initial_pose
from .base_plane import (BASE_PRIOR_SIGMA_MM, BASE_PRIOR_WEIGHT, RIM_PRIOR_WEIGHT, UNSEEN_RISE, TILT_RANGE_WARN_DEG, BasePlane, base_field,
                         base_plane, base_samples, initial_lift, on_base_plane, pixel_count, rim_vertices)
from .capacity import Capacity, choose_capacity, choose_faces, is_dense
from .blocks import BaseBlock, ModesBlock, PoseBlock, VerticesBlock
from .inputs import check_inputs
from .objective import (
    AngleQualityTerm,
    BasePriorTerm,
    RimHeightTerm,
    CavityBoundConstraint,
    CavityDataTerm,
    CavityVolumeTerm,
    DataTerm,
    IncompressibilityTerm,
    MinThicknessConstraint,
    ModePriorTerm,
    Objective,
    SmoothnessTerm,
    ThicknessTerm,
    cavity_labels,
)
from .optimize import Constraint, minimize
from .options import FTOL_REL, FitOptions, Stage
from .plausibility import reader_warnings
from .precompute import template_precompute
from .result import FitResult
from .shifts import ShiftModel

__all__ = ["fit_labels", "occupancy_model", "dipole_spacing", "stage_budget", "stage_objective", "FitSetup", "FitState", "StageProblem", "fit_setup",
           "initial_state", "stage_problem", "run_stages", "stage_record", "state_vertices", "fit_result"]


#: Share of positives in a fit's sample points (the soft Dice's weights make up for it).
POSITIVE_FRACTION = 0.5
#: nlopt's code for a run stopped by its evaluation budget.
_MAXEVAL_REACHED = 5


#: Sharpening of the quadratures: ``beta = max(BETA_MIN, BETA_MM / softness)`` (6, 6, 8, 16, 30
#: over the default stages). Below 6 the soft Dice of a sharpened quadrature barely moves (the
#: similarity stage at the former ``6 / softness`` = 1.5 ended at a loss of 0.499).
QUADRATURE_BETA_MIN = 6.0
QUADRATURE_BETA_MM = 12.0
#: Core radius of the quadratures' kernel, as a fraction of the dipole spacing (see :func:`dipole_spacing`).
CORE_FRACTION = 0.25
#: Evaluation budget of a quadrature stage, in multiples of the stage's ``maxeval``.
QUADRATURE_BUDGET = 4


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


def _same_template(template: Template, options: FitOptions) -> bool:
    """Whether ``template`` is the one ``options`` ask for (the canonical LV at that face count)."""
    return options.template == "lv" and template.recipe == {"generator": "lv_template", "n_faces": options.faces,
                                                            **asdict(LVShape())}


def _template(options: FitOptions) -> Template:
    if options.template == "biv":
        raise ValueError("template: 'biv' is the biventricular fit, two surfaces: meshrecon.biv.fit_biv (CLI: fit "
                         "--template biv); fit_labels fits one template surface ('lv' or a mesh file)")
    if options.template == "lv":
        return lv_template(options.faces)
    return load_template(options.template)


def stage_objective(pre, samples, options: FitOptions, stage: Stage, pose: PoseBlock, shape, shifts=None, base=None,
                    base_prior=None, rim_prior=None):
    """The objective (and MMA constraints) of one stage, from its blocks and the options.

    Returns
    -------
    objective : Objective
    constraints : list of Constraint
    method : str
        The optimiser for this stage (the similarity and the vertex-wise model have no
        constraints, so MMA runs L-BFGS there).
    """
    mma = options.optimizer == "mma"
    has_modes = isinstance(shape, ModesBlock) and shape.free
    spacing = None
    if options.occupancy != "sdf":  # the dipoles' spacing on the stage's starting mesh
        start = Objective(shape, pose if isinstance(shape, ModesBlock) else None, [], base=base)
        spacing = dipole_spacing(start.state(start.x0())["V"], pre.F, options.occupancy)
    terms = [DataTerm(samples, occupancy_model(options.occupancy, stage.softness, spacing), pre.F)]
    if has_modes and options.cavity is not None and options.cavity_weight > 0 and pre.cavity is not None:
        yc = cavity_labels(samples, options.cavity)
        if yc.any():
            terms.append(CavityDataTerm(samples, yc, occupancy_model(options.occupancy, stage.softness, spacing),
                                        pre.cavity, options.cavity_weight))
    cons = []
    thick = pre.thickness is not None and options.thickness_mm > 0
    bounds = options.cavity_volume_ml if pre.cavity is not None else None
    thick_penalty = thick and not mma
    bounds_penalty = bounds is not None and not mma
    if mma and has_modes:
        trial = Objective(shape, pose, [], base=base)
        x0 = trial.x0()
        if thick:
            c = MinThicknessConstraint(pre, options.thickness_mm)
            if trial.constraint(c)(x0)[0] <= 0:
                cons.append(c)
            else:  # MMA needs a feasible start: the penalty brings the wall there first
                thick_penalty = True
        if bounds is not None:
            cb = [CavityBoundConstraint(pre, float(bounds[0]), -1.0), CavityBoundConstraint(pre, float(bounds[1]), 1.0)]
            if all(trial.constraint(c)(x0)[0] <= 0 for c in cb):
                cons += cb
            else:  # infeasible start: the penalty brings it inside first
                bounds_penalty = True
    if thick_penalty:
        terms.append(ThicknessTerm(pre, options.thickness_mm, options.thickness_weight))
    if bounds_penalty:
        terms.append(CavityVolumeTerm(pre, tuple(bounds), options.volume_weight))
    if has_modes and options.myocardial_volume_ml is not None and options.incompressibility_weight > 0:
        terms.append(IncompressibilityTerm(pre, float(options.myocardial_volume_ml), options.incompressibility_weight))
    if has_modes and options.shape_prior:
        terms.append(ModePriorTerm(options.shape_prior))
    if has_modes and options.quality_weight > 0:
        terms.append(AngleQualityTerm(pre.F, options.quality_weight))
    if isinstance(shape, VerticesBlock):
        terms.append(SmoothnessTerm(pre, shape.V.copy(), options.smooth_weight))
    if shifts is not None:
        terms += shifts.terms()
    if base is not None and base.free and base_prior is not None:
        terms.append(base_prior)
    if rim_prior is not None and isinstance(shape, ModesBlock) and bounds is None:
        # a cavity band given says more about an unseen base's extent than the generic prior does
        terms.append(rim_prior)
    objective = Objective(shape, pose if isinstance(shape, ModesBlock) else None, terms,
                          shifts.block if shifts is not None else None, base=base)
    constraints = [Constraint(objective.constraint(c), c.name, tol=1e-4 if isinstance(c, MinThicknessConstraint)
                              else 1e-6) for c in cons]
    method = options.optimizer if (mma and has_modes) or not mma else "lbfgs"
    return objective, constraints, method


@dataclass
class FitSetup:
    """What a fit builds once from its inputs: validated volumes, samples, frame, template precompute.

    ``base_plane`` is the labels' base plane (None if they do not determine one), ``base_field``
    the rim block's fields, ``base_prior`` its prior about the plane, ``base_shown`` whether any
    input images the base to a pixel (then the rim's lift is an unknown of every GHD stage).
    ``options`` has its modes, point budget and stages resolved by ``capacity``
    (:func:`meshrecon.fitting.capacity.choose_capacity`).
    """

    options: FitOptions
    volumes: list
    template: Template
    samples: object
    frame: object
    pre: object
    warnings: list
    shift_model: ShiftModel | None
    base_plane: BasePlane | None = None
    base_field: np.ndarray | None = None
    base_prior: object = None
    base_shown: bool = False
    capacity: Capacity | None = None
    rim_prior: object = None


@dataclass
class FitState:
    """The blocks' current values, carried from stage to stage."""

    pose: PoseBlock
    modes: ModesBlock
    vertices: VerticesBlock | None = None
    base: BaseBlock | None = None


@dataclass
class StageProblem:
    """One stage's problem: exactly what the optimiser is handed."""

    objective: Objective
    constraints: list
    method: str
    samples: object
    shifts: object


def fit_setup(volumes, options: FitOptions, pre=None) -> FitSetup:
    """Validate the inputs and build everything that does not change during the fit.

    ``pre``: a template precompute to reuse (e.g. every frame of a cine sequence shares its
    template and modes); used only if it is of this fit's template and mode count.
    """
    volumes = check_inputs(volumes, options)
    given = options
    options = replace(options, faces=choose_faces(options, any(is_dense(v) for v in volumes))[0])
    template = pre.template if pre is not None and _same_template(pre.template, options) else _template(options)
    full = sample_labels(volumes, options.myo, margin_mm=options.margin_mm, seed=options.seed)
    capacity = choose_capacity(volumes, given, full.n_positive)
    options = replace(options, modes=capacity.modes, max_points=capacity.max_points, stages=capacity.stages)
    samples = full.subsample(options.max_points, options.seed, positive_fraction=POSITIVE_FRACTION)
    frame = anatomical_frame(volumes, options.myo, options.cavity, options.rv)
    warnings = reader_warnings(volumes)
    plane = field = prior = rim_prior = None
    shown = False
    if options.base == "fit" and options.model == "ghd" and template.anatomy is not None:
        field = base_field(template)
        tops = base_samples(volumes, frame, options.myo)
        plane = base_plane(volumes, frame, options.myo, tops)
        shown = pixel_count(tops, volumes) > 0
        if plane is not None:
            frame = on_base_plane(frame, plane)
            rng = plane.tilt_range_deg
            if plane.unseen:
                warnings.append(f"base: the stack's last slice holds the wall all round, so the base lies somewhere "
                                f"above it; the basal rim is held {UNSEEN_RISE * plane.step_mm:.1f} mm above that "
                                "slice (a third of its step), square to the long axis: a long-axis plane would show "
                                "it (report.json 'base')")
            elif not shown and rng is not None and rng[1] - rng[0] > TILT_RANGE_WARN_DEG:
                warnings.append(f"base: the inputs do not determine the base plane's tilt (planes tilted "
                                f"{rng[0]:g}-{rng[1]:g} degrees to the long axis all fit them); the basal rim "
                                f"is held at the estimate of {plane.tilt_deg(frame.long_axis):.1f} degrees: a "
                                "long-axis plane would show it (report.json 'base')")
        prior = BasePriorTerm(initial_lift(template, plane), BASE_PRIOR_SIGMA_MM, BASE_PRIOR_WEIGHT)
        if plane is not None and plane.unseen:
            rim_prior = RimHeightTerm(rim_vertices(template), plane.centre, plane.normal,
                                      plane.step_mm / np.sqrt(12.0), RIM_PRIOR_WEIGHT)
    if pre is None or pre.template is not template or pre.basis.n_modes != min(options.modes, template.n_vertices - 1):
        pre = template_precompute(template, options.modes)
    if pre.basis.n_modes < options.modes:
        warnings.append(f"modes: {options.modes} requested, but the template ({template.n_vertices} vertices) "
                        f"supports {pre.basis.n_modes}; using {pre.basis.n_modes}")
    shift_notes = []  # why "auto" left the correction off, if it did
    shift_model = ShiftModel.build(volumes, samples, options, notes=shift_notes)
    warnings += shift_notes + (shift_model.notes if shift_model is not None else [])
    return FitSetup(options, volumes, template, samples, frame, pre, warnings, shift_model, plane, field, prior, shown,
                    capacity, rim_prior)


def initial_state(setup: FitSetup, start: GHDParams | None = None, start_lift=None) -> FitState:
    """The template on the labels' anatomical frame (:func:`meshrecon.fitting.align.initial_pose`), no
    deformation, the basal rim tilted to the labels' base plane; or, given ``start`` (e.g. the
    neighbouring frame's solution), that pose and deformation (and ``start_lift``, its rim's lift)."""
    basis = setup.pre.basis
    base = None
    if setup.base_field is not None:
        lift = initial_lift(setup.template, setup.base_plane) if start is None or start_lift is None else start_lift
        base = BaseBlock(setup.base_field, lift, free=False)
    if start is not None:
        phi = np.asarray(start.phi, float)
        if phi.shape != (basis.n_modes, 3):
            raise ValueError(f"start: expected GHD coefficients of shape {(basis.n_modes, 3)} for this template and "
                             f"mode count, got {phi.shape}")
        return FitState(PoseBlock(np.asarray(start.q, float), float(start.s), np.asarray(start.t, float),
                                  setup.frame.radius), ModesBlock(basis, phi.copy(), 0, free=False), base=base)
    q, s, t = initial_pose(setup.template, setup.frame)
    return FitState(PoseBlock(q, s, t, setup.frame.radius), ModesBlock(basis, np.zeros((basis.n_modes, 3)), 0, free=False),
                    base=base)


def stage_problem(setup: FitSetup, k: int, stage: Stage, state: FitState) -> StageProblem:
    """The problem of stage ``k`` from the current state: which blocks are free, the terms, the optimiser."""
    options, basis = setup.options, setup.pre.basis
    sub = setup.samples.subsample(stage.max_points, options.seed + k, positive_fraction=POSITIVE_FRACTION)
    shifts = setup.shift_model.for_stage(stage, sub) if setup.shift_model is not None else None
    if stage.modes == 0:
        state.pose.free = True
        state.modes = ModesBlock(basis, state.modes.phi, 0, free=False)
        shape = state.modes
    elif options.model == "ghd":
        state.pose.free = bool(stage.pose)
        state.modes = ModesBlock(basis, state.modes.phi, basis.n_modes if stage.modes < 0 else min(stage.modes,
                                                                                                   basis.n_modes))
        shape = state.modes
    else:
        start = state.vertices.V if state.vertices is not None else state_vertices(setup, state)
        shape = state.vertices = VerticesBlock(start)
    base = None
    if state.base is not None and isinstance(shape, ModesBlock):
        # free where the labels image the base to a pixel (long-axis planes, dense volumes); a sparse
        # short-axis stack alone does not show the rim's tilt: the rim then keeps its start (free, the real
        # stacks alone gained up to 0.004 Dice, and the vertex quadrature's 5-slice phantom fit lost 0.005)
        base = state.base = BaseBlock(state.base.B, state.base.lift, free=setup.base_shown)
    objective, constraints, method = stage_objective(setup.pre, sub, options, stage, state.pose, shape, shifts, base,
                                                     setup.base_prior, setup.rim_prior)
    return StageProblem(objective, constraints, method, sub, shifts)


def fit_labels(volumes, options: FitOptions, start: GHDParams | None = None) -> FitResult:
    """Fit the template to label volumes; see the module notes for the method.

    Parameters
    ----------
    volumes : LabelVolume or sequence of LabelVolume
        Inputs in one world frame (e.g. a short-axis stack and long-axis slices).
    options : FitOptions
    start : GHDParams, optional
        Start from these parameters (same template and mode count) instead of the
        template on the labels' anatomical frame: a warm start, e.g. from the previous
        frame of a cine sequence.

    Returns
    -------
    FitResult
    """
    t_start = time.perf_counter()
    setup = fit_setup(volumes, options)
    state = initial_state(setup, start)
    stages = run_stages(setup, state, setup.options.stages)
    return fit_result(setup, state, stages, time.perf_counter() - t_start)


def stage_record(setup: FitSetup, st: Stage, prob: StageProblem, res) -> dict:
    """What a stage did, for the report; a stage stopped by its budget also adds a warning."""
    options, n_modes = setup.options, setup.pre.basis.n_modes
    if res.status == _MAXEVAL_REACHED:
        setup.warnings.append(
            f"stage {st.name}: stopped at its budget of {stage_budget(options, st)} evaluations before converging (relative "
            f"change still above {FTOL_REL:g}); the fit may be improvable (report.json 'stages_at_budget')")
    return {
        "name": st.name, "modes": (n_modes if st.modes < 0 else st.modes) if options.model == "ghd" else "vertex",
        "points": prob.samples.n_points, "softness_mm": st.softness, **_occupancy_record(prob.objective),
        "n_evals": res.nfev, "code": res.status,
        "message": res.message, "converged": res.success, "seconds": round(res.seconds, 3),
        "loss_start": round(float(res.history[0]), 6) if res.history else None, "loss_end": round(float(res.fun), 6),
        "history": [round(float(h), 7) for h in res.history],
        **({"shifted_slices": int(prob.shifts.block.index.size)} if prob.shifts is not None
           and prob.shifts.block.free else {}),
        **({"constraints": res.constraint_values} if res.constraint_values else {}),
    }


def _occupancy_record(objective) -> dict:
    """A quadrature stage's sharpening and core (the signed distance's band is its softness)."""
    occ = next((t.occupancy for t in objective.terms if isinstance(t, DataTerm)), None)
    if not isinstance(occ, SoftOccupancy):
        return {}
    return {"beta": round(float(occ.beta), 4), "core_mm": round(float(occ.model.core), 4)}


def run_stages(setup: FitSetup, state: FitState, stage_list, before=None) -> list:
    """Run the continuation ``stage_list`` from ``state`` (updated in place); one record per stage.

    ``before``, if given, is called as ``before(k, stage, problem)`` with each stage's problem at
    the state the stage starts from, before it is optimised (the gradient checks use it).
    """
    options = setup.options
    stages = []
    for k, st in enumerate(stage_list):
        prob = stage_problem(setup, k, st, state)
        if before is not None:
            before(k, st, prob)
        res = minimize(prob.objective, prob.objective.x0(), method=prob.method, maxeval=stage_budget(options, st),
                       ftol_rel=FTOL_REL,
                       constraints=prob.constraints, progress=st.name if options.progress else False)
        prob.objective.update(res.x)
        if prob.shifts is not None:
            setup.shift_model.keep(prob.shifts)
        stages.append(stage_record(setup, st, prob, res))
    return stages


def state_vertices(setup: FitSetup, state: FitState) -> np.ndarray:
    """World vertices of ``state``: ``pose(base(modes))``, or the free vertices."""
    if state.vertices is not None:
        return state.vertices.V
    basis = setup.pre.basis
    Y = basis.V0 + basis.U @ state.modes.phi
    if state.base is not None:
        Y = Y + np.tensordot(state.base.lift, state.base.B, axes=1)
    return similarity(Y, state.pose.q, state.pose.s, state.pose.t)


def fit_result(setup: FitSetup, state: FitState, stages: list, seconds: float) -> FitResult:
    """The :class:`FitResult` of ``state`` (the mesh in world mm, the stage records, the shifts)."""
    options = setup.options
    params = GHDParams(state.modes.phi, state.pose.q, state.pose.s, state.pose.t)
    V = state_vertices(setup, state)
    shifts = (setup.shift_model.report(setup.samples, V, setup.template.F, closed=state.vertices is None)
              if setup.shift_model is not None else None)
    return FitResult(V=V, F=setup.template.F, template=setup.template, basis=setup.pre.basis, params=params,
                     frame=setup.frame, samples=setup.samples, stages=stages, options=options,
                     seconds=seconds, inputs=[v.path or v.name for v in setup.volumes],
                     warnings=setup.warnings, shifts=shifts,
                     base_lift=state.base.lift.copy() if state.base is not None else None, base_plane=setup.base_plane,
                     capacity=setup.capacity)
