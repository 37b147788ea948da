"""The studies' HTML reports in a real browser (headless Chromium), their bad input, and the
labelled field files a designer loads in one line.

The browser is Debian's ``chromium`` (``make browser``); where it is missing these tests are
skipped, unless ``WAVECONTROL_REQUIRE_BROWSER`` is set (``.ci/run`` sets it), when they fail."""

from __future__ import annotations

import io
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from studies.html import MAX_ROWS, report_html, write_index, write_report

PUBLISHED = Path(__file__).parents[1] / "docs" / "results"


def _chromium() -> str | None:
    return os.environ.get("CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browser():
    path = _chromium()
    if path is None:
        if os.environ.get("WAVECONTROL_REQUIRE_BROWSER"):
            pytest.fail("no Chromium found (set CHROMIUM or run `make browser`); WAVECONTROL_REQUIRE_BROWSER is set")
        pytest.skip("no Chromium on this machine: `make browser` installs Debian's")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=["--no-sandbox"])
        yield b
        b.close()


def _open(browser, page_path: Path) -> dict:
    """Load a page offline and read back what a person would see: console errors, requests
    beyond the file itself, images (decoded or not), the CSV tables' cells, a screenshot."""
    page = browser.new_page(viewport={"width": 1200, "height": 1400})
    errors, requests = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url) if not r.url.startswith(("file:", "data:")) else None)
    page.goto(page_path.resolve().as_uri(), wait_until="load")
    images = page.evaluate(
        "[...document.images].map(i => ({file: i.dataset.file, ok: i.complete && i.naturalWidth > 0}))"
    )
    tables = page.evaluate(
        """Object.fromEntries([...document.querySelectorAll('table.csv')].map(t => [t.dataset.csv,
            {head: [...t.tHead.rows[0].cells].map(c => c.textContent),
             rows: [...t.tBodies[0].rows].map(r => [...r.cells].map(c => c.textContent))}]))"""
    )
    shot = page.screenshot(full_page=False)
    page.close()
    return dict(errors=errors, requests=requests, images=images, tables=tables, shot=shot)


def _assert_shows_the_folder(seen: dict, folder: Path) -> None:
    assert seen["errors"] == [], f"console errors in {folder}/report.html: {seen['errors']}"
    assert seen["requests"] == [], f"{folder}/report.html fetched {seen['requests']}: it must open offline"
    figures = sorted(p.name for p in folder.iterdir() if p.suffix in (".png", ".gif"))
    assert figures and sorted({i["file"] for i in seen["images"]}) == figures
    assert all(i["ok"] for i in seen["images"]), f"broken images in {folder}: {seen['images']}"
    for csv in sorted(folder.glob("*.csv")):
        df = pd.read_csv(csv)
        assert csv.name in seen["tables"], f"{csv.name} is not shown in {folder}/report.html"
        shown = seen["tables"][csv.name]
        assert shown["head"] == [str(c) for c in df.columns]
        assert len(shown["rows"]) == min(len(df), MAX_ROWS)
        for row, cells in zip(df.head(MAX_ROWS).itertuples(False), shown["rows"]):
            for value, text in zip(row, cells):
                if isinstance(value, float):
                    if math.isnan(value):
                        assert text == ""
                    else:  # 6 significant digits: within half a unit of the sixth
                        assert float(text) == pytest.approx(value, rel=5e-6, abs=1e-300), (csv.name, value, text)
                else:
                    assert text == str(value), (csv.name, value, text)
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(seen["shot"])).convert("L"), dtype=float)
    assert pixels.std() > 10 and (pixels < 200).mean() > 0.01, "the screenshot is blank"


@pytest.mark.parametrize("name", sorted(p.parent.name for p in PUBLISHED.glob("*/results.md")))
def test_every_published_results_folder_renders_in_a_browser(browser, tmp_path, name):
    """Each published folder's report: loads without console errors or network requests, every
    figure decodes, every CSV is a table whose numbers equal the CSV's, the screenshot is not blank."""
    folder = tmp_path / name
    shutil.copytree(PUBLISHED / name, folder)
    page, missing = report_html(folder)
    assert missing == [], missing
    write_report(folder)
    _assert_shows_the_folder(_open(browser, folder / "report.html"), folder)


def test_a_smoke_run_writes_its_report_end_to_end(browser, tmp_path):
    """The demo study writes ``report.html`` itself, with its field file listed, and it renders."""
    from studies import demo

    out = tmp_path / "demo"
    demo.main(["--smoke", "--out", str(out)])
    assert (out / "report.html").exists() and "fields.nc" in (out / "report.html").read_text()
    _assert_shows_the_folder(_open(browser, out / "report.html"), out)


def test_the_report_says_what_is_missing_and_writes_the_rest(tmp_path):
    """A CSV without a column the study reads, a figure that does not decode and a file the study
    writes but the folder lacks are each named; the page is still written with what exists."""
    folder = tmp_path / "landscape"
    shutil.copytree(PUBLISHED / "landscape", folder)
    df = pd.read_csv(folder / "landscape.csv")
    df.drop(columns=["spearman"]).to_csv(folder / "landscape.csv", index=False)
    (folder / "landscape.png").write_bytes(b"\x89PNG\r\n\x1a\n not an image")
    page, missing = report_html(folder)
    assert any("landscape.csv lacks column 'spearman'" in m for m in missing), missing
    assert any("landscape.png does not decode" in m for m in missing), missing
    assert 'data-csv="landscape.csv"' in page and 'id="missing"' in page
    (folder / "landscape.png").unlink()
    _, missing = report_html(folder)
    assert any(m.startswith("landscape.png (the study writes it") for m in missing), missing
    (folder / "config.json").write_text(json.dumps(dict(study="landscape", preset="quick")))
    (folder / "results.json").unlink()
    _, missing = report_html(folder)  # config.json alone: an interrupted run
    assert any(m.startswith("results.json (the run did not finish") for m in missing)
    with pytest.raises(FileNotFoundError, match="holds no study results"):
        report_html(tmp_path)  # the parent: no results.json, no config.json
    with pytest.raises(FileNotFoundError, match="is not a folder"):
        report_html(tmp_path / "nope")


def test_report_command_and_index(tmp_path, capsys):
    from studies.__main__ import main

    for name in ("gbo", "landscape"):
        shutil.copytree(PUBLISHED / name, tmp_path / name)
    assert main(["report", str(tmp_path / "gbo"), str(tmp_path / "landscape")]) == 0
    index = (tmp_path / "index.html").read_text()
    assert 'href="gbo/report.html"' in index and 'href="landscape/report.html"' in index
    assert (tmp_path / "gbo" / "report.html").exists()
    assert main(["report", str(tmp_path / "empty")]) == 2 and "is not a folder" in capsys.readouterr().err
    write_index([tmp_path / "gbo"], tmp_path / "sub" / "i.html")
    assert 'href="../gbo/report.html"' in (tmp_path / "sub" / "i.html").read_text()


def test_field_maps_read_back_as_labelled_arrays(tmp_path):
    """The demo's ``fields.nc``: coordinates in m, pressures in Pa, the layout and the source as
    written, and the scattered field at a grid point equal to the T-matrix solution there."""
    import xarray as xr

    import scatter
    from scatter.scenarios import WORLD, get_configuration
    from studies import demo
    from studies.fields import open_fields

    out = tmp_path / "demo"
    demo.main(["--smoke", "--out", str(out)])
    raw = xr.open_dataset(out / "fields.nc")
    assert raw.x.attrs["units"] == "m" and raw.p_sc_re.attrs["units"] == "Pa"
    ds = open_fields(out / "fields.nc")
    assert ds.p_sc.dtype == complex and ds.p_total.dims == ("y", "x")
    state = np.asarray(json.loads((out / "config.json").read_text())["state"])
    cyl = get_configuration("P4").cylinders(state)
    np.testing.assert_array_equal(ds.cylinder_x.values, cyl.centers[:, 0])
    np.testing.assert_array_equal(ds.cylinder_radius.values, cyl.radii)
    assert (ds.attrs["source_x_m"], ds.attrs["source_y_m"]) == tuple(WORLD.source_position)
    sol = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    iy, ix = 7, 11
    point = np.array([[float(ds.x[ix]), float(ds.y[iy])]])
    assert complex(ds.p_sc.values[iy, ix]) == pytest.approx(complex(sol.scattered(point)[0]), rel=1e-12)
    assert complex(ds.p_total.values[iy, ix]) == pytest.approx(complex(sol.total(point)[0]), rel=1e-12)
    inside = cyl.containing(np.stack(np.meshgrid(ds.x, ds.y), -1).reshape(-1, 2)) >= 0
    assert np.isnan(ds.p_sc.values.ravel()[inside]).all() and not np.isnan(ds.p_sc.values.ravel()[~inside]).any()


def test_a_map_of_the_wrong_shape_is_refused():
    from scatter.scenarios import WORLD, get_configuration
    from studies.fields import field_dataset

    cyl = get_configuration("P1").cylinders(np.array([0.0, 5.0]))
    with pytest.raises(ValueError, match=r"map 'p' has shape \(3, 4\); the grid asks for \(4, 3\)"):
        field_dataset(np.arange(3.0), np.arange(4.0), {"p": np.zeros((3, 4))}, cyl, world=WORLD, description="x")
