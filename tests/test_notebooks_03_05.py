"""Notebooks 03-05 run headless in quick mode and report what the cached runs contain.

Uses the session's quick pipeline (``conftest.run_quick_notebooks``: notebooks 01 -> 05 once
per session, figures and numbers to ``figures/quick/``). Needs the FMU and the weather file.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from conftest import run_quick_notebooks

from cpbo_lite import analysis, config, mechanism, tuning, violations
from cpbo_lite.config import figures_dir
from cpbo_lite.engine import violation_kh
from cpbo_lite.numbers import section_name
from cpbo_lite.pbo import PBOSettings
from cpbo_lite.schedule import cheapest_daytime_price, effective_daytime_lower_c

pytestmark = pytest.mark.slow  # the quick pipeline: a few minutes for 03-05 on 2 cores

SIZE = config.run_sizes(quick=True)  # what the notebooks' QUICK runs use


@pytest.fixture(scope="module")
def numbers(weather_file):
    return run_quick_notebooks("05")


def quick_sweep(occupants, protocol=config.DEFAULT_PROTOCOL):
    """The notebooks' quick sweep of one protocol, through the notebooks' own helper."""
    sweep = tuning.notebook_sweeps(occupants, quick=True, protocols=(protocol,), n_workers=1)[protocol]
    assert sweep.computed == 0, "the notebooks should have cached every quick run"
    assert (sweep.n_seeds, sweep.n_days, sweep.pbo) == (SIZE.n_seeds, SIZE.n_days,
                                                        PBOSettings(grid_size=SIZE.grid_size))
    return sweep


def quick_runs(occupants, protocol=config.DEFAULT_PROTOCOL):
    """The runs of the notebooks' quick sweep."""
    return quick_sweep(occupants, protocol).runs


def quick_results(occupants, protocol=config.DEFAULT_PROTOCOL):
    """The day rows of the paper's comparison (the fair baseline and the tuners), without
    the reference policies and the setback baseline."""
    return quick_sweep(occupants, protocol).days


def section(numbers, base, protocol):
    name = section_name(base, protocol)
    assert name in numbers, f"the quick run recorded no {name!r} section"
    assert numbers[name]["protocol"] == protocol
    return numbers[name]


def test_figures_written(numbers):
    stems = ("fig3b_online_week", "fig4_energy_occupant", "fig5_comfort_boxplot",
             "comfort_mechanism", "fig6_context_theta2")  # fmt: skip
    for stem in stems:
        for ext in ("pdf", "png"):
            p = figures_dir(quick=True) / f"{stem}.{ext}"
            assert p.is_file() and p.stat().st_size > 1000, p


@pytest.mark.parametrize("protocol", config.PROTOCOLS)
def test_energy_numbers_are_those_of_the_cached_runs(numbers, protocol):
    e = section(numbers, "energy_occupant", protocol)
    days = quick_results(("energy",), protocol)
    assert e["grid_size"] == SIZE.grid_size and e["sweep_wall_s"] > 0
    imp = analysis.improvement_table(days, "energy")
    for m in ("pbo", "cpbo"):
        v = imp.loc[imp["method"] == m, "improvement_pct"]
        assert e[f"cost_reduction_{m}_pct"] == pytest.approx(v.mean())
        assert e[f"cost_reduction_{m}_max_pct"] == pytest.approx(v.max())
        assert e[f"cost_reduction_{m}_min_pct"] == pytest.approx(v.min())
        assert e[f"running_average_decreases_{m}"] in (0, 1)
        # weekdays' and weekends' reductions are those of the days' costs alone
        for kind, days_of in (("weekdays", [42, 43, 44, 45, 46]), ("weekends", [47, 48])):
            part = analysis.improvement_table(days[days["day"].isin(days_of)], "energy", (m,))
            assert e[f"cost_reduction_{kind}_{m}_pct"] == pytest.approx(
                part["improvement_pct"].mean())
    assert e["n_seeds"] == SIZE.n_seeds and e["n_days"] == SIZE.n_days
    assert e["baseline_cost_eur"] > 0 and e["mpc_fallbacks"] == 0


def test_the_protocols_differ_where_they_should(numbers):
    """Costs count every day under both protocols; the weekend is where they differ. Under
    the every-day protocol the baseline heats Saturday and Sunday as the occupant is there
    (BOPTEST's Tuesday-Friday setpoint), so its bill is above the occupied protocol's, whose
    baseline sets back; the every-day sweep's setback baseline is that same setback run, to
    the cent. Against a heated weekend the MPC, holding theta's daytime bounds, saves more
    than against the setback weekend of the occupied protocol (where both set back and the
    MPC may even cost more: from Sunday evening its horizon reaches Monday's 07:00 bound and
    it pre-heats in Sunday's cheap hours, what the baseline spends on Monday morning). What
    is asserted for the occupied protocol is that the weekdays' savings (20/15 C instead of
    22/19 C) carry the bill."""
    occ, every = (section(numbers, "energy_occupant", p) for p in ("occupied", "everyday"))
    assert every["baseline_cost_eur"] > occ["baseline_cost_eur"]
    setback = quick_sweep(("energy",), "everyday").setback_days
    assert set(setback["policy"]) == {"baseline-setback"}
    assert setback["cost_eur"].sum() == pytest.approx(occ["baseline_cost_eur"])
    for m in ("pbo", "cpbo"):
        assert occ[f"cost_reduction_{m}_pct"] > 0.0
        assert every[f"cost_reduction_weekends_{m}_pct"] > occ[f"cost_reduction_weekends_{m}_pct"]
        assert occ[f"cost_reduction_weekdays_{m}_pct"] > 0.0  # 20/15 C instead of 22/19 C
    c_occ, c_every = (section(numbers, "comfort_occupant", p) for p in ("occupied", "everyday"))
    assert c_occ["n_occupied_days"] == 5 and c_every["n_occupied_days"] == SIZE.n_days


def test_online_week_is_the_cached_runs_week(numbers):
    w = numbers["online_week"]
    assert w["seed"] == 0 and w["start_day"] == config.FIG3_START_DAY
    run = next(r for r in quick_runs(("energy",))
               if r.config.method == "cpbo" and r.config.seed == w["seed"])  # fmt: skip
    d = run.days.set_index("day")
    assert w["days"] == [x for x in d.index if x >= config.FIG3_START_DAY][: config.FIG3_DAYS]
    prev = None  # the previous occupied day's cost
    p_min = cheapest_daytime_price()
    for day in w["days"]:
        assert w[f"cost_d{day}_eur"] == pytest.approx(d.loc[day, "cost_eur"])
        if not w[f"occupied_d{day}"]:  # Saturday 47 and Sunday 48: no theta, no answer
            assert day % 7 >= 5
            assert w[f"theta1_d{day}"] is None and w[f"q_d{day}"] is None
            assert w[f"effective_lower_d{day}_c"] is None
            continue
        t1, t2 = w[f"theta1_d{day}"], w[f"theta2_d{day}"]
        assert w[f"effective_lower_d{day}_c"] == (t2 if t1 >= p_min else 20.0)
        if prev is not None:  # q_t = 1 iff the day cost no more than the previous occupied day
            assert w[f"q_d{day}"] == int(w[f"cost_d{day}_eur"] <= prev)
        prev = w[f"cost_d{day}_eur"]


@pytest.mark.parametrize("protocol", config.PROTOCOLS)
@pytest.mark.parametrize("occupant", ("energy", "comfort"))
def test_every_tuned_days_violations_are_recorded(numbers, protocol, occupant):
    """The violations of every day of every tuned run, recomputed from the cached steps with
    engine.violation_kh; the capacity part never exceeds the whole."""
    v = section(numbers, f"{occupant}_occupant_days", protocol)["violations"]
    runs = [r for r in quick_runs((occupant,), protocol) if r.config.learns]
    daily = []
    for r in runs:
        for _, g in r.steps.groupby("day"):
            daily.append(violation_kh(g["y_next_c"], g["lower_c"],
                                      np.full(len(g), r.config.mpc.upper_c)))  # fmt: skip
    assert v["n_days"] == len(daily) == len(runs) * SIZE.n_days and v["n_runs"] == len(runs)
    assert v["all"]["max_kh"] == pytest.approx(max(daily))
    assert v["all"]["median_kh"] == pytest.approx(np.median(daily))
    assert v["own"]["max_kh"] <= v["all"]["max_kh"] + 1e-9  # 1e-9: K h summed in floats
    assert v["days_above_own"] <= v["days_above"] and v["failed_solves"] == 0
    # the same computation on the same cached steps, through JSON as the notebook records it
    again = json.loads(json.dumps(violations.violation_numbers(violations.run_violations(runs))))
    assert v == again


@pytest.mark.parametrize("protocol", config.PROTOCOLS)
def test_the_day45_mechanism_is_searched_over_every_seed(numbers, protocol):
    m = section(numbers, "energy_occupant_days", protocol)["mechanism"]
    days = quick_results(("energy",), protocol)
    cpbo = days[days["method"] == "cpbo"]
    answers = analysis.exploration_answers(cpbo)
    assert m == analysis.exploration_numbers(answers)
    assert m["n_seeds"] == SIZE.n_seeds and m["answered_days"] == int(cpbo["q"].notna().sum())
    for _, a in answers[answers["mechanism"]].iterrows():  # the days it names show it
        prev = cpbo[(cpbo["seed"] == a["seed"]) & (cpbo["day"] == a["previous_day"])].iloc[0]
        assert a["q"] == 1 and prev["cost_eur"] > a["cost_eur"]
        assert effective_daytime_lower_c(prev["theta1"], prev["theta2"]) > a["lower_c"]


@pytest.mark.parametrize("protocol", config.PROTOCOLS)
def test_comfort_numbers_are_those_of_the_cached_runs(numbers, protocol):
    c = section(numbers, "comfort_occupant", protocol)
    days = quick_results(("comfort",), protocol)
    imp = analysis.improvement_table(days, "comfort")
    for m in ("pbo", "cpbo"):
        v = imp.loc[imp["method"] == m, "improvement_pct"].to_numpy()
        assert c[f"improvement_{m}_median_pct"] == pytest.approx(np.median(v))
        assert c[f"improvement_{m}_min_pct"] == pytest.approx(v.min())
        assert c[f"improvement_{m}_max_pct"] == pytest.approx(v.max())
    assert c["n_seeds"] == SIZE.n_seeds
    worse = analysis.seeds_worse_than_baseline(imp)
    assert c["seeds_worse_than_baseline"] == worse["pbo"]
    assert c["seeds_worse_than_baseline_cpbo"] == worse["cpbo"]
    track = analysis.theta2_tracking_error(days, "comfort")
    assert c["theta2_target_error_c"] == pytest.approx(track.to_dict())
    # -R_T^sum sums the occupied days only
    base = days[days["method"] == "baseline"]
    assert c["baseline_discomfort_sum"] == pytest.approx(base.loc[base["occupied"], "discomfort"].sum())


@pytest.mark.parametrize("occupant", ("energy", "comfort"))
@pytest.mark.parametrize("protocol", config.PROTOCOLS)
def test_the_mechanism_numbers_are_those_of_the_cached_runs(numbers, protocol, occupant):
    """The references, weekday and setback scores, masking and Monday effect that notebooks
    03 and 04 record, checked against the cached runs' rows directly where that is short."""
    rec = section(numbers, f"{occupant}_occupant", protocol)
    s = quick_sweep((occupant,), protocol)
    for k, v in mechanism.mechanism_numbers(s.days, s.reference_days, s.setback_days,
                                            occupant).items():  # fmt: skip
        if v is None or (isinstance(v, float) and math.isnan(v)):
            assert rec[k] is None, k  # recorded as missing
        elif isinstance(v, str):
            assert rec[k] == v, k
        else:
            assert rec[k] == pytest.approx(v), k
    col = analysis.LOSS_COLUMN[occupant]
    scored = (lambda d: d[d["occupied"]]) if occupant == "comfort" else (lambda d: d)

    def loss(rows):
        return float(scored(rows)[col].sum())

    base = loss(s.days[s.days["method"] == "baseline"])
    refs = s.reference_days
    scan = {f"{t:g}": loss(refs[refs["policy"] == f"fixed-{refs['theta1'].max():g}-{t:g}"])
            for t in SIZE.reference_theta2_c}  # fmt: skip
    assert rec["reference_loss"] == pytest.approx(scan)
    best = min(scan, key=scan.get)
    assert rec["best_constant_theta2_c"] == float(best)
    assert rec["best_constant_improvement_pct"] == pytest.approx(100 * (1 - scan[best] / base))
    rule = loss(refs[refs["method"] == "rule"])
    assert rec["rule_improvement_pct"] == pytest.approx(100 * (1 - rule / base))
    if rule < scan[best]:  # the learning share is (tuner - best) / (rule - best)
        tuned = s.days[s.days["method"] == "cpbo"]
        shares = [(loss(g) - scan[best]) / (rule - scan[best]) for _, g in tuned.groupby("seed")]
        assert rec["learning_share_cpbo_median"] == pytest.approx(np.median(shares))
    else:
        assert rec["learning_share_cpbo_median"] is None and rec["learning_share_note"]
    assert ("setback_weekend_share" in rec) == (protocol == "everyday")
    if occupant == "comfort" and protocol == "occupied":  # every occupied day is a weekday
        assert rec["weekday_improvement_cpbo_median_pct"] == pytest.approx(
            rec["improvement_cpbo_median_pct"])
    p = cheapest_daytime_price()
    occ = s.days[(s.days["method"] == "cpbo") & s.days["occupied"]]
    assert rec["theta1_masked_days_share_cpbo"] == pytest.approx(float((occ["theta1"] < p).mean()))
    mpc_mondays = pd.concat([s.days, refs]).query("method != 'baseline' and occupied")
    assert rec["monday_n_mondays"] == int((mpc_mondays["day"] % 7 == 0).sum())


@pytest.mark.parametrize("protocol", config.PROTOCOLS)
def test_mapping_numbers_and_nothing_recomputed(numbers, protocol):
    m = section(numbers, "context_mapping", protocol)
    runs = quick_runs(("energy", "comfort"), protocol)
    days = tuning.days_table(runs)
    maps = tuning.mapping_table(runs)
    seen = analysis.contexts_seen(days, "cpbo")
    assert m["z_seen_c"] == pytest.approx(list(seen))
    p_min = cheapest_daytime_price()
    for occ in ("comfort", "energy"):
        g = maps[(maps["method"] == "cpbo") & (maps["occupant"] == occ)]
        assert g["theta2"].between(*config.THETA2_BOUNDS_C).all()
        inside = g[g["z"].between(*seen)]
        share = float((inside["theta1"] >= p_min).mean())
        assert m[f"theta2_active_share_{occ}"] == pytest.approx(share)
        assert m["theta1_star_active_share"][occ] == pytest.approx(share)
        slope, why = analysis.active_slope(g, seen)
        if math.isfinite(slope):  # fitted over the active points only
            act = inside[inside["theta1"] >= p_min]
            assert m[f"theta2_slope_{occ}"] == pytest.approx(np.polyfit(act["z"], act["theta2"], 1)[0])
            z, line = analysis.active_line(g, seen, p_min)  # Fig. 6's line has that slope
            assert tuple(z) == seen and np.diff(line)[0] / np.diff(z)[0] == pytest.approx(slope)
        else:  # recorded as missing, with the reason
            assert m[f"theta2_slope_{occ}"] is None and "a slope needs 2" in why
            assert m[f"theta2_slope_{occ}_note"] == why
    assert m["runs_computed"] == 0  # 05 only reads the runs of 03 and 04 from the cache
