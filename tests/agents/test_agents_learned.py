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


def test_shuffled_rows_name_the_hypotheses_they_describe():
    env = DecisionEnv(env_kwargs={"n_bricks": 4}, sampler_config=SMALL, top_k=4, shuffle=True)
    try:
        obs, _ = env.reset(seed=3)
        belief = env._belief
        table, index = belief_features(belief, 4)
        rows = obs.reshape(4, N_FEATURES)
        # the same rows, in another order; each row's slot names the hypothesis it describes
        assert sorted(map(tuple, rows.tolist())) == sorted(map(tuple, table.tolist()))
        for slot, i in enumerate(env._index):
            if i >= 0:
                np.testing.assert_array_equal(rows[slot], table[index.index(i)])
            else:
                assert not rows[slot].any()
        orders = set()
        for seed in range(6):
            env.reset(seed=seed)
            orders.add(tuple(env._index))
        assert len(orders) > 1
        slot = next(s for s, i in enumerate(env._index) if i >= 0 and belief_valid(env, i))
        chosen = env._index[slot]
        command = env._belief.hypotheses[chosen].grasp.command
        _, _, _, _, info = env.step(slot)
        assert info["outcome"] is not None and command is not None
    finally:
        env.close()
    with pytest.raises(ValueError, match="shuffle"):
        DecisionEnv(shuffle=1)


def belief_valid(env, i):
    return env._belief.hypotheses[i].grasp.valid


def test_slot_policy_is_equivariant_to_the_order_of_the_rows():
    import gymnasium as gym
    import torch

    from agents.slot_policy import SlotPolicy

    k = 5
    obs_space = gym.spaces.Box(0.0, np.inf, (k * N_FEATURES,), np.float32)
    policy = SlotPolicy(obs_space, gym.spaces.Discrete(k + 1), lambda _: 1e-3)
    rng = np.random.default_rng(0)
    table = rng.uniform(0, 1, (k, N_FEATURES)).astype(np.float32)
    with torch.no_grad():
        for p in policy.mlp_extractor.scorer.parameters():  # away from the near-uniform start
            p.copy_(torch.randn_like(p))
        perm = rng.permutation(k)

        def probs(t):
            x = torch.tensor(t.reshape(1, -1))
            return policy.get_distribution(x).distribution.probs.numpy()[0]

        a, b = probs(table), probs(table[perm])
    np.testing.assert_allclose(b[:k], a[:k][perm], rtol=1e-6)
    assert b[k] == pytest.approx(a[k], rel=1e-6)  # the stop action
    assert a.sum() == pytest.approx(1.0) and len(set(np.round(a, 6))) > 1
    # the slots are scored by one network: its parameters do not grow with K
    n = sum(p.numel() for p in policy.mlp_extractor.scorer.parameters())
    assert n == N_FEATURES * 32 + 32 + 32 + 1
    with pytest.raises(ValueError, match="DecisionEnv's spaces"):
        SlotPolicy(gym.spaces.Box(0, 1, (7,)), gym.spaces.Discrete(3), lambda _: 1e-3)


def test_learning_curve_merges_the_workers_by_end_time(tmp_path):
    from experiments.train.baseline import learning_curve, plot_curves

    d = tmp_path / "run.monitor"
    d.mkdir()
    header = '#{"t_start": 0.0, "env_id": "x"}\n'
    (d / "0.monitor.csv").write_text(header + "r,l,t\n3.0,6,10.0\n5.0,6,30.0\n")
    (d / "1.monitor.csv").write_text(header + "r,l,t\n4.0,5,20.0\n0.0,1,40.0\n")
    c = learning_curve(d)
    assert c["ret"].tolist() == [3.0, 4.0, 5.0, 0.0]
    assert c["steps"].tolist() == [6, 11, 17, 18]
    s = plot_curves([d], tmp_path / "curve.png", {"best-object": 5.0}, window=2)
    # episodes ending after 0.8 * 18 = 14.4 steps: 5 and 0; in (10.8, 14.4]: 4; none by 3.6,
    # so the first window is the first episode
    assert s["run"]["steps"] == 18 and s["run"]["last_20pct_mean"] == 2.5
    assert s["run"]["previous_20pct_mean"] == 4.0 and s["run"]["first_20pct_mean"] == 3.0
    assert (tmp_path / "curve.png").stat().st_size > 1000
    # a worker that started 15 s later: its episode ends 1 s into its own clock, 16 s on the
    # common one, so it comes after the other worker's first (10 s), not before
    (d / "1.monitor.csv").write_text('#{"t_start": 15.0, "env_id": "x"}\nr,l,t\n4.0,5,1.0\n')
    assert learning_curve(d)["ret"].tolist() == [3.0, 4.0, 5.0]
    with pytest.raises(ValueError, match="no \\*.monitor.csv"):
        learning_curve(tmp_path)


def test_trainer_refuses_bad_settings_before_building_anything(tmp_path):
    from experiments.train.baseline import main, train

    with pytest.raises(ValueError, match="gamma=1.5"):
        train("ppo", 8, tmp_path / "m.zip", gamma=1.5)
    with pytest.raises(ValueError, match="slot policy"):
        train("dqn", 8, tmp_path / "m.zip", policy="slot")
    for argv in (["--gamma", "-1"], ["--n-steps", "1"], ["--policy", "slot", "--algo", "dqn"]):
        with pytest.raises(SystemExit):
            main([*argv, "--out", str(tmp_path / "m.zip")])
    assert not any(tmp_path.iterdir())


def test_trainer_trains_in_a_condition(tmp_path, monkeypatch, capsys):
    from experiments.train import baseline

    got = {}
    monkeypatch.setattr(baseline, "train", lambda *a, **kw: got.update(kw) or {"ok": True})
    argv = ["--env", "palette=1", "layout=bin", "--max-moves", "3", "--out", str(tmp_path / "m")]
    assert baseline.main(argv) == 0
    assert got["env_kwargs"] == {"palette": 1, "layout": "bin", "max_moves": 3}
    with pytest.raises(SystemExit) as exc:
        baseline.main(["--env", "palette=9", "--out", str(tmp_path / "m")])
    assert exc.value.code == 2 and "palette=9" in capsys.readouterr().err
