"""``python -m learning generate ...`` (datasets), ``python -m learning train ...`` (models) and
``python -m learning sac ...`` (the model-free SAC baseline, :mod:`learning.sac`)."""

from __future__ import annotations

import sys

COMMANDS = ("generate", "train", "sac")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    if argv[0] not in COMMANDS:
        print(f"unknown command {argv[0]!r}; valid commands are {list(COMMANDS)}", file=sys.stderr)
        return 2
    if argv[0] == "generate":
        from .generation import main as run
    elif argv[0] == "train":
        from .training import main as run
    else:
        from .sac import main as run
    run(argv[1:])
    return 0


if __name__ == "__main__":
    sys.exit(main())
