"""Plotly figures of a mesh, and their fields checked."""

import numpy as np
import pytest

from meshrecon.viz import mesh_figure


def test_plotly_figure_and_field_validation(template_small):
    t = template_small
    fig = mesh_figure(t.V, t.F, field=t.V[:, 0])
    fig = mesh_figure(t.V + 100, t.F, fig=fig, opacity=0.5)
    assert len(fig.data) == 2 and fig.data[0].intensity is not None
    with pytest.raises(ValueError, match="one value per vertex"):
        mesh_figure(t.V, t.F, field=np.zeros(3))
