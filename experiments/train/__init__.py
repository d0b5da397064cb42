"""Fitting and training, apart from the runtime packages (which only load the shipped models).

- ``baseline``: ``python -m experiments.train.baseline``, the learned baselines (RL).
- ``utility``: ``python -m experiments.train.utility``, U(h, a) (``agents/grasp_success.json``)
  fitted on the simulated grasp attempts of ``grasp_data``; ``grasp_cnn`` is a height-map CNN
  evaluated beside it.
- ``pair_model``: ``python -m experiments.train.pair_model``, perception's pair classifiers
  (``perception/pair_model.npz``, ``perception/pair_model_real.npz``).
"""
