"""Options of a fit: label presets, the continuation's stages, :class:`FitOptions`."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .._validate import as_choice, as_int_in_range, as_positive_float
from .base_plane import BASE_MODES
from .optimize import METHODS
from .plausibility import SPACING_RANGE_MM

__all__ = ["PRESETS", "OCCUPANCIES", "MODELS", "SHIFT_MODES", "FTOL_REL", "Stage", "DEFAULT_STAGES", "FitOptions",
           "options_dict"]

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

    myo: int
    cavity: int | None = None
    rv: int | None = None
    rv_myo: int | None = None
    rv_wall_mm: tuple = (3.0, 4.0)
    template: str = "lv"
    faces: int | None = None
    modes: int | None = None
    model: str = "ghd"
    optimizer: str = "lbfgs"
    occupancy: str = "sdf"
    seed: int = 0
    margin_mm: float = 10.0
    max_points: int | None = None
    thickness_mm: float = 4.0
    thickness_weight: float = 0.05
    shape_prior: float = 3e-4
    quality_weight: float = 1.0
    cavity_weight: float = 0.0
    cavity_volume_ml: tuple | None = None
    volume_weight: float = 1.0
    myocardial_volume_ml: float | None = None
    incompressibility_weight: float = 20.0
    smooth_weight: float = 0.5
    allow_border: bool = False
    shifts: str = "auto"
    shift_sigma_mm: float | None = None
    shift_lax: bool = False
    base: str = "fit"
    check: bool = True
    spacing_range_mm: tuple = SPACING_RANGE_MM
    progress: bool = False
    stages: tuple = DEFAULT_STAGES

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
    d = asdict(o)
    d["stages"] = [asdict(s) for s in o.stages]
    return d
