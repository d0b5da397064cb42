"""Benchmarks a user reruns, one module per part: ``python -m experiments.bench.bench_<part>``.

``bench_env`` (reset, grasp step, sensor render, physics speed), ``bench_steps`` (env and
``DecisionEnv`` steps per second per physics mode), ``bench_physics`` (``physics="fast"`` or
``"sleep"`` against ``"full"`` on the same grasps), ``bench_perception`` (per stage),
``bench_sampler`` (Algorithms 1-3 against a pure-Python version), ``bench_planner`` (grasp
planning per belief, a new process's first belief), ``bench_agents`` (the whole decision
cycle), ``bench_grasps`` (the agents' grasp success), ``bench_protocol`` (the paper's protocol,
serial against parallel) and ``bench_sweep`` (sweep throughput, 1 worker against 2). Each is
listed in BENCHMARKS.md with its command and figures.
"""

PERTURB_RAD = 1e-9
"""The perturbation of the physics benches' reference (``bench_physics``, ``push_physics``):
every arm joint moved by this much (normal, rad)."""
