"""Fits of the template to a target mesh (Chamfer distance): the objectives gradient-checked, a fit that converges."""

import numpy as np

import _meshes
from meshrecon.fitting.mesh_fit import mesh_fit_objective
from meshrecon.testing import check_gradient

FD = dict(rel_step=1e-7, taylor_rel_step=1e-4, full=False, n_directions=4)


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


def test_mesh_to_mesh_chamfer_fit_ghd_beats_vertex_wise():
    from meshrecon.fitting import fit_mesh
    from meshrecon.geometry import good_angle_ratio
    from meshrecon.lv.template import LVShape, lv_template

    t = lv_template(1500)
    target = lv_template(2500, LVShape(endo_radius=24, endo_length=62, epi_radius=32, epi_length=69, base_height=12))
    TV = target.V * np.array([1.0, 1.1, 1.0])
    Vg, rg = fit_mesh(t, TV, target.F, n_modes=36, maxeval=100)
    Vc, rc = fit_mesh(t, TV, target.F, model="coord", maxeval=100)
    assert rg.fun < 0.05 and rg.fun < rc.fun  # GHD converges further with the same budget (paper Fig. 4)
    assert good_angle_ratio(Vg, t.F) >= 0.95
