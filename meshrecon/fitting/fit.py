"""Fit a template to label slices: alignment, then coarse-to-fine optimisation of parameter blocks.

The objective of every stage is a sum of terms on what the blocks produce
(:mod:`meshrecon.fitting.objective`, :mod:`meshrecon.fitting.terms`):

    f(x) = DiceLoss(occupancy(V(x), P(x)), labels) + w_t Thickness(V(x)) + prior(x) [+ ...]

``V(x)`` is the GHD model (mode coefficients and a similarity, paper eqs. 1 and 2) or,
for the paper's "Coord" baseline, the vertex positions with a Laplacian regulariser;
``P(x)`` are the sample points, moved by per-slice in-plane shifts when breath-hold
misregistration is corrected (:mod:`meshrecon.fitting.shifts`).

The fit runs coarse to fine (:data:`~meshrecon.fitting.options.DEFAULT_STAGES`): a
similarity stage, then more and more modes with a sharper occupancy and more sample
points. Everything is deterministic for a given seed.

Each stage's problem (:func:`stage_problem`) sets which blocks are free and asks
:func:`meshrecon.fitting.stages.stage_objective` for its terms and constraints (the registry of
:mod:`meshrecon.fitting.terms`); the fit's state is the blocks by name (:class:`FitState`).

A fit whose mesh ends without reaching a whole input plane's wall (:mod:`meshrecon.fitting.lost_planes`)
is refitted with the next seeds of the point sampling, and the fit that loses the least wall is kept.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..dvs.sampling import sample_labels
from ..ghd.model import GHDParams, similarity
from ..lv.template import LVShape, Template, load_template, lv_template
from .align import anatomical_frame, initial_pose
from .base_plane import (BASE_PRIOR_SIGMA_MM, BASE_PRIOR_WEIGHT, RIM_PRIOR_WEIGHT, UNSEEN_RISE, TILT_RANGE_WARN_DEG, BasePlane,
                         base_plane, base_samples, on_base_plane, pixel_count)
from .base_rim import base_field, initial_lift, rim_vertices
from .capacity import Capacity, choose_capacity, choose_faces, is_dense
from .blocks import BaseBlock, ModesBlock, PoseBlock, VerticesBlock
from .inputs import check_inputs
from .objective import Objective
from .lost_planes import LOST_PLANE_RETRIES, describe_lost, lost_planes, missing_wall
from .optimize import minimize
from .options import FTOL_REL, FitOptions, Stage
from .plausibility import reader_warnings
from .precompute import template_precompute
from .result import FitResult
from .shifts import ShiftModel
from .stages import POSITIVE_FRACTION, occupancy_record, stage_budget, stage_objective
from .terms import BasePriorTerm, RimHeightTerm

__all__ = ["fit_labels", "FitSetup", "FitState", "StageProblem", "fit_setup", "initial_state", "stage_problem", "run_stages",
           "stage_record", "state_vertices", "fit_result"]


#: nlopt's code for a run stopped by its evaluation budget.
_MAXEVAL_REACHED = 5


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


class FitState(dict):
    """The blocks' current values by name, carried from stage to stage: ``"pose"`` and ``"modes"`` (GHD),
    ``"base"`` (the basal rim, where the template has one), ``"vertices"`` (the vertex-wise model's stages).

    A mapping, so that a fit with another block carries it the same way (the name is the block's).
    """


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
    state = FitState()
    if start is not None:
        phi = np.asarray(start.phi, float)
        if phi.shape != (basis.n_modes, 3):
            raise ValueError(f"start: expected GHD coefficients of shape {(basis.n_modes, 3)} for this template and "
                             f"mode count, got {phi.shape}")
        q, s, t = np.asarray(start.q, float), float(start.s), np.asarray(start.t, float)
    else:
        phi = np.zeros((basis.n_modes, 3))
        q, s, t = initial_pose(setup.template, setup.frame)
    state["pose"] = PoseBlock(q, s, t, setup.frame.radius)
    state["modes"] = ModesBlock(basis, phi.copy(), 0, free=False)
    if setup.base_field is not None:
        lift = initial_lift(setup.template, setup.base_plane) if start is None or start_lift is None else start_lift
        state["base"] = BaseBlock(setup.base_field, lift, free=False)
    return state


def stage_problem(setup: FitSetup, k: int, stage: Stage, state: FitState) -> StageProblem:
    """The problem of stage ``k`` from the current state: which blocks are free, the terms, the optimiser."""
    options, basis = setup.options, setup.pre.basis
    sub = setup.samples.subsample(stage.max_points, options.seed + k, positive_fraction=POSITIVE_FRACTION)
    shifts = setup.shift_model.for_stage(stage, sub) if setup.shift_model is not None else None
    pose, phi = state["pose"], state["modes"].phi
    if stage.modes == 0:
        pose.free = True
        shape = state["modes"] = ModesBlock(basis, phi, 0, free=False)
    elif options.model == "ghd":
        pose.free = bool(stage.pose)
        shape = state["modes"] = ModesBlock(basis, phi, basis.n_modes if stage.modes < 0 else min(stage.modes,
                                                                                                    basis.n_modes))
    else:
        start = state["vertices"].V if "vertices" in state else state_vertices(setup, state)
        shape = state["vertices"] = VerticesBlock(start)
    base = None
    if "base" in state and isinstance(shape, ModesBlock):
        # free where the labels image the base to a pixel (long-axis planes, dense volumes); a sparse
        # short-axis stack alone does not show the rim's tilt: the rim then keeps its start (free, the real
        # stacks alone gained up to 0.004 Dice, and the vertex quadrature's 5-slice phantom fit lost 0.005)
        base = state["base"] = BaseBlock(state["base"].B, state["base"].lift, free=setup.base_shown)
    objective, constraints, method = stage_objective(setup.pre, sub, options, stage, pose, shape, shifts, base,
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
        Where the mesh does not reach the wall of an input plane, the best of that fit and its refits
        with the next :data:`~meshrecon.fitting.lost_planes.LOST_PLANE_RETRIES` sampling seeds (a warm
        start is not refitted), with a warning.
    """
    t_start = time.perf_counter()
    result, lost, setup = _fit_once(volumes, options, start)
    if not lost:
        return result
    checked = setup.volumes
    tried = [(result, lost)]
    if start is None:
        for k in range(1, LOST_PLANE_RETRIES + 1):  # the same template precompute, other sample points
            tried.append(_fit_once(volumes, replace(options, seed=options.seed + k), None, setup.pre)[:2])
            if not tried[-1][1]:
                break
    best, best_lost = min(tried, key=lambda fit: missing_wall(fit[1]))
    message = f"planes lost: with sampling seed {options.seed} the mesh did not reach {describe_lost(lost, checked)}"
    if len(tried) > 1:
        seeds = ", ".join(str(r.options.seed) for r, _ in tried[1:])
        kept = f"which still misses {describe_lost(best_lost, checked)}" if best_lost else "which reaches every plane"
        message += f"; refitted with seed{'s' if len(tried) > 2 else ''} {seeds}: kept seed {best.options.seed}, {kept}"
    best.warnings.append(message)
    best.seconds = time.perf_counter() - t_start
    return best


def _fit_once(volumes, options: FitOptions, start, pre=None):
    """One fit: ``(result, lost planes, setup)``."""
    t_start = time.perf_counter()
    setup = fit_setup(volumes, options, pre=pre)
    state = initial_state(setup, start)
    stages = run_stages(setup, state, setup.options.stages)
    result = fit_result(setup, state, stages, time.perf_counter() - t_start)
    return result, lost_planes(result.V, result.F, setup.volumes, setup.options.myo), setup


def stage_record(setup: FitSetup, st: Stage, prob: StageProblem, res) -> dict:
    """What a stage did, for the report; a stage stopped by its budget also adds a warning."""
    options, n_modes = setup.options, setup.pre.basis.n_modes
    if res.status == _MAXEVAL_REACHED:
        setup.warnings.append(
            f"stage {st.name}: stopped at its budget of {stage_budget(options, st)} evaluations before converging (relative "
            f"change still above {FTOL_REL:g}); the fit may be improvable (report.json 'stages_at_budget')")
    return {
        "name": st.name, "modes": (n_modes if st.modes < 0 else st.modes) if options.model == "ghd" else "vertex",
        "points": prob.samples.n_points, "softness_mm": st.softness, **occupancy_record(prob.objective),
        "n_evals": res.nfev, "code": res.status,
        "message": res.message, "converged": res.success, "seconds": round(res.seconds, 3),
        "loss_start": round(float(res.history[0]), 6) if res.history else None, "loss_end": round(float(res.fun), 6),
        "history": [round(float(h), 7) for h in res.history],
        **({"shifted_slices": int(prob.shifts.block.index.size)} if prob.shifts is not None
           and prob.shifts.block.free else {}),
        **({"constraints": res.constraint_values} if res.constraint_values else {}),
    }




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
    if "vertices" in state:
        return state["vertices"].V
    basis, pose = setup.pre.basis, state["pose"]
    Y = basis.V0 + basis.U @ state["modes"].phi
    if "base" in state:
        Y = Y + np.tensordot(state["base"].lift, state["base"].B, axes=1)
    return similarity(Y, pose.q, pose.s, pose.t)


def fit_result(setup: FitSetup, state: FitState, stages: list, seconds: float) -> FitResult:
    """The :class:`FitResult` of ``state`` (the mesh in world mm, the stage records, the shifts)."""
    options, pose = setup.options, state["pose"]
    params = GHDParams(state["modes"].phi, pose.q, pose.s, pose.t)
    V = state_vertices(setup, state)
    shifts = (setup.shift_model.report(setup.samples, V, setup.template.F, closed="vertices" not in state)
              if setup.shift_model is not None else None)
    return FitResult(V=V, F=setup.template.F, template=setup.template, basis=setup.pre.basis, params=params,
                     frame=setup.frame, samples=setup.samples, stages=stages, options=options,
                     seconds=seconds, inputs=[v.path or v.name for v in setup.volumes],
                     warnings=setup.warnings, shifts=shifts,
                     base_lift=state["base"].lift.copy() if "base" in state else None, base_plane=setup.base_plane,
                     capacity=setup.capacity)
