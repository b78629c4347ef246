"""Off-screen mesh renders with Open3D (Filament), safe on headless machines.

Open3D's :class:`~open3d.visualization.rendering.OffscreenRenderer` draws with Filament on
Vulkan (or EGL). On a Linux machine without a GPU it works with Mesa's software drivers
(Debian/Ubuntu packages ``libvulkan1 mesa-vulkan-drivers``, installed by ``./setup.sh``),
but where no driver is usable it may hang or abort the process instead of raising. So
every render runs in a child process (:mod:`meshrecon.viz._offscreen_worker`) with a
timeout: a failure becomes a :class:`RenderingUnavailable` that says what to install, and
``import meshrecon`` or a notebook kernel never goes down with it.

Two measured facts shape the renderer settings: on Mesa's llvmpipe, Filament's shadows,
ambient occlusion and anti-aliasing each add seconds to a frame and together make an
800 x 600 frame take minutes; with all three off a frame takes well under a second. The
worker turns them (and tone mapping, which would wash out colour maps) off and
anti-aliases by supersampling instead.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from .._validate import as_choice, as_finite_array, as_mesh, as_positive_float
from ..io.atomic import atomic_path

__all__ = [
    "RenderingUnavailable",
    "RENDERING_HINT",
    "render_offscreen",
    "render_png",
    "rendering_status",
    "vertex_colors",
    "view_cameras",
]

#: What to do when Open3D cannot render here.
RENDERING_HINT = (
    "Open3D renders off-screen with Filament on Vulkan or EGL; on a headless Linux machine this needs "
    "Mesa's software drivers, Debian/Ubuntu packages libvulkan1 and mesa-vulkan-drivers "
    "(apt-get install libvulkan1 mesa-vulkan-drivers; ./setup.sh installs them). "
    "meshrecon.viz.render_mesh draws the same views with matplotlib on any machine."
)
#: The module run in the child process.
WORKER_MODULE = "meshrecon.viz._offscreen_worker"
_DEFAULT_TIMEOUT_S = 120.0
#: Renderers of :func:`render_png`.
BACKENDS = ("auto", "open3d", "matplotlib")
_STATUS: dict = {}


class RenderingUnavailable(RuntimeError):
    """Open3D could not render off-screen on this machine (the message says why and what to install)."""


def _timeout(timeout) -> float:
    if timeout is None:
        timeout = os.environ.get("MESHRECON_RENDER_TIMEOUT", _DEFAULT_TIMEOUT_S)
        try:
            timeout = float(timeout)
        except ValueError:
            raise ValueError(f"MESHRECON_RENDER_TIMEOUT: expected seconds, got {timeout!r}") from None
    return as_positive_float(timeout, "timeout")


def field_colour_map(field, cmap: str | None = None):
    """``(cmap, clim)`` for a per-vertex field: a field of labels (integers 0-9, such as the template's
    regions) gets ``tab10`` over 0..9, one categorical colour per value; anything else ``cmap`` (default
    ``coolwarm``) over its range. A given ``cmap`` is always kept."""
    if cmap is not None or field is None:
        return cmap or "coolwarm", None
    values = np.unique(np.asarray(field, float))
    if values.size <= 10 and np.all(values == np.round(values)) and values.min() >= 0 and values.max() <= 9:
        return "tab10", (0.0, 9.0)
    return "coolwarm", None


def vertex_colors(n_vertices: int, field=None, cmap: str = "coolwarm", clim=None,
                  color=(0.85, 0.55, 0.5)) -> np.ndarray:
    """Per-vertex RGB in [0, 1]: a colour map of ``field`` over ``clim``, or one ``color``."""
    if field is None:
        rgb = as_finite_array(color, "color", shape=(3,))
        if rgb.min() < 0 or rgb.max() > 1:
            raise ValueError(f"color: expected RGB values in [0, 1], got {tuple(rgb)}")
        return np.tile(rgb, (n_vertices, 1))
    f = np.asarray(field, dtype=np.float64)
    if f.shape != (n_vertices,):
        raise ValueError(f"field: expected one value per vertex ({n_vertices}), got shape {f.shape}")
    f = as_finite_array(f, "field", shape=(n_vertices,))
    import matplotlib
    import matplotlib.colors as mcolors

    lo, hi = clim if clim is not None else (float(f.min()), float(f.max()))
    if not hi > lo:
        hi = lo + 1.0
    return np.asarray(matplotlib.colormaps[cmap](mcolors.Normalize(lo, hi, clip=True)(f))[:, :3], dtype=np.float64)


def view_cameras(V, views=((15.0, -60.0),), up=None, fov: float = 30.0):
    """Cameras looking at the mesh's bounding sphere from ``(elevation, azimuth)`` in degrees.

    Elevation is measured from the plane perpendicular to ``up`` (default world +z,
    superior in RAS scanner coordinates), azimuth about ``up`` from world +x, as in
    matplotlib's ``view_init``. The distance fits the bounding sphere in the vertical
    field of view ``fov``.

    Returns
    -------
    eye, centre, up : (views, 3) float ndarrays
    """
    V = as_finite_array(V, "V", shape=(None, 3))
    u = np.array([0.0, 0.0, 1.0]) if up is None else as_finite_array(up, "up", shape=(3,))
    if np.linalg.norm(u) == 0:
        raise ValueError("up: expected a non-zero direction, got (0, 0, 0)")
    u = u / np.linalg.norm(u)
    e1 = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = e1 - (e1 @ u) * u
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    lo, hi = V.min(axis=0), V.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(float(np.linalg.norm(V - centre, axis=1).max()), 1e-9)
    distance = 1.08 * radius / np.sin(np.radians(fov) / 2)
    eyes, ups = [], []
    for elev, azim in views:
        el, az = np.radians(float(elev)), np.radians(float(azim))
        d = np.cos(el) * np.cos(az) * e1 + np.cos(el) * np.sin(az) * e2 + np.sin(el) * u
        eyes.append(centre + distance * d)
        # the camera's up: ``up`` made perpendicular to the view direction
        cu = u - (u @ d) * d
        ups.append(cu / np.linalg.norm(cu) if np.linalg.norm(cu) > 1e-9 else e1)
    n = len(eyes)
    return np.array(eyes), np.tile(centre, (n, 1)), np.array(ups)


def _run_worker(scene: dict, timeout: float) -> np.ndarray:
    with tempfile.TemporaryDirectory(prefix="meshrecon-render-") as tmp:
        scene_path, image_path = os.path.join(tmp, "scene.npz"), os.path.join(tmp, "image.npy")
        np.savez(scene_path, **scene)
        cmd = [sys.executable, "-m", WORKER_MODULE, scene_path, image_path]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise RenderingUnavailable(
                f"Open3D off-screen rendering did not finish within {timeout:g} s (a renderer that hangs "
                f"usually means no usable Vulkan/EGL driver). {RENDERING_HINT}") from None
        if proc.returncode != 0 or not os.path.exists(image_path):
            tail = "\n".join((proc.stderr or "").strip().splitlines()[-6:])
            raise RenderingUnavailable(
                f"Open3D off-screen rendering failed (exit code {proc.returncode}): {tail or 'no message'}. "
                f"{RENDERING_HINT}")
        return np.load(image_path)


def render_offscreen(V, F, path=None, field=None, cmap: str = "coolwarm", clim=None, color=(0.85, 0.55, 0.5),
                     views=((15.0, -60.0), (15.0, 30.0)), width: int = 480, height: int = 400,
                     supersample: int = 2, background=(1.0, 1.0, 1.0), up=None, fov: float = 30.0,
                     light: float = 90000.0, ambient: float = 20000.0, timeout: float | None = None) -> np.ndarray:
    """Render a mesh with Open3D off-screen, one panel per view, optionally to a PNG.

    Parameters
    ----------
    V, F : mesh (world mm).
    path : str, optional
        PNG to write (atomically); the panels side by side.
    field : (n,) array, optional
        Per-vertex values coloured by ``cmap`` over ``clim`` (default: their range), e.g.
        distance to the truth, wall thickness, displacement or strain.
    color : RGB in [0, 1]
        Colour of the mesh when there is no field.
    views : sequence of (elevation, azimuth) in degrees
        See :func:`view_cameras`.
    width, height : int
        Size of one panel in pixels.
    supersample : int
        Render ``supersample`` times larger and average down (anti-aliasing).
    light, ambient : float
        Intensities (Filament's units) of the head light and the image-based ambient light.
    timeout : float, optional
        Seconds before giving up (default ``$MESHRECON_RENDER_TIMEOUT`` or 120).

    Returns
    -------
    (height, width * len(views), 3) uint8 ndarray

    Raises
    ------
    RenderingUnavailable
        Open3D cannot render here (no driver, a hang, a crash or a blank image); the message
        names the packages to install.
    """
    V, F = as_mesh(V, F)
    if not views:
        raise ValueError("views: expected at least one (elevation, azimuth) pair, got none")
    for name, value, lo, hi in (("width", width, 16, 8192), ("height", height, 16, 8192), ("supersample", supersample, 1, 4)):
        if int(value) != value or not lo <= value <= hi:
            raise ValueError(f"{name}: expected an integer in [{lo}, {hi}], got {value!r}")
    bg = as_finite_array(background, "background", shape=(3,))
    eye, centre, cam_up = view_cameras(V, views, up, fov)
    scene = {
        "V": V, "F": F, "colors": vertex_colors(V.shape[0], field, cmap, clim, color),
        "width": int(width), "height": int(height), "supersample": int(supersample), "background": bg,
        "eye": eye, "centre": centre, "up": cam_up, "fov": float(fov),
        "light": float(light), "ambient": float(ambient),
    }
    images = _run_worker(scene, _timeout(timeout))
    expected = (len(views), int(height), int(width), 3)
    if images.shape != expected or images.dtype != np.uint8:
        raise RenderingUnavailable(f"Open3D returned images of shape {images.shape} ({images.dtype}), expected "
                                   f"{expected} uint8. {RENDERING_HINT}")
    bg8 = np.rint(np.clip(bg, 0, 1) * 255)
    for i, img in enumerate(images):
        if np.all(np.abs(img.astype(float) - bg8).max(axis=-1) <= 2):
            raise RenderingUnavailable(f"Open3D returned a blank image for view {i} {tuple(views[i])} (every pixel is "
                                       f"the background). {RENDERING_HINT}")
    picture = np.concatenate(list(images), axis=1)
    if path is not None:
        import matplotlib.image

        path = os.fspath(path)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                matplotlib.image.imsave(fh, picture, format="png")
    return picture


def render_png(V, F, path, field=None, cmap: str = "coolwarm", views=((15.0, -60.0), (15.0, 30.0)),
               width: int = 480, height: int = 400, backend: str = "auto", clim=None) -> dict:
    """Render a mesh to a PNG with Open3D, or with matplotlib where Open3D cannot render.

    ``backend="auto"`` tries :func:`render_offscreen` and falls back to
    :func:`meshrecon.viz.render_mesh` on :class:`RenderingUnavailable`; ``"open3d"`` raises
    it instead; ``"matplotlib"`` does not try Open3D.

    Returns
    -------
    dict
        ``backend`` (``"open3d"`` or ``"matplotlib"``) and, after a fallback, ``note``
        (why Open3D could not render).
    """
    as_choice(backend, "backend", BACKENDS)
    note = None
    if backend != "matplotlib":
        try:
            render_offscreen(V, F, path, field=field, cmap=cmap, clim=clim, views=views, width=width, height=height)
            return {"backend": "open3d"}
        except RenderingUnavailable as exc:
            if backend == "open3d":
                raise
            note = str(exc)
    from .plots import render_mesh

    render_mesh(V, F, path, field=field, cmap=cmap, views=views, clim=clim)
    return {"backend": "matplotlib", **({"note": note} if note else {})}


def rendering_status(timeout: float | None = None, refresh: bool = False) -> dict:
    """Whether Open3D can render off-screen here: renders a small tetrahedron once per process.

    Returns
    -------
    dict
        ``available`` (bool), ``seconds`` (the probe's wall time) and ``reason`` (the
        :class:`RenderingUnavailable` message, or ``""``).
    """
    if _STATUS and not refresh:
        return dict(_STATUS)
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    t0 = time.perf_counter()
    try:
        render_offscreen(V, F, views=((20.0, 30.0),), width=64, height=64, supersample=1, timeout=timeout)
        status = {"available": True, "reason": ""}
    except RenderingUnavailable as exc:
        status = {"available": False, "reason": str(exc)}
    status["seconds"] = round(time.perf_counter() - t0, 3)
    _STATUS.clear()
    _STATUS.update(status)
    return dict(status)
