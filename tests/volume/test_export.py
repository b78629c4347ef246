"""What a volumetric mesh is written as: VTU and XDMF (meshio) with coordinates, fibres and tagged facets,
and openCARP's text files in micrometres, every one read back."""

import numpy as np
import pytest

meshio = pytest.importorskip("meshio")

from meshrecon.volume import FACET_TAGS, ldrb_fibres  # noqa: E402
from meshrecon.volume.export import MICROMETRES_PER_MM, write_volume  # noqa: E402


@pytest.fixture(scope="module")
def written(shell, tmp_path_factory):
    _, _, mesh, c = shell
    fib = ldrb_fibres(c.grad_transmural, c.grad_apicobasal, c.transmural[mesh.T].mean(axis=1))
    folder = tmp_path_factory.mktemp("volume")
    files = write_volume(mesh, c, fib, str(folder), formats=("all",), name="wall")
    return mesh, c, fib, folder, files


def test_vtu_and_xdmf_read_back_with_their_fields(written):
    mesh, c, fib, folder, files = written
    for fmt in ("vtu", "xdmf"):
        m = meshio.read(folder / f"wall.{fmt}")
        np.testing.assert_allclose(m.points, mesh.X)
        np.testing.assert_array_equal(m.cells_dict["tetra"], mesh.T)
        np.testing.assert_allclose(m.point_data["transmural"], c.transmural)
        np.testing.assert_allclose(m.cell_data["fibre"][0], fib.f)
        np.testing.assert_array_equal(m.cell_data["aha"][0], c.aha)
        s = meshio.read(folder / f"wall_facets.{fmt}")
        np.testing.assert_array_equal(s.cell_data["facet_tag"][0], mesh.facet_tags)
    assert (folder / "wall.h5").is_file() and str(folder / "wall.h5") in files  # XDMF's heavy data beside it


def test_opencarp_files_are_in_micrometres_with_their_headers(written):
    mesh, c, fib, folder, _ = written
    pts = (folder / "wall.pts").read_text().splitlines()
    assert int(pts[0]) == mesh.n_nodes
    np.testing.assert_allclose(np.loadtxt(pts[1:]), mesh.X * MICROMETRES_PER_MM, atol=1e-3)
    elem = (folder / "wall.elem").read_text().splitlines()
    assert int(elem[0]) == mesh.n_tets and elem[1].startswith("Tt ")
    np.testing.assert_array_equal(np.array([r.split()[1:5] for r in elem[1:]], int), mesh.T)
    lon = np.loadtxt(folder / "wall.lon", skiprows=1)
    np.testing.assert_allclose(lon, np.column_stack([fib.f, fib.s]), atol=1e-6)
    for name, tag in FACET_TAGS.items():
        if not np.any(mesh.facet_tags == tag):
            continue
        surf = (folder / f"wall_{name}.surf").read_text().splitlines()
        assert int(surf[0]) == int(np.count_nonzero(mesh.facet_tags == tag)) and surf[1].startswith("Tr ")
        vtx = (folder / f"wall_{name}.vtx").read_text().splitlines()
        assert vtx[1] == "intra" and int(vtx[0]) == len(vtx) - 2


def test_an_unknown_format_is_named(shell, tmp_path):
    _, _, mesh, c = shell
    with pytest.raises(ValueError, match="--format"):
        write_volume(mesh, c, None, str(tmp_path), formats=("stl",))
    assert list(tmp_path.iterdir()) == []
