"""Analytic RGB-D frames for the perception tests: axis-aligned boxes seen straight down.

The camera looks straight down (-z) from height ``CAM_H`` over the table origin, so depth is
``CAM_H - z_top`` on a box top and ``CAM_H`` on the table, exactly.
"""

from __future__ import annotations

import numpy as np

CAM_H = 0.7
W, H = 160, 120
F = 200.0


def down_camera(width: int = W, height: int = H) -> dict:
    k = np.array([[F, 0, (width - 1) / 2], [0, F, (height - 1) / 2], [0, 0, 1.0]])
    t = np.eye(4)
    # OpenCV axes: x right = +x world, y down = -y world, z forward = -z world.
    t[:3, :3] = np.diag([1.0, -1.0, -1.0])
    t[:3, 3] = [0, 0, CAM_H]
    return {
        "intrinsics": k,
        "cam_to_world": t,
        "width": width,
        "height": height,
        "depth_range": (0.2, 3.0),
    }


def box_frame(boxes, width: int = W, height: int = H):
    """boxes: list of (x0, x1, y0, y1, z_top, (r, g, b) uint8). Later boxes win on overlap.

    Returns (rgb, depth, truth) where truth[v, u] is the index of the visible box or -1.
    """
    cam = down_camera(width, height)
    k = cam["intrinsics"]
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    depth = np.full((height, width), CAM_H, dtype=np.float32)
    rgb = np.full((height, width, 3), 120, dtype=np.uint8)
    truth = np.full((height, width), -1, dtype=np.int32)
    for idx, (x0, x1, y0, y1, z, colour) in enumerate(boxes):
        d = CAM_H - z
        x = (u - k[0, 2]) / k[0, 0] * d
        y = -(v - k[1, 2]) / k[1, 1] * d
        inside = (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
        depth[inside] = d
        rgb[inside] = colour
        truth[inside] = idx
    return rgb, depth, truth, cam
