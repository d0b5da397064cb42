"""Offscreen rendering: the Kinect-like sensor (RGB, depth, ground-truth labels) and scene views.

The sensor owns one OpenGL context per image size (:class:`SensorView`) and captures a frame in
two passes: a lit colour pass without shadows (640x480 RGB of the Jaco and 20 bricks took ~75 ms
with shadows and ~14 ms without on two cores, measured with MuJoCo's EGL renderer before the
project started), and one segmentation pass whose colour buffer gives the
labels and whose depth buffer gives the depth (flat colours, so depth is exact), decoded by
numba kernels. Scene views for videos use one ``mujoco.Renderer`` per size, with shadows.
Everything is closed in :meth:`Renderers.close`.

Fork safety: once a process has an OpenGL context, a child it forks cannot render (Mesa's
llvmpipe rasteriser threads do not survive ``fork``; the child blocks forever in its first
render). So the first context a process creates makes ``forkserver`` the process's default
multiprocessing start method, if nothing has fixed one yet (Python 3.14's default on Linux):
``gymnasium.make_vec(..., vectorization_mode="async")`` and ``multiprocessing.Pool`` then start
clean workers. Where "fork" was already fixed, a forked child that tries to render raises a
``RuntimeError`` saying so instead of hanging.
"""

from __future__ import annotations

import multiprocessing
import os
from dataclasses import dataclass

import mujoco
import numpy as np

from envs._kernels import _decode_ids
from envs.camera import camera_dict, clip_depth, depth_from_zbuffer
from envs.scene import BOX_GROUP, CameraSpec, Scene
from envs.sensor import Sensor

# Most geoms a scene can hold (BrickPile has ~60).
_MAX_GEOM = 2000
# Start method made the default once this process renders (see the module docstring).
SAFE_START_METHOD = "forkserver"
# Process id of the process whose OpenGL contexts exist, None before the first one.
_GL_PID: int | None = None


def prepare_gl() -> None:
    """Call before creating an OpenGL context: keeps later worker processes able to render.

    Raises:
        RuntimeError: In a process forked from one that had rendered already (rendering here
            would block forever).
    """
    global _GL_PID
    pid = os.getpid()
    if _GL_PID == pid:
        return
    if _GL_PID is not None:
        raise RuntimeError(
            "this process was forked from one that had rendered BrickPile already; OpenGL "
            "cannot render after fork (it would block forever). Start workers with the "
            f"'spawn' or '{SAFE_START_METHOD}' multiprocessing context, e.g. "
            "gymnasium.make_vec(..., vectorization_mode='async', "
            "vector_kwargs={'context': 'spawn'})"
        )
    if multiprocessing.get_start_method(allow_none=True) is None:
        multiprocessing.set_start_method(SAFE_START_METHOD)
    _GL_PID = pid


class SensorView:
    """An offscreen OpenGL context rendering one fixed camera at one size.

    Args:
        scene: The compiled scene.
        camera: Name of the MuJoCo camera.
        height, width: Image size in pixels.
    """

    def __init__(self, scene: Scene, camera: str, height: int, width: int) -> None:
        model = scene.model
        _ensure_offscreen(model, height, width)
        prepare_gl()
        self._model = model
        self._labels_of_geom = scene.geom_to_object
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scn = mujoco.MjvScene(model, maxgeom=_MAX_GEOM)
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self._cam.fixedcamid < 0:
            raise ValueError(f"camera {camera!r} is not in the model")
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._ids = np.empty((height, width, 3), np.uint8)
        self._zbuf = np.empty((height, width), np.float32)
        extent = model.stat.extent
        self._znear = float(model.vis.map.znear * extent)
        self._zfar = float(model.vis.map.zfar * extent)

    def capture(
        self, data: mujoco.MjData, option: mujoco.MjvOption, shadows: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8, metric depth (H, W) float32 (unclipped), labels (H, W) int32."""
        model, scn, flags = self._model, self._scn, self._scn.flags
        self._gl.make_current()
        mujoco.mjv_updateScene(
            model, data, option, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, scn
        )
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        mujoco.mjr_render(self._rect, scn, self._con)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        mujoco.mjr_render(self._rect, scn, self._con)
        mujoco.mjr_readPixels(self._ids, self._zbuf, self._rect, self._con)
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = False
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False
        lookup = np.full(scn.ngeom + 1, -1, dtype=np.int32)
        for k in range(scn.ngeom):
            geom = scn.geoms[k]
            if geom.segid >= 0 and geom.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[geom.segid + 1] = self._labels_of_geom[geom.objid]
        labels = _decode_ids(self._ids, lookup)
        depth = depth_from_zbuffer(self._zbuf, self._znear, self._zfar)
        return np.flipud(self._rgb).copy(), depth, labels

    def close(self) -> None:
        """Free the OpenGL resources."""
        if self._gl is not None:
            self._gl.make_current()
            self._con.free()
            self._gl.free()
            self._gl = None


def _ensure_offscreen(model: mujoco.MjModel, height: int, width: int) -> None:
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)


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
        self._sensors: dict[tuple[str, int, int], SensorView] = {}
        self._option = mujoco.MjvOption()
        # Hide sites and the drop box's walls from every camera.
        self._option.sitegroup[:] = 0
        self._option.geomgroup[BOX_GROUP] = 0

    def _get(self, height: int, width: int) -> mujoco.Renderer:
        key = (int(height), int(width))
        if key not in self._by_size:
            _ensure_offscreen(self._scene.model, height, width)
            prepare_gl()
            self._by_size[key] = mujoco.Renderer(self._scene.model, height=height, width=width)
        return self._by_size[key]

    def sensor(
        self,
        data: mujoco.MjData,
        cam: CameraSpec,
        size: tuple[int, int],
        noise: Sensor | None,
        rng: np.random.Generator | None,
        shadows: bool = False,
    ) -> SensorFrame:
        """Capture RGB, depth and labels from the sensor camera.

        Args:
            data: Current state (``mj_forward`` must have run).
            cam: The sensor camera's spec (its ``name`` is the MuJoCo camera).
            size: (height, width) in pixels.
            noise: Sensor model (``envs.sensor``), or None for exact depth and clean colour.
            rng: Source of noise (required when ``noise`` is given).
            shadows: Render shadows (off for the sensor: ~5x cheaper, see the module docstring).
        """
        height, width = size
        key = (cam.name, int(height), int(width))
        if key not in self._sensors:
            self._sensors[key] = SensorView(self._scene, cam.name, height, width)
        rgb, raw, labels = self._sensors[key].capture(data, self._option, shadows)
        depth = clip_depth(raw, cam.depth_range)
        if noise is not None:
            if rng is None:
                raise ValueError("rng is required when noise is given")
            fx = camera_dict(cam, width, height)["intrinsics"][0, 0]
            depth = noise.depth(depth, fx, cam.depth_range, rng)
            rgb = noise.rgb(rgb, rng)
        return SensorFrame(rgb=rgb, depth=depth, segmentation=labels)

    def view(
        self,
        data: mujoco.MjData,
        cam: CameraSpec,
        size: tuple[int, int],
        depth: bool = False,
        shadows: bool = True,
    ) -> np.ndarray:
        """Render a scene view: (H, W, 3) uint8, or (H, W) float32 depth.

        Shadows cost most of a frame (a 2048 px shadow map: ~100 ms against ~13 ms without at
        60 x 80 px on two loaded cores); ``shadows=False`` is for long frame sequences.
        """
        renderer = self._get(*size)
        renderer.update_scene(data, camera=cam.name, scene_option=self._option)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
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
        for sensor in self._sensors.values():
            sensor.close()
        self._sensors.clear()
