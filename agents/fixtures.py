"""Known fixtures (``info["fixtures"]``: the bin's walls) as geometry: the depth pixels they
cover (:func:`fixture_points`, cut out before perception) and points on their surfaces
(:func:`fixture_surface`, obstacles of every grasp).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

_FIXTURE_MARGIN = 0.008
"""Points this close to a fixture (metres) belong to it: the Kinect model's noise (~1.5 mm at
0.9 m) and its 1-2 px smoothing ramp (~3 mm) around the walls' edges, with room to spare."""


def _fixture_boxes(
    fixtures: Mapping[str, Any],
) -> Iterator[tuple[np.ndarray, np.ndarray, float, float]]:
    """Each fixture box as (centre (3,), full size (3,), cos yaw, sin yaw)."""
    for centre, size, yaw in zip(
        np.asarray(fixtures["centre"], float),
        np.asarray(fixtures["size"], float),
        np.asarray(fixtures["yaw"], float),
        strict=True,
    ):
        yield centre, size, np.cos(yaw), np.sin(yaw)


def _to_box(d: np.ndarray, c: float, s: float) -> np.ndarray:
    """Offsets from a box's centre (..., 3), table frame -> the box's frame (yaw about z)."""
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]], -1)


def _from_box(local: np.ndarray, c: float, s: float) -> np.ndarray:
    """Points (m, 3) in a box's frame -> offsets in the table frame (inverse of :func:`_to_box`)."""
    return np.c_[c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]]


def fixture_points(
    depth: np.ndarray, info: Mapping[str, Any], margin: float = _FIXTURE_MARGIN
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels and points of the depth image that lie on known fixtures (``info["fixtures"]``).

    Args:
        depth: (H, W) depth in metres, 0 invalid.
        info: The step's info with ``camera`` and optionally ``fixtures`` (boxes ``centre``
            (k, 3), ``size`` (k, 3) full extents, ``yaw`` (k,), table frame).
        margin: Each box is grown by this much on every side, metres.

    Returns:
        (H, W) bool mask of the pixels inside a grown fixture box, and their (m, 3) points.
    """
    fixtures = info.get("fixtures")
    if fixtures is None or len(fixtures["centre"]) == 0:
        return np.zeros(np.shape(depth), bool), np.zeros((0, 3))
    from perception import backproject

    cloud = backproject(depth, info["camera"]).astype(np.float64)
    inside = np.zeros(cloud.shape[:2], bool)
    for centre, size, c, s in _fixture_boxes(fixtures):
        local = _to_box(cloud - centre, c, s)
        with np.errstate(invalid="ignore"):
            inside |= np.all(np.abs(local) <= 0.5 * size + margin, axis=-1)
    return inside, cloud[inside]


FIXTURE_SPACING = 0.003
"""Fixture surfaces are sampled on a grid this fine (metres) for grasp planning: every point of a
face is within 2.1 mm of a sample, about the 2 mm voxel of the fingers' signed-distance fields
(``agents.hand``); at 2 mm planning in the bin took 4x as long as on an open pile."""


def fixture_surface(
    fixtures: Mapping[str, Any] | None, spacing: float = FIXTURE_SPACING
) -> np.ndarray:
    """Points (m, 3) on the top and the four sides of every fixture box, ``spacing`` apart.

    The fixtures are known geometry (``info["fixtures"]``: ``centre`` (k, 3), ``size`` (k, 3)
    full extents, ``yaw`` (k,), table frame), so a grasp is checked against the whole of each
    wall, not only the pixels the camera sees of it.
    """
    if fixtures is None or len(fixtures["centre"]) == 0:
        return np.zeros((0, 3))
    if not spacing > 0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    out = []
    for centre, size, c, s in _fixture_boxes(fixtures):
        half = 0.5 * size
        axes = [np.linspace(-h, h, max(2, int(np.ceil(2 * h / spacing)) + 1)) for h in half]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        on_face = np.isclose(np.abs(grid[:, :2]), half[:2]).any(axis=1) | np.isclose(
            grid[:, 2], half[2]
        )
        out.append(centre + _from_box(grid[on_face], c, s))
    return np.concatenate(out)
