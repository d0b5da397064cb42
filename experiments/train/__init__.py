"""Training of the learned baselines: ``python -m experiments.train.baseline --algo ppo``."""
