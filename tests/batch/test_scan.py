"""Scanning a cohort's folder into a manifest: UK Biobank and ACDC layouts."""

import pytest

from meshrecon.batch import scan_folder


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
