"""An MP4 of one episode: what the camera saw and chose, beside what the arm did.

    python -m experiments.video --agent best-object --seed 3 --out ep.mp4 [--scene 0]

The episode is the one ``python -m experiments.compare --seed S`` plays for that agent in that
scene (same scene, agent and belief seeds). Every frame holds two panels side by side:

* left, the sensor camera's RGB image with the chosen object hypothesis outlined (its segments'
  boundary), the planned grasp drawn across it (the closing direction, finger to finger), and the
  decision written on it: move, existence probability, grasp success U;
* right, the scene camera's view of the arm (``render_mode="rgb_array"``).

Each decision is shown for ``--hold`` seconds, then the arm's grasp cycle as it happens (a scene
view every ``--speed / --fps`` simulated seconds, rendered from the grasp controller's
per-control-step hook ``env.unwrapped.controller.on_control_step``), then the outcome for
``--hold`` seconds. The file is written with OpenCV's
``cv2.VideoWriter`` (MPEG-4 part 2, ``mp4v``) to a temporary name and renamed when complete.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import gymnasium
import numpy as np

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import Belief, Decision, build_belief, make_agent
from experiments.compare import add_run_options, parse_sampler, run_config
from experiments.episode import crop_box
from experiments.protocol import ENV_ID, RunConfig

if TYPE_CHECKING:
    from envs.camera import CameraInfo

OUTLINE_RGB = (255, 40, 200)
"""Colour of the chosen hypothesis' outline and grasp (magenta: absent from the brick palette)."""

FINGER_MARGIN = 0.01
"""How far beyond the object's spread the drawn fingers sit, metres (the hand opens wider)."""

ZOOM_MARGIN = 48
"""Pixels kept around the first belief's segments in the camera panel (the pile's neighbourhood)."""

FOURCC = "mp4v"
"""OpenCV's MPEG-4 part 2 encoder: built into opencv-python-headless, readable everywhere."""


@dataclass(frozen=True)
class VideoSummary:
    """What :func:`record_episode` wrote.

    Attributes:
        path: The MP4 file.
        frames: Frames written.
        size: (height, width) of a frame in pixels.
        fps: Frames per second.
        outcomes: The outcome of every move (``"stop"`` for an early finish).
        cycle_frames: Frames of each move's grasp cycle (0 for a stop or an unreachable grasp).
    """

    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    outcomes: tuple[str, ...]
    cycle_frames: tuple[int, ...]


def outline(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """A copy of ``rgb`` with the outer boundary of the (H, W) boolean ``mask`` drawn 2 px wide."""
    out = np.ascontiguousarray(rgb, dtype=np.uint8).copy()
    contours, _ = cv2.findContours(
        np.asarray(mask, dtype=np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
    )
    cv2.drawContours(out, contours, -1, OUTLINE_RGB, 2)
    return out


def project(points: np.ndarray, camera: CameraInfo) -> np.ndarray:
    """(n, 2) pixel coordinates (u, v) of (n, 3) table-frame points seen by ``camera``."""
    world_to_cam = np.linalg.inv(np.asarray(camera["cam_to_world"], dtype=np.float64))
    homogeneous = np.c_[points, np.ones(len(points))]
    cam = (world_to_cam @ homogeneous.T)[:3]
    uvw = np.asarray(camera["intrinsics"], dtype=np.float64) @ cam
    return (uvw[:2] / uvw[2]).T


def draw_grasp(image: np.ndarray, action: np.ndarray, spread: float, camera: CameraInfo) -> None:
    """Draw a top-down grasp in place: a line finger to finger along the closing direction."""
    x, y, z, yaw = np.asarray(action, dtype=np.float64)
    half = 0.5 * spread + FINGER_MARGIN
    d = np.array([np.cos(yaw), np.sin(yaw), 0.0]) * half
    centre = np.array([x, y, z])
    a, b, c = np.rint(project(np.stack([centre - d, centre + d, centre]), camera)).astype(int)
    cv2.line(image, tuple(a), tuple(b), OUTLINE_RGB, 2, cv2.LINE_AA)
    for tip in (a, b):
        cv2.circle(image, tuple(tip), 4, OUTLINE_RGB, -1, cv2.LINE_AA)
    cv2.drawMarker(image, tuple(c), OUTLINE_RGB, cv2.MARKER_CROSS, 8, 1)


def caption(image: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """A copy of ``image`` with text lines on a dark band at its top."""
    out = image.copy()
    scale = max(out.shape[0] / 720.0, 0.35)
    step = int(round(26 * scale / 0.75))
    band = step * len(lines) + step // 3
    out[:band] = (0.35 * out[:band]).astype(np.uint8)
    for k, text in enumerate(lines):
        org = (int(8 * scale / 0.75), step * (k + 1))
        cv2.putText(
            out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA
        )
    return out


def zoom_box(segment_map: np.ndarray, margin: int = ZOOM_MARGIN) -> tuple[int, int, int, int]:
    """``(y0, y1, x0, x1)`` around the segments, widened to the image's aspect ratio."""
    h, w = segment_map.shape
    y0, y1, x0, x1 = (int(v) for v in crop_box(segment_map, margin))
    # Grow the short side about the centre until the box has the image's aspect ratio.
    if (x1 - x0) * h < (y1 - y0) * w:
        want = min(w, int(np.ceil((y1 - y0) * w / h)))
        x0 = min(max(0, (x0 + x1 - want) // 2), w - want)
        x1 = x0 + want
    else:
        want = min(h, int(np.ceil((x1 - x0) * h / w)))
        y0 = min(max(0, (y0 + y1 - want) // 2), h - want)
        y1 = y0 + want
    return y0, y1, x0, x1


def side_by_side(left: np.ndarray, right: np.ndarray, height: int) -> np.ndarray:
    """Both panels scaled to ``height`` rows and joined; the width is rounded down to even."""
    panels = []
    for img in (left, right):
        w = max(2, int(round(img.shape[1] * height / img.shape[0])))
        panels.append(cv2.resize(img, (w, height), interpolation=cv2.INTER_AREA))
    frame = np.hstack(panels)
    return np.ascontiguousarray(frame[:, : frame.shape[1] // 2 * 2])


@contextmanager
def mp4_writer(path: Path, fps: float, size: tuple[int, int]) -> Iterator[Callable]:
    """Yields ``write(rgb_frame)``; the file appears at ``path`` only when writing finished.

    Raises:
        ValueError: If OpenCV cannot open an ``mp4v`` writer at ``path``.
    """
    height, width = size
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*FOURCC), fps, (width, height))
    if not writer.isOpened():
        raise ValueError(f"OpenCV cannot write an {FOURCC} video at {tmp}")

    def write(frame: np.ndarray) -> None:
        if frame.shape != (height, width, 3):
            raise ValueError(f"frame of shape {frame.shape}, the video is {(height, width, 3)}")
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))

    try:
        yield write
    except BaseException:
        writer.release()
        tmp.unlink(missing_ok=True)
        raise
    writer.release()
    os.replace(tmp, path)


def decision_panel(
    obs: dict[str, np.ndarray],
    info: dict[str, Any],
    belief: Belief,
    decision: Decision,
    head: str,
    box: tuple[int, int, int, int],
) -> np.ndarray:
    """The camera image with the chosen hypothesis outlined and its grasp, cropped to ``box``."""
    y0, y1, x0, x1 = box
    if decision.stop:
        return caption(np.asarray(obs["rgb"])[y0:y1, x0:x1], [head, f"stop: {decision.reason}"])
    if decision.segments:
        mask = np.isin(belief.graph.segment_map, sorted(decision.segments))
        spread = belief.hypotheses[decision.hypothesis].grasp.spread
    else:  # the oracle's choice is a true object: outline its ground-truth pixels
        truth = belief.truth[decision.hypothesis]
        mask = np.asarray(info["segmentation"]) == truth.object_id
        spread = truth.grasp.spread
    image = outline(obs["rgb"], mask)
    draw_grasp(image, decision.action, spread, info["camera"])
    return caption(
        image[y0:y1, x0:x1],
        [head, f"P(exists) {decision.existence:.2f}  U {decision.success:.2f}"],
    )


def record_episode(
    out: Path,
    agent: str,
    config: RunConfig,
    scene: int = 0,
    *,
    agent_kwargs: dict[str, Any] | None = None,
    fps: float = 15.0,
    hold: float = 1.0,
    height: int = 360,
    speed: float = 2.0,
) -> VideoSummary:
    """Play one episode of ``agent`` and write it to ``out`` as an MP4.

    Args:
        out: The MP4 file to write (its folder is created).
        agent: A registered agent name (``agents.available_agents()``).
        config: The run's settings; its seeds give the scene, the agent and the beliefs.
        scene: Scene index in the run.
        agent_kwargs: Extra ``make_agent`` arguments (e.g. ``path`` of a learned agent).
        fps: Frames per second of the video.
        hold: Seconds each decision and each outcome stays on screen.
        height: Frame height in pixels (panels are scaled to it).
        speed: Simulated seconds of the grasp cycle per second of video (2: twice real time).

    Raises:
        ValueError: For an unknown agent, a bad ``fps``/``hold``/``height``/``speed``, or an
            unwritable ``out``.
    """
    if not (fps > 0 and hold > 0 and speed > 0 and height >= 16):
        raise ValueError(
            f"fps={fps}, hold={hold} and speed={speed} must be > 0, height={height} >= 16"
        )
    n_hold = max(1, int(round(hold * fps)))
    sampler_config = parse_sampler(config.sampler)
    rule = make_agent(
        agent,
        seed=config.agent_seed(scene, agent, agent),
        sampler_config=sampler_config,
        **(agent_kwargs or {}),
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    env = gymnasium.make(ENV_ID, render_mode="rgb_array", **config.env_options())
    outcomes: list[str] = []
    cycle_frames: list[int] = []
    frames = 0

    def belief_at(step: int) -> Belief:
        seed = config.belief_seed(scene, agent, step)
        return build_belief(
            obs, info, sampler_config, seed=seed, prob_temperature=config.temperature
        )

    controller = env.unwrapped.controller
    try:
        obs, info = env.reset(seed=config.scene_seed(scene))
        belief = belief_at(0)
        # The camera panel keeps the first pile's neighbourhood for the whole episode.
        box = zoom_box(belief.graph.segment_map)
        y0, y1, x0, x1 = box
        size = side_by_side(obs["rgb"][y0:y1, x0:x1], env.render(), height).shape[:2]
        with mp4_writer(out, fps, size) as write:

            def show(left: np.ndarray, right: np.ndarray, n: int = 1) -> None:
                nonlocal frames
                frame = side_by_side(left, right, height)
                for _ in range(n):
                    write(frame)
                frames += n

            for step in range(config.max_moves):
                if step:
                    belief = belief_at(step)
                decision = rule.decide(belief)
                head = f"{agent}  move {step + 1}/{config.max_moves}"
                panel = decision_panel(obs, info, belief, decision, head, box)
                show(panel, env.render(), n_hold)
                if decision.stop:
                    outcomes.append("stop")
                    cycle_frames.append(0)
                    break
                # The arm's view every speed / fps simulated seconds of the grasp cycle, through
                # the grasp controller's per-control-step hook (beside the decision's panel).
                before = frames
                next_time = float(env.unwrapped.data.time)

                def on_control_step(data: Any, panel: np.ndarray = panel) -> None:
                    nonlocal next_time
                    if data.time >= next_time:
                        show(panel, env.unwrapped.render())
                        next_time += speed / fps

                controller.on_control_step = on_control_step
                try:
                    obs, _, terminated, truncated, info = env.step(decision.action)
                finally:
                    controller.on_control_step = None
                cycle_frames.append(frames - before)
                outcomes.append(str(info["outcome"]))
                after = caption(obs["rgb"][y0:y1, x0:x1], [head, f"outcome: {outcomes[-1]}"])
                show(after, env.render(), n_hold)
                if terminated or truncated:
                    break
    finally:
        env.close()
    return VideoSummary(
        out, frames, (int(size[0]), int(size[1])), float(fps), tuple(outcomes), tuple(cycle_frames)
    )


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m experiments.video``."""
    p = argparse.ArgumentParser(
        prog="python -m experiments.video",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--agent", required=True, help="the acting agent, e.g. best-object")
    p.add_argument("--scene", type=int, default=0, help="scene index in the run (default: 0)")
    p.add_argument("--out", type=Path, required=True, help="the MP4 file to write")
    add_run_options(p)
    p.add_argument("--agent-path", default=None, help="model file of a learned agent (ppo, dqn)")
    p.add_argument("--fps", type=float, default=15.0, help="frames per second (default: 15)")
    p.add_argument("--hold", type=float, default=1.0, help="seconds per decision (default: 1)")
    p.add_argument("--height", type=int, default=360, help="frame height, px (default: 360)")
    p.add_argument(
        "--speed",
        type=float,
        default=2.0,
        help="simulated seconds of the grasp cycle per video second (default: 2)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Record one episode; bad arguments exit with a message (status 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.out.suffix.lower() != ".mp4":
            raise ValueError(f"--out {args.out} must end in .mp4")
        config = run_config(args)
        if args.scene < 0:
            raise ValueError(f"--scene {args.scene} must be non-negative")
        kwargs = {"path": args.agent_path} if args.agent_path else {}
        summary = record_episode(
            args.out,
            args.agent,
            config,
            args.scene,
            agent_kwargs=kwargs,
            fps=args.fps,
            hold=args.hold,
            height=args.height,
            speed=args.speed,
        )
    except ValueError as exc:
        parser.error(str(exc))
    h, w = summary.size
    print(
        f"{summary.path}: {summary.frames} frames, {w}x{h} at {summary.fps:g} fps "
        f"({summary.frames / summary.fps:.1f} s); outcomes: {', '.join(summary.outcomes)}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
