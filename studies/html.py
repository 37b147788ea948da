"""One page per results folder: a self-contained ``report.html`` that opens offline.

The page holds the study's results page (its ``render``, from the folder's own files, with the
goals met or missed), every CSV of the folder as a table, every figure and animation embedded
(``data:`` URIs: nothing is fetched from the network), the labelled field files, and the
provenance (commit, date, command, machine, versions, configuration, timings, the hashes of the
models used). What a study should have written but the folder lacks, a CSV without the columns
the study reads, or a figure that does not decode is listed at the top, and the rest is still
written. ``python -m studies report DIR [DIR ...] [--index FILE]`` renders folders again and an
index page for several.
"""

from __future__ import annotations

import base64
import html
import json
import os
import re
from pathlib import Path

import pandas as pd

from .registry import STUDIES, get

__all__ = ["write_report", "report_html", "write_index", "MAX_ROWS"]

#: Rows of a CSV shown in the page; longer tables are cut there (the page says so).
MAX_ROWS = 2000
#: Nothing but the page itself and its data: URIs may load (an offline page, whatever its content).
_CSP = (
    '<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; img-src data:; '
    "style-src 'unsafe-inline'\">"
)
_IMAGES = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}
_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 2px 6px; text-align: right; }
table.csv td { white-space: nowrap; }
th { background: #eee; }
td:first-child, th:first-child { text-align: left; }
.missing { background: #fff3cd; border: 1px solid #e0b000; padding: 0.6em 1em; }
.met { background: #d4edda; } .missed { background: #f8d7da; }
img { max-width: 100%; }
figure { margin: 1em 0; } figcaption { font-size: 0.85em; color: #555; }
pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; font-size: 0.8em; }
details { margin: 0.4em 0; }
.scroll { overflow-x: auto; }
"""


def _study(folder: Path, missing: list | None = None) -> tuple[str | None, dict]:
    """The study that wrote ``folder`` and its provenance (``results.json``, else ``config.json``);
    a file that does not parse is named in ``missing`` and the next one is tried."""
    for name in ("results.json", "config.json"):
        path = folder / name
        if path.exists():
            try:
                meta = json.loads(path.read_text())
            except ValueError as err:
                if missing is not None:
                    missing.append(f"{name} could not be read as JSON ({err})")
                continue
            if isinstance(meta, dict):
                return meta.get("study"), meta
    return None, {}


def _data_uri(path: Path) -> str:
    """``path`` as a ``data:`` URI after checking that it decodes as an image (PIL)."""
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        im.verify()  # raises on a corrupt header or checksum
    with Image.open(path) as im:  # verify() misses truncated GIFs: decode every frame
        for frame in ImageSequence.Iterator(im):
            frame.load()
    return f"data:{_IMAGES[path.suffix.lower()]};base64," + base64.b64encode(path.read_bytes()).decode()


def _cell(v) -> str:
    if isinstance(v, float):
        if v != v:
            return ""
        if v.is_integer() and abs(v) < 1e15:  # an integer in a column that holds NaN: shown whole
            return str(int(v))
        return format(v, ".6g")
    return html.escape(str(v))


def _table(df: pd.DataFrame, name: str) -> str:
    """An HTML table of ``df`` (every value as the CSV holds it, floats to 6 significant digits)."""
    shown = df.head(MAX_ROWS)
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in shown.columns)
    body = "\n".join("<tr>" + "".join(f"<td>{_cell(v)}</td>" for v in row) + "</tr>" for row in shown.itertuples(False))
    cut = f"<p>First {MAX_ROWS} of {len(df)} rows.</p>" if len(df) > MAX_ROWS else ""
    return f'<table class="csv" data-csv="{html.escape(name)}"><thead><tr>{head}</tr></thead><tbody>\n{body}\n</tbody></table>{cut}'


def _results_page(folder: Path, study, expected, csvs: dict, missing: list) -> tuple[str, set]:
    """The study's results page as HTML (raw HTML in it escaped), its images embedded; the image
    files it shows (or found broken)."""
    import markdown

    if study is None:
        return "", set()
    try:
        text = study.results_page(folder)
    except Exception as err:  # noqa: BLE001 - a page that cannot render is reported, the rest is still written
        # a column the study reads and its CSV lacks: KeyError(column) from pandas, or a row's field
        columns = []
        if isinstance(err, AttributeError) and isinstance(getattr(err, "name", None), str):
            columns = [err.name]
        elif isinstance(err, KeyError) and err.args and isinstance(err.args[0], str):
            # KeyError('x'), or pandas' "Label(s) ['x', 'y'] do not exist" / "Column(s) [...]"
            listed = re.search(r"\[(.*)\]", err.args[0])
            columns = re.findall(r"'([^']+)'", listed.group(1)) if listed else [err.args[0]]
        sources = [n for n in expected if csvs.get(n) is not None]
        lacking = [f"{n} lacks column {c!r}" for n in sources for c in columns if c not in csvs[n].columns]
        missing.append(
            f"the results page could not be rendered ({type(err).__name__}: {err})"
            + (f": {'; '.join(lacking)}" if lacking else "")
        )
        return "", set()
    md = markdown.Markdown(extensions=["tables"])
    md.preprocessors.deregister("html_block")  # raw HTML in a page (a CSV cell, say) is shown as text
    md.inlinePatterns.deregister("html")
    page = md.convert(text)
    shown, broken = set(), set()

    def embed(match):
        from urllib.parse import unquote

        tag = match.group(0)
        src = re.search(r'src="([^"]*)"', tag)
        name = unquote(html.unescape(src.group(1))) if src else ""
        path = (folder / name).resolve()
        if path.suffix.lower() not in _IMAGES or not path.is_file() or folder.resolve() not in path.parents:
            return tag  # not a figure of this folder: left as the page wrote it
        rel = path.relative_to(folder.resolve()).as_posix()
        try:
            uri = _data_uri(path)
        except Exception as err:  # noqa: BLE001
            missing.append(f"{rel} does not decode as an image ({type(err).__name__}: {err})")
            broken.add(rel)
            return f"<em>[{html.escape(rel)}: not shown, the file does not decode]</em>"
        shown.add(rel)
        alt = re.search(r'alt="([^"]*)"', tag)
        return f'<img src="{uri}" alt="{alt.group(1) if alt else ""}" data-file="{html.escape(rel)}">'

    page = re.sub(r"<img\b[^>]*>", embed, page)
    shown |= broken  # a broken figure is named once
    # goals: colour the cells that say met or missed
    page = re.sub(
        r"<td>((?:<strong>)?)(met|missed)\b", lambda m: f'<td class="{m.group(2)}">{m.group(1)}{m.group(2)}', page
    )
    return page, shown


def report_html(folder) -> tuple[str, list[str]]:
    """The page of a results folder and the list of what is missing or broken in it.

    Raises:
        FileNotFoundError: ``folder`` does not exist or holds no study results (neither
            ``results.json`` nor ``config.json``).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder} is not a folder: pass a study's output folder (--out)")
    missing = []
    name, meta = _study(folder, missing)
    if not meta:
        raise FileNotFoundError(
            f"{folder} holds no study results (neither results.json nor config.json): pass the folder a study "
            "wrote with --out"
        )
    study = get(name) if name in STUDIES else None
    if not (folder / "results.json").exists():
        missing.append("results.json (the run did not finish: rerun the study with --resume)")
    expected = study.result_files(meta) if study else ()
    missing += [
        f"{file} (the study writes it; the run did not, or it was removed)"
        for file in expected
        if not (folder / file).exists()
    ]
    csvs = {}
    for path in sorted(folder.glob("*.csv")):
        try:
            csvs[path.name] = pd.read_csv(path)
        except Exception as err:  # noqa: BLE001
            csvs[path.name] = None
            missing.append(f"{path.name} could not be read as a CSV ({type(err).__name__}: {err})")
    results, shown = _results_page(folder, study, expected, csvs, missing)
    figures = []
    for path in sorted(folder.iterdir()):
        if path.suffix.lower() in _IMAGES and path.name not in shown:
            try:
                figures.append((path.name, _data_uri(path)))
            except Exception as err:  # noqa: BLE001 - a broken figure is named, the rest is still shown
                missing.append(f"{path.name} does not decode as an image ({type(err).__name__}: {err})")

    parts = []
    title = f"{name or 'study'} ({meta.get('preset', '?')} preset)"
    parts.append(
        f'<p class="study"><strong>{html.escape(title)}</strong></p>' if results else f"<h1>{html.escape(title)}</h1>"
    )
    line = (
        f"Commit <code>{html.escape(str(meta.get('commit', '?')))}</code>"
        + (" (with uncommitted changes)" if meta.get("dirty") else "")
        + f", {html.escape(str(meta.get('date', meta.get('started', '?'))))}, {html.escape(str(meta.get('machine', '')))}"
    )
    parts.append(f"<p>{line}</p>")
    if missing:
        items = "".join(f"<li>{html.escape(m)}</li>" for m in missing)
        parts.append(f'<div class="missing" id="missing"><strong>Missing or broken</strong><ul>{items}</ul></div>')
    if results:
        parts.append(f'<section id="results">{results}</section>')
    parts.append('<section id="tables"><h2>Tables</h2>')
    for name, df in csvs.items():
        if df is not None:
            parts.append(
                f"<details open><summary>{html.escape(name)} ({len(df)} rows)</summary>{_table(df, name)}</details>"
            )
    parts.append("</section>")
    if figures:
        parts.append('<section id="figures"><h2>Figures and animations</h2>')
        for name, uri in figures:
            parts.append(
                f'<figure><img src="{uri}" alt="{html.escape(name)}" data-file="{html.escape(name)}">'
                f"<figcaption>{html.escape(name)}</figcaption></figure>"
            )
        parts.append("</section>")
    fields = sorted(folder.glob("*.nc"))
    if fields:
        items = "".join(
            f"<li><code>{html.escape(p.name)}</code> ({p.stat().st_size / 1e6:.2f} MB): "
            f"<code>xarray.open_dataset(&quot;{html.escape(p.name)}&quot;)</code></li>"
            for p in fields
        )
        parts.append(f'<section id="fields"><h2>Labelled field data</h2><ul>{items}</ul></section>')
    parts.append(_provenance(folder, meta, csvs))
    body = "\n".join(parts)
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        + _CSP
        + f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head>\n<body>\n{body}\n</body></html>\n"
    )
    return page, missing


def _provenance(folder: Path, meta: dict, csvs: dict) -> str:
    rows = "".join(
        f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(json.dumps(v) if isinstance(v, (dict, list)) else str(v))}</td></tr>"
        for k, v in meta.items()
    )
    parts = ['<section id="provenance"><h2>Provenance</h2>', f"<table>{rows}</table>"]
    hashes = set()
    for df in csvs.values():
        if df is not None and "model_sha256" in df.columns:
            hashes |= {h for h in df.model_sha256.dropna().astype(str) if h}
    for manifest in sorted(folder.glob("**/MANIFEST.json")):
        try:
            hashes |= {str(e["sha256"]) for e in json.loads(manifest.read_text())["models"].values()}
        except (KeyError, ValueError, TypeError, AttributeError):
            pass  # not a models manifest this page can read: its models are listed by the CSVs
    if hashes:
        parts.append(
            "<h3>Models (SHA-256)</h3><ul>" + "".join(f"<li><code>{h}</code></li>" for h in sorted(hashes)) + "</ul>"
        )
    for name in ("versions.json", "config.json"):
        path = folder / name
        if path.exists():
            parts.append(f"<h3>{name}</h3><pre>{html.escape(path.read_text())}</pre>")
    parts.append("</section>")
    return "\n".join(parts)


def write_report(folder) -> Path:
    """Write ``report.html`` in ``folder`` (atomically); return its path."""
    folder = Path(folder)
    page, _ = report_html(folder)
    return _write_page(folder, page)


def _write_page(folder: Path, page: str) -> Path:
    path = Path(folder) / "report.html"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(page, encoding="utf-8")
    os.replace(tmp, path)
    return path


def write_index(folders, dest, missing: dict | None = None) -> Path:
    """An index page at ``dest`` linking each folder's ``report.html`` (relative links), with its
    study, preset, commit, date and what is missing (``missing``: ``{folder: list}`` of folders
    already rendered; the others are rendered here to count it)."""
    from urllib.parse import quote

    dest = Path(dest)
    known = {Path(f): m for f, m in (missing or {}).items()}
    rows = []
    for folder in map(Path, folders):
        study, meta = _study(folder)
        lacking = known[folder] if folder in known else report_html(folder)[1]

        link = quote(Path(os.path.relpath(folder / "report.html", dest.parent)).as_posix())
        rows.append(
            f'<tr><td><a href="{html.escape(link)}">{html.escape(str(folder))}</a></td><td>{html.escape(str(study))}</td>'
            f"<td>{html.escape(str(meta.get('preset', '')))}</td><td><code>{html.escape(str(meta.get('commit', ''))[:10])}</code></td>"
            f"<td>{html.escape(str(meta.get('date', '')))}</td><td>{len(lacking) or ''}</td></tr>"
        )
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>wavecontrol results</title>'
        f"<style>{_STYLE}</style></head>\n<body><h1>Results</h1>\n<table><thead><tr><th>folder</th><th>study</th>"
        "<th>preset</th><th>commit</th><th>date</th><th>missing or broken</th></tr></thead><tbody>\n"
        + "\n".join(rows)
        + "\n</tbody></table></body></html>\n"
    )
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(page, encoding="utf-8")
    return dest
