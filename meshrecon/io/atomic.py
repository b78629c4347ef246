"""Atomic writes: a temporary file in the target folder, renamed into place on success."""

from __future__ import annotations

import contextlib
import os
import tempfile

__all__ = ["atomic_path", "check_writable"]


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
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
