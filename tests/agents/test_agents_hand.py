"""The fingers' swept volume lookups (agents.hand) against a naive per-point reference."""

import numpy as np
import pytest

from agents.hand import _GRID_LO, _VOXEL, CLEARANCE_CAP, finger_sweep


def naive_min(sweep, points, action, spread):
    """Per point: the grasp frame by hand, the raw field's cell (CLEARANCE_CAP off the grid),
    the cap, the minimum."""
    c, s = np.cos(action[3]), np.sin(action[3])
    out = CLEARANCE_CAP
    for p in points:
        r = p - action[:3]
        local = np.array([c * r[0] + s * r[1], s * r[0] - c * r[1], -r[2]])
        field = sweep.descent if spread is None or abs(local[0]) < spread / 2 else sweep.full
        idx = np.floor((local - _GRID_LO) / _VOXEL).astype(int)
        value = CLEARANCE_CAP
        if np.all(idx >= 0) and np.all(idx < field.shape):
            value = min(max(float(field[tuple(idx)]), -CLEARANCE_CAP), CLEARANCE_CAP)
        out = min(out, value)
    return out


@pytest.mark.parametrize("opening", [0.15, 0.8])
def test_min_clearance_is_the_naive_lookup_exactly(opening):
    sweep = finger_sweep(opening)
    rng = np.random.default_rng(7)
    for _ in range(40):
        pts = rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.06], (int(rng.integers(1, 300)), 3))
        action = np.r_[rng.uniform(-0.03, 0.03, 2), rng.uniform(0.004, 0.03), rng.uniform(-4, 4)]
        for spread in (None, float(rng.uniform(0.01, 0.04))):
            assert sweep.min_clearance(pts, action, spread) == naive_min(sweep, pts, action, spread)


def test_a_point_beside_the_object_is_swept_by_the_closing_fingers_not_by_the_descent():
    sweep, action = finger_sweep(0.15), np.array([0.1, -0.05, 0.01, 0.7])
    # 40 mm out along the closing direction (finger 1's side) and 20 mm above the grasp centre:
    # finger 1 comes down 97 mm out and sweeps through it while closing.
    point = action[None, :3] + [0.04 * np.cos(0.7), 0.04 * np.sin(0.7), 0.02]
    assert sweep.min_clearance(point, action, spread=0.0) < -0.003
    # Checked against the descent alone (between the sides of a 10 cm object) it is clear.
    assert sweep.min_clearance(point, action, spread=0.1) > 0.02
    assert sweep.min_clearance(np.zeros((0, 3)), action) == CLEARANCE_CAP
    far = point + [0.5, 0.0, 0.0]
    assert sweep.min_clearance(far, action, spread=0.0) == CLEARANCE_CAP
    with pytest.raises(ValueError, match=r"points must have shape \(m, 3\)"):
        sweep.min_clearance(np.zeros((4, 2)), action)
    with pytest.raises(ValueError, match="NaN or inf"):
        sweep.min_clearance(np.array([[0.0, 0.0, np.nan]]), action)
    with pytest.raises(ValueError, match="action must be a finite"):
        sweep.min_clearance(point, action[:3])
