"""The learner on the stand-in utility (:mod:`cpbo_lite.standin`) and the learning share
(:func:`cpbo_lite.mechanism.learning_share`), on synthetic contexts of a few days."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cpbo_lite import config, mechanism, occupants, standin
from cpbo_lite.inputs import price_shape_mapped
from cpbo_lite.occupants import ADAPTIVE_WEIGHT, ppd_percent
from cpbo_lite.pbo import PBOSettings
from cpbo_lite.schedule import cheapest_daytime_price

MONDAY = config.TUNING_START_DAY  # day 42 = week 6's Monday (day 0 is a Monday)
T1_MAX = config.THETA1_BOUNDS_EUR_PER_KWH[1]
#: A small grid keeps a tuner run to a few tens of milliseconds.
SMALL = dataclasses.replace(PBOSettings(), grid_size=6)


def _ctx(z, protocol="occupied"):
    """Weekdays from MONDAY on with contexts ``z`` (at most 5 so that all are occupied)."""
    return standin.Contexts(days=np.arange(MONDAY, MONDAY + len(z)), z_c=np.array(z, float),
                            protocol=protocol)  # fmt: skip


def _daytime_hourly_prices():
    """The 12 hourly prices that decide the bounds of 07:00-19:00 [EUR/kWh], hours 7..18."""
    return price_shape_mapped()[int(config.DAYTIME_START_H) : int(config.DAYTIME_END_H)]


@pytest.mark.parametrize("theta2", [20.0, 23.5, 26.0])
def test_standin_temperature_is_theta2_where_it_acts_and_20_where_the_price_masks_it(theta2):
    # theta1 at the top of Theta1: every daytime price is at or below it, theta2 everywhere
    assert standin.daytime_mean_c((T1_MAX, theta2), MONDAY) == pytest.approx(theta2, abs=1e-12)
    # below the cheapest daytime price theta2 never acts: the 20 degC high-price bound
    below = cheapest_daytime_price() - 1e-4
    assert standin.daytime_mean_c((below, theta2), MONDAY) == pytest.approx(20.0, abs=1e-12)
    # in between: theta2 in the hours whose price is at or below theta1, counted by hand
    prices = _daytime_hourly_prices()
    t1 = float(np.sort(prices)[5])  # six of the twelve hours admit theta2
    share = np.mean(prices <= t1)
    assert 0 < share < 1
    want = share * theta2 + (1 - share) * config.HIGH_PRICE_LOWER_BOUND_C
    assert standin.daytime_mean_c((t1, theta2), MONDAY) == pytest.approx(want, abs=1e-12)
    # without masking (the counterfactual) theta2 itself, whatever theta1
    assert standin.daytime_mean_c((below, theta2), MONDAY, masking=False) == theta2


def test_a_day_without_occupied_hours_is_refused():
    saturday = MONDAY + 5
    with pytest.raises(ValueError, match="no occupied hours"):
        standin.daytime_mean_c((T1_MAX, 22.0), saturday, "occupied")
    assert standin.daytime_mean_c((T1_MAX, 22.0), saturday, "everyday") == pytest.approx(22.0)
    with pytest.raises(ValueError, match="occupied days"):
        standin.Contexts(days=np.array([MONDAY, saturday]), z_c=np.zeros(2), protocol="occupied")


def test_day_discomfort_is_the_occupants_ppd_plus_the_adaptive_term():
    z, t = 2.0, 23.0
    want = float(ppd_percent(t)) + ADAPTIVE_WEIGHT * (t - (z + 20.0)) ** 2
    assert standin.day_discomfort(t, z, MONDAY) == pytest.approx(want, rel=1e-12)


def test_rule_beats_every_constant_and_the_shares_of_the_references_are_one_and_zero():
    ctx = _ctx([-3.0, 0.5, 2.0, 4.0, 6.5])
    refs = standin.references(ctx, scan_c=(20.0, 22.0, 24.0, 26.0))
    assert refs.best_constant_loss == min(refs.constant_losses.values())
    assert refs.rule_loss < refs.best_constant_loss  # the rule tracks z + 20, a constant cannot
    rule_days = standin.policy_losses(T1_MAX, occupants.theta2_target_c(ctx.z_c), ctx)
    const_days = standin.policy_losses(T1_MAX, np.full(5, refs.best_constant_c), ctx)
    share = mechanism.learning_share
    assert share(rule_days.sum(), refs.best_constant_loss, refs.rule_loss) == pytest.approx(1.0)
    assert share(const_days.sum(), refs.best_constant_loss, refs.rule_loss) == pytest.approx(0.0)
    half = 0.5 * (refs.rule_loss + refs.best_constant_loss)
    np.testing.assert_allclose(
        share(np.array([half, 2 * refs.best_constant_loss]), refs.best_constant_loss,
              refs.rule_loss),
        [0.5, refs.best_constant_loss / (refs.rule_loss - refs.best_constant_loss)],
    )  # fmt: skip
    # (twice the best constant's loss gives a negative share: worse than the best constant)
    # masking at the bottom of Theta1 holds 20 degC every day: the rule gains nothing there
    low = standin.policy_losses(config.THETA1_BOUNDS_EUR_PER_KWH[0],
                                occupants.theta2_target_c(ctx.z_c), ctx)  # fmt: skip
    np.testing.assert_allclose(low, standin.policy_losses(T1_MAX, np.full(5, 20.0), ctx))


def test_learning_share_with_a_zero_denominator_is_a_clear_error():
    with pytest.raises(ValueError, match="reference_loss equals constant_loss"):
        mechanism.learning_share(5.0, 3.0, 3.0)
    with pytest.raises(ValueError, match="finite"):
        mechanism.learning_share(np.nan, 3.0, 1.0)


def test_the_answers_are_the_true_comparisons_of_j():
    ctx = _ctx([-2.0, 1.0, 3.0, 5.0, 0.0])
    for contextual, masking in [(True, True), (False, False)]:
        run = standin.run_tuner(SMALL, ctx, contextual=contextual, seed=3, masking=masking)
        assert run.q[0] is None and len(run.q) == 5
        # q_t = 1[J_t >= J_{t-1}] with J = -d: today preferred when its discomfort is lower
        want = [int(-a >= -b) for a, b in zip(run.d[1:], run.d[:-1], strict=True)]
        assert list(run.q[1:]) == want
        for th, t_ave, d, day, z in zip(run.theta, run.t_ave_c, run.d, ctx.days, ctx.z_c,
                                           strict=True):
            assert t_ave == standin.daytime_mean_c(th, int(day), masking=masking)
            assert d == standin.day_discomfort(t_ave, z, int(day))
        assert run.loss == pytest.approx(run.d.sum())


def test_same_seed_gives_the_same_numbers_and_the_table_summarises_the_seeds():
    ctx = _ctx([-1.0, 2.0, 4.0, 3.0])
    a = standin.run_seeds(SMALL, ctx, seeds=[0, 1])
    b = standin.run_seeds(SMALL, ctx, seeds=[0, 1])
    assert a.equals(b)
    assert a["loss"].iloc[0] != a["loss"].iloc[1]  # the seeds draw different theta_0
    variants = [standin.Variant("v", SMALL), standin.Variant("v off", SMALL, masking=False)]
    table = standin.standin_table(ctx, variants, seeds=[0, 1])
    row = table.iloc[0]
    assert row["improvement_median"] == pytest.approx(a["improvement_pct"].median())
    assert row["share_median"] == pytest.approx(a["learning_share"].median())
    assert row["n_seeds"] == 2 and row["n_days"] == 4
    assert "references, masking off" in standin.format_table(table)


def test_standard_variants_keep_the_default_settings_and_pair_each_with_masking_off():
    base = dataclasses.replace(PBOSettings(), beta0=1.7, beta_growth="constant")
    vs = standin.standard_variants(44, base)
    assert vs[0].settings == base and vs[0].contextual and vs[0].masking
    assert {v.masking for v in vs} == {True, False}
    assert [v.name for v in vs if v.masking] == [v.name for v in vs if not v.masking]
    sqrt = next(v.settings for v in vs if v.name.startswith("beta 0.5"))
    assert (sqrt.beta_growth, sqrt.beta0) == ("sqrt", 0.5)


def test_tuning_contexts_are_the_weather_files_daily_means_on_the_occupied_days(weather_file):
    from cpbo_lite.inputs import read_weather

    occ, every = standin.tuning_contexts("occupied"), standin.tuning_contexts("everyday")
    assert occ.days.size == 44 and every.days.size == config.TUNING_DAYS == 60
    w = read_weather(weather_file)
    t = w.index.to_numpy(float)
    for day, z in zip(every.days[:3], every.z_c[:3], strict=True):
        steps = day * config.DAY_S + config.STEP_S * np.arange(config.STEPS_PER_DAY)
        want = np.interp(steps, t, w["TDryBul"].to_numpy(float)).mean() - config.T0_K
        assert z == pytest.approx(want, abs=1e-9)  # one interpolation, summed in two orders
    np.testing.assert_array_equal(occ.z_c, every.z_c[np.isin(every.days, occ.days)])
