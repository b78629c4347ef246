import numpy as np
import pytest

from meshrecon.io.meshes import read_mesh, write_mesh


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n", "only triangles"),
        ("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", r"indices must lie in \[0, 2\]"),
        ("zero.obj", "v 0 0 0\nf 0 1 2\n", "start at 1"),
        ("nan.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "finite"),
        ("text.obj", "v a b c\n", "expected numbers"),
        ("empty.obj", "# nothing\n", "at least one vertex"),
        ("nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "at least one face"),
        ("short.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n", "truncated"),
        ("notoff.off", "PLY\n", "not an OFF"),
        ("quad.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n", "only triangles"),
        ("bad.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "end_header"),
        ("bad.stl", "nonsense", "not an STL"),
        ("mesh.xyz", "", "unsupported mesh format"),
    ],
)
def test_bad_files_are_refused_with_a_reason(tmp_path, name, content, message):
    p = tmp_path / name
    p.write_text(content)
    with pytest.raises(ValueError, match=message):
        read_mesh(p)


def test_missing_file_and_no_overwrite(tmp_path, mesh):
    with pytest.raises(FileNotFoundError):
        read_mesh(tmp_path / "absent.ply")
    p = tmp_path / "m.obj"
    write_mesh(p, *mesh)
    with pytest.raises(FileExistsError, match="--force"):
        write_mesh(p, *mesh, force=False)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        write_mesh(tmp_path / "no" / "m.obj", *mesh)


def test_write_validates_before_touching_disk(tmp_path, mesh):
    V, F = mesh
    bad = F.copy()
    bad[0, 0] = V.shape[0] + 3
    with pytest.raises(ValueError, match="indices must lie in"):
        write_mesh(tmp_path / "m.ply", V, bad)
    with pytest.raises(ValueError, match="cannot store vertex attributes"):
        write_mesh(tmp_path / "m.obj", V, F, {"region": np.zeros(V.shape[0], int)})
    with pytest.raises(ValueError, match="expected shape"):
        write_mesh(tmp_path / "m.ply", V, F, {"region": np.zeros(3, int)})
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_no_partial_file(tmp_path, mesh, monkeypatch):
    from meshrecon.io import meshes

    def boom(path, V, F, attrs):
        with open(path, "wb") as fh:
            fh.write(b"partial")
        raise OSError("disk full")

    monkeypatch.setitem(meshes._WRITERS, ".ply", boom)
    with pytest.raises(OSError, match="disk full"):
        write_mesh(tmp_path / "m.ply", *mesh)
    assert list(tmp_path.iterdir()) == []
