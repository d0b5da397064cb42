"""The training loop both grasp networks share: Adam on binary cross-entropy, mirrored crops.

The networks (``experiments.train.grasp_cnn``, ``experiments.train.grasp_detector``) see
height-map crops in the grasp frame, where fingers 2 and 3 sit symmetrically about the closing
line and finger 1 on it, so a crop mirrored across that line (its last axis) is an equally
likely grasp with the same outcome: each batch mirrors a random half of its crops.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


def fit_binary(
    make_net: Callable[[], Any],
    inputs: Sequence[np.ndarray],
    labels: np.ndarray,
    *,
    seed: int,
    epochs: int,
    batch: int,
    lr: float,
    weight_decay: float,
) -> dict[str, np.ndarray]:
    """Train ``make_net()`` (a torch module taking one tensor per entry of ``inputs``, the first
    (k, C, H, W) crops mirrored across their last axis, returning (k,) logits) on 0/1
    ``labels``; its float32 weights by name.

    CPU, one thread, deterministic for a seed: torch's generator is seeded before the network
    is built (its initial weights), NumPy's ``default_rng(seed)`` orders the batches and picks
    the mirrored crops.
    """
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        tensors = [torch.tensor(np.asarray(x, dtype=np.float32)) for x in inputs]
        y = torch.tensor(np.asarray(labels, dtype=np.float32))
        net = make_net()
        opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=weight_decay)
        loss_fn = torch.nn.BCEWithLogitsLoss()
        for _ in range(epochs):
            order = rng.permutation(len(y))
            for start in range(0, len(order), batch):
                idx = torch.tensor(order[start : start + batch])
                crops, *rest = (t[idx] for t in tensors)
                flip = torch.tensor(rng.random(len(idx)) < 0.5)
                crops = torch.where(flip[:, None, None, None], crops.flip(3), crops)
                opt.zero_grad()
                loss_fn(net(crops, *rest), y[idx]).backward()
                opt.step()
        return {k: v.detach().numpy().astype(np.float32) for k, v in net.state_dict().items()}
    finally:
        torch.set_num_threads(threads)
