"""The Object Segmentation Database (OSD) of Richtsfeld et al. (IROS 2012): real labelled frames.

Each scene ``NAME`` is three 640x480 PNG files: ``NAME_rgb.png`` (8-bit colour),
``NAME_depth.png`` (uint16 millimetres, 0 = no reading) and ``NAME_labels.png`` (uint16: 0
where depth is missing, 1 the table and background, an object's parts share the tens digit,
object id = label // 10 for labels >= 20). Recorded with a Kinect v1 at its default intrinsics
(:data:`perception.realdata.KINECT_INTRINSICS`).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from perception.realdata import KINECT_INTRINSICS, camera_from_table, load_rgbd

if TYPE_CHECKING:
    from brickpile.interface import CameraInfo

OSD_ENV = "BRICKPILE_OSD"
"""Environment variable naming the OSD root (folders ``learn/`` and ``test/``)."""

FIRST_OBJECT_LABEL = 20
"""Labels below 20 are no object (0 no depth, 1 table and background)."""


@dataclass(frozen=True)
class OsdScene:
    """One labelled frame.

    Attributes:
        name: Scene name, e.g. ``"test16"``.
        rgb: (H, W, 3) uint8 RGB.
        depth: (H, W) float32 metres, 0 = no reading.
        truth: (H, W) int32 object index (0-based, label // 10 - 2), -1 for no object.
        camera: Camera dict from :func:`perception.camera_from_table`.
    """

    name: str
    rgb: np.ndarray
    depth: np.ndarray
    truth: np.ndarray
    camera: CameraInfo


def object_truth(labels: np.ndarray) -> np.ndarray:
    """(H, W) int32 object index from an OSD label image (-1 for table, background, no depth)."""
    lab = np.asarray(labels).astype(np.int64)
    return np.where(lab >= FIRST_OBJECT_LABEL, lab // 10 - FIRST_OBJECT_LABEL // 10, -1).astype(
        np.int32
    )


def load_scene(folder: str | Path, name: str) -> OsdScene:
    """Loads scene ``name`` from ``folder`` (which holds its three PNG files).

    Raises:
        ValueError: If a file is missing or malformed.
    """
    folder = Path(folder)
    rgb, depth = load_rgbd(folder / f"{name}_rgb.png", folder / f"{name}_depth.png")
    labels = cv2.imread(str(folder / f"{name}_labels.png"), cv2.IMREAD_UNCHANGED)
    if labels is None or labels.shape != depth.shape:
        raise ValueError(f"{folder / (name + '_labels.png')} is missing or of the wrong size")
    return OsdScene(
        name, rgb, depth, object_truth(labels), camera_from_table(depth, KINECT_INTRINSICS)
    )


def scene_names(folder: str | Path) -> list[str]:
    """Names of the scenes in ``folder``, in numeric order (``test2`` before ``test10``)."""
    names = [p.name[: -len("_rgb.png")] for p in Path(folder).glob("*_rgb.png")]

    def key(name: str) -> tuple[str, int]:
        m = re.fullmatch(r"(\D*)(\d+)", name)
        return (m.group(1), int(m.group(2))) if m else (name, -1)

    return sorted(names, key=key)


def default_osd_root() -> Path:
    """The OSD root: ``$BRICKPILE_OSD`` when set, else ``shared/data/osd`` beside the repository
    (the layout of CI, which clones the repository next to a copy of ``shared/``)."""
    if os.environ.get(OSD_ENV):
        return Path(os.environ[OSD_ENV])
    return Path(__file__).resolve().parents[3] / "shared" / "data" / "osd"
