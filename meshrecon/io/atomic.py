"""Atomic writes: a temporary file in the target folder, renamed into place on success."""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile

import numpy as np

from .interrupts import raise_if_received

__all__ = ["atomic_path", "check_writable", "check_output", "replace_path", "json_safe", "output_folder", "write_report"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_writable(path: str, force: bool = True) -> None:
    """Raise if ``path`` exists and ``force`` is false, or if its folder does not exist."""
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{path}: folder {folder} does not exist")
    if os.path.exists(path) and not force:
        raise FileExistsError(f"{path}: exists; pass force=True (CLI: --force) to overwrite")


def check_output(path, kind: str = "file", force: bool = False, name: str = "--out") -> str:
    """Check, before any work, that an output ``path`` can be written; return it absolute.

    Parameters
    ----------
    path : str or os.PathLike
    kind : {"file", "folder"}
        What will be written there. An existing folder where a file is expected (or a file
        where a folder is expected, without ``force``) is refused. A symlink of that name,
        even dangling or a loop, counts as existing. A hidden folder is created in the parent
        and removed, so a parent that refuses writes (``/proc``, a read-only mount, even for
        root) is found here.
    force : bool
        Whether an existing output may be replaced.
    name : str
        How the caller names the argument in messages (a CLI option, a parameter).

    Raises
    ------
    FileNotFoundError, NotADirectoryError, PermissionError, IsADirectoryError, FileExistsError
        Each with a message naming ``name``, the path and what is wrong.
    """
    path = os.path.abspath(os.fspath(path))
    parent = os.path.dirname(path)
    if not os.path.exists(parent):
        raise FileNotFoundError(f"{name} {path}: folder {parent} does not exist")
    if not os.path.isdir(parent):
        raise NotADirectoryError(f"{name} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"{name} {path}: folder {parent} is not writable")
    _probe_folder(parent, path, name)
    if os.path.lexists(path):
        if os.path.islink(path) and not os.path.exists(path):
            import errno

            try:
                os.stat(path)
                why = "a symlink"
            except OSError as exc:
                why = "a symlink loop" if exc.errno == errno.ELOOP else f"a symlink to {os.readlink(path)}, which does not exist"
            if not force:
                raise FileExistsError(f"{name} {path}: is {why}; pass --force to replace the link")
            return path
        if kind == "file" and os.path.isdir(path):
            raise IsADirectoryError(f"{name} {path}: is a folder; expected a file name")
        if not force:
            what = "folder" if os.path.isdir(path) else "file"
            raise FileExistsError(f"{name} {path}: a {what} of that name exists; pass --force to replace it")
    return path


def _probe_folder(parent: str, path: str, name: str) -> None:
    """Create and remove a hidden folder in ``parent``: ``os.access`` says yes for root on
    ``/proc`` or ``/sys`` and on read-only mounts, where every write then fails."""
    try:
        probe = tempfile.mkdtemp(prefix=".meshrecon-probe.", dir=parent)
    except OSError as exc:
        raise PermissionError(f"{name} {path}: cannot create anything in {parent} "
                              f"({exc.strerror or type(exc).__name__})") from None
    os.rmdir(probe)


@contextlib.contextmanager
def atomic_path(path: str, force: bool = True):
    """Yield a temporary path next to ``path``; rename it to ``path`` if the block succeeds.

    On any exception the temporary file is removed and ``path`` is left untouched.
    """
    path = os.fspath(path)
    check_writable(path, force)
    folder = os.path.dirname(os.path.abspath(path))
    base = os.path.basename(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=".part", dir=folder)
    os.close(fd)
    try:
        yield tmp
        raise_if_received()  # a signal whose exception was lost: nothing is written
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def replace_path(tmp: str, target: str) -> None:
    """Move the finished ``tmp`` (file or folder) to ``target``, removing what was there.

    The old ``target`` (a file or a folder) is first renamed aside and deleted only after
    the new one is in place, so an interruption leaves either the old or the new output.
    """
    if not os.path.lexists(target):
        os.rename(tmp, target)
        return
    old = f"{tmp}.old"
    os.rename(target, old)
    try:
        os.rename(tmp, target)
    except BaseException:
        os.rename(old, target)
        raise
    if os.path.isdir(old) and not os.path.islink(old):
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.remove(old)


def json_safe(obj, reason: str = "not a finite number"):
    """Replace NaN/inf by None (JSON has no NaN) and numpy scalars by Python ones."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


@contextlib.contextmanager
def output_folder(out_dir, force: bool = False):
    """Build an output folder under a hidden temporary name next to ``out_dir``; when the block
    succeeds, it replaces ``out_dir`` (:func:`replace_path`), otherwise it is removed.

    ``out_dir`` is checked first (:func:`meshrecon.io.atomic.check_output`), so nothing is
    done for an output that could not be written.
    """
    out_dir = check_output(out_dir, kind="folder", force=force)
    tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(out_dir)}.", dir=os.path.dirname(out_dir))
    try:
        yield tmp
        raise_if_received()  # a signal whose exception was lost: nothing is written
        os.chmod(tmp, 0o755)
        replace_path(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_report(path, report: dict) -> None:
    """A report as indented JSON (finite numbers only: :func:`json_safe` first)."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=2, allow_nan=False)
