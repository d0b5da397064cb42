"""The fingers' swept volume lookups (agents.hand) against a naive per-point reference, and
the fields' store on disk."""

import threading

import numpy as np
import pytest

from agents import hand
from agents.hand import (
    _GRID_LO,
    _VOXEL,
    CACHE_ENV,
    CLEARANCE_CAP,
    cache_dir,
    compact_table,
    finger_paths,
    finger_sweep,
    load_or_build,
    sweep_digest,
)


def naive_local(point, action):
    """The grasp frame of one point, by hand."""
    c, s = np.cos(action[3]), np.sin(action[3])
    r = point - action[:3]
    return np.array([c * r[0] + s * r[1], s * r[0] - c * r[1], -r[2]])


def naive_value(field, local):
    """The raw field's cell (CLEARANCE_CAP off the grid), capped."""
    idx = np.floor((local - _GRID_LO) / _VOXEL).astype(int)
    if np.all(idx >= 0) and np.all(idx < field.shape):
        return min(max(float(field[tuple(idx)]), -CLEARANCE_CAP), CLEARANCE_CAP)
    return CLEARANCE_CAP


def naive_min(sweep, points, action, spread):
    """Per point: the grasp frame, the field's cell, the cap; the minimum."""
    out = CLEARANCE_CAP
    for p in points:
        local = naive_local(p, action)
        field = sweep.descent if spread is None or abs(local[0]) < spread / 2 else sweep.full
        out = min(out, naive_value(field, local))
    return out


def naive_blocking(sweep, points, action, spread):
    """Landing (descent, outside the sides), count and height of the points in the path."""
    landing, blocked, height = CLEARANCE_CAP, 0, 0.0
    for p in points:
        local = naive_local(p, action)
        between = abs(local[0]) < spread / 2
        if not between:
            landing = min(landing, naive_value(sweep.descent, local))
        if naive_value(sweep.descent if between else sweep.full, local) < 0:
            blocked, height = blocked + 1, max(height, -local[2])
    return landing, blocked, height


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


def test_one_pass_over_poses_and_openings_is_the_naive_lookup_of_each():
    paths = finger_paths((0.15, 0.5, 0.8))
    rng = np.random.default_rng(11)
    for _ in range(6):
        groups = [
            rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.06], (int(rng.integers(0, 200)), 3))
            for _ in range(3)
        ]
        centre = np.r_[rng.uniform(-0.03, 0.03, 2), rng.uniform(0.004, 0.03)]
        yaws = rng.uniform(-4, 4, 5)
        spreads = rng.uniform(0.01, 0.04, 5)
        sides = (True, False, True)
        out = paths.min_clearances(groups, centre, yaws, spreads, sides)
        assert out.shape == (5, 3, 3)
        for p, o, g in np.ndindex(out.shape):
            action = np.r_[centre, yaws[p]]
            spread = spreads[p] if sides[g] else None
            want = naive_min(paths.sweeps[o], groups[g], action, spread)
            assert out[p, o, g] == want
            assert paths.sweeps[o].min_clearance(groups[g], action, spread) == want


def test_blocking_is_the_naive_count_exactly():
    paths = finger_paths((0.15, 0.5, 0.8))
    rng = np.random.default_rng(3)
    seen = 0
    for _ in range(12):
        pts = rng.uniform([-0.12, -0.12, 0.0], [0.12, 0.12, 0.05], (int(rng.integers(0, 400)), 3))
        action = np.r_[rng.uniform(-0.02, 0.02, 2), rng.uniform(0.004, 0.02), rng.uniform(-4, 4)]
        spread = float(rng.uniform(0.01, 0.04))
        for o, sweep in enumerate(paths.sweeps):
            got = paths.blocking(pts, action, spread, o)
            assert got == naive_blocking(sweep, pts, action, spread)
            seen += got[1] > 0
    assert seen > 5  # the random points do fall in the fingers' path
    with pytest.raises(ValueError, match="opening index 3"):
        paths.blocking(pts, action, spread, 3)
    with pytest.raises(ValueError, match=r"action must be a finite \[x, y, z, yaw\]"):
        paths.blocking(pts, action[:3], spread, 0)


def test_stop_below_leaves_only_poses_and_openings_below_their_bound():
    paths = finger_paths((0.15, 0.5, 0.8))
    rng = np.random.default_rng(5)
    groups = [rng.uniform([-0.1, -0.1, 0.0], [0.1, 0.1, 0.05], (60, 3)) for _ in range(2)]
    centre, yaws, spreads = np.array([0.0, 0.0, 0.01]), rng.uniform(-4, 4, 8), [0.03] * 8
    exact = paths.min_clearances(groups, centre, yaws, spreads, (True, False))
    stop = np.array([-0.004, 0.0])
    got = paths.min_clearances(groups, centre, yaws, spreads, (True, False), stop_below=stop)
    below = np.any(exact < stop, axis=2)  # (pose, opening) pairs the bound may leave
    assert below.any() and not below.all()
    np.testing.assert_array_equal(got[~below], exact[~below])  # the others are exact
    assert np.all(got >= exact) and np.all(np.any(got[below] < stop, axis=1))
    assert np.any(got[below] > exact[below])  # and some were left early


def test_the_compact_table_holds_the_capped_fields_exactly():
    sweep = finger_sweep(0.5)
    table = compact_table([sweep])
    assert table["codes"].dtype == np.uint8 and len(table["values"]) <= 256
    values = table["values"][table["codes"][1:-1, 1:-1, 1:-1, 0]]
    fields = np.stack([sweep.full, sweep.descent], axis=-1).astype(np.float64)
    np.testing.assert_array_equal(values, np.clip(fields, -CLEARANCE_CAP, CLEARANCE_CAP))
    frame = table["values"][table["codes"][0]]
    assert np.all(frame == CLEARANCE_CAP)


def test_poses_with_their_own_centres_are_min_clearances_of_each():
    paths = finger_paths((0.15, 0.5, 0.8))
    rng = np.random.default_rng(12)
    groups = [rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.06], (n, 3)) for n in (150, 0, 40)]
    actions = np.c_[rng.uniform(-0.03, 0.03, (6, 2)), rng.uniform(0.004, 0.03, 6)]
    actions = np.c_[actions, rng.uniform(-4, 4, 6)]
    actions[[3, 5], :3] = actions[0, :3]  # poses 0, 3 and 5 share a centre (one kernel pass)
    spreads = rng.uniform(0.01, 0.04, 6)
    sides = (True, True, False)
    out = paths.min_clearances_of_poses(groups, actions, spreads, sides)
    assert out.shape == (6, 3, 3) and (out < CLEARANCE_CAP).any()
    for p, a in enumerate(actions):
        assert np.array_equal(
            out[p], paths.min_clearances(groups, a[:3], a[3:], [spreads[p]], sides)[0]
        )
    with pytest.raises(ValueError, match="6 poses need as many spreads, got 5"):
        paths.min_clearances_of_poses(groups, actions, spreads[:5], sides)
    with pytest.raises(ValueError, match="NaN or inf"):
        paths.min_clearances_of_poses([np.full((1, 3), np.nan)], actions, spreads, (True,))


def test_min_clearances_checks_its_inputs():
    paths = finger_paths((0.15,))
    good = np.zeros((2, 3))
    with pytest.raises(ValueError, match=r"shape \(m, 3\).*group 1"):
        paths.min_clearances([good, np.zeros((2, 2))], np.zeros(3), [0.0], [0.02], (True, True))
    with pytest.raises(ValueError, match="NaN or inf"):
        paths.min_clearances([np.full((1, 3), np.inf)], np.zeros(3), [0.0], [0.02], (True,))
    with pytest.raises(ValueError, match="centre must be a finite"):
        paths.min_clearances([good], np.zeros(2), [0.0], [0.02], (True,))
    with pytest.raises(ValueError, match="2 yaws need as many spreads"):
        paths.min_clearances([good], np.zeros(3), [0.0, 1.0], [0.02], (True,))
    assert paths.min_clearances([], np.zeros(3), [0.0], [0.02], ()).shape == (1, 1, 0)


def test_stored_fields_are_what_a_build_gives(monkeypatch, tmp_path):
    sweep = finger_sweep(0.8)  # read from the user's cache (or built once into it)
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    assert cache_dir() == tmp_path
    built = hand._build_fields(0.8)
    stored = load_or_build(tmp_path / "f.npz", sweep_digest(0.8), lambda: built)
    again = load_or_build(tmp_path / "f.npz", sweep_digest(0.8), lambda: pytest.fail("rebuilt"))
    for name in ("full", "descent"):
        assert stored[name] is built[name]
        np.testing.assert_array_equal(again[name], built[name])
        np.testing.assert_array_equal(getattr(sweep, name), built[name])
    assert sweep_digest(0.8) != sweep_digest(0.5) and len(sweep_digest(0.8)) == 64


def test_a_digest_that_differs_or_a_damaged_file_is_rebuilt(tmp_path):
    path = tmp_path / "sub" / "t.npz"
    calls = []

    def build(value):
        return lambda: calls.append(value) or {"a": np.full(3, value)}

    assert load_or_build(path, "one", build(1.0))["a"][0] == 1.0
    assert load_or_build(path, "one", build(2.0))["a"][0] == 1.0  # stored, not rebuilt
    assert load_or_build(path, "two", build(3.0))["a"][0] == 3.0  # another digest: rebuilt
    assert load_or_build(path, "two", build(4.0))["a"][0] == 3.0  # ... and replaced
    path.write_bytes(b"PK\x03\x04 not a zip")
    assert load_or_build(path, "two", build(5.0))["a"][0] == 5.0
    assert calls == [1.0, 3.0, 5.0]
    assert sorted(p.name for p in path.parent.iterdir()) == ["t.npz"]  # no temporaries left


def test_two_builders_at_once_each_store_a_whole_file(tmp_path):
    path = tmp_path / "t.npz"
    both = threading.Barrier(2)
    big = np.arange(2_000_000, dtype=np.float64)

    def build():
        both.wait(timeout=30)  # both are building before either stores
        return {"a": big}

    results = []
    threads = [
        threading.Thread(target=lambda: results.append(load_or_build(path, "d", build)))
        for _ in range(2)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert len(results) == 2
    np.testing.assert_array_equal(
        load_or_build(path, "d", lambda: pytest.fail("rebuilt"))["a"], big
    )
    assert [p.name for p in tmp_path.iterdir()] == ["t.npz"]


def test_an_unwritable_cache_warns_and_still_gives_the_arrays(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.warns(UserWarning, match="not stored"):
        out = load_or_build(blocker / "t.npz", "d", lambda: {"a": np.ones(2)})
    np.testing.assert_array_equal(out["a"], np.ones(2))
