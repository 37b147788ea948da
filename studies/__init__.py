"""Scripts that reproduce the paper's comparisons: ``python -m studies NAME --quick --out DIR``."""
