"""Options of a fit: label presets, the continuation's stages, :class:`FitOptions` and its schema.

Every field of :class:`FitOptions` is described once, here: its group (:data:`OPTION_GROUPS`),
its command-line flag and help, what argparse needs. The command line builds its flags from
that (:func:`meshrecon.cli.common.add_option_flags`), the batch manifest checks its ``options``
against it, and :func:`options_by_group` shows a fit's options in those groups.
"""

from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, field, fields

import numpy as np

from .._validate import as_choice, as_int_in_range, as_positive_float
from .base_plane import BASE_MODES
from .optimize import METHODS
from .plausibility import SPACING_RANGE_MM

__all__ = ["PRESETS", "OCCUPANCIES", "MODELS", "SHIFT_MODES", "FTOL_REL", "Stage", "DEFAULT_STAGES", "FitOptions",
           "OPTION_GROUPS", "options_dict", "option_fields", "options_by_group"]

#: Label conventions of public datasets: (myocardium, cavity, right ventricle).
PRESETS = {"acdc": (2, 3, 1), "ukbb": (2, 1, 3), "mmwhs": (205, 500, 600)}
OCCUPANCIES = ("sdf", "vertex", "face")
#: Deformation models: GHD modes plus a similarity, or free vertices (the Coord baseline).
MODELS = ("ghd", "coord")
#: Per-slice shift correction: ``auto`` (on for slice stacks with 3 or more slices of myocardium,
#: planes at least twice the pixel size apart), ``none``, ``inplane``.
SHIFT_MODES = ("auto", "none", "inplane")
#: Relative change of the objective at which a stage stops (a Dice change of 1e-6).
FTOL_REL = 1e-5


@dataclass(frozen=True)
class Stage:
    """One step of the continuation.

    Attributes
    ----------
    name : str
    modes : int
        GHD modes optimised (0: the similarity only).
    softness : float
        Occupancy band in mm (signed-distance ``tau``; quadratures use ``beta = 6 / softness``).
    max_points : int or None
        Sample points used (seeded subsample), None for all.
    maxeval : int
        Largest number of objective evaluations.
    pose : bool
        With modes: the similarity is an unknown too (default: held, as the paper's schedule
        does after its similarity stage); a warm-started frame of a cine sequence needs it
        free, its scale and position change from frame to frame.
    """

    name: str
    modes: int
    softness: float
    max_points: int | None
    maxeval: int
    pose: bool = False


#: The last stage may take 150 evaluations: on the realistic phantoms it needs 38-114 (the
#: 114 a short-axis stack alone whose base the stack cuts, still gaining 1e-6 an evaluation at 100).
DEFAULT_STAGES = (
    Stage("pose", 0, 4.0, 3000, 60),
    Stage("ghd-9", 9, 3.0, 4000, 50),
    Stage("ghd-25", 25, 1.5, 6000, 60),
    Stage("ghd-all", -1, 0.75, 10000, 80),
    Stage("ghd-fine", -1, 0.4, 14000, 150),
)


#: The groups of a fit's options, as the report, the command line and the batch manifest show them.
OPTION_GROUPS = {"labels": "label values", "template": "template and deformation", "terms": "terms of the objective",
                 "shifts": "slice-shift correction", "checks": "input checks", "run": "sampling and optimisation"}
_REQUIRED = MISSING


def _opt(default, group: str, flag: str | None, help: str, **cli):
    """A :class:`FitOptions` field described once: its group, its command-line flag (None: Python and the
    manifest only), its help, and what argparse needs beyond the default (``type``, ``choices``,
    ``metavar``, ``nargs``; ``inverse``: the flag turns the field off)."""
    return field(default=default, metadata={"group": group, "flag": flag, "help": help, **cli})


@dataclass(frozen=True)
class FitOptions:
    """Options of :func:`fit_labels` (all recorded in the report).

    ``faces``, ``modes`` and ``max_points`` None (the default): chosen from the inputs and the
    occupancy (:mod:`meshrecon.fitting.capacity`; the report's ``capacity`` says what and why).

    The biventricular fit (``template="biv"``, :func:`meshrecon.biv.fit_biv`) reads ``rv`` (the RV
    cavity's label), ``rv_myo`` (the RV myocardium's, when the labels have one: the free wall's
    thickness is then fitted) and ``rv_wall_mm`` (the plausible band of that thickness, mm; its
    centre is the thickness where no label shows the wall).
    """

    myo: int = _opt(_REQUIRED, "labels", None, "myocardium label value")
    cavity: int | None = _opt(None, "labels", None, "LV cavity label value (orientation and volumes)")
    rv: int | None = _opt(None, "labels", None, "right-ventricle (cavity) label value")
    rv_myo: int | None = _opt(None, "labels", "--rv-myo", "--template biv: the RV myocardium's label value, when the "
                              "labels show the RV free wall (its thickness is then fitted within --rv-wall)", type=int,
                              metavar="V")
    rv_wall_mm: tuple = _opt((3.0, 4.0), "template", "--rv-wall", "--template biv: the plausible band of the RV free "
                             "wall's thickness in mm, a constraint of its fit (MMA) with --rv-myo, its centre the "
                             "thickness without (default 3 4)", metavar=("LO", "HI"))
    template: str = _opt("lv", "template", "--template", "'lv' (canonical, default), 'biv' (the LV and the RV cavity: "
                         "needs the RV label, --rv or a --preset; writes mesh.ply, lv_endo.ply, rv_endo.ply, epi.ply) or "
                         "a mesh file (.ply .obj .off .stl)")
    faces: int | None = _opt(None, "template", "--faces", "face count of the canonical template (default: 2000, 4000 "
                             "for dense volumes or with --occupancy vertex)", type=int)
    modes: int | None = _opt(None, "template", "--modes", "GHD modes in the last stages (default: from the inputs, 49 "
                             "for planes, 225 for a dense volume)", type=int)
    model: str = _opt("ghd", "template", "--model", "deformation model (coord: vertex-wise baseline)", choices=MODELS)
    optimizer: str = _opt("lbfgs", "run", "--optimizer", "nlopt L-BFGS (default), nlopt MMA with real minimum-thickness "
                          "and cavity constraints, scipy L-BFGS-B", choices=METHODS)
    occupancy: str = _opt("sdf", "run", "--occupancy", "occupancy model of the data term (default sdf; vertex/face: "
                          "the paper's quadratures)", choices=OCCUPANCIES)
    seed: int = _opt(0, "run", "--seed", "seed of the point subsampling (default 0)")
    margin_mm: float = _opt(10.0, "run", "--margin", "negatives are sampled this far (mm) round the myocardium "
                            "(default 10)", metavar="MM")
    max_points: int | None = _opt(None, "run", "--points", "sample points kept from the labels (default: from the "
                                  "inputs, 16000 up to 48000 with the labelled voxels; the stages use fewer)", type=int,
                                  metavar="N")
    thickness_mm: float = _opt(4.0, "terms", "--thickness", "the wall's minimum thickness in mm (0: no thickness term; "
                               "default 4)", metavar="MM")
    thickness_weight: float = _opt(0.05, "terms", None, "weight of the minimum-thickness penalty")
    shape_prior: float = _opt(3e-4, "terms", None, "weight of the modes' Tikhonov prior (per mm^2 of RMS displacement)")
    quality_weight: float = _opt(1.0, "terms", None, "weight of the triangles' angle-quality penalty")
    cavity_weight: float = _opt(0.3, "terms", None, "weight of the cavity label's soft Dice (0: off; used where the "
                                "inputs have a cavity label)")
    rim_guard_weight: float = _opt(0.01, "terms", None, "weight of the basal rim's guard, per mm^2 of an endocardial "
                                   "vertex past a rim face (0: off)")
    cavity_volume_ml: tuple | None = _opt(None, "terms", "--cavity-volume", "bounds of the LV cavity's volume in ml: MMA "
                                          "constraints (--optimizer mma), a penalty otherwise", type=float,
                                          metavar=("LO", "HI"), nargs=2)
    volume_weight: float = _opt(1.0, "terms", None, "weight of the cavity bounds' penalty")
    myocardial_volume_ml: float | None = _opt(None, "terms", "--myocardial-volume", "hold the wall's volume near this "
                                              "(ml): weak incompressibility, paper eq. 9", type=float, metavar="ML")
    incompressibility_weight: float = _opt(20.0, "terms", None, "weight of the wall-volume term")
    smooth_weight: float = _opt(0.5, "terms", None, "weight of the vertex-wise model's Laplacian smoothness")
    allow_border: bool = _opt(False, "checks", "--allow-border", "fit even if the myocardium touches the image border")
    shifts: str = _opt("auto", "shifts", "--shifts", "per-slice breath-hold shift correction (auto: on for slice stacks "
                       "with 3 or more slices, where the data can support it)", choices=SHIFT_MODES)
    shift_sigma_mm: float | None = _opt(None, "shifts", "--shift-sigma", "standard deviation of the Gaussian prior on each "
                                        "slice shift (default: from the data)", type=float, metavar="MM")
    shift_lax: bool = _opt(False, "shifts", "--shift-lax", "let long-axis slices shift too (default: the reference)")
    base: str = _opt("fit", "template", "--base", "the basal rim: fit (default; tilted and lifted to the base plane that "
                     "long-axis images or dense volumes show, held at its start otherwise) or none (perpendicular to the "
                     "long axis)", choices=BASE_MODES)
    check: bool = _opt(True, "checks", "--skip-checks", "skip the plausibility checks (voxel size, heart size, label "
                       "geometry)", inverse=True)
    spacing_range_mm: tuple = _opt(SPACING_RANGE_MM, "checks", "--spacing-range", "plausible voxel sizes in mm (default "
                                   f"{SPACING_RANGE_MM[0]:g} {SPACING_RANGE_MM[1]:g})", metavar=("LO", "HI"))
    progress: bool = _opt(False, "run", None, "progress bars")
    stages: tuple = _opt(DEFAULT_STAGES, "run", None, "the continuation (Python only)")

    def __post_init__(self):
        if self.faces is not None:
            as_int_in_range(self.faces, "faces", 500, 20000)
        if self.modes is not None:
            as_int_in_range(self.modes, "modes", 1, 400)
        if self.max_points is not None:
            as_int_in_range(self.max_points, "max_points", 100)
        as_int_in_range(self.seed, "seed", 0)
        as_choice(self.model, "model", MODELS)
        as_choice(self.optimizer, "optimizer", METHODS)
        as_choice(self.occupancy, "occupancy", OCCUPANCIES)
        as_choice(self.shifts, "shifts", SHIFT_MODES)
        as_choice(self.base, "base", BASE_MODES)
        if self.shift_sigma_mm is not None and not (
                isinstance(self.shift_sigma_mm, (int, float)) and not isinstance(self.shift_sigma_mm, bool)
                and np.isfinite(self.shift_sigma_mm) and self.shift_sigma_mm > 0):
            raise ValueError(f"shift_sigma_mm: the prior's standard deviation must be a positive number of mm "
                             f"(or None: from the data), got {self.shift_sigma_mm!r}")
        as_positive_float(self.thickness_mm, "thickness_mm", allow_zero=True)
        as_positive_float(self.quality_weight, "quality_weight", allow_zero=True)
        as_positive_float(self.cavity_weight, "cavity_weight", allow_zero=True)
        as_positive_float(self.rim_guard_weight, "rim_guard_weight", allow_zero=True)
        as_positive_float(self.margin_mm, "margin_mm", allow_zero=True)
        for v, name in ((self.myo, "myo"), (self.cavity, "cavity"), (self.rv, "rv"), (self.rv_myo, "rv_myo")):
            if v is not None and (isinstance(v, bool) or not float(v).is_integer()):
                raise TypeError(f"{name}: expected an integer label value, got {v!r}")
        if self.myocardial_volume_ml is not None:
            as_positive_float(self.myocardial_volume_ml, "myocardial_volume_ml")
        as_positive_float(self.incompressibility_weight, "incompressibility_weight", allow_zero=True)
        if self.cavity_volume_ml is not None:
            lo, hi = self.cavity_volume_ml
            if not (0 < float(lo) <= float(hi)):
                raise ValueError(f"cavity_volume_ml: expected bounds 0 < low <= high (ml), got {self.cavity_volume_ml}")
        lo, hi = self.spacing_range_mm
        if not 0 < float(lo) < float(hi):
            raise ValueError(f"spacing_range_mm: expected 0 < low < high (mm), got {self.spacing_range_mm}")
        vals = [v for v in (self.myo, self.cavity, self.rv, self.rv_myo) if v is not None]
        if len(set(vals)) != len(vals):
            raise ValueError(f"labels: myo, cavity, rv and rv_myo must differ, got {self.myo}, {self.cavity}, {self.rv}, "
                             f"{self.rv_myo}")
        lo, hi = (float(v) for v in self.rv_wall_mm)
        if not 0 < lo <= hi <= 15:
            raise ValueError(f"rv_wall_mm: expected a band 0 < low <= high <= 15 (mm) of the RV free wall's thickness, "
                             f"got {self.rv_wall_mm}")


def options_dict(o: FitOptions) -> dict:
    """Every option, as the report records it (the stages as dicts)."""
    d = asdict(o)
    d["stages"] = [asdict(s) for s in o.stages]
    return d


def option_fields(names=None, group: str | None = None) -> list:
    """The :class:`FitOptions` fields (``dataclasses.Field``, with their schema in ``metadata``): those named
    (in that order), or those of ``group``, or all."""
    every = {f.name: f for f in fields(FitOptions)}
    if names is not None:
        unknown = [n for n in names if n not in every]
        if unknown:
            raise ValueError(f"options: unknown FitOptions field(s) {unknown}")
        return [every[n] for n in names]
    return [f for f in every.values() if group is None or f.metadata["group"] == group]


def options_by_group(o: FitOptions) -> dict:
    """The options' values grouped as :data:`OPTION_GROUPS` (every option in exactly one group)."""
    d = options_dict(o)
    return {g: {f.name: d[f.name] for f in option_fields(group=g)} for g in OPTION_GROUPS}
