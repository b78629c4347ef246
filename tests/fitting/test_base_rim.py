"""The template's basal rim: the field that tilts and lifts it, its start on a base plane."""

import numpy as np
import pytest

from meshrecon.fitting.align import anatomical_frame
from meshrecon.fitting.base_plane import base_plane
from meshrecon.fitting.base_rim import TAPER, base_field, initial_lift, rim_radius, rim_vertices
from meshrecon.lv.phantoms import realistic_case


@pytest.fixture(scope="module")
def case():
    return realistic_case(2)  # base tilted 20 degrees, 6 planes 14.7 mm apart, 4 long-axis planes


def test_base_field_tapers_to_the_apex(template_small):
    t = template_small
    B = base_field(t)
    assert B.shape == (3, t.n_vertices, 3)
    z = t.V @ t.anatomy.long_axis
    rim = rim_vertices(t)
    np.testing.assert_allclose(B[0, rim] @ t.anatomy.long_axis, 1.0)  # the height lifts the whole rim by 1 mm
    lift = base_field(t, taper=1.0)[0] @ t.anatomy.long_axis  # linear from the apex (0) to the base (1)
    np.testing.assert_allclose(lift, 1.0 + z / -z.min(), atol=1e-12)
    np.testing.assert_allclose(B, base_field(t, taper=TAPER))
    assert not base_field(t, taper=0.5)[:, z < 0.5 * z.min() - 1e-9].any()  # nothing moves below a shorter taper
    assert np.allclose(np.cross(B.reshape(-1, 3), t.anatomy.long_axis), 0.0)  # only along the axis
    tilt = B[1, rim] @ t.anatomy.long_axis  # the septal tilt: +-1 mm at the rim's radius
    x = (t.V[rim] - t.anatomy.base_centre) @ t.anatomy.septal
    np.testing.assert_allclose(tilt, x / rim_radius(t), atol=1e-12)
    assert np.abs(tilt).max() == pytest.approx(1.0, rel=0.15)
    with pytest.raises(ValueError, match="taper"):
        base_field(t, taper=0.0)


def test_initial_lift_takes_the_planes_slopes(template_small, case):
    vols = [case["sax"]] + case["lax"]
    plane = base_plane(vols, anatomical_frame(vols, 2, 1, 3), 2)
    lift = initial_lift(template_small, plane)
    np.testing.assert_allclose(lift[1:], plane.slopes * rim_radius(template_small))
    assert lift[0] == 0.0 and not initial_lift(template_small, None).any()
