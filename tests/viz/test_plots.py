"""Matplotlib figures: a mesh with a field, the mode gallery, a fit's convergence."""

from meshrecon.ghd.harmonics import harmonic_basis
from meshrecon.viz import convergence_plot, mode_gallery, render_mesh

from _png import read_png


def test_render_mesh_with_a_field(tmp_path, template_small):
    t = template_small
    read_png(render_mesh(t.V, t.F, tmp_path / "r.png", field=t.V[:, 2], title="height"))
    read_png(render_mesh(t.V, t.F, tmp_path / "plain.png"))


def test_mode_gallery(tmp_path, template_small):
    b = harmonic_basis(template_small.V, template_small.F, n_modes=10)
    read_png(mode_gallery(b, tmp_path / "modes.png", modes=range(1, 10)))


def test_convergence_plot_from_a_fit_report(tmp_path):
    rep = {"stages": [{"name": "a", "n_evals": 3, "history": [1.0, 0.5, 0.4]},
                      {"name": "b", "n_evals": 2, "history": [0.3, 0.2]}]}
    read_png(convergence_plot(rep, tmp_path / "c.png"))
