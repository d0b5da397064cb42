"""Fitting the seeing pose utility: the mixture likelihood recovers known weights."""

import numpy as np
import pytest

from experiments.train.pose_utility import choose_min_value, fit_mixture, main, mixture_prediction


def test_the_mixture_fit_recovers_the_utility_behind_simulated_outcomes():
    rng = np.random.default_rng(0)
    n = 3000
    # Each attempt: one object holding the patch (existence 1) or two (existences e, 1 - e).
    two = rng.random(n) < 0.5
    attempt = np.concatenate([np.arange(n), np.flatnonzero(two)])
    e1 = np.where(two, rng.uniform(0.2, 0.8, n), 1.0)
    existence = np.concatenate([e1, 1.0 - e1[two]])
    x = rng.normal(size=(len(attempt), 2))
    u = 1.0 / (1.0 + np.exp(-(x @ np.array([2.0, -1.0]) + 0.5)))
    p = mixture_prediction(u, existence, attempt, n)
    y = (rng.random(n) < p).astype(np.float64)
    w, b = fit_mixture(x, existence, attempt, y, np.ones(n, bool), l2=0.0)
    assert w == pytest.approx([2.0, -1.0], abs=0.15) and b == pytest.approx(0.5, abs=0.15)
    again = fit_mixture(x, existence, attempt, y, np.ones(n, bool), l2=0.0)
    assert np.array_equal(again[0], w) and again[1] == b  # deterministic
    # Attempts left out of the fit do not move it.
    fitted = np.arange(n) < n // 2
    y_other = np.where(fitted, y, 1.0 - y)
    half = fit_mixture(x, existence, attempt, y_other, fitted, l2=0.0)
    assert np.array_equal(half[0], fit_mixture(x, existence, attempt, y, fitted, l2=0.0)[0])


def test_min_value_is_the_largest_value_below_which_at_most_five_percent_moved():
    prob = np.array([0.01, 0.02, 0.03, 0.2, 0.5, 0.9])
    moved = np.array([0, 0, 0, 1, 1, 1])
    assert choose_min_value(prob, moved) == 0.03


@pytest.mark.parametrize("args", [["--scenes", "0"], ["--shard", "2/2"], ["--preset", "real"]])
def test_bad_arguments_are_refused(args, capsys):
    with pytest.raises(SystemExit):
        main(["--data", "unused", *args])
