"""What a person sees of a results page in headless Chromium, and the checks every report must pass."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from studies.html import MAX_ROWS


def open_page(browser, page_path: Path) -> dict:
    """Load a copy of the page alone in an empty folder (so that it cannot lean on the files beside
    it) and read back what a person would see: console errors, requests beyond the page itself,
    images (decoded or not), the CSV tables' cells, a screenshot."""
    import shutil
    import tempfile

    alone = Path(tempfile.mkdtemp()) / "report.html"
    shutil.copy2(page_path, alone)
    page_path = alone
    page = browser.new_page(viewport={"width": 1200, "height": 1400})
    errors, requests = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on(
        "request",
        lambda r: requests.append(r.url) if r.url != page_path.as_uri() and not r.url.startswith("data:") else None,
    )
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


def assert_shows_the_folder(seen: dict, folder: Path) -> None:
    assert seen["errors"] == [], f"console errors in {folder}/report.html: {seen['errors']}"
    assert seen["requests"] == [], f"{folder}/report.html fetched {seen['requests']}: it must open offline"
    figures = sorted(p.name for p in folder.iterdir() if p.suffix.lower() in (".png", ".gif", ".jpg", ".jpeg"))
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
