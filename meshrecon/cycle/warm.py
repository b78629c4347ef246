"""Warm starts of a cycle's frames: each later frame starts from its neighbours' solutions (the better of
the extrapolation and the last frame), and a frame that did not reach its labels is fitted again cold.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..fitting.fit import fit_setup, initial_state, run_stages, stage_problem
from ..fitting.options import Stage
from ..ghd.model import GHDParams

__all__ = ["WARM_STAGES", "PROBE_POINTS", "FAR_FRAME_LOSS_RATIO", "predicted_start", "candidate_starts", "warm_state",
           "reach_far_frame"]


#: The schedule of a warm-started frame: one stage at the finest band of the default continuation,
#: every mode and the similarity free (the heart's scale and position change from frame to frame:
#: with the pose held, the modes absorbed the radial contraction against their prior and the
#: cavity lagged by 1-2 % near end-systole), started from the last two frames' solutions
#: extrapolated. Measured on the 25-frame phantom (``bench_cycle.py``): 30 evaluations, largest
#: cavity error 2.5 % frame by frame; the previous three-stage schedule (pose, then 60 + 80
#: evaluations with the pose held) cost 4 times as much for 3.5 %. With the joint refinement
#: after it: 22 evaluations (and 8 joint ones) 2.4 %, 25 (10) 2.2 %, 30 (15) 2.2 %.
WARM_STAGES = (Stage("ghd-fine", -1, 0.4, 14000, 22, pose=True),)


#: Points on which the candidate starts of a warm frame are compared (:func:`warm_state`).
PROBE_POINTS = 4000


#: A warm-started frame whose loss ends above this multiple of the previous frame's final loss did not reach
#: its labels (its start was too far: frames far apart in the motion, e.g. a file with ED and ES only): it is
#: fitted again cold, the whole continuation from the template, and the better of the two kept. Neighbouring
#: frames of a cine end within 0.8-1.25 times each other's loss; a warm start a third of a cycle away
#: (ED to ES) ended at 2-3 times.
FAR_FRAME_LOSS_RATIO = 1.5


def predicted_start(history):
    """The start of the next frame: the last two frames' parameters extrapolated linearly (the motion
    of a cine sequence is smooth: this is closer than the last frame by the frame-to-frame change);
    the last frame's alone after the first frame."""
    p1, l1 = history[-1]
    if len(history) < 2:
        return p1, l1
    p0, l0 = history[-2]
    q0 = p0.q if float(p0.q @ p1.q) >= 0 else -p0.q  # the same rotation, the nearer sign
    q = 2.0 * p1.q - q0
    start = GHDParams(2.0 * p1.phi - p0.phi, q / np.linalg.norm(q), 2.0 * p1.s - p0.s, 2.0 * p1.t - p0.t)
    lift = None if l1 is None else (2.0 * l1 - l0 if l0 is not None else l1)
    return start, lift


def candidate_starts(history):
    """Candidate starts of the next frame: the linear extrapolation (:func:`predicted_start`) and, from the
    third frame on, the last frame itself."""
    out = [predicted_start(history)]
    if len(history) >= 2:
        out.append(history[-1])
    return out


def warm_state(setup, candidates):
    """The state of the candidate start whose first warm stage objective is lowest (one evaluation each,
    on :data:`PROBE_POINTS` of the stage's points).

    The extrapolation is the better start when frames are close in time; when they are far apart
    (e.g. 3 frames over a cycle) it overshoots: frame 2 of 3 started from it and, within its fixed
    warm budget, ended with its cavity 8 % small where the last frame's start gives 0.1-0.3 %
    """
    best = None
    probe = replace(setup.options.stages[0], max_points=PROBE_POINTS)  # the stage's objective on fewer points
    for start, lift in candidates:
        state = initial_state(setup, start, lift)
        prob = stage_problem(setup, 0, probe, state)
        value = float(prob.objective.evaluate(prob.objective.x0())[0])
        if best is None or value < best[0]:
            best = (value, initial_state(setup, start, lift))
    return best[1]


def reach_far_frame(setup, state, stages, previous, volumes, options, frame, previous_frame):
    """A warm frame that ended far above the previous frame's loss (:data:`FAR_FRAME_LOSS_RATIO`) is fitted
    again cold; the better of the two on the warm stage's objective is kept, with a warning."""
    ref, mine = previous[2][-1]["loss_end"], stages[-1]["loss_end"]
    if not (ref and mine > FAR_FRAME_LOSS_RATIO * ref):
        return setup, state, stages
    cold_setup = fit_setup(volumes, replace(options, modes=setup.options.modes), pre=setup.pre)  # one mode count
    cold_state = initial_state(cold_setup)
    cold_stages = run_stages(cold_setup, cold_state, cold_setup.options.stages)
    # both on the warm stage's objective (same points, band and incompressibility)
    lift = cold_state["base"].lift if "base" in cold_state else None
    pose = cold_state["pose"]
    params = GHDParams(cold_state["modes"].phi, pose.q, pose.s, pose.t)
    values = []
    for st in (state, initial_state(setup, params, lift)):
        prob = stage_problem(setup, 0, setup.options.stages[-1], st)
        values.append(float(prob.objective.evaluate(prob.objective.x0())[0]))
    why = (f"its warm start from frame {previous_frame} ended at {mine / ref:.1f} times that frame's "
           f"loss (frames far apart in the motion); fitted again from the template")
    if values[1] < values[0]:
        cold_setup.warnings.append(why + f": kept (objective {values[1]:.4f} against {values[0]:.4f} warm)")
        for rec in cold_stages:
            rec["cold_refit"] = True
        return cold_setup, cold_state, cold_stages
    setup.warnings.append(why + f": the warm fit kept (objective {values[0]:.4f} against {values[1]:.4f} cold)")
    return setup, state, stages
