"""Fit a template to label slices: alignment, then GHD (or vertex-wise) fitting with nlopt.

The objective is a weighted sum of terms, each ``value, dV`` with respect to the
vertices, pulled back through the deformation model by hand:

    f(x) = DiceLoss(occupancy(V(x)), labels) + w_t * ThicknessPenalty(V(x)) [+ ...]
    df/dx = (dV/dx)^T (dDice/dV + w_t dThickness/dV)

``V(x)`` is the GHD model (``x`` are mode coefficients, in units of about 1 mm of
displacement), or, for the paper's "Coord" baseline, the vertex positions themselves
with a Laplacian smoothness regulariser.

The fit runs coarse to fine (:data:`DEFAULT_STAGES`): a similarity stage, then more and
more modes with a sharper occupancy and more sample points. Everything is deterministic
for a given seed.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ._validate import as_int_in_range, as_positive_float
from .align import AnatomicalFrame, anatomical_frame, initial_pose
from .geometry import enclosed_volume, good_angle_ratio
from .ghd import GHDParams, ghd_vertices, ghd_vertices_vjp
from .harmonics import HarmonicBasis, harmonic_basis
from .io.volumes import LabelVolume, label_values_text
from .losses import soft_dice_loss
from .occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature
from .optimize import Constraint, minimize
from .plausibility import (
    SPACING_RANGE_MM,
    check_heart_extent,
    check_label_geometry,
    check_spacing,
    check_spatial_information,
    reader_warnings,
)
from .rasterize import inside_mask
from .sampling import SampleSet, check_overlap, sample_labels, slice_axis
from .templates import Template, load_template, lv_template
from .terms import (
    cavity_volume,
    chamfer_term,
    laplacian_term,
    min_thickness_constraint,
    thickness_penalty,
    thickness_precompute,
)
from .topology import mesh_report

__all__ = ["Stage", "DEFAULT_STAGES", "FitOptions", "FitResult", "fit_labels", "fit_mesh", "OCCUPANCIES", "PRESETS"]

#: Label conventions of public datasets: (myocardium, cavity, right ventricle).
PRESETS = {"acdc": (2, 3, 1), "ukbb": (2, 1, 3), "mmwhs": (205, 500, 600)}
OCCUPANCIES = ("sdf", "vertex", "face")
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
    """

    name: str
    modes: int
    softness: float
    max_points: int | None
    maxeval: int


DEFAULT_STAGES = (
    Stage("pose", 0, 4.0, 3000, 60),
    Stage("ghd-9", 9, 3.0, 4000, 50),
    Stage("ghd-25", 25, 1.5, 6000, 60),
    Stage("ghd-all", -1, 0.75, 10000, 80),
    Stage("ghd-fine", -1, 0.4, 14000, 100),
)


@dataclass(frozen=True)
class FitOptions:
    """Options of :func:`fit_labels` (all recorded in the report)."""

    myo: int
    cavity: int | None = None
    rv: int | None = None
    template: str = "lv"
    faces: int = 2000
    modes: int = 49
    model: str = "ghd"
    optimizer: str = "lbfgs"
    occupancy: str = "sdf"
    seed: int = 0
    margin_mm: float = 10.0
    max_points: int = 16000
    thickness_mm: float = 4.0
    thickness_weight: float = 0.05
    shape_prior: float = 3e-4
    cavity_volume_ml: tuple | None = None
    volume_weight: float = 1.0
    smooth_weight: float = 0.5
    allow_border: bool = False
    check: bool = True
    spacing_range_mm: tuple = SPACING_RANGE_MM
    progress: bool = False
    stages: tuple = DEFAULT_STAGES

    def __post_init__(self):
        as_int_in_range(self.faces, "faces", 500, 20000)
        as_int_in_range(self.modes, "modes", 1, 400)
        as_int_in_range(self.seed, "seed", 0)
        if self.model not in ("ghd", "coord"):
            raise ValueError(f"model: expected 'ghd' or 'coord', got {self.model!r}")
        if self.optimizer not in ("lbfgs", "mma", "scipy"):
            raise ValueError(f"optimizer: expected 'lbfgs', 'mma' or 'scipy', got {self.optimizer!r}")
        if self.occupancy not in OCCUPANCIES:
            raise ValueError(f"occupancy: expected one of {', '.join(OCCUPANCIES)}, got {self.occupancy!r}")
        as_positive_float(self.thickness_mm, "thickness_mm", allow_zero=True)
        as_positive_float(self.margin_mm, "margin_mm", allow_zero=True)
        for v, name in ((self.myo, "myo"), (self.cavity, "cavity"), (self.rv, "rv")):
            if v is not None and (isinstance(v, bool) or not float(v).is_integer()):
                raise TypeError(f"{name}: expected an integer label value, got {v!r}")
        if self.cavity_volume_ml is not None:
            lo, hi = self.cavity_volume_ml
            if not (0 < float(lo) <= float(hi)):
                raise ValueError(f"cavity_volume_ml: expected bounds 0 < low <= high (ml), got {self.cavity_volume_ml}")
        lo, hi = self.spacing_range_mm
        if not 0 < float(lo) < float(hi):
            raise ValueError(f"spacing_range_mm: expected 0 < low < high (mm), got {self.spacing_range_mm}")
        vals = [v for v in (self.myo, self.cavity, self.rv) if v is not None]
        if len(set(vals)) != len(vals):
            raise ValueError(f"labels: myo, cavity and rv must differ, got {self.myo}, {self.cavity}, {self.rv}")


@dataclass
class FitResult:
    """A fitted mesh in world mm and how it was obtained."""

    V: np.ndarray
    F: np.ndarray
    template: Template
    basis: HarmonicBasis | None
    params: GHDParams | None
    frame: AnatomicalFrame
    samples: SampleSet
    stages: list
    options: FitOptions
    seconds: float
    inputs: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    def dice_on_samples(self) -> dict:
        """Hard Dice of the mesh on the labelled points, per input and overall."""
        s = self.samples
        inside = inside_mask(self.V, self.F, s.points)
        y = s.labels > 0.5

        def dice(m):
            a, b = inside[m], y[m]
            den = a.sum() + b.sum()
            return float(2 * np.sum(a & b) / den) if den else None

        per = {name: dice(s.source_ids == i) for i, name in enumerate(s.sources)}
        return {"overall": dice(np.ones(s.n_points, bool)), "per_input": per}

    def report(self) -> dict:
        """Everything a reader needs to trust (or distrust) the fit."""
        import igl
        import nlopt
        import scipy

        from . import __version__

        r = mesh_report(self.V, self.F)
        vol = {"myocardium_ml": round(enclosed_volume(self.V, self.F) / 1000.0, 3)}
        if self.template.face_regions is not None:
            from .terms import cavity_volume

            vol["cavity_ml"] = round(cavity_volume(self.V, self.template)[0] / 1000.0, 3)
        last = self.stages[-1] if self.stages else {}
        return {
            "dice": self.dice_on_samples(),
            "gar": round(good_angle_ratio(self.V, self.F), 4),
            "mesh": {"vertices": int(self.V.shape[0]), "faces": int(self.F.shape[0]), "watertight": r.watertight,
                     "genus": r.genus},
            "volumes": vol,
            "stages": self.stages,
            "evaluations": int(sum(st["n_evals"] for st in self.stages)),
            "optimizer_code": last.get("code"),
            "converged": bool(last.get("converged", False)),
            "seconds": {"total": round(self.seconds, 3), **{st["name"]: st["seconds"] for st in self.stages}},
            "samples": self.samples.summary(),
            "frame": {"base_centre_mm": np.round(self.frame.base_centre, 3).tolist(),
                      "long_axis": np.round(self.frame.long_axis, 5).tolist(),
                      "septal": np.round(self.frame.septal, 5).tolist(), "notes": list(self.frame.notes)},
            "inputs": self.inputs,
            "warnings": list(self.warnings),
            "modes_used": int(self.basis.n_modes) if self.basis is not None else None,
            "options": _options_dict(self.options),
            "versions": {"meshrecon": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
                         "libigl": getattr(igl, "__version__", "unknown"), "nlopt": nlopt.__version__},
            "units": "mm, world (scanner) coordinates",
        }


def _options_dict(o: FitOptions) -> dict:
    d = asdict(o)
    d["stages"] = [asdict(s) for s in o.stages]
    return d


def _template(options: FitOptions) -> Template:
    if options.template == "lv":
        return lv_template(options.faces)
    return load_template(options.template)


def _check_inputs(volumes, options: FitOptions):
    if isinstance(volumes, LabelVolume):
        volumes = [volumes]
    volumes = list(volumes)
    if not volumes:
        raise ValueError("inputs: expected at least one label volume")
    check_spatial_information(volumes)
    check_overlap(volumes)
    if options.check:
        for v in volumes:
            check_spacing(v, options.spacing_range_mm)
    present = [set(v.values.tolist()) for v in volumes]
    for name, val in (("myo", options.myo), ("cavity", options.cavity), ("rv", options.rv)):
        if val is not None and not any(val in p for p in present):
            found = "; ".join(f"{v.name}: {label_values_text(sorted(p))}" for v, p in zip(volumes, present))
            raise ValueError(f"--{name}: label value {val} not present in any input; values found: {found}")
    planes = 0
    for v in volumes:
        ax = slice_axis(v)
        ijk = v.indices_of(options.myo)
        planes += int(np.unique(ijk[:, ax]).size)
        if not options.allow_border and ijk.size:
            for a in (a for a in range(3) if a != ax):
                if ijk[:, a].min() == 0 or ijk[:, a].max() == v.shape[a] - 1:
                    raise ValueError(
                        f"{v.name}: the myocardium touches the field-of-view border (image axis {a}); the anatomy "
                        "is cut off there. Crop less, or pass allow_border=True (CLI --allow-border) to fit anyway"
                    )
    if planes < 2:
        raise ValueError(f"inputs: the myocardium appears in {planes} image plane(s); a 3-D fit needs at least two")
    if options.check:
        check_heart_extent(volumes, options.myo)
        check_label_geometry(volumes, options.myo, options.cavity, options.rv)
    return volumes


def _occupancy(kind: str, softness: float):
    if kind == "sdf":
        return SignedDistance(tau=softness)
    model = VertexQuadrature() if kind == "vertex" else FaceQuadrature()
    return SoftOccupancy(model, beta=6.0 / softness)


class _Objective:
    """Data + thickness terms on vertices, for a sample subset and a softness."""

    def __init__(self, template, samples, options, softness, thickness_pre):
        self.template = template
        self.F = template.F
        self.bounds = options.cavity_volume_ml if options.optimizer != "mma" else None
        self.w_v = options.volume_weight
        self.samples = samples
        self.occ = _occupancy(options.occupancy, softness)
        self.w_t = options.thickness_weight if options.optimizer != "mma" else 0.0
        self.t_min = options.thickness_mm
        self.pre = thickness_pre

    def __call__(self, V):
        o, vjp = self.occ.forward(V, self.F, self.samples.points)
        value, g = soft_dice_loss(o, self.samples.labels, self.samples.weights)
        dV = vjp(g)
        if self.w_t and self.pre is not None and self.t_min > 0:
            tv, tg = thickness_penalty(V, self.pre, self.t_min)
            value += self.w_t * tv
            dV += self.w_t * tg
        if self.bounds is not None and self.template.face_regions is not None:
            vol, vg = cavity_volume(V, self.template)
            lo, hi = (1000.0 * b for b in self.bounds)
            excess = (lo - vol) / lo if vol < lo else (vol - hi) / hi if vol > hi else 0.0
            if excess:
                sign = -1.0 / lo if vol < lo else 1.0 / hi
                value += self.w_v * excess * excess
                dV += (2.0 * self.w_v * excess * sign) * vg
        return value, dV


def _stage_samples(samples: SampleSet, max_points, seed):
    if max_points is None or samples.n_points <= max_points:
        return samples
    rng = np.random.default_rng(seed)
    pos, neg = np.flatnonzero(samples.labels > 0.5), np.flatnonzero(samples.labels < 0.5)
    n_pos = min(pos.size, max_points // 2)
    n_neg = min(neg.size, max_points - n_pos)
    keep = np.zeros(samples.n_points, bool)
    keep[rng.choice(pos, n_pos, replace=False)] = True
    keep[rng.choice(neg, n_neg, replace=False)] = True
    sub = samples.subset(keep)
    w = sub.weights.copy()
    w[sub.labels > 0.5] *= pos.size / max(n_pos, 1)
    w[sub.labels < 0.5] *= neg.size / max(n_neg, 1)
    return replace(sub, weights=w)


def fit_labels(volumes, options: FitOptions) -> FitResult:
    """Fit the template to label volumes; see the module notes for the method.

    Parameters
    ----------
    volumes : LabelVolume or sequence of LabelVolume
        Inputs in one world frame (e.g. a short-axis stack and long-axis slices).
    options : FitOptions

    Returns
    -------
    FitResult
    """
    t_start = time.perf_counter()
    volumes = _check_inputs(volumes, options)
    template = _template(options)
    samples = sample_labels(volumes, options.myo, margin_mm=options.margin_mm, max_points=options.max_points,
                            seed=options.seed)
    frame = anatomical_frame(volumes, options.myo, options.cavity, options.rv)
    q, s, t = initial_pose(template, frame)
    pre = thickness_precompute(template) if template.face_regions is not None else None
    warnings = reader_warnings(volumes)
    n_modes = min(options.modes, template.n_vertices - 1)
    basis = harmonic_basis(template.V, template.F, n_modes=n_modes)
    n_modes = basis.n_modes
    if n_modes < options.modes:
        warnings.append(f"modes: {options.modes} requested, but the template ({template.n_vertices} vertices) "
                        f"supports {n_modes}; using {n_modes}")
    params = GHDParams(np.zeros((n_modes, 3)), q, s, t)
    stages = []
    V_coord = None
    for k, st in enumerate(options.stages):
        sub = _stage_samples(samples, st.max_points, options.seed + k)
        obj = _Objective(template, sub, options, st.softness, pre)
        label = f"{st.name}" if options.progress else False
        if st.modes == 0:
            params, res = _fit_pose(basis, params, obj, options, st, label, frame.radius)
        elif options.model == "ghd":
            K = n_modes if st.modes < 0 else min(st.modes, n_modes)
            params, res = _fit_modes(basis, params, obj, options, st, K, pre, label)
        else:
            V_coord, res = _fit_coord(basis, params, V_coord, obj, options, st, label)
        stages.append({
            "name": st.name, "modes": (n_modes if st.modes < 0 else st.modes) if options.model == "ghd" else "vertex",
            "points": sub.n_points, "softness_mm": st.softness, "n_evals": res.n_evals, "code": res.code,
            "message": res.message, "converged": res.converged, "seconds": round(res.seconds, 3),
            "loss_start": round(float(res.history[0]), 6) if res.history else None, "loss_end": round(float(res.fun), 6),
            "history": [round(float(h), 7) for h in res.history],
            **({"constraints": res.constraint_values} if res.constraint_values else {}),
        })
    V = ghd_vertices(basis, params) if V_coord is None else V_coord
    return FitResult(V=V, F=template.F, template=template, basis=basis, params=params, frame=frame, samples=samples,
                     stages=stages, options=options, seconds=time.perf_counter() - t_start,
                     inputs=[v.path or v.name for v in volumes], warnings=warnings)


def _fit_pose(basis, params, obj, options, st, label, radius):
    k = max(radius, 1.0)  # quaternion and scale in units of about 1 mm of motion

    def unpack(x):
        return GHDParams(params.phi, x[:4] / k, float(x[4] / k), x[5:8])

    def f(x):
        p = unpack(x)
        value, dV = obj(ghd_vertices(basis, p))
        g = ghd_vertices_vjp(basis, p, dV)
        return value, np.concatenate([g.q / k, [g.s / k], g.t])

    x0 = np.concatenate([params.q * k, [params.s * k], params.t])
    method = "lbfgs" if options.optimizer == "mma" else options.optimizer  # the pose has no constraints
    res = minimize(f, x0, method=method, maxeval=st.maxeval, ftol_rel=FTOL_REL, progress=label)
    p = unpack(res.x)
    p.q = p.q / np.linalg.norm(p.q)
    return p, res


def _fit_modes(basis, params, obj, options, st, K, pre, label):
    n = basis.n_vertices
    c = np.sqrt(n)  # one unit of x moves the vertices by about 1 mm RMS

    def unpack(x):
        phi = params.phi.copy()
        phi[:K] = c * x.reshape(K, 3)
        return GHDParams(phi, params.q, params.s, params.t)

    # shape prior: squared RMS displacement (mm^2) of every mode but the constant one
    w = options.shape_prior
    prior_mask = np.ones((K, 3))
    prior_mask[0] = 0.0
    prior_mask = prior_mask.ravel()

    def f(x):
        p = unpack(x)
        value, dV = obj(ghd_vertices(basis, p))
        g = c * ghd_vertices_vjp(basis, p, dV).phi[:K].ravel()
        if w:
            value += w * float(np.sum(prior_mask * x * x))
            g = g + 2.0 * w * prior_mask * x
        return value, g

    constraints = []
    if options.optimizer == "mma" and pre is not None and options.thickness_mm > 0:
        def thick(x):
            p = unpack(x)
            v, dV = min_thickness_constraint(ghd_vertices(basis, p), pre, options.thickness_mm)
            return v, c * ghd_vertices_vjp(basis, p, dV).phi[:K].ravel()

        constraints.append(Constraint(thick, f"min_thickness>={options.thickness_mm}mm", tol=1e-4))
        x0 = params.phi[:K].ravel() / c
        if thick(x0)[0] > 0:  # MMA needs a feasible start: fall back to the penalty
            constraints = []
            obj.w_t = options.thickness_weight
    if options.optimizer == "mma" and options.cavity_volume_ml is not None and obj.template.face_regions is not None:
        lo, hi = (1000.0 * b for b in options.cavity_volume_ml)

        def vol_c(x, sign, bound):
            p = unpack(x)
            v, dV = cavity_volume(ghd_vertices(basis, p), obj.template)
            # sign * (v - bound) / bound <= 0
            return sign * (v - bound) / bound, c * ghd_vertices_vjp(basis, p, (sign / bound) * dV).phi[:K].ravel()

        cons = [Constraint(lambda x: vol_c(x, -1.0, lo), f"cavity>={lo / 1000:g}ml", tol=1e-6),
                Constraint(lambda x: vol_c(x, 1.0, hi), f"cavity<={hi / 1000:g}ml", tol=1e-6)]
        x0 = params.phi[:K].ravel() / c
        if all(cc.fun(x0)[0] <= 0 for cc in cons):
            constraints += cons
        else:  # infeasible start: the penalty brings it inside first
            obj.bounds = options.cavity_volume_ml
    x0 = params.phi[:K].ravel() / c
    res = minimize(f, x0, method=options.optimizer, maxeval=st.maxeval, ftol_rel=FTOL_REL, constraints=constraints,
                   progress=label)
    return unpack(res.x), res


def _fit_coord(basis, params, V_coord, obj, options, st, label):
    V0 = ghd_vertices(basis, params) if V_coord is None else V_coord
    F = obj.F
    w = options.smooth_weight

    def f(x):
        V = x.reshape(-1, 3)
        value, dV = obj(V)
        lv, lg = laplacian_term(V, F, V0, weight=w)
        return value + lv, (dV + lg).ravel()

    method = "lbfgs" if options.optimizer == "mma" else options.optimizer
    res = minimize(f, V0.ravel(), method=method, maxeval=st.maxeval, ftol_rel=FTOL_REL, progress=label)
    return res.x.reshape(-1, 3), res


def fit_mesh(template: Template, target_V, target_F, n_modes: int = 49, n_points: int = 5000, maxeval: int = 150,
             optimizer: str = "lbfgs", model: str = "ghd", smooth_weight: float = 0.5, seed: int = 0, pose=None):
    """Mesh-to-mesh fitting with the symmetric Chamfer loss (paper section 4.1, Table 1).

    Deforms ``template`` (GHD coefficients, or vertex positions for ``model="coord"``
    with a Laplacian regulariser) to minimise :func:`meshrecon.terms.chamfer_term`
    against ``n_points`` seeded samples of the target surface. ``pose`` is an optional
    starting similarity ``(q, s, t)`` (default: identity).

    Returns
    -------
    V : (n, 3) ndarray
    result : meshrecon.optimize.OptimizeResult
    """
    from .rotation import IDENTITY_QUATERNION, rotation_matrix

    TV, TF = np.asarray(target_V, float), np.asarray(target_F, np.int64)
    rng = np.random.default_rng(seed)
    A = np.linalg.norm(np.cross(TV[TF[:, 1]] - TV[TF[:, 0]], TV[TF[:, 2]] - TV[TF[:, 0]]), axis=1)
    f = rng.choice(TF.shape[0], n_points, p=A / A.sum())
    u, v = rng.random(n_points), rng.random(n_points)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    X = TV[TF[f]]
    Y = X[:, 0] + u[:, None] * (X[:, 1] - X[:, 0]) + v[:, None] * (X[:, 2] - X[:, 0])
    q, s, t = pose if pose is not None else (IDENTITY_QUATERNION.copy(), 1.0, np.zeros(3))
    F = template.F
    if model == "coord":
        V0 = s * (template.V @ rotation_matrix(q).T) + t

        def fc(x):
            V = x.reshape(-1, 3)
            cv, cg = chamfer_term(V, F, Y, TV, TF)
            lv, lg = laplacian_term(V, F, V0, weight=smooth_weight)
            return cv + lv, (cg + lg).ravel()

        res = minimize(fc, V0.ravel(), method=optimizer, maxeval=maxeval, ftol_rel=1e-9)
        return res.x.reshape(-1, 3), res
    basis = harmonic_basis(template.V, F, n_modes=min(n_modes, template.n_vertices - 1))
    K = basis.n_modes
    c = np.sqrt(basis.n_vertices)

    def unpack(x):
        return GHDParams(c * x.reshape(K, 3), q, s, t)

    def fg(x):
        p = unpack(x)
        cv, cg = chamfer_term(ghd_vertices(basis, p), F, Y, TV, TF)
        return cv, c * ghd_vertices_vjp(basis, p, cg).phi.ravel()

    res = minimize(fg, np.zeros(3 * K), method=optimizer, maxeval=maxeval, ftol_rel=1e-9)
    return ghd_vertices(basis, unpack(res.x)), res
