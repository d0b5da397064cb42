"""The depth sensors of BrickPile-v0 as plug-ins: a Kinect v1 model fitted to real frames, the
Nguyen et al. axial-noise model, and exact depth.

A sensor is any object with the :class:`Sensor` methods ``depth`` and ``rgb`` (what it makes of
the clean render). ``BrickPileEnv(sensor=...)`` takes a registered name or an instance; adding a
sensor is one class and one :func:`register_sensor` call::

    @dataclass(frozen=True)
    class Blurred:
        sigma_px: float = 1.0
        def depth(self, depth, fx, depth_range, rng):
            return ndimage.gaussian_filter(depth, self.sigma_px)
        def rgb(self, rgb, rng):
            return rgb

    register_sensor("blurred", Blurred)
    env = BrickPileEnv(sensor="blurred")   # or BrickPileEnv(sensor=Blurred(2.0))

``sensor="kinect"`` (:class:`KinectSensor`) works, as the Kinect does, in disparity: the
clean depth of the render becomes disparity, is smoothed over the correlation window (which
is what blends the seam between two touching bricks of different heights into a ramp instead
of leaving a hole), loses pixels where the window straddles a large jump or the projector's
light is blocked, gets spatially correlated noise and is quantised to the sensor's disparity
step. Every parameter was fitted by ``python -m experiments.train.sensor_stats`` against the 85
labelled Kinect v1 frames of the Object Segmentation Database (OSD; Richtsfeld et al., IROS
2012), measuring real and simulated frames with the same code (``BENCHMARKS.md``):

* the depth step between neighbouring values is 0.00289 z^2 m at every range (real frames:
  unique depth values, 0.6-1.6 m), i.e. 346 disparity steps per metre of 1/z;
* the table-plane noise (residual of local plane fits on 16 x 16 px blocks) is ~0.08 px of
  disparity at every range (0.91 mm at 0.6-0.8 m, 2.1 mm at 1.0-1.2 m, 3.9 mm at 1.4-1.6 m),
  with neighbouring residuals correlated (lag-1 correlation 0.65);
* at a label boundary with a depth step of 10-30 mm a real frame has an invalid gap only 7-9%
  of the time (the Nguyen model, ``sensor="nguyen"``, left one at 66-100% of them), rising
  to ~40% at 50-100 mm and ~60% beyond 10 cm (where the projector's shadow adds most); across
  15-60 mm steps ~1.7 px lie at intermediate depth (the smoothing ramp).

``sensor="nguyen"`` (:class:`NguyenSensor`) is the axial noise model of Nguyen, Izadi and
Lovell, "Modeling Kinect Sensor Noise for Improved 3D Reconstruction and Tracking" (3DIMPVT
2012), sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 m, independent per pixel, with disparity
quantised to 1/8 px and invalid pixels at every second difference of depth over 8 mm and in
the projector's shadow (the project's default before the fitted model; kept to reproduce
those results). ``sensor="ideal"`` (:class:`IdealSensor`) is the exact depth and colour of the
render.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from brickpile.plugins import PluginRegistry
from envs._kernels import (
    _gaussian_blur,
    _keep_runs,
    _kinect_disparity,
    _kinect_finish,
    _kinect_smooth,
    _noisy_depth,
)
from envs.camera import NORMAL_TABLE, noisy_rgb, projector_shadow

SensorName = Literal["kinect", "nguyen", "ideal"]
"""The registered sensors' names (others can be registered: :func:`register_sensor`)."""


@runtime_checkable
class Sensor(Protocol):
    """What a sensor model makes of a clean render (``BrickPileEnv(sensor=...)``).

    Both methods get the same ``rng`` (the env's, depth first, then colour), so a sensor that
    draws from it is deterministic given the env's seed. A sensor should be a frozen
    dataclass (or define ``==``): the env's ``config`` then records a registered sensor with
    default parameters by its name.
    """

    def depth(
        self,
        depth: np.ndarray,
        fx: float,
        depth_range: tuple[float, float],
        rng: np.random.Generator,
    ) -> np.ndarray:
        """(H, W) float32 depth (camera-frame z, metres, 0 invalid) of the clean, clipped
        ``depth`` (0 where nothing is in range) seen with focal length ``fx`` pixels."""
        ...

    def rgb(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(H, W, 3) uint8 colour image of the clean one."""
        ...


@dataclass(frozen=True)
class KinectSensor:
    """The fitted Kinect v1 depth model (parameters: ``python -m experiments.train.sensor_stats``).

    Attributes:
        steps_per_metre: Disparity steps per unit of 1/z (1/m): the real frames' depth step
            0.00289 z^2 m gives 1 / 0.00289 = 346.
        noise_steps: Standard deviation of the disparity noise before quantisation, in steps
            (fitted to the real table-plane residuals).
        noise_corr_px: Gaussian correlation length of the noise, pixels (fitted to the real
            residuals' lag-1 correlation).
        smooth_px: Gaussian smoothing of disparity within continuous surfaces, pixels (the
            correlation window; fitted to the ramps across real 15-60 mm steps).
        jump_steps: Disparity range over a 3 x 3 window above which a pixel is at a jump and
            is not smoothed across (12 steps: 35 mm at 1 m; brick-height steps are smoothed).
        invalid_max: Largest probability that a pixel is invalid because its window straddles
            a step.
        invalid_scale_steps: Step size over which that probability rises:
            ``invalid_max * (1 - exp(-range / invalid_scale_steps))`` for the 3 x 3 range.
        invalid_min_steps: Ranges up to this never invalidate a pixel (a surface's own slope;
            real frames have no gaps at steps under 5 mm, and no salt on flat tables).
        baseline: Projector-camera baseline for the projector's shadow, m (Kinect: 7.5 cm).
        shadow_min_px: Shadows narrower than this along a row are filled in (the correlation
            window bridges them).
        rgb_sigma: Colour noise, grey levels (as the Nguyen model's).
    """

    steps_per_metre: float = 346.1
    noise_steps: float = 0.58
    noise_corr_px: float = 1.3
    smooth_px: float = 0.8
    jump_steps: float = 12.0
    invalid_max: float = 0.35
    invalid_scale_steps: float = 60.0
    invalid_min_steps: float = 2.0
    baseline: float = 0.075
    shadow_min_px: int = 2
    rgb_sigma: float = 3.0

    def depth(
        self,
        depth: np.ndarray,
        fx: float,
        depth_range: tuple[float, float],
        rng: np.random.Generator,
    ) -> np.ndarray:
        """The sensor's depth (float32, metres, 0 invalid) of a clean clipped depth image."""
        return kinect_depth(depth, fx, depth_range, self, rng)

    def rgb(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The colour image with the sensor's noise."""
        return noisy_rgb(rgb, self.rgb_sigma, rng)


@dataclass(frozen=True)
class NguyenSensor:
    """The axial noise model of Nguyen, Izadi and Lovell (3DIMPVT 2012), ``sensor="nguyen"``.

    Attributes:
        sigma_const: Constant term of the axial noise sigma, metres (Nguyen et al.: 0.0012).
        sigma_quad: Quadratic coefficient of the axial noise sigma, metres per metre^2 (0.0019).
        sigma_z0: Depth at which the quadratic term vanishes, metres (0.4).
        baseline: Projector-camera baseline, metres (Kinect: 7.5 cm).
        subpixel: Disparity quantisation step, pixels (Kinect: 1/8).
        edge_threshold: Second difference of depth above which a pixel is invalid, metres.
        shadow: Whether pixels in the projector's shadow are invalid.
        rgb_sigma: Standard deviation of the colour noise, grey levels.
    """

    sigma_const: float = 0.0012
    sigma_quad: float = 0.0019
    sigma_z0: float = 0.4
    baseline: float = 0.075
    subpixel: float = 0.125
    edge_threshold: float = 0.008
    shadow: bool = True
    rgb_sigma: float = 3.0

    def depth(
        self,
        depth: np.ndarray,
        fx: float,
        depth_range: tuple[float, float],
        rng: np.random.Generator,
    ) -> np.ndarray:
        """The model's depth (float32, metres, 0 invalid) of a clean clipped depth image."""
        return nguyen_depth(depth, fx, depth_range, self, rng)

    def rgb(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The colour image with the model's noise."""
        return noisy_rgb(rgb, self.rgb_sigma, rng)


@dataclass(frozen=True)
class IdealSensor:
    """Exact depth and clean colour (``sensor="ideal"``): the render as it is."""

    def depth(
        self,
        depth: np.ndarray,
        fx: float,
        depth_range: tuple[float, float],
        rng: np.random.Generator,
    ) -> np.ndarray:
        """The clean depth itself."""
        return depth

    def rgb(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The clean colour image itself."""
        return rgb


SENSORS: PluginRegistry[Sensor] = PluginRegistry(
    "sensor", Sensor, "depth(depth, fx, depth_range, rng) and rgb(rgb, rng)"
)
"""Registered sensors: name -> factory of the default instance (:func:`register_sensor`)."""


def register_sensor(name: str, factory: Callable[[], Sensor]) -> None:
    """Make ``BrickPileEnv(sensor=name)`` use ``factory()`` (this process only).

    Raises:
        ValueError: If the name is empty or taken.
    """
    SENSORS.register(name, factory)


def make_sensor(sensor: str | Sensor) -> Sensor:
    """The sensor called ``sensor``, or ``sensor`` itself if it is one.

    Raises:
        ValueError: For an unknown name or an object without ``depth`` and ``rgb``.
    """
    return SENSORS.make(sensor, "sensor")


def sensor_name(sensor: Sensor) -> str | None:
    """The name under which a sensor equal to ``sensor`` is registered, if any."""
    return SENSORS.name_of(sensor)


def nguyen_depth(
    depth: np.ndarray,
    fx: float,
    depth_range: tuple[float, float],
    params: NguyenSensor,
    rng: np.random.Generator,
) -> np.ndarray:
    """Apply the Nguyen et al. model to a clean, clipped depth image.

    Invalid pixels (discontinuities, projector shadow) are found on the clean image, then axial
    noise is added and disparity quantised; pixels that leave the range become 0.

    Args:
        depth: (H, W) float32 clean depth, 0 where invalid (``envs.camera.clip_depth``).
        fx: Horizontal focal length in pixels.
        depth_range: (near, far) valid range, metres.
        params: Model parameters.
        rng: Source of the noise.

    Returns:
        (H, W) float32 noisy depth, 0 where invalid.
    """
    depth = np.ascontiguousarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth has shape {depth.shape}, expected (H, W)")
    if not np.all(np.isfinite(depth)):
        raise ValueError("depth has non-finite values: clip it with clip_depth first")
    if not fx > 0:
        raise ValueError(f"fx={fx} must be positive")
    if params.shadow:
        shadow = projector_shadow(depth, fx, params.baseline)
    else:
        shadow = np.zeros(depth.shape, dtype=bool)
    draws = rng.integers(0, NORMAL_TABLE.size, size=depth.shape, dtype=np.uint16)
    near, far = depth_range
    return _noisy_depth(
        depth,
        shadow,
        draws,
        NORMAL_TABLE,
        params.edge_threshold,
        params.sigma_const,
        params.sigma_quad,
        params.sigma_z0,
        fx * params.baseline,
        params.subpixel,
        near,
        far,
    )


def axial_sigma(z: np.ndarray, params: NguyenSensor) -> np.ndarray:
    """Standard deviation (metres) of the Nguyen model's axial depth noise at depth ``z``."""
    return params.sigma_const + params.sigma_quad * (np.asarray(z) - params.sigma_z0) ** 2


def kinect_depth(
    depth: np.ndarray,
    fx: float,
    depth_range: tuple[float, float],
    params: KinectSensor,
    rng: np.random.Generator,
) -> np.ndarray:
    """Apply the fitted Kinect model to a clean, clipped depth image.

    Args:
        depth: (H, W) clean depth in metres, 0 where invalid (``envs.camera.clip_depth``).
        fx: Horizontal focal length, pixels (for the projector's shadow).
        depth_range: (near, far) valid range, metres.
        params: Model parameters.
        rng: Source of the noise and of the invalidation at jumps.

    Returns:
        (H, W) float32 depth, metres, 0 where invalid.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth has shape {depth.shape}, expected (H, W)")
    if not np.all(np.isfinite(depth)) or depth.min() < 0:
        raise ValueError("depth must be finite and >= 0: clip it with clip_depth first")
    # Disparity in steps; float32 throughout (steps are ~350, float32 resolves 1e-4 of one).
    # Its range over each 3 x 3 window of valid pixels is large at jumps; smoothing stays
    # within surfaces (valid pixels off jumps: ``source``).
    valid, disp, spread, source, masked = _kinect_disparity(
        depth, params.steps_per_metre, np.float32(params.jump_steps)
    )
    # Normalised Gaussian convolution over the source pixels.
    smooth_weights = _gaussian_weights(params.smooth_px, 3.0)
    weight = _gaussian_blur(source, smooth_weights)
    total = _gaussian_blur(masked, smooth_weights)
    smooth = _kinect_smooth(disp, source, weight, total)
    # Pixels whose window straddles a step fail to match with a probability growing with it
    # (0 for ranges up to invalid_min_steps: only those pixels need the probability).
    at_step = np.flatnonzero(spread > np.float32(params.invalid_min_steps))
    ranges = spread.ravel()[at_step]
    p_invalid = params.invalid_max * -np.expm1(-ranges / np.float32(params.invalid_scale_steps))
    draws = rng.random(depth.shape, dtype=np.float32).ravel()
    drop = np.zeros(depth.size, bool)
    drop[at_step] = draws[at_step] < p_invalid
    drop = drop.reshape(depth.shape)
    if params.baseline > 0:
        shadow = projector_shadow(depth, fx, params.baseline)
        if params.shadow_min_px > 1:
            shadow = _keep_runs(shadow, int(params.shadow_min_px))
        drop |= shadow
    noise = _gaussian_blur(
        rng.standard_normal(depth.shape, dtype=np.float32),
        _gaussian_weights(params.noise_corr_px, 4.0),
    )
    scale = np.float32(params.noise_steps / _filtered_std(params.noise_corr_px))
    near, far = depth_range
    return _kinect_finish(
        smooth,
        noise,
        scale,
        valid,
        drop,
        np.float32(params.steps_per_metre),
        float(near),
        float(far),
    )


def _gaussian_weights(sigma: float, truncate: float) -> np.ndarray:
    """The 1-D Gaussian kernel ``scipy.ndimage.gaussian_filter(..., sigma, truncate=...)``
    correlates with: radius ``int(truncate * sigma + 0.5)``, ``exp(-x^2 / (2 sigma^2))``
    normalised to sum 1, computed as SciPy computes it (float64)."""
    radius = int(truncate * float(sigma) + 0.5)
    x = np.arange(-radius, radius + 1)
    phi = np.exp(-0.5 / (sigma * sigma) * x**2)
    return phi / phi.sum()


def _filtered_std(sigma: float) -> float:
    """Standard deviation of unit white noise after a 2-D Gaussian filter of ``sigma`` px."""
    if sigma <= 0:
        return 1.0
    # Sum of squared weights of the separable kernel, as scipy builds it (truncate 4).
    radius = int(4.0 * sigma + 0.5)
    x = np.arange(-radius, radius + 1)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    k /= k.sum()
    return float(np.sum(k**2))


register_sensor("kinect", KinectSensor)
register_sensor("nguyen", NguyenSensor)
register_sensor("ideal", IdealSensor)
