"""The paper's claims: each criterion holds on a small synthetic run and fails when the number
it reads moves; missing numbers read "not evaluated"; the reports read the one evaluation."""

from __future__ import annotations

import copy
from collections.abc import Callable

import pytest

from cpbo_lite import claims, report, reproduction


def _violations() -> dict:
    """A violations record (cpbo_lite.violations.violation_numbers) of tuned days on which the
    MPC's own violations are small: large ones all at the heating capacity."""
    return {"n_runs": 16, "n_days": 960, "above_kh": 1.0, "percentile": 95.0,
            "all": {"median_kh": 0.02, "high_kh": 20.0, "max_kh": 50.0, "share_above_kh": 0.2},
            "own": {"median_kh": 0.01, "high_kh": 0.4, "max_kh": 1.5, "share_above_kh": 0.01},
            "capacity_share": 0.95, "days_above": 192, "days_above_own": 10,
            "failed_solves": 0,
            "worst": {"method": "cpbo", "seed": 4, "day": 57, "violation_kh": 50.0,
                      "capacity_kh": 50.0, "max_lower_c": 26.0}}  # fmt: skip


def holding() -> dict:
    """A synthetic numbers.json on which every claim holds."""
    return {
        "calibration": {"rmse_tzon_29_37_k": 0.13},
        "system_identification": {"mae_train_c": 0.20, "mae_test_c": 0.36,
                                  "mae_one_step_test_c": 0.03},
        "mpc_validation": {"cost_saving_pct": 20.0, "week_cost_eur": 1000.0,
                           "baseline_week_cost_eur": 1250.0, "fallbacks": 0,
                           "violation_kh": 1.0, "settings": {"days": 7}},
        "energy_occupant": {
            "protocol": "occupied", "n_seeds": 8, "n_days": 60,
            "cost_reduction_pbo_pct": 18.0, "cost_reduction_pbo_max_pct": 20.0,
            "cost_reduction_pbo_min_pct": 16.0, "cost_reduction_cpbo_pct": 17.5,
            "cost_reduction_cpbo_max_pct": 19.5, "cost_reduction_cpbo_min_pct": 15.5,
            "theta_last_week_mean": {"theta1": {"pbo": 0.093, "cpbo": 0.094},
                                     "theta2": {"pbo": 23.0, "cpbo": 22.4}},
            "running_average_decreases_baseline": 1, "running_average_decreases_pbo": 1,
            "running_average_decreases_cpbo": 1,
        },
        "comfort_occupant": {
            "protocol": "occupied", "n_seeds": 8, "n_days": 60,
            "improvement_cpbo_max_pct": 25.0, "improvement_cpbo_min_pct": 15.0,
            "improvement_cpbo_mean_pct": 20.0, "improvement_cpbo_median_pct": 20.0,
            "improvement_pbo_max_pct": 30.0, "improvement_pbo_min_pct": -30.0,
            "improvement_pbo_mean_pct": 5.0, "improvement_pbo_median_pct": 10.0,
            "seeds_worse_than_baseline": 3, "seeds_worse_than_baseline_cpbo": 0,
        },
        "context_mapping": {
            "protocol": "occupied", "cheapest_daytime_price_eur_per_kwh": 0.0982,
            "adaptive_target_slope": 0.6, "theta2_slope_comfort": 0.4,
            "theta2_slope_energy": 0.05, "z_seen_c": [-4.0, 9.0],
            "theta2_active_share_energy": 0.1, "theta2_active_share_comfort": 0.6,
        },
        "energy_occupant_days": {"protocol": "occupied", "violations": _violations(),
                                 "mechanism": {
                                     "n_seeds": 8, "answered_days": 300, "prefer_today_days": 150,
                                     "mechanism_days": 2, "seeds_with_mechanism": [1, 5],
                                     "example_day": 45, "example_day_answered": 8,
                                     "example_day_prefer_today": 4, "example_day_seeds": []}},
        "comfort_occupant_days": {"protocol": "occupied", "violations": _violations()},
        "online_week": {"seed": 0, "start_day": 43, "q_d45": 1, "cost_d44_eur": 150.0,
                        "cost_d45_eur": 120.0, "effective_lower_d43_c": 20.0,
                        "effective_lower_d44_c": 23.0, "effective_lower_d45_c": 20.0},
    }  # fmt: skip


def verdicts(numbers: dict, protocol: str = "occupied") -> dict[str, claims.Verdict]:
    return {v.claim.key: v for v in claims.evaluate(numbers, protocol)}


def _set(section: str, key: str, value, *path: str) -> Callable[[dict], None]:
    def change(n: dict) -> None:
        d = n[section]
        for p in path:
            d = d[p]
        d[key] = value

    return change


def _both(*changes: Callable[[dict], None]) -> Callable[[dict], None]:
    def change(n: dict) -> None:
        for c in changes:
            c(n)

    return change


#: For each claim, changes of the synthetic run that make it fail (each on its own).
FAILING: dict[str, list[Callable[[dict], None]]] = {
    "arx_train_mae": [_set("system_identification", "mae_train_c", 0.40),
                      _set("system_identification", "mae_train_c", 0.05)],
    "arx_test_mae": [_set("system_identification", "mae_test_c", 0.45),
                     _set("calibration", "rmse_tzon_29_37_k", 0.05)],
    "mpc_cheaper": [_set("mpc_validation", "cost_saving_pct", -1.0)],
    "mpc_constraints": [_set("mpc_validation", "violation_kh", 7 * 24 * 0.05),
                        _set("mpc_validation", "fallbacks", 1),
                        # the MPC's own violation on one day in twenty beyond 24 h x 0.03 K
                        _set("energy_occupant_days", "high_kh", 0.8, "violations", "own"),
                        _set("comfort_occupant_days", "failed_solves", 2, "violations"),
                        _set("system_identification", "mae_one_step_test_c", 0.01)],
    "tuners_below_baseline": [_set("energy_occupant", "cost_reduction_cpbo_min_pct", -0.5)],
    "energy_up_to_18_6": [_both(_set("energy_occupant", "cost_reduction_pbo_max_pct", 25.0),
                                _set("energy_occupant", "cost_reduction_pbo_min_pct", 24.0)),
                          _set("energy_occupant", "cost_reduction_cpbo_max_pct", 16.0)],
    "energy_tuners_close": [_set("energy_occupant", "cost_reduction_cpbo_pct", 10.0)],
    "energy_lowest_threshold": [_set("energy_occupant", "cpbo", 0.099,
                                     "theta_last_week_mean", "theta1")],
    "running_average_decreases": [_set("energy_occupant", "running_average_decreases_pbo", 0)],
    "comfort_up_to_23": [_both(_set("comfort_occupant", "improvement_cpbo_max_pct", 45.0),
                               _set("comfort_occupant", "improvement_cpbo_min_pct", 40.0))],
    "cpbo_beats_baseline": [_set("comfort_occupant", "improvement_cpbo_mean_pct", -1.0),
                            _set("energy_occupant", "cost_reduction_cpbo_min_pct", -1.0),
                            # below zero by more than two standard errors of the mean
                            _both(_set("comfort_occupant", "improvement_cpbo_mean_pct", -6.0),
                                  _set("comfort_occupant", "improvement_cpbo_sem_pct", 2.0))],
    "pbo_worse_in_several": [_set("comfort_occupant", "seeds_worse_than_baseline", 1)],
    "pbo_more_variable": [_both(_set("comfort_occupant", "improvement_pbo_max_pct", 21.0),
                                _set("comfort_occupant", "improvement_pbo_min_pct", 19.0))],
    "cpbo_beats_pbo": [_set("comfort_occupant", "improvement_pbo_median_pct", 25.0)],
    "theta2_flat_energy": [_set("context_mapping", "theta2_slope_energy", -0.2)],
    "theta2_rises_comfort": [_set("context_mapping", "theta2_slope_comfort", 0.1),
                             _set("context_mapping", "adaptive_target_slope", 2.0)],
    "day45_example": [_set("energy_occupant_days", "mechanism_days", 0, "mechanism")],
    "context_range": [_set("context_mapping", "z_seen_c", [-12.0, 9.0])],
    "eight_runs_two_months": [_set("comfort_occupant", "n_seeds", 2)],
}  # fmt: skip


def test_every_claim_has_a_failing_case():
    assert set(FAILING) == {c.key for c in report.CLAIMS} == set(claims.CRITERIA)


def test_every_claim_holds_on_the_synthetic_run():
    bad = {k: (v.verdict, v.measured) for k, v in verdicts(holding()).items()
           if v.verdict != claims.HOLDS}  # fmt: skip
    assert bad == {}


@pytest.mark.parametrize(
    ("key", "case"), [(k, i) for k, cs in FAILING.items() for i in range(len(cs))]
)
def test_a_claim_fails_when_its_number_moves(key: str, case: int):
    n = holding()
    FAILING[key][case](n)
    v = verdicts(n)[key]
    assert v.verdict == claims.FAILS, v.measured
    assert v.measured  # the measured reason is said


@pytest.mark.parametrize("key", sorted(FAILING))
def test_a_claim_without_its_numbers_is_not_evaluated(key: str):
    """Dropping every section the claim reads leaves it not evaluated, naming what is missing."""
    n = holding()
    for s in _sections_read(key):
        m = copy.deepcopy(n)
        del m[s]
        v = verdicts(m)[key]
        assert v.verdict == claims.NOT_EVALUATED and s in v.measured


def _sections_read(key: str) -> set[str]:
    """The sections a claim reads: those whose removal changes its verdict's text."""
    base = verdicts(holding())[key].measured
    out = set()
    for s in holding():
        m = holding()
        del m[s]
        if verdicts(m)[key].measured != base:
            out.add(s)
    assert out, f"claim {key} reads no section"
    return out


def test_an_undefined_number_says_why():
    n = holding()
    n["context_mapping"]["theta2_slope_energy"] = None
    n["context_mapping"]["theta2_slope_energy_reason"] = "fewer than 2 points where theta2 acts"
    v = verdicts(n)["theta2_flat_energy"]
    assert v.verdict == claims.NOT_EVALUATED
    assert "undefined" in v.measured and "fewer than 2 points" in v.measured


def test_a_section_of_the_other_protocol_is_not_read_as_this_one():
    n = holding()
    n["energy_occupant"]["protocol"] = "everyday"
    v = verdicts(n)["energy_tuners_close"]
    assert v.verdict == claims.NOT_EVALUATED and "protocol 'everyday'" in v.measured


def test_the_every_day_protocol_reads_the_twins():
    n = holding()
    for s in report.TWINNED_SECTIONS:
        twin = copy.deepcopy(n[s])
        twin["protocol"] = "everyday"
        n[s + "_everyday"] = twin
    n["comfort_occupant_everyday"]["seeds_worse_than_baseline"] = 0
    every = verdicts(n, "everyday")
    assert every["pbo_worse_in_several"].verdict == claims.FAILS
    assert verdicts(n)["pbo_worse_in_several"].verdict == claims.HOLDS
    # claims on protocol-independent sections are the same under both
    assert every["arx_test_mae"].verdict == claims.SAME
    # the mechanism is searched in each protocol's runs
    n["energy_occupant_days_everyday"]["mechanism"]["mechanism_days"] = 0
    assert every["day45_example"].verdict == claims.HOLDS
    assert verdicts(n, "everyday")["day45_example"].verdict == claims.FAILS
    del n["energy_occupant_everyday"]
    assert verdicts(n, "everyday")["energy_tuners_close"].verdict == claims.NOT_EVALUATED


def test_reports_read_the_one_evaluation(tmp_path):
    n = holding()
    FAILING["comfort_up_to_23"][0](n)
    text = reproduction.claims_table(n)
    assert text.count("**does not hold**") == 1 and "`comfort_up_to_23`" in text
    assert "1 does not" in reproduction.summary_sentence(n)
    nb = reproduction.notebook_markdown(n, "04_comfort_occupant")
    assert "up to 23 %" in nb and claims.FAILS in nb and "`arx_train_mae`" not in nb
    assert "`mpc_constraints`" in nb  # judged on notebook 04's tuned days too
    with pytest.raises(ValueError, match="no claim"):
        reproduction.notebook_markdown(n, "99_nothing")
    p = reproduction.write_markdown(n, tmp_path / "R.md")
    body = p.read_text()
    assert text in body and "## Both protocols side by side" in body
    assert "Fig. 3 reads two ways" in body


#: Cases the run cannot decide: the seeds spread at least as wide as the claimed number, so
#: a best seed at 0 % (no improvement at all) would be "within the tolerance" too.
UNDECIDED: dict[str, list[Callable[[dict], None]]] = {
    "comfort_up_to_23": [_both(_set("comfort_occupant", "improvement_cpbo_max_pct", 18.0),
                               _set("comfort_occupant", "improvement_cpbo_min_pct", -37.0))],
    "energy_up_to_18_6": [_both(_set("energy_occupant", "cost_reduction_cpbo_max_pct", 19.0),
                                _set("energy_occupant", "cost_reduction_cpbo_min_pct", 0.0))],
    # a mean within two standard errors of zero: the seeds cannot tell its sign
    "cpbo_beats_baseline": [_both(_set("comfort_occupant", "improvement_cpbo_mean_pct", 0.2),
                                  _set("comfort_occupant", "improvement_cpbo_sem_pct", 10.0)),
                            _both(_set("comfort_occupant", "improvement_cpbo_mean_pct", -6.0),
                                  _set("comfort_occupant", "improvement_cpbo_sem_pct", 9.0))],
}  # fmt: skip


@pytest.mark.parametrize(
    ("key", "case"), [(k, i) for k, cs in UNDECIDED.items() for i in range(len(cs))]
)
def test_a_claim_is_undecided_when_the_seeds_spread_more_than_it_claims(key: str, case: int):
    n = holding()
    UNDECIDED[key][case](n)
    v = verdicts(n)[key]
    assert v.verdict == claims.UNDECIDED, v.measured
    assert "undecided: the seeds spread over" in v.measured
    text = reproduction.summary_sentence(n)
    assert "1 is undecided" in text and f"`{key}`" in text.split("Undecided:")[1]
    assert "*undecided*" in reproduction.claims_table(n)


def test_an_undecided_part_does_not_hide_a_failing_one():
    n = holding()
    UNDECIDED["energy_up_to_18_6"][0](n)  # contextual PBO: undecided
    _set("energy_occupant", "cost_reduction_pbo_max_pct", 30.0)(n)  # static PBO: fails
    _set("energy_occupant", "cost_reduction_pbo_min_pct", 29.0)(n)
    assert verdicts(n)["energy_up_to_18_6"].verdict == claims.FAILS
