import numpy as np
import pytest

from meshrecon.batch import scan_folder
from meshrecon.io.volumes import read_labels, write_labels
from meshrecon.lv.phantoms import write_phantom_cohort


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    """Four UK-Biobank-style subjects, one with a corrupt file, one without the myocardium label."""
    folder = tmp_path_factory.mktemp("cohort")
    truth = write_phantom_cohort(str(folder / "data"), 4, seed=2)
    (folder / "data" / "ID0003" / "seg_sa_ES.nii.gz").write_bytes(b"not a NIfTI file")
    for p in (folder / "data" / "ID0004").glob("seg_*_ED.nii.gz"):  # the ED myocardium is not labelled
        v = read_labels(p)
        write_labels(p, np.where(v.labels == 2, 0, v.labels), v.affine)
    df, skipped = scan_folder(folder / "data", "ukbb")
    df.to_csv(folder / "manifest.csv", index=False)
    return folder, truth
