"""Episode functions without the simulator, for tests of the run machinery.

Module level (not in a test module), so spawned worker processes and Ray tasks can import them.
"""

from __future__ import annotations

import numpy as np

from experiments.protocol import EpisodeSpec, RunConfig

CONFIG = RunConfig(seed=11, max_moves=3)


def pure_episode(config: RunConfig, spec: EpisodeSpec):
    """A deterministic episode made only of the spec's seeds (module level: spawn-picklable)."""
    rng = np.random.default_rng(config.agent_seed(spec.scene, spec.agent, spec.agent))
    rows = []
    for step in range(config.max_moves):
        rows.append(
            {
                "agent": spec.agent,
                "scene": spec.scene,
                "step": step,
                "belief_seed": config.belief_seed(spec.scene, spec.agent, step),
                "reward": float(rng.integers(2)),
                "t_arm": float(rng.random()),
            }
        )
    successes = int(sum(r["reward"] for r in rows))
    episode = {
        "agent": spec.agent,
        "scene": spec.scene,
        "seed": config.scene_seed(spec.scene),
        "successes": successes,
        "attempts": len(rows),
        "finished_early": False,
    }
    return {"episode": episode, "decisions": rows}, {
        "rgb": np.full((2, 3, 3), spec.scene, dtype=np.uint8)
    }


def stalling_episode(config: RunConfig, spec: EpisodeSpec):
    """Scene 0 is quick; later scenes stall for a minute (an episode in flight to interrupt).

    Writes ``<pid>`` files into ``$FAKE_RUNS_PIDS`` so a test can find the worker processes.
    """
    import os
    import time
    from pathlib import Path

    pids = os.environ.get("FAKE_RUNS_PIDS")
    if pids:
        Path(pids, str(os.getpid())).touch()
    if spec.scene > 0:
        time.sleep(60)
    return pure_episode(config, spec)
