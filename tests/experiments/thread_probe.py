"""A spawn-picklable episode function that reports its worker's thread pools (for
test_experiments_threads)."""

from __future__ import annotations

import os

import numpy as np

from experiments.protocol import EpisodeSpec, RunConfig

_XML = (
    "<mujoco><worldbody><light pos='0 0 1'/><geom type='sphere' size='0.1'/></worldbody></mujoco>"
)


def thread_names() -> list[str]:
    """The names of this process's threads (Linux /proc)."""
    tasks = os.listdir("/proc/self/task")
    return sorted(open(f"/proc/self/task/{t}/comm").read().strip() for t in tasks)


def probe_episode(config: RunConfig, spec: EpisodeSpec):
    """Uses what an episode uses (NumPy's BLAS, OpenCV, an EGL render), then reports the
    worker's thread-pool variables and its threads."""
    import cv2
    import mujoco

    a = np.random.default_rng(0).random((300, 300))
    _ = a @ a
    cv2.GaussianBlur(a.astype(np.float32), (5, 5), 1.0)
    model = mujoco.MjModel.from_xml_string(_XML)
    with mujoco.Renderer(model, 64, 64) as renderer:
        renderer.update_scene(mujoco.MjData(model))
        renderer.render()
    names = thread_names()
    episode = {
        "agent": spec.agent,
        "scene": spec.scene,
        "successes": 0,
        "lp": os.environ.get("LP_NUM_THREADS", ""),
        "opencv": os.environ.get("OPENCV_FOR_THREADS_NUM", ""),
        "numba": os.environ.get("NUMBA_NUM_THREADS", ""),
        "rasterizers": sum(n.startswith("llvmpipe") for n in names),
        "threads": len(names),
        "names": ",".join(names),
    }
    return {"episode": episode, "decisions": []}, {}
