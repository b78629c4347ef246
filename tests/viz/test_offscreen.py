"""Open3D off-screen renders: real pictures, and clear errors where rendering cannot work."""

import numpy as np
import pytest

from meshrecon.viz import offscreen
from meshrecon.viz.offscreen import (
    RenderingUnavailable,
    render_offscreen,
    render_png,
    rendering_status,
    vertex_colors,
    view_cameras,
)

PNG = b"\x89PNG\r\n\x1a\n"


def test_rendering_works_here():
    # ./setup.sh installs Mesa's software Vulkan: on the machines this project is set up
    # on, rendering must work, and a regression must not hide behind a fallback.
    status = rendering_status()
    assert status["available"], status["reason"]


def test_render_template_coloured_by_height(tmp_path, template_small):
    t = template_small
    height = t.V[:, 2]
    path = tmp_path / "lv.png"
    img = render_offscreen(t.V, t.F, path, field=height, cmap="coolwarm", views=((10.0, -60.0), (10.0, 120.0)),
                           width=160, height=140)
    assert img.shape == (140, 320, 3) and img.dtype == np.uint8
    assert path.read_bytes()[:8] == PNG
    # the mesh covers a good part of each panel; the corners are the white background
    for panel in (img[:, :160], img[:, 160:]):
        covered = np.any(panel < 235, axis=-1).mean()
        assert 0.15 < covered < 0.9
        assert np.all(panel[0, 0] > 250) and np.all(panel[-1, -1] > 250)
    # z is up: the base (top rows) is red-ish, the apex (bottom rows) blue-ish
    rows = np.flatnonzero(np.any(np.any(img[:, :160] < 235, axis=-1), axis=1))
    top = img[rows[0] + 3: rows[0] + 10, :160].reshape(-1, 3).astype(float)
    bottom = img[rows[-1] - 10: rows[-1] - 3, :160].reshape(-1, 3).astype(float)
    top = top[np.any(top < 235, axis=1)].mean(axis=0)
    bottom = bottom[np.any(bottom < 235, axis=1)].mean(axis=0)
    assert top[0] > top[2] and bottom[2] > bottom[0]


def test_views_differ_and_plain_colour(template_small):
    t = template_small
    img = render_offscreen(t.V, t.F, views=((15.0, -60.0), (80.0, 0.0)), width=96, height=96, supersample=1,
                           color=(0.2, 0.6, 0.3))
    a, b = img[:, :96].astype(float), img[:, 96:].astype(float)
    assert np.abs(a - b).mean() > 5.0  # side view vs view from the top
    fg = a[np.any(a < 235, axis=-1)]
    assert fg[:, 1].mean() > fg[:, 0].mean()  # green mesh


def test_cameras_look_at_the_centre_from_elevation_and_azimuth():
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 2]])
    eye, centre, up = view_cameras(V, ((0.0, 0.0), (90.0, 0.0), (0.0, 90.0)))
    d = eye - centre
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(d, [[1, 0, 0], [0, 0, 1], [0, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", up, d), 0.0, atol=1e-12)
    np.testing.assert_allclose(up[0], [0, 0, 1], atol=1e-12)


def test_bad_inputs_are_named(template_small):
    t = template_small
    with pytest.raises(ValueError, match="one value per vertex"):
        render_offscreen(t.V, t.F, field=np.zeros(3))
    with pytest.raises(ValueError, match="F"):
        render_offscreen(t.V, t.F + t.V.shape[0])
    with pytest.raises(ValueError, match="views"):
        render_offscreen(t.V, t.F, views=())
    with pytest.raises(ValueError, match="width"):
        render_offscreen(t.V, t.F, width=3)
    with pytest.raises(ValueError, match="color"):
        vertex_colors(4, color=(2.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="field: expected finite"):
        vertex_colors(2, field=[0.0, np.nan])
    with pytest.raises(ValueError, match="background"):
        render_offscreen(t.V, t.F, background=(1.0, 1.0))
    with pytest.raises(ValueError, match="supersample"):
        render_offscreen(t.V, t.F, supersample=1.5)
    with pytest.raises(ValueError, match="up"):
        view_cameras(t.V, up=(0.0, 0.0, 0.0))


def test_timeout_from_the_environment(monkeypatch):
    monkeypatch.setenv("MESHRECON_RENDER_TIMEOUT", "7.5")
    assert offscreen._timeout(None) == 7.5
    monkeypatch.setenv("MESHRECON_RENDER_TIMEOUT", "soon")
    with pytest.raises(ValueError, match="MESHRECON_RENDER_TIMEOUT.*'soon'"):
        offscreen._timeout(None)


def test_a_hanging_renderer_becomes_a_clear_error(template_small, tmp_path):
    t = template_small
    path = tmp_path / "never.png"
    with pytest.raises(RenderingUnavailable, match="libvulkan1 and mesa-vulkan-drivers") as exc:
        render_offscreen(t.V, t.F, path, timeout=0.05)
    assert "did not finish within 0.05 s" in str(exc.value)
    assert not path.exists()


def test_a_crashing_renderer_becomes_a_clear_error(template_small, monkeypatch):
    monkeypatch.setattr(offscreen, "WORKER_MODULE", "meshrecon.viz.no_such_worker")
    with pytest.raises(RenderingUnavailable, match="exit code 1.*no_such_worker.*mesa-vulkan-drivers"):
        render_offscreen(template_small.V, template_small.F, width=32, height=32)
    status = rendering_status(refresh=True)
    assert status["available"] is False and "mesa-vulkan-drivers" in status["reason"]
    monkeypatch.undo()
    assert rendering_status(refresh=True)["available"]


def test_render_png_falls_back_to_matplotlib_with_the_reason(template_small, monkeypatch, tmp_path):
    t = template_small
    assert render_png(t.V, t.F, tmp_path / "a.png", width=64, height=64) == {"backend": "open3d"}
    assert render_png(t.V, t.F, tmp_path / "b.png", backend="matplotlib") == {"backend": "matplotlib"}
    monkeypatch.setattr(offscreen, "WORKER_MODULE", "meshrecon.viz.no_such_worker")
    how = render_png(t.V, t.F, tmp_path / "c.png", width=32, height=32)
    assert how["backend"] == "matplotlib" and "mesa-vulkan-drivers" in how["note"]
    assert (tmp_path / "c.png").read_bytes()[:8] == PNG
    with pytest.raises(RenderingUnavailable):
        render_png(t.V, t.F, tmp_path / "d.png", width=32, height=32, backend="open3d")
    with pytest.raises(ValueError, match="backend: expected one of 'auto', 'open3d', 'matplotlib', got 'gpu'"):
        render_png(t.V, t.F, tmp_path / "e.png", backend="gpu")
    assert not (tmp_path / "d.png").exists() and not (tmp_path / "e.png").exists()


def test_a_blank_image_is_not_a_picture(template_small, monkeypatch, tmp_path):
    monkeypatch.setattr(offscreen, "_run_worker", lambda scene, timeout: np.full((1, 32, 32, 3), 255, np.uint8))
    with pytest.raises(RenderingUnavailable, match="blank image"):
        render_offscreen(template_small.V, template_small.F, tmp_path / "x.png", views=((0.0, 0.0),),
                         width=32, height=32)
    assert not (tmp_path / "x.png").exists()


def test_a_field_of_labels_gets_one_categorical_colour_per_value():
    import matplotlib

    from meshrecon.viz.offscreen import field_colour_map, vertex_colors

    regions = np.array([0, 1, 2, 2, 1, 0])
    cmap, clim = field_colour_map(regions)
    assert (cmap, clim) == ("tab10", (0.0, 9.0))
    rgb = vertex_colors(6, regions, cmap=cmap, clim=clim)
    np.testing.assert_allclose(rgb[:3], np.asarray(matplotlib.colormaps["tab10"].colors)[:3])
    assert field_colour_map(np.linspace(0.0, 1.0, 6)) == ("coolwarm", None)  # a continuous field: a ramp
    assert field_colour_map(regions, "viridis") == ("viridis", None)  # what the user asks for
