"""The comparison table (the paper's Table 2 layout): its rows, Markdown, CSV and figure, and what it refuses."""

import pytest


def test_benchmark_rows_refuse_an_unknown_method():
    from meshrecon.evaluation.comparison import comparison_rows

    with pytest.raises(ValueError, match="method"):
        comparison_rows(methods=["GHD+DVS (paper)"])


def test_a_row_per_case_and_method_written_as_markdown_csv_and_a_figure(tmp_path):
    import csv

    from meshrecon.evaluation.comparison import COLUMNS, comparison_rows, rows_to_csv, rows_to_markdown, write_table

    rows = comparison_rows(cases=("sparse-5",), methods=("Interp+MC",), n_points=2000)
    assert len(rows) == 1 and set(COLUMNS) <= set(rows[0])
    r = rows[0]
    assert r["case"] == "sparse-5" and r["converged"] == "" and 0.5 < r["dice_3d"] < 0.95 and r["watertight"] in (True, False)
    md = rows_to_markdown(rows).splitlines()
    assert md[0].startswith("| case | method | 3-D Dice") and md[2].startswith("| sparse-5 | Interp+MC | ")
    back = list(csv.DictReader(rows_to_csv(rows).splitlines()))
    assert back[0]["method"] == "Interp+MC" and float(back[0]["dice_3d"]) == pytest.approx(r["dice_3d"])
    files = write_table(rows, str(tmp_path / "t"))
    assert sorted(files) == ["comparison.csv", "comparison.md", "comparison.png"]
    assert (tmp_path / "t" / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
