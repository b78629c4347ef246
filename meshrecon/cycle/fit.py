"""Fitting a cardiac cycle: one template, every frame, each frame warm-started from its neighbour.

The first selected frame is fitted as a single frame is (:func:`meshrecon.fitting.fit_labels`,
the whole continuation from the template on the labels' anatomical frame). Every later
frame starts from the previous frame's pose and GHD coefficients and runs the short
:data:`WARM_STAGES` schedule: the pose with the shape held, then all modes at the two finest
occupancy bands. Every frame shares the template, its harmonic basis and the mode count,
so the meshes have one connectivity and vertex ``i`` is the same template point in every
frame. A frame whose mesh does not reach an input plane's wall (:mod:`meshrecon.fitting.lost_planes`)
is reported in its warnings, not refitted (a single frame's fit is).

With ``incompressibility`` (default) every later frame's fit also holds the myocardial
volume to the first frame's (the paper's weak incompressibility term for 4-D motion).

With ``joint`` (default) a last L-BFGS run refines every frame's GHD coefficients together
(:mod:`meshrecon.cycle.joint`): the frames' own objectives at the finest band, plus temporal
smoothness of the vertex trajectories (second differences; wrapped around with
``periodic``) and the myocardial volume of every frame held to the cycle's mean.

From the meshes: cavity and myocardial volume per frame; end-diastole (frame 0 when its
cavity is within :data:`ED_FIRST_FRAME_TOLERANCE` of the largest, as in R-wave-triggered
cine, else the largest) and end-systole (the smallest cavity), unless given; EDV, ESV,
SV, EF, and the global strains of :mod:`meshrecon.cycle.strain` relative to ED.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .._validate import as_positive_float
from ..fitting.fit import fit_result, fit_setup, initial_state, run_stages, state_vertices
from ..fitting.lost_planes import describe_lost, lost_planes
from ..fitting.options import FitOptions
from ..fitting.terms import cavity_volume
from ..geometry import enclosed_volume
from ..ghd.model import GHDParams
from .segments import segmental_analysis
from .strain import global_strains, wall_lengths
from .warm import FAR_FRAME_LOSS_RATIO, WARM_STAGES, reach_far_frame, candidate_starts, warm_state
from .refine import JOINT_SMOOTHNESS, JOINT_STAGE, peak, refine_jointly

__all__ = ["WARM_STAGES", "JOINT_STAGE", "JOINT_SMOOTHNESS", "ED_FIRST_FRAME_TOLERANCE", "FAR_FRAME_LOSS_RATIO",
           "CycleResult", "fit_cycle"]

#: ECG-gated cine starts at the R wave, so frame 0 is end-diastole unless another frame's fitted
#: cavity is larger by more than this fraction (the fits' volume noise is about 1-2 %; in a
#: full cycle the last frames come back to nearly the first one's volume).
ED_FIRST_FRAME_TOLERANCE = 0.02


@dataclass
class CycleResult:
    """The fitted sequence.

    Attributes
    ----------
    frames : list of int
        The input frame index of every fitted frame.
    results : list of FitResult
        One single-frame result per frame (same template and connectivity).
    ed, es : int
        Positions in ``frames`` of end-diastole and end-systole.
    time_step_ms : float or None
        Time between input frames, when the inputs say.
    """

    frames: list
    results: list
    ed: int
    es: int
    time_step_ms: float | None = None
    seconds: float = 0.0
    notes: list = field(default_factory=list)

    @property
    def F(self) -> np.ndarray:
        return self.results[0].F

    @property
    def vertices(self) -> np.ndarray:
        """``(T, n, 3)`` every frame's vertices (world mm)."""
        return np.stack([r.V for r in self.results])

    def volumes(self) -> dict:
        """``cavity_ml`` and ``myocardium_ml`` per frame, ``(T,)`` arrays."""
        t = self.results[0].template
        cav = np.array([cavity_volume(r.V, t)[0] / 1000.0 for r in self.results])
        myo = np.array([enclosed_volume(r.V, r.F) / 1000.0 for r in self.results])
        return {"cavity_ml": cav, "myocardium_ml": myo}

    def strains(self) -> dict:
        """GLS and GCS (%) per frame relative to ED (:func:`meshrecon.cycle.strain.global_strains`)."""
        t = self.results[0].template
        return global_strains([wall_lengths(r.V, t, r.params.q) for r in self.results], self.ed)

    def segments(self) -> dict:
        """AHA 17-segment analysis (:func:`meshrecon.cycle.segments.segmental_analysis`)."""
        return segmental_analysis(self.vertices, self.results[0].template, self.ed)

    def aha_rows(self) -> list:
        """The report's ``aha`` rows: every AHA segment's thickness, thickening and strain from ED to ES."""
        rows = []
        def r(x):
            return None if not np.isfinite(x) else round(float(x), 3)

        for seg in self.segments()["segments"]:
            rows.append({
                "segment": seg["segment"], "name": seg["name"],
                "thickness_ed_mm": r(seg["thickness_mm"][self.ed]), "thickness_es_mm": r(seg["thickness_mm"][self.es]),
                "thickening_pct": r(seg["radial_pct"][self.es]),
                **{f"{k}_es_pct": r(seg[f"{k}_pct"][self.es]) for k in ("circumferential", "longitudinal")},
                # peak: the value of largest magnitude over the frames, with its sign
                **{f"peak_{k}_pct": r(peak(seg[f"{k}_pct"])) for k in ("radial", "circumferential", "longitudinal")},
            })
        return rows


#: Over a cycle the myocardium keeps its volume within a few per cent, and the labelled voxels
#: of a short-axis stack within ~15 % (through-plane motion). A stack whose frames' counts
#: differ by more than this factor holds space on its time axis (or a broken frame).
FRAME_COUNT_RATIO = 0.5


def check_cycle_frames(views, frames, myo: int, ed=None, es=None) -> None:
    """Refuse, before any fit, frames that cannot make a cycle, naming the frame and the view.

    Every selected frame must show the myocardium in every view that shows it at all; the
    frames must not all be identical (no motion: the same file given twice), nor the ED and
    ES frames; and in a stack (three or more slices) the myocardium's voxel count must not
    swing by more than :data:`FRAME_COUNT_RATIO`, which is what a 4-D file with time on
    the third axis looks like.
    """
    for v in views:
        name = v[0].name
        counts = np.array([int(np.count_nonzero(v[f].labels == myo)) for f in frames])
        if not counts.any():
            continue  # a view that never shows the myocardium (an atrial long-axis plane)
        empty = [f for f, c in zip(frames, counts) if c == 0]
        if empty:
            raise ValueError(f"{name}: frame {empty[0]} has no myocardium (label {myo}) while its other frames do "
                             f"(an all-zero or unlabelled frame?); leave it out with --frames")
        if v[0].labels.ndim == 3 and min(v[0].shape) >= 3 and counts.min() < FRAME_COUNT_RATIO * counts.max():
            lo, hi = int(np.argmin(counts)), int(np.argmax(counts))
            raise ValueError(f"{name}: the myocardium has {counts[lo]} voxels in frame {frames[lo]} and {counts[hi]} in "
                             f"frame {frames[hi]}; over a cycle it keeps its volume. Is time the fourth axis of "
                             f"{name} (shape {v[0].shape} x {len(v)} frames)? A 4-D file is (x, y, z, t)")
    same = [all(np.array_equal(v[frames[0]].labels, v[f].labels) for v in views) for f in frames[1:]]
    if all(same):
        raise ValueError(f"INPUT: all {len(frames)} selected frames are identical: there is no motion to measure "
                         "(the same file given as every frame?)")
    if ed is not None and es is not None and all(np.array_equal(v[ed].labels, v[es].labels) for v in views):
        raise ValueError(f"ed and es: frames {ed} and {es} are identical in every view; there is no contraction "
                         "between them")


def fit_frames(views, options: FitOptions, frames, incompressibility: bool = True, progress=None):
    """The frame-by-frame fits of :func:`fit_cycle` (before any joint refinement).

    Returns
    -------
    fits : list
        ``[setup, state, stage records, seconds]`` per frame (what :func:`joint_problem` takes).
    warm : FitOptions
        The options of the later frames (:data:`WARM_STAGES`, the first frame's wall volume).
    """
    warm = replace(options, stages=WARM_STAGES)
    fits, starts, pre = [], None, None  # per frame: (setup, state, stage records, seconds)
    history = []  # every fitted frame's parameters and rim lift
    for k, f in enumerate(frames):
        t_frame = time.perf_counter()
        # one template precompute for all frames (same template, same modes)
        setup = fit_setup([v[f] for v in views], options if starts is None else warm, pre=pre)
        pre = setup.pre
        state = initial_state(setup) if starts is None else warm_state(setup, starts)
        stages = run_stages(setup, state, setup.options.stages)
        if starts is not None:
            setup, state, stages = reach_far_frame(setup, state, stages, fits[-1], [v[f] for v in views], options,
                                                    f, frames[k - 1])
        lost = lost_planes(state_vertices(setup, state), setup.template.F, setup.volumes, options.myo)
        if lost:  # a cycle's frames are not refitted (module notes of meshrecon.fitting.lost_planes)
            setup.warnings.append(f"planes lost: frame {f}: the mesh did not reach {describe_lost(lost, setup.volumes)}")
        fits.append([setup, state, stages, time.perf_counter() - t_frame])
        pose = state["pose"]
        history.append((GHDParams(state["modes"].phi.copy(), pose.q.copy(), pose.s, pose.t.copy()),
                        state["base"].lift.copy() if "base" in state else None))
        starts = candidate_starts(history)
        if k == 0:
            # every frame has the first frame's modes: the capacity rule counts the planes with
            # myocardium, which can drop at systole (the apical slices empty), and a warm start
            # carries the first frame's coefficients
            warm = replace(warm, modes=setup.options.modes)
        if k == 0 and incompressibility:
            warm = replace(warm, myocardial_volume_ml=enclosed_volume(state_vertices(setup, state), setup.template.F)
                           / 1000.0)
        if progress is not None:
            progress(k, len(frames), fit_result(setup, state, stages, fits[-1][3]))
    return fits, warm


def fit_cycle(views, options: FitOptions, frames=None, ed: int | None = None, es: int | None = None,
              time_step_ms: float | None = None, incompressibility: bool = True, joint: bool = True,
              periodic: bool = False, smoothness_weight: float = JOINT_SMOOTHNESS, volume_band_pct: float | None = None,
              progress=None) -> CycleResult:
    """Fit every selected frame of a cine study.

    Parameters
    ----------
    views : list of list of LabelVolume
        One list of frames per view (a short-axis stack, long-axis slices), all with the
        same number of frames (:func:`meshrecon.io.cine.read_cine_inputs`).
    options : FitOptions
        Options of the first frame's fit; the later frames use them with
        :data:`WARM_STAGES`.
    frames : list of int, optional
        Input frames to fit, in time order (default all).
    ed, es : int, optional
        Input frame indices of end-diastole and end-systole (default: the frames of largest
        and smallest fitted cavity volume).
    incompressibility : bool
        Hold every later frame's myocardial (wall) volume to the first frame's fitted one
        (:class:`~meshrecon.fitting.terms.IncompressibilityTerm`, weight
        ``options.incompressibility_weight``) in the frame-by-frame fits, and, in the joint
        refinement, every frame's to the cycle's mean: the myocardium is nearly
        incompressible.
    joint : bool
        After the frame-by-frame fits, refine all frames together at the finest band with
        temporal smoothness (:mod:`meshrecon.cycle.joint`, :data:`JOINT_STAGE`).
    periodic : bool
        The frames cover a whole cycle: the smoothness wraps from the last frame to the first.
    smoothness_weight : float
        Weight of the temporal smoothness (per mm^2 of mean squared second difference).
    volume_band_pct : float, optional
        With ``incompressibility``: hold every frame's myocardial volume within this many
        percent of the cycle's mean by MMA constraints in the joint refinement
        (:class:`~meshrecon.cycle.joint.CycleVolumeBand`) instead of the penalty. A start
        outside the band falls back to the penalty (noted in the report).
    progress : callable, optional
        Called as ``progress(k, n, result)`` after every frame (``result`` is the frame's
        frame-by-frame fit, before the joint refinement).
    """
    views = [list(v) for v in views]
    if not views or not views[0]:
        raise ValueError("views: expected at least one view with frames")
    n = len(views[0])
    if any(len(v) != n for v in views):
        raise ValueError("views: every view must have the same number of frames; found "
                         + ", ".join(str(len(v)) for v in views))
    frames = list(range(n)) if frames is None else [int(f) for f in frames]
    if len(frames) < 2:
        raise ValueError(f"frames: a cycle needs at least two frames, got {len(frames)}")
    if any(not 0 <= f < n for f in frames):
        raise ValueError(f"frames: indices must be in 0..{n - 1}, got {frames}")
    for name, v in (("ed", ed), ("es", es)):
        if v is not None and v not in frames:
            raise ValueError(f"{name}: frame {v} is not among the fitted frames {frames[0]}..{frames[-1]}")
    if ed is not None and es is not None:
        if ed == es:
            raise ValueError(f"ed and es: both are frame {ed}; end-diastole and end-systole are two different frames")
        if not periodic and frames.index(es) < frames.index(ed):
            raise ValueError(f"es: frame {es} comes before the end-diastole frame {ed}; in a cine that does not wrap "
                             "end-systole follows end-diastole (are the two swapped? if the frames cover a whole "
                             "cycle starting elsewhere, say periodic)")
    smoothness_weight = as_positive_float(smoothness_weight, "smoothness_weight", allow_zero=True)
    if volume_band_pct is not None:
        volume_band_pct = as_positive_float(volume_band_pct, "volume_band_pct")
        if volume_band_pct >= 50:
            raise ValueError(f"volume_band_pct: expected a band below 50 %, got {volume_band_pct}")
    if options.check:
        check_cycle_frames(views, frames, options.myo, ed, es)
    t0 = time.perf_counter()
    fits, warm = fit_frames(views, options, frames, incompressibility, progress)
    notes = []
    if joint:
        notes.append(refine_jointly(fits, options, incompressibility, periodic, smoothness_weight, volume_band_pct))
    results = [fit_result(*fit) for fit in fits]
    t = results[0].template
    cav = np.array([cavity_volume(r.V, t)[0] for r in results])
    if incompressibility:
        notes.append(f"incompressibility: every frame's myocardial volume held to frame {frames[0]}'s "
                     f"({warm.myocardial_volume_ml:.2f} ml; weight {options.incompressibility_weight:g})")
    if ed is not None:
        ed_i = frames.index(ed)
    elif frames[0] == 0 and cav[0] >= (1.0 - ED_FIRST_FRAME_TOLERANCE) * cav.max():
        ed_i = 0
        notes.append(f"end-diastole: frame 0 (cine is triggered on the R wave), its fitted cavity within "
                     f"{100 * ED_FIRST_FRAME_TOLERANCE:g} % of the largest")
    else:
        ed_i = int(np.argmax(cav))
        notes.append("end-diastole: the frame of largest fitted cavity volume")
    es_i = frames.index(es) if es is not None else int(np.argmin(cav))
    if es is None:
        notes.append("end-systole: the frame of smallest fitted cavity volume")
    if cav[ed_i] <= cav[es_i]:
        raise ValueError(f"ed and es: the fitted cavity is {cav[ed_i] / 1000:.1f} ml at the end-diastole frame "
                         f"{frames[ed_i]} and {cav[es_i] / 1000:.1f} ml at the end-systole frame {frames[es_i]}; "
                         "end-diastole holds the larger (are the two swapped, or the frames not of one cycle?)")
    return CycleResult(frames=frames, results=results, ed=ed_i, es=es_i, time_step_ms=time_step_ms,
                       seconds=time.perf_counter() - t0, notes=notes)
