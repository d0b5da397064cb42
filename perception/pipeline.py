"""The public entry point: RGB-D frame -> :class:`SegmentGraph`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from perception.cloud import Cloud, build_cloud
from perception.config import DEFAULT_CONFIG, SegmentConfig, config_for
from perception.features import PairFeatures, pair_features
from perception.graph import SegmentGraph
from perception.model import PairModel, load_default_model
from perception.patches import Patches, grow_patches

if TYPE_CHECKING:  # the camera dict's type; envs is not imported at run time
    from brickpile.interface import CameraInfo


@dataclass(frozen=True)
class Frame:
    """The intermediate results of one frame (for training, diagnostics and benchmarks).

    Attributes:
        shape: (H, W) of the full image.
        cloud: The cropped cloud, ``None`` when nothing is above the table.
        patches: Its patches (``None`` with the cloud).
        features: Touching pairs, groups and pair features (``None`` with the cloud).
    """

    shape: tuple[int, int]
    cloud: Cloud | None
    patches: Patches | None
    features: PairFeatures | None

    def segment_map(self) -> np.ndarray:
        """(H, W) int32 full-image patch labels, -1 where none."""
        out = np.full(self.shape, -1, dtype=np.int32)
        if self.cloud is not None:
            v0, v1, u0, u1 = self.cloud.box
            out[v0:v1, u0:u1] = self.patches.labels
        return out


def analyse(
    rgb: np.ndarray,
    depth: np.ndarray,
    camera: CameraInfo,
    config: SegmentConfig = DEFAULT_CONFIG,
) -> Frame:
    """Runs the cloud, patch and feature stages (everything but the classifier).

    Raises:
        ValueError: On malformed input (see :func:`segment`).
    """
    shape = tuple(np.shape(depth)[:2])
    cloud = build_cloud(rgb, depth, camera, config)
    if cloud is None:
        return Frame(shape, None, None, None)
    patches = grow_patches(cloud, config)
    return Frame(shape, cloud, patches, pair_features(cloud, patches, config))


def pair_probabilities(
    frame: Frame, model: PairModel, config: SegmentConfig = DEFAULT_CONFIG
) -> np.ndarray:
    """(n, n) P(c_ij = 1): the classifiers on touching and same-group pairs, the floor elsewhere.

    Values are clipped to ``[prob_floor, 1 - prob_floor]``; the diagonal is 1.
    """
    n = 0 if frame.patches is None else frame.patches.n
    prob = np.full((n, n), config.prob_floor)
    if n:
        f = frame.features
        for pairs, feats, clf in (
            (f.edges, f.neighbour, model.neighbour),
            (f.others, f.non_neighbour, model.non_neighbour),
        ):
            if len(pairs):
                p = np.clip(clf.predict_proba(feats), config.prob_floor, 1 - config.prob_floor)
                prob[pairs[:, 0], pairs[:, 1]] = p
                prob[pairs[:, 1], pairs[:, 0]] = p
    np.fill_diagonal(prob, 1.0)
    return prob


def _segment_points(frame: Frame) -> tuple[np.ndarray, ...]:
    patches, cloud = frame.patches, frame.cloud
    lab = patches.labels.ravel()
    idx = np.flatnonzero(lab >= 0)
    idx = idx[np.argsort(lab[idx], kind="stable")]
    pts = cloud.points.reshape(-1, 3)[idx]
    return tuple(np.split(pts, np.cumsum(patches.counts)[:-1]))


def segment(
    rgb: np.ndarray,
    depth: np.ndarray,
    camera: CameraInfo,
    model: PairModel | None = None,
    config: SegmentConfig | None = None,
    *,
    domain: str = "sim",
) -> SegmentGraph:
    """Over-segments an RGB-D frame into surface patches and scores every patch pair.

    Args:
        rgb: (H, W, 3) uint8 colour image registered to the depth image.
        depth: (H, W) float32/float64 depth in metres along the optical axis; 0 = invalid.
        camera: Camera dict (``ARCHITECTURE.md``) with at least ``intrinsics`` and
            ``cam_to_world``; ``width``/``height``/``depth_range`` are checked when present.
        model: Pair classifiers; ``None`` loads the shipped model of ``domain``.
        config: Pipeline thresholds; ``None`` takes those of ``domain``.
        domain: ``"sim"`` (``BrickPile-v0`` frames) or ``"real"`` (real Kinect frames, e.g.
            with a camera dict from :func:`perception.camera_from_table`); selects the
            default ``config`` (:data:`perception.config.DOMAIN_CONFIGS`) and ``model``.

    Returns:
        The segment graph; ``n_segments == 0`` when nothing stands on the table.

    Raises:
        ValueError: On wrong shapes or dtypes, NaN or negative depth, depth invalid
            everywhere, a malformed camera dict, or a camera/image size mismatch.
    """
    config = config_for(domain) if config is None else config
    frame = analyse(rgb, depth, camera, config)
    if frame.cloud is None or frame.patches.n == 0:
        return SegmentGraph.empty(*frame.shape)
    if model is None:
        model = load_default_model(domain)
    p, f = frame.patches, frame.features
    return SegmentGraph(
        n_segments=p.n,
        segment_map=frame.segment_map(),
        points=_segment_points(frame),
        colors=p.colors.copy(),
        normals=p.normals.copy(),
        centroids=p.centroids.copy(),
        edges=f.edges,
        prob=pair_probabilities(frame, model, config),
        groups=f.groups,
    )
