"""experiments.video: an episode as an MP4 that decodes, with the frames and size it reports."""

import cv2
import numpy as np
import pytest

from experiments import mp4, video
from experiments.episode import run_episode
from experiments.protocol import EpisodeSpec, RunConfig


def _decode(path):
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames


def test_a_tiny_episode_decodes_with_the_expected_frames(tmp_path):
    config = RunConfig(seed=3, n_bricks=2, max_moves=1, env_kwargs={"image_size": (240, 320)})
    out = tmp_path / "ep.mp4"
    s = video.record_episode(out, "best-object", config, fps=4.0, hold=0.5, height=96, speed=4.0)
    # One move: the decision and the outcome, each held 0.5 s * 4 fps = 2 frames, and between
    # them the env's frames of the step at one per simulated second (speed 4 / 4 fps), plus the
    # settled scene.
    assert len(s.outcomes) == len(s.cycle_frames) == len(s.sim_seconds) == 1
    assert s.outcomes[0] not in ("stop", "unreachable")  # the arm ran a grasp cycle
    assert 4 <= s.cycle_frames[0] <= s.sim_seconds[0] + 1  # the cycle lasts several seconds
    assert s.frames == 2 + s.cycle_frames[0] + 2
    frames = _decode(out)
    assert len(frames) == s.frames
    height, width = s.size
    assert height == 96 and width % 2 == 0
    assert all(f.shape == (96, width, 3) for f in frames)
    # Two panels: the zoomed camera (bright table) beside the arm's view (dark surroundings).
    half = width // 2
    assert frames[0][:, :half].mean() > frames[0][:, half:].mean() + 20
    # During the cycle the camera panel stays on the decision while the arm moves.
    cycle = [f.astype(int) for f in frames[2 : 2 + s.cycle_frames[0]]]
    steps = np.abs(np.diff(np.stack(cycle), axis=0))
    left = steps[:, :, :half].mean(axis=(1, 2, 3))
    right = steps[:, :, half:].mean(axis=(1, 2, 3))
    assert max(left) < 0.3  # codec noise only
    assert (right > 0.5).sum() >= len(right) / 2  # the arm moves between most frames
    assert not list(tmp_path.glob(".*partial*"))  # the temporary file was renamed
    # It is the episode experiments.compare plays with these settings.
    record, _ = run_episode(config, EpisodeSpec("best-object", 0, ("best-object",)))
    assert tuple(row["outcome"] for row in record["decisions"]) == s.outcomes


def test_outline_draws_the_boundary_of_the_mask_only():
    rgb = np.zeros((20, 20, 3), np.uint8)
    mask = np.zeros((20, 20), bool)
    mask[5:15, 5:15] = True
    out = video.outline(rgb, mask)
    drawn = (out == video.OUTLINE_RGB).all(axis=2)
    assert drawn[5, 5:15].all() and drawn[5:15, 5].all()  # the square's edge
    assert not drawn[10, 10] and not drawn[0, 0]  # neither its inside nor far outside
    assert rgb.max() == 0  # the input is untouched


def test_grasp_is_drawn_where_the_camera_sees_it():
    # A camera 1 m above the origin looking down: the table point (0.1, 0, 0) is 52.5 px right.
    k = np.array([[525.0, 0, 80], [0, 525.0, 60], [0, 0, 1]])
    cam_to_world = np.diag([1.0, -1.0, -1.0, 1.0])
    cam_to_world[2, 3] = 1.0
    camera = {"intrinsics": k, "cam_to_world": cam_to_world}
    uv = video.project(np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]]), camera)
    np.testing.assert_allclose(uv, [[132.5, 60.0], [80.0, 60.0]])


def test_zoom_box_keeps_the_image_aspect_ratio_inside_the_image():
    seg = np.full((480, 640), -1, np.int32)
    seg[200:230, 300:400] = 0
    y0, y1, x0, x1 = video.zoom_box(seg, margin=10)
    assert (x1 - x0) * 480 == pytest.approx((y1 - y0) * 640, rel=0.01)
    assert 0 <= y0 < 200 and 230 < y1 <= 480 and 0 <= x0 < 300 and 400 < x1 <= 640


@pytest.mark.parametrize("codec", ["mp4v", "h264"])
def test_both_codecs_write_what_opencv_decodes(tmp_path, codec):
    if codec == "h264" and not mp4.h264_available():
        pytest.fail("imageio-ffmpeg (in the test extra) is not installed")
    out = tmp_path / f"{codec}.mp4"
    with mp4.mp4_writer(out, 5.0, (32, 48), codec) as write:
        for level in (0, 120, 240):
            write(np.full((32, 48, 3), level, np.uint8))
    frames = _decode(out)
    assert [f.shape for f in frames] == [(32, 48, 3)] * 3
    np.testing.assert_allclose([f.mean() for f in frames], [0, 120, 240], atol=4)


def test_writer_leaves_no_file_when_writing_fails(tmp_path):
    out = tmp_path / "bad.mp4"
    with pytest.raises(ValueError, match=r"frame of shape \(8, 8, 3\)"):
        with mp4.mp4_writer(out, 5.0, (16, 16)) as write:
            write(np.zeros((16, 16, 3), np.uint8))
            write(np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="must be even"):
        with mp4.mp4_writer(out, 5.0, (15, 16)):
            pass
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["--agent", "no-such", "--out", "x.mp4"], "unknown agent 'no-such'"),
        (["--agent", "random", "--out", "x.avi"], "must end in .mp4"),
        (["--agent", "random", "--out", "x.mp4", "--env", "image_size"], "form KEY=VALUE"),
    ],
)
def test_bad_arguments_exit_with_a_message(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        video.main(args)
    assert exc.value.code == 2 and message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
