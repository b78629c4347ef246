"""Child process of :mod:`meshrecon.viz.offscreen`: render one scene with Open3D.

Run as ``python -m meshrecon.viz._offscreen_worker SCENE.npz IMAGE.npy``. The scene file
holds the mesh (``V``, ``F``, per-vertex ``colors``), the image size, the supersampling
factor, the background and one camera (``eye``, ``centre``, ``up``, ``fov``) per view; the
image file receives the ``(views, height, width, 3)`` uint8 renders. Rendering lives in
its own process because Open3D's Filament engine can hang or abort on a machine without
a usable Vulkan/EGL driver, and a notebook kernel must survive that.
"""

from __future__ import annotations

import sys

import numpy as np

#: Meshes are subdivided to at least this many triangles before drawing (see ``render``).
MIN_TRIANGLES = 6000


def _downsample(img: np.ndarray, k: int) -> np.ndarray:
    """Average ``k x k`` pixel blocks (the supersampling anti-aliasing)."""
    if k == 1:
        return img
    h, w = img.shape[0] // k, img.shape[1] // k
    blocks = img[: h * k, : w * k].astype(np.float64).reshape(h, k, w, k, 3)
    return np.clip(np.rint(blocks.mean(axis=(1, 3))), 0, 255).astype(np.uint8)


def render(scene: dict) -> np.ndarray:
    import open3d as o3d

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    rendering = o3d.visualization.rendering
    k = int(scene["supersample"])
    width, height = int(scene["width"]), int(scene["height"])
    renderer = rendering.OffscreenRenderer(width * k, height * k)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(scene["V"]),
                                     o3d.utility.Vector3iVector(scene["F"].astype(np.int32)))
    mesh.vertex_colors = o3d.utility.Vector3dVector(scene["colors"])
    # Measured on Mesa's llvmpipe: a mesh of ~2000 triangles or fewer can take minutes to
    # draw (a tetrahedron: seconds for 64 x 64 pixels), one of 3000 or more a fraction of a
    # second, whatever the image size. Midpoint subdivision leaves the shape and the
    # (linearly interpolated) colours unchanged and gets past that.
    while len(mesh.triangles) < MIN_TRIANGLES:
        mesh = mesh.subdivide_midpoint(1)
    mesh.compute_vertex_normals()
    material = rendering.MaterialRecord()
    material.shader = "defaultLit"
    renderer.scene.add_geometry("mesh", mesh, material)
    renderer.scene.set_background(np.append(scene["background"], 1.0).astype(np.float32))
    renderer.scene.scene.enable_indirect_light(True)
    renderer.scene.scene.set_indirect_light_intensity(float(scene["ambient"]))
    view = renderer.scene.view
    # Each of these multiplies the cost of a frame on a software rasterizer (llvmpipe):
    # all on, an 800 x 600 frame takes minutes; off, a fraction of a second. The
    # supersampling above replaces the anti-aliasing; tone mapping would wash out the
    # colour maps, so post-processing is off too.
    view.set_post_processing(False)
    view.set_shadowing(False)
    view.set_ambient_occlusion(False)
    view.set_antialiasing(False)
    images = []
    for eye, centre, up in zip(scene["eye"], scene["centre"], scene["up"]):
        renderer.setup_camera(float(scene["fov"]), centre.astype(np.float32), eye.astype(np.float32),
                              up.astype(np.float32))
        # a head light, a little above the camera, so what faces the viewer is lit
        d = centre - eye + 0.35 * np.linalg.norm(centre - eye) * -up
        renderer.scene.scene.set_sun_light((d / np.linalg.norm(d)).astype(np.float32), [1.0, 1.0, 1.0],
                                           float(scene["light"]))
        images.append(_downsample(np.asarray(renderer.render_to_image())[..., :3], k))
    return np.stack(images)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m meshrecon.viz._offscreen_worker SCENE.npz IMAGE.npy", file=sys.stderr)
        return 2
    with np.load(argv[0]) as z:
        scene = {key: z[key] for key in z.files}
    np.save(argv[1], render(scene))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
