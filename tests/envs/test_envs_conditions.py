"""BrickPile-v0's conditions: palette, layout (the bin) and sensor, physically and as arguments."""

import numpy as np
import pytest

from envs import BrickPileEnv
from envs.objects import BRICK_COLOURS
from envs.pile import object_speeds
from envs.sensor import IdealSensor


@pytest.fixture(scope="module")
def bin_env():
    env = BrickPileEnv(layout="bin", render_sensor=False, max_moves=10)
    yield env
    env.close()


def _inside(env, pos, margin=0.0):
    spec = env.scene.spec.bin
    half = 0.5 * np.asarray(spec.footprint) - margin
    return np.all(np.abs(pos[:, :2] - np.asarray(spec.centre)) <= half, axis=1)


def test_bin_walls_stop_the_bricks_that_spread_beyond_them_without_a_bin(bin_env):
    pile = BrickPileEnv(render_sensor=False)
    outside = 0
    for seed in range(4):
        _, info = bin_env.reset(seed=seed)
        pos, size = info["objects"]["pos"], info["objects"]["size"]
        # Every brick's centre lies at least half its narrow side inside the walls.
        assert _inside(bin_env, pos, margin=0.5 * size[:, 1].min() - 1e-3).all(), seed
        assert np.all(pos[:, 2] > 0) and info["objects"]["on_table"].all()
        assert object_speeds(bin_env.scene, bin_env.data).max() < 0.005  # settled in the bin
        outside += int((~_inside(pile, pile.reset(seed=seed)[1]["objects"]["pos"])).sum())
    assert outside >= 1  # the same pours spread past the walls' line on the open table
    # A pile env puts the bin on the table for one episode when asked.
    _, info = pile.reset(seed=0, options={"layout": "bin"})
    assert len(info["fixtures"]["centre"]) == 4 and _inside(pile, info["objects"]["pos"]).all()
    pile.close()


def test_fixtures_are_the_bin_walls_only_in_the_bin_layout(bin_env):
    _, info = bin_env.reset(seed=0)
    fx = info["fixtures"]
    assert fx["centre"].shape == (4, 3) and fx["size"].shape == (4, 3) and fx["yaw"].shape == (4,)
    spec = bin_env.scene.spec.bin
    # Walls stand on the table: bottom at z = 0, top at the wall height; they enclose the bin.
    np.testing.assert_allclose(fx["centre"][:, 2] - 0.5 * fx["size"][:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(fx["size"][:, 2], spec.wall_height)
    inner = np.abs(fx["centre"][:, :2] - spec.centre) - 0.5 * fx["size"][:, :2]
    np.testing.assert_allclose(inner.max(axis=1), 0.5 * np.asarray(spec.footprint)[[0, 0, 1, 1]])
    _, info = bin_env.reset(seed=0, options={"layout": "pile"})
    assert info["fixtures"]["centre"].shape == (0, 3) and info["fixtures"]["yaw"].shape == (0,)


def test_the_arm_collides_with_the_bin_walls(bin_env):
    _, info = bin_env.reset(seed=1)
    wall = info["fixtures"]["centre"][0]  # the +x wall
    action = np.array([wall[0], 0.06, 0.02, np.pi / 2])  # fingers closing along the wall's line
    _, reward, _, _, info = bin_env.step(action)
    assert info["outcome"] == "collided" and info["collided"] and reward == 0.0


def test_palette_sets_the_colours_and_one_colour_is_one_colour():
    env = BrickPileEnv(n_bricks=8, palette=1, render_sensor=False)
    colours = env.reset(seed=0)[1]["objects"]["color"]
    np.testing.assert_array_equal(colours, np.tile(BRICK_COLOURS[0], (8, 1)))
    env.close()
    rgb = [[0.2, 0.3, 0.4], [0.9, 0.1, 0.1]]
    env = BrickPileEnv(n_bricks=5, palette=rgb, render_sensor=False)
    colours = env.reset(seed=0)[1]["objects"]["color"]
    # Object i gets colour (i + i // 4) % 2: 0, 1, 0, 1, 1.
    np.testing.assert_array_equal(colours, np.array(rgb)[[0, 1, 0, 1, 1]])
    assert env.config["palette"] == ((0.2, 0.3, 0.4), (0.9, 0.1, 0.1))
    env.close()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"palette": 0}, r"palette=0 is not a number of colours in 1-4"),
        ({"palette": 5}, r"palette=5"),
        ({"palette": [[255, 0, 0]]}, r"outside \[0, 1\] \(0-255 values"),
        ({"palette": [[0.1, 0.2]]}, r"RGB triples"),
        ({"palette": True}, r"palette=True"),
        ({"layout": "heap"}, r"layout='heap' is not one of \('pile', 'bin', 'scattered'"),
        ({"layout": 3}, r"layout=3 is not one of .* nor a layout"),
        ({"sensor": "lidar"}, r"sensor='lidar' is not one of \('kinect', 'nguyen', 'ideal'"),
        ({"sensor": object()}, r"sensor=<object .* nor a sensor"),
        ({"depth_noise": False}, r"depth_noise=False contradicts sensor='kinect'.*'ideal'"),
        ({"image_size": 5}, r"image_size=5 must be \(height, width\), two integers >= 2"),
        ({"image_size": (480,)}, r"image_size=\(480,\) must be \(height, width\)"),
        ({"image_size": (48.5, 64)}, r"image_size=\(48.5, 64\) must be"),
        ({"image_size": (1, 64)}, r"image_size=\(1, 64\) must be"),
        ({"image_size": "480x640"}, r"image_size='480x640' must be"),
    ],
)
def test_bad_conditions_raise_value_errors_naming_them(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BrickPileEnv(render_sensor=False, **kwargs)
    with pytest.raises(ValueError, match=message):  # the same check without building a scene
        BrickPileEnv.resolve_config(**kwargs)


def test_resolve_config_spells_out_the_defaults():
    # depth_noise is recorded from the sensor; True, its old default, never contradicts one.
    assert BrickPileEnv.resolve_config(sensor="ideal", depth_noise=True)["depth_noise"] is False
    assert BrickPileEnv.resolve_config(sensor="nguyen")["depth_noise"] is True
    config = BrickPileEnv.resolve_config(palette=2, sensor="ideal")
    assert config["sensor"] == "ideal" and config["layout"] == "pile" and config["palette"] == 2
    assert config["n_bricks"] == 12 and config["preclose"] == 0.15
    with pytest.raises(TypeError, match="colour"):
        BrickPileEnv.resolve_config(colour=1)


def test_reset_layout_option_is_validated(bin_env):
    with pytest.raises(ValueError, match=r"options\['layout'\]='tower'"):
        bin_env.reset(seed=0, options={"layout": "tower"})


def test_conditions_are_deterministic_and_ideal_records_depth_noise_false():
    kwargs = dict(n_bricks=6, palette=1, layout="bin", image_size=(120, 160))
    a, b = BrickPileEnv(**kwargs), BrickPileEnv(**kwargs)
    (oa, ia), (ob, ib) = a.reset(seed=5), b.reset(seed=5)
    for key in ("rgb", "depth"):
        np.testing.assert_array_equal(oa[key], ob[key])
    np.testing.assert_array_equal(ia["objects"]["pos"], ib["objects"]["pos"])
    assert a.config == {**b.config} and a.config["sensor"] == "kinect"
    ideal = BrickPileEnv(**kwargs, sensor="ideal")
    clean = BrickPileEnv(**kwargs, sensor=IdealSensor(), depth_noise=False)  # as recorded
    np.testing.assert_array_equal(ideal.reset(seed=5)[0]["depth"], clean.reset(seed=5)[0]["depth"])
    assert ideal.config == clean.config and ideal.config["depth_noise"] is False
    for env in (a, b, ideal, clean):
        env.close()
