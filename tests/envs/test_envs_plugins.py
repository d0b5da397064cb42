"""Sensors and layouts as plug-ins: one class and one registration each, by name or instance."""

from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from envs import BrickPileEnv
from envs.layouts import LAYOUTS, BinLayout, PileLayout, layout_name, register_layout
from envs.pile import place_objects, set_box, settle
from envs.sensor import SENSORS, IdealSensor, KinectSensor, register_sensor, sensor_name


@dataclass(frozen=True)
class Offset:
    """A test sensor: exact depth pushed back by ``offset`` metres, colours inverted."""

    offset: float = 0.01

    def depth(self, depth, fx, depth_range, rng):
        return np.where(depth > 0, depth + np.float32(self.offset), 0).astype(np.float32)

    def rgb(self, rgb, rng):
        return 255 - rgb


@dataclass(frozen=True)
class Row(PileLayout):
    """A test layout: the objects upright in a row along x, ``spacing`` apart."""

    spacing: float = 0.08

    def place(self, scene, data, objects, rng):
        n = len(objects)
        x = self.spacing * (np.arange(n) - (n - 1) / 2)
        z = [obj.half_extents[2] + 0.001 for obj in objects]
        place_objects(scene, data, np.c_[x, np.zeros(n), z], np.tile([1.0, 0, 0, 0], (n, 1)))
        set_box(scene, False)
        mujoco.mj_forward(scene.model, data)
        return settle(scene, data)


@pytest.fixture
def registered():
    register_sensor("offset", Offset)
    register_layout("row", Row)
    yield
    del SENSORS["offset"], LAYOUTS["row"]


def test_a_new_sensor_is_one_class_and_one_registration(registered):
    kwargs = dict(n_bricks=3, image_size=(60, 80))
    ideal, offset = BrickPileEnv(**kwargs, sensor="ideal"), BrickPileEnv(**kwargs, sensor="offset")
    (a, _), (b, _) = ideal.reset(seed=2), offset.reset(seed=2)
    valid = a["depth"] > 0
    assert valid.mean() > 0.5
    np.testing.assert_array_equal(b["depth"][valid], a["depth"][valid] + np.float32(0.01))
    np.testing.assert_array_equal(b["rgb"], 255 - a["rgb"])
    assert offset.config["sensor"] == "offset" and offset.config["depth_noise"] is True
    # An instance with other parameters is recorded as itself and rebuilds the same env.
    custom = BrickPileEnv(**kwargs, sensor=Offset(0.02))
    assert custom.config["sensor"] == Offset(0.02)
    again = BrickPileEnv(**custom.config)
    np.testing.assert_array_equal(again.reset(seed=2)[0]["depth"], custom.reset(seed=2)[0]["depth"])
    for env in (ideal, offset, custom, again):
        env.close()


def test_a_new_layout_is_one_class_and_one_registration(registered):
    env = BrickPileEnv(n_bricks=3, layout="row", render_sensor=False)
    _, info = env.reset(seed=0)
    pos = info["objects"]["pos"]
    np.testing.assert_allclose(pos[:, :2], [[-0.08, 0.0], [0.0, 0.0], [0.08, 0.0]], atol=2e-3)
    assert info["fixtures"]["centre"].shape == (0, 3) and env.config["layout"] == "row"
    # The same class with a bin's fixtures, for one episode through reset's options.
    _, info = env.reset(seed=0, options={"layout": BinLayout()})
    assert info["fixtures"]["centre"].shape == (4, 3)
    _, info = env.reset(seed=0, options={"layout": Row(spacing=0.05)})
    np.testing.assert_allclose(info["objects"]["pos"][:, 0], [-0.05, 0.0, 0.05], atol=2e-3)
    env.close()


def test_registered_plugins_with_default_parameters_are_recorded_by_name():
    assert sensor_name(KinectSensor()) == "kinect" and sensor_name(IdealSensor()) == "ideal"
    assert sensor_name(KinectSensor(noise_steps=1.0)) is None
    assert layout_name(BinLayout()) == "bin" and layout_name(PileLayout()) == "pile"
    config = BrickPileEnv.resolve_config(sensor=KinectSensor(), layout=BinLayout())
    assert (config["sensor"], config["layout"], config["depth_noise"]) == ("kinect", "bin", True)
    with pytest.raises(ValueError, match="already registered"):
        register_sensor("kinect", KinectSensor)


def test_one_registry_mechanism_resolves_names_import_paths_and_refuses_the_rest():
    from brickpile.plugins import PluginRegistry

    reg = PluginRegistry("widget", entry_point_group="brickpile.no-such-group")
    reg.register("one", lambda: 1)
    with pytest.raises(ValueError, match="widget 'one' is already registered"):
        reg.register("one", lambda: 2)
    with pytest.raises(ValueError, match="widget name must be a non-empty string"):
        reg.register("", lambda: 2)
    assert reg.target("one")() == 1 and reg.names() == ["one"]
    assert reg.target("envs.layouts:BinLayout") is BinLayout  # an import path
    with pytest.raises(ValueError, match=r"unknown widget 'two'; available: one, or an import"):
        reg.target("two")
    plain = PluginRegistry("widget")  # no entry-point group: registered names only
    with pytest.raises(ValueError, match="unknown widget 'envs.layouts:BinLayout'"):
        plain.target("envs.layouts:BinLayout")
