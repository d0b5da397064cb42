"""Offscreen rendering: the Kinect-like sensor (RGB, depth, ground-truth labels) and scene views.

One ``mujoco.Renderer`` per image size is shared by every camera of that size and closed in
:meth:`Renderers.close`. The sensor camera renders without shadows (FACTS.md: 640x480 RGB takes
~75 ms with shadows and ~14 ms without on two cores); scene views for videos keep them.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from envs.camera import KinectNoise, camera_dict, clip_depth, noisy_depth, noisy_rgb
from envs.scene import BOX_GROUP, CameraSpec, Scene


@dataclass(frozen=True)
class SensorFrame:
    """One sensor capture.

    Attributes:
        rgb: (H, W, 3) uint8 colour image.
        depth: (H, W) float32 depth (camera-frame z, metres; 0 = invalid).
        segmentation: (H, W) int32 object slot per pixel, -1 elsewhere (clean render).
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray


class Renderers:
    """Renderers of one scene, keyed by image size.

    Args:
        scene: The compiled scene.
    """

    def __init__(self, scene: Scene) -> None:
        self._scene = scene
        self._by_size: dict[tuple[int, int], mujoco.Renderer] = {}
        self._option = mujoco.MjvOption()
        # Hide sites and the drop box's walls from every camera.
        self._option.sitegroup[:] = 0
        self._option.geomgroup[BOX_GROUP] = 0

    def _get(self, height: int, width: int) -> mujoco.Renderer:
        key = (int(height), int(width))
        if key not in self._by_size:
            model = self._scene.model
            if model.vis.global_.offwidth < width or model.vis.global_.offheight < height:
                model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
                model.vis.global_.offheight = max(model.vis.global_.offheight, height)
            self._by_size[key] = mujoco.Renderer(model, height=height, width=width)
        return self._by_size[key]

    def sensor(
        self,
        data: mujoco.MjData,
        cam: CameraSpec,
        size: tuple[int, int],
        noise: KinectNoise | None,
        rng: np.random.Generator | None,
        shadows: bool = False,
    ) -> SensorFrame:
        """Capture RGB, depth and labels from the sensor camera.

        Args:
            data: Current state (``mj_forward`` must have run).
            cam: The sensor camera's spec (its ``name`` is the MuJoCo camera).
            size: (height, width) in pixels.
            noise: Noise model, or None for clean images.
            rng: Source of noise (required when ``noise`` is given).
            shadows: Render shadows (off for the sensor: ~5x cheaper, FACTS.md).
        """
        height, width = size
        renderer = self._get(height, width)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        renderer.update_scene(data, camera=cam.name, scene_option=self._option)
        rgb = renderer.render().copy()
        renderer.enable_depth_rendering()
        raw = renderer.render()
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        seg = renderer.render()
        renderer.disable_segmentation_rendering()
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = True
        depth = clip_depth(raw, cam.depth_range)
        labels = self._labels(seg)
        if noise is not None:
            if rng is None:
                raise ValueError("rng is required when noise is given")
            fx = camera_dict(cam, width, height)["intrinsics"][0, 0]
            depth = noisy_depth(depth, fx, cam.depth_range, noise, rng)
            rgb = noisy_rgb(rgb, noise, rng)
        return SensorFrame(rgb=rgb, depth=depth, segmentation=labels)

    def view(
        self, data: mujoco.MjData, cam: CameraSpec, size: tuple[int, int], depth: bool = False
    ) -> np.ndarray:
        """Render a scene view (with shadows): (H, W, 3) uint8, or (H, W) float32 depth."""
        renderer = self._get(*size)
        renderer.update_scene(data, camera=cam.name, scene_option=self._option)
        if not depth:
            return renderer.render().copy()
        renderer.enable_depth_rendering()
        out = renderer.render().astype(np.float32)
        renderer.disable_depth_rendering()
        return out

    def close(self) -> None:
        """Release every renderer (and its OpenGL context)."""
        for renderer in self._by_size.values():
            renderer.close()
        self._by_size.clear()

    def _labels(self, seg: np.ndarray) -> np.ndarray:
        ids, types = seg[..., 0], seg[..., 1]
        is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        lookup = self._scene.geom_to_object
        labels = np.full(ids.shape, -1, dtype=np.int32)
        labels[is_geom] = lookup[ids[is_geom]]
        return labels
