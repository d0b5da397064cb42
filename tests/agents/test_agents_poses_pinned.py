"""best-grasp's values pinned bit for bit on real beliefs (values of commit 20dfc10, before
the decision-cost work of issue 33 made its valuation faster).

Two scenes of the default condition and two of the paper's (``osd``, one colour, the bin,
``physics="sleep"``), each belief built as ``experiments.bench.bench_agents --poses`` builds
it, with one BLAS thread as episodes play (``experiments.episode.EPISODE_BLAS_THREADS``:
OpenBLAS's last bits depend on the thread count and on its CPU kernels, so the digests hold for
the locked versions on OpenBLAS's Haswell kernels, as ``test_experiments_replay``'s reference
does). Pinned: every candidate's EU under the seeing utility, under h* and under the geometry
utility, and learned-grasp's predicted success of its own candidates on the same frames (the
height map, the crops and the network are that detector's too), so that ``results/poses``
and the learned-grasp results replay.
"""

import hashlib

import gymnasium as gym
import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import BeliefPipeline, make_agent
from agents.detector import load_detector, score_frame
from agents.poses import forget, pose_candidates, pose_values

CONDITIONS = {
    "default": ("sim", {}),
    "paper": ("osd", {"palette": 1, "layout": "bin", "physics": "sleep"}),
}
SEEDS = (7300, 7301)

DIGESTS = {
    "default": "f5a4066e93b14f445aa3684cce49513f2c07b9f6f5d6cac24d26467160ca180a",
    "paper": "e5a24aa031490a13089c19eee84411b1507089366ba9ca871a61a93b12cde1b4",
}
"""SHA-256 of the float64 bytes of every array :func:`values` gives for a condition, in order."""

COUNTS = {"default": 408, "paper": 1008}
"""How many values each digest covers."""


def values(condition: str) -> list[np.ndarray]:
    """Per scene: the candidates' EU (seeing utility, under h*, geometry utility) and
    learned-grasp's predicted success of its candidates."""
    segmenter, options = CONDITIONS[condition]
    env = gym.make("BrickPile-v0", **options)
    pipeline = BeliefPipeline(segmenter=segmenter)
    seeing = make_agent("best-grasp").utility
    geometry = make_agent("best-grasp", utility="geometry").utility
    out = []
    with threadpool_limits(limits=1):
        for s, seed in enumerate(SEEDS):
            obs, info = env.reset(seed=seed)
            belief = pipeline.build(obs, info, s)
            forget()
            cands = pose_candidates(belief)
            out.append(pose_values(belief, cands, seeing))
            out.append(pose_values(belief, cands, seeing, hstar=True))
            out.append(pose_values(belief, cands, geometry))
            out.append(score_frame(belief.frame, load_detector()).probability)
    env.close()
    forget()
    return out


def digest(arrays: list[np.ndarray]) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.asarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


@pytest.mark.slow
@pytest.mark.parametrize("condition", sorted(CONDITIONS))
def test_values_are_those_of_the_pinned_commit(condition):
    got = values(condition)
    assert sum(len(a) for a in got) == COUNTS[condition]
    assert digest(got) == DIGESTS[condition]


if __name__ == "__main__":  # prints the pinned figures of the code on the path
    for name in sorted(CONDITIONS):
        arrays = values(name)
        print(name, sum(len(a) for a in arrays), digest(arrays))
