"""Train a learned decision baseline with stable-baselines3 on the decision-level BrickPile-v0.

    python -m experiments.train.baseline --algo ppo --timesteps 1024 --out runs/ppo.zip
    python -m experiments.train.baseline --algo ppo --policy slot --shuffle --n-envs 2 \
        --gamma 0 --n-steps 32 --timesteps 1024 --seed 0 --out runs/ppo/bandit0.zip
    python -m experiments.train.baseline --curves runs/ppo/bandit0.monitor ... \
        --levels best-object=5.12,random=3.59 --out runs/ppo/curve.png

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
from typing import Any

from agents.learned import DecisionEnv
from sampler import SamplerConfig

WINDOW = 20
"""Episodes in the learning curve's moving average."""


PPO_STEPS_PER_ENV = 64
"""PPO's rollout per env and update with the slot policy (2 envs: an update every 128 grasps)."""


POLICIES = ("slot", "mlp")
"""``slot``: ``agents.slot_policy.SlotPolicy`` (one scorer shared by every row; PPO only);
``mlp``: SB3's ``MlpPolicy`` over the flattened table."""

TRAIN_SAMPLER = SamplerConfig(n_ess=50, n_start=20, n_particles=500)
"""The beliefs' sampler while training (fewer particles than the paper's, for speed)."""


def _model(
    sb3: Any, algo: str, policy: str, env: Any, seed: int, gamma: float, n_steps: int | None
) -> Any:
    """The untrained SB3 model of ``algo`` with ``policy`` on ``env`` (the settings of
    :func:`train`)."""
    if policy == "slot":
        from agents.slot_policy import SlotPolicy

        policy_class: Any = SlotPolicy
    else:
        policy_class = "MlpPolicy"
    if algo == "ppo":
        return sb3.PPO(
            policy_class,
            env,
            n_steps=n_steps or (PPO_STEPS_PER_ENV if policy == "slot" else 128),
            batch_size=64,
            n_epochs=10,
            learning_rate=1e-3 if policy == "slot" else 3e-4,
            ent_coef=0.01 if policy == "slot" else 0.0,
            gamma=gamma,
            seed=seed,
            device="cpu",
            verbose=0,
        )
    if algo == "dqn":
        return sb3.DQN(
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
    raise ValueError(f"--algo must be ppo or dqn, got {algo!r}")


def train(
    algo: str,
    timesteps: int,
    out: Path,
    seed: int = 0,
    sampler: str = "",
    perception: str = "sim",
    *,
    policy: str = "mlp",
    n_envs: int = 1,
    shuffle: bool = False,
    gamma: float = 0.99,
    n_steps: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> dict:
    """Train, save the model to ``out`` and a JSON record beside it; return the record.

    ``perception`` names the segmenter of the beliefs (``perception.make_segmenter``).
    ``n_envs`` > 1 steps that many ``DecisionEnv`` in ``SubprocVecEnv`` workers (started with
    ``forkserver``); each writes ``<out stem>.monitor/<rank>.monitor.csv`` (episode returns and
    lengths, the learning curve). ``shuffle``: ``DecisionEnv(shuffle=True)``. ``gamma``: the
    discount (0: every grasp is credited with its own reward only, a contextual bandit; the
    pile a grasp leaves changes the next grasps' chances little). ``n_steps``: PPO's rollout
    per env and update (``None``: :data:`PPO_STEPS_PER_ENV` with the slot policy, else 128).
    ``env_kwargs``: ``BrickPile-v0``'s arguments, the condition trained in (``None``: its
    defaults), recorded beside the model.
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma={gamma!r} is outside [0, 1]")
    import stable_baselines3 as sb3  # heavy (torch): only when training
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if policy == "slot" and algo != "ppo":
        raise ValueError("the slot policy is an actor-critic policy: use it with --algo ppo")
    torch.set_num_threads(1)
    config = SamplerConfig.from_string(sampler) if sampler else TRAIN_SAMPLER
    out.parent.mkdir(parents=True, exist_ok=True)
    monitor_dir = out.with_suffix(".monitor")
    env = make_vec_env(
        DecisionEnv,
        n_envs=n_envs,
        seed=seed,
        monitor_dir=str(monitor_dir),
        env_kwargs={
            "sampler_config": config,
            "perception": perception,
            "shuffle": shuffle,
            "env_kwargs": env_kwargs,
        },
        vec_env_cls=SubprocVecEnv if n_envs > 1 else None,
        vec_env_kwargs={"start_method": "forkserver"} if n_envs > 1 else None,
    )
    model = _model(sb3, algo, policy, env, seed, gamma, n_steps)
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps, progress_bar=False)
    seconds = time.perf_counter() - t0
    model.save(out)
    env.close()
    record = {
        "algo": algo,
        "policy": policy,
        "timesteps": timesteps,
        "n_envs": n_envs,
        "shuffle": shuffle,
        "gamma": gamma,
        "n_steps": n_steps,
        "seed": seed,
        "seconds": round(seconds, 1),
        "sampler": str(config),
        "perception": perception,
        "env": dict(env_kwargs or {}),
        "monitor": monitor_dir.name,
    }
    out.with_suffix(".json").write_text(json.dumps(record, indent=2) + "\n")
    return record


def learning_curve(monitor_dir: Path) -> Any:
    """Episodes of every worker's ``*.monitor.csv`` in the order they ended (SB3's
    ``load_results``, which puts every worker's times on one clock): a DataFrame with ``steps``
    (environment steps of all workers so far), ``ret`` (bricks moved in the episode) and
    ``length``."""
    from stable_baselines3.common.monitor import load_results

    if not any(Path(monitor_dir).glob("*.monitor.csv")):
        raise ValueError(f"{monitor_dir} holds no *.monitor.csv")
    d = load_results(str(monitor_dir)).rename(columns={"r": "ret", "l": "length", "t": "time"})
    d["steps"] = d["length"].cumsum()
    return d


def plot_curves(
    dirs: list[Path], out: Path, levels: dict[str, float], window: int = WINDOW
) -> dict[str, Any]:
    """Draw the learning curves of training runs (``--monitor`` directories) with the rules'
    levels across them; return per run the mean return over the first and last 20% of its
    steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    summary = {}
    for d in dirs:
        c = learning_curve(d)
        ax.plot(c["steps"], c["ret"].rolling(window, min_periods=1).mean(), label=Path(d).stem)
        total = c["steps"].iloc[-1]
        # episodes by the step at which they ended (the first window keeps at least one)
        first = (
            c[c["steps"] <= 0.2 * total]["ret"]
            if c["steps"].iloc[0] <= 0.2 * total
            else (c["ret"].iloc[:1])
        )
        last = c[c["steps"] > 0.8 * total]["ret"]
        prev = c[(c["steps"] > 0.6 * total) & (c["steps"] <= 0.8 * total)]["ret"]
        summary[str(Path(d).stem)] = {
            "episodes": len(c),
            "steps": int(total),
            "first_20pct_mean": float(first.mean()),
            "previous_20pct_mean": float(prev.mean()),
            "last_20pct_mean": float(last.mean()),
        }
    for k, (name, v) in enumerate(sorted(levels.items())):
        ax.axhline(v, ls="--", color=f"C{7 + k}", lw=1)
        ax.text(0, v, f" {name} {v:.2f}", va="bottom", fontsize=8)
    ax.set_xlabel("environment steps (grasps), all workers")
    ax.set_ylabel(f"bricks moved per episode (mean of {window})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=("ppo", "dqn"), default="ppo")
    parser.add_argument("--policy", choices=POLICIES, default="mlp")
    parser.add_argument("--timesteps", type=int, default=1024)
    parser.add_argument("--n-envs", type=int, default=1, help="SubprocVecEnv workers")
    parser.add_argument("--shuffle", action="store_true", help="DecisionEnv(shuffle=True)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--gamma", type=float, default=0.99, help="discount (0: bandit)")
    parser.add_argument("--n-steps", type=int, default=None, help="PPO rollout per env")
    parser.add_argument("--sampler", default="", help="e.g. n_ess=50,n_start=20")
    parser.add_argument("--perception", default="sim", help="the segmenter (default: sim)")
    parser.add_argument("--out", type=Path, default=Path("runs/ppo.zip"))
    parser.add_argument(
        "--env",
        action="extend",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="BrickPile-v0 keyword arguments of the condition to train in, as compare's "
        "(e.g. --env palette=1 layout=bin)",
    )
    parser.add_argument("--max-moves", type=int, default=None, help="moves per episode")
    parser.add_argument("--n-bricks", type=int, default=None, help="bricks per scene")
    parser.add_argument(
        "--curves",
        nargs="+",
        type=Path,
        default=None,
        help="instead of training: draw these runs' learning curves (their .monitor dirs) to --out",
    )
    parser.add_argument(
        "--levels", default="", help="with --curves: NAME=VALUE,... levels drawn across"
    )
    args = parser.parse_args(argv)
    if args.curves:
        try:
            levels = {
                k: float(v) for k, v in (kv.split("=") for kv in args.levels.split(",") if kv)
            }
        except ValueError:
            parser.error(f"--levels {args.levels!r}: expected NAME=VALUE,...")
        summary = plot_curves(args.curves, args.out, levels)
        print(json.dumps(summary, indent=2))
        return 0
    if args.timesteps < 1:
        parser.error("--timesteps must be positive")
    if args.n_envs < 1:
        parser.error("--n-envs must be positive")
    if not 0.0 <= args.gamma <= 1.0:
        parser.error(f"--gamma {args.gamma} is outside [0, 1]")
    if args.n_steps is not None and args.n_steps < 2:
        parser.error("--n-steps must be at least 2")
    if args.policy == "slot" and args.algo != "ppo":
        parser.error("--policy slot needs --algo ppo")
    try:
        from envs import BrickPileEnv
        from experiments.compare import parse_env
        from perception import make_segmenter

        make_segmenter(args.perception)
        SamplerConfig.from_string(args.sampler)
        env_kwargs = parse_env(args.env)
        for key in ("max_moves", "n_bricks"):
            if getattr(args, key) is not None:
                env_kwargs[key] = getattr(args, key)
        BrickPileEnv.resolve_config(**env_kwargs)  # a bad argument is named before training
    except (TypeError, ValueError) as exc:
        parser.error(str(exc))
    record = train(
        args.algo, args.timesteps, args.out, args.seed, args.sampler, args.perception,
        policy=args.policy, n_envs=args.n_envs, shuffle=args.shuffle, gamma=args.gamma,
        n_steps=args.n_steps, env_kwargs=env_kwargs or None,
    )  # fmt: skip
    print(json.dumps(record, indent=2), file=sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
