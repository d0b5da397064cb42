"""The depth sensors of BrickPile-v0: a Kinect v1 model fitted to real frames, and exact depth.

``sensor="kinect"`` (:class:`KinectSensor`) works, as the Kinect does, in disparity: the
clean depth of the render becomes disparity, is smoothed over the correlation window (which
is what blends the seam between two touching bricks of different heights into a ramp instead
of leaving a hole), loses pixels where the window straddles a large jump or the projector's
light is blocked, gets spatially correlated noise and is quantised to the sensor's disparity
step. Every parameter was fitted by ``python -m envs.sensor_stats`` against the 85 labelled
Kinect v1 frames of the Object Segmentation Database (OSD; Richtsfeld et al., IROS 2012),
measuring real and simulated frames with the same code (``BENCHMARKS.md``):

* the depth step between neighbouring values is 0.00289 z^2 m at every range (real frames:
  unique depth values, 0.6-1.6 m), i.e. 346 disparity steps per metre of 1/z;
* the table-plane noise (residual of local plane fits on 16 x 16 px blocks) is ~0.08 px of
  disparity at every range (0.91 mm at 0.6-0.8 m, 2.1 mm at 1.0-1.2 m, 3.9 mm at 1.4-1.6 m),
  with neighbouring residuals correlated (lag-1 correlation 0.65);
* at a label boundary with a depth step of 10-30 mm a real frame has an invalid gap only 7-9%
  of the time (the previous model, ``sensor="nguyen"``, left one at 66-100% of them), rising
  to ~40% at 50-100 mm and ~60% beyond 10 cm (where the projector's shadow adds most); across
  15-60 mm steps ~1.7 px lie at intermediate depth (the smoothing ramp).

``sensor="nguyen"`` keeps the previous model (``envs.camera.KinectNoise``: Nguyen et al.'s
axial noise, independent per pixel, invalid at every second difference over 8 mm) for
reproducing earlier results; ``sensor="ideal"`` is the exact depth of the render.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from envs._kernels import (
    _gaussian_blur,
    _keep_runs,
    _kinect_disparity,
    _kinect_finish,
    _kinect_smooth,
)
from envs.camera import KinectNoise, noisy_depth, noisy_rgb, projector_shadow

SensorName = Literal["kinect", "nguyen", "ideal"]
SENSORS: tuple[str, ...] = ("kinect", "nguyen", "ideal")


@dataclass(frozen=True)
class KinectSensor:
    """The fitted Kinect v1 depth model (parameters from ``python -m envs.sensor_stats``).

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
        rgb_sigma: Colour noise, grey levels (as the previous model).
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
        return noisy_rgb(rgb, KinectNoise(rgb_sigma=self.rgb_sigma), rng)


@dataclass(frozen=True)
class NguyenSensor:
    """The previous model (``envs.camera.KinectNoise``), kept as ``sensor="nguyen"``."""

    noise: KinectNoise = KinectNoise()

    def depth(
        self,
        depth: np.ndarray,
        fx: float,
        depth_range: tuple[float, float],
        rng: np.random.Generator,
    ) -> np.ndarray:
        """The model's depth (float32, metres, 0 invalid) of a clean clipped depth image."""
        return noisy_depth(depth, fx, depth_range, self.noise, rng)

    def rgb(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The colour image with the model's noise."""
        return noisy_rgb(rgb, self.noise, rng)


Sensor = KinectSensor | NguyenSensor


def make_sensor(name: str) -> Sensor | None:
    """The sensor model called ``name`` (None for ``"ideal"``: exact depth, clean colour)."""
    if name == "kinect":
        return KinectSensor()
    if name == "nguyen":
        return NguyenSensor()
    if name == "ideal":
        return None
    raise ValueError(f"sensor={name!r} is not one of {SENSORS}")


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
