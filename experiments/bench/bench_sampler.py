"""Benchmark of the composition sampler (Algorithms 1-3) against a pure-Python/NumPy version.

Run ``python -m experiments.bench.bench_sampler`` (small default: 3 seeds per graph, pure-Python
Algorithm 2 on the 10-segment graphs only) or ``--full`` (11 seeds, pure-Python Algorithm 2 up to
20 segments). Graphs: planar-like Delaunay graphs (mean degree about 4) of 10, 20, 40 and 80
segments with the *confident* and *hard* probability workloads of :mod:`sampler.synthetic`.

Reported per graph: Gibbs steps per second (numba, one core; the CFTP inner loop without
recording and the public ``gibbs_chain``), the same for a straightforward pure-Python step and
their ratio; CFTP horizon, coalescence rate and time; ESS reached and samples generated; the wall
time of Algorithm 2 at the paper's settings, single-threaded and with ``parallel=True``; and
where it is run, the pure-Python Algorithm 2's time, its ratio, and whether its particles are
bit-identical to the numba ones (they use the same random numbers). First-call (compile) time is
measured once in a fresh process with an empty numba cache, and again with the cache warm.

``--coupled`` instead measures the coupled graphs of the ESS target (40 patches, mean degree 4
and the densest planar-like graph, about 5.4, confident probabilities): Algorithm 2 at the
paper's settings, then with ``t_max`` raised until the minimum ESS reaches 200. The long run
gives the chain's steps per unit of ESS (steps generated / ESS reached), hence the steps it needs
for an ESS of 200 and, at the measured step rate, the least time any kernel built from
Algorithm 1's steps needs for it (see :mod:`sampler.gibbs` for why no other move keeps the
chain's law).

``--laws`` runs both laws on the coupled graphs, back to back per seed: Algorithm 2 at the
paper's settings with ``law="paper"`` and ``law="partition"`` (:mod:`sampler.partition`), and
both with ``t_max="auto"`` (time budget 2 s, or ``--budget``); then, per bond rule, the SW-cut
chain's steps per unit of minimum ESS on three graphs (``--bonds``). ``--decisions`` segments
the OSD test frames (``BRICKPILE_OSD`` or the default OSD root) with the real-frame pair model
and samples every frame's graph with the same four settings: the fraction of beliefs
converged and their cost; ``--sim-decisions N`` does the same on the first decision of N
simulated scenes of the six bin conditions of the perception map's osd segmenter (temperature
1, 2 and 4, one colour and four).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from collections import deque

import numpy as np

from sampler import SamplerConfig, gibbs_chain, sample_compositions
from sampler.cftp import start_states
from sampler.ess import indicator_ess
from sampler.gibbs import draw_steps, run_chain
from sampler.graph import GroupGraph, prepare_graph
from sampler.synthetic import WORKLOADS, pair_probabilities, planar_graph

SIZES = (10, 20, 40, 80)


# --- a straightforward pure-Python / NumPy implementation of the same algorithms -------------


class PythonSampler:
    """Algorithms 1-3 in plain Python (lists, deque) with NumPy for sums, draws and the ESS.

    It sums log-odds in the same order as the numba kernels (sorted U x sorted V) and draws the
    same random numbers, so its output is bit-identical to :func:`sampler.sample_compositions`.
    """

    def __init__(self, group: GroupGraph) -> None:
        self.group = group
        ptr, nbr, eid = group.ptr.tolist(), group.nbr.tolist(), group.eid.tolist()
        self.adj = [
            list(zip(nbr[ptr[v] : ptr[v + 1]], eid[ptr[v] : ptr[v + 1]], strict=True))
            for v in range(len(ptr) - 1)
        ]
        self.ei, self.ej = group.ei.tolist(), group.ej.tolist()
        self.lo = group.log_odds.tolist()

    def _component(self, s: list[bool], root: int, target: int) -> list[int] | None:
        seen = {root}
        order = [root]
        queue = deque([root])
        while queue:
            x = queue.popleft()
            for y, e in self.adj[x]:
                if s[e] and y not in seen:
                    if y == target:
                        return None
                    seen.add(y)
                    order.append(y)
                    queue.append(y)
        return order

    def step(self, s: list[bool], e: int, r: float) -> None:
        """Algorithm 1 in place."""
        i, j = self.ei[e], self.ej[e]
        s[e] = False
        U = self._component(s, i, j)
        if U is None:
            total = self.lo[i][j]
        else:
            V = sorted(self._component(s, j, -1))
            total = 0.0
            for u in sorted(U):  # the kernels' canonical order: sorted U x sorted V
                row = self.lo[u]
                for v in V:
                    total += row[v]
        s[e] = total > r

    def cftp(self, n_start: int, max_horizon: int, rng: np.random.Generator):
        e_count = self.group.n_edges
        init = [tuple(row) for row in start_states(e_count, n_start, rng).tolist()]
        w_past: list[int] = []
        r_past: list[float] = []
        horizon = 1
        while 2 * horizon <= max_horizon:
            horizon *= 2
            w, r = draw_steps(rng, e_count, horizon - len(w_past))
            w_past += w.tolist()
            r_past += r.tolist()
            states = set(init)
            for t in range(horizon - 1, -1, -1):
                nxt = set()
                for state in states:
                    s = list(state)
                    self.step(s, w_past[t], r_past[t])
                    nxt.add(tuple(s))
                states = nxt
            if len(states) == 1:
                return np.array(states.pop(), dtype=bool), horizon
        raise RuntimeError("the pure-Python benchmark only runs graphs whose CFTP coalesces")

    def algorithm2(self, config: SamplerConfig, rng: np.random.Generator) -> np.ndarray:
        e_count = self.group.n_edges
        first, horizon = self.cftp(config.n_start, config.cftp_max_horizon, rng)
        history = [first.copy()]
        s = first.tolist()
        picks = np.zeros(e_count, dtype=np.int64)
        thin = max(1, e_count // 2)
        t, ess_min = 1, 0.0
        while (ess_min < config.n_ess or t < config.n_particles) and t < config.t_max:
            target = min(horizon, config.t_max)
            w, r = draw_steps(rng, e_count, target - t)
            for e, thr in zip(w.tolist(), r.tolist(), strict=True):
                self.step(s, e, thr)
                history.append(np.array(s, dtype=bool))
            picks += np.bincount(w, minlength=e_count)
            t, horizon = target, 2 * horizon
            ess_min = float(indicator_ess(np.array(history[::thin]), picks).min())
        keep = (np.arange(config.n_particles) * t) // config.n_particles
        return np.array(history)[keep]


class NumpyStep:
    """The textbook NumPy version of Algorithm 1: bool-array state, BFS over Python adjacency
    lists, and line 8 as ``L[np.ix_(U, V)].sum()`` (the baseline the issue names)."""

    def __init__(self, group: GroupGraph) -> None:
        self.py = PythonSampler(group)
        self.lo = group.log_odds

    def step(self, s: np.ndarray, e: int, r: float) -> None:
        i, j = self.py.ei[e], self.py.ej[e]
        s[e] = False
        state = s.tolist()
        U = self.py._component(state, i, j)
        if U is None:
            total = self.lo[i, j]
        else:
            V = self.py._component(state, j, -1)
            total = self.lo[np.ix_(U, V)].sum()
        s[e] = total > r


def python_sample_compositions(n, edges, prob, config: SamplerConfig, seed: int) -> np.ndarray:
    """Pure-Python Algorithm 2 with the numba version's seeding; returns ``delta``."""
    graph = prepare_graph(n, edges, prob, config.eps)
    rng = np.random.default_rng(seed)
    active = [g for g in graph.groups if g.n_edges > 0]
    seeds = rng.integers(0, 2**63 - 1, size=len(active), dtype=np.int64)
    delta = np.zeros((config.n_particles, graph.edges.shape[0]), dtype=bool)
    for group, group_seed in zip(active, seeds, strict=True):
        particles = PythonSampler(group).algorithm2(config, np.random.default_rng(group_seed))
        delta[:, group.edge_index] = particles
    return delta


# --- measurements ----------------------------------------------------------------------------


CHAIN_CHUNK = 20_000
"""Steps per ``run_chain`` call in the kernel-rate measurement (bounds the recorded states)."""


def _steps_per_second_numba(group: GroupGraph, n_steps: int) -> float:
    """Algorithm-1 steps per second through the public ``sampler.gibbs.run_chain``.

    The chain runs in chunks of :data:`CHAIN_CHUNK` steps, each starting where the last ended;
    ``run_chain`` records every state, which this rate includes.
    """
    w, r = draw_steps(np.random.default_rng(1), group.n_edges, n_steps)
    state = np.zeros(group.n_edges, dtype=bool)
    run_chain(group, state, w[:100], r[:100])  # compile
    t0 = time.perf_counter()
    for k in range(0, n_steps, CHAIN_CHUNK):
        states = run_chain(group, state, w[k : k + CHAIN_CHUNK], r[k : k + CHAIN_CHUNK])
        state = states[-1]
    return n_steps / (time.perf_counter() - t0)


def _steps_per_second_python(group: GroupGraph, seconds: float, numpy_style: bool) -> float:
    sampler = NumpyStep(group) if numpy_style else PythonSampler(group)
    w, r = draw_steps(np.random.default_rng(1), group.n_edges, 1_000_000)
    w, r = w.tolist(), r.tolist()
    s = np.zeros(group.n_edges, dtype=bool) if numpy_style else [False] * group.n_edges
    t0 = time.perf_counter()
    k = 0
    while True:
        for _ in range(1000):
            sampler.step(s, w[k], r[k])
            k += 1
        elapsed = time.perf_counter() - t0
        if elapsed > seconds or k + 1000 > len(w):
            return k / elapsed


def _gibbs_chain_rate(n, edges, prob, n_steps: int) -> float:
    gibbs_chain(n, edges, prob, n_steps=100, seed=0)
    t0 = time.perf_counter()
    gibbs_chain(n, edges, prob, n_steps=n_steps, seed=0)
    return n_steps / (time.perf_counter() - t0)


def compile_times() -> tuple[float, float]:
    """Seconds for import + first sample_compositions in a fresh process: cold and warm cache."""
    code = (
        "import time; t = time.perf_counter(); import numpy as np; "
        "from sampler import sample_compositions, gibbs_chain; "
        "e = np.array([[0, 1], [1, 2], [0, 2]]); p = np.full((3, 3), 0.4); "
        "sample_compositions(3, e, p, seed=0); gibbs_chain(3, e, p, n_steps=10); "
        "print(time.perf_counter() - t)"
    )
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for _ in range(2):
            res = subprocess.run(
                [sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True
            )
            out.append(float(res.stdout.strip().splitlines()[-1]))
    return out[0], out[1]


def bench_graph(n: int, workload: str, seeds: int, python_alg2: bool, chain_steps: int) -> dict:
    rng = np.random.default_rng(1000 + n)
    edges = planar_graph(n, rng)
    prob = pair_probabilities(n, workload, np.random.default_rng(2000 + n + len(workload)))
    graph = prepare_graph(n, edges, prob)
    row: dict = {
        "n": n,
        "workload": workload,
        "E": int(edges.shape[0]),
        "groups": len(graph.groups),
    }
    row["numba_Msps"] = _steps_per_second_numba(graph.whole, chain_steps) / 1e6
    row["chain_Msps"] = _gibbs_chain_rate(n, edges, prob, chain_steps // 4) / 1e6
    row["python_ksps"] = _steps_per_second_python(graph.whole, 1.0, False) / 1e3
    row["numpy_ksps"] = _steps_per_second_python(graph.whole, 1.0, True) / 1e3
    row["step_ratio"] = row["numba_Msps"] * 1e3 / row["python_ksps"]
    row["numpy_ratio"] = row["numba_Msps"] * 1e3 / row["numpy_ksps"]
    serial, parallel, horizons, coalesced, cftp_s, ess, generated = [], [], [], [], [], [], []
    config, config_par = SamplerConfig(), SamplerConfig(parallel=True)
    sample_compositions(n, edges, prob, config_par, seed=10_000)  # compile / warm threads
    for seed in range(seeds):
        dist = sample_compositions(n, edges, prob, config, seed=seed)
        serial.append(dist.seconds)
        parallel.append(sample_compositions(n, edges, prob, config_par, seed=seed).seconds)
        horizons.append(dist.cftp_horizon)
        coalesced.append(dist.cftp_coalesced)
        cftp_s.append(sum(s.cftp_seconds for s in dist.group_stats))
        ess.append(dist.ess_min)
        generated.append(dist.n_generated)
    row.update(
        alg2_ms=1e3 * float(np.median(serial)),
        alg2_par_ms=1e3 * float(np.median(parallel)),
        alg2_max_ms=1e3 * float(np.max(serial)),
        horizon=int(np.median(horizons)),
        coalesced=float(np.mean(coalesced)),
        cftp_ms=1e3 * float(np.median(cftp_s)),
        ess=float(np.median(ess)),
        generated=int(np.median(generated)),
    )
    if python_alg2 and all(coalesced):
        t0 = time.perf_counter()
        delta_py = python_sample_compositions(n, edges, prob, config, seed=0)
        row["python_alg2_s"] = time.perf_counter() - t0
        row["alg2_ratio"] = row["python_alg2_s"] / serial[0]
        reference = sample_compositions(n, edges, prob, config, seed=0).delta
        row["identical"] = bool(np.array_equal(delta_py, reference))
    return row


COUPLED_N = 40
COUPLED_DEGREES = (4.0, 6.0)
"""The issue's coupled graphs: 40 patches, mean degree 4 and 6 requested (a planar-like graph of
40 points tops out near 5.4, which the second one reaches)."""
COUPLED_LONG_T_MAX = 2**23
"""``t_max`` of the long runs: 64 times the paper's 131072."""


def bench_coupled(seeds: int, long_t_max: int = COUPLED_LONG_T_MAX) -> list[dict]:
    """Algorithm 2 on the coupled graphs, at the paper's ``t_max`` and at ``long_t_max``."""
    rows = []
    for degree in COUPLED_DEGREES:
        n, workload = COUPLED_N, "confident"
        edges = planar_graph(n, np.random.default_rng(1000 + n), mean_degree=degree)
        prob = pair_probabilities(n, workload, np.random.default_rng(2000 + n + len(workload)))
        graph = prepare_graph(n, edges, prob)
        rate = _steps_per_second_numba(graph.whole, 400_000)
        long_config = SamplerConfig(t_max=long_t_max)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # runs below the target are the point
            sample_compositions(n, edges, prob, seed=10_000)  # compile
            for seed in range(seeds):
                paper = sample_compositions(n, edges, prob, seed=seed)
                long = sample_compositions(n, edges, prob, long_config, seed=seed)
                rows.append(
                    {
                        "degree": 2 * len(edges) / n,
                        "E": len(edges),
                        "seed": seed,
                        "Msps": rate / 1e6,
                        "paper_ms": 1e3 * paper.seconds,
                        "cftp_ms": 1e3 * sum(g.cftp_seconds for g in paper.group_stats),
                        "coalesced": paper.cftp_coalesced,
                        "paper_ess": paper.ess_min,
                        "long_steps": long.n_generated,
                        "long_ess": long.ess_min,
                        "long_ms": 1e3 * long.seconds,
                        "long_converged": long.converged,
                        "steps_200": 200 * long.n_generated / long.ess_min,
                        "floor_ms": 1e3 * 200 * long.n_generated / long.ess_min / rate,
                    }
                )
                print(rows[-1], flush=True)
    return rows


def law_configs(budget: float = 2.0) -> dict[str, SamplerConfig]:
    """The four settings ``--laws`` and ``--decisions`` compare (the paper's otherwise), the
    two with ``t_max="auto"`` at ``budget`` seconds."""
    return {
        "paper": SamplerConfig(),
        "partition": SamplerConfig(law="partition"),
        "paper, auto": SamplerConfig(t_max="auto", time_budget=budget),
        "partition, auto": SamplerConfig(law="partition", t_max="auto", time_budget=budget),
    }


LAW_CONFIGS = law_configs()
"""The settings in use (``--budget`` changes the two with ``t_max="auto"``)."""


def _coupled_graph(degree: float) -> tuple[int, np.ndarray, np.ndarray]:
    n, workload = COUPLED_N, "confident"
    edges = planar_graph(n, np.random.default_rng(1000 + n), mean_degree=degree)
    prob = pair_probabilities(n, workload, np.random.default_rng(2000 + n + len(workload)))
    return n, edges, prob


def _run_laws(n, edges, prob, seed: int) -> dict:
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        for name, config in LAW_CONFIGS.items():
            cpu = time.process_time()
            dist = sample_compositions(n, edges, prob, config, seed=seed)
            cpu = time.process_time() - cpu
            stats = dist.group_stats
            out[name] = {
                "ms": 1e3 * dist.seconds,
                "cpu_ms": 1e3 * cpu,
                "ess": dist.ess_min,
                "generated": dist.n_generated,
                "converged": dist.converged,
                "burn_in": max((g.burn_in for g in stats), default=0),
                "met": all(g.burn_in_met for g in stats),
            }
    return out


def bench_laws(seeds: int) -> list[dict]:
    """Both laws on the coupled graphs, each seed's four runs back to back."""
    rows = []
    for degree in COUPLED_DEGREES:
        n, edges, prob = _coupled_graph(degree)
        _run_laws(n, edges, prob, seed=10_000)  # compile
        for seed in range(seeds):
            row = {"degree": 2 * len(edges) / n, "E": len(edges), "seed": seed}
            row.update(_run_laws(n, edges, prob, seed))
            rows.append(row)
            print(row, flush=True)
    return rows


def laws_markdown(rows: list[dict], command: str) -> str:
    names = list(LAW_CONFIGS)
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; command: `{command}`.",
        "",
        "| mean degree (E) | seed | "
        + " | ".join(f"{k}: ms (ESS min, generated)" for k in names)
        + " | partition burn-in steps (met) |",
        "|---|---|" + "---|" * len(names) + "---|",
    ]
    for r in rows:
        cells = []
        for k in names:
            c = r[k]
            mark = "" if c["converged"] else ", short"
            cells.append(f"{c['ms']:.0f} ({c['ess']:.0f}, {c['generated']}{mark})")
        part = r["partition"]
        lines.append(
            f"| {r['degree']:.1f} ({r['E']}) | {r['seed']} | "
            + " | ".join(cells)
            + f" | {part['burn_in']} ({'yes' if part['met'] else 'no'}) |"
        )
    lines.append("")
    lines.append(
        "| mean degree | "
        + " | ".join(f"{k}: median ms (CPU ms), converged" for k in names)
        + " | median ratio partition / paper ms (CPU) |"
    )
    lines.append("|---|" + "---|" * len(names) + "---|")
    for degree in sorted({round(r["degree"], 1) for r in rows}):
        sub = [r for r in rows if round(r["degree"], 1) == degree]
        cells = [
            f"{np.median([r[k]['ms'] for r in sub]):.0f} "
            f"({np.median([r[k]['cpu_ms'] for r in sub]):.0f}), "
            f"{sum(r[k]['converged'] for r in sub)}/{len(sub)}"
            for k in names
        ]
        ratio = np.median([r["partition"]["ms"] / r["paper"]["ms"] for r in sub])
        cpu = np.median([r["partition"]["cpu_ms"] / r["paper"]["cpu_ms"] for r in sub])
        lines.append(f"| {degree:.1f} | " + " | ".join(cells) + f" | {ratio:.2f} ({cpu:.2f}) |")
    return "\n".join(lines)


BOND_RULES = {
    "q = p": lambda p: p,
    "q = 1/2": lambda p: np.full_like(p, 0.5),
    "q = 1/4 + p/2": lambda p: 0.25 + 0.5 * p,
    "mixture: q = 1/4 + p/2, q = 0.2 in 30% of steps (shipped)": None,
}
"""Bond rules ``--laws`` compares (None: the shipped mixture of :mod:`sampler.partition`)."""


def bench_bonds(seeds: int, steps: int = 300_000) -> list[dict]:
    """Steps per unit of minimum ESS of the SW-cut chain per bond rule (after 20 m^2 steps)."""
    from sampler.partition import _Chain, draw_moves

    graphs = {
        "40 confident, degree 4": _coupled_graph(4.0),
        "20 hard": (
            20,
            planar_graph(20, np.random.default_rng(1020)),
            pair_probabilities(20, "hard", np.random.default_rng(2024)),
        ),
        "12 hard": (
            12,
            planar_graph(12, np.random.default_rng(1012)),
            pair_probabilities(12, "hard", np.random.default_rng(2016)),
        ),
    }
    rows = []
    for label, (n, edges, prob) in graphs.items():
        group = prepare_graph(n, edges, prob).groups[0]
        p = 1.0 / (1.0 + np.exp(-group.log_odds[group.ei, group.ej]))
        for rule, f in BOND_RULES.items():
            per_ess = []
            for seed in range(seeds):
                rng = np.random.default_rng(seed)
                q = None if f is None else np.clip(f(p), 0.01, 0.99)
                chain = _Chain(group, np.arange(n), q)
                chain.run(*draw_moves(rng, n, 20 * n * n))
                chain = _Chain(group, chain.obj, q)
                chain.run(*draw_moves(rng, n, steps))
                _, seen = chain.states(np.arange(0, steps, n))
                per_ess.append(steps / float(indicator_ess(seen, chain.picks).min()))
            rows.append({"graph": label, "rule": rule, "steps_200": 200 * np.median(per_ess)})
            print(rows[-1], flush=True)
    return rows


def bonds_markdown(rows: list[dict]) -> str:
    graphs = list(dict.fromkeys(r["graph"] for r in rows))
    lines = [
        "| bond rule | " + " | ".join(f"{g}: k steps for ESS 200" for g in graphs) + " |",
        "|---|" + "---|" * len(graphs),
    ]
    for rule in BOND_RULES:
        cells = [
            f"{r['steps_200'] / 1e3:.0f}"
            for g in graphs
            for r in rows
            if r["graph"] == g and r["rule"] == rule
        ]
        lines.append(f"| {rule} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def bench_decisions(limit: int | None = None) -> list[dict]:
    """Every OSD test frame's segment graph sampled with the four settings."""
    from experiments.evaluate.osd_scenes import default_osd_root, load_scene, scene_names
    from perception.config import REAL_CONFIG
    from perception.model import load_default_model
    from perception.pipeline import segment

    folder = default_osd_root() / "test"
    model = load_default_model("real")
    rows = []
    for k, name in enumerate(scene_names(folder)[:limit]):
        scene = load_scene(folder, name)
        g = segment(scene.rgb, scene.depth, scene.camera, model, REAL_CONFIG)
        rows.append(_frame_row(name, g, seed=k, warm=k == 0))
    return rows


def _frame_row(frame: str, graph, seed: int, warm: bool) -> dict:
    """One segment graph sampled with the four settings (after a compile run when ``warm``)."""
    if warm:
        _run_laws(graph.n_segments, graph.edges, graph.prob, seed=10_000)
    row = {
        "frame": frame,
        "segments": graph.n_segments,
        "largest_group": max((len(x) for x in graph.groups), default=0),
    }
    row.update(_run_laws(graph.n_segments, graph.edges, graph.prob, seed=seed))
    print(
        {key: row[key] for key in ("frame", "segments", "largest_group")},
        {key: (round(row[key]["ms"]), row[key]["converged"]) for key in LAW_CONFIGS},
        flush=True,
    )
    return row


SIM_CONDITIONS = {
    f"osd-t{t:g}-bin-{c}colour": ("osd", float(t), {"layout": "bin", **env})
    for t in (1, 2, 4)
    for c, env in ((1, {"palette": 1}), (4, {}))
}
"""The six bin conditions of the perception map's osd segmenter (experiments/configs/
perception.toml) for ``--sim-decisions``: the paper's own (osd at temperature 1, a bin of
one-colour bricks), four colours, and both at temperatures 2 and 4."""


def bench_sim_decisions(scenes: int) -> dict[str, list[dict]]:
    """The first decision's graph of ``scenes`` scenes per condition, sampled four ways."""
    import gymnasium

    import envs  # noqa: F401  (registers BrickPile-v0)
    from agents.pipeline import BeliefPipeline

    out = {}
    for condition, (segmenter, temperature, env_kwargs) in SIM_CONDITIONS.items():
        pipeline = BeliefPipeline(segmenter=segmenter, temperature=temperature)
        env = gymnasium.make("BrickPile-v0", **env_kwargs)
        rows = []
        try:
            for scene in range(scenes):
                obs, info = env.reset(seed=scene)
                g, _ = pipeline.segment(obs, info)
                rows.append(_frame_row(f"{condition}/{scene}", g, seed=scene, warm=scene == 0))
        finally:
            env.close()
        out[condition] = rows
    return out


def decisions_markdown(rows: list[dict], command: str) -> str:
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; command: `{command}`; time budget "
        f"{LAW_CONFIGS['paper, auto'].time_budget:g} s; {len(rows)} frames, "
        f"segments median {np.median([r['segments'] for r in rows]):.0f}, largest group "
        f"median {np.median([r['largest_group'] for r in rows]):.0f} "
        f"(max {max(r['largest_group'] for r in rows)}).",
        "",
        "| settings | converged | ms median | ms p90 | ms max | median ratio to paper, per frame |",
        "|---|---|---|---|---|---|",
    ]
    paper = np.array([r["paper"]["ms"] for r in rows])
    for k in LAW_CONFIGS:
        ms = np.array([r[k]["ms"] for r in rows])
        conv = sum(r[k]["converged"] for r in rows)
        lines.append(
            f"| {k} | {conv}/{len(rows)} ({conv / len(rows):.0%}) | {np.median(ms):.0f} | "
            f"{np.percentile(ms, 90):.0f} | {ms.max():.0f} | {np.median(ms / paper):.2f} |"
        )
    return "\n".join(lines)


def coupled_markdown(rows: list[dict], command: str) -> str:
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; command: `{command}`.",
        "",
        "| mean degree (E) | seed | paper: ms (CFTP ms, coalesced) | paper: ESS min | "
        f"t_max {COUPLED_LONG_T_MAX}: steps generated | ESS min | ms | "
        "steps for ESS 200 | their time at the measured rate (M steps/s): ms |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['degree']:.1f} ({r['E']}) | {r['seed']} | {r['paper_ms']:.0f} "
            f"({r['cftp_ms']:.0f}, {'yes' if r['coalesced'] else 'no'}) | {r['paper_ess']:.0f} | "
            f"{r['long_steps']} | {r['long_ess']:.0f}{'' if r['long_converged'] else ' (short)'} "
            f"| {r['long_ms']:.0f} | {r['steps_200'] / 1e6:.1f} M "
            f"| {r['floor_ms']:.0f} ({r['Msps']:.1f}) |"
        )
    return "\n".join(lines)


def markdown(rows: list[dict], compile_cold: float, compile_warm: float, command: str) -> str:
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; command: `{command}`.",
        f"First call (import + compile + run, fresh process): {compile_cold:.1f} s with an empty "
        f"numba cache, {compile_warm:.1f} s with the cache warm.",
        "",
        "| n | workload | E | Gibbs M steps/s (kernel / gibbs_chain) | k steps/s NumPy / "
        "pure Python | step ratio vs NumPy / pure Python | CFTP horizon (median) | "
        "coalesced | CFTP ms | ESS min | generated | "
        "Alg. 2 ms median (max) | Alg. 2 ms, 2 threads | pure-Python Alg. 2 s | Alg. 2 ratio |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        py = (
            f"{r['python_alg2_s']:.1f} (identical: {r['identical']})"
            if "python_alg2_s" in r
            else "—"
        )
        ratio = f"{r['alg2_ratio']:.0f}×" if "alg2_ratio" in r else "—"
        lines.append(
            f"| {r['n']} | {r['workload']} | {r['E']} | {r['numba_Msps']:.2f} / "
            f"{r['chain_Msps']:.2f} | {r['numpy_ksps']:.0f} / {r['python_ksps']:.0f} | "
            f"{r['numpy_ratio']:.0f}× / {r['step_ratio']:.0f}× | "
            f"{r['horizon']} | {r['coalesced']:.0%} | {r['cftp_ms']:.1f} | {r['ess']:.0f} | "
            f"{r['generated']} | {r['alg2_ms']:.0f} ({r['alg2_max_ms']:.0f}) | "
            f"{r['alg2_par_ms']:.0f} | {py} | {ratio} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--full",
        action="store_true",
        help="11 seeds per graph and pure-Python Algorithm 2 up to 20 segments",
    )
    parser.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    parser.add_argument(
        "--coupled",
        action="store_true",
        help="only the coupled 40-patch graphs of the ESS target, with long runs",
    )
    parser.add_argument(
        "--laws",
        action="store_true",
        help="both laws (and t_max=auto) on the coupled graphs, then the bond rules",
    )
    parser.add_argument(
        "--decisions",
        action="store_true",
        help="both laws (and t_max=auto) on every OSD test frame's segment graph",
    )
    parser.add_argument(
        "--sim-decisions",
        type=int,
        metavar="SCENES",
        help="both laws (and t_max=auto) on the first decision of SCENES simulated scenes of "
        "the six osd bin conditions (temperature 1, 2, 4; one colour and four)",
    )
    parser.add_argument(
        "--budget",
        type=float,
        default=2.0,
        help="time budget in seconds of the t_max=auto settings (default 2)",
    )
    args = parser.parse_args(argv)
    seeds = 11 if args.full else 3
    LAW_CONFIGS.update(law_configs(args.budget))
    budget = "" if args.budget == 2.0 else f" --budget {args.budget:g}"
    if args.sim_decisions:
        command = (
            f"python -m experiments.bench.bench_sampler --sim-decisions {args.sim_decisions}"
            + budget
        )
        for condition, rows in bench_sim_decisions(args.sim_decisions).items():
            print()
            print(f"{condition}:")
            print(decisions_markdown(rows, command))
        return
    if args.laws:
        rows = bench_laws(5 if not args.full else 11)
        bonds = bench_bonds(4)
        command = (
            "python -m experiments.bench.bench_sampler --laws"
            + (" --full" if args.full else "")
            + budget
        )
        print()
        print(laws_markdown(rows, command))
        print()
        print(bonds_markdown(bonds))
        return
    if args.decisions:
        rows = bench_decisions()
        print()
        print(decisions_markdown(rows, "python -m experiments.bench.bench_sampler --decisions"))
        return
    if args.coupled:
        rows = bench_coupled(seeds)
        command = "python -m experiments.bench.bench_sampler --coupled" + (
            " --full" if args.full else ""
        )
        print()
        print(coupled_markdown(rows, command))
        return
    python_limit = 20 if args.full else 10
    chain_steps = 2_000_000 if args.full else 400_000
    cold, warm = compile_times()
    rows = []
    for n in args.sizes:
        for workload in WORKLOADS:
            row = bench_graph(n, workload, seeds, n <= python_limit, chain_steps)
            rows.append(row)
            print(row, flush=True)
    command = "python -m experiments.bench.bench_sampler" + (" --full" if args.full else "")
    print()
    print(markdown(rows, cold, warm, command))


if __name__ == "__main__":
    main()
