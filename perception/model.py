"""Stage 4: the two pair classifiers of [11] and their file format.

Training uses scikit-learn (``Pipeline(MinMaxScaler(-1, 1), CalibratedClassifierCV(SVC(
kernel="rbf"), method="sigmoid", ensemble=False))``: an RBF SVM with a Platt sigmoid fitted on
cross-validated decision values; one for touching and one for non-touching pairs, as in [11].
``SVC(probability=True)`` is deprecated since scikit-learn 1.9). The fitted
pipelines are exported to plain arrays (scaler, support vectors, dual coefficients, intercept,
gamma and the Platt sigmoid) and evaluated here with NumPy, so the model file is an ``.npz``
of numbers plus a JSON header: loading it never runs code, unlike a pickle. The evaluation
reproduces ``Pipeline.predict_proba`` to rounding error (checked by the tests).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.special import expit

from perception.features import NEIGHBOUR_FEATURES, NON_NEIGHBOUR_FEATURES

DEFAULT_MODEL_NAME = "pair_model.npz"
MODEL_NAMES = {"sim": DEFAULT_MODEL_NAME, "real": "pair_model_real.npz"}
"""Shipped model file per domain (``sim``: ``BrickPile-v0``, the environment's default)."""
_FORMAT = "brickpile-perception-pair-model/1"


@dataclass(frozen=True)
class RbfSvm:
    """A binary RBF-kernel SVM with min-max input scaling and Platt probabilities.

    Attributes:
        scale: (F,) multiplier of the min-max scaler.
        shift: (F,) offset of the min-max scaler: ``x_s = x * scale + shift``.
        support: (S, F) scaled support vectors.
        dual: (S,) dual coefficients (sign of scikit-learn's ``dual_coef_``).
        intercept: Decision-function intercept.
        gamma: RBF width: ``k(a, b) = exp(-gamma |a - b|^2)``.
        prob_a: Platt slope a of ``P(1) = 1 / (1 + exp(a f + b))``.
        prob_b: Platt offset b.
    """

    scale: np.ndarray
    shift: np.ndarray
    support: np.ndarray
    dual: np.ndarray
    intercept: float
    gamma: float
    prob_a: float
    prob_b: float

    @property
    def n_features(self) -> int:
        return int(self.scale.shape[0])

    @staticmethod
    def from_pipeline(pipeline: Any) -> RbfSvm:
        """Exports a fitted ``Pipeline([MinMaxScaler, CalibratedClassifierCV(SVC(rbf),
        method="sigmoid", ensemble=False)])``."""
        scaler, cal = pipeline[0], pipeline[-1]
        if cal.method != "sigmoid" or cal.ensemble or len(cal.classes_) != 2:
            raise ValueError("need a binary sigmoid CalibratedClassifierCV with ensemble=False")
        inner = cal.calibrated_classifiers_[0]
        svc, sigmoid = inner.estimator, inner.calibrators[0]
        if svc.kernel != "rbf":
            raise ValueError(f"need an RBF SVC, got kernel={svc.kernel!r}")
        return RbfSvm(
            np.asarray(scaler.scale_, float),
            np.asarray(scaler.min_, float),
            np.asarray(svc.support_vectors_, float),
            np.asarray(svc.dual_coef_[0]),
            float(svc.intercept_[0]),
            float(svc._gamma),
            float(sigmoid.a_),
            float(sigmoid.b_),
        )

    def decision_function(self, x: np.ndarray) -> np.ndarray:
        """(m,) signed distances to the boundary; positive means class 1 (same object)."""
        xs = np.asarray(x, dtype=np.float64) * self.scale + self.shift
        sq = (
            (xs**2).sum(axis=1)[:, None]
            + (self.support**2).sum(axis=1)[None, :]
            - 2.0 * xs @ self.support.T
        )
        return np.exp(-self.gamma * np.maximum(sq, 0.0)) @ self.dual + self.intercept

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        """(m,) Platt probability of class 1: ``1 / (1 + exp(a f(x) + b))``."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_features:
            raise ValueError(f"features have shape {x.shape}, expected (m, {self.n_features})")
        if len(x) == 0:
            return np.zeros(0)
        return expit(-(self.prob_a * self.decision_function(x) + self.prob_b))

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        scalars = np.array([self.intercept, self.gamma, self.prob_a, self.prob_b])
        return {
            f"{prefix}_scale": self.scale,
            f"{prefix}_shift": self.shift,
            f"{prefix}_support": self.support,
            f"{prefix}_dual": self.dual,
            f"{prefix}_scalars": scalars,
        }

    @staticmethod
    def from_arrays(data: Any, prefix: str) -> RbfSvm:
        s = np.asarray(data[f"{prefix}_scalars"], dtype=np.float64)
        return RbfSvm(
            np.asarray(data[f"{prefix}_scale"], float),
            np.asarray(data[f"{prefix}_shift"], float),
            np.asarray(data[f"{prefix}_support"], float),
            np.asarray(data[f"{prefix}_dual"], float),
            float(s[0]),
            float(s[1]),
            float(s[2]),
            float(s[3]),
        )


@dataclass(frozen=True)
class PairModel:
    """The touching-pair and non-touching-pair classifiers, with their provenance.

    Attributes:
        neighbour: Classifier over ``NEIGHBOUR_FEATURES`` (touching pairs).
        non_neighbour: Classifier over ``NON_NEIGHBOUR_FEATURES`` (non-touching pairs inside
            a group).
        info: JSON-serialisable training configuration, data summary and metrics.
    """

    neighbour: RbfSvm
    non_neighbour: RbfSvm
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.neighbour.n_features != len(NEIGHBOUR_FEATURES):
            raise ValueError(
                f"neighbour classifier takes {self.neighbour.n_features} features,"
                f" the pipeline computes {len(NEIGHBOUR_FEATURES)}"
            )
        if self.non_neighbour.n_features != len(NON_NEIGHBOUR_FEATURES):
            raise ValueError(
                f"non-neighbour classifier takes {self.non_neighbour.n_features} "
                f"features, the pipeline computes {len(NON_NEIGHBOUR_FEATURES)}"
            )

    def save(self, path: str | Path) -> None:
        """Writes the model as an ``.npz`` of arrays with a JSON header (no pickle)."""
        header = {
            "format": _FORMAT,
            "neighbour_features": list(NEIGHBOUR_FEATURES),
            "non_neighbour_features": list(NON_NEIGHBOUR_FEATURES),
            "info": self.info,
        }
        arrays = {**self.neighbour.arrays("nb"), **self.non_neighbour.arrays("nn")}
        with open(path, "wb") as fh:
            np.savez_compressed(fh, header=np.array(json.dumps(header, sort_keys=True)), **arrays)


def load_model(path: str | Path) -> PairModel:
    """Loads a model file written by :meth:`PairModel.save`.

    The file is read with ``allow_pickle=False``: it holds numbers and a JSON header only.

    Raises:
        ValueError: If the file is not a pair model, or its feature lists differ from the
            features this version of the pipeline computes.
    """
    with np.load(path, allow_pickle=False) as data:
        if "header" not in data:
            raise ValueError(f"{path} is not a perception pair model (no header)")
        header = json.loads(str(data["header"]))
        if header.get("format") != _FORMAT:
            raise ValueError(f"{path} has format {header.get('format')!r}, expected {_FORMAT!r}")
        for key, names in (
            ("neighbour_features", NEIGHBOUR_FEATURES),
            ("non_neighbour_features", NON_NEIGHBOUR_FEATURES),
        ):
            if tuple(header[key]) != names:
                raise ValueError(
                    f"{path} was trained on {key} {header[key]}, "
                    f"the pipeline computes {list(names)}"
                )
        return PairModel(
            RbfSvm.from_arrays(data, "nb"), RbfSvm.from_arrays(data, "nn"), header.get("info", {})
        )


_DEFAULT: dict[str, PairModel] = {}


def default_model_path(domain: str = "sim") -> Path:
    """Path of the model file shipped inside the package for ``domain`` ("sim" or "real")."""
    if domain not in MODEL_NAMES:
        raise ValueError(f"unknown domain {domain!r}; known: {', '.join(MODEL_NAMES)}")
    return Path(str(resources.files("perception") / MODEL_NAMES[domain]))


def load_default_model(domain: str = "sim") -> PairModel:
    """Loads (once per process) the shipped model of ``domain``, trained by
    ``python -m experiments.train.pair_model --domain DOMAIN``.

    Raises:
        ValueError: For an unknown domain.
        FileNotFoundError: If the package was installed without its model file.
    """
    if domain not in _DEFAULT:
        _DEFAULT[domain] = load_model(default_model_path(domain))
    return _DEFAULT[domain]
