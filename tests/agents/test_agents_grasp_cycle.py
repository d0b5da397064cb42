"""Grasps as the agents send them (float64, through build_belief and decide) close where planned."""

import numpy as np
import pytest

from agents import build_belief, make_agent
from agents.grasp import OPENINGS
from envs import BrickPileEnv
from sampler import SamplerConfig

_SMALL = SamplerConfig(n_ess=20, n_start=8, n_particles=100, t_max=4096)


@pytest.mark.parametrize("agent", ["best-object", "oracle"])
def test_agents_actions_close_within_3_mm_and_3_degrees(agent):
    env = BrickPileEnv(n_bricks=4, max_moves=2)
    obs, info = env.reset(seed=5)
    belief = build_belief(obs, info, _SMALL, seed=1)
    decision = make_agent(agent).decide(belief)
    assert not decision.stop
    action = decision.action
    # [x, y, z, yaw, opening]: the pre-close opening the planner chose travels with the grasp.
    assert action.dtype == np.float64 and action.shape == (5,) and action[4] in OPENINGS
    info = env.step(action)[4]
    env.close()
    pose = info["close_pose"]
    assert np.linalg.norm(pose[:3] - action[:3]) < 0.003
    assert abs((pose[3] - action[3] + np.pi) % (2 * np.pi) - np.pi) < np.radians(3.0)
    assert info["close_error"] < 0.05
