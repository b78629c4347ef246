"""The off-screen renderer's child process: its supersampling average, its command line, one scene drawn."""

import subprocess
import sys

import numpy as np

import _meshes
from meshrecon.viz._offscreen_worker import _downsample, main


def test_supersampling_averages_pixel_blocks():
    img = np.zeros((4, 6, 3), np.uint8)
    img[:2, :2] = 255  # one 2 x 2 block white
    img[2:, 4:] = [10, 20, 30]
    out = _downsample(img, 2)
    assert out.shape == (2, 3, 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(out[0, 0], [255, 255, 255])
    np.testing.assert_array_equal(out[1, 2], [10, 20, 30])
    assert not out[0, 1].any()
    assert _downsample(img, 1) is img


def test_the_command_line_wants_two_paths(capsys):
    assert main(["only-one"]) == 2
    assert "usage: python -m meshrecon.viz._offscreen_worker SCENE.npz IMAGE.npy" in capsys.readouterr().err


def test_a_scene_file_becomes_an_image_file(tmp_path):
    V, F = _meshes.icosphere(2, radius=10.0)
    scene = {"V": V, "F": F, "colors": np.tile([0.8, 0.3, 0.2], (V.shape[0], 1)), "width": 64, "height": 48,
             "supersample": 1, "background": np.ones(3), "ambient": 30000.0, "light": 80000.0, "fov": 40.0,
             "eye": np.array([[0.0, -60.0, 0.0]]), "centre": np.zeros((1, 3)), "up": np.array([[0.0, 0.0, 1.0]])}
    np.savez(tmp_path / "scene.npz", **scene)
    proc = subprocess.run([sys.executable, "-m", "meshrecon.viz._offscreen_worker", str(tmp_path / "scene.npz"),
                           str(tmp_path / "image.npy")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    img = np.load(tmp_path / "image.npy")
    assert img.shape == (1, 48, 64, 3) and img.dtype == np.uint8
    centre, corner = img[0, 24, 32].astype(int), img[0, 0, 0].astype(int)
    assert corner.min() > 200 and centre[0] > centre[2] + 30  # white background, the reddish sphere in the middle
