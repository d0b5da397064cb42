"""Grasp-attempt collection: height maps by hand, resumable collection, the CNN's NumPy forward."""

import numpy as np
import pytest

from experiments.train import grasp_data
from experiments.train.grasp_cnn import GraspCNN, _torch_net, load_cnn, train_cnn
from experiments.train.grasp_data import MAP_CELL, MAP_SIZE, height_maps


def test_height_maps_put_points_in_their_grasp_frame_cells():
    action = np.array([0.1, 0.2, 0.01, np.pi / 2])  # closing along +y
    # 10 mm along the closing direction (+y), 6 mm to the grasp frame's +y (= table +x), 3 cm up.
    cloud = np.array([[0.1 + 0.006, 0.2 + 0.010, 0.04], [0.5, 0.5, 0.1]])
    maps = height_maps(cloud, np.zeros((0, 3)), action)
    i = int(np.floor(0.010 / MAP_CELL + MAP_SIZE / 2))
    j = int(np.floor(0.006 / MAP_CELL + MAP_SIZE / 2))
    assert maps[0, i, j] == pytest.approx(0.03)
    assert (maps[0] > -0.03).sum() == 1  # the far point is outside the map
    assert np.all(maps[1] == np.float32(-0.03))


def test_collection_is_resumable_and_seeded_by_name(tmp_path):
    held = grasp_data.collect(tmp_path, 1, "test", n_bricks=2, max_moves=1)
    first = (tmp_path / "scene_00000.npz").read_bytes()
    assert held == grasp_data.count_attempts(tmp_path) >= 1
    more = grasp_data.collect(tmp_path, held + 1, "test", n_bricks=2, max_moves=1)
    assert (tmp_path / "scene_00000.npz").read_bytes() == first  # kept, not redone
    data = grasp_data.load(tmp_path)
    assert len(data["reward"]) == more and set(data["scene"]) == {0, 1}
    assert data["action"].shape == (more, 5) and data["maps"].shape == (more, 2, 32, 32)
    assert grasp_data.scene_seed("test", 0) != grasp_data.scene_seed("other", 0)
    with pytest.raises(ValueError, match="no collected scenes"):
        grasp_data.load(tmp_path / "empty")


def test_a_shard_takes_every_nth_scene_and_counts_all_shards(tmp_path):
    # Shard 1 of 2 starts at scene 1; the directory already holds shard 0's scene 0, which
    # counts towards the target, so one more scene (scene 1, not 2) suffices.
    grasp_data.collect(tmp_path, 1, "test", n_bricks=2, max_moves=1, shard=(0, 2))
    held0 = grasp_data.count_attempts(tmp_path)
    held = grasp_data.collect(tmp_path, held0 + 1, "test", n_bricks=2, max_moves=1, shard=(1, 2))
    names = sorted(p.name for p in tmp_path.glob("scene_*.npz"))
    assert names == ["scene_00000.npz", "scene_00001.npz"] and held > held0
    with pytest.raises(ValueError, match="shard 2/2"):
        grasp_data.collect(tmp_path, 1, "test", shard=(2, 2))


def test_a_collection_of_exact_scenes_is_the_same_for_any_sharding(tmp_path):
    def fake(env, name, index, max_moves):
        n = 1 + index % 3  # scenes of 1, 2, 3, 1, ... attempts
        return {"scene": np.full(n, index), "reward": np.full(n, float(index))}

    one, two = tmp_path / "one", tmp_path / "two"
    assert grasp_data.collect(one, 10**6, "t", scene=fake, scenes=4) == 1 + 2 + 3 + 1
    for k in (1, 0):  # shard 1 first: it must not stop early on the attempts held
        grasp_data.collect(two, 1, "t", scene=fake, shard=(k, 2), scenes=4)
    names = sorted(p.name for p in two.glob("scene_*.npz"))
    assert names == [f"scene_{i:05d}.npz" for i in range(4)]
    a, b = grasp_data.load(one), grasp_data.load(two)
    assert a["reward"].tolist() == b["reward"].tolist() == [0.0, 1.0, 1.0, 2.0, 2.0, 2.0, 3.0]
    assert grasp_data.load(two, 2)["reward"].tolist() == [0.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="lacks 2 of scenes 0..5"):
        grasp_data.load(two, 6)
    with pytest.raises(ValueError, match="scenes=0"):
        grasp_data.collect(two, 1, "t", scene=fake, scenes=0)


def test_cnn_numpy_forward_matches_torch_and_loads_without_pickle(tmp_path):
    import torch

    torch.manual_seed(0)
    net = _torch_net()
    cnn = GraspCNN({k: v.detach().numpy().copy() for k, v in net.state_dict().items()})
    maps = np.random.default_rng(0).normal(0, 0.01, (5, 2, 32, 32)).astype(np.float32)
    with torch.no_grad():
        want = torch.sigmoid(net(torch.tensor(maps * 100.0))).numpy()
    np.testing.assert_allclose(cnn.probability(maps), want, rtol=1e-4, atol=1e-6)
    cnn.save(tmp_path / "net.npz")
    np.testing.assert_allclose(load_cnn(tmp_path / "net.npz").probability(maps), want, atol=1e-6)


def test_cnn_learns_a_blocked_finger_path():
    # Label 1 when the finger-1 side of the map is empty, 0 when something tall stands there.
    rng = np.random.default_rng(1)
    maps = np.full((128, 2, 32, 32), -0.03, np.float32)
    blocked = rng.random(128) < 0.5
    maps[blocked, 0, 26:30, 12:20] = 0.02
    net = train_cnn(maps, (~blocked).astype(int), seed=0, epochs=30)
    p = net.probability(maps)
    assert p[~blocked].min() > 0.8 and p[blocked].max() < 0.2


def test_every_valid_true_object_is_tried_from_the_decisions_state(tmp_path):
    from agents import build_belief
    from envs import BrickPileEnv
    from sampler import SamplerConfig

    env = BrickPileEnv(n_bricks=8, max_moves=1)
    try:
        rows = grasp_data.collect_scene(env, "test", 0, max_moves=1)
        obs, info = env.reset(seed=grasp_data.scene_seed("test", 0))
        belief = build_belief(obs, info, SamplerConfig(**grasp_data._SAMPLER), seed=0)
    finally:
        env.close()
    truth = [h.grasp.command for h in belief.truth if h.grasp.valid]
    sel = rows["selector"]
    tried = rows["action"][np.isin(sel, [3, 5])]  # the oracle's pick and the other true objects
    assert len(truth) >= 4 and sorted(map(tuple, tried)) == sorted(map(tuple, truth))
    assert np.all(rows["fields"][np.isin(sel, [3, 5]), -1] == 0)  # n_segments of a true object
    assert rows["continued"].sum() == 1 and rows["reward"][rows["continued"]][0] == 1.0


def test_the_episode_goes_on_from_a_drawn_success_else_from_best_object():
    rng = np.random.default_rng(0)
    assert grasp_data.continuation([0.0, 0.0, 0.0], rng) == 2
    draws = {grasp_data.continuation([0.0, 1.0, 0.0, 1.0, 0.0], rng) for _ in range(200)}
    assert draws == {1, 3}
    from envs import BrickPileEnv

    env = BrickPileEnv(n_bricks=5, max_moves=3)
    # Bricks in play before and after every attempt (one row per step call, in order); a
    # grasp can take out more than its target (two moved together, a neighbour knocked off).
    before, after, step = [], [], env.step

    def counted(action):
        before.append(int(env.snapshot()["in_play"].sum()))
        out = step(action)
        after.append(int(env.snapshot()["in_play"].sum()))
        return out

    env.step = counted
    try:
        rows = grasp_data.collect_scene(env, "probe", 1, max_moves=3)
        in_play = int(env.snapshot()["in_play"].sum())
    finally:
        env.close()
    steps = np.unique(rows["step"])
    moved, carried = 0, 5
    for step_index in steps:
        at = rows["step"] == step_index
        assert rows["continued"][at].sum() == 1
        # Every attempt of a decision starts from the state the previous one carried on.
        assert {before[k] for k in np.flatnonzero(at)} == {carried}
        chosen = int(np.flatnonzero(at & rows["continued"])[0])
        carried = after[chosen]
        moved += int(rows["reward"][chosen] > 0)
        assert rows["reward"][chosen] == rows["reward"][at].max()
    assert moved >= 2 and in_play == carried  # the state carried on is the chosen attempt's


class _CounterEnv:
    """A stand-in env whose state is one number: a step adds the command to it and rewards 1
    when the sum is even."""

    def __init__(self):
        self.state, self.starts = 10, []

    def snapshot(self):
        return self.state

    def restore(self, snap):
        self.state = snap

    def step(self, command):
        self.starts.append(self.state)
        self.state += command
        return self.state, float(self.state % 2 == 0), False, False, {}


def test_try_each_sends_every_command_from_one_state_and_goes_on_from_a_success():
    env = _CounterEnv()
    results, j = grasp_data.try_each(env, [1, 2, 3, 4], np.random.default_rng(0))
    assert env.starts == [10, 10, 10, 10]  # every attempt from the state before the first
    assert [r[0] for r in results] == [11, 12, 13, 14]
    assert j in (1, 3) and env.state == results[j][0]  # a rewarded one, and left after it
    env = _CounterEnv()
    results, j = grasp_data.try_each(env, [1, 3], np.random.default_rng(0))
    assert j == 1 and env.state == 13  # nothing rewarded: the last attempt
