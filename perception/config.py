"""Tunable settings of the perception pipeline, in one place.

Every threshold the pipeline uses lives in :class:`SegmentConfig`. The defaults are those that
reached the quality figures recorded in ``BENCHMARKS.md`` on simulated Kinect piles; the
region-growing values start from a prototype's (normal angle 0.3 rad, plane distance 5 mm,
depth jump 6 mm, chroma limit 0.08, at least 20 pixels), which in turn tightens the settings of
Richtsfeld et al. (IROS 2012), the paper's reference [11] (0.6 rad, 20 mm, at least 9 points).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

PHYSICAL_FIELDS = ("min_patch_area", "normal_offset", "window_distance")
"""Settings in metric units that, when set, replace a pixel setting (see :class:`SegmentConfig`)."""

MAX_PIXEL_RADIUS = 64
"""Cap (px) on the pixel radii derived from metric settings: a window of 1 cm seen from 8 cm
with f = 525 px; nearer surfaces are outside any sensor's depth range."""


@dataclass(frozen=True)
class SegmentConfig:
    """Settings of :func:`perception.segment`.

    Attributes:
        table_margin: Points less than this height (m) above the support plane are removed
            as table.
        table_mode: ``"known"`` uses the table-frame plane z = 0 of the camera dict's frame
            (the environment knows its table exactly); ``"ransac"`` fits the dominant plane
            to the cloud with RANSAC first (for cameras whose pose relative to the table is
            only approximate).
        crop_margin: Pixels added around the bounding box of above-table points before the
            patch stage, which runs on that crop only. It pads the crop with pixels no stage
            reads (every stage looks at valid pixels only), so it has no physical counterpart.
        normal_radius: Pixel offset of the finite differences used for normals.
        normal_offset: When set, replaces ``normal_radius``: the offset (m) of the finite
            differences at each pixel's depth z, ``round(normal_offset * f / z)`` pixels (at
            least 1, at most :data:`MAX_PIXEL_RADIUS`) with f = fx along rows and fy along
            columns.
        normal_jump: Depth difference (m) beyond which a neighbour is treated as another
            surface when computing and smoothing normals.
        normal_angle: Largest angle (rad) between a pixel normal and a growing patch's mean
            normal for the pixel to join the patch.
        plane_distance: Largest distance (m) of a pixel from a growing patch's plane (through
            its mean point, along its mean normal).
        depth_jump: Largest depth difference (m) between 4-neighbour pixels inside a patch.
        chroma_limit: Largest distance between a pixel's chromaticity ``rgb / sum(rgb)`` and
            the patch's mean chromaticity.
        min_patch_pixels: Patches smaller than this are dissolved and their pixels offered to
            neighbouring patches.
        min_patch_area: When set, replaces ``min_patch_pixels``: patches whose area (m^2) is
            below this are dissolved, the area being the sum of their pixels' footprints at
            their depth z, (z / fx) (z / fy) (the area a pixel covers on a surface facing the
            camera), so a patch's fate does not depend on image size or distance.
        reassign_passes: Number of dilation passes that hand leftover pixels to neighbouring
            patches (each pass grows patches by at most one pixel).
        reassign_plane_factor: Leftover pixels join a neighbour patch when within this
            multiple of ``plane_distance`` from its fitted plane (and within the chroma limit).
        reassign_angle: ... and when their pixel normal is within this angle (rad) of the
            patch's plane normal (pixels without a normal are exempt). Without this check,
            crease pixels of a neighbouring object of the same colour join as thin strips.
        refine_passes: Passes of the boundary re-check that moves a patch's boundary pixel to
            a neighbouring patch whose fitted plane is closer (0 disables it).
        touch_distance: Two patches touch (an edge of the graph) when at least
            ``touch_min_pairs`` pixel pairs within ``window_radius`` pixels of each other are
            closer than this (m) in 3-D.
        touch_min_pairs: See ``touch_distance``.
        window_radius: Image radius (px) searched for touching pixel pairs.
        window_distance: When set, replaces ``window_radius``: pixel pairs are searched within
            this lateral distance (m) at the first pixel's depth z, i.e. offsets (du, dv) with
            (du z / fx)^2 + (dv z / fy)^2 <= window_distance^2 (at most
            :data:`MAX_PIXEL_RADIUS` pixels either way).
        prob_floor: Probabilities are clipped to ``[prob_floor, 1 - prob_floor]`` so that
            every P(c_ij) is strictly inside (0, 1), which the sampler's ergodicity needs.
        ransac_iterations: RANSAC hypotheses for ``table_mode="ransac"``.
        ransac_seed: Seed of the RANSAC generator (the pipeline is deterministic).
    """

    table_margin: float = 0.005
    table_mode: str = "known"
    crop_margin: int = 8
    normal_radius: int = 2
    normal_jump: float = 0.006
    normal_angle: float = 0.3
    plane_distance: float = 0.004
    depth_jump: float = 0.004
    chroma_limit: float = 0.08
    min_patch_pixels: int = 20
    reassign_passes: int = 3
    reassign_plane_factor: float = 1.5
    reassign_angle: float = 1.0
    refine_passes: int = 3
    touch_distance: float = 0.01
    touch_min_pairs: int = 3
    window_radius: int = 6
    min_patch_area: float | None = None
    normal_offset: float | None = None
    window_distance: float | None = None
    prob_floor: float = 1e-3
    ransac_iterations: int = 200
    ransac_seed: int = 0

    def __post_init__(self) -> None:
        if self.table_mode not in ("known", "ransac"):
            raise ValueError(f"table_mode={self.table_mode!r} is not 'known' or 'ransac'")
        positive = (
            "table_margin",
            "normal_jump",
            "normal_angle",
            "plane_distance",
            "depth_jump",
            "chroma_limit",
            "touch_distance",
            "reassign_plane_factor",
            "reassign_angle",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)} must be positive")
        for name in PHYSICAL_FIELDS:
            value = getattr(self, name)
            if value is not None and not (isinstance(value, int | float) and 0 < value < np.inf):
                raise ValueError(f"{name}={value!r} must be None or a positive length/area")
        for name in (
            "normal_radius",
            "min_patch_pixels",
            "touch_min_pairs",
            "window_radius",
            "ransac_iterations",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)} must be at least 1")
        if self.crop_margin < 0 or self.reassign_passes < 0 or self.refine_passes < 0:
            raise ValueError("crop_margin, reassign_passes and refine_passes must be non-negative")
        if not 0 < self.prob_floor < 0.5:
            raise ValueError(f"prob_floor={self.prob_floor} is outside (0, 0.5)")

    def to_dict(self) -> dict[str, Any]:
        """Returns the settings as a JSON-serialisable dict.

        The metric settings appear only when set, so the dict of a pixel-only config is the
        one recorded with the shipped models before they existed.
        """
        out = asdict(self)
        for name in PHYSICAL_FIELDS:
            if out[name] is None:
                del out[name]
        return out

    @property
    def metric(self) -> bool:
        """Whether any metric setting (:data:`PHYSICAL_FIELDS`) is set."""
        return any(getattr(self, name) is not None for name in PHYSICAL_FIELDS)


DEFAULT_CONFIG = SegmentConfig()
"""Simulated frames of ``BrickPile-v0``: small, uniformly coloured bricks. The 4 mm plane
distance and depth jump (5 and 6 mm before) were chosen on seeds 100000-100029 with the
environment's Kinect v1 sensor model: with one colour for all bricks (``palette=1``) they
lowered the patches spanning two bricks from 7.7% to 4.8%, with four colours from 1.9% to
1.1%, at the cost of coverage (0.79 -> 0.72 of brick pixels)."""

REAL_CONFIG = SegmentConfig(
    table_margin=0.01,
    normal_radius=3,
    normal_jump=0.015,
    normal_angle=0.4,
    plane_distance=0.010,
    depth_jump=0.015,
    chroma_limit=10.0,
    min_patch_pixels=150,
    window_radius=4,
)
"""Real Kinect (v1) frames of household objects (chosen on the OSD learn scenes).

Geometry only: chromaticities lie within sqrt(2) of each other, so ``chroma_limit=10`` never
stops growing, and colour enters only as pair features: printed packaging otherwise splits an
object into dozens of patches. The depth thresholds are wider than in simulation because a
Kinect v1 quantises depth in steps of about 2.85e-3 z^2 m (3 mm at 1 m, 6 mm at 1.5 m; the OSD
objects lie 0.5-1.7 m away), and the 1 cm table margin is about three noise steps at 1 m.
Patches under 150 pixels (5.4 cm^2 at 1 m) are dissolved into their neighbours: OSD
objects are large (boxes, mugs, bowls), and smaller patches were mostly noise on edges. The
touching window is 4 px (8 mm at 1 m, close to ``touch_distance``) instead of 6: the real
crops hold ~5x more pixels than the simulated ones."""

OSD_REFERENCE_DEPTH = 1.0
"""Depth (m) at which :data:`REAL_CONFIG`'s pixel settings are converted to metric ones for
:data:`OSD_CONFIG` (the OSD objects lie 0.5-1.7 m from a Kinect v1 with f = 525 px)."""

_KINECT_PIXEL = OSD_REFERENCE_DEPTH / 525.0  # m across one Kinect v1 pixel at the reference depth

OSD_CONFIG = dataclasses.replace(
    REAL_CONFIG,
    normal_offset=3 * _KINECT_PIXEL,
    window_distance=4 * _KINECT_PIXEL,
    min_patch_area=1e-4,
)
"""The real-frame settings in metric units: the same patches at any image size or distance.

:data:`REAL_CONFIG` with its pixel settings converted at 1 m from a Kinect v1 (f = 525 px):
normals over +-5.7 mm (3 px) and a touching window of 7.6 mm (4 px). The smallest patch is
1 cm^2 (28 px at 1 m, 33 px at the simulated bricks' 0.92 m, 142 px at 0.44 m) instead of
150 px (5.4 cm^2 at 1 m), chosen on the OSD learn scenes and on 30 simulated ``BrickPile-v0``
scenes (reset seeds from SHA-256 of ``"osd-config/tune/<i>"``): with 150 px a simulated brick
got 0.59 patches and 30% of the bricks none at all; with 1 cm^2, 2.16 patches and 1.1% (0.85
cm^2: 2.37, but 6.0 patches per object on OSD learn, median over scenes, against 5.5).
Everything else, geometry only (no colour limit), is :data:`REAL_CONFIG`'s. Use it with the
real pair model (``load_default_model("real")``), which was trained on :data:`REAL_CONFIG`'s
patches."""

DOMAIN_CONFIGS: dict[str, SegmentConfig] = {"sim": DEFAULT_CONFIG, "real": REAL_CONFIG}
"""Settings per kind of input: ``"sim"`` (``BrickPile-v0``, the default) and ``"real"``."""


def config_for(domain: str) -> SegmentConfig:
    """The settings of a domain of :data:`DOMAIN_CONFIGS`.

    Raises:
        ValueError: For an unknown domain.
    """
    if domain not in DOMAIN_CONFIGS:
        raise ValueError(f"unknown domain {domain!r}; known: {', '.join(DOMAIN_CONFIGS)}")
    return DOMAIN_CONFIGS[domain]
