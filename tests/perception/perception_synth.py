"""Synthetic RGB-D piles for the perception tests: a tiny MjSpec scene, not an environment.

Boxes of a few colours are dropped on a table (top face z = 0), the physics settles, and a
Kinect-like camera renders RGB, depth and per-box segmentation. Depth gets the axial noise of
Nguyen et al. (sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 m), 1/8-px disparity quantisation, and is
invalidated at depth edges.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

WIDTH, HEIGHT = 640, 480
FOVY = 49.1
COLOURS = [(0.85, 0.1, 0.1), (0.1, 0.65, 0.15), (0.1, 0.25, 0.85), (0.95, 0.8, 0.1)]
SIZES = [(0.0318, 0.0318, 0.0192), (0.0636, 0.0318, 0.0192)]


def look_at(pos, target):
    """(cam_to_world 4x4 in OpenCV axes, MuJoCo xyaxes) for a camera at pos looking at target."""
    pos, target = np.asarray(pos, float), np.asarray(target, float)
    f = target - pos
    f /= np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = right, -up, f, pos
    return t, np.concatenate([right, up])


def camera_dict(pos=(0.5, 0.0, 0.65), target=(0.0, 0.0, 0.0)):
    t, xyaxes = look_at(pos, target)
    fy = HEIGHT / 2 / np.tan(np.radians(FOVY) / 2)
    k = np.array([[fy, 0, (WIDTH - 1) / 2], [0, fy, (HEIGHT - 1) / 2], [0, 0, 1.0]])
    return {
        "intrinsics": k,
        "cam_to_world": t,
        "width": WIDTH,
        "height": HEIGHT,
        "depth_range": (0.3, 3.0),
    }, xyaxes


def render_pile(seed: int, n_boxes: int = 10, noise: bool = True, sizes=SIZES):
    """Returns (rgb, depth, seg, camera) of a settled random pile."""
    rng = np.random.default_rng(seed)
    camera, xyaxes = camera_dict()
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.visual.global_.offwidth = WIDTH
    spec.visual.global_.offheight = HEIGHT
    wb = spec.worldbody
    wb.add_light(pos=[0.3, 0.2, 1.5], dir=[-0.2, -0.1, -1], castshadow=False)
    wb.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.4, 0.4, 0.02],
        pos=[0, 0, -0.02],
        rgba=[0.55, 0.5, 0.45, 1],
    )
    for i in range(n_boxes):
        sx, sy, sz = sizes[rng.integers(len(sizes))]
        body = wb.add_body(
            pos=[rng.uniform(-0.06, 0.06), rng.uniform(-0.06, 0.06), 0.03 + 0.03 * i],
            quat=rng.normal(size=4) / 1.0,
            name=f"box{i}",
        )
        body.add_freejoint()
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[sx / 2, sy / 2, sz / 2],
            rgba=[*COLOURS[rng.integers(len(COLOURS))], 1],
            mass=0.02,
        )
    wb.add_camera(name="kinect", pos=camera["cam_to_world"][:3, 3], xyaxes=xyaxes, fovy=FOVY)
    model = spec.compile()
    data = mujoco.MjData(model)
    for b in range(1, model.nbody):
        adr = model.jnt_qposadr[model.body_jntadr[b]]
        q = data.qpos[adr + 3 : adr + 7]
        q /= np.linalg.norm(q)
    for _ in range(750):
        mujoco.mj_step(model, data)
    renderer = mujoco.Renderer(model, HEIGHT, WIDTH)
    try:
        renderer.update_scene(data, camera="kinect")
        rgb = renderer.render().copy()
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera="kinect")
        depth = renderer.render().astype(np.float32)
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera="kinect")
        raw = renderer.render()
        renderer.disable_segmentation_rendering()
    finally:
        renderer.close()
    geom = raw[..., 0]
    seg = np.where(geom >= 1, model.geom_bodyid[np.maximum(geom, 0)] - 1, -1).astype(np.int32)
    depth[depth > 3.0] = 0
    if noise:
        sigma = 0.0012 + 0.0019 * (depth - 0.4) ** 2
        noisy = depth + rng.normal(size=depth.shape).astype(np.float32) * sigma
        fb = camera["intrinsics"][0, 0] * 0.075  # 1/8 px disparity steps, 7.5 cm baseline
        with np.errstate(divide="ignore"):
            noisy = fb / (np.round(fb / noisy * 8) / 8)
        d2v = np.zeros_like(depth)
        d2u = np.zeros_like(depth)
        d2v[1:-1] = np.abs(depth[2:] - 2 * depth[1:-1] + depth[:-2])
        d2u[:, 1:-1] = np.abs(depth[:, 2:] - 2 * depth[:, 1:-1] + depth[:, :-2])
        bad = (d2v > 0.008) | (d2u > 0.008) | (depth == 0)
        depth = np.where(bad, 0, noisy).astype(np.float32)
        img = rgb.astype(np.float32) + rng.normal(size=rgb.shape).astype(np.float32) * 3
        rgb = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return rgb, depth, seg, camera


TRAIN_SIZES = [(0.05, 0.025, 0.015), (0.03, 0.03, 0.03)]
_MODEL = {}


def synth_model():
    """A pair model trained (once per session) on 12 rendered piles of non-brick box sizes."""
    if "model" not in _MODEL:
        from experiments.train.pair_model import TrainConfig, fit_pair_model, labelled_pairs

        parts = []
        for seed in range(500, 512):
            rgb, depth, seg, cam = render_pile(seed, n_boxes=12, sizes=TRAIN_SIZES)
            parts.append(labelled_pairs(rgb, depth, seg, cam, min_share=0.8))
        _MODEL["model"] = fit_pair_model(parts, TrainConfig(val_fraction=0.25))
    return _MODEL["model"]
