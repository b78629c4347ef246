"""The QC rules: every flag says why."""

from meshrecon.report.qc import MAX_SHIFT_MM, MIN_DICE, qc_flags


def _ok_row(**kw):
    row = {"subject": "S", "status": "ok", "reason": "", "edv_ml": 150.0, "esv_ml": 60.0, "ef_pct": 60.0,
           "lv_mass_g": 120.0, "dice_ed": 0.97, "dice_es": 0.96, "gar": 0.99}
    row.update(kw)
    return row


def test_the_qc_rules_say_why():
    assert qc_flags(_ok_row()) == []
    assert qc_flags(_ok_row(status="failed", reason="no ED label files")) == ["failed: no ED label files"]
    assert qc_flags(_ok_row(dice_es=MIN_DICE - 0.01)) == [f"Dice ES {MIN_DICE - 0.01:.3f} < {MIN_DICE:g}"]
    assert qc_flags(_ok_row(dice_ed=MIN_DICE)) == []  # the threshold itself passes
    assert qc_flags(_ok_row(ef_pct=-40.0, esv_ml=210.0)) == ["EF -40.0 % outside 20-85"]
    assert qc_flags(_ok_row(edv_ml=12.0)) == ["EDV 12.0 ml outside 50-400"]
    assert qc_flags(_ok_row(lv_mass_g=float("nan"))) == []  # missing numbers are not judged
    assert qc_flags(_ok_row(gar=0.85)) == ["GAR 0.850 < 0.9"]
    phases = {"ed": {"stages_at_budget": ["ghd-fine"], "max_shift_mm": 0.4},
              "es": {"stages_at_budget": [], "max_shift_mm": MAX_SHIFT_MM + 1.5}}
    assert qc_flags(_ok_row(), phases) == ["ED stage at its budget: ghd-fine", "ES slice shift 6.5 mm > 5"]
