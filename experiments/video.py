"""An MP4 of one episode: what the camera saw and chose, beside what the arm did.

    python -m experiments.video --agent best-object --seed 3 --out ep.mp4 [--scene 0]

The episode is the one ``python -m experiments.compare --seed S`` plays for that agent in that
scene (same scene, agent and belief seeds; ``--protocol 1`` for a run made with the old
belief-seed keying, every shipped run). Every frame holds two panels side by side:

* left, the sensor camera's RGB image with the chosen object hypothesis outlined (its segments'
  boundary), the planned grasp drawn across it (the closing direction, finger to finger), and the
  decision written on it: move, existence probability, grasp success U;
* right, the scene camera's view of the arm.

Each decision is shown for ``--hold`` seconds, then the arm's grasp cycle as it happens, then
the outcome for ``--hold`` seconds. The cycle's frames are the env's own
(``render_mode="rgb_array_list"`` with ``render_fps = fps / speed``: a scene view every
``--speed / --fps`` simulated seconds, so the cycle plays at ``--speed`` times real time). The
file is H.264 when imageio-ffmpeg is installed (``pip install 'brickpile[video]'``), else OpenCV's
MPEG-4 part 2 (``mp4v``), written to a temporary name and renamed when complete.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import gymnasium
import numpy as np

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import Belief, Decision, episode_pipeline, make_agent
from agents.episode import Outcome, Turn, episode_steps, for_each_turn
from experiments.compare import add_run_options, run_config
from experiments.episode import crop_box
from experiments.mp4 import CODECS, mp4_writer
from experiments.protocol import RunConfig

if TYPE_CHECKING:
    from envs.camera import CameraInfo

OUTLINE_RGB = (255, 40, 200)
"""Colour of the chosen hypothesis' outline and grasp (magenta: absent from the brick palette)."""

FINGER_MARGIN = 0.01
"""How far beyond the object's spread the drawn fingers sit, metres (the hand opens wider)."""

ZOOM_MARGIN = 48
"""Pixels kept around the first belief's segments in the camera panel (the pile's neighbourhood)."""


@dataclass(frozen=True)
class VideoSummary:
    """What :func:`record_episode` wrote.

    Attributes:
        path: The MP4 file.
        frames: Frames written.
        size: (height, width) of a frame in pixels.
        fps: Frames per second.
        outcomes: The outcome of every move (``"stop"`` for an early finish).
        cycle_frames: Frames of each move's step: the grasp cycle and the settled scene (0 for
            a stop).
        sim_seconds: Simulated seconds of each move's step (``info["sim_seconds"]``).
    """

    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    outcomes: tuple[str, ...]
    cycle_frames: tuple[int, ...]
    sim_seconds: tuple[float, ...]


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
    x, y, z, yaw = np.asarray(action, dtype=np.float64)[:4]
    half = 0.5 * spread + FINGER_MARGIN
    d = np.array([np.cos(yaw), np.sin(yaw), 0.0]) * half
    centre = np.array([x, y, z])
    a, b, c = np.rint(project(np.stack([centre - d, centre + d, centre]), camera)).astype(int)
    cv2.line(image, tuple(a), tuple(b), OUTLINE_RGB, 2, cv2.LINE_AA)
    for tip in (a, b):
        cv2.circle(image, tuple(tip), 4, OUTLINE_RGB, -1, cv2.LINE_AA)
    cv2.drawMarker(image, tuple(c), OUTLINE_RGB, cv2.MARKER_CROSS, 8, 1)


def draw_push(image: np.ndarray, action: np.ndarray, camera: CameraInfo) -> None:
    """Draw a BrickPile-v1 push in place: an arrow from its start along its travel."""
    _, x, y, z, yaw, _, length = np.asarray(action, dtype=np.float64)
    start = np.array([x, y, z])
    end = start + length * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    a, b = np.rint(project(np.stack([start, end]), camera)).astype(int)
    cv2.arrowedLine(image, tuple(a), tuple(b), OUTLINE_RGB, 2, cv2.LINE_AA, tipLength=0.3)
    cv2.circle(image, tuple(a), 4, OUTLINE_RGB, -1, cv2.LINE_AA)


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
    if decision.primitive == "push":
        draw_push(image, decision.action, info["camera"])
        length = 100 * float(np.asarray(decision.action)[6])
        return caption(image[y0:y1, x0:x1], [head, f"push {length:.0f} cm: {decision.reason}"])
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
    codec: str = "auto",
) -> VideoSummary:
    """Play one episode of ``agent`` and write it to ``out`` as an MP4.

    Args:
        out: The MP4 file to write (its folder is created).
        agent: An agent name or import path, as ``agents.make_agent`` takes.
        config: The run's settings; its seeds give the scene, the agent and the beliefs.
        scene: Scene index in the run.
        agent_kwargs: Extra ``make_agent`` arguments (e.g. ``path`` of a learned agent).
        fps: Frames per second of the video.
        hold: Seconds each decision and each outcome stays on screen.
        height: Frame height in pixels (even; panels are scaled to it).
        speed: Simulated seconds of the grasp cycle per second of video (2: twice real time).
        codec: See :func:`mp4_writer`.

    Raises:
        ValueError: For an unknown agent, a bad ``fps``/``hold``/``height``/``speed``/``codec``,
            or an unwritable ``out``.
    """
    if not (fps > 0 and hold > 0 and speed > 0):
        raise ValueError(f"fps={fps}, hold={hold} and speed={speed} must be > 0")
    if height < 16 or height % 2:
        raise ValueError(f"height={height} must be an even number >= 16")
    n_hold = max(1, int(round(hold * fps)))
    rule = make_agent(
        agent,
        seed=config.agent_seed(scene, agent, agent),
        sampler_config=config.sampler,
        **{"max_moves": config.max_moves, **(agent_kwargs or {})},
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # The env's frame list: the scene camera every speed / fps simulated seconds of each step.
    options = {**config.env_options(), "render_mode": "rgb_array_list", "render_fps": fps / speed}
    env = gymnasium.make(config.env_id, **options)
    steps = episode_steps(
        env,
        episode_pipeline(config.pipeline(), [rule]),
        seed=config.scene_seed(scene),
        belief_seed=lambda step: config.belief_seed(scene, agent, step),
        max_moves=config.max_moves,
    )
    try:
        with contextlib.ExitStack() as files:
            film = _Film(env, rule, agent, files, out, fps, height, codec, n_hold, config.max_moves)
            for_each_turn(steps, film.turn, film.outcome)
    finally:
        env.close()
    if film.size is None:
        raise ValueError(f"scene {scene} has no brick on the table: nothing to record")
    return VideoSummary(
        path=out,
        frames=film.frames,
        size=(int(film.size[0]), int(film.size[1])),
        fps=float(fps),
        outcomes=tuple(film.outcomes),
        cycle_frames=tuple(film.cycle_frames),
        sim_seconds=tuple(film.sim_seconds),
    )


class _Film:
    """What :func:`record_episode` writes as the episode plays: a decision panel held
    ``n_hold`` frames, the grasp cycle's frames, the outcome held ``n_hold`` frames."""

    def __init__(self, env, rule, name, files, out, fps, height, codec, n_hold, max_moves) -> None:
        self.env, self.rule, self.name, self.files = env, rule, name, files
        self.out, self.fps, self.height, self.codec = out, fps, height, codec
        self.n_hold, self.max_moves = n_hold, max_moves
        self.outcomes: list[str] = []
        self.cycle_frames: list[int] = []
        self.sim_seconds: list[float] = []
        self.frames = 0
        self.size: tuple[int, int] | None = None

    def show(self, left: np.ndarray, right: np.ndarray, n: int = 1) -> None:
        frame = side_by_side(left, right, self.height)
        for _ in range(n):
            self.write(frame)
        self.frames += n

    def turn(self, turn: Turn) -> Decision:
        if turn.step == 0:
            self.arm = self.env.render()[-1]
            # The camera panel keeps the first pile's neighbourhood for the whole episode.
            self.box = y0, y1, x0, x1 = zoom_box(turn.belief.graph.segment_map)
            crop = turn.obs["rgb"][y0:y1, x0:x1]
            self.size = side_by_side(crop, self.arm, self.height).shape[:2]
            self.write = self.files.enter_context(
                mp4_writer(self.out, self.fps, self.size, self.codec)
            )
        decision = self.rule.decide(turn.belief)
        self.head = f"{self.name}  move {turn.step + 1}/{self.max_moves}"
        self.panel = decision_panel(turn.obs, turn.info, turn.belief, decision, self.head, self.box)
        self.show(self.panel, self.arm, self.n_hold)
        return decision

    def outcome(self, outcome: Outcome) -> None:
        if outcome.decision.stop:
            self.outcomes.append("stop")
            self.cycle_frames.append(0)
            self.sim_seconds.append(0.0)
            return
        cycle = self.env.render()  # the grasp cycle, then the settled scene
        for view in cycle:
            self.show(self.panel, view)
        self.arm = cycle[-1]
        self.cycle_frames.append(len(cycle))
        self.sim_seconds.append(float(outcome.info["sim_seconds"]))
        self.outcomes.append(str(outcome.info["outcome"]))
        y0, y1, x0, x1 = self.box
        text = [self.head, f"outcome: {self.outcomes[-1]}"]
        self.show(caption(outcome.obs["rgb"][y0:y1, x0:x1], text), self.arm, self.n_hold)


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
    p.add_argument(
        "--codec",
        choices=CODECS,
        default="auto",
        help="h264 (needs imageio-ffmpeg: brickpile[video]) or OpenCV's mp4v; auto: h264 when "
        "installed (default)",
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
            codec=args.codec,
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
