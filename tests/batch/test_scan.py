"""Scanning a cohort's folder into a manifest: UK Biobank and ACDC layouts."""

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


def test_scan_ukbb_layout(cohort):
    folder, _ = cohort
    (folder / "data" / "notes").mkdir(exist_ok=True)
    df, skipped = scan_folder(folder / "data", "ukbb")
    assert list(df["subject"]) == ["ID0001", "ID0002", "ID0003", "ID0004"] and set(df["preset"]) == {"ukbb"}
    assert all(len(x.split(";")) == 2 for x in df["ed_lax"])  # 2ch and 4ch long-axis slices found
    assert skipped == ["notes: no seg_sa_ED.nii.gz and seg_sa_ES.nii.gz"]


def test_scan_acdc_layout(tmp_path):
    for k, (ed, es) in enumerate(((1, 12), (1, 9)), start=1):
        d = tmp_path / f"patient{k:03d}"
        d.mkdir()
        (d / "Info.cfg").write_text(f"ED: {ed}\nES: {es}\nGroup: NOR\n")
        for f in (ed, es):
            (d / f"patient{k:03d}_frame{f:02d}_gt.nii.gz").write_bytes(b"")
    (tmp_path / "patient003").mkdir()
    (tmp_path / "patient003" / "Info.cfg").write_text("ED: 1\n")
    df, skipped = scan_folder(tmp_path, "acdc")
    assert list(df["subject"]) == ["patient001", "patient002"] and set(df["preset"]) == {"acdc"}
    assert df["es_sax"][0].endswith("patient001_frame12_gt.nii.gz")
    assert skipped == ["patient003: Info.cfg gives no ED and ES frame numbers"]
    with pytest.raises(ValueError, match="layout: expected one of 'acdc', 'ukbb'"):
        scan_folder(tmp_path, "mnms")
