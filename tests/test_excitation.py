"""Randomised bang-bang excitation: bounds override the randomness, toggling rate, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from cpbo_lite.excitation import ExcitationSettings, RandomBangBang


def test_bounds_override_randomness():
    ctrl = RandomBangBang(ExcitationSettings(lower_c=19.0, upper_c=24.0, toggle_probability=1.0))
    # toggle_probability 1 would flip every step in the band; outside the band it must not
    assert all(ctrl(25.0) == 0.0 for _ in range(50))
    assert all(ctrl(18.0) == 1.0 for _ in range(50))
    seq = [ctrl(21.0) for _ in range(6)]
    assert seq == [0.0, 1.0, 0.0, 1.0, 0.0, 1.0]  # flips from "on" every step


def test_toggle_rate_matches_probability():
    p, n = 0.15, 20_000
    ctrl = RandomBangBang(ExcitationSettings(toggle_probability=p, seed=3))
    u = np.array([ctrl(21.5) for _ in range(n)])
    rate = np.mean(u[1:] != u[:-1])
    # binomial standard error sqrt(p(1-p)/n) = 0.0025; the band is 4 of them
    assert abs(rate - p) < 0.01
    assert set(np.unique(u)) == {0.0, 1.0}


def test_seeded_and_reset_reproducible():
    temps = np.random.default_rng(0).uniform(18, 25, 500)
    s = ExcitationSettings(seed=11)
    c1, c2 = RandomBangBang(s), RandomBangBang(s)
    a = [c1(t) for t in temps]
    b = [c2(t) for t in temps]
    assert a == b
    c1.reset()
    assert [c1(t) for t in temps] == a
    other = RandomBangBang(ExcitationSettings(seed=12))
    assert [other(t) for t in temps] != a


def test_keeps_a_first_order_zone_in_band():
    """On a first-order zone the controller holds the temperature near [lower, upper]."""
    s = ExcitationSettings(lower_c=19.0, upper_c=24.0, toggle_probability=0.15, seed=1)
    ctrl = RandomBangBang(s)
    y, ys, us = 21.0, [], []
    for _ in range(5000):
        u = ctrl(y)
        # tau = 10 steps; valve on drives towards 30 C, off towards 10 C
        y += 0.1 * ((10.0 + 20.0 * u) - y)
        ys.append(y)
        us.append(u)
    ys = np.asarray(ys)
    # one step beyond a bound moves at most 0.1 * 20 K = 2 K... in practice far less
    assert ys.min() > s.lower_c - 1.2 and ys.max() < s.upper_c + 1.2
    # and it genuinely excites: both valve states well represented, wide temperature range
    assert 0.2 < np.mean(us) < 0.8
    assert ys.max() - ys.min() > 4.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lower_c": 24.0, "upper_c": 20.0}, "lower_c must be < upper_c"),
        ({"toggle_probability": 1.5}, r"toggle_probability must be in \[0, 1\]"),
        ({"lower_c": float("nan")}, "finite"),
    ],
)
def test_settings_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ExcitationSettings(**kwargs)


def test_nan_temperature_is_an_error():
    with pytest.raises(ValueError, match="zone_temperature_c"):
        RandomBangBang()(float("nan"))
