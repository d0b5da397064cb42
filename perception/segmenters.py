"""The seam between perception and everything after it: segmenters and named presets.

A *segmenter* is anything that turns one RGB-D frame into a :class:`SegmentGraph`: the
:class:`Segmenter` protocol, ``segmenter(rgb, depth, camera) -> SegmentGraph``. The belief
pipeline (``agents.BeliefPipeline``) takes one, so a user's segmenter runs in every experiment,
video and learning environment at once.

Segmenters are named like agents: a built-in preset (:data:`PRESETS`), a name registered with
:func:`register_segmenter` (this process only), an import path ``module:Attribute`` (a
:class:`Segmenter` instance or function, or a class called with no arguments), or a name offered
by an installed package through the ``brickpile.segmenters`` entry-point group::

    [project.entry-points."brickpile.segmenters"]
    my-segmenter = "my_package.perception:MySegmenter"

:func:`check_graph` is what every consumer runs on a segmenter's output: a malformed graph is
refused with a ``ValueError`` naming the segmenter and the field.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from brickpile.plugins import PluginRegistry, describe_source
from brickpile.plugins import file_digest as _file_digest
from perception.config import DEFAULT_CONFIG, OSD_CONFIG, REAL_CONFIG, SegmentConfig
from perception.graph import SegmentGraph
from perception.model import MODEL_NAMES, PairModel, default_model_path, load_default_model

if TYPE_CHECKING:
    from brickpile.interface import CameraInfo

SEGMENTER_ENTRY_POINT_GROUP = "brickpile.segmenters"
"""Entry-point group through which installed packages offer segmenters by name."""

DEFAULT_SEGMENTER = "sim"
"""The preset a pipeline uses when none is named."""


@runtime_checkable
class Segmenter(Protocol):
    """Over-segmentation and pair probabilities of one frame.

    Called with ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float metres (0 = invalid) and the
    camera dict (``ARCHITECTURE.md``); returns the frame's :class:`SegmentGraph`. An optional
    ``describe() -> dict`` tells what to record with a run (name, settings, model digest).
    """

    def __call__(
        self, rgb: np.ndarray, depth: np.ndarray, camera: CameraInfo
    ) -> SegmentGraph: ...  # pragma: no cover - protocol


PIXEL_SETTINGS_SIZE = (480, 640)
"""The (height, width) of the frames the presets' pixel settings were made for (the Kinect's,
and ``BrickPile-v0``'s default)."""


class PixelSettingsWarning(UserWarning):
    """A segmenter with settings in pixels runs on frames of another size than they were made
    for (at smaller sizes it finds fewer patches, down to none)."""


@cache
def file_digest(path: str | Path) -> str:
    """SHA-256 hex digest of a shipped model file (read once per process)."""
    return _file_digest(path)


@dataclass(frozen=True)
class PairSegmenter:
    """brickpile's own segmenter: region-grown patches and a pair classifier.

    Attributes:
        name: The preset's name, recorded with every run.
        config: Thresholds of the patch and feature stages.
        model_domain: Which shipped pair model scores the pairs: ``"sim"`` (trained on simulated
            boxes, tiles and cylinders) or ``"real"`` (trained on the OSD household scenes).
        model: A pair model to use instead of the shipped one (recorded as ``"custom"``).
    """

    name: str
    config: SegmentConfig
    model_domain: str
    model: PairModel | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.model_domain not in MODEL_NAMES:
            raise ValueError(
                f"segmenter {self.name!r}: model_domain={self.model_domain!r} is not one of "
                f"{sorted(MODEL_NAMES)}"
            )

    def __call__(self, rgb: np.ndarray, depth: np.ndarray, camera: CameraInfo) -> SegmentGraph:
        from perception.pipeline import segment

        size = tuple(np.shape(depth)[:2])
        if not self.config.metric and size != PIXEL_SETTINGS_SIZE:
            warnings.warn(
                f"segmenter {self.name!r} has pixel settings made for {PIXEL_SETTINGS_SIZE[0]} x "
                f"{PIXEL_SETTINGS_SIZE[1]} frames; this frame is {size[0]} x {size[1]}: smaller "
                "frames give fewer patches ('sim' on BrickPile-v0 scene 0: 24 at 480 x 640, "
                "6 at 240 x 320, 1 at 120 x 160, none at 60 x 80); the 'osd' preset's settings "
                "are in metres",
                PixelSettingsWarning,
                stacklevel=2,
            )

        model = self.model if self.model is not None else load_default_model(self.model_domain)
        return segment(rgb, depth, camera, model=model, config=self.config)

    def describe(self) -> dict[str, Any]:
        """What a run records of this segmenter: name, settings, model file and its digest."""
        record: dict[str, Any] = {
            "name": self.name,
            "kind": "PairSegmenter",
            "config": self.config.to_dict(),
        }
        if self.model is not None:
            return {**record, "model": "custom"}
        path = default_model_path(self.model_domain)
        return {**record, "model": path.name, "model_sha256": file_digest(path)}


PRESETS: dict[str, PairSegmenter] = {
    "sim": PairSegmenter("sim", DEFAULT_CONFIG, "sim"),
    "osd": PairSegmenter("osd", OSD_CONFIG, "real"),
    "real": PairSegmenter("real", REAL_CONFIG, "real"),
}
"""Built-in perception presets.

``"sim"``: settings and pair model made for ``BrickPile-v0`` frames (the default).
``"osd"``: the paper's condition: the real-frame settings in metric units (:data:`OSD_CONFIG`:
the same patches at any image size or distance), scored by the pair model trained on the OSD
household scenes -- objects other than the bricks it is applied to.
``"real"``: the settings chosen on real OSD frames in pixels (:data:`REAL_CONFIG`) with the OSD
model, as for real Kinect v1 input at 640 x 480; on simulated bricks it dissolves most patches.
"""

_REGISTRY: PluginRegistry[Segmenter] = PluginRegistry(
    "segmenter", entry_point_group=SEGMENTER_ENTRY_POINT_GROUP, label="perception"
)
for _name, _preset in PRESETS.items():
    _REGISTRY.register(_name, lambda preset=_preset: preset)


def register_segmenter(name: str, factory: Callable[[], Segmenter]) -> None:
    """Make :func:`make_segmenter` ``(name)`` return ``factory()`` (this process only).

    Raises:
        ValueError: If the name is empty or already taken.
    """
    _REGISTRY.register(name, factory)


def available_segmenters() -> list[str]:
    """Names :func:`make_segmenter` accepts (besides import paths), sorted."""
    return _REGISTRY.names()


def _from_target(spec: str, target: Any) -> Segmenter:
    if inspect.isclass(target):
        try:
            target = target()
        except TypeError as exc:
            raise ValueError(
                f"segmenter {spec!r}: a class must be constructible with no arguments ({exc})"
            ) from None
    if not callable(target):
        raise ValueError(f"segmenter {spec!r} is not callable (rgb, depth, camera) -> SegmentGraph")
    return target


def make_segmenter(spec: str | Segmenter | None = None) -> Segmenter:
    """Resolve a segmenter by preset name, registered name, import path or entry point.

    Args:
        spec: ``None`` (the default preset, :data:`DEFAULT_SEGMENTER`), a name of
            :func:`available_segmenters`, ``"module:Attribute"``, or a segmenter itself.

    Raises:
        ValueError: For an unknown name, an import path that does not resolve, or a target that
            is not callable.
    """
    if spec is None:
        spec = DEFAULT_SEGMENTER
    if not isinstance(spec, str):
        return _from_target(repr(spec), spec)
    if spec in _REGISTRY:
        return _from_target(spec, _REGISTRY[spec]())
    return _from_target(spec, _REGISTRY.target(spec))


def describe_segmenter(segmenter: Segmenter, spec: str | None = None) -> dict[str, Any]:
    """What a run records of a segmenter, JSON-ready.

    The segmenter's own ``describe()`` when it has one; otherwise its qualified name and a
    digest of the source file that defines it, so that an edited segmenter is noticed.
    """
    describe = getattr(segmenter, "describe", None)
    if callable(describe):
        record = dict(describe())
    else:
        kind = segmenter if inspect.isfunction(segmenter) else type(segmenter)
        record = {"name": spec or kind.__qualname__, **describe_source(kind)}
    if spec is not None:
        record["spec"] = spec
    return record


def _fail(who: str, field: str, problem: str) -> ValueError:
    return ValueError(f"segmenter {who!r} returned a malformed SegmentGraph: {field} {problem}")


def _check_array(who: str, field: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    arr = np.asarray(value)
    wrong = arr.ndim != len(shape) or any(
        s is not None and a != s for a, s in zip(arr.shape, shape, strict=True)
    )
    if wrong:
        want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        raise _fail(who, field, f"has shape {arr.shape}, expected {want}")
    if arr.dtype.kind not in "biuf":
        raise _fail(who, field, f"has dtype {arr.dtype}, expected numbers")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise _fail(who, f"{field}{list(bad)}", "is not finite")
    return arr


def _check_prob(who: str, prob: np.ndarray, n: int) -> None:
    if n == 0:
        return
    outside = (prob < 0) | (prob > 1)
    if outside.any():
        i, j = (int(k) for k in np.argwhere(outside)[0])
        raise _fail(who, f"prob[{i},{j}]={prob[i, j]:g}", "is outside [0, 1]")
    asym = np.abs(prob - prob.T) > 1e-12
    if asym.any():
        i, j = (int(k) for k in np.argwhere(asym)[0])
        raise _fail(who, f"prob[{i},{j}]={prob[i, j]:g}", f"differs from prob[{j},{i}]")


def _check_edges(who: str, edges: np.ndarray, n: int) -> None:
    if edges.dtype.kind not in "iu":
        raise _fail(who, "edges", f"has dtype {edges.dtype}, expected integers")
    if len(edges) and (edges.min() < 0 or edges.max() >= n):
        raise _fail(who, "edges", f"hold segment ids outside [0, {n})")
    if len(edges) and np.any(edges[:, 0] >= edges[:, 1]):
        k = int(np.argmax(edges[:, 0] >= edges[:, 1]))
        raise _fail(who, f"edges[{k}]={edges[k].tolist()}", "is not a pair i < j")


def check_graph(
    graph: Any, who: str = "segmenter", shape: tuple[int, int] | None = None
) -> SegmentGraph:
    """Check what a segmenter returned before anything uses it.

    Args:
        graph: The segmenter's output.
        who: The segmenter's name, for the error message.
        shape: (H, W) of the frame it was given (``segment_map`` must match).

    Returns:
        ``graph``, unchanged.

    Raises:
        ValueError: Naming the segmenter and the field: not a ``SegmentGraph``, wrong shapes,
            probabilities outside [0, 1] or asymmetric, edges outside the segments, labels
            outside [-1, n).
    """
    if not isinstance(graph, SegmentGraph):
        raise ValueError(
            f"segmenter {who!r} returned {type(graph).__name__}, not a perception.SegmentGraph"
        )
    n = graph.n_segments
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise _fail(who, "n_segments", f"={n!r} is not a non-negative integer")
    n = int(n)
    seg = _check_array(
        who, "segment_map", graph.segment_map, (None, None) if shape is None else shape
    )
    if seg.dtype.kind not in "iu":
        raise _fail(who, "segment_map", f"has dtype {seg.dtype}, expected integers")
    if seg.size and (seg.min() < -1 or seg.max() >= n):
        raise _fail(who, "segment_map", f"holds labels outside [-1, {n})")
    for name in ("colors", "normals", "centroids"):
        _check_array(who, name, getattr(graph, name), (n, 3))
    prob = _check_array(who, "prob", graph.prob, (n, n))
    _check_prob(who, prob, n)
    _check_edges(who, _check_array(who, "edges", graph.edges, (None, 2)), n)
    if len(graph.points) != n:
        raise _fail(who, "points", f"holds {len(graph.points)} arrays for {n} segments")
    for i, pts in enumerate(graph.points):
        _check_array(who, f"points[{i}]", pts, (None, 3))
    members = np.concatenate([np.asarray(g).ravel() for g in graph.groups]) if graph.groups else []
    if sorted(np.asarray(members, dtype=np.int64).tolist()) != list(range(n)):
        raise _fail(who, "groups", f"do not partition the {n} segments")
    return graph
