
import numpy as np
import pytest

from meshrecon.ghd.harmonics import harmonic_basis
from meshrecon.viz import convergence_plot, mesh_figure, mode_gallery, overlay_panels, render_mesh, slice_overlay

PNG = b"\x89PNG\r\n\x1a\n"


def _png(path):
    with open(path, "rb") as fh:
        data = fh.read()
    assert data[:8] == PNG and len(data) > 3000
    return data


def test_render_mesh_with_a_field(tmp_path, template_small):
    t = template_small
    _png(render_mesh(t.V, t.F, tmp_path / "r.png", field=t.V[:, 2], title="height"))
    _png(render_mesh(t.V, t.F, tmp_path / "plain.png"))


def test_mode_gallery(tmp_path, template_small):
    b = harmonic_basis(template_small.V, template_small.F, n_modes=10)
    _png(mode_gallery(b, tmp_path / "modes.png", modes=range(1, 10)))


def test_convergence_plot_from_a_fit_report(tmp_path):
    rep = {"stages": [{"name": "a", "n_evals": 3, "history": [1.0, 0.5, 0.4]},
                      {"name": "b", "n_evals": 2, "history": [0.3, 0.2]}]}
    _png(convergence_plot(rep, tmp_path / "c.png"))


def test_slice_overlay_thins_many_slices(tmp_path, lv_phantom, template_small):
    vols, Vw = lv_phantom
    assert len(overlay_panels(vols, max_panels=4)) == 4
    assert len(overlay_panels(vols)) == vols[0].shape[2] + 1
    _png(slice_overlay(Vw, template_small.F, vols, tmp_path / "o.png", max_panels=6))


def test_overlay_panels_prefer_labelled_slices():
    from meshrecon.io.volumes import LabelVolume

    lab = np.zeros((8, 8, 40), np.int16)
    lab[2:5, 2:5, 15:25] = 1  # slices 15..24 labelled, the rest empty margin
    panels = overlay_panels([LabelVolume(lab, np.diag([1.0, 1.0, 2.0, 1.0]))], max_panels=6)
    assert len(panels) == 6 and all(15 <= k <= 24 for _, k in panels) and panels[0][1] == 15 and panels[-1][1] == 24
    few = overlay_panels([LabelVolume(lab, np.diag([1.0, 1.0, 2.0, 1.0]))], max_panels=12)  # more room than labels
    assert len(few) == 12 and few[0][1] == 0


def test_plotly_figure_and_field_validation(template_small):
    t = template_small
    fig = mesh_figure(t.V, t.F, field=t.V[:, 0])
    fig = mesh_figure(t.V + 100, t.F, fig=fig, opacity=0.5)
    assert len(fig.data) == 2 and fig.data[0].intensity is not None
    with pytest.raises(ValueError, match="one value per vertex"):
        mesh_figure(t.V, t.F, field=np.zeros(3))


def test_import_meshrecon_does_not_load_plotting():
    import subprocess
    import sys

    code = "import sys, meshrecon; print(any(m in sys.modules for m in ('matplotlib', 'plotly', 'open3d')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
