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
    # protocol 2: so is the belief seed of a step (common random numbers)
    assert cfg.belief_seed(4, "best-object", 0) == cfg.belief_seed(4, "best-composition", 0)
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


# Belief seeds of the shipped results/n100 (protocol 1), read off its decisions.csv:
# (agent, scene, step) -> belief_seed.
N100_BELIEF_SEEDS = {
    ("random", 0, 0): 2302577701,
    ("best-object", 3, 2): 2884495206,
    ("oracle", 99, 5): 114361686,
    ("best-composition", 17, 0): 3352140884,
}


def test_protocol_1_keeps_the_shipped_belief_seeds_exactly():
    from experiments.protocol import LEGACY_PROTOCOL

    old = RunConfig(seed=0, protocol=LEGACY_PROTOCOL)
    for (agent, scene, step), seed in N100_BELIEF_SEEDS.items():
        assert old.belief_seed(scene, agent, step) == seed
        assert derive_seed(0, 2, scene, agent, step) == seed  # (belief, scene, acting, step)
    # protocol 1 keys by the acting agent: paired agents' first beliefs differ
    assert old.belief_seed(0, "random", 0) != old.belief_seed(0, "best-object", 0)


def test_protocol_2_keys_the_belief_by_scene_and_step_only():
    from experiments.protocol import PROTOCOL

    new = RunConfig(seed=0)
    assert new.protocol == PROTOCOL == 2
    agents = ("random", "best-object", "best-composition", "oracle", "my_module:Rule")
    for scene in (0, 3, 17):
        for step in (0, 1, 5):
            seeds = {new.belief_seed(scene, a, step) for a in agents}
            assert seeds == {derive_seed(0, 2, scene, step)}
    assert new.belief_seed(0, "random", 0) == 2103646603  # hand-checked once, kept
    # still distinct per scene and step, and from every protocol-1 seed
    grid = {new.belief_seed(s, "random", t) for s in range(50) for t in range(6)}
    assert len(grid) == 300
    assert not grid & set(N100_BELIEF_SEEDS.values())
    # the other seeds do not depend on the protocol
    old = RunConfig(seed=0, protocol=1)
    assert new.scene_seed(4) == old.scene_seed(4)
    assert new.agent_seed(4, "random", "random") == old.agent_seed(4, "random", "random")


def test_protocol_is_recorded_and_a_config_without_it_is_protocol_1():
    import json

    new = RunConfig(seed=3)
    assert json.loads(new.to_json())["protocol"] == 2
    assert RunConfig.from_json(new.to_json()) == new
    old = json.loads(new.to_json())
    del old["protocol"]  # every config.json written before protocol versions
    assert RunConfig.from_json(json.dumps(old)).protocol == 1
    assert RunConfig.from_json(json.dumps(old)) == RunConfig(seed=3, protocol=1)
    for bad in (0, 3, True, "2", None):
        with pytest.raises(ValueError, match="protocol"):
            RunConfig(protocol=bad)


def test_the_shipped_runs_read_back_as_protocol_1():
    from pathlib import Path

    from experiments import store

    root = Path(__file__).resolve().parents[2] / "results"
    for run in ("n100", "paper/osd", "perception_regime/osd-t1-bin-1colour"):
        assert store.stored_protocol(root / run) == 1
        assert store.load_config(root / run).protocol == 1


def test_name_seed_is_the_one_named_seed_of_the_collections_and_the_evaluation():
    from experiments.evaluate.perception import named_seeds
    from experiments.protocol import name_seed
    from experiments.train.grasp_data import scene_seed

    # 741971828: the first 4 bytes of sha256(b"osd-config/tune/0"), little-endian, & 0x7FFFFFFF.
    assert name_seed("osd-config/tune", 0) == 741971828 == named_seeds("osd-config/tune", 1)[0]
    assert name_seed("osd-config", "tune", 0) == 741971828  # parts are joined by "/"
    assert scene_seed("grasp-detector", 7) == name_seed("grasp-detector", 7)
    assert name_seed("grasp-detector", 7) != name_seed("grasp-detector", 8)
    assert all(0 <= name_seed("x", i) < 2**31 for i in range(50))
