"""The joint refinement of a cycle: every frame's GHD coefficients and pose optimised together, the
frames' own objectives at the finest band plus temporal smoothness and the wall's volume held
(the terms: :mod:`meshrecon.cycle.joint`).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..fitting.fit import stage_problem, stage_record
from ..fitting.optimize import minimize
from ..fitting.options import FTOL_REL, Stage
from .joint import CycleIncompressibilityTerm, CycleObjective, CycleVolumeBand, TemporalSmoothnessTerm

__all__ = ["JOINT_STAGE", "JOINT_SMOOTHNESS", "peak", "JointProblem", "joint_problem", "refine_jointly"]


#: The joint refinement: all modes and the pose of every frame, from the frame-by-frame fits, at
#: the same band and points; ``maxeval`` is the budget of the one joint run (its points scale with
#: the fit's capacity like the stages').
JOINT_STAGE = Stage("joint", -1, 0.4, 14000, 8, pose=True)


#: Default weight of the temporal smoothness in the joint refinement.
JOINT_SMOOTHNESS = 3e-3


def peak(x) -> float:
    x = np.asarray(x, float)
    if not np.isfinite(x).any():
        return float("nan")
    return float(x[np.nanargmax(np.abs(x))])


class JointProblem:
    """The joint refinement of a cycle as :func:`refine_jointly` optimises it.

    Attributes
    ----------
    objective : CycleObjective
        Every frame's own objective at :data:`JOINT_STAGE` (shifts shared across frames),
        temporal smoothness and, unless the band holds it, the cycle's incompressibility.
    constraints : list
        The volume band's MMA constraints (empty: the penalty, or no band asked).
    problems, stages : list
        Each frame's stage problem and its (capacity-scaled) joint stage.
    volume_note : str
    """

    def __init__(self, objective, constraints, problems, stages, volume_note):
        self.objective, self.constraints = objective, constraints
        self.problems, self.stages, self.volume_note = problems, stages, volume_note


def joint_problem(fits, options, incompressibility, periodic, smoothness_weight, band_pct=None) -> JointProblem:
    """The joint problem of frame-by-frame ``fits`` (``[setup, state, stages, seconds]`` each)."""
    problems, joint_stages = [], []
    for setup, state, stages, _ in fits:
        # the frame's own objective at the joint stage's band and points (scaled like its stages), without
        # the hold to frame 0's volume (the cycle's incompressibility term below replaces it)
        own = replace(setup, options=replace(setup.options, myocardial_volume_ml=None))
        joint_stages.append(setup.capacity.scaled(JOINT_STAGE) if setup.capacity is not None else JOINT_STAGE)
        problems.append(stage_problem(own, len(stages), joint_stages[-1], state))
    F = fits[0][0].template.F
    couplings = [TemporalSmoothnessTerm(smoothness_weight, periodic)] if smoothness_weight > 0 else []
    # a breath-hold shifts all frames of a slice alike: one set of shifts for the whole cycle
    joint = CycleObjective([p.objective for p in problems], couplings, shared=("shifts",))
    constraints, volume = [], ""
    if incompressibility and band_pct is not None:
        band = CycleVolumeBand(joint, F, band_pct / 100.0).constraints()
        x0 = joint.x0()
        if all(c.fun(x0)[0] <= 0 for c in band):
            constraints, volume = band, f", myocardial volume within +-{band_pct:g} % of the cycle's mean (MMA)"
        else:
            volume = f"; the start is outside the +-{band_pct:g} % volume band, so the penalty holds it instead"
    if incompressibility and not constraints and options.incompressibility_weight > 0:
        joint.couplings.append(CycleIncompressibilityTerm(F, options.incompressibility_weight))
        volume += f", myocardial volume held to the cycle's mean (weight {options.incompressibility_weight:g})"
    return JointProblem(joint, constraints, problems, joint_stages, volume)


def refine_jointly(fits, options, incompressibility, periodic, smoothness_weight, band_pct=None) -> str:
    """Refine every frame of ``fits`` at once (:mod:`meshrecon.cycle.joint`); returns a note for the report."""
    jp = joint_problem(fits, options, incompressibility, periodic, smoothness_weight, band_pct)
    joint, constraints, problems, joint_stages, volume = (jp.objective, jp.constraints, jp.problems, jp.stages,
                                                          jp.volume_note)
    t0 = time.perf_counter()
    res = minimize(joint, joint.x0(), method="mma" if constraints else "lbfgs", maxeval=JOINT_STAGE.maxeval,
                   ftol_rel=FTOL_REL, constraints=constraints, progress="joint" if options.progress else False)
    joint.update(res.x)
    seconds = time.perf_counter() - t0
    coupled = joint.coupling_values(res.x)
    for fit, prob, stage in zip(fits, problems, joint_stages):
        setup = fit[0]
        if prob.shifts is not None:
            setup.shift_model.keep(prob.shifts)
        rec = stage_record(setup, stage, prob, res)
        rec.update(joint=True, frames=len(fits), coupling=coupled, seconds=round(seconds, 3))
        fit[2].append(rec)
        fit[3] += seconds / len(fits)
    return (f"joint refinement: {len(fits)} frames together at the {joint_stages[0].softness:g} mm band, "
            f"{res.nfev} evaluations, {'converged' if res.success else 'stopped at its budget'}; temporal "
            f"smoothness weight {smoothness_weight:g}{' (periodic)' if periodic else ''}" + volume
            + ("; slice shifts shared by all frames" if "shifts" in joint.shared else
               "; slice shifts per frame" if any(p.shifts is not None and p.shifts.block.free for p in problems) else ""))
