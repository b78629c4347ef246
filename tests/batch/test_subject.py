"""One subject's task: its thread settings its own."""

import os


def test_a_subject_leaves_the_callers_thread_settings_alone(tmp_path, monkeypatch):
    from meshrecon.batch.subject import SINGLE_THREAD_ENV, process_subject

    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    row = process_subject({"subject": "s1", "ed_sax": str(tmp_path / "missing.nii.gz")}, str(tmp_path))
    assert row["status"] == "failed"
    assert os.environ["OMP_NUM_THREADS"] == "3" and "OPENBLAS_NUM_THREADS" not in os.environ
    assert set(SINGLE_THREAD_ENV) >= {"OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"}
