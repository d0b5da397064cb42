"""Analysis of finished runs, from their saved files only (no simulation).

* :mod:`experiments.analysis.statistics` — the tests and summaries of a run's tables;
* :mod:`experiments.analysis.figures` — ``boxplot.png``, ``scenes.png``, ``pipeline.png``;
* :mod:`experiments.analysis.report` — ``summary.json`` / ``summary.md`` and :func:`analyse`;
* :mod:`experiments.analysis.regime` — the sweep's per-condition table and regime map.

Imports go one way: ``report`` and ``regime`` use ``statistics`` and ``figures``, which use
neither; nothing here imports the run pipeline beyond :mod:`experiments.store` and
:mod:`experiments.protocol`.
"""
