"""Helpers of the bad-input tests: run the CLI, make damaged copies of the samples, look for leftovers."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys

import nibabel as nib
import numpy as np

from meshrecon.cli import main
from meshrecon.lv.sample_data import sample_paths

SAMPLES = sample_paths()
LABELS = ["--myo", "2", "--cavity", "1", "--rv", "3", "--quiet"]
#: A manifest's options for tests of the cohort machinery (workers, resume, pages), not of accuracy: a smaller
#: template, fewer modes and points, no cavity term (a subject's two fits in about a third of the time).
FAST_SUBJECT = json.dumps({"faces": 800, "modes": 25, "max_points": 2000, "cavity_weight": 0.0})


def run(argv, capsys):
    """Run ``meshrecon argv`` in this process: ``(exit code, stdout, stderr)``."""
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def one_line_error(err: str, command: str) -> str:
    """The single ``meshrecon CMD: error: ...`` line of ``err`` (asserting there is exactly one, no traceback)."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err, err
    errors = [ln for ln in lines if ln.startswith(f"meshrecon {command}: error: ")]
    assert len(errors) == 1, err
    return errors[0]


def mk(path, change=None, name="ed_sax"):
    """Save a copy of a shipped sample, after ``change(data, affine) -> (data, affine[, header_fn])``."""
    img = nib.load(SAMPLES[name])
    d, A = np.asarray(img.dataobj).astype(np.int64), img.affine.copy()
    header_fn = None
    if change is not None:
        out = change(d, A)
        d, A = out[0], out[1]
        header_fn = out[2] if len(out) > 2 else None
    if np.issubdtype(d.dtype, np.integer):
        d = d.astype(np.int16) if np.abs(d).max() < 2**15 else d
    new = nib.Nifti1Image(d, A, dtype=d.dtype)
    new.set_sform(A, code=1)
    new.set_qform(A, code=1)
    new.header.set_xyzt_units("mm", "sec")
    if header_fn is not None:
        header_fn(new)
    nib.save(new, str(path))
    return str(path)


def entries(folder) -> list:
    """Everything in ``folder``, hidden entries included, sorted."""
    return sorted(os.listdir(folder))


@contextlib.contextmanager
def read_only_folder(path):
    """A folder nobody (root included) can create files in: mode 555, and immutable when root."""
    os.makedirs(path, exist_ok=True)
    os.chmod(path, 0o555)
    immutable = False
    if os.geteuid() == 0 and shutil.which("chattr"):
        immutable = subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode == 0
    try:
        if os.access(path, os.W_OK):
            import pytest

            pytest.skip("cannot make a read-only folder here (root without chattr)")
        yield str(path)
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(path)], capture_output=True)
        os.chmod(path, 0o755)


def cli_process(argv, **kw):
    """``python -m meshrecon argv`` as a child process (for signals)."""
    return subprocess.Popen([sys.executable, "-m", "meshrecon", *map(str, argv)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)
