"""Pictures of fits, imported on use (``import meshrecon`` never loads matplotlib or plotly).

* :func:`slice_overlay`: every input slice with its labels and the mesh contour.
* :func:`render_mesh`, :func:`mode_gallery`, :func:`convergence_plot`: static PNGs
  (matplotlib, CPU only).
* :func:`mesh_figure`: interactive plotly figure coloured by a per-vertex field.
* :func:`render_offscreen`: Open3D off-screen renders (headless with Mesa's software
  Vulkan); :func:`rendering_status` says whether that works here and, if not, why;
  :func:`render_png` falls back to matplotlib where it does not.
"""

from .interactive import mesh_figure
from .overlay import overlay_panels, slice_overlay
from .offscreen import RenderingUnavailable, render_offscreen, render_png, rendering_status
from .plots import convergence_plot, mode_gallery, render_mesh

__all__ = ["overlay_panels", "slice_overlay", "render_mesh", "mode_gallery", "convergence_plot", "mesh_figure",
           "render_offscreen", "render_png", "rendering_status", "RenderingUnavailable"]
