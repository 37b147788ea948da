"""``python -m studies NAME [--smoke | --quick | --full] --out DIR [--seed S] [--resume]``;
``python -m studies publish RESULTS_DIR DEST_DIR``: copy a study's results page, with the files it is
rendered from and its figures, into the docs (after checking that the page renders from them);
``python -m studies report DIR [DIR ...] [--index FILE]``: write each folder's ``report.html`` again
(and an index page of several)."""

from __future__ import annotations

import os
import sys

from .registry import STUDIES, get


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        print(f"studies: {', '.join(sorted(STUDIES))}")
        return 0
    name, rest = argv[0], argv[1:]
    if name == "publish":
        return _publish(rest)
    if name == "report":
        return _report(rest)
    try:
        study = get(name)
    except ValueError as err:  # an unknown name: the message lists the valid ones
        print(err, file=sys.stderr)
        return 2
    study.main(rest)
    return 0


def _publish(argv) -> int:
    import argparse
    from pathlib import Path

    from .report import publish

    ap = argparse.ArgumentParser(prog="python -m studies publish", description="copy a results page into the docs")
    ap.add_argument("results", type=Path, help="a study's output folder (with results.md and results.json)")
    ap.add_argument("dest", type=Path, help="the docs folder to write, e.g. docs/results/table1")
    args = ap.parse_args(argv)
    try:
        print(publish(args.results, args.dest))
    except (FileNotFoundError, ValueError) as err:  # no page there, or one that its files do not render to
        print(err, file=sys.stderr)
        return 2
    return 0


def _report(argv) -> int:
    import argparse
    from pathlib import Path

    from .html import _write_page, report_html, write_index

    ap = argparse.ArgumentParser(prog="python -m studies report", description="write report.html of results folders")
    ap.add_argument("folders", type=Path, nargs="+", help="study output folders")
    ap.add_argument(
        "--index", type=Path, default=None, help="index page (default: index.html beside the folders, for several)"
    )
    args = ap.parse_args(argv)
    found = {}
    for folder in args.folders:
        try:
            page, missing = found[folder] = report_html(folder)
        except FileNotFoundError as err:
            print(err, file=sys.stderr)
            return 2
        path = _write_page(folder, page)
        print(f"{path}" + (f" (missing or broken: {'; '.join(missing)})" if missing else ""))
    if args.index or len(args.folders) > 1:
        common = Path(os.path.commonpath([f.resolve() for f in args.folders]))
        # folders in unrelated places (common root "/"): the index goes to the working directory
        dest = args.index or (common / "index.html" if common.parent != common else Path("index.html"))
        print(write_index(args.folders, dest, {f: m for f, (_, m) in found.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
