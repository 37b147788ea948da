"""The studies by name: ``python -m studies NAME`` runs the :class:`~studies._study.Study` of the
module ``studies.NAME`` (its ``STUDY``), and a results folder's page is rendered by the study its
``results.json`` names. A module is imported when its study is asked for: the names alone load none."""

from __future__ import annotations

import importlib

#: Every study, by the name of its module under ``studies``.
STUDIES = tuple(
    (
        "demo crossval gbo optimum prediction table1 landscape ablation broadband lens truncation goal_search "
        "active_rounds generalization data_reach shapes shapes_design"
    ).split()
)


def get(name: str):
    """The study ``name`` (a ValueError names it and lists the valid studies)."""
    if name not in STUDIES:
        raise ValueError(f"unknown study {name!r}; valid studies are {sorted(STUDIES)}")
    return importlib.import_module(f"studies.{name}").STUDY
