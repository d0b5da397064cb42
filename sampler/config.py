"""Settings of the paper's Algorithm 2 (and of its CFTP start, Algorithm 3), and the law sampled."""

from __future__ import annotations

from dataclasses import dataclass, fields

from sampler.graph import DEFAULT_EPS

LAWS = ("paper", "partition")
"""``"paper"``: the stationary law of Algorithm 1's chain (the paper's); ``"partition"``: the
closed-form composition law of :mod:`sampler.partition`, sampled by Swendsen-Wang cuts."""

DEFAULT_TIME_BUDGET = 2.0
"""Seconds per :func:`sampler.sample_compositions` call when ``t_max="auto"`` names no budget."""

AUTO_MAX_STEPS = 2**24
"""With ``t_max="auto"``: a group never generates more states than this (memory bound)."""


@dataclass(frozen=True)
class SamplerConfig:
    """Settings of :func:`sampler.sample_compositions`; the defaults are the paper's.

    Attributes:
        n_ess: target of the minimum effective sample size over all direct connections
            (``N_ESS``; the paper uses 200).
        n_start: number of CFTP start states (``N_START``, 100): all connected, all
            disconnected and ``n_start - 2`` uniformly random ones.
        n_particles: number of particles kept after even pruning (``|H|``, 2000).
        t_max: hard limit on the number of compositions generated per segment group after CFTP
            (``T_MAX``, 131072), or ``"auto"``: the horizon keeps doubling until the ESS target
            is met, bounded by ``time_budget`` (a doubling predicted to end past it is not
            started, and the run is then not converged) and by :data:`AUTO_MAX_STEPS`. A run
            the budget neither stopped nor shortened is reproducible bit for bit; one it did
            depends on the machine's speed, and says so (``GroupStats.budget_dependent``).
        cftp_max_horizon: the largest CFTP horizon tried; beyond it the run is reported as not
            coalesced (``cftp_coalesced=False``) instead of looping forever. Not in the paper.
        eps: probabilities are clamped to ``[eps, 1 - eps]`` (0 or 1 make the chain
            non-ergodic). Not in the paper.
        parallel: run the CFTP chains on all numba threads (the result is identical either way).
            Off by default: it pays only with many distinct chains on an idle machine, and
            numba's default ``workqueue`` threading layer must not be entered from several
            Python threads at once.
        law: ``"paper"`` (the default: Algorithms 1-3, unchanged) or ``"partition"`` (the
            closed-form composition law of :mod:`sampler.partition`, sampled by Swendsen-Wang
            cuts after a burn-in; ``n_start``, ``cftp_max_horizon`` and ``parallel`` do not
            apply to it).
        time_budget: seconds per :func:`sampler.sample_compositions` call with ``t_max="auto"``
            (None: :data:`DEFAULT_TIME_BUDGET`); must be None with an integer ``t_max``.
    """

    n_ess: int = 200
    n_start: int = 100
    n_particles: int = 2000
    t_max: int | str = 131072
    cftp_max_horizon: int = 65536
    eps: float = DEFAULT_EPS
    parallel: bool = False
    law: str = "paper"
    time_budget: float | None = None

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ValueError(f"unknown sampler law={self.law!r}; known: {list(LAWS)}")
        if self.t_max == "auto":
            budget = self.time_budget
            if budget is not None and (
                isinstance(budget, bool)
                or not isinstance(budget, float | int)
                or not 0.0 < budget < float("inf")
            ):
                raise ValueError(f"time_budget={budget!r} must be a positive number of seconds")
        elif isinstance(self.t_max, str):
            raise ValueError(f"t_max={self.t_max!r} must be an integer or 'auto'")
        elif self.time_budget is not None:
            raise ValueError(
                f"time_budget={self.time_budget!r} applies only with t_max='auto' "
                f"(t_max={self.t_max!r})"
            )
        names = ("n_ess", "n_start", "n_particles", "cftp_max_horizon")
        if self.t_max != "auto":
            names += ("t_max",)
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{name}={value!r} must be an integer")
        if self.n_ess < 1:
            raise ValueError(f"n_ess={self.n_ess} must be at least 1")
        if self.n_start < 2:
            raise ValueError(
                f"n_start={self.n_start} must be at least 2 (all connected and all disconnected)"
            )
        if self.n_particles < 1:
            raise ValueError(f"n_particles={self.n_particles} must be at least 1")
        if self.t_max != "auto" and self.t_max < self.n_particles:
            raise ValueError(f"t_max={self.t_max} is smaller than n_particles={self.n_particles}")
        if self.cftp_max_horizon < 2:
            raise ValueError(f"cftp_max_horizon={self.cftp_max_horizon} must be at least 2")
        if not isinstance(self.eps, float | int) or not 0.0 < self.eps < 0.5:
            raise ValueError(f"eps={self.eps!r} must lie in (0, 0.5)")
        if not isinstance(self.parallel, bool):
            raise ValueError(f"parallel={self.parallel!r} must be a bool")

    @property
    def budget(self) -> float | None:
        """The time budget in force: seconds with ``t_max="auto"``, else None."""
        if self.t_max != "auto":
            return None
        return DEFAULT_TIME_BUDGET if self.time_budget is None else float(self.time_budget)

    @classmethod
    def from_string(cls, text: str) -> SamplerConfig:
        """Parse ``"n_ess=200,n_start=50"`` or ``"law=partition,t_max=auto,time_budget=0.5"``
        (unnamed fields keep their defaults).

        Raises:
            ValueError: an unknown name, a repeated name, a malformed item or a bad value.
        """
        kinds = {f.name: f.type for f in fields(cls)}
        values: dict[str, object] = {}
        for item in (part.strip() for part in text.split(",")):
            if not item:
                continue
            name, sep, raw = item.partition("=")
            name, raw = name.strip(), raw.strip()
            if not sep or not raw:
                raise ValueError(f"sampler setting {item!r} is not of the form name=value")
            if name not in kinds:
                raise ValueError(f"unknown sampler setting {name!r}; known: {sorted(kinds)}")
            if name in values:
                raise ValueError(f"sampler setting {name!r} is given twice")
            kind = kinds[name]
            try:
                if name == "law":
                    values[name] = raw
                elif name == "t_max" and raw == "auto":
                    values[name] = raw
                elif name == "time_budget":
                    values[name] = None if raw == "None" else float(raw)
                elif kind in ("int", int, "int | str"):
                    values[name] = int(raw)
                elif kind in ("float", float):
                    values[name] = float(raw)
                elif raw.lower() in ("1", "true", "yes"):
                    values[name] = True
                elif raw.lower() in ("0", "false", "no"):
                    values[name] = False
                else:
                    raise ValueError(raw)
            except ValueError:
                raise ValueError(f"sampler setting {name}={raw!r} is not a valid {kind}") from None
        return cls(**values)
