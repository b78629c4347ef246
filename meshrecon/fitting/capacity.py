"""Capacity from the data: how many modes and sample points a fit uses, unless given.

A fixed 16 000 points and 49 modes serve a 5-slice stack and a 100-slice volume alike; the
latter has ten times the labelled voxels and detail the extra modes can follow. What the
phantoms measured (3-D Dice against the analytic truth at 1.5 mm, default options otherwise,
points drawn by strata as :mod:`meshrecon.dvs.sampling` does):

* dense stack (1.25 x 1.25 x 2 mm, 30 000 myocardial voxels): 16 000 points 0.984, twice the
  points 0.987, three times 0.989 (and fewer evaluations: 105 against 138); more modes
  neither help nor hurt much on the smooth phantom (49: 0.9887, 64: 0.9890, 81: 0.9887; against a
  1 mm truth 81 modes on 2 000 faces 0.9894, 121 on 4 000 0.9894, 169 on 4 000 0.9885, 225 on 4 000
  0.9874: past 121 they begin to follow the labels' voxel steps), while the real dense labels need them: the
  UK Biobank-style ED / ES volumes (``bench_real.py``) score 0.9726 / 0.9866 with 81 modes, 0.9767 (ED)
  with 121, 0.9784 / 0.9898 with 169, 0.9794 with 225 on 2 000 faces (its last stage at budget)
  and 0.9802 / 0.9903 with 225 on 4 000 faces (289: 0.9799), in about twice the time;
* 5 short-axis slices (2 600 myocardial pixels): more points hurt (twice: 0.974 against
  0.978: the positives are all used already and only negatives are added), half hurt too.

The rule (:func:`choose_capacity`):

* points: the default budget (``FitOptions.max_points`` 16 000 and every stage's) is scaled
  by ``clip(positives / POSITIVES_PER_SCALE, 1, MAX_POINT_SCALE)``: a fit of ``n`` labelled
  myocardial voxels uses about ``n`` positives in its last stage, up to three times the default;
* modes: :data:`DENSE_MODES` for a dense input (a volume of at least :data:`DENSE_MIN_SLICES`
  slices whose step is under twice its pixel), :data:`MANY_PLANES_MODES` for :data:`MANY_PLANES` or
  more sparse planes with myocardium (over all inputs: a 10 mm stack, a stack with long-axis planes;
  121 modes there lost 0.003 on the real 10 mm stack), :data:`SPARSE_MODES` otherwise (5-7 planes:
  more modes than the planes pin lost 0.01-0.03 Dice on the real stacks);
* faces (:func:`choose_faces`): :data:`DEFAULT_FACES` (2 000; 4 000 gave the same Dice on the
  dense phantom with the signed distance, 0.984, in 1.5 x the time, and on the real 10 mm stack
  0.962 either way), :data:`DENSE_FACES` for a dense volume (its 225 modes), and
  :data:`VERTEX_QUADRATURE_FACES` for the paper's vertex quadrature: its dipoles sit at the
  vertices, which lie off the flat faces by the sagitta of an edge (``h^2 kappa / 8``, about
  0.2 mm for 6 mm edges on a 25 mm radius) on both walls, so its occupancy's 0.5 level follows
  the vertices' smooth surface rather than the mesh; with 2 000 faces its fits stayed 0.007-0.011
  Dice below the signed distance's on the 5-slice phantom, with 4 000 faces (a quarter of
  the sagitta) above it. The face quadrature's dipoles lie on the faces and need no more.

Whatever was given explicitly (``faces``, ``modes``, ``max_points``) is kept. The choice and its reasons
are recorded in the report (``capacity``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..dvs.sampling import slice_axis, sparse_planes

__all__ = ["Capacity", "choose_capacity", "choose_faces", "is_dense", "DEFAULT_MAX_POINTS", "SPARSE_MODES",
           "MANY_PLANES_MODES", "DENSE_MODES", "DENSE_FACES", "POSITIVES_PER_SCALE", "MAX_POINT_SCALE", "DENSE_MIN_SLICES", "DEFAULT_FACES",
           "VERTEX_QUADRATURE_FACES", "MANY_PLANES", "myocardial_planes"]

#: The point budget of a fit before scaling (the stages' own budgets scale with it).
DEFAULT_MAX_POINTS = 16000
#: GHD modes of a fit of a few sparse planes, of many (:data:`MANY_PLANES`), and of a dense volume.
SPARSE_MODES, MANY_PLANES_MODES, DENSE_MODES = 49, 81, 225
#: Labelled myocardial voxels per unit of point scale, and the largest scale.
POSITIVES_PER_SCALE = 10000
MAX_POINT_SCALE = 3.0
#: Slices (with a step under twice the pixel) that make a volume dense.
DENSE_MIN_SLICES = 10
#: Sparse planes with myocardium (all inputs) from which a fit uses :data:`MANY_PLANES_MODES`: on the real
#: cases (``bench_real.py``) 81 modes gained 0.006-0.016 Dice with 8-11 planes (a 10 mm stack, 6
#: short-axis + 5 long-axis planes) and lost 0.01-0.03 with 5-6 (the data no longer pin the extra modes).
MANY_PLANES = 8
#: Faces of the canonical template, and with the vertex quadrature or a dense volume.
DEFAULT_FACES, VERTEX_QUADRATURE_FACES = 2000, 4000
DENSE_FACES = 4000


def choose_faces(options, dense: bool = False) -> tuple:
    """``(faces, reason)``: the canonical template's face count for ``options`` (see the module notes);
    ``dense``: an input is a dense volume (:func:`is_dense`)."""
    if options.faces is not None:
        return int(options.faces), "given"
    if options.occupancy == "vertex":
        return VERTEX_QUADRATURE_FACES, (f"{VERTEX_QUADRATURE_FACES}: the vertex quadrature (its dipoles at the "
                                         f"vertices, off the faces by an edge's sagitta; {DEFAULT_FACES} otherwise)")
    if dense:
        return DENSE_FACES, (f"{DENSE_FACES}: a dense volume (its {DENSE_MODES} modes need the vertices; "
                             f"{DEFAULT_FACES} otherwise)")
    return DEFAULT_FACES, (f"{DEFAULT_FACES}: the default ({VERTEX_QUADRATURE_FACES} with the vertex quadrature or a "
                           "dense volume)")


@dataclass(frozen=True)
class Capacity:
    """What a fit uses, and why.

    Attributes
    ----------
    modes : int
    max_points : int
        Points kept from the labels (the stages subsample these).
    point_scale : float
        Factor applied to the default budget and to every stage's points (1 when given).
    stages : tuple of Stage
        The continuation with its point counts scaled.
    dense : bool
        Whether an input is a dense volume.
    positives : int
        Labelled myocardial voxels (every input).
    reasons : dict
        ``"faces"``, ``"modes"``, ``"points"``: ``"given"`` or the rule that chose them.
    """

    modes: int
    max_points: int
    point_scale: float
    stages: tuple
    dense: bool
    positives: int
    reasons: dict

    def scaled(self, stage):
        """``stage`` with its points scaled like the fit's own stages (a later stage, e.g. a joint one)."""
        return _scaled(stage, self.point_scale)

    def report(self, faces: int) -> dict:
        return {"modes": self.modes, "max_points": self.max_points, "point_scale": round(self.point_scale, 3),
                "faces": int(faces), "dense_input": self.dense, "positives": self.positives,
                "stage_points": [s.max_points for s in self.stages], "reasons": dict(self.reasons)}


def _scaled(stage, scale: float):
    if stage.max_points is None or scale == 1.0:
        return stage
    return replace(stage, max_points=int(round(stage.max_points * scale)))


def myocardial_planes(volume, myo: int) -> int:
    """How many image planes of ``volume`` hold the label ``myo``."""
    ijk = volume.indices_of(myo)
    return int(np.unique(ijk[:, slice_axis(volume)]).size) if ijk.size else 0


def is_dense(volume) -> bool:
    """A volume of at least :data:`DENSE_MIN_SLICES` slices closer than a stack's (:func:`meshrecon.dvs.sampling.sparse_planes`)."""
    return volume.shape[slice_axis(volume)] >= DENSE_MIN_SLICES and not sparse_planes(volume)


def choose_capacity(volumes, options, positives: int) -> Capacity:
    """The modes, points and stages of a fit of ``volumes`` (see the module notes).

    Parameters
    ----------
    volumes : sequence of LabelVolume
    options : FitOptions
        ``faces`` / ``modes`` / ``max_points`` None: chosen here; given: kept.
    positives : int
        Labelled myocardial voxels over all inputs (the full sample set's positives).
    """
    dense = any(is_dense(v) for v in volumes)
    reasons = {"faces": choose_faces(options, dense)[1] if options.template == "lv" else "the template file's"}
    planes = sum(myocardial_planes(v, options.myo) for v in volumes)
    if options.modes is None:
        modes = DENSE_MODES if dense else MANY_PLANES_MODES if planes >= MANY_PLANES else SPARSE_MODES
        what = "a dense volume" if dense else f"{planes} image planes with myocardium"
        reasons["modes"] = (f"{modes}: {what} ({DENSE_MODES} for a volume of {DENSE_MIN_SLICES}+ slices under twice "
                            f"the pixel apart, {MANY_PLANES_MODES} for {MANY_PLANES}+ planes, {SPARSE_MODES} otherwise)")
    else:
        modes, reasons["modes"] = int(options.modes), "given"
    if options.max_points is None:
        scale = float(np.clip(positives / POSITIVES_PER_SCALE, 1.0, MAX_POINT_SCALE))
        max_points = int(round(DEFAULT_MAX_POINTS * scale))
        stages = tuple(_scaled(st, scale) for st in options.stages)
        reasons["points"] = (f"x{scale:.2f} the default: {positives} labelled myocardial voxels / {POSITIVES_PER_SCALE}, "
                             f"clipped to 1..{MAX_POINT_SCALE:g}")
    else:
        scale, max_points, stages = 1.0, int(options.max_points), tuple(options.stages)
        reasons["points"] = "given"
    return Capacity(modes, max_points, scale, stages, dense, int(positives), reasons)
