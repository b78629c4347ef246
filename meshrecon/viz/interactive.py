"""Interactive 3-D in notebooks without a GPU: plotly ``Mesh3d`` figures."""

from __future__ import annotations

import numpy as np

__all__ = ["mesh_figure"]


def mesh_figure(V, F, field=None, name: str = "mesh", colorscale: str = "RdBu_r", opacity: float = 1.0, fig=None):
    """A plotly figure of a mesh, coloured by any per-vertex field (distance, thickness,
    displacement, strain). Pass ``fig`` to add a second mesh to an existing figure."""
    import plotly.graph_objects as go

    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    kw = {}
    if field is not None:
        f = np.asarray(field, float)
        if f.shape != (V.shape[0],):
            raise ValueError(f"field: expected one value per vertex ({V.shape[0]}), got shape {f.shape}")
        kw = dict(intensity=f, colorscale=colorscale, showscale=True)
    else:
        kw = dict(color="indianred")
    trace = go.Mesh3d(x=V[:, 0], y=V[:, 1], z=V[:, 2], i=F[:, 0], j=F[:, 1], k=F[:, 2], name=name,
                      opacity=opacity, flatshading=False, **kw)
    if fig is None:
        fig = go.Figure()
        fig.update_layout(scene=dict(aspectmode="data", xaxis_title="x (mm)", yaxis_title="y (mm)",
                                     zaxis_title="z (mm)"), margin=dict(l=0, r=0, t=30, b=0))
    fig.add_trace(trace)
    return fig
