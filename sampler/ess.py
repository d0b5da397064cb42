"""Effective sample size (ESS) of the direct-connection indicators, Algorithm 2's stopping rule.

Estimator: Geyer's (1992) *initial monotone sequence* estimator on a single chain, with the
autocovariance computed by FFT — the estimator behind Stan's and ArviZ's ESS, here on one
unsplit chain without rank normalisation. With ``rho_t`` the normalised (biased, 1/N)
autocovariance, the pair sums
``G_k = rho_2k + rho_2k+1`` are summed while positive, made non-increasing, and
``ESS = N / tau`` with ``tau = -1 + 2 sum_k G_k``, capped at ``N log10 N`` as Stan does.

Constant indicators. A connection whose indicator never changed in the generated samples has
zero sample variance, so the autocorrelation estimator is undefined (ArviZ returns N, which makes
a min-ESS rule trivially true; returning 0 would block the rule until ``t_max``). Every time
Algorithm 1 picks that connection it draws it afresh from its full conditional, and every such
draw agreed with the current value; so a constant indicator counts with ESS equal to **the number
of times the chain picked it**. That grows only with real work (about N / E picks), never
exceeds N, and stops blocking once the connection has been re-drawn ``n_ess`` times.

For speed, the stopping rule observes the chain every ``max(1, E // 2)`` steps (see
:func:`indicator_ess`), which leaves the estimate essentially unchanged.
"""

from __future__ import annotations

import numpy as np
from scipy import fft

from sampler import _kernels


def geyer_ess(x: np.ndarray, single_precision: bool = False) -> np.ndarray:
    """Geyer initial-monotone-sequence ESS of each column of ``x``.

    Args:
        x: (N,) or (N, k) samples of one chain, N >= 4.
        single_precision: run the FFTs in float32 (about 3x faster; ample for indicators).

    Returns:
        (k,) float64 ESS per column (a scalar array for 1-D input). Constant columns give NaN.

    Raises:
        ValueError: fewer than 4 samples or non-finite values.
    """
    work = np.float32 if single_precision else np.float64
    arr = np.asarray(x, dtype=work)
    one_d = arr.ndim == 1
    if one_d:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"x has shape {np.shape(x)}, expected (N,) or (N, k)")
    n = arr.shape[0]
    if n < 4:
        raise ValueError(f"x has {n} samples; the ESS needs at least 4")
    if not np.all(np.isfinite(arr)):
        raise ValueError("x holds non-finite values")
    # Columns as contiguous rows: FFTs along the last axis are several times faster.
    centred = np.ascontiguousarray((arr - arr.mean(axis=0, dtype=np.float64).astype(work)).T)
    n_fft = fft.next_fast_len(2 * n, real=True)
    spec = fft.rfft(centred, n=n_fft, axis=1)
    acov = fft.irfft(spec.real**2 + spec.imag**2, n=n_fft, axis=1)[:, :n].astype(np.float64) / n
    var = acov[:, 0].copy()
    ess = np.full(var.shape[0], np.nan)
    ok = var > 0.0
    if ok.any():
        tau = np.maximum(_kernels._geyer_tau(np.ascontiguousarray(acov[ok])), 1.0 / np.log10(n))
        ess[ok] = n / tau
    return ess[0] if one_d else ess


def indicator_ess(history: np.ndarray, picks: np.ndarray, thin: int = 1) -> np.ndarray:
    """ESS of every connection indicator of a chain, with the constant-indicator rule above.

    Args:
        history: (N, E) bool states of one chain.
        picks: (E,) int number of times each connection was picked by Algorithm 1 while
            generating ``history``.
        thin: estimate the autocorrelations from every ``thin``-th state (see below).

    Returns:
        (E,) float64 ESS per connection, in units of independent samples.

    Thinning: an indicator can only change when its connection is picked, about once every E
    steps, so its autocorrelation time is at least of order E steps and observing the chain
    every ``thin <= E / 2`` steps loses almost no information; the ESS of the thinned series
    estimates the ESS of the whole series from below, and costs ``thin`` times less.
    An indicator constant in the observed series counts with ESS ``picks``.

    Raises:
        ValueError: mismatched shapes or ``thin < 1``.
    """
    hist = np.asarray(history, dtype=np.bool_)
    picks = np.asarray(picks)
    if hist.ndim != 2 or picks.shape != (hist.shape[1],):
        raise ValueError(
            f"history has shape {hist.shape} and picks {picks.shape}; expected (N, E) and (E,)"
        )
    if isinstance(thin, bool) or not isinstance(thin, int) or thin < 1:
        raise ValueError(f"thin={thin!r} must be a positive integer")
    observed = hist[::thin]
    n, e_count = observed.shape
    out = picks.astype(np.float64).copy()
    if n < 4:
        return np.zeros(e_count)
    varying = observed.any(axis=0) & ~observed.all(axis=0)
    if varying.any():
        out[varying] = geyer_ess(observed[:, varying], single_precision=True)
    return out
