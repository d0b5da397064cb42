"""The brick set and the training object set of envs.objects."""

import numpy as np
import pytest

from envs.objects import ObjectSpec, brick_set, slot_shapes, training_set

_PALETTE = {(0.80, 0.05, 0.05), (0.05, 0.20, 0.80), (0.95, 0.80, 0.05), (0.05, 0.60, 0.15)}


def test_brick_set_has_duplo_dimensions_and_repeated_colours():
    bricks = brick_set(12)
    sizes = {b.name: b.size for b in bricks}
    np.testing.assert_allclose(sizes["duplo_2x2"], (0.0318, 0.0318, 0.0192))
    np.testing.assert_allclose(sizes["duplo_4x2"], (0.0636, 0.0318, 0.0192))
    np.testing.assert_allclose(sizes["duplo_3x2"], (0.0477, 0.0318, 0.0192))
    np.testing.assert_allclose(sizes["duplo_2x1"], (0.0318, 0.0159, 0.0192))
    colours = [b.color for b in bricks]
    assert set(colours) == _PALETTE
    for c in _PALETTE:
        same = [b.name for b in bricks if b.color == c]
        assert len(same) == 3 and len(set(same)) == 3  # each colour thrice, in 3 shapes
    assert brick_set(12) == bricks
    np.testing.assert_allclose(bricks[0].mass, 300.0 * 0.0636 * 0.0318 * 0.0192)


def test_inertia_of_box_and_cylinder():
    box = ObjectSpec("box", (0.1, 0.2, 0.3), 1.2, (0.5, 0.5, 0.5), "b")
    np.testing.assert_allclose(box.inertia(), [0.1 * 0.13, 0.1 * 0.10, 0.1 * 0.05])
    cyl = ObjectSpec("cylinder", (0.2, 0.2, 0.3), 2.0, (0.5, 0.5, 0.5), "c")
    np.testing.assert_allclose(cyl.inertia(), [2.0 * (0.03 + 0.09) / 12, 2.0 * 0.12 / 12, 0.01])
    assert box.bounding_radius == pytest.approx(np.sqrt(0.05**2 + 0.1**2 + 0.15**2))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(shape="ball"), "shape"),
        (dict(size=(0.1, -0.1, 0.1)), "size"),
        (dict(shape="cylinder", size=(0.1, 0.2, 0.1)), "cylinder"),
        (dict(mass=0.0), "mass"),
        (dict(color=(1.2, 0.0, 0.0)), "color"),
    ],
)
def test_object_spec_validation(kwargs, message):
    base = dict(shape="box", size=(0.1, 0.1, 0.1), mass=0.1, color=(0.1, 0.2, 0.3), name="x")
    base.update(kwargs)
    with pytest.raises(ValueError, match=message):
        ObjectSpec(**base)


def test_training_set_is_other_objects_and_deterministic():
    a = training_set(12, np.random.default_rng(3))
    assert a == training_set(12, np.random.default_rng(3))
    assert a != training_set(12, np.random.default_rng(4))
    assert tuple(o.shape for o in a) == slot_shapes(12, "training")
    assert {o.shape for o in a} == {"box", "cylinder"}
    brick_sizes = {b.size for b in brick_set(12)}
    many = [o for s in range(20) for o in training_set(12, np.random.default_rng(s))]
    assert not {o.size for o in many} & brick_sizes
    assert not {o.color for o in many} & _PALETTE
    assert {o.name for o in many} == {"box", "tile", "cylinder"}
    for o in many:
        if o.shape == "cylinder":
            assert o.size[0] == o.size[1]
        if o.name == "tile":
            assert o.size[2] <= 0.010


def test_bad_set_arguments():
    with pytest.raises(ValueError, match="objects"):
        slot_shapes(3, "marbles")
    with pytest.raises(ValueError, match="n_objects"):
        brick_set(0)
