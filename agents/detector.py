"""``learned-grasp``: a segmentation-free grasp detector on the depth image (GQ-CNN-like).

The agent never looks at the segment graph, the compositions or the planned hypotheses. From
``belief.frame`` (depth with the known fixtures cut, and the camera) it builds a height map of
the table (:func:`height_map`: every valid pixel back-projected, the highest point per 2 mm
cell), finds the top surfaces in it (:func:`top_surfaces`: cells above the table that are not
at the foot of a step, connected), and makes grasp candidates on each surface the way the
planner closes across an object's footprint (:func:`grasp_candidates`: across the surface's
minor axis, across its major axis when that is narrow enough, off-centre on long surfaces;
both hand orientations; the planner's pre-close openings). Each candidate's height-map crop in
its grasp frame (:func:`grasp_crops`) and a few scalars (its finger-sweep clearances from
``agents.hand``, opening, spread, length, top) go through a small CNN
(:class:`DetectorModel`), trained with torch and evaluated here in NumPy from plain arrays; the
candidate of highest predicted success is executed, and the agent stops when no candidate's
prediction exceeds the threshold chosen on the training scenes.

``python -m experiments.train.grasp_detector`` collects the training attempts (the agent's own
candidates and float64 commands, on scenes disjoint from every evaluation seed), trains the
network, chooses the threshold and writes the shipped files :data:`DEFAULT_MODEL_FILE` (metadata,
digest) and its weights.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agents._height_kernels import highest_per_cell, median3x3
from agents.belief import Belief, Frame
from agents.fixtures import fixture_points, fixture_surface
from agents.grasp import (
    _BELOW_TOP,
    _MIN_GRASP_Z,
    _NEAR,
    _TILTED_FRACTION,
    _TOP_PERCENTILE,
    FIXTURE_MARGIN,
    MAX_SPREAD,
    OPENINGS,
    _footprint,
    _wrap,
)
from agents.hand import CLEARANCE_CAP, finger_sweep
from agents.rules import Agent, Decision
from brickpile.interface import FINGER_OPEN, PRECLOSE_MAX, in_action_bounds
from brickpile.plugins import file_digest

if TYPE_CHECKING:
    from agents.pipeline import BeliefPipeline
    from sampler import SamplerConfig

HEIGHT_CELL = 0.002
"""Height-map cell (metres): about one depth pixel at the table (the 640 x 480 sensor sees the
0.6 m workspace at roughly 1.3 mm per pixel), so that most cells of a brick's top hold a point."""

MAP_HALF = 0.38
"""The height map spans [-MAP_HALF, MAP_HALF] in x and y (metres): the action bounds' +-0.30 m
and the 80 mm a crop reaches beyond a grasp centre."""

ABOVE_TABLE = 0.005
"""Cells lower than this (metres) are the table (as ``agents.belief``'s points)."""

SMOOTH = 3  # agents._height_kernels.median3x3
"""The height map is median-filtered over SMOOTH x SMOOTH cells: the depth noise (1.5 mm
standard deviation on the table, measured on a default pile) would otherwise break a brick's
top into pieces at :data:`STEP`."""

STEP = 0.004
"""A cell whose 4-neighbour is higher by more than this (metres, two cells' worth of a 63 degree
slope) is at the foot of a step: it separates a top surface from what stands on it."""

MIN_SURFACE_CELLS = 40
"""Top surfaces of fewer cells (160 mm^2) are noise or slivers; the smallest brick's top (a 1x2
Duplo, 16 x 32 mm) has 128."""

OWN_MARGIN = 0.006
"""Cells within this distance (metres) of a surface's footprint rectangle count as the object's
own (its side faces and the cells the step rule cut from its top), not as neighbours whose
clearance from the fingers matters (unless higher than its top): the camera looks at the 19 mm
sides from about 45 degrees off vertical, so they spread a few millimetres beyond the top's
outline."""

OFFCENTRE_ASPECT = 1.5
"""Surfaces at least this many times longer than wide also get candidates a quarter of their
length off centre (two bricks side by side at one height make one long surface)."""

CROP_SIZE = 32
CROP_CELL = 0.004
"""The CNN's input: CROP_SIZE x CROP_SIZE cells of CROP_CELL metres (12.8 cm square) in the
grasp frame, centred on the grasp (x along the closing direction): the open fingertips reach 97
mm beside the centre along x, the two-finger side 43 mm along y."""

CROP_CHANNELS = ("height", "surface", "unknown")
"""Crop channels: height above the grasp centre (m, clipped to [CROP_LOW, CROP_HIGH]); 1 on the
candidate's own top surface; 1 where no depth pixel fell (occlusion, invalid depth)."""

CROP_LOW, CROP_HIGH = -0.03, 0.06
"""Heights above the grasp centre are clipped to this range (metres)."""

SCALAR_NAMES = ("clearance", "own_clearance", "opening", "spread", "length", "top")
"""Per-candidate scalars beside the crop: the finger-sweep clearance (``agents.hand``, metres,
capped at +-CLEARANCE_CAP) to the points off the candidate's surface and to the surface's own
points (descent only), the pre-close opening (rad), the surface's extent along and across the
closing line and its top height (metres)."""

DEFAULT_MODEL_FILE = "grasp_detector.json"
"""The shipped model's metadata (in the ``agents`` package), naming its weights file."""

FORMAT = "brickpile-grasp-detector/1"
"""Format tag of the metadata file."""

_CONV = (16, 32, 32)
_HIDDEN = 64
"""Network widths: three 3x3 convolutions (each + ReLU + 2x2 max-pool), one hidden dense layer."""


@dataclass(frozen=True)
class HeightMap:
    """Heights of the scene above the table on a square grid of the table frame.

    Attributes:
        heights: (n, n) float64 metres, index [ix, iy] (x first); cells without a point hold
            the height of the nearest cell with one.
        known: (n, n) bool: whether a point fell in the cell.
        origin: (2,) table-frame (x, y) of the grid's lower corner.
        cell: Cell size (metres).
    """

    heights: np.ndarray
    known: np.ndarray
    origin: np.ndarray
    cell: float = HEIGHT_CELL

    def __post_init__(self) -> None:
        h = np.asarray(self.heights, dtype=np.float64)
        k = np.asarray(self.known, dtype=bool)
        if h.ndim != 2 or h.shape != k.shape:
            raise ValueError(f"heights {h.shape} and known {k.shape} must be one 2-D shape")
        if not np.all(np.isfinite(h)):
            raise ValueError("heights must be finite (fill cells without points)")
        if not (np.isfinite(self.cell) and self.cell > 0):
            raise ValueError(f"cell={self.cell} must be a positive number of metres")
        origin = np.asarray(self.origin, dtype=np.float64)
        if origin.shape != (2,):
            raise ValueError(f"origin must be (x, y), got shape {origin.shape}")
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "known", k)
        object.__setattr__(self, "origin", origin)

    def centres(self, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
        """(m, 2) table-frame centres of cells [ix, iy]."""
        return self.origin + self.cell * (np.c_[ix, iy].astype(np.float64) + 0.5)


def frame_from(obs: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> Frame:
    """The :class:`agents.belief.Frame` of an observation without perception: the depth with
    the known fixtures cut and their surfaces as obstacles, as ``BeliefPipeline.segment``
    makes it."""
    depth = obs["depth"]
    on_fixture, _ = fixture_points(depth, info)
    walls = fixture_surface(info.get("fixtures"))
    if on_fixture.any():
        depth = np.where(on_fixture, 0.0, depth).astype(np.asarray(depth).dtype)
    return Frame(obs["rgb"], depth, info["camera"], walls if len(walls) else None)


def height_map(depth: np.ndarray, camera: Mapping[str, Any]) -> HeightMap:
    """The height map of a depth image: the highest back-projected point per cell.

    Raises:
        ValueError: On a malformed depth image or camera dict (``perception.backproject``).
    """
    from perception import backproject

    pts = backproject(depth, camera).reshape(-1, 3)
    return _height_map(highest_per_cell(pts, _MAP_ORIGIN, HEIGHT_CELL, _MAP_CELLS, -ABOVE_TABLE))


def height_map_from_points(points: np.ndarray) -> HeightMap:
    """The height map of (m, 3) table-frame points (highest per cell; empty cells filled from
    the nearest cell with a point, 0 when there is none)."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    return _height_map(highest_per_cell(pts, _MAP_ORIGIN, HEIGHT_CELL, _MAP_CELLS, -np.inf))


_MAP_CELLS = int(round(2 * MAP_HALF / HEIGHT_CELL))
_MAP_ORIGIN = np.array([-MAP_HALF, -MAP_HALF])


def _height_map(top: np.ndarray) -> HeightMap:
    """The :class:`HeightMap` of the highest point per cell (flat, -inf where none)."""
    n, origin = _MAP_CELLS, _MAP_ORIGIN.copy()
    top = top.reshape(n, n)
    known = np.isfinite(top)
    if not known.any():
        return HeightMap(np.zeros((n, n)), known, origin)
    from scipy import ndimage  # here, not at import: scipy.ndimage costs every process ~0.3 s

    ni, nj = ndimage.distance_transform_edt(~known, return_distances=False, return_indices=True)
    return HeightMap(median3x3(top[ni, nj]), known, origin)


def top_surfaces(hmap: HeightMap) -> tuple[np.ndarray, int]:
    """Label the top surfaces of a height map: known cells above the table that no 4-neighbour
    overtops by more than :data:`STEP`, 4-connected; surfaces under :data:`MIN_SURFACE_CELLS`
    cells are dropped. Returns (n, n) int labels (0: none, 1.. in raster order) and their
    count."""
    h, known = hmap.heights, hmap.known
    foot = np.zeros(h.shape, bool)
    pad_h = np.pad(h, 1, constant_values=-np.inf)
    pad_k = np.pad(known, 1, constant_values=False)
    n0, n1 = h.shape
    for di, dj in ((0, 1), (2, 1), (1, 0), (1, 2)):
        nb = pad_h[di : di + n0, dj : dj + n1]
        nk = pad_k[di : di + n0, dj : dj + n1]
        foot |= nk & (nb - h > STEP)
    surface = known & (h > ABOVE_TABLE) & ~foot
    from scipy import ndimage

    labels, count = ndimage.label(surface)
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    small = sizes < MIN_SURFACE_CELLS
    small[0] = True
    keep = np.flatnonzero(~small)
    remap = np.zeros(count + 1, np.int64)
    remap[keep] = np.arange(1, len(keep) + 1)
    return remap[labels], len(keep)


@dataclass(frozen=True)
class Candidates:
    """Grasp candidates of one height map.

    Attributes:
        commands: (k, 5) float64 ``[x, y, z, yaw, opening]``, inside the env's action bounds.
        pose: (k,) index of each candidate's pose (its ``commands[:4]``) in ``poses``.
        surface: (p,) the top-surface label each pose grasps (``labels`` of :func:`top_surfaces`).
        poses: (p, 4) the distinct ``[x, y, z, yaw]`` (one crop each).
        scalars: (k, len(SCALAR_NAMES)) float64 (:data:`SCALAR_NAMES`).
    """

    commands: np.ndarray
    pose: np.ndarray
    surface: np.ndarray
    poses: np.ndarray
    scalars: np.ndarray

    def __len__(self) -> int:
        return len(self.commands)


def _check_lines(max_spread: float, openings: tuple[float, ...]) -> None:
    """``ValueError`` for a non-positive ``max_spread`` or an opening outside the fingers'
    range."""
    if not max_spread > 0:
        raise ValueError(f"max_spread must be positive, got {max_spread}")
    for o in openings:
        if not FINGER_OPEN <= o <= PRECLOSE_MAX:
            raise ValueError(f"opening={o} is outside [{FINGER_OPEN}, {PRECLOSE_MAX}] rad")


@dataclass(frozen=True)
class Surface:
    """What a top surface of a height map offers a grasp (:func:`surface_context`).

    Attributes:
        centre: (2,) its footprint's centre (table frame).
        spread: Footprint extent along the closing line across its minor axis (grown by a
            cell: the rectangle joins cell centres).
        length: Footprint extent across that line.
        yaw: That closing line's yaw.
        top: Its top height (the planner's percentile).
        z: The grasp centre's height (the planner's rule).
        own: (m, 3) its cells' points.
        others: (j, 3) cells above the table near it that are not its own (nor beside it, at
            most :data:`STEP` above its top).
        near_fixed: (f, 3) obstacle points near it.
    """

    centre: np.ndarray
    spread: float
    length: float
    yaw: float
    top: float
    z: float
    own: np.ndarray
    others: np.ndarray
    near_fixed: np.ndarray


def surface_cells(
    hmap: HeightMap, labels: np.ndarray, above: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`surface_context` reads of a map, once for all its surfaces: the (m, 3)
    points of the cells above the table or on a surface (in raster order), their labels and
    whether each is above the table."""
    ix, iy = np.nonzero(above | (labels > 0))
    return np.c_[hmap.centres(ix, iy), hmap.heights[ix, iy]], labels[ix, iy], above[ix, iy]


def surface_context(
    hmap: HeightMap,
    labels: np.ndarray,
    lab: int,
    above: np.ndarray,
    fixed: np.ndarray,
    cells: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Surface:
    """Top surface ``lab`` of a height map as :func:`grasp_candidates` frames it: footprint,
    top, grasp height, own cells, the others near it and the obstacle points near it
    (``above``: the known cells above the table; ``fixed``: (j, 3) obstacle points;
    ``cells``: the map's :func:`surface_cells`, made when ``None``)."""
    points, cell_labels, cell_above = surface_cells(hmap, labels, above) if cells is None else cells
    mine = cell_labels == lab
    own = points[mine]
    centre, spread, length, yaw = _footprint(own[:, :2])
    spread, length = spread + hmap.cell, length + hmap.cell
    top = float(np.percentile(own[:, 2], _TOP_PERCENTILE))
    bottom = float(np.percentile(own[:, 2], 100.0 - _TOP_PERCENTILE))
    z = max(min(top - _BELOW_TOP, bottom + _TILTED_FRACTION * (top - bottom)), _MIN_GRASP_Z)
    others = points[cell_above & ~mine]
    others = others[_distance(others, centre) < _NEAR + length / 2]
    rel = others[:, :2] - centre
    along = np.abs(rel @ np.array([np.cos(yaw), np.sin(yaw)]))
    across = np.abs(rel @ np.array([-np.sin(yaw), np.cos(yaw)]))
    beside = (along <= spread / 2 + OWN_MARGIN) & (across <= length / 2 + OWN_MARGIN)
    beside &= others[:, 2] <= top + STEP  # what stands on the surface is not its own
    others = others[~beside]
    near_fixed = fixed[_distance(fixed, centre) < _NEAR + length / 2]
    return Surface(centre, spread, length, yaw, top, z, own, others, near_fixed)


def _distance(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Horizontal distance of (m, 3) points from ``centre``: ``np.linalg.norm(points[:, :2] -
    centre, axis=1)`` bit for bit (its sum over an axis of two is the one addition), several
    times faster."""
    x, y = points[:, 0] - centre[0], points[:, 1] - centre[1]
    return np.sqrt(x * x + y * y)


def grasp_candidates(
    hmap: HeightMap,
    labels: np.ndarray | None = None,
    *,
    obstacles: np.ndarray | None = None,
    max_spread: float = MAX_SPREAD,
    openings: tuple[float, ...] = OPENINGS,
) -> Candidates:
    """Grasp candidates on every top surface of a height map.

    A surface's footprint is the minimum-area rectangle of its cells (the planner's
    ``_footprint``, grown by one cell: the rectangle joins cell centres); the grasp centre goes
    where the planner puts it on an object (its height rule on the surface's heights), closing
    across the minor axis, across the major axis too when the surface's length is at most
    ``max_spread``, and a quarter of the length off centre on surfaces at least
    :data:`OFFCENTRE_ASPECT` times longer than wide; each in both hand orientations (yaw and
    yaw + pi) and with each pre-close opening. Closing lines wider than ``max_spread``,
    commands outside the action bounds, and fingers nearer than the planner's
    ``FIXTURE_MARGIN`` to an obstacle are left out.

    Args:
        hmap: The height map.
        labels: Its :func:`top_surfaces` labels (computed when ``None``).
        obstacles: Optional (j, 3) points the fingers must keep clear of (fixtures).
        max_spread: Widest closing line (metres).
        openings: Pre-close finger angles (rad).

    Raises:
        ValueError: For a non-positive ``max_spread`` or an opening outside the fingers' range.
    """
    _check_lines(max_spread, openings)
    if labels is None:
        labels, _ = top_surfaces(hmap)
    count = int(labels.max(initial=0))
    above = hmap.known & (hmap.heights > ABOVE_TABLE)
    fixed = np.zeros((0, 3)) if obstacles is None else np.asarray(obstacles, np.float64)
    sweeps = [finger_sweep(float(o)) for o in openings]
    commands, pose_of, poses, surfaces, scalars = [], [], [], [], []
    cells = surface_cells(hmap, labels, above)
    for lab in range(1, count + 1):
        surface = surface_context(hmap, labels, lab, above, fixed, cells)
        centre, spread, length, yaw = surface.centre, surface.spread, surface.length, surface.yaw
        z, top, own, others, near_fixed = (
            surface.z, surface.top, surface.own, surface.others, surface.near_fixed
        )  # fmt: skip
        major = np.array([-np.sin(yaw), np.cos(yaw)])  # across the closing line (yaw)
        placements = [(centre, yaw, spread, length)]
        if length >= OFFCENTRE_ASPECT * spread:
            for sign in (-1.0, 1.0):
                placements.append((centre + sign * length / 4 * major, yaw, spread, length / 2))
        if length <= max_spread:
            placements.append((centre, yaw + np.pi / 2, length, spread))
        for xy, line_yaw, line_spread, line_length in placements:
            if line_spread > max_spread:
                continue
            for flip in (0.0, np.pi):
                action = np.array([xy[0], xy[1], z, _wrap(line_yaw + flip)])
                if not in_action_bounds(action):
                    continue
                pose_index = len(poses)
                added = False
                for sweep in sweeps:
                    if len(near_fixed):
                        wall = sweep.min_clearance(near_fixed, action, line_spread)
                        if wall < FIXTURE_MARGIN:
                            continue
                    clear = (
                        sweep.min_clearance(others, action, line_spread)
                        if len(others)
                        else CLEARANCE_CAP
                    )
                    own_clear = sweep.min_clearance(own, action, None)
                    commands.append(np.r_[action, sweep.opening])
                    pose_of.append(pose_index)
                    scalars.append([clear, own_clear, sweep.opening, line_spread, line_length, top])
                    added = True
                if added:
                    poses.append(action)
                    surfaces.append(lab)
    n_s = len(SCALAR_NAMES)
    return Candidates(
        np.array(commands, dtype=np.float64).reshape(-1, 5),
        np.array(pose_of, dtype=np.int64),
        np.array(surfaces, dtype=np.int64),
        np.array(poses, dtype=np.float64).reshape(-1, 4),
        np.array(scalars, dtype=np.float64).reshape(-1, n_s),
    )


def grasp_crops(
    hmap: HeightMap, labels: np.ndarray, poses: np.ndarray, surfaces: np.ndarray
) -> np.ndarray:
    """(p, 3, CROP_SIZE, CROP_SIZE) float32 crops (:data:`CROP_CHANNELS`) in each pose's grasp
    frame.

    Crop cell [i, j] is centred at grasp-frame ``((i + 0.5) - CROP_SIZE / 2) * CROP_CELL`` along
    x (the closing direction, finger 1 on +x) and the same in j along y =
    (sin yaw, -cos yaw) (``agents.hand.grasp_frame``'s axes); it takes the height-map cell its
    centre falls in (outside the map: the table, unknown).
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4)
    offs = (np.arange(CROP_SIZE) + 0.5 - CROP_SIZE / 2) * CROP_CELL
    lx, ly = np.meshgrid(offs, offs, indexing="ij")
    c, s = np.cos(poses[:, 3])[:, None, None], np.sin(poses[:, 3])[:, None, None]
    wx = poses[:, 0, None, None] + c * lx + s * ly
    wy = poses[:, 1, None, None] + s * lx - c * ly
    n0, n1 = hmap.heights.shape
    ix = np.floor((wx - hmap.origin[0]) / hmap.cell).astype(np.int64)
    iy = np.floor((wy - hmap.origin[1]) / hmap.cell).astype(np.int64)
    inside = (ix >= 0) & (ix < n0) & (iy >= 0) & (iy < n1)
    ix, iy = np.clip(ix, 0, n0 - 1), np.clip(iy, 0, n1 - 1)
    height = np.where(inside, hmap.heights[ix, iy], 0.0) - poses[:, 2, None, None]
    out = np.empty((len(poses), len(CROP_CHANNELS), CROP_SIZE, CROP_SIZE), np.float32)
    out[:, 0] = np.clip(height, CROP_LOW, CROP_HIGH)
    out[:, 1] = inside & (labels[ix, iy] == np.asarray(surfaces)[:, None, None])
    out[:, 2] = ~(inside & hmap.known[ix, iy])
    return out


def conv3x3(x: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """3x3 convolution with zero padding 1 (cross-correlation, as torch's ``Conv2d``) of
    (k, c, h, w) inputs with (o, c, 3, 3) weights."""
    pad = np.pad(x, ((0, 0), (0, 0), (1, 1), (1, 1)))
    cols = np.lib.stride_tricks.sliding_window_view(pad, (3, 3), axis=(2, 3))  # k,c,h,w,3,3
    out = np.einsum("kchwij,ocij->kohw", cols, weight, optimize=True)
    return out + bias[None, :, None, None]


def max_pool2(x: np.ndarray) -> np.ndarray:
    """2x2 max-pool with stride 2 of (k, c, h, w) inputs (odd edges dropped, as torch)."""
    h, w = x.shape[2] // 2 * 2, x.shape[3] // 2 * 2
    # The larger of four strided views: the same maxima as a reshape and reduce, several
    # times faster (numpy reduces over the two strided axes slowly).
    a = np.maximum(x[:, :, 0:h:2, 0:w:2], x[:, :, 1:h:2, 0:w:2])
    return np.maximum(a, np.maximum(x[:, :, 0:h:2, 1:w:2], x[:, :, 1:h:2, 1:w:2]))


def weight_shapes(
    channels: int = len(CROP_CHANNELS), n_scalars: int = len(SCALAR_NAMES)
) -> dict[str, tuple[int, ...]]:
    """The shape of every array of a model file for this crop (torch ``state_dict`` names, and
    the scalars' standardisation)."""
    c1, c2, c3 = _CONV
    flat = c3 * (CROP_SIZE // 8) ** 2
    return {
        "c1.weight": (c1, channels, 3, 3),
        "c1.bias": (c1,),
        "c2.weight": (c2, c1, 3, 3),
        "c2.bias": (c2,),
        "c3.weight": (c3, c2, 3, 3),
        "c3.bias": (c3,),
        "f1.weight": (_HIDDEN, flat + n_scalars),
        "f1.bias": (_HIDDEN,),
        "f2.weight": (1, _HIDDEN),
        "f2.bias": (1,),
        "scalar_mean": (n_scalars,),
        "scalar_scale": (n_scalars,),
    }


CROP_SCALE = 100.0
"""Crop heights enter the network in centimetres."""


@dataclass(frozen=True)
class DetectorModel:
    """The grasp-success network's weights, its stop threshold and its metadata.

    Attributes:
        weights: Arrays of :func:`weight_shapes` (float32).
        threshold: The agent stops when no candidate's predicted success exceeds this.
        meta: Training record (command, data, metrics) from the metadata file.
    """

    weights: dict[str, np.ndarray]
    threshold: float
    meta: dict[str, Any] = field(default_factory=dict)

    def trunk(self, crops: np.ndarray) -> np.ndarray:
        """(p, flat) features of (p, C, CROP_SIZE, CROP_SIZE) crops."""
        x = np.asarray(crops, dtype=np.float32).copy()
        x[:, 0] *= CROP_SCALE
        w = self.weights
        for k in (1, 2, 3):
            x = max_pool2(np.maximum(conv3x3(x, w[f"c{k}.weight"], w[f"c{k}.bias"]), 0.0))
        return x.reshape(len(x), -1)

    def logit(self, features: np.ndarray, scalars: np.ndarray) -> np.ndarray:
        """Logits of success from trunk features (k, flat) and raw scalars (k, S)."""
        w = self.weights
        s = (np.asarray(scalars, dtype=np.float32) - w["scalar_mean"]) / w["scalar_scale"]
        h = np.maximum(np.c_[features, s] @ w["f1.weight"].T + w["f1.bias"], 0.0)
        return (h @ w["f2.weight"].T + w["f2.bias"])[:, 0].astype(np.float64)

    def probability(
        self, crops: np.ndarray, scalars: np.ndarray, pose: np.ndarray | None = None
    ) -> np.ndarray:
        """P(success) per candidate: crops (p, ...) per pose, ``pose`` (k,) maps candidates to
        crops (``None``: one crop per candidate), scalars (k, S)."""
        feats = self.trunk(crops)
        if pose is not None:
            feats = feats[np.asarray(pose, dtype=np.int64)]
        return 1.0 / (1.0 + np.exp(-self.logit(feats, scalars)))


def load_detector(path: str | Path | None = None) -> DetectorModel:
    """Load a detector from its metadata file (``None``: the one shipped in the package).

    The metadata file (JSON) names the weights file (``.npz``, plain arrays, no pickle) beside
    it and records its SHA-256, the crop it was trained for and the stop threshold.

    Raises:
        ValueError: Naming the file and the mismatch: a missing file, a digest that differs, a
            crop size, cell, channel or scalar list other than this module's, an array missing
            or of another shape, a threshold outside [0, 1].
    """
    if path is None:
        return _shipped()
    return _load(Path(path))


@lru_cache(maxsize=1)
def _shipped() -> DetectorModel:
    return _load(Path(str(resources.files("agents").joinpath(DEFAULT_MODEL_FILE))))


def _load(path: Path) -> DetectorModel:
    if not path.is_file():
        raise ValueError(f"grasp detector file {path} does not exist")
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"grasp detector file {path} is not JSON: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError(f"grasp detector file {path}: format is not {FORMAT!r}")
    expected = {
        "crop_size": CROP_SIZE,
        "crop_cell": CROP_CELL,
        "height_cell": HEIGHT_CELL,
        "channels": list(CROP_CHANNELS),
        "scalars": list(SCALAR_NAMES),
    }
    for key, want in expected.items():
        if meta.get(key) != want:
            raise ValueError(
                f"grasp detector file {path} was trained for {key}={meta.get(key)!r}, this "
                f"agent uses {key}={want!r}"
            )
    size = meta.get("image_size")
    if not (
        isinstance(size, list)
        and len(size) == 2
        and all(isinstance(v, int) and v > 0 for v in size)
    ):
        raise ValueError(f"grasp detector file {path}: image_size={size!r} is not [height, width]")
    threshold = meta.get("threshold")
    if not isinstance(threshold, int | float) or not 0.0 <= threshold <= 1.0:
        raise ValueError(f"grasp detector file {path}: threshold={threshold!r} is outside [0, 1]")
    weights_path = path.parent / str(meta.get("weights", ""))
    if not weights_path.is_file():
        raise ValueError(
            f"grasp detector file {path} names weights {weights_path}, which do not exist"
        )
    digest = file_digest(weights_path)
    if digest != meta.get("sha256"):
        raise ValueError(
            f"grasp detector weights {weights_path}: SHA-256 {digest} differs from the "
            f"{meta.get('sha256')!r} recorded in {path}"
        )
    try:
        with np.load(weights_path, allow_pickle=False) as data:
            weights = {k: np.asarray(data[k], dtype=np.float32) for k in data.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"grasp detector weights {weights_path} cannot be read: {exc}") from None
    for name, shape in weight_shapes().items():
        if name not in weights:
            raise ValueError(f"grasp detector weights {weights_path} lack {name!r}")
        if weights[name].shape != shape:
            raise ValueError(
                f"grasp detector weights {weights_path}: {name} has shape "
                f"{weights[name].shape}, this agent's crop needs {shape}"
            )
        if not np.all(np.isfinite(weights[name])):
            raise ValueError(f"grasp detector weights {weights_path}: {name} is not finite")
    if np.any(weights["scalar_scale"] <= 0):
        raise ValueError(f"grasp detector weights {weights_path}: scalar_scale must be positive")
    return DetectorModel(weights, float(threshold), {**meta, "file": str(path)})


@dataclass(frozen=True)
class Scored:
    """One frame's candidates and their predicted success (for the agent and the collection)."""

    hmap: HeightMap
    labels: np.ndarray
    candidates: Candidates
    crops: np.ndarray
    probability: np.ndarray


def score_frame(
    frame: Frame, model: DetectorModel | None, max_spread: float = MAX_SPREAD
) -> Scored:
    """Height map, candidates, crops and (with a model) predicted success of one frame
    (``probability`` is empty without a model)."""
    hmap = height_map(frame.depth, frame.camera)
    labels, _ = top_surfaces(hmap)
    cands = grasp_candidates(hmap, labels, obstacles=frame.obstacles, max_spread=max_spread)
    crops = grasp_crops(hmap, labels, cands.poses, cands.surface)
    prob = np.zeros(0)
    if model is not None and len(cands):
        prob = model.probability(crops, cands.scalars, cands.pose)
    return Scored(hmap, labels, cands, crops, prob)


class LearnedGrasp(Agent):
    """The segmentation-free grasp detector: the candidate of highest predicted success.

    Args:
        sampler_config: Unused by the decision (the belief's pipeline builds its segments
            anyway); accepted as every agent does.
        seed: Seed of the agent's generator (only :meth:`act`'s belief seeds).
        pipeline: The belief pipeline of :meth:`act`.
        path: The detector's metadata file (``None``: the shipped one).
        threshold: Stop threshold overriding the file's.

    Raises:
        ValueError: If the detector file is missing or incompatible (see
            :func:`load_detector`), or ``threshold`` is outside [0, 1].
    """

    name = "learned-grasp"

    def __init__(
        self,
        sampler_config: SamplerConfig | None = None,
        seed: int = 0,
        *,
        pipeline: BeliefPipeline | None = None,
        path: str | Path | None = None,
        threshold: float | None = None,
    ) -> None:
        super().__init__(sampler_config, seed, pipeline=pipeline)
        self.model = load_detector(path)
        if threshold is not None and not 0.0 <= threshold <= 1.0:
            raise ValueError(f"threshold={threshold} is outside [0, 1]")
        self.threshold = self.model.threshold if threshold is None else float(threshold)

    def check_frame_size(self, shape: Sequence[int]) -> None:
        """Refuse frames of another (height, width) than the detector was trained on.

        Raises:
            ValueError: Naming the detector file and both sizes.
        """
        shape = [int(v) for v in shape]
        if shape != self.model.meta["image_size"]:
            raise ValueError(
                f"the grasp detector {self.model.meta.get('file', '')} was trained on "
                f"{self.model.meta['image_size']} depth images, this frame is {shape}"
            )

    def describe(self) -> dict[str, Any]:
        """What a run records of this agent: the detector's metadata file (its name when
        shipped, else its path), the SHA-256 of the metadata file and of the weights, the
        image size it was trained on and the stop threshold."""
        meta_path = Path(self.model.meta["file"])
        shipped = meta_path == Path(str(resources.files("agents").joinpath(DEFAULT_MODEL_FILE)))
        return {
            "kind": "agents.detector:LearnedGrasp",
            "path": meta_path.name if shipped else str(meta_path),
            "model_sha256": file_digest(meta_path),
            "weights_sha256": self.model.meta.get("sha256"),
            "image_size": self.model.meta["image_size"],
            "threshold": self.threshold,
        }

    def decide(self, belief: Belief) -> Decision:
        if belief.frame is None:
            raise ValueError("learned-grasp decides on belief.frame, which this belief lacks")
        self.check_frame_size(np.shape(belief.frame.depth)[:2])
        scored = score_frame(belief.frame, self.model, self.pipeline.max_spread)
        if not len(scored.candidates):
            return Decision.finish(self.name, "no grasp candidate in the height map")
        best = int(np.argmax(scored.probability))
        p = float(scored.probability[best])
        if not p > self.threshold:
            return Decision.finish(
                self.name, f"best predicted success {p:.3f} <= threshold {self.threshold:.3f}"
            )
        return Decision(
            agent=self.name,
            action=scored.candidates.commands[best].copy(),
            hypothesis=-1,
            segments=frozenset(),
            existence=1.0,
            success=p,
            expected_utility=p,
            reason=f"candidate {best} of {len(scored.candidates)}",
        )
