"""Capacity from the data: faces, modes and sample points chosen from the inputs unless given."""

import pytest

from meshrecon.fitting import FitOptions
from meshrecon.fitting.capacity import (
    DENSE_FACES,
    DENSE_MODES,
    MANY_PLANES_MODES,
    MAX_POINT_SCALE,
    POSITIVES_PER_SCALE,
    SPARSE_MODES,
    DEFAULT_FACES,
    VERTEX_QUADRATURE_FACES,
    choose_capacity,
    choose_faces,
    is_dense,
)
from meshrecon.fitting.fit import fit_setup
from meshrecon.fitting.options import DEFAULT_STAGES
from meshrecon.lv.phantoms import dense_stack, lax_slice, sax_stack
from meshrecon.outputs import fit_report


@pytest.fixture(scope="module")
def inputs(ed):
    return {"sax": sax_stack(ed, n_slices=5, slice_spacing=12.0), "lax": lax_slice(ed, "4ch"),
            "dense": dense_stack(ed, spacing=(1.25, 1.25, 2.0))}


def test_what_makes_an_input_dense(inputs):
    assert is_dense(inputs["dense"]) and not is_dense(inputs["sax"]) and not is_dense(inputs["lax"])


@pytest.mark.parametrize("positives, scale", [(500, 1.0), (15000, 1.5), (10**6, MAX_POINT_SCALE)])
def test_points_scale_with_the_labelled_voxels(inputs, positives, scale):
    cap = choose_capacity([inputs["sax"]], FitOptions(myo=2), positives)
    assert cap.point_scale == pytest.approx(scale) and cap.max_points == round(16000 * scale)
    assert [s.max_points for s in cap.stages] == [round(s.max_points * scale) for s in DEFAULT_STAGES]
    assert cap.modes == SPARSE_MODES and cap.reasons["points"].startswith(f"x{scale:.2f}")
    assert str(POSITIVES_PER_SCALE) in cap.reasons["points"]


def test_a_dense_volume_gets_more_modes_and_given_values_are_kept(inputs):
    cap = choose_capacity([inputs["dense"]], FitOptions(myo=2), 30000)
    assert cap.modes == DENSE_MODES and cap.dense and "dense" in cap.reasons["modes"]
    given = choose_capacity([inputs["dense"]], FitOptions(myo=2, modes=25, max_points=5000), 30000)
    assert (given.modes, given.max_points, given.point_scale) == (25, 5000, 1.0)
    assert given.reasons["modes"] == given.reasons["points"] == "given" and given.stages == DEFAULT_STAGES


def test_many_sparse_planes_get_more_modes(ed):
    """9 short-axis planes of myocardium: the data pin 81 modes; 5 do not."""
    from meshrecon.fitting.capacity import MANY_PLANES, myocardial_planes
    from meshrecon.lv.phantoms import sax_stack

    nine, five = sax_stack(ed, n_slices=9, slice_spacing=9.0), sax_stack(ed, n_slices=5)
    assert myocardial_planes(nine, 2) == 9 >= MANY_PLANES > myocardial_planes(five, 2) == 5
    cap = choose_capacity([nine], FitOptions(myo=2), 5000)
    assert cap.modes == MANY_PLANES_MODES < DENSE_MODES and not cap.dense and "9 image planes with myocardium" in cap.reasons["modes"]
    assert choose_capacity([five], FitOptions(myo=2), 3000).modes == SPARSE_MODES


def test_the_vertex_quadrature_gets_a_finer_template_and_given_faces_are_kept(inputs):
    assert choose_faces(FitOptions(myo=2)) == (DEFAULT_FACES, f"{DEFAULT_FACES}: the default "
                                                              f"({VERTEX_QUADRATURE_FACES} with the vertex quadrature "
                                                              "or a dense volume)")
    faces, why = choose_faces(FitOptions(myo=2, occupancy="vertex"))
    assert faces == VERTEX_QUADRATURE_FACES and "sagitta" in why
    assert choose_faces(FitOptions(myo=2, occupancy="face"))[0] == DEFAULT_FACES
    assert choose_faces(FitOptions(myo=2, occupancy="vertex", faces=1500)) == (1500, "given")
    assert choose_faces(FitOptions(myo=2), dense=True)[0] == DENSE_FACES
    assert choose_faces(FitOptions(myo=2, faces=1500), dense=True) == (1500, "given")
    setup = fit_setup([inputs["sax"]], FitOptions(myo=2, cavity=1, rv=3, occupancy="vertex"))
    assert setup.options.faces == VERTEX_QUADRATURE_FACES and abs(setup.template.n_faces - 4000) < 100
    assert setup.capacity.reasons["faces"].startswith(f"{VERTEX_QUADRATURE_FACES}: the vertex quadrature")


def test_the_fit_uses_and_reports_its_capacity(inputs):
    setup = fit_setup([inputs["dense"]], FitOptions(myo=2, cavity=1, rv=3))
    cap = setup.capacity
    assert setup.options.modes == DENSE_MODES == setup.pre.basis.n_modes
    assert setup.options.faces == DENSE_FACES and abs(setup.template.n_faces - DENSE_FACES) < 100
    assert setup.options.max_points == cap.max_points == setup.samples.n_points
    assert cap.positives > POSITIVES_PER_SCALE and cap.point_scale > 1
    assert setup.options.stages == cap.stages
    rep = cap.report(4006)
    assert rep["faces"] == 4006 and rep["stage_points"] == [s.max_points for s in cap.stages]
    assert setup.samples.n_positive == cap.max_points // 2  # half the points positive


def test_bad_capacity_and_base_options_name_themselves():
    with pytest.raises(ValueError, match="max_points"):
        FitOptions(myo=2, max_points=10)
    with pytest.raises(ValueError, match="modes"):
        FitOptions(myo=2, modes=0)
    with pytest.raises(ValueError, match="base"):
        FitOptions(myo=2, base="tilted")
    assert FitOptions(myo=2).modes is None and FitOptions(myo=2).max_points is None  # chosen from the inputs


@pytest.mark.slow
def test_the_capacity_rule_gains_what_it_claims_on_the_dense_phantom(phantom_fit, truth):
    """The dense phantom with the chosen capacity (225 modes on 4 000 faces, 48 000 points) against 49 modes and
    16 000 points: 0.9868 against 0.9838 (2 mm truth). The points pay here; the modes pay on the real dense labels
    (``tests/evaluation/test_real.py``), and past 121 modes the smooth phantom loses a little (81 modes: 0.9891)."""
    from meshrecon.evaluation.metrics import mesh_dice
    from meshrecon.fitting import fit_labels

    chosen, vol = phantom_fit("dense")
    fixed = fit_labels(vol, FitOptions(myo=2, cavity=1, rv=3, modes=SPARSE_MODES, max_points=16000))
    assert fit_report(chosen)["capacity"]["modes"] == DENSE_MODES
    d_chosen, d_fixed = mesh_dice(chosen.V, chosen.F, truth, 2), mesh_dice(fixed.V, fixed.F, truth, 2)
    assert d_chosen >= 0.9818 and d_chosen >= d_fixed + 0.002, (d_chosen, d_fixed)
