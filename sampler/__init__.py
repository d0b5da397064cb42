"""brickpile's sampler: a particle distribution over object compositions (paper Section III-A).

Input: a segment graph — ``n_segments``, candidate direct connections ``edges`` (E, 2) between
segments that touch, and ``prob`` (n, n), the prior probability ``P(c_uv = 1)`` that segments
``u`` and ``v`` are part of the same object. Output: a :class:`CompositionDistribution`.

Pieces, one module each:

* :mod:`sampler.gibbs` — Algorithm 1, one Gibbs update of one direct connection, with line 8
  computed in log space (``sigmoid`` of a sum of log-odds over ``U x V``); :func:`gibbs_chain`
  runs the literal whole-scene chain. The chain is not reversible in general; its target is its
  own stationary distribution (unique when 0 < P < 1), which has no closed form once the graph
  has a cycle, so no other move kind can be shown to keep it (see the module).
* :mod:`sampler.cftp` — Algorithm 3, coupling from the past from all-connected,
  all-disconnected and random start states, reusing the recent random numbers when the horizon
  doubles, simulating each distinct state once, with a horizon cap reported honestly.
* :mod:`sampler.ess` — Geyer's initial monotone sequence ESS with FFT autocovariance (Stan's
  single-chain estimator); a connection whose indicator never changed counts with ESS equal to
  the number of times the chain re-drew it.
* :mod:`sampler.compositions` — Algorithm 2: CFTP, then horizon doubling until the minimum ESS
  over the direct connections reaches ``n_ess`` (or ``t_max``: then a ``UserWarning`` names
  the ESS reached and the result has ``converged=False``), then even pruning. Independent
  segment groups (no candidate connection between them) are sampled separately; the stationary
  law is the product of the groups' laws, and particle ``k`` combines every group's ``k``-th
  sample.
* :mod:`sampler.graph` — input validation (``ValueError`` naming the problem) and the group
  split; probabilities are clamped to ``[eps, 1 - eps]``, ``eps = 1e-6`` by default, with a
  warning, because P = 0 or 1 makes the chain non-ergodic.
* :mod:`sampler.distribution` — :class:`CompositionDistribution` (objects with existence
  probabilities, per-group mode, co-membership, distinct compositions).
* :mod:`sampler.partition` — ``SamplerConfig(law="partition")``: the closed-form composition law
  ``P(h) ∝ prod_{same object} p prod_{apart, same group} (1 - p)`` whose conditionals are
  Algorithm 1's lines 6-8, sampled by Swendsen-Wang cuts (Barbu & Zhu 2005) with a
  Metropolis-Hastings label choice, after a coupled burn-in (no CFTP), inside the same
  ESS-driven doubling loop; ``law="paper"`` (the default) is Algorithms 1-3 unchanged.
  ``t_max="auto"`` doubles until the ESS target is met within ``time_budget`` seconds.
* :mod:`sampler.synthetic` — planar-like random segment graphs and probability workloads for
  tests and benchmarks.

All randomness comes from an explicit ``numpy.random.Generator`` (or an int seed); the numba
kernels in :mod:`sampler._kernels` receive their random numbers as arrays, so the same seed gives
the same result bit for bit, with or without threads.
"""

from sampler.cftp import CFTPResult, cftp_sample
from sampler.compositions import SamplerConvergenceWarning, sample_compositions
from sampler.config import SamplerConfig
from sampler.distribution import CompositionDistribution, GroupStats
from sampler.ess import geyer_ess, indicator_ess
from sampler.gibbs import gibbs_chain, sample_step
from sampler.graph import DEFAULT_EPS, prepare_graph
from sampler.partition import partition_log_weight, swc_chain, swc_moves

__all__ = [
    "SamplerConvergenceWarning",
    "DEFAULT_EPS",
    "CFTPResult",
    "CompositionDistribution",
    "GroupStats",
    "SamplerConfig",
    "cftp_sample",
    "geyer_ess",
    "gibbs_chain",
    "indicator_ess",
    "partition_log_weight",
    "prepare_graph",
    "sample_compositions",
    "sample_step",
    "swc_chain",
    "swc_moves",
]
