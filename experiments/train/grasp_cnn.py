"""A small GQ-CNN-like grasp-success network on height maps around the grasp, for comparison.

Input: the two (32, 32) height maps of ``experiments.train.grasp_data.height_maps`` (the scene's and
the hypothesis' heights above the grasp centre, in the grasp frame, 4 mm cells), scaled to
centimetres. Two 3x3 convolution + ReLU + 2x2 max-pool stages (16 and 32 channels), a third
convolution (32), global average pooling and two dense layers give the logit of success. It is
trained with torch (CPU, Adam, binary cross-entropy, mirror augmentation across the closing line:
fingers 2 and 3 sit symmetrically about it, finger 1 on it) and evaluated in NumPy from its weights,
so a saved network (``.npz``) loads without pickle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.detector import conv3x3, max_pool2
from experiments.train.torch_fit import fit_binary

_EPOCHS = 40
_BATCH = 64
_LR = 2e-3
_WEIGHT_DECAY = 1e-4
_SCALE = 100.0  # metres -> centimetres


@dataclass(frozen=True)
class GraspCNN:
    """Weights of the network (torch layout: conv (out, in, kh, kw), dense (out, in))."""

    weights: dict[str, np.ndarray]

    def probability(self, maps: np.ndarray) -> np.ndarray:
        """P(success) for (k, 2, 32, 32) height maps (NumPy forward pass)."""
        x = np.asarray(maps, dtype=np.float32) * _SCALE
        w = self.weights
        for k in (1, 2):
            x = max_pool2(np.maximum(conv3x3(x, w[f"c{k}.weight"], w[f"c{k}.bias"]), 0.0))
        x = np.maximum(conv3x3(x, w["c3.weight"], w["c3.bias"]), 0.0).mean(axis=(2, 3))
        x = np.maximum(x @ w["f1.weight"].T + w["f1.bias"], 0.0)
        logit = (x @ w["f2.weight"].T + w["f2.bias"])[:, 0]
        return 1.0 / (1.0 + np.exp(-logit))

    def save(self, path: str) -> None:
        np.savez(path, **self.weights)


def load_cnn(path: str) -> GraspCNN:
    """A network saved by :meth:`GraspCNN.save` (plain arrays, no pickle)."""
    with np.load(path, allow_pickle=False) as data:
        return GraspCNN({k: data[k] for k in data.files})


def _torch_net():
    import torch
    from torch import nn

    class Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.c1 = nn.Conv2d(2, 16, 3, padding=1)
            self.c2 = nn.Conv2d(16, 32, 3, padding=1)
            self.c3 = nn.Conv2d(32, 32, 3, padding=1)
            self.f1 = nn.Linear(32, 32)
            self.f2 = nn.Linear(32, 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            x = torch.max_pool2d(torch.relu(self.c1(x)), 2)
            x = torch.max_pool2d(torch.relu(self.c2(x)), 2)
            x = torch.relu(self.c3(x)).mean(dim=(2, 3))
            return self.f2(torch.relu(self.f1(x)))[:, 0]

    return Net()


def train_cnn(
    maps: np.ndarray, labels: np.ndarray, seed: int = 0, epochs: int = _EPOCHS
) -> GraspCNN:
    """Train the network on (k, 2, 32, 32) height maps and 0/1 labels
    (:func:`experiments.train.torch_fit.fit_binary`: CPU, one thread, deterministic)."""
    x = np.asarray(maps, dtype=np.float32) * _SCALE
    weights = fit_binary(
        _torch_net, [x], labels, seed=seed, epochs=epochs, batch=_BATCH, lr=_LR,
        weight_decay=_WEIGHT_DECAY,
    )  # fmt: skip
    return GraspCNN(weights)
