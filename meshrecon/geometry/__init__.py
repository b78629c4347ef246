"""Differentiable geometry of triangle meshes: forward maps and vector-Jacobian products.

Every differentiable map ``x = f(V, F)`` comes with ``f_vjp(V, F, g)`` returning the
``(n, 3)`` gradient of ``<g, f(V, F)>`` with respect to ``V``, so later terms chain
through them by hand.
"""

from .angles import GOOD_ANGLE_RANGE_DEG, good_angle_ratio, triangle_angles, triangle_angles_vjp
from .edges import edge_lengths, edge_lengths_vjp, mesh_edges
from .faces import (
    face_area_vectors,
    face_area_vectors_vjp,
    face_areas,
    face_areas_vjp,
    face_centroids,
    face_centroids_vjp,
    face_normals,
    face_normals_vjp,
    scatter_corners,
    surface_points,
)
from .vertices import (
    barycentric_areas,
    barycentric_areas_vjp,
    mixed_voronoi_areas,
    mixed_voronoi_areas_vjp,
    vertex_area_vectors,
    vertex_normals,
    vertex_normals_vjp,
)
from .volume import enclosed_volume, enclosed_volume_vjp

__all__ = [
    "GOOD_ANGLE_RANGE_DEG",
    "good_angle_ratio",
    "triangle_angles",
    "triangle_angles_vjp",
    "edge_lengths",
    "edge_lengths_vjp",
    "mesh_edges",
    "face_area_vectors",
    "face_area_vectors_vjp",
    "face_areas",
    "face_areas_vjp",
    "face_centroids",
    "face_centroids_vjp",
    "face_normals",
    "face_normals_vjp",
    "scatter_corners",
    "surface_points",
    "barycentric_areas",
    "barycentric_areas_vjp",
    "mixed_voronoi_areas",
    "mixed_voronoi_areas_vjp",
    "vertex_area_vectors",
    "vertex_normals",
    "vertex_normals_vjp",
    "enclosed_volume",
    "enclosed_volume_vjp",
]
