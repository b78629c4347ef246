import numpy as np
import pytest

from meshrecon.fitting.align import anatomical_frame, initial_pose
from meshrecon.ghd import GHDParams, ghd_vertices
from meshrecon.ghd.harmonics import harmonic_basis
from meshrecon.io.volumes import LabelVolume
from meshrecon.lv.phantoms import dense_stack, end_diastole, sax_stack
from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix


@pytest.mark.parametrize("kind", ["sax", "dense"])
def test_frame_recovers_axis_sense_and_septum(kind):
    ed = end_diastole()
    vol = sax_stack(ed) if kind == "sax" else dense_stack(ed, spacing=(2.0, 2.0, 2.0))
    fr = anatomical_frame([vol], myo=2, cavity=1, rv=3)
    assert fr.long_axis @ ed.long_axis > 0.99
    assert fr.septal @ ed.septal > 0.95
    base = (fr.base_centre - ed.centre) @ ed.long_axis
    assert -10 < base < 2


@pytest.mark.parametrize("angle", [0.0, 1.3, 2.8])
def test_any_orientation_including_flipped_axes(angle):
    R = rotation_matrix(quaternion_from_axis_angle([0.2, 1.0, -0.4], angle))
    ed = end_diastole(rotation=R, centre=np.array([-50.0, 30.0, 100.0]))
    sax = sax_stack(ed, n_slices=6, slice_spacing=12.0)
    A = sax.affine.copy()
    A[:3, 0] *= -1  # flipped voxel axis, negative determinant
    A[:3, 3] -= A[:3, 0] * (sax.shape[0] - 1)
    flipped = LabelVolume(sax.labels[::-1].copy(), A)
    fr = anatomical_frame([flipped], myo=2, cavity=1, rv=3)
    assert fr.long_axis @ ed.long_axis > 0.99 and fr.septal @ ed.septal > 0.95


def test_without_rv_or_cavity_notes_say_so():
    ed = end_diastole()
    vol = sax_stack(ed)
    fr = anatomical_frame([vol], myo=2)
    assert fr.long_axis @ ed.long_axis > 0.98
    assert any("arbitrary" in n for n in fr.notes)


def test_initial_pose_puts_the_template_on_the_labels(template_small):
    ed = end_diastole()
    vol = sax_stack(ed)
    fr = anatomical_frame([vol], myo=2, cavity=1, rv=3)
    q, s, t = initial_pose(template_small, fr)
    basis = harmonic_basis(template_small.V, template_small.F, n_modes=4)
    V = ghd_vertices(basis, GHDParams(np.zeros((4, 3)), q, s, t))
    X = ed.to_local(V)
    assert 0.8 < s < 1.0  # the phantom is a little smaller than the template
    assert abs(X[:, 2].max()) < 8.0  # base near the base plane
    assert np.abs(X[:, :2].mean(axis=0)).max() < 3.0  # centred on the axis


def test_too_few_voxels():
    vol = LabelVolume(np.zeros((5, 5, 5), int), np.eye(4))
    vol.labels[2, 2, 2] = 2
    with pytest.raises(ValueError, match="too few"):
        anatomical_frame([vol], myo=2)
