"""Benchmarks, one module per part: ``python -m experiments.bench.bench_<part> [--full]``.

``bench_env`` (reset, grasp step, sensor render, physics speed), ``bench_perception`` (per
stage), ``bench_sampler`` (Algorithms 1-3 against a pure-Python version), ``bench_agents`` (the
whole decision cycle), ``bench_protocol`` (the paper's protocol, serial against parallel) and
``bench_sweep`` (sweep throughput, 1 worker against 2). Figures, with the machine, load and
command of each run, are in BENCHMARKS.md.
"""
