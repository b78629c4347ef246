"""Cause E of the hostile trial: plausible mistakes are caught instead of giving confident wrong numbers."""

import json

import numpy as np
import pytest

from meshrecon.evaluation.baselines import marching_cubes_mesh
from meshrecon.io.meshes import write_mesh
from meshrecon.io.volumes import read_labels
from meshrecon.lv.template import lv_template

from _cli import LABELS, SAMPLES, mk, one_line_error, run


@pytest.fixture(scope="module")
def truth_mesh(tmp_path_factory):
    truth = read_labels(SAMPLES["ed_dense_truth"])
    V, F = marching_cubes_mesh(truth, 2)
    folder = tmp_path_factory.mktemp("meshes")
    write_mesh(folder / "out.ply", V, F)
    write_mesh(folder / "in.ply", V, F[:, ::-1])
    return folder


def test_inward_facing_mesh_is_evaluated_reversed_with_a_note(truth_mesh, capsys):
    args = ["--truth", SAMPLES["ed_dense_truth"], "--label", "2", "--points", "2000"]
    rc, out, err = run(["evaluate", truth_mesh / "out.ply", *args], capsys)
    assert rc == 0
    good = json.loads(out)
    rc, out, err = run(["evaluate", truth_mesh / "in.ply", *args], capsys)
    assert rc == 0 and "warning: the mesh's faces point inward" in err
    rep = json.loads(out)
    assert rep["dice_3d"] == pytest.approx(good["dice_3d"]) and rep["dice_3d"] > 0.9
    assert rep["notes"] and "reversed" in rep["notes"][0]


def test_single_slice_truth_is_not_a_3d_truth(tmp_path, truth_mesh, capsys):
    def one_slice(d, A):
        d[..., :2] = 0
        d[..., 3:] = 0
        return d, A

    t = mk(tmp_path / "one.nii.gz", one_slice)
    rc, out, err = run(["evaluate", truth_mesh / "out.ply", "--truth", t, "--label", "2"], capsys)
    assert rc == 2
    line = one_line_error(err, "evaluate")
    assert "one.nii.gz: label 2 occupies 1 image plane(s) along axis 2" in line and "--slices" in line


def test_slices_far_from_the_mesh_are_refused(tmp_path, truth_mesh, capsys):
    def far(d, A):
        A[:3, 3] += 10000.0
        return d, A

    s = mk(tmp_path / "far.nii.gz", far, name="ed_lax_4ch")
    rc, out, err = run(["evaluate", truth_mesh / "out.ply", "--truth", SAMPLES["ed_dense_truth"], "--label", "2",
                        "--slices", s], capsys)
    assert rc == 2
    line = one_line_error(err, "evaluate")
    assert "far.nii.gz: none of its 1 image plane(s) passes through the mesh" in line and "world frame" in line


def _fit_folder(folder, scale):
    t = lv_template(800)
    folder.mkdir()
    write_mesh(folder / "mesh.ply", t.V * scale, t.F, {"region": t.vertex_regions})
    return folder


def test_clinical_refuses_swapped_and_identical_phases(tmp_path, capsys):
    big, small = _fit_folder(tmp_path / "big", 1.0), _fit_folder(tmp_path / "small", 0.9)
    rc, out, err = run(["clinical", "--ed", small, "--es", big], capsys)
    assert rc == 2
    assert "is smaller than end-systole" in one_line_error(err, "clinical") and "swapped" in err
    rc, out, err = run(["clinical", "--ed", big, "--es", big], capsys)
    assert rc == 2 and "both name" in one_line_error(err, "clinical")
    twin = tmp_path / "twin"
    _fit_folder(twin, 1.0)
    rc, out, err = run(["clinical", "--ed", big, "--es", twin], capsys)
    assert rc == 2 and "the two meshes are identical" in one_line_error(err, "clinical")
    rc, out, err = run(["clinical", "--ed", big, "--es", small], capsys)
    assert rc == 0 and json.loads(out)["ef_pct"] > 0


@pytest.mark.slow
def test_modes_beyond_the_template_are_reported(tmp_path, capsys):
    out = tmp_path / "o"
    rc, stdout, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--faces", "500", "--modes", "400", "--out", out],
                          capsys)
    assert rc == 0, err
    rep = json.loads((out / "report.json").read_text())
    used = rep["modes_used"]
    assert used < 400 and rep["options"]["modes"] == 400
    assert "modes: 400 requested" in err and f"using {used}" in err
    assert any(f"using {used}" in w for w in rep["warnings"])
    assert np.load(out / "params.npz")["phi"].shape == (used, 3)


def test_clinical_refuses_an_unreadable_parameter_file(tmp_path, capsys):
    big, small = _fit_folder(tmp_path / "big", 1.0), _fit_folder(tmp_path / "small", 0.9)
    (big / "params.npz").write_bytes(b"not an npz")
    rc, out, err = run(["clinical", "--ed", big, "--es", small], capsys)
    assert rc == 2 and "params.npz: not a readable fit parameter file" in one_line_error(err, "clinical")
