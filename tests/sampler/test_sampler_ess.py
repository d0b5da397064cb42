"""ESS: Geyer's estimator against the two-state chain's analytic ESS; constant indicators."""

from __future__ import annotations

import numpy as np
import pytest

from sampler import geyer_ess, indicator_ess


def _two_state_chain(stay: float, n: int, rng: np.random.Generator) -> np.ndarray:
    flips = rng.random(n) >= stay
    return (np.cumsum(flips) % 2).astype(np.float64)


@pytest.mark.parametrize("stay", [0.5, 0.8, 0.95])
def test_two_state_chain_ess_is_n_one_minus_p_over_p(stay):
    # Symmetric two-state chain: lag-k autocorrelation (2p - 1)^k, ESS = N (1 - p) / p.
    rng = np.random.default_rng(int(stay * 100))
    n = 400_000
    x = _two_state_chain(stay, n, rng)
    expected = n * (1 - stay) / stay
    assert geyer_ess(x) == pytest.approx(expected, rel=0.06)
    assert geyer_ess(x, single_precision=True) == pytest.approx(geyer_ess(x), rel=1e-4)


def test_columns_are_independent_and_constants_are_nan():
    rng = np.random.default_rng(1)
    x = np.stack(
        [_two_state_chain(0.9, 50_000, rng), np.ones(50_000), _two_state_chain(0.5, 50_000, rng)],
        axis=1,
    )
    ess = geyer_ess(x)
    assert ess[0] == pytest.approx(geyer_ess(x[:, 0]))
    assert np.isnan(ess[1])
    assert ess[2] > 5 * ess[0]
    with pytest.raises(ValueError, match="at least 4"):
        geyer_ess(np.zeros(3))


def test_a_constant_indicator_counts_with_the_number_of_picks():
    rng = np.random.default_rng(2)
    hist = np.zeros((1000, 3), dtype=bool)
    hist[:, 1] = _two_state_chain(0.9, 1000, rng).astype(bool)
    hist[:, 2] = True
    picks = np.array([310, 330, 360])
    ess = indicator_ess(hist, picks)
    assert ess[0] == 310.0 and ess[2] == 360.0
    assert ess[1] == pytest.approx(geyer_ess(hist[:, 1].astype(float)))
    with pytest.raises(ValueError, match="expected"):
        indicator_ess(hist, picks[:2])


def test_thinning_by_less_than_the_correlation_time_keeps_the_estimate():
    rng = np.random.default_rng(3)
    x = _two_state_chain(0.995, 400_000, rng).astype(bool)[:, None]
    full = indicator_ess(x, np.array([0]))[0]
    thinned = indicator_ess(x, np.array([0]), thin=20)[0]
    assert thinned == pytest.approx(full, rel=0.1)
    assert full == pytest.approx(400_000 * 0.005 / 0.995, rel=0.15)
