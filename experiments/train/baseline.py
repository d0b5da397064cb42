"""Train a learned decision baseline with stable-baselines3 on the decision-level BrickPile-v0.

    python -m experiments.train.baseline --algo ppo --timesteps 1024 --out runs/ppo.zip

The policy sees the top-K hypotheses of each belief (see ``agents.learned``) and picks one to
grasp, or stops. Every training step runs the whole pipeline and a real grasp in physics
(≈ 0.5–0.8 s on a 2-core machine), so budgets are small: the default 1024 steps take roughly
10–15 minutes. ``make_agent("ppo", path=...)`` loads the saved model.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from agents.learned import DecisionEnv
from sampler import SamplerConfig


def train(
    algo: str,
    timesteps: int,
    out: Path,
    seed: int = 0,
    sampler: str = "",
    perception: str = "sim",
) -> dict:
    """Train, save the model to ``out`` and a JSON record beside it; return the record.

    ``perception`` names the segmenter of the beliefs (``perception.make_segmenter``).
    """
    import stable_baselines3 as sb3  # heavy (torch): only when training
    from stable_baselines3.common.monitor import Monitor

    config = (
        SamplerConfig.from_string(sampler)
        if sampler
        else SamplerConfig(n_ess=50, n_start=20, n_particles=500)
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    monitor_file = out.with_suffix(".monitor.csv")
    env = Monitor(DecisionEnv(sampler_config=config, perception=perception), str(monitor_file))
    env.reset(seed=seed)
    if algo == "ppo":
        model = sb3.PPO(
            "MlpPolicy",
            env,
            n_steps=128,
            batch_size=64,
            n_epochs=10,
            learning_rate=3e-4,
            gamma=0.99,
            seed=seed,
            device="cpu",
            verbose=0,
        )
    elif algo == "dqn":
        model = sb3.DQN(
            "MlpPolicy",
            env,
            learning_starts=128,
            buffer_size=10_000,
            train_freq=4,
            target_update_interval=256,
            exploration_fraction=0.5,
            seed=seed,
            device="cpu",
            verbose=0,
        )
    else:
        raise ValueError(f"--algo must be ppo or dqn, got {algo!r}")
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps, progress_bar=False)
    seconds = time.perf_counter() - t0
    model.save(out)
    env.close()
    record = {
        "algo": algo,
        "timesteps": timesteps,
        "seed": seed,
        "seconds": round(seconds, 1),
        "sampler": str(config),
        "perception": perception,
        "monitor": monitor_file.name,
    }
    out.with_suffix(".json").write_text(json.dumps(record, indent=2) + "\n")
    return record


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=("ppo", "dqn"), default="ppo")
    parser.add_argument("--timesteps", type=int, default=1024)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sampler", default="", help="e.g. n_ess=50,n_start=20")
    parser.add_argument("--perception", default="sim", help="the segmenter (default: sim)")
    parser.add_argument("--out", type=Path, default=Path("runs/ppo.zip"))
    args = parser.parse_args(argv)
    if args.timesteps < 1:
        parser.error("--timesteps must be positive")
    try:
        from perception import make_segmenter

        make_segmenter(args.perception)
        SamplerConfig.from_string(args.sampler)
    except ValueError as exc:
        parser.error(str(exc))
    record = train(args.algo, args.timesteps, args.out, args.seed, args.sampler, args.perception)
    print(json.dumps(record, indent=2), file=sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
