"""The fit's input check: every refusal names the input, what was expected and what was found."""

import pytest

from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.io.volumes import LabelVolume
from meshrecon.lv.phantoms import lax_slice, sax_stack


def test_the_fit_refuses_an_absent_label_one_slice_a_wall_at_the_border_and_disjoint_inputs(ed):
    sax = sax_stack(ed, n_slices=5)
    with pytest.raises(ValueError, match=r"--myo: label value 7 not present in any input; values found: .*0, 1, 2, 3"):
        fit_labels([sax], FitOptions(myo=7))
    one = LabelVolume(sax.labels[:, :, 2:3].copy(), sax.affine)
    with pytest.raises(ValueError, match="at least two"):
        fit_labels([one], FitOptions(myo=2))
    cut = LabelVolume(sax.labels[25:, :, :].copy(), sax.affine)
    with pytest.raises(ValueError, match="touches the field-of-view border"):
        fit_labels([cut], FitOptions(myo=2))
    A = lax_slice(ed).affine.copy()
    A[:3, 3] += 500.0
    with pytest.raises(ValueError, match="do not overlap"):
        fit_labels([sax, LabelVolume(lax_slice(ed).labels, A)], FitOptions(myo=2))
    with pytest.raises(ValueError, match="must differ"):
        FitOptions(myo=2, cavity=2)
    with pytest.raises(ValueError, match="optimizer"):
        FitOptions(myo=2, optimizer="adam")
    with pytest.raises(ValueError, match="not a valid closed surface"):
        import tempfile, os
        from meshrecon.io.meshes import write_mesh
        from meshrecon.lv.template import lv_template

        t = lv_template(800)
        d = tempfile.mkdtemp()
        write_mesh(os.path.join(d, "holey.obj"), t.V, t.F[5:])
        fit_labels([sax], FitOptions(myo=2, template=os.path.join(d, "holey.obj")))
