"""The biventricular phantom's planes, shared by the tests of both ventricles."""

from meshrecon.lv.phantoms import lax_slice, sax_stack

#: The phantom's planes: a 10 mm short-axis stack and two long-axis planes, wide enough for the RV.
FOV_MM = 170.0


def phantom_inputs(ph):
    """A 10-slice short-axis stack 10 mm apart and the 4ch and 2ch planes of ``ph``."""
    return [sax_stack(ph, n_slices=10, slice_spacing=10.0, fov=FOV_MM), lax_slice(ph, "4ch", fov=FOV_MM),
            lax_slice(ph, "2ch", fov=FOV_MM)]
