"""Planes a fit has lost: found on a mesh moved off a real stack's wall, and a fit that lost one refitted."""

import numpy as np
import pytest

from meshrecon.dvs.sampling import slice_axis
from meshrecon.evaluation.baselines import mask_surface
from meshrecon.fitting.lost_planes import LOST_PLANE_COVER, describe_lost, lost_planes, missing_wall
from meshrecon.io.volumes import read_labels

from _real import REAL

PATIENT = REAL / "bivme_patient1"


@pytest.fixture(scope="module")
def solid_and_stack():
    """The real patient's ED LV (wall and cavity) as one closed surface, and its own 6-plane stack."""
    truth = read_labels(PATIENT / "truth_F24.nii.gz")
    V, F = mask_surface(np.isin(truth.labels, (1, 2)).astype(float), truth.affine, level=0.5)
    return V, F, read_labels(PATIENT / "F24_sax6_lax5" / "input0.nii.gz")


def test_a_mesh_that_holds_the_wall_loses_no_plane(solid_and_stack):
    V, F, stack = solid_and_stack
    assert lost_planes(V, F, [stack], 2) == []


def test_planes_whose_wall_the_mesh_does_not_reach_are_lost(solid_and_stack):
    V, F, stack = solid_and_stack
    ax = slice_axis(stack)
    step = stack.affine[:3, ax]  # from one plane to the next, in mm
    lost = lost_planes(V + 2.0 * step, F, [stack], 2)  # the solid two planes (35 mm) along the stack
    walls = np.unique(stack.indices_of(2)[:, ax])
    got = [d["slice"] for d in lost]
    # the planes left behind (the third keeps 10 % of its wall inside: the heart narrows along the stack)
    assert len(got) >= 2 and got == list(walls[:len(got)]) and walls[-1] not in got, lost
    assert all(d["covered"] < LOST_PLANE_COVER and d["wall_pixels"] > 300 and d["input"] == 0 for d in lost)
    assert missing_wall(lost) > 0.9 * sum(d["wall_pixels"] for d in lost) and missing_wall([]) == 0.0
    assert describe_lost(lost[:1], [stack]).startswith(f"input {stack.name} plane {walls[0]} (")
