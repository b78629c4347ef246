"""Pictures of fits: slice overlays (matplotlib). Imported on use; ``import meshrecon``
never loads matplotlib."""

from .overlay import overlay_panels, slice_overlay

__all__ = ["overlay_panels", "slice_overlay"]
