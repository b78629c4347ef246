"""A fit folder read back: what write_fit_outputs wrote, through the one reader of the format."""

import numpy as np
import pytest

from meshrecon.fitting import FitOptions, Stage, fit_labels
from meshrecon.io.meshes import write_mesh
from meshrecon.lv.phantoms import sax_stack
from meshrecon.outputs import read_fit_folder, write_fit_outputs

FAST = (Stage("pose", 0, 4.0, 2000, 10), Stage("ghd-9", 9, 2.0, 3000, 10))


def test_a_fit_folder_reads_back_what_was_written(ed, tmp_path):
    vols = [sax_stack(ed, n_slices=5)]
    r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, stages=FAST))
    write_fit_outputs(r, vols, tmp_path / "fit", overlay=False, page=None)
    f = read_fit_folder(tmp_path / "fit", need_regions="a test")
    assert np.allclose(f.V, r.V, atol=1e-5) and np.array_equal(f.F, r.F)  # PLY stores float32
    assert np.array_equal(f.regions, r.template.vertex_regions)
    q, s, t = f.pose
    assert np.allclose(q, r.params.q) and s == pytest.approx(r.params.s) and np.allclose(t, r.params.t)
    tpl = f.template()
    assert tpl is not None and np.array_equal(tpl.F, r.F) and np.allclose(tpl.V, r.template.V)


def test_a_folder_that_is_no_fit_is_named(template_small, tmp_path):
    with pytest.raises(ValueError, match="expected a fit folder .*found no mesh.ply"):
        read_fit_folder(tmp_path)
    write_mesh(tmp_path / "mesh.ply", template_small.V, template_small.F)
    with pytest.raises(ValueError, match="has no vertex 'region' property; clinical measures need a meshrecon fit"):
        read_fit_folder(tmp_path, need_regions="clinical measures")
    f = read_fit_folder(tmp_path)
    assert f.regions is None and f.params is None and f.pose is None and f.template() is None
    (tmp_path / "params.npz").write_bytes(b"not an npz")
    with pytest.raises(ValueError, match="params.npz: not a readable fit parameter file"):
        read_fit_folder(tmp_path)
