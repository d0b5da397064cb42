"""The planner's grasps pinned bit for bit on synthetic piles (values of commit b700bd8's
planner, before its clearance kernel took every opening and pose in one pass).

Each pile is nine bricks (2x4 or 2x2, one or two bricks high) dropped at random on a 14 cm
square, every face sampled every 4 mm; piles 1 and 3 stand in a corner of two walls
(obstacles). Together they exercise both closing lines, both hand orientations, all three
openings, hand turns of +-0.2 and +-0.4 rad, and grasps made invalid by the walls.
"""

import dataclasses
import hashlib

import numpy as np
import pytest

from agents.grasp import plan_grasps


def brick_points(centre, size, yaw, height, step=0.004):
    """The top and the four sides of a box standing on the table, on a grid every ``step``."""
    u = np.arange(-size[0] / 2, size[0] / 2 + 1e-9, step)
    v = np.arange(-size[1] / 2, size[1] / 2 + 1e-9, step)
    w = np.arange(0.0, height + 1e-9, step)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    faces = [np.c_[uu.ravel(), vv.ravel(), np.full(uu.size, height)]]
    for sign in (-1, 1):
        a, b = np.meshgrid(u, w, indexing="ij")
        faces.append(np.c_[a.ravel(), np.full(a.size, sign * size[1] / 2), b.ravel()])
        a, b = np.meshgrid(v, w, indexing="ij")
        faces.append(np.c_[np.full(a.size, sign * size[0] / 2), a.ravel(), b.ravel()])
    p = np.concatenate(faces)
    c, s = np.cos(yaw), np.sin(yaw)
    x = centre[0] + c * p[:, 0] - s * p[:, 1]
    return np.c_[x, centre[1] + s * p[:, 0] + c * p[:, 1], p[:, 2]]


def pile(seed, n=9):
    rng = np.random.default_rng(seed)
    segments = []
    for _ in range(n):
        size = (0.0636, 0.0318) if rng.random() < 0.6 else (0.0318, 0.0318)
        centre, yaw = rng.uniform(-0.07, 0.07, 2), rng.uniform(0, np.pi)
        segments.append(brick_points(centre, size, yaw, rng.choice([0.0192, 0.0384])))
    return segments


def walls():
    """Two walls meeting near the pile (at y = 0.1 and x = -0.11), sampled every 3 mm."""
    s, z = np.meshgrid(np.arange(-0.15, 0.15 + 1e-9, 0.003), np.arange(0.0, 0.06 + 1e-9, 0.003))
    s, z = s.ravel(), z.ravel()
    return np.r_[np.c_[s, np.full(s.size, 0.1), z], np.c_[np.full(s.size, -0.11), s, z]]


def plan_piles():
    out = []
    for seed in range(4):
        segments = pile(seed)
        hyps = [frozenset({i}) for i in range(len(segments))] + [{0, 1}, {2, 3}]
        hyps = [frozenset(h) for h in hyps]
        out.append(plan_grasps(segments, hyps, obstacles=walls() if seed % 2 else None))
    return out


@pytest.fixture(scope="module")
def planned():
    return plan_piles()


# (pile, hypothesis): action, opening, turn, clearance, fixture_clearance, blocked, valid.
PINNED = {
    (0, 0): (
        [-0.032229866832494736, -0.064263716340065, 0.004199999999999999, -1.5188732076538396],
        *(0.15, 0.0, -0.00800000037997961, 0.03, 117, True),
    ),
    (0, 2): (
        [0.044219497591257095, -0.06961661577224731, 0.013439999999999999, 1.322818642850157],
        *(0.15, 0.2, 0.006000000052154064, 0.03, 0, True),
    ),
    (1, 2): (
        [0.035491831600666046, 0.005340058356523514, 0.004199999999999999, -0.5349135816741502],
        *(0.15, 0.0, -0.012000000104308128, 0.009999999776482582, 214, True),
    ),
    (1, 5): (
        [0.06463201344013214, 0.031470589339733124, 0.004199999999999999, 2.8711106995158353],
        *(0.8, -0.4, -0.0020000000949949026, 0.03, 3, True),
    ),
    (1, 6): (
        [-0.04750872403383255, 0.06578955054283142, 0.004199999999999999, 0.05048088425272468],
        *(0.15, 0.0, -0.012000000104308128, -0.012000000104308128, 46, False),
    ),
    (1, 9): (
        [0.06209027022123337, -0.02541683241724968, 0.004199999999999999, -2.684836829176624],
        *(0.8, 0.4, -0.00800000037997961, 0.03, 71, False),
    ),
    (2, 3): (
        [0.018645813688635826, 0.06544103473424911, 0.013439999999999999, 0.1751150968828461],
        *(0.15, -0.4, -0.00800000037997961, 0.03, 173, True),
    ),
    (3, 4): (
        [-0.02901909500360489, -0.06979139149188995, 0.013439999999999999, -0.2833769824066832],
        *(0.8, -0.2, -0.0020000000949949026, 0.020396078005433083, 2, True),
    ),
}

DIGEST = "0e630ff165618c06f3e07b198f19a165249c06f3dde0eeac7026490f19d6bbb0"
"""SHA-256 of every field of all 44 grasps (float64 bytes, in field order)."""


@pytest.mark.parametrize("key", sorted(PINNED))
def test_pinned_grasps_are_planned_bit_for_bit(planned, key):
    g = planned[key[0]][key[1]]
    action, opening, turn, clearance, wall, blocked, valid = PINNED[key]
    assert g.action.tolist() == action
    assert (g.opening, g.turn, g.clearance, g.fixture_clearance) == (opening, turn, clearance, wall)
    assert (g.blocked, g.valid) == (blocked, valid)


def test_every_field_of_every_grasp_is_unchanged(planned):
    h = hashlib.sha256()
    for grasps in planned:
        for g in grasps:
            for f in dataclasses.fields(g):
                h.update(np.asarray(getattr(g, f.name), dtype=np.float64).tobytes())
    assert sum(len(grasps) for grasps in planned) == 44
    assert h.hexdigest() == DIGEST
