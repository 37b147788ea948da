"""``python -m studies NAME [--smoke | --quick | --full] --out DIR [--seed S] [--resume]``."""

from __future__ import annotations

import importlib
import sys

#: Study name -> module under ``studies`` whose ``main(argv)`` runs it.
STUDIES = {"demo": "demo", "crossval": "crossval", "gbo": "gbo", "prediction": "prediction", "table1": "table1",
           "landscape": "landscape"}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        print(f"studies: {', '.join(sorted(STUDIES))}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in STUDIES:
        print(f"unknown study {name!r}; valid studies are {sorted(STUDIES)}", file=sys.stderr)
        return 2
    importlib.import_module(f"studies.{STUDIES[name]}").main(rest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
