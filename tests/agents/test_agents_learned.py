"""The decision-level wrapper for stable-baselines3, and policy agents."""

import numpy as np
import pytest

from agents.learned import N_FEATURES, DecisionEnv, belief_features
from sampler import SamplerConfig

SMALL = SamplerConfig(n_ess=20, n_start=8, n_particles=100, t_max=4096)


@pytest.fixture(scope="module")
def env():
    e = DecisionEnv(env_kwargs={"n_bricks": 4}, sampler_config=SMALL, top_k=4)
    yield e
    e.close()


def test_sb3_check_env_passes_without_warnings(env):
    import warnings

    from stable_baselines3.common.env_checker import check_env

    from sampler import SamplerConvergenceWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # A belief's own quality report, not an env API problem (small sampler settings).
        warnings.simplefilter("ignore", SamplerConvergenceWarning)
        check_env(env, warn=True, skip_render_check=True)
    assert [str(w.message) for w in caught] == []


def test_observation_ranks_hypotheses_by_expected_utility(env):
    obs, _ = env.reset(seed=3)
    assert obs.shape == (4 * N_FEATURES,) and obs.dtype == np.float32
    belief = env._belief
    table, index = belief_features(belief, 4)
    np.testing.assert_array_equal(obs, table.ravel())
    eu = [belief.hypotheses[i].expected_utility for i in index if belief.hypotheses[i].grasp.valid]
    assert eu == sorted(eu, reverse=True)
    # column 0 is the existence probability, column 5 the valid flag
    for row, i in zip(table, index, strict=False):
        assert row[0] == pytest.approx(belief.hypotheses[i].probability)
        assert row[5] == float(belief.hypotheses[i].grasp.valid)


def test_stop_action_ends_the_episode_without_reward(env):
    env.reset(seed=4)
    obs, reward, terminated, truncated, info = env.step(4)
    assert terminated and not truncated and reward == 0.0 and info["stop"]
    assert not obs.any()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=4)
    with pytest.raises(ValueError, match="outside"):
        env.step(7)


def test_same_seed_same_observation(env):
    a, _ = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    np.testing.assert_array_equal(a, b)


def test_policy_agent_loads_a_saved_model_and_follows_its_choice(env, tmp_path):
    import stable_baselines3 as sb3

    from agents import make_agent

    model = sb3.PPO("MlpPolicy", env, n_steps=8, batch_size=8, seed=0, device="cpu")
    model.save(tmp_path / "ppo.zip")
    agent = make_agent("ppo", path=tmp_path / "ppo.zip")
    obs, _ = env.reset(seed=5)
    belief = env._belief
    d = agent.decide(belief)
    slot = int(model.predict(obs, deterministic=True)[0])
    table, index = belief_features(belief, 4)
    if slot == 4 or slot >= len(index) or not belief.hypotheses[index[slot]].grasp.valid:
        assert d.stop
    else:
        assert d.hypothesis == index[slot]
        np.testing.assert_array_equal(d.action, belief.hypotheses[index[slot]].grasp.command)
    with pytest.raises(ValueError, match="no trained"):
        make_agent("ppo", path=tmp_path / "missing.zip")
