"""Wall lengths and global strains: plane sections against exact shapes, and the analytic phantom."""

import numpy as np
import pytest

import _meshes
from meshrecon.cycle.strain import global_strains, section_length, wall_lengths
from meshrecon.lv.phantoms import Phantom, cycle_strains
from meshrecon.lv.template import LVShape, lv_template


def test_section_of_a_sphere_is_its_circle():
    V, F = _meshes.icosphere(5, radius=20.0)
    assert section_length(V, F, [0, 0, 0], [0, 0, 1]) == pytest.approx(2 * np.pi * 20.0, rel=2e-3)
    assert section_length(V, F, [0, 0, 12.0], [0.3, 0.1, 1.0]) == pytest.approx(
        2 * np.pi * np.sqrt(400 - (12.0 * 1.0 / np.linalg.norm([0.3, 0.1, 1.0])) ** 2), rel=3e-3)
    assert section_length(V, F, [0, 0, 25.0], [0, 0, 1]) == 0.0  # the plane misses the mesh


def test_template_lengths_match_the_analytic_phantom():
    """A template built on a phantom's own (circular) spheroids: the mesh measures equal the analytic ones."""
    ph = Phantom(endo=(25.0, 25.0, 66.0), epi=(33.0, 33.0, 73.0), base_height=13.0)
    t = lv_template(8000, LVShape(endo_radius=25.0, endo_length=66.0, epi_radius=33.0, epi_length=73.0,
                                  base_height=13.0))
    L = wall_lengths(t.V, t, np.array([1.0, 0, 0, 0]))
    small = Phantom(endo=(20.0, 20.0, 60.0), epi=(29.0, 29.0, 68.0), base_height=11.0)
    ts = lv_template(8000, LVShape(endo_radius=20.0, endo_length=60.0, epi_radius=29.0, epi_length=68.0,
                                   base_height=11.0))
    Ls = wall_lengths(ts.V, ts, np.array([1.0, 0, 0, 0]))
    mesh = global_strains([L, Ls], 0)
    exact = cycle_strains([ph, small])
    for k in ("gls_endo", "gcs_endo", "gls_mid", "gcs_mid"):
        assert mesh[k][0] == 0.0 and exact[k][0] == 0.0
        assert mesh[k][1] == pytest.approx(exact[k][1], abs=0.3), k  # strain points
    # the lengths themselves: a polyhedron inscribed in the spheroid, within 1 %
    z = 0.5 * (13.0 - 66.0)
    assert L["circumferential_endo_mm"] == pytest.approx(2 * np.pi * 25.0 * np.sqrt(1 - (z / 66.0) ** 2), rel=0.01)


def test_lengths_follow_the_pose():
    t = lv_template(2000)
    from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix

    q = quaternion_from_axis_angle([0.3, -0.5, 0.8], 0.9)
    V = t.V @ rotation_matrix(q).T + [10.0, -4.0, 7.0]
    a, b = wall_lengths(t.V, t, np.array([1.0, 0, 0, 0])), wall_lengths(V, t, q)
    for k in a:
        assert b[k] == pytest.approx(a[k], rel=1e-9)


def test_lengths_on_a_coarse_template_without_base_vertices():
    # the 800-face template's base faces join the two rims directly (no vertex of the base
    # region): the base level comes from those faces' vertices
    t = lv_template(800)
    assert not np.any(t.vertex_regions == 2)
    out = wall_lengths(t.V, t, np.array([1.0, 0.0, 0.0, 0.0]))
    assert all(np.isfinite(v) and v > 0 for v in out.values())
    assert out["longitudinal_epi_mm"] > out["longitudinal_endo_mm"]
