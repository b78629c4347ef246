"""The shipped sample data (``data_samples/``), or the same files regenerated.

The samples are made by :func:`meshrecon.lv.phantoms.write_sample_set`. A source checkout
has them in ``data_samples/``; an installation without that folder regenerates them
(identically: the phantom is analytic and the code deterministic) into a cache folder.
"""

from __future__ import annotations

import os
import tempfile

__all__ = ["SAMPLE_NAMES", "sample_folder", "sample_paths"]

SAMPLE_NAMES = ("ed_sax", "ed_lax_4ch", "ed_lax_2ch", "es_sax", "es_lax_4ch", "es_lax_2ch", "ed_dense_truth",
                "cine_sax", "cine_lax_4ch", "cine_lax_2ch")


def sample_folder() -> str:
    """``data_samples/`` of the source tree this package runs from (may not exist)."""
    return os.path.abspath(os.path.join(os.path.dirname(__file__), os.pardir, os.pardir, "data_samples"))


def sample_paths() -> dict:
    """Name -> path of every sample NIfTI file, regenerating them if they are not shipped."""
    folder = sample_folder()
    paths = {n: os.path.join(folder, f"{n}.nii.gz") for n in SAMPLE_NAMES}
    if all(os.path.isfile(p) for p in paths.values()):
        return paths
    from .phantoms import write_sample_set

    cache = os.path.join(tempfile.gettempdir(), "meshrecon-samples")
    return write_sample_set(cache, force=True)
