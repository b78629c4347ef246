"""Cine (3-D + time) label files: a 4-D NIfTI ``(x, y, z, t)`` read as one volume per frame.

Cine segmentations (e.g. a UK Biobank short-axis segmentation of 50 frames) are stored as
one 4-D NIfTI whose fourth axis is time, with one affine for every frame. Here each frame
becomes a :class:`~meshrecon.io.volumes.LabelVolume` with that affine, so every single-frame
tool applies to it unchanged. A list of 3-D files in time order is the other common form
(:func:`read_cine_inputs` takes either).
"""

from __future__ import annotations

import gzip
import os

import numpy as np

from .volumes import LabelVolume, _check_affine, _integral_labels, _nifti_image, check_input_file, xform_codes

__all__ = ["CineInput", "read_cine", "read_cine_inputs", "check_same_geometry", "select_frames", "frames_text",
           "write_cine"]


class CineInput(list):
    """The frames of one view (a list of :class:`LabelVolume`), with the time step if known.

    Attributes
    ----------
    source : str
        The file (or the first of the per-frame files).
    time_step_ms : float or None
        From the NIfTI header (``pixdim[4]`` with its time unit), when set.
    """

    def __init__(self, frames, source: str = "", time_step_ms: float | None = None):
        super().__init__(frames)
        self.source = source
        self.time_step_ms = time_step_ms


_TIME_TO_MS = {"sec": 1000.0, "msec": 1.0, "usec": 1e-3}


def read_cine(path, tolerance: float = 1e-3) -> CineInput:
    """Read a 4-D label NIfTI ``(x, y, z, t)`` as its frames.

    A 3-D file is one frame. The time axis must be the fourth: a 5-D file (NIfTI keeps the
    fifth axis for vector data) or a 4-D one whose last axis is not time cannot be told
    apart from other layouts and is refused with its shape.
    """
    path = os.fspath(path)
    name = os.path.basename(path)
    check_input_file(path)
    if not path.lower().endswith((".nii", ".nii.gz")):
        raise ValueError(f"{name}: cine inputs are NIfTI files (.nii, .nii.gz) with time as the fourth axis")
    data, A, src, notes, hdr = _nifti_image(path)
    codes = xform_codes(hdr)
    if data.ndim == 3:  # one frame
        labels, n2 = _integral_labels(data, name, tolerance)
        return CineInput([LabelVolume(labels=labels, affine=A, path=path, affine_source=src, notes=tuple(notes + n2),
                                      xform_codes=codes)], path, None)
    if data.ndim != 4:
        raise ValueError(f"{name}: expected a 4-D label file (x, y, z, t) with time as the fourth axis, got shape "
                         f"{tuple(data.shape)}" + ("; a 5-D file keeps its fifth axis for vector data, not time"
                                                   if data.ndim == 5 else ""))
    unit = hdr.get_xyzt_units()[1] or "unknown"
    dt = float(hdr["pixdim"][4])
    step = dt * _TIME_TO_MS[unit] if unit in _TIME_TO_MS and dt > 0 else None
    frames = []
    for t in range(data.shape[3]):
        labels, n2 = _integral_labels(data[..., t], f"{name} frame {t}", tolerance)
        frames.append(LabelVolume(labels=labels, affine=A.copy(), path=path, affine_source=src,
                                  notes=tuple(notes + n2), xform_codes=codes))
    return CineInput(frames, path, step)


def read_cine_inputs(paths, tolerance: float = 1e-3) -> list:
    """The views of a cine study: 4-D files (one per view, e.g. the short-axis stack and the
    long-axis slices), or 3-D files in time order (the frames of one view).

    Returns
    -------
    list of CineInput
        Every view with the same number of frames (checked).
    """
    paths = [os.fspath(p) for p in ([paths] if isinstance(paths, (str, os.PathLike)) else paths)]
    if not paths:
        raise ValueError("INPUT: expected at least one label file")
    seen = {}
    for p in paths:
        real = os.path.realpath(p)
        if real in seen:
            raise ValueError(f"INPUT: {p} is given twice (also as {seen[real]}); a file is one view, or one frame "
                             "of a view, once")
        seen[real] = p
    views = [read_cine(p, tolerance) for p in paths]
    if all(len(v) == 1 for v in views) and len(views) > 1:
        # 3-D files: the frames of one view, in the order given
        check_same_geometry(views)
        return [CineInput([v[0] for v in views], paths[0], None)]
    counts = {os.path.basename(v.source): len(v) for v in views}
    if len(set(counts.values())) != 1:
        raise ValueError("INPUT: every 4-D input must have the same number of frames; found "
                         + ", ".join(f"{k} {n}" for k, n in counts.items())
                         + " (3-D files are read as the frames of one view, in the order given; do not mix them "
                           "with 4-D files)")
    return views


def check_same_geometry(views) -> None:
    """Per-frame 3-D files of one view must share one affine and shape (the planes do not move)."""
    A0, s0 = views[0][0].affine, views[0][0].shape
    for v in views[1:]:
        if v[0].shape != s0 or not np.allclose(v[0].affine, A0, atol=1e-3):
            raise ValueError(f"{os.path.basename(v.source)}: its affine or shape differs from "
                             f"{os.path.basename(views[0].source)}'s; the frames of one view must share one "
                             "geometry (are these files of different views or studies?)")


def select_frames(n: int, spec: str | None) -> list[int]:
    """Frame indices from a ``start:stop:step`` string (Python slice syntax) or ``a,b,c``.

    ``None`` selects every frame. Every frame a spec names must exist: a ``stop`` beyond the
    last frame is refused as a listed frame would be (not clamped), and an empty spec is
    refused (not read as "all").
    """
    if spec is None:
        return list(range(n))
    if not str(spec).strip():
        raise ValueError("--frames: empty; give start:stop:step (e.g. 0:50:2) or a comma-separated list, or leave "
                         "the option out to fit every frame")
    spec = str(spec).strip()
    try:
        if ":" in spec:
            parts = [int(p) if p.strip() else None for p in spec.split(":")]
            if len(parts) > 3:
                raise ValueError
            start, stop = parts[0], parts[1]
            for name, v in (("start", start), ("stop", stop)):
                if v is not None and v < 0:
                    raise ValueError(f"--frames {spec}: negative {name} {v}; frames are numbered 0..{n - 1}")
            if start is not None and start >= n:
                raise ValueError(f"--frames {spec}: frame {start} does not exist; the inputs have frames 0..{n - 1}")
            if stop is not None and stop > n:
                raise ValueError(f"--frames {spec}: stop {stop} is beyond the last frame; the inputs have frames "
                                 f"0..{n - 1} (stop {n} or leave it out for 'to the end')")
            if len(parts) == 3 and parts[2] is not None and parts[2] <= 0:
                raise ValueError(f"--frames {spec}: the step must be positive, got {parts[2]}")
            idx = list(range(n))[slice(*parts)]
        else:
            idx = [int(p) for p in spec.split(",")]
    except ValueError as exc:
        if str(exc).startswith("--frames"):
            raise
        raise ValueError(f"--frames: expected start:stop:step or a comma-separated list of frame indices, "
                         f"got {spec!r}") from None
    bad = [i for i in idx if not 0 <= i < n]
    if bad:
        raise ValueError(f"--frames: frame {bad[0]} does not exist; the inputs have frames 0..{n - 1}")
    if len(idx) < 2:
        raise ValueError(f"--frames: {spec!r} selects {len(idx)} frame(s); a cycle needs at least two")
    if len(set(idx)) != len(idx) or idx != sorted(idx):
        raise ValueError(f"--frames: frames must be distinct and in increasing time order, got {idx}")
    return idx


def frames_text(frames) -> str:
    """The selected frames in a line: ``0..24`` , ``0..48 step 2`` or the list."""
    frames = list(frames)
    steps = {b - a for a, b in zip(frames, frames[1:])}
    if len(frames) > 2 and len(steps) == 1:
        step = steps.pop()
        return f"{frames[0]}..{frames[-1]}" + (f" step {step}" if step != 1 else "")
    return ", ".join(str(f) for f in frames)


def write_cine(path, frames, time_step_ms: float | None = None, force: bool = True) -> None:
    """Write frames (same shape and affine) as one 4-D NIfTI ``(x, y, z, t)``, mm and ms."""
    import nibabel as nib

    from .atomic import atomic_path

    path = os.fspath(path)
    if not path.lower().endswith((".nii", ".nii.gz")):
        raise ValueError(f"{path}: expected a .nii or .nii.gz file name")
    frames = list(frames)
    if not frames:
        raise ValueError("frames: expected at least one frame")
    A = _check_affine(frames[0].affine, "affine")
    for k, f in enumerate(frames):
        if f.shape != frames[0].shape or not np.allclose(f.affine, A):
            raise ValueError(f"frames: frame {k} has another shape or affine than frame 0; a 4-D file has one geometry")
    data = np.stack([np.asarray(f.labels) for f in frames], axis=-1)
    lo, hi = (int(data.min()), int(data.max())) if data.size else (0, 0)
    dtype = next(t for t in (np.uint8, np.int16, np.int32, np.int64) if np.iinfo(t).min <= lo and hi <= np.iinfo(t).max)
    img = nib.Nifti1Image(data.astype(dtype), A, dtype=dtype)
    img.set_sform(A, code=1)
    img.set_qform(A, code=1)
    img.header.set_xyzt_units("mm", "msec")
    if time_step_ms is not None:
        img.header.set_zooms(tuple(img.header.get_zooms()[:3]) + (float(time_step_ms),))
    raw = img.to_bytes()
    if path.lower().endswith(".gz"):
        raw = gzip.compress(raw, mtime=0)
    with atomic_path(path, force=force) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(raw)
