"""Grasp utilities: U(h, a), the probability that grasp a succeeds on hypothesis h.

The paper's utility is directly proportional to the probability of a successful grasp. Here that
probability comes from a logistic-regression model on the planner's grasp features (footprint,
height, tilt and the fingers' clearance from the hand model, with a few products), fitted on
simulated grasp attempts in ``BrickPile-v0`` executed exactly as the agents send them (``python -m
experiments.train.utility --data results/grasp_attempts --cnn --out agents/grasp_success.json``
reproduces the shipped parameters; its held-out-scene metrics travel in the file's ``meta``). The
parameters are stored as plain JSON — no pickle — so loading a model file runs no code.

A utility is any callable ``utility(grasp, segments, graph) -> float`` (see :class:`Utility`):
users can plug in their own, e.g. the paper's example of a fragile-object task that penalises
grasping a hypothesis that is probably not a real object.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from agents.grasp import FEATURE_NAMES, Grasp

if TYPE_CHECKING:
    from perception import SegmentGraph

DEFAULT_MODEL_FILE = "grasp_success.json"


class Utility(Protocol):
    """U(h, a) for the grasp ``a`` planned on the object ``segments`` of composition ``h``.

    The expected utility of Eq. 3 is then ``P(object exists) * U``: in every composition that does
    not contain the object, the planned grasp is taken to fail (utility 0). ``graph`` is
    ``None`` for the oracle's ground-truth objects.
    """

    def __call__(
        self, grasp: Grasp, segments: frozenset[int], graph: SegmentGraph | None
    ) -> float: ...


@dataclass(frozen=True)
class GraspSuccessModel:
    """Logistic model of P(success | grasp features), standardised features.

    Attributes:
        feature_names: Names of the features, in :data:`agents.grasp.FEATURE_NAMES` order.
        mean: Per-feature mean used for standardisation.
        scale: Per-feature scale used for standardisation.
        coef: Logistic-regression coefficients on the standardised features.
        intercept: Logistic-regression intercept.
        meta: Training configuration and metrics carried with the parameters.
    """

    feature_names: tuple[str, ...]
    mean: np.ndarray
    scale: np.ndarray
    coef: np.ndarray
    intercept: float
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if tuple(self.feature_names) != FEATURE_NAMES:
            raise ValueError(
                f"model features {tuple(self.feature_names)} differ from the planner's "
                f"{FEATURE_NAMES}"
            )
        for name in ("mean", "scale", "coef"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (len(FEATURE_NAMES),) or not np.all(np.isfinite(arr)):
                raise ValueError(f"model {name} must be {len(FEATURE_NAMES)} finite numbers")
            object.__setattr__(self, name, arr)
        if np.any(self.scale <= 0):
            raise ValueError("model scale entries must be positive")

    def probability(self, features: np.ndarray) -> np.ndarray:
        """P(success) for a (k, F) or (F,) array of grasp features."""
        x = (np.asarray(features, dtype=np.float64) - self.mean) / self.scale
        logit = x @ self.coef + self.intercept
        return 1.0 / (1.0 + np.exp(-logit))

    def __call__(self, grasp: Grasp, segments: frozenset[int], graph: SegmentGraph | None) -> float:
        """Success probability of a valid grasp; 0 for an invalid one."""
        if not grasp.valid:
            return 0.0
        return float(self.probability(grasp.features()))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return {
            "feature_names": list(self.feature_names),
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "coef": self.coef.tolist(),
            "intercept": float(self.intercept),
            "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GraspSuccessModel:
        """Parameters from :meth:`to_dict`'s form, validated."""
        missing = {"feature_names", "mean", "scale", "coef", "intercept"} - set(data)
        if missing:
            raise ValueError(f"grasp-success model lacks {sorted(missing)}")
        return cls(
            feature_names=tuple(data["feature_names"]),
            mean=np.asarray(data["mean"]),
            scale=np.asarray(data["scale"]),
            coef=np.asarray(data["coef"]),
            intercept=float(data["intercept"]),
            meta=dict(data.get("meta", {})),
        )

    def save(self, path: str | Path) -> None:
        """Write the parameters as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


@lru_cache(maxsize=1)
def _default_model() -> GraspSuccessModel:
    text = resources.files("agents").joinpath(DEFAULT_MODEL_FILE).read_text()
    return GraspSuccessModel.from_dict(json.loads(text))


def load_grasp_model(path: str | Path | None = None) -> GraspSuccessModel:
    """Load a grasp-success model; ``None`` gives the one shipped with the package (read once)."""
    if path is None:
        return _default_model()
    return GraspSuccessModel.from_dict(json.loads(Path(path).read_text()))
