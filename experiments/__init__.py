"""brickpile experiments: the paired comparison, its sweeps, and their analysis.

The run pipeline (this package): :mod:`~experiments.protocol` (settings and seeds),
:mod:`~experiments.episode` (one episode), :mod:`~experiments.store` (the run directory),
:mod:`~experiments.runner` (resumable, parallel runs), :mod:`~experiments.compare` and
:mod:`~experiments.sweep` (the command lines), :mod:`~experiments.stats` (re-analysis command),
:mod:`~experiments.demo` (``make demo``). Subpackages: :mod:`experiments.analysis` (statistics,
figures, reports), :mod:`experiments.bench` (benchmarks), :mod:`experiments.train` (learned
baselines). Every column and figure is explained in ``experiments/README.md``.
"""
