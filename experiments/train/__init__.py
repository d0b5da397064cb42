"""Fitting and training, apart from the runtime packages (which only load the shipped models).

- ``baseline``: ``python -m experiments.train.baseline``, the learned baselines (RL).
- ``utility``: ``python -m experiments.train.utility``, U(h, a) (``agents/grasp_success.json``)
  fitted on the simulated grasp attempts of ``grasp_data``; ``grasp_cnn`` is a height-map CNN
  evaluated beside it.
- ``pair_model``: ``python -m experiments.train.pair_model``, perception's pair classifiers
  (``perception/pair_model.npz``, ``perception/pair_model_real.npz``).
- ``grasp_detector``: ``python -m experiments.train.grasp_detector``, the ``learned-grasp``
  agent's network (``agents/grasp_detector.npz``) on ``grasp_data``'s attempts (``torch_fit``).
- ``tracking``: ``python -m experiments.train.tracking``, the belief tracker's motion
  likelihood ratios (``agents.correspondence.LLR_*``) fitted, and its calibration and cost checked,
  on held-out episodes.
- ``sensor_stats``: ``python -m experiments.train.sensor_stats``, the statistics the Kinect
  depth model (``envs.sensor.KinectSensor``) was fitted to, on real and simulated frames.
"""
