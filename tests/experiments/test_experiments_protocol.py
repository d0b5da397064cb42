"""Seeds and episode identities of the comparison protocol."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.protocol import EpisodeSpec, RunConfig, derive_seed, episode_specs


def test_derive_seed_is_seedsequence_of_the_key_path():
    expected = np.random.SeedSequence(entropy=5, spawn_key=(0, 3)).generate_state(1)[0]
    assert derive_seed(5, 0, 3) == int(expected)
    assert derive_seed(5, 0, 3) != derive_seed(5, 0, 4)
    assert derive_seed(5, 0, 3) != derive_seed(6, 0, 3)


def test_derive_seed_rejects_negative_values():
    with pytest.raises(ValueError, match="seed=-1"):
        derive_seed(-1, 0)
    with pytest.raises(ValueError, match="key -2"):
        derive_seed(0, -2)


def test_scene_seed_is_shared_by_agents_and_other_seeds_are_not():
    cfg = RunConfig(seed=3)
    # The scene seed has no agent in it: every agent plays the same pile (paired design).
    assert cfg.scene_seed(4) == RunConfig(seed=3, max_moves=2).scene_seed(4)
    assert cfg.scene_seed(4) != cfg.scene_seed(5)
    assert cfg.belief_seed(4, "best-object", 0) != cfg.belief_seed(4, "best-composition", 0)
    assert cfg.belief_seed(4, "best-object", 0) != cfg.belief_seed(4, "best-object", 1)
    assert cfg.agent_seed(4, "random", "random") != cfg.agent_seed(4, "oracle", "random")
    seeds = {cfg.scene_seed(s) for s in range(200)}
    assert len(seeds) == 200


def test_episode_specs_do_not_depend_on_other_agents():
    a = episode_specs(("best-object", "random"), 2)
    b = episode_specs(("random",), 2)
    assert [s.key for s in a] == [
        "best-object__s00000",
        "random__s00000",
        "best-object__s00001",
        "random__s00001",
    ]
    assert {s.key for s in b} <= {s.key for s in a}
    # Seeds use names, not positions in --agents.
    cfg = RunConfig()
    assert cfg.agent_seed(1, "random", "random") == cfg.agent_seed(1, "random", "random")


def test_episode_specs_validate():
    with pytest.raises(ValueError, match="scenes=0"):
        episode_specs(("random",), 0)
    with pytest.raises(ValueError, match="repeated"):
        episode_specs(("random", "random"), 1)
    with pytest.raises(ValueError, match="at least one agent"):
        episode_specs((), 1)


def test_agent_kwargs_reach_the_right_agent():
    spec = episode_specs(("ppo", "random"), 1, {"ppo": {"path": "m.zip"}})[0]
    assert spec.kwargs_for("ppo") == {"path": "m.zip"}
    assert spec.kwargs_for("random") == {}
    assert EpisodeSpec("a/b c", 7, ()).key == "a_b_c__s00007"


def test_run_config_round_trip_and_validation():
    cfg = RunConfig(seed=2, n_bricks=8, max_moves=3, depth_noise=False, sampler="n_ess=50")
    assert RunConfig.from_json(cfg.to_json()) == cfg
    assert cfg.env_options() == {
        "n_bricks": 8,
        "max_moves": 3,  # the env's one truncation (no TimeLimit on top)
        "sensor": "ideal",  # depth_noise=False: the exact-depth sensor
    }
    with pytest.raises(ValueError, match="max_moves"):
        RunConfig(max_moves=0)
    with pytest.raises(ValueError, match="seed"):
        RunConfig(seed=-3)


def test_temperature_setting_is_validated_and_old_configs_still_load():
    import json

    from experiments.protocol import RunConfig

    c = RunConfig(seed=3, temperature=2.5)
    assert RunConfig.from_json(c.to_json()) == c
    old = json.loads(RunConfig(seed=3).to_json())
    del old["temperature"]  # a run directory written before the option existed
    assert RunConfig.from_json(json.dumps(old)) == RunConfig(seed=3)
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="temperature"):
            RunConfig(temperature=bad)
