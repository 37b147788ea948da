"""The studies' HTML reports in a real browser (headless Chromium), their bad input, and the
labelled field files a designer loads in one line.

The browser is Debian's ``chromium`` (``make browser``; the ``browser`` fixture of ``conftest.py``)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from browser_checks import assert_shows_the_folder, open_page

from studies.html import report_html, write_index, write_report

PUBLISHED = Path(__file__).parents[1] / "docs" / "results"


@pytest.mark.parametrize("name", sorted(p.parent.name for p in PUBLISHED.glob("*/results.md")))
def test_every_published_results_folder_renders_in_a_browser(browser, tmp_path, name):
    """Each published folder's report: loads without console errors or network requests, every
    figure decodes, every CSV is a table whose numbers equal the CSV's, the screenshot is not blank."""
    folder = tmp_path / name
    shutil.copytree(PUBLISHED / name, folder)
    page, missing = report_html(folder)
    assert missing == [], missing
    write_report(folder)
    assert_shows_the_folder(open_page(browser, folder / "report.html"), folder)


def test_a_smoke_run_writes_its_report_end_to_end(browser, tmp_path):
    """The demo study writes ``report.html`` itself, with its field file listed, and it renders."""
    from studies import demo

    out = tmp_path / "demo"
    demo.main(["--smoke", "--out", str(out)])
    assert (out / "report.html").exists() and "fields.nc" in (out / "report.html").read_text()
    assert_shows_the_folder(open_page(browser, out / "report.html"), out)


def test_the_report_says_what_is_missing_and_writes_the_rest(tmp_path):
    """A CSV without a column the study reads, a figure that does not decode and a file the study
    writes but the folder lacks are each named; the page is still written with what exists."""
    folder = tmp_path / "landscape"
    shutil.copytree(PUBLISHED / "landscape", folder)
    df = pd.read_csv(folder / "landscape.csv")
    df.drop(columns=["spearman"]).to_csv(folder / "landscape.csv", index=False)
    (folder / "landscape.png").write_bytes(b"\x89PNG\r\n\x1a\n not an image")
    page, missing = report_html(folder)
    rendering = [m for m in missing if m.startswith("the results page could not be rendered")]
    assert len(rendering) == 1 and rendering[0].endswith(": landscape.csv lacks column 'spearman'"), missing
    assert [m for m in missing if "does not decode" in m] == [m for m in missing if m.startswith("landscape.png")]
    assert len([m for m in missing if m.startswith("landscape.png")]) == 1, missing  # named once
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


def test_raw_html_in_a_page_is_shown_as_text_and_nothing_can_be_fetched(tmp_path):
    """A CSV cell holding a tag (here in the landscape's config column, which its page prints)
    stays text; the page forbids every load but its own data: URIs; a truncated GIF is named."""
    folder = tmp_path / "landscape"
    shutil.copytree(PUBLISHED / "landscape", folder)
    df = pd.read_csv(folder / "landscape.csv")
    df["config"] = df["config"].where(df.index > 0, '<img src="http://example.org/x.png">')
    df.to_csv(folder / "landscape.csv", index=False)
    from PIL import Image

    frames = [Image.new("P", (40, 40), i) for i in range(3)]
    frames[0].save(folder / "control.gif", save_all=True, append_images=frames[1:])
    (folder / "cut.gif").write_bytes((folder / "control.gif").read_bytes()[:-40])
    page, missing = report_html(folder)
    assert '<img src="http' not in page and '&lt;img src="http://example.org/x.png"&gt;' in page  # text, not a tag
    assert "default-src 'none'; img-src data:" in page
    assert 'data-file="control.gif"' in page and any(m.startswith("cut.gif does not decode") for m in missing)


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
    from control.scenarios import WORLD, get_configuration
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
    assert list(ds.cylinder_kind.values) == list(cyl.kind)
    np.testing.assert_array_equal(ds.cylinder_sound_speed.values, cyl.sound_speed)
    assert (ds.attrs["source_x_m"], ds.attrs["source_y_m"]) == tuple(WORLD.source_position)
    sol = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    iy, ix = 7, 11
    point = np.array([[float(ds.x[ix]), float(ds.y[iy])]])
    assert complex(ds.p_sc.values[iy, ix]) == pytest.approx(complex(sol.scattered(point)[0]), rel=1e-12)
    assert complex(ds.p_total.values[iy, ix]) == pytest.approx(complex(sol.total(point)[0]), rel=1e-12)
    inside = cyl.containing(np.stack(np.meshgrid(ds.x, ds.y), -1).reshape(-1, 2)) >= 0
    assert np.isnan(ds.p_sc.values.ravel()[inside]).all() and not np.isnan(ds.p_sc.values.ravel()[~inside]).any()


def test_a_map_of_the_wrong_shape_is_refused():
    from control.scenarios import WORLD, get_configuration
    from studies.fields import field_dataset

    cyl = get_configuration("P1").cylinders(np.array([0.0, 5.0]))
    with pytest.raises(ValueError, match=r"map 'p' has shape \(3, 4\); the grid asks for \(4, 3\)"):
        field_dataset(np.arange(3.0), np.arange(4.0), {"p": np.zeros((3, 4))}, cyl, world=WORLD, description="x")
