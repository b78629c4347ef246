"""QC pages: the pages' content, and the pages in a real headless browser (Chromium).

The browser tests load each page from disk (no server, no network), check that it loads without
console errors, that the 3-D view draws something, that the batch table sorts and filters and that
a subject's link opens its report; each writes a screenshot under its temporary folder.
"""

import json
import os
import re
import time

import numpy as np
import pandas as pd
import pytest


from _browser import browser, console_errors, full_screenshot, open_page, rendered
from _cli import FAST_SUBJECT, LABELS, SAMPLES, run


def _ok_row(**kw):
    row = {"subject": "S", "status": "ok", "reason": "", "edv_ml": 150.0, "esv_ml": 60.0, "ef_pct": 60.0,
           "lv_mass_g": 120.0, "dice_ed": 0.97, "dice_es": 0.96, "gar": 0.99}
    row.update(kw)
    return row


def _no_network(page_text):
    """Every src/href of the page's markup is local (relative or data:); the scripts' own text is not
    markup (plotly.js carries attribution links as strings)."""
    markup = re.sub(r"<script>.*?</script>", "", page_text, flags=re.S)
    refs = re.findall(r'(?:src|href)="([^"]+)"', markup)
    assert refs and not [r for r in refs if re.match(r"^(https?:)?//", r)], [r for r in refs if "//" in r][:5]


def _loaded_locally(driver):
    """What the page fetched, all from disk (file:) or inline (data:)."""
    urls = driver.execute_script("return performance.getEntriesByType('resource').map(function (e) { return e.name; })")
    assert all(u.startswith(("file:", "data:", "blob:")) for u in urls), urls


@pytest.mark.slow
def test_a_fit_report_in_a_browser(tmp_path, capsys):
    rc, _, err = run(["fit", SAMPLES["ed_sax"], SAMPLES["ed_lax_4ch"], *LABELS, "--out", tmp_path / "fit"], capsys)
    assert rc == 0, err
    page = tmp_path / "fit" / "report.html"
    rep = json.loads((tmp_path / "fit" / "report.json").read_text())
    assert rep["outputs"]["page"] == "report.html"
    text = page.read_text(encoding="utf-8")
    _no_network(text)
    assert text.count('<img src="data:image/png;base64,') == 6  # the 6 slices (the convergence is plotly's)
    assert "2-D Dice of the mesh on every slice" in text and "Slice shifts" in text
    from selenium.webdriver.common.by import By

    with browser() as d:
        open_page(d, page)
        assert d.find_element(By.ID, "dice").text == f"{rep['dice']['overall']:.4f}"
        assert len(d.find_elements(By.CSS_SELECTOR, "#overlays img")) == 6
        assert len(d.find_elements(By.CSS_SELECTOR, "#per-slice tr")) == 1 + 6
        assert rendered(d.find_element(By.ID, "convergence"))
        canvas = d.find_element(By.ID, "mesh3d")
        assert d.find_elements(By.CSS_SELECTOR, "#mesh3d canvas") and rendered(canvas)
        assert console_errors(d) == []
        _loaded_locally(d)
        full_screenshot(d, tmp_path / "fit_report.png")
    assert (tmp_path / "fit_report.png").stat().st_size > 50_000


@pytest.mark.slow
def test_a_cycle_report_in_a_browser(tmp_path, capsys):
    rc, _, err = run(["cycle", SAMPLES["cine_sax"], *LABELS, "--frames", "0,4", "--no-joint", "--out",
                      tmp_path / "cyc"], capsys)
    assert rc == 0, err
    rep = json.loads((tmp_path / "cyc" / "report.json").read_text())
    page = tmp_path / "cyc" / "report.html"
    _no_network(page.read_text(encoding="utf-8"))
    from selenium.webdriver.common.by import By

    with browser() as d:
        open_page(d, page)
        assert d.find_element(By.ID, "ef").text == f"{rep['ef_pct']:.1f} %"
        assert len(d.find_elements(By.CSS_SELECTOR, "#frames tr")) == 1 + 2
        gif = d.find_element(By.CSS_SELECTOR, 'img[src="animation.gif"]')
        assert d.execute_script("return arguments[0].naturalWidth", gif) > 0  # the GIF beside the page loaded
        assert rendered(d.find_element(By.ID, "mesh3d"))
        assert console_errors(d) == []
        _loaded_locally(d)
        full_screenshot(d, tmp_path / "cycle_report.png")


@pytest.fixture(scope="module")
def qc_batch(tmp_path_factory):
    """A 4-subject batch: two good, one with a corrupt file, one with ED and ES swapped."""
    from meshrecon.batch import run_batch, scan_folder
    from meshrecon.lv.phantoms import write_phantom_cohort

    folder = tmp_path_factory.mktemp("qc")
    write_phantom_cohort(str(folder / "data"), 4, seed=2)
    (folder / "data" / "ID0003" / "seg_sa_ES.nii.gz").write_bytes(b"not a NIfTI file")
    df, _ = scan_folder(str(folder / "data"), "ukbb")
    i = df.index[df.subject == "ID0004"][0]
    for a, b in (("ed_sax", "es_sax"), ("ed_lax", "es_lax")):
        df.loc[i, a], df.loc[i, b] = df.loc[i, b], df.loc[i, a]
    df["options"] = FAST_SUBJECT
    df.to_csv(folder / "manifest.csv", index=False)
    result = run_batch(folder / "manifest.csv", folder / "out", workers=2, progress=False)
    return folder / "out", result


@pytest.mark.slow
def test_a_batch_index_in_a_browser(qc_batch, tmp_path, monkeypatch):
    out, result = qc_batch
    assert result.outputs["index"] == os.path.join(str(out), "index.html")
    for s in ("ID0001", "ID0002"):
        assert (out / s / "thumb.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        page = (out / s / "ed" / "report.html").read_text(encoding="utf-8")
        assert '<script src="../../plotly.min.js"></script>' in page and len(page) < 600_000  # the batch's copy
    from selenium.webdriver.common.by import By

    with browser() as d:
        open_page(d, out / "index.html")
        assert console_errors(d) == []
        _loaded_locally(d)
        assert d.find_element(By.ID, "n-flagged").text == "2"
        rows = {r.get_attribute("data-subject"): r for r in d.find_elements(By.CSS_SELECTOR, "#subjects tbody tr")}
        assert set(rows) == {"ID0001", "ID0002", "ID0003", "ID0004"}
        flags = {s: r.find_elements(By.TAG_NAME, "td")[2].text for s, r in rows.items()}
        assert "not a readable NIfTI file" in flags["ID0003"] and "swapped" in flags["ID0004"], flags
        assert flags["ID0001"] == flags["ID0002"] == "ok"
        assert rendered(d.find_element(By.ID, "distributions"))

        def order():
            return [r.get_attribute("data-subject") for r in d.find_elements(By.CSS_SELECTOR, "#subjects tbody tr")]

        ef_header = [h for h in d.find_elements(By.CSS_SELECTOR, "#subjects thead th") if h.text == "EF %"][0]
        ef = result.summary.set_index("subject")["ef_pct"]
        ef_header.click()
        assert order()[-2:] == sorted(["ID0001", "ID0002"], key=lambda s: ef[s])  # ascending, blanks first
        ef_header.click()
        assert order()[:2] == sorted(["ID0001", "ID0002"], key=lambda s: -ef[s])
        d.find_element(By.ID, "flagged-only").click()
        visible = [r.get_attribute("data-subject") for r in d.find_elements(By.CSS_SELECTOR, "#subjects tbody tr")
                   if r.is_displayed()]
        assert sorted(visible) == ["ID0003", "ID0004"]
        d.find_element(By.ID, "flagged-only").click()
        full_screenshot(d, tmp_path / "batch_index.png")
        # a flagged subject with a report: a stricter Dice rule flags the good ones too (the page is rebuilt
        # by `meshrecon report`); its link, in the flagged-only view, opens its report
        import meshrecon.report.qc as qc
        from meshrecon.report import write_page

        monkeypatch.setattr(qc, "MIN_DICE", 0.99)
        write_page(str(out))
        open_page(d, out / "index.html")
        assert d.find_element(By.ID, "n-flagged").text == "4"
        d.find_element(By.ID, "flagged-only").click()
        row = d.find_element(By.CSS_SELECTOR, 'tr[data-subject="ID0001"]')
        assert row.is_displayed() and "Dice ED 0.98" in row.text and "< 0.99" in row.text
        row.find_element(By.LINK_TEXT, "ID0001").click()
        time.sleep(0.5)
        assert d.title == "meshrecon fit: ID0001 ED" and d.find_element(By.ID, "dice").text
        assert rendered(d.find_element(By.ID, "mesh3d")) and console_errors(d) == []


def test_an_index_of_1000_subjects_stays_small(tmp_path):
    """Thumbnails, not images: the index, its thumbnails and plotly.js for 1 000 subjects under 20 MB."""
    from meshrecon.io.volumes import read_label_volumes
    from meshrecon.lv.template import lv_template
    from meshrecon.report import write_batch_index
    from meshrecon.report.figures import thumbnail

    vols = read_label_volumes([SAMPLES["ed_sax"]])
    t = lv_template(800)
    thumb = thumbnail(t.V * 1.0 + vols[0].affine[:3, 3] + 60.0, t.F, vols)
    rng = np.random.default_rng(0)
    rows = []
    for k in range(1000):
        s = f"S{k:04d}"
        (tmp_path / s).mkdir()
        (tmp_path / s / "thumb.png").write_bytes(thumb)
        rows.append(_ok_row(subject=s, ef_pct=float(rng.normal(60, 8)), edv_ml=float(rng.normal(150, 30)),
                            seconds=12.0))
    rows[7].update(status="failed", reason="corrupt")
    write_batch_index(str(tmp_path), pd.DataFrame(rows))
    total = sum(f.stat().st_size for f in tmp_path.rglob("*") if f.is_file())
    index = (tmp_path / "index.html").stat().st_size
    assert total < 20_000_000 and index < 3_000_000, (total, index)
    assert (tmp_path / "index.html").read_text(encoding="utf-8").count('loading="lazy"') == 1000


