"""Label volumes read from and written to disk (NIfTI or ``.npy``), checked before any data is read.

A file's header is checked first (its size against :data:`MAX_VOXELS`, its affine, its units in
mm), then its data (integral labels within a tolerance); what it becomes is a
:class:`~meshrecon.io.label_volume.LabelVolume` (re-exported here), its voxel-to-world affine in
millimetres. Writing is atomic (:mod:`meshrecon.io.atomic`).
"""

from __future__ import annotations

import gzip
import os

import numpy as np

from .._validate import as_finite_array
from .atomic import atomic_path
from .label_volume import LabelVolume, label_values_text

__all__ = ["LabelVolume", "read_labels", "read_label_volumes", "write_labels", "label_values_text",
           "check_input_file", "max_voxels", "MAX_VOXELS"]

#: The largest label grid read (voxels, all axes; 2**30 = a 1024^3 volume): the header's
#: shape is checked against it before any data is decompressed. ``$MESHRECON_MAX_VOXELS``
#: overrides it.
MAX_VOXELS = 2**30

_UNIT_TO_MM = {"mm": 1.0, "meter": 1000.0, "micron": 1e-3, "unknown": 1.0}


def max_voxels() -> int:
    """The voxel limit in force: ``$MESHRECON_MAX_VOXELS`` if set, else :data:`MAX_VOXELS`."""
    text = os.environ.get("MESHRECON_MAX_VOXELS", "").strip()
    if not text:
        return MAX_VOXELS
    try:
        n = int(float(text))
    except ValueError:
        n = 0
    if n <= 0:
        raise ValueError(f"MESHRECON_MAX_VOXELS: expected a positive number of voxels, got {text!r}")
    return n


def check_input_file(path: str, what: str = "label file") -> None:
    """Raise a message saying what ``path`` is when it is not a readable regular file.

    A missing file, a folder, a dangling symlink, a symlink loop, a device (``/dev/zero``),
    a FIFO or a socket each get their own message instead of a reader's hang or error.
    """
    import errno
    import stat

    try:
        st = os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise OSError(errno.ELOOP, f"{path}: is a symlink loop, not a {what}") from None
        if os.path.islink(path):
            raise FileNotFoundError(f"{path}: is a symlink to {os.readlink(path)}, which does not exist") from None
        if exc.errno == errno.ENOENT:
            raise FileNotFoundError(f"{path}: no such {what}") from None
        raise
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(f"{path}: is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a character device" if stat.S_ISCHR(st.st_mode) else "a block device" if stat.S_ISBLK(st.st_mode)
                else "a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "a special file")
        raise ValueError(f"{path}: is {kind}, not a regular file; expected a {what}")


def _check_size(shape, name: str) -> None:
    n = int(np.prod([int(x) for x in shape], dtype=np.float64)) if len(shape) else 0
    limit = max_voxels()
    if n > limit:
        raise ValueError(f"{name}: its header announces a grid of {' x '.join(str(int(x)) for x in shape)} = {n:,} "
                         f"voxels, more than the limit of {limit:,}; set MESHRECON_MAX_VOXELS to read it anyway")


def _check_affine(A, name: str) -> np.ndarray:
    A = as_finite_array(A, name, shape=(4, 4))
    if not np.allclose(A[3], [0, 0, 0, 1]):
        raise ValueError(f"{name}: last row must be [0, 0, 0, 1], got {A[3].tolist()}")
    lengths = np.linalg.norm(A[:3, :3], axis=0)
    if np.any(lengths == 0):
        raise ValueError(f"{name}: voxel axis {int(np.argmin(lengths))} has zero length, a singular affine (voxel sizes {lengths.tolist()} mm)")
    # scale-free test: the voxel axes must not be (nearly) parallel, whatever the voxel size
    if abs(np.linalg.det(A[:3, :3] / lengths)) < 1e-9:
        raise ValueError(f"{name}: the voxel axes are parallel (a singular affine); voxel axes {A[:3, :3].T.tolist()}")
    return A


def _integral_labels(data: np.ndarray, name: str, tolerance: float) -> tuple[np.ndarray, list]:
    notes = []
    if data.dtype == bool:
        return data.astype(np.uint8), notes
    if np.issubdtype(data.dtype, np.integer):  # kept in its own integer type: no 8-byte copy of a large grid
        return data, notes
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{name}: label data contains NaN or inf ({int(np.sum(~np.isfinite(data)))} voxels)")
    r = np.round(data)
    err = np.abs(data - r)
    worst = float(err.max()) if err.size else 0.0
    if worst > tolerance:
        idx = tuple(int(i) for i in np.unravel_index(np.argmax(err), data.shape))
        raise ValueError(
            f"{name}: labels must be integers; voxel {idx} holds {data[idx]!r} "
            f"(off by {worst:.3g} > tolerance {tolerance}); is this an image rather than a segmentation?"
        )
    if worst > 0:
        notes.append(f"rounded floating-point labels to integers (largest deviation {worst:.2e})")
    lo, hi = (float(r.min()), float(r.max())) if r.size else (0.0, 0.0)
    dtype = next((t for t in (np.uint8, np.int16, np.int32) if np.iinfo(t).min <= lo and hi <= np.iinfo(t).max), np.int64)
    return r.astype(dtype), notes


def _shape3(data: np.ndarray, name: str) -> tuple[np.ndarray, list]:
    notes = []
    if data.ndim == 2:
        data = data[:, :, None]
        notes.append("2-D image read as a single slice (I, J, 1)")
    while data.ndim > 3 and data.shape[-1] == 1:
        data = data[..., 0]
        notes.append("squeezed a singleton trailing axis")
    if data.ndim != 3:
        raise ValueError(f"{name}: expected a 3-D label volume (or 4-D with one time point), got shape {data.shape}"
                         + ("; for a cine file with several frames use meshrecon cycle (meshrecon.io.cine.read_cine)"
                            if data.ndim == 4 else ""))
    if data.size == 0:
        raise ValueError(f"{name}: the volume is empty (shape {data.shape})")
    return data, notes


def _read_nifti(path: str, tolerance: float) -> LabelVolume:
    name = os.path.basename(path)
    data, A, src, notes, hdr = _nifti_image(path)
    data, n1 = _shape3(np.asarray(data), name)
    labels, n2 = _integral_labels(data, name, tolerance)
    return LabelVolume(labels=labels, affine=A, path=path, affine_source=src, notes=tuple(notes + n1 + n2),
                       xform_codes=xform_codes(hdr))


def xform_codes(hdr) -> tuple:
    """``(sform_code, qform_code)`` of a NIfTI header, as ints."""
    return int(hdr["sform_code"]), int(hdr["qform_code"])


def _nifti_image(path: str):
    """``(data, affine_mm, affine_source, notes, header)`` of a NIfTI file (data as stored, any
    number of axes; the affine from the sform, else the qform, else the voxel sizes)."""
    import nibabel as nib

    name = os.path.basename(path)
    try:
        img = nib.load(path)
        hdr = img.header
    except Exception as exc:
        raise ValueError(f"{name}: not a readable NIfTI file ({type(exc).__name__}: {exc})") from exc
    _check_size(img.shape, name)  # before the data is decompressed
    try:
        data = np.asarray(np.asanyarray(img.dataobj))
    except Exception as exc:
        raise ValueError(f"{name}: not a readable NIfTI file ({type(exc).__name__}: {exc})") from exc
    notes = []
    sform, scode = hdr.get_sform(coded=True)
    qform, qcode = hdr.get_qform(coded=True)
    if scode and scode > 0:
        A, src = np.asarray(sform, float), "sform"
        if qcode and qcode > 0 and not np.allclose(qform, sform, atol=1e-3):
            notes.append("sform and qform differ; used the sform (as nibabel and most viewers do)")
    elif qcode and qcode > 0:
        A, src = np.asarray(qform, float), "qform"
    else:
        A, src = np.asarray(img.affine, float), "pixdim"
        notes.append("no sform/qform code set: affine from voxel sizes only (no orientation)")
    unit = hdr.get_xyzt_units()[0] or "unknown"
    factor = _UNIT_TO_MM.get(unit, 1.0)
    if factor != 1.0:
        A = A.copy()
        A[:3, :] *= factor
        notes.append(f"spatial unit {unit!r} converted to mm (x{factor:g})")
    A = _check_affine(A, f"{name}: affine")
    return data, A, src, notes, hdr


def read_labels(path, spacing=None, affine=None, tolerance: float = 1e-3) -> LabelVolume:
    """Read a label volume from ``.nii``, ``.nii.gz`` or ``.npy``.

    Parameters
    ----------
    path : str or os.PathLike
    spacing : (3,) float, optional
        ``.npy`` only: voxel size in mm (axis-aligned affine at the origin).
    affine : (4, 4) float, optional
        ``.npy`` only: the voxel-to-world affine in mm.
    tolerance : float
        Largest accepted distance of a stored label from an integer (header scaling can
        turn label 1 into 0.9999); beyond it the file is refused.

    Returns
    -------
    LabelVolume
    """
    path = os.fspath(path)
    name = os.path.basename(path)
    check_input_file(path)
    low = path.lower()
    if low.endswith((".nii", ".nii.gz")):
        if spacing is not None or affine is not None:
            raise ValueError(f"{name}: NIfTI files carry their own affine; do not pass spacing or affine")
        return _read_nifti(path, tolerance)
    if not low.endswith(".npy"):
        raise ValueError(f"{name}: unsupported label format; expected .nii, .nii.gz or .npy")
    if (spacing is None) == (affine is None):
        raise ValueError(f"{name}: .npy files carry no geometry; pass exactly one of spacing= (mm) or affine=")
    try:
        data = np.load(path, allow_pickle=False, mmap_mode="r")
        _check_size(data.shape, name)
        data = np.array(data)
    except ValueError as exc:
        if "MESHRECON_MAX_VOXELS" in str(exc):
            raise
        raise ValueError(f"{name}: not a readable .npy file ({type(exc).__name__}: {exc})") from exc
    except Exception as exc:
        raise ValueError(f"{name}: not a readable .npy file ({type(exc).__name__}: {exc})") from exc
    data, n1 = _shape3(np.asarray(data), name)
    labels, n2 = _integral_labels(data, name, tolerance)
    if affine is None:
        sp = as_finite_array(spacing, "spacing", shape=(3,))
        if np.any(sp <= 0):
            raise ValueError(f"spacing: expected positive voxel sizes in mm, got {sp.tolist()}")
        affine = np.diag([*sp, 1.0])
    A = _check_affine(affine, "affine")
    return LabelVolume(labels=labels, affine=A, path=path, affine_source="given", notes=tuple(n1 + n2))


def read_label_volumes(paths, **kwargs) -> list[LabelVolume]:
    """Read several label files into one world frame (each keeps its own affine)."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = list(paths)
    if not paths:
        raise ValueError("paths: expected at least one label file")
    return [read_labels(p, **kwargs) for p in paths]


def write_labels(path, labels, affine, force: bool = True, codes: tuple = (1, 1)) -> None:
    """Write an integer label volume as NIfTI (sform and qform set, units mm) or ``.npy``.

    The affine must be rigid-plus-scaling for the qform to represent it; the sform always
    holds it exactly. ``codes`` are the ``(sform_code, qform_code)`` to store (1: scanner);
    a copy of an input keeps the input's (:attr:`LabelVolume.xform_codes`), so a file without
    orientation stays one.
    """
    path = os.fspath(path)
    labels = np.asarray(labels)
    if labels.ndim != 3 or labels.size == 0:
        raise ValueError(f"labels: expected a non-empty 3-D array, got shape {labels.shape}")
    if not np.issubdtype(labels.dtype, np.integer) and labels.dtype != bool:
        raise TypeError(f"labels: expected an integer array, got dtype {labels.dtype}")
    A = _check_affine(affine, "affine")
    low = path.lower()
    if low.endswith(".npy"):
        with atomic_path(path, force=force) as tmp:
            with open(tmp, "wb") as fh:
                np.save(fh, labels)
        return
    if not low.endswith((".nii", ".nii.gz")):
        raise ValueError(f"{path}: expected a .nii, .nii.gz or .npy file name")
    import nibabel as nib

    lo, hi = int(labels.min()), int(labels.max())
    dtype = next(t for t in (np.uint8, np.int16, np.int32, np.int64) if np.iinfo(t).min <= lo and hi <= np.iinfo(t).max)
    img = nib.Nifti1Image(labels.astype(dtype), A, dtype=dtype)
    scode, qcode = (int(c) for c in codes)
    img.set_sform(A, code=scode)
    img.set_qform(A, code=qcode)
    img.header.set_xyzt_units("mm", "sec")
    data = img.to_bytes()
    if low.endswith(".gz"):
        data = gzip.compress(data, mtime=0)
    with atomic_path(path, force=force) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
