"""Outputs checked before the work and written atomically: dangling symlinks, loops, unwritable folders."""

import os

import pytest

from meshrecon.io.atomic import check_output

from _cli import LABELS, SAMPLES, entries, one_line_error, run


def _dangling_and_loop(tmp_path):
    dangling = tmp_path / "out_link.ply"
    os.symlink(tmp_path / "elsewhere", dangling)
    loop = tmp_path / "out_loop.ply"
    os.symlink(loop, loop)
    return dangling, loop


def test_an_output_that_is_a_dangling_symlink_or_a_loop_needs_force(tmp_path, capsys):
    """Both were silently replaced without --force."""
    dangling, loop = _dangling_and_loop(tmp_path)
    for path, msg in ((dangling, "is a symlink to"), (loop, "is a symlink loop")):
        with pytest.raises(FileExistsError, match=msg + ".*pass --force to replace the link"):
            check_output(path, "folder")
        assert check_output(path, "folder", force=True) == str(path)
        rc, _, err = run(["template", "--out", path], capsys)
        assert rc == 2 and "pass --force" in one_line_error(err, "template")
        assert os.path.islink(path)  # untouched
    rc, _, err = run(["template", "--out", dangling, "--force"], capsys)
    assert rc == 0, err
    assert dangling.is_file() and not dangling.is_symlink()  # the link itself replaced, nothing made elsewhere
    assert not (tmp_path / "elsewhere").exists()


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc")
def test_a_folder_nothing_can_be_created_in_is_found_before_the_work(tmp_path, capsys):
    """/proc passes os.access for root; a real folder is now created there (and removed) to check."""
    for where in ("/proc/x", "/sys/x"):
        if not os.path.isdir(os.path.dirname(where)):
            continue
        with pytest.raises(PermissionError, match=f"--out {where}: (cannot create anything|folder .* is not writable)"):
            check_output(where, "folder")
        rc, _, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--out", where], capsys)
        line = one_line_error(err, "fit")
        assert rc == 2 and where in line and ".meshrecon" not in line  # no hidden temporary path named
    check_output(tmp_path / "fine", "folder")
    assert entries(tmp_path) == []  # the probe is removed

