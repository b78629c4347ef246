"""Terms and assembled objectives: every term, and the exact function each stage hands the optimiser,
gradient-checked (directional central differences and the Taylor remainder)."""

import numpy as np
import pytest

from meshrecon.dvs.occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature
from meshrecon.fitting import FitOptions
from meshrecon.fitting.fit import fit_setup, initial_state, run_stages, stage_problem
from meshrecon.fitting.mesh_fit import mesh_fit_objective
from meshrecon.fitting.objective import (
    BasePriorTerm,
    RimHeightTerm,
    CavityBoundConstraint,
    CavityVolumeTerm,
    DataTerm,
    MinThicknessConstraint,
    ModePriorTerm,
    Objective,
    ShiftPriorTerm,
    SmoothnessTerm,
    ThicknessTerm,
)
from meshrecon.fitting.precompute import template_precompute
from meshrecon.io.volumes import read_labels
from meshrecon.lv.sample_data import sample_paths
from meshrecon.testing import check_gradient

import _meshes

FD = dict(rel_step=1e-7, taylor_rel_step=1e-4, full=False, n_directions=4)
STAGE_FD = dict(rel_step=1e-6, taylor_rel_step=1e-3, full=False, n_directions=6)


@pytest.fixture(scope="module")
def pre(template_small):
    return template_precompute(template_small, 16)


def _check_term(term, state, name, key="V"):
    """Check ``term`` with respect to one named quantity of ``state``."""
    def f(x):
        v, cot = term({**state, key: x})
        return v, cot.get(key, np.zeros_like(x))

    rep = check_gradient(f, state[key], name=name, **FD)
    rep.raise_if_failed()
    return rep


@pytest.mark.parametrize("occupancy", [SignedDistance(tau=1.0), SoftOccupancy(VertexQuadrature(method="compiled"), 8.0),
                                       SoftOccupancy(FaceQuadrature(method="dense"), 8.0)], ids=["sdf", "vertex", "face"])
def test_data_term_to_vertices_and_points(pre, template_small, occupancy):
    from meshrecon.dvs.sampling import SampleSet

    V = template_small.V
    P = _meshes.band_points(V, template_small.F, n=200, width=3.0)
    y = (np.random.default_rng(3).random(P.shape[0]) < 0.5).astype(float)
    samples = SampleSet(P, y, np.ones(P.shape[0]), np.zeros(P.shape[0], np.int64), np.zeros(P.shape[0], np.int64))
    term = DataTerm(samples, occupancy, template_small.F)
    _check_term(term, {"V": V}, "data/V")
    _check_term(term, {"V": V, "P": P}, "data/P", key="P")


def test_cavity_data_term_to_vertices_and_points(pre, template_small):
    """The closed cavity (endocardium + cap centre) against cavity-labelled points: both cotangents."""
    from meshrecon.dvs.sampling import SampleSet
    from meshrecon.fitting.objective import CavityDataTerm, cavity_labels
    from meshrecon.lv.template import cavity_precompute

    cav = cavity_precompute(template_small)
    V = _meshes.deformed_template(template_small, amplitude=0.5)[0]
    Vc = cav.vertices(V)
    P = _meshes.band_points(Vc, cav.faces, n=200, width=3.0)
    values = np.where(np.random.default_rng(4).random(P.shape[0]) < 0.5, 1, 0)
    n = P.shape[0]
    samples = SampleSet(P, np.zeros(n), np.ones(n), np.zeros(n, np.int64), np.zeros(n, np.int64), values=values)
    yc = cavity_labels(samples, 1)
    assert yc.sum() == (values == 1).sum()
    term = CavityDataTerm(samples, yc, SignedDistance(tau=1.0), cav, 0.7)
    _check_term(term, {"V": V}, "cavity_data/V")
    _check_term(term, {"V": V, "P": P}, "cavity_data/P", key="P")
    with pytest.raises(ValueError, match="the cavity term needs every point's label value"):
        cavity_labels(SampleSet(P, np.zeros(n), np.ones(n), np.zeros(n, np.int64), np.zeros(n, np.int64)), 1)


def test_thickness_term_is_smooth_at_the_template_and_its_similarity_copies(pre, template_small):
    from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix

    term = ThicknessTerm(pre, min_mm=7.0, weight=1.0)  # 7 mm: most of the wall is in the penalty's band
    R = rotation_matrix(quaternion_from_axis_angle([0.2, 1.0, -0.4], 1.1))
    copies = {"template": template_small.V, "scaled": 1.1 * template_small.V,
              "rotated+shifted": template_small.V @ R.T + [30.0, -12.0, 4.0]}
    for name, V in copies.items():
        rep = _check_term(term, {"V": V}, f"thickness/{name}")
        assert rep.max_rel_error < 1e-6 and np.median(rep.taylor_slopes) > 1.9, (name, rep)


def test_thickness_term_skips_its_search_only_when_the_bound_says_zero(pre, template_small, rng):
    from meshrecon.fitting.objective import THICKNESS_SOFTNESS_MM

    V = template_small.V
    term = ThicknessTerm(pre, 4.0, 0.05)  # the small template's wall: 4-9 mm
    fresh = lambda X, t=4.0: ThicknessTerm(pre, t, 0.05)({"V": X})  # noqa: E731
    for X in (V, V + 0.05 * rng.standard_normal(V.shape), V * 0.6, V + 0.05 * rng.standard_normal(V.shape)):
        v, c = term({"V": X})
        v1, c1 = fresh(X)
        assert v == v1 and np.array_equal(c["V"], c1["V"])
    assert term({"V": V * 0.6})[0] > 0  # a wall thinned below 4 mm: searched, not skipped
    thin = ThicknessTerm(pre, 8.0 - THICKNESS_SOFTNESS_MM, 0.05)
    assert thin({"V": V})[0] > 0 and thin._ref["d_min"] < 8.0


def test_cavity_volume_term_inside_below_and_above_the_band(pre, template_small):
    vol = template_small.shape.cavity_volume_ml
    for bounds, zero in (((0.5 * vol, 2 * vol), True), ((1.2 * vol, 2 * vol), False), ((0.2 * vol, 0.8 * vol), False)):
        term = CavityVolumeTerm(pre, bounds, 1.0)
        v, _ = term({"V": template_small.V})
        assert (v == 0.0) == zero
        if not zero:
            _check_term(term, {"V": template_small.V}, f"cavity_band{bounds}")


def test_constraints(pre, template_small):
    vol = template_small.shape.cavity_volume_ml
    for c in (MinThicknessConstraint(pre, 4.0), CavityBoundConstraint(pre, 0.9 * vol, -1.0),
              CavityBoundConstraint(pre, 1.1 * vol, 1.0)):
        v, _ = c({"V": template_small.V})
        assert v < 0, c.name  # the template is feasible: thicker than 4 mm, cavity inside +-10 %
        _check_term(c, {"V": template_small.V}, c.name)


def test_priors_and_smoothness(pre, template_small, rng):
    _check_term(ModePriorTerm(0.3), {"modes": rng.standard_normal(48)}, "mode_prior", key="modes")
    v, cot = ModePriorTerm(0.3)({"modes": np.r_[np.ones(3), np.zeros(45)]})
    assert v == 0.0 and not cot["modes"].any()  # the constant mode carries no prior
    _check_term(ShiftPriorTerm(3.0, 0.01), {"shifts": rng.standard_normal(10)}, "shift_prior", key="shifts")
    assert ShiftPriorTerm(3.0, 1.0)({"shifts": np.array([3.0, 0.0])})[0] == pytest.approx(1.0)  # one sigma: weight
    # about a measured centre, a width per entry (the plane crossings' slices)
    centre, sig = rng.standard_normal(10), 0.5 + rng.random(10)
    _check_term(ShiftPriorTerm(sig, 0.01, centre), {"shifts": rng.standard_normal(10)}, "shift_prior_centred", key="shifts")
    assert ShiftPriorTerm(np.array([0.5, 2.0]), 1.0, np.array([1.0, 1.0]))(
        {"shifts": np.array([1.5, 3.0])})[0] == pytest.approx(2.0)  # one sigma each
    _check_term(BasePriorTerm(np.array([1.0, -2.0, 0.5]), 10.0, 0.01), {"base": rng.standard_normal(3)}, "base_prior",
                key="base")
    assert BasePriorTerm(np.zeros(3), 10.0, 0.01)({"base": np.array([0.0, 10.0, 0.0])})[0] == pytest.approx(0.01)
    rim = RimHeightTerm(np.arange(0, len(template_small.V), 5), np.array([0.0, 0.0, -3.0]), np.array([0.1, 0.0, 1.0]),
                        4.6, 0.01)
    _check_term(rim, {"V": _meshes.deformed_template(template_small)[0]}, "rim_height")
    V0 = template_small.V
    term = SmoothnessTerm(pre, V0, 0.5)
    _check_term(term, {"V": _meshes.deformed_template(template_small)[0]}, "smoothness")


def test_mesh_fit_objectives(template_small):
    t = template_small
    target = _meshes.deformed_template(t, amplitude=2.0)
    for model in ("ghd", "coord"):
        obj = mesh_fit_objective(t, *target, n_modes=16, n_points=500, model=model)
        x = obj.x0() + 0.01 * np.random.default_rng(1).standard_normal(obj.size)
        # x is small (|x| 0.009 for ghd), so FD's relative step is 9e-10 mm: on an AVX2 machine the
        # closest-point sums' rounding then reads as errors of 2e-6 to 8e-6 that grow as the step
        # shrinks (1e-8: up to 5e-5), the mark of rounding, not of a wrong gradient; 1e-6 passes
        check_gradient(obj, x, name=f"fit_mesh/{model}", **{**FD, "rel_step": 1e-6}).raise_if_failed()


# "perturb": the start is moved by that many mm (random, seeded) before the check. At the exact
# initial pose with a long-axis slice, the phantom's 4-chamber plane contains the template's
# symmetry axis, and the signed distance of sample points on that axis ties between a whole
# ring of closest points (a kink of the data term, not a gradient error); a generic start
# avoids that measure-zero set, as the house style asks. With shifts, at the exact initial
# state the ghd-9 objective's derivative along the sixth test direction is 7.7e-6 (the data
# term and the narrow shift prior nearly cancel there), so its rounding (5e-11 absolute, like
# every other direction) reads as a relative error of 1.6e-6; the same move avoids that too.
# "seed" (default 0) seeds that move. The signed distance has kinks on the medial surface of the
# mesh (a point equidistant from two parts of it): with the incompressible case's start at the
# axis through the slices' wall centres, the Taylor steps of the pose stage (up to 1e-3) crossed
# one such point (one sample's occupancy kinks at 1.25e-5 along the test direction, with the
# logistic profile too; the directional errors stay at 1e-8; seed 10 crossed one in ghd-fine): a
# start whose steps cross none.
CASES = {
    "ghd+shifts": dict(inputs=["ed_sax"], options=dict(shifts="inplane"), perturb=0.05),
    "ghd+lax+mma": dict(inputs=["ed_sax", "ed_lax_4ch"], options=dict(optimizer="mma", cavity_volume_ml=(90.0, 130.0)),
                        perturb=0.05),
    "coord": dict(inputs=["ed_sax"], options=dict(model="coord", shifts="none"), perturb=0.0),
    "ghd+incompressible": dict(inputs=["ed_sax"], options=dict(myocardial_volume_ml=90.0, shifts="none"), perturb=0.05,
                               seed=1),
    "ghd+quadrature": dict(inputs=["ed_sax"], options=dict(occupancy="vertex", shifts="none"), perturb=0.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_stage_objective_handed_to_the_optimiser(case):
    """The assembled objective (and constraints) of every stage, at the initial pose of a real fit."""
    c = CASES[case]
    paths = sample_paths()
    vols = [read_labels(paths[n]) for n in c["inputs"]]
    options = FitOptions(myo=2, cavity=1, rv=3, **c["options"])
    setup = fit_setup(vols, options)
    state = initial_state(setup)
    for k, st in enumerate(options.stages):
        prob = stage_problem(setup, k, st, state)
        x0 = prob.objective.x0() + c["perturb"] * np.random.default_rng(k + c.get("seed", 0)).standard_normal(
            prob.objective.size)
        # x is about 1 mm a unit; steps of 1e-6 mm (smaller ones drown in the rounding of a value of ~0.5)
        rep = check_gradient(prob.objective, x0, name=f"{case}/{st.name}", scale=1.0, **STAGE_FD)
        rep.raise_if_failed()
        assert rep.max_rel_error <= 1e-6
        for con in prob.constraints:
            check_gradient(con.fun, x0, name=f"{case}/{st.name}/{con.name}", scale=1.0, **STAGE_FD).raise_if_failed()
        if case == "ghd+shifts" and st.modes != 0:
            assert prob.objective.slices.get("shifts") is not None  # the shifts are unknowns of this stage
        if case == "ghd+incompressible":  # the wall-volume term is in every stage with modes
            assert any(type(t).__name__ == "IncompressibilityTerm" for t in prob.objective.terms) == (st.modes != 0)
        if case == "ghd+lax+mma":  # the long-axis plane shows the base: the rim's lift is free in every stage
            assert prob.objective.slices.get("base") is not None
        if case == "ghd+lax+mma" and st.modes != 0:
            assert {con.name for con in prob.constraints} >= {"min_thickness>=4mm"}


#: Priors whose value and gradient are exactly zero where a stage can start: the mode prior at
#: phi = 0 (the first stage with modes starts undeformed), the shift and base priors at their
#: centres (shifts start at the crossings' measurement, the rim at its start).
_AT_THEIR_CENTRE = {"ModePriorTerm", "ShiftPriorTerm", "BasePriorTerm"}


@pytest.mark.slow
@pytest.mark.parametrize("optimizer", ["lbfgs", "mma"])
def test_every_stage_where_the_fit_really_is(optimizer):
    """Each stage's objective (and constraints) at the state it starts from in a real fit, every term
    active: the earlier stages run first. The thickness bound (6.5 mm) and the cavity band (60-80
    ml) bite, the wall-volume hold is off target (80 ml), the cavity data term is on, the slices
    shift and the rim is free (a long-axis plane shows the base)."""
    paths = sample_paths()
    vols = [read_labels(paths["ed_sax"]), read_labels(paths["ed_lax_4ch"])]
    options = FitOptions(myo=2, cavity=1, rv=3, shifts="inplane", cavity_weight=0.5, cavity_volume_ml=(60.0, 80.0),
                         myocardial_volume_ml=80.0, thickness_mm=6.5, optimizer=optimizer)
    setup = fit_setup(vols, options)
    seen = {}

    def check(k, st, prob):
        obj = prob.objective
        x0 = obj.x0()
        if k == 0:
            # the exact initial pose is a kink: the long-axis plane holds the template's symmetry
            # axis, and its samples there have a ring of closest points (the distance to a circle
            # at its centre). Measured there: directional errors 2.4e-2 at steps of 1e-6, 3e-7 at
            # 1e-7, and a Taylor remainder linear in the step (slope 1.06), as at any kink. The
            # first stage is checked 0.05 mm off that set; every later stage exactly where it starts.
            x0 = x0 + 0.05 * np.random.default_rng(0).standard_normal(x0.size)
        fd = STAGE_FD
        rep = check_gradient(obj, x0, name=f"{optimizer}/{st.name}", scale=1.0, **fd)
        rep.raise_if_failed()
        assert rep.max_rel_error <= 1e-6
        for con in prob.constraints:
            check_gradient(con.fun, x0, name=f"{optimizer}/{st.name}/{con.name}", scale=1.0, **fd).raise_if_failed()
        s = obj.state(x0)
        for term in obj.terms:
            v, cot = term(s)
            g = obj.gradient(x0, s, cot)
            name = type(term).__name__
            seen.setdefault(name, []).append(float(np.linalg.norm(g)))
            if not np.any(g):
                assert name in _AT_THEIR_CENTRE and v == 0.0, f"{st.name}: {name} contributes nothing ({v})"
                assert k < 2, f"{st.name}: {name} still at its centre"
        names = {type(t).__name__ for t in obj.terms}
        if st.modes != 0:
            want = {"DataTerm", "CavityDataTerm", "IncompressibilityTerm", "ModePriorTerm", "AngleQualityTerm",
                    "ShiftPriorTerm", "BasePriorTerm"}
            # MMA holds the thickness and the cavity band by constraints once the start is feasible
            want |= {"ThicknessTerm", "CavityVolumeTerm"} if optimizer == "lbfgs" else set()
            assert want <= names, want - names
        if optimizer == "mma" and st.modes != 0:
            assert prob.constraints or {"ThicknessTerm", "CavityVolumeTerm"} <= names

    state = initial_state(setup)
    run_stages(setup, state, options.stages, before=check)
    assert all(max(v) > 0 for v in seen.values()), seen  # every term pulls somewhere in the fit


def test_every_stage_of_a_stack_alone_whose_base_is_unseen():
    """The shipped 5-slice stack alone: its last slice holds the wall all round, so the base is unseen and
    the rim's height prior is a term of every stage; each stage checked where it starts."""
    setup = fit_setup([read_labels(sample_paths()["ed_sax"])], FitOptions(myo=2, cavity=1, rv=3))
    assert setup.base_plane is not None and setup.base_plane.unseen and setup.rim_prior is not None
    pulls = []

    def check(k, st, prob):
        obj = prob.objective
        x0 = obj.x0()
        if k == 0:
            x0 = x0 + 0.05 * np.random.default_rng(0).standard_normal(x0.size)  # off the start's kink (above)
        rep = check_gradient(obj, x0, name=f"unseen/{st.name}", scale=1.0, **STAGE_FD)
        rep.raise_if_failed()
        assert rep.max_rel_error <= 1e-6
        terms = [t for t in obj.terms if isinstance(t, RimHeightTerm)]
        assert len(terms) == 1, st.name  # the similarity's stage too: its scale no longer pulls the rim down
        s = obj.state(x0)
        pulls.append(float(np.linalg.norm(obj.gradient(x0, s, terms[0](s)[1]))))

    run_stages(setup, initial_state(setup), setup.options.stages, before=check)
    assert max(pulls) > 0  # the prior pulls once the modes have moved the rim


class _Inflate:
    """A block added in one place, by its declarations alone: ``Y' = (1 + a) Y`` about the origin (1 unknown)."""

    name, reads, writes, size = "inflate", "Y", "Y", 1

    def __init__(self, a=0.1, free=True):
        self.a, self.free = float(a), free

    def x0(self):
        return np.array([self.a])

    def forward(self, x, Y):
        return (1.0 + (x[0] if self.free else self.a)) * Y

    def pullback(self, x, Y, G):
        return np.array([float(np.sum(G * Y))]), (1.0 + (x[0] if self.free else self.a)) * G

    def update(self, x):
        self.a = float(x[0])


def _chain(template_small, pre, order):
    from meshrecon.fitting.base_plane import base_field
    from meshrecon.fitting.blocks import BaseBlock, ModesBlock, PoseBlock
    from meshrecon.fitting.objective import AngleQualityTerm

    blocks = {"modes": ModesBlock(pre.basis, 0.3 * np.ones((pre.basis.n_modes, 3)), 9),
              "base": BaseBlock(base_field(template_small), np.array([1.0, 0.5, -0.5]), free=True),
              "inflate": _Inflate(),
              "pose": PoseBlock([1.0, 0.1, 0.0, 0.0], 1.1, [1.0, 2.0, 3.0], radius_mm=25.0)}
    terms = [ThicknessTerm(pre, 7.0, 0.05), AngleQualityTerm(pre.F, 1.0), ModePriorTerm(0.3)]
    return Objective.of_blocks([blocks[k] for k in order], terms)


def test_blocks_run_in_the_order_their_declarations_give(template_small, pre):
    """A new block (``_Inflate``, rewriting ``Y`` like the rim's block) joins by its reads and writes alone:
    whatever order the blocks come in, the chain is modes -> base -> inflate -> pose, and the assembled
    objective is gradient-checked."""
    from meshrecon.fitting.objective import chain_order

    ref = _chain(template_small, pre, ["modes", "base", "inflate", "pose"])
    assert [b.name for b in ref.blocks] == ["modes", "base", "inflate", "pose"]
    x = ref.x0() + 0.01 * np.random.default_rng(3).standard_normal(ref.size)
    for order in (["pose", "inflate", "modes", "base"], ["inflate", "pose", "base", "modes"]):
        obj = _chain(template_small, pre, order)
        assert [b.name for b in obj.blocks] == ["modes", "base", "inflate", "pose"] or \
            [b.name for b in obj.blocks] == ["modes", "inflate", "base", "pose"]  # rewriters keep the given order
    obj = _chain(template_small, pre, ["pose", "modes", "base", "inflate"])
    assert obj(x)[0] == pytest.approx(ref(x)[0]) and np.allclose(obj(x)[1], ref(x)[1])
    check_gradient(ref, x, name="chain+inflate", scale=1.0, **STAGE_FD).raise_if_failed()
    assert "inflate" in ref.slices and ref.state(x)["varying"] == {"Y", "V"}
    with pytest.raises(ValueError, match="reads 'Y', which no block writes"):
        chain_order([_Inflate()])
    with pytest.raises(ValueError, match="both produce"):
        chain_order([ref.named["modes"], ref.named["modes"].__class__(pre.basis, np.zeros((pre.basis.n_modes, 3)), 9)])
