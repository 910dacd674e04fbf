"""The study's ablations of the comfort result (notebook 06): which of the artifact's choices
drive contextual PBO's improvement over the baseline.

Each *variant* changes one thing of the default run of contextual PBO (:data:`TUNER`) and is
run over the same seeds for both occupants, under the protocols where it applies:

* (a) the confidence-set width β: the tuner's default (the paper's one constant β) against
  β0·√(t + 1) (:func:`cpbo_lite.choices.sqrt_beta_variant`), both protocols;
* (b) when θ is proposed: in the morning of each occupied day (the default, the paper's
  Algorithm 1) against the evening before, at the end of the previous occupied day's
  occupied hours (``RunConfig.theta_timing = "evening"``), so that Sunday night's look-ahead
  into Monday uses Monday's θ and not Friday's; occupied protocol only (under the every-day
  protocol no weekend separates two occupied days). The Monday effect
  (:func:`cpbo_lite.mechanism.monday_effect`) is measured before and after;
* (c) a counterfactual, never a default: Θ1 restricted to the daytime prices
  [cheapest daytime price, highest daytime price] (:func:`daytime_theta_bounds`), so that θ2
  acts at every θ1 the tuner may propose (with the paper's Θ1, θ2 acts only at θ1 at or
  above the cheapest daytime price). The run's one Θ (``PBOSettings.theta_bounds``) is given
  to the MPC too; both protocols;
* (d) the learner alone on a stand-in utility without the building (:func:`standin_rows`,
  the table of :mod:`cpbo_lite.standin`).

Every row of the table (:func:`ablation_row`) gives, over the seeds, the median and the
spread (interquartile range, min and max) of the improvement over the baseline of the same
protocol [%] (:func:`cpbo_lite.analysis.improvement_table`), and the learning share
(tuner - best constant) / (rule - best constant) on the losses -R_T^sum, against the
reference policies of the same protocol (:func:`cpbo_lite.tuning.reference_configs`: the
best of the constant θ2 scan at θ1 = max Θ1, and the rule θ2 = clip(z + 20, 20, 26) degC).
The learning share and the Monday effect are :mod:`cpbo_lite.mechanism`'s. The references
run on the paper's Θ: their θ1 = max Θ1 is also the highest daytime price, and
the MPC uses Θ only to check θ, so they are the same controllers as those of variant (c).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from . import analysis, config, runstore, schedule, standin, tuning
from .choices import sqrt_beta_variant
from .mechanism import learning_share, monday_effect, reference_numbers
from .occupants import OCCUPANT_KINDS
from .pbo import PBOSettings
from .report import ABLATION_FINDINGS
from .study import StudySizes, bootstrap_ci

#: The occupants of every row.
OCCUPANTS: tuple[str, ...] = OCCUPANT_KINDS
#: The tuner every ablation varies: contextual PBO, whose comfort result the ablations explain.
TUNER: str = "cpbo"
#: The columns of the Monday effect (:func:`cpbo_lite.mechanism.monday_effect`): Monday's
#: daytime mean temperature below the Tuesday-Friday trend [K], a regression over the Mondays
#: of their daytime mean on Monday's own daytime bound and on the previous occupied day's
#: (Friday's) [K per K], and the Mondays in each.
MONDAY_COLUMNS: tuple[str, ...] = ("offset_k", "own_k_per_k", "previous_k_per_k", "n_mondays",
                                   "n_mondays_with_previous")


# --------------------------------------------------------------------------------------
# the variants
# --------------------------------------------------------------------------------------
def daytime_price_range(step_s: float = config.STEP_S) -> tuple[float, float]:
    """The lowest and the highest price [EUR/kWh] that decide a daytime bound in a day
    (:func:`cpbo_lite.schedule.daytime_prices`)."""
    p = schedule.daytime_prices(step_s)
    return float(p.min()), float(p.max())


def daytime_theta_bounds(theta_bounds: config.ThetaBounds) -> config.ThetaBounds:
    """Θ with Θ1 restricted to the daytime prices (:func:`daytime_price_range`, within
    ``theta_bounds``' Θ1) and Θ2 unchanged: the counterfactual Θ of ablation (c). A
    ValueError when the two ranges do not overlap."""
    (lo1, hi1), theta2 = config.check_theta_bounds(theta_bounds)
    lo, hi = daytime_price_range()
    lo, hi = max(lo, lo1), min(hi, hi1)
    if not lo < hi:
        raise ValueError(f"theta_bounds: Theta1 {(lo1, hi1)} does not overlap the daytime "
                         f"prices {daytime_price_range()} EUR/kWh")  # fmt: skip
    return (lo, hi), theta2


@dataclass(frozen=True)
class Variant:
    """One variant of contextual PBO's run.

    Attributes
    ----------
    ablation : "default" (the run every variant changes one thing of) or "a", "b", "c".
    name : short name in the table.
    what : what the row is, in words.
    protocols : the protocols it runs under.
    pbo : the tuner's settings (with the run's Θ).
    theta_timing : when θ is proposed (``RunConfig.theta_timing``).
    """

    ablation: str
    name: str
    what: str
    protocols: tuple[str, ...]
    pbo: PBOSettings
    theta_timing: str = "morning"

    def configs(self, protocol: str, seeds: Sequence[int], **common: Any) -> list[tuning.RunConfig]:
        """The tuned runs of this variant under ``protocol``: :data:`TUNER` x occupant x
        seed; ``common`` goes to every :class:`cpbo_lite.tuning.RunConfig`."""
        return [tuning.RunConfig(method=TUNER, occupant=o, seed=int(s), protocol=protocol,
                                 pbo=self.pbo, theta_timing=self.theta_timing, **common)
                for o in OCCUPANTS for s in seeds]  # fmt: skip


def _beta_text(s: PBOSettings) -> str:
    return (f"beta = {s.beta0:g} constant" if s.beta_growth == "constant"
            else f"beta = {s.beta0:g} sqrt(t + 1)")  # fmt: skip


def variants(base: PBOSettings) -> list[Variant]:
    """The default run on ``base`` and the variants of ablations (a)-(c), in the table's
    order."""
    daytime = daytime_theta_bounds(base.theta_bounds)
    (lo, hi), sqrt = daytime[0], sqrt_beta_variant(base)
    both, occupied = tuple(config.PROTOCOLS), (config.DEFAULT_PROTOCOL,)
    return [
        Variant(ablation="default", name="default",
                what=f"the tuner's defaults ({_beta_text(base)}), theta proposed in the "
                     "morning, the paper's Theta", protocols=both, pbo=base),
        Variant(ablation="a", name="beta sqrt",
                what=f"{_beta_text(sqrt)} instead of the default's {_beta_text(base)}",
                protocols=both, pbo=sqrt),
        Variant(ablation="b", name="theta in the evening",
                what="theta of the next occupied day proposed at the end of the previous "
                     "occupied day's occupied hours (the MPC's look-ahead uses it from then on)",
                protocols=occupied, pbo=base, theta_timing="evening"),
        Variant(ablation="c", name="Theta1 = daytime prices",
                what=f"counterfactual: Theta1 = [{lo:.4f}, {hi:.4f}] EUR/kWh, the daytime "
                     "prices, so theta2 acts at every theta1 (the MPC gets this Theta too)",
                protocols=both, pbo=dataclasses.replace(base, theta_bounds=daytime)),
    ]  # fmt: skip


def variant_configs(
    vs: Sequence[Variant], seeds: Sequence[int], **common: Any
) -> dict[tuple[str, str], list[tuning.RunConfig]]:
    """Per (variant name, protocol), the variant's tuned runs (:meth:`Variant.configs`)."""
    return {(v.name, p): v.configs(p, seeds, **common) for v in vs for p in v.protocols}


def support_configs(
    protocols: Sequence[str], theta2_c: Sequence[float], pbo: PBOSettings, **common: Any
) -> list[tuning.RunConfig]:
    """What the table compares with, per protocol: the baseline and the reference policies
    (:func:`cpbo_lite.tuning.reference_configs` with the constant ``theta2_c`` [degC] on
    ``pbo``'s Θ). Cached runs, shared with notebooks 03-05 when their settings are these."""
    out = []
    for p in protocols:
        out.append(tuning.RunConfig(method="baseline", protocol=p, pbo=pbo, **common))
        out += tuning.reference_configs(protocol=p, theta2_c=theta2_c, pbo=pbo, **common)
    return out


# --------------------------------------------------------------------------------------
# the Monday effect before and after
# --------------------------------------------------------------------------------------
def monday_difference(
    before: pd.DataFrame, after: pd.DataFrame, *, n_boot: int, seed: int, level: float = 0.95
) -> dict[str, float]:
    """Friday's θ's effect on Monday, before minus after (``previous_k_per_k`` of
    :func:`monday_effect`) [K per K], with a percentile bootstrap interval over the seeds
    (the same resampled seeds for both, so the difference is paired; resamples where a fit is
    undefined are dropped, ``n_boot_used`` counts the others). ``mean`` is the difference
    over all the seeds' runs, ``ci_lo`` and ``ci_hi`` the interval."""
    seeds = sorted(set(before["seed"]) & set(after["seed"]))
    if not seeds:
        raise ValueError("monday_difference: before and after share no seed")
    point = (monday_effect(before)["previous_k_per_k"]
             - monday_effect(after)["previous_k_per_k"])  # fmt: skip
    by_b = {s: g for s, g in before.groupby("seed")}
    by_a = {s: g for s, g in after.groupby("seed")}
    rng = np.random.default_rng(seed)
    diffs = []
    for draw in rng.integers(0, len(seeds), size=(n_boot, len(seeds))):
        pick = [seeds[i] for i in draw]  # each draw a run of its own, even when repeated
        b = pd.concat([by_b[s].assign(seed=k) for k, s in enumerate(pick)], ignore_index=True)
        a = pd.concat([by_a[s].assign(seed=k) for k, s in enumerate(pick)], ignore_index=True)
        d = monday_effect(b)["previous_k_per_k"] - monday_effect(a)["previous_k_per_k"]
        if math.isfinite(d):
            diffs.append(d)
    lo = hi = math.nan
    if diffs:
        a_ = (1.0 - level) / 2.0
        lo, hi = (float(v) for v in np.quantile(diffs, [a_, 1.0 - a_]))
    return {"mean": float(point), "ci_lo": lo, "ci_hi": hi, "n_boot_used": len(diffs),
            "n_seeds": len(seeds)}  # fmt: skip


# --------------------------------------------------------------------------------------
# the table
# --------------------------------------------------------------------------------------
def _spread(v: np.ndarray, name: str) -> dict[str, float]:
    q25, med, q75 = np.quantile(v, [0.25, 0.5, 0.75])
    return {f"{name}_median": float(med), f"{name}_q25": float(q25), f"{name}_q75": float(q75),
            f"{name}_min": float(v.min()), f"{name}_max": float(v.max())}  # fmt: skip


def ablation_row(
    days: pd.DataFrame, reference_days: pd.DataFrame, occupant: str, variant: Variant,
    protocol: str, *, monday: bool = False,
) -> dict[str, Any]:
    """One row of the table: ``variant``'s runs of :data:`TUNER` for ``occupant`` under
    ``protocol`` in ``days`` (with that protocol's baseline), against that protocol's
    reference policies in ``reference_days`` (:func:`cpbo_lite.mechanism.reference_numbers`).

    Columns: the labels, ``n_seeds``, ``seeds`` and the per-seed ``improvement_pct`` (lists),
    the improvement over the baseline [%] (``improvement_`` ``median``, ``q25``, ``q75``,
    ``min``, ``max``) and ``worse_than_baseline`` (seeds); the best constant theta2
    (``best_constant_theta2_c`` [degC], at theta1 = max Theta1) and its and the rule's
    improvement [%]; the learning share against the rule
    (:func:`cpbo_lite.mechanism.learning_share`; ``share_`` ``median``, ``q25``, ``q75``;
    NaN when the rule is not better than the best constant, as for the energy occupant:
    there is nothing to learn towards); and, with ``monday``, :data:`MONDAY_COLUMNS` of the
    row's runs (NaN otherwise)."""
    sel = days[(days["method"] == "baseline") | (days["occupant"] == occupant)]
    imp = analysis.improvement_table(sel, occupant, (TUNER,)).sort_values("seed")
    pct = imp["improvement_pct"].to_numpy(float)
    ref = reference_numbers(sel, reference_days, occupant, methods=(TUNER,))
    row: dict[str, Any] = {
        "ablation": variant.ablation, "variant": variant.name, "what": variant.what,
        "occupant": occupant, "protocol": protocol, "n_seeds": int(len(imp)),
        "seeds": [int(x) for x in imp["seed"]], "improvement_pct": [float(x) for x in pct],
        **_spread(pct, "improvement"), "worse_than_baseline": int((pct < 0).sum()),
        "best_constant_theta2_c": ref["best_constant_theta2_c"],
        "best_constant_pct": ref["best_constant_improvement_pct"],
        "rule_pct": ref["rule_improvement_pct"],
    }  # fmt: skip
    best, rule = ref["best_constant_loss"], ref["rule_loss"]
    row |= dict.fromkeys(("share_median", "share_q25", "share_q75"), math.nan)
    if rule < best:
        share = np.asarray(learning_share(imp["total"].to_numpy(float), best, rule))
        row |= {k: v for k, v in _spread(share, "share").items() if not k.endswith(("min", "max"))}
    effect = dict.fromkeys(MONDAY_COLUMNS, math.nan)
    if monday:
        effect = monday_effect(sel[sel["method"] == TUNER])
    return row | {k: effect[k] for k in MONDAY_COLUMNS}


def ablation_table(
    vs: Sequence[Variant],
    configs: Mapping[tuple[str, str], Sequence[tuning.RunConfig]],
    runs: Sequence[runstore.RunResult],
    baseline_days: Mapping[str, pd.DataFrame],
    reference_days: Mapping[str, pd.DataFrame],
) -> list[dict[str, Any]]:
    """Every row (:func:`ablation_row`): variant x protocol x occupant, in the order of
    ``vs``; ``configs`` from :func:`variant_configs`, ``runs`` containing their results,
    ``baseline_days`` and ``reference_days`` per protocol. The Monday columns are filled for
    ablation (b)'s rows and the default's under the same protocol (before and after)."""
    by_key = {r.key: r for r in runs}
    timing_protocols = {p for v in vs if v.ablation == "b" for p in v.protocols}
    rows = []
    for v in vs:
        for p in v.protocols:
            tuned = [by_key[runstore.run_key(c)].days for c in configs[(v.name, p)]]
            days = pd.concat([baseline_days[p], *tuned], ignore_index=True)
            monday = v.ablation == "b" or (v.ablation == "default" and p in timing_protocols)
            rows += [ablation_row(days, reference_days[p], o, v, p, monday=monday)
                     for o in OCCUPANTS]  # fmt: skip
    return rows


def table_frame(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """The table as a reader sees it: one row per ablation, variant, occupant and protocol;
    improvement median [IQR] and min-max [%], the learning share's median [IQR], the
    references' improvements, the Monday effect."""
    def iqr(r: Mapping[str, Any], n: str, f: str) -> str:
        vals = [r.get(f"{n}_{k}") for k in ("median", "q25", "q75")]
        if any(v is None or not math.isfinite(v) for v in vals):
            return ""
        return f"{vals[0]:{f}} [{vals[1]:{f}}, {vals[2]:{f}}]"

    out = []
    for r in rows:
        out.append({
            "ablation": r["ablation"], "variant": r["variant"], "occupant": r["occupant"],
            "protocol": r["protocol"], "seeds": r["n_seeds"],
            "improvement % median [IQR]": iqr(r, "improvement", "+.1f"),
            "min..max %": f"{r['improvement_min']:+.1f}..{r['improvement_max']:+.1f}",
            "worse": r["worse_than_baseline"],
            "share median [IQR]": iqr(r, "share", "+.2f"),
            "best constant %": f"{r['best_constant_pct']:+.1f} ({r['best_constant_theta2_c']:g} C)",
            "rule %": f"{r['rule_pct']:+.1f}",
            **{k: r[k] for k in MONDAY_COLUMNS},
        })  # fmt: skip
    return pd.DataFrame(out)


def paired_difference(
    rows: Sequence[Mapping[str, Any]], ablation: str, sizes: StudySizes, *,
    occupant: str = "comfort", protocol: str = config.DEFAULT_PROTOCOL,
) -> dict[str, float] | None:
    """The default's improvement minus ``ablation``'s first variant's, per seed of both, for
    ``occupant`` under ``protocol`` [percentage points]: the mean and its percentile
    bootstrap interval (:func:`cpbo_lite.study.bootstrap_ci` with ``sizes``' resamples,
    seed and level) and ``n``; None when either row is missing or they share no seed."""
    def find(a: str) -> Mapping[str, Any] | None:
        return next((r for r in rows if r["ablation"] == a and r["occupant"] == occupant
                     and r["protocol"] == protocol), None)  # fmt: skip

    d, v = find("default"), find(ablation)
    if d is None or v is None:
        return None
    dv, vv = (dict(zip(r["seeds"], r["improvement_pct"], strict=True)) for r in (d, v))
    seeds = sorted(set(dv) & set(vv))
    if not seeds:
        return None
    diff = np.array([dv[s] - vv[s] for s in seeds])
    lo, hi = bootstrap_ci(diff, n_boot=sizes.n_boot, seed=sizes.boot_seed, level=sizes.level)
    return {"mean": float(diff.mean()), "ci_lo": lo, "ci_hi": hi, "n": len(seeds)}


def run_ablations(
    sizes: StudySizes, theta2_c: Sequence[float], *, pbo: PBOSettings, n_workers: int = 2,
    **common: Any,
) -> dict[str, Any]:
    """The ablation study: the variants of :func:`variants` on ``pbo`` over
    ``sizes.ablation_seeds`` seeds, the baseline and the reference policies (the constant
    ``theta2_c`` [degC], the rule) of each protocol, in one cached sweep
    (:func:`cpbo_lite.tuning.sweep`); ``common`` goes to every run (``n_days``,
    ``arx_path``, ``building``).

    Returns the study's ``ablations`` numbers: ``rows`` (:func:`ablation_table`), ``paired``
    (per ablation "a" and "c", :func:`paired_difference`), ``monday_difference``
    (:func:`monday_difference` of the comfort occupant's runs, morning - evening, with
    ``sizes.ablation_n_boot`` resamples; only when a Monday follows a Friday in the runs),
    ``default_beta`` (the default's ``beta_growth``),
    ``findings`` (:func:`findings`), ``runs`` (distinct runs) and ``runs_computed``, and the
    sweep's ``wall_s``.
    """
    vs = variants(pbo)
    cfgs = variant_configs(vs, range(sizes.ablation_seeds), **common)
    support = support_configs(config.PROTOCOLS, theta2_c, pbo, **common)
    everything = [c for cs in cfgs.values() for c in cs] + support
    swept = tuning.sweep(everything, n_workers=n_workers)
    refs = swept.reference_days
    days = swept.days
    base = {p: days[(days["method"] == "baseline") & (days["protocol"] == p)]
            for p in config.PROTOCOLS}  # fmt: skip
    ref = {p: refs[refs["protocol"] == p] for p in config.PROTOCOLS}
    rows = ablation_table(vs, cfgs, swept.runs, base, ref)
    numbers: dict[str, Any] = {
        "rows": rows, "default_beta": pbo.beta_growth,
        "paired": {a: paired_difference(rows, a, sizes) for a in ("a", "c")},
        "runs": len(tuning.unique_configs(everything)), "runs_computed": swept.computed,
        "wall_s": swept.wall_s,
    }  # fmt: skip
    by_key = {r.key: r for r in swept.runs}
    timing = {v.ablation: v for v in vs if v.ablation in ("default", "b")}
    p = timing["b"].protocols[0]
    before, after = (pd.concat([by_key[runstore.run_key(c)].days for c in cfgs[(v.name, p)]
                                if c.occupant == "comfort"], ignore_index=True)
                     for v in (timing["default"], timing["b"]))  # fmt: skip
    if monday_effect(before)["n_mondays_with_previous"] > 0:
        numbers["monday_difference"] = monday_difference(
            before, after, n_boot=sizes.ablation_n_boot, seed=sizes.boot_seed, level=sizes.level)
    numbers["findings"] = findings(numbers)
    return numbers


def legend_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """What each variant of the table is, one Markdown list item per variant, in order."""
    seen = dict.fromkeys((r["ablation"], r["variant"], r["what"]) for r in rows)
    return [f"- ({a}) **{name}**: {what}" if a != "default" else f"- **{name}**: {what}"
            for a, name, what in seen]  # fmt: skip


# --------------------------------------------------------------------------------------
# (d) the learner alone, and what the ablations cost
# --------------------------------------------------------------------------------------
#: The columns of the stand-in's table that notebook 06 shows (the records keep them all).
STANDIN_COLUMNS: tuple[str, ...] = (
    "protocol", "variant", "contextual", "masking", "improvement_median", "improvement_q25",
    "improvement_q75", "share_median", "share_q25", "share_q75", "seeds_worse_than_baseline",
    "improvement_constant_pct", "improvement_rule_pct", "n_days", "n_seeds",
)  # fmt: skip


def standin_rows(
    protocols: Sequence[str], seeds: Sequence[int], *, n_days: int, pbo: PBOSettings
) -> list[dict[str, Any]]:
    """Ablation (d), the learner alone: the stand-in's table
    (:func:`cpbo_lite.standin.standin_table` of its standard variants on ``pbo``, over the
    occupied days of ``n_days`` tuning days) per protocol, with a ``protocol`` column, as
    records."""
    rows = []
    for p in protocols:
        ctx = standin.tuning_contexts(p, n_days=n_days)
        table = standin.standin_table(ctx, standin.standard_variants(ctx.days.size, pbo), seeds)
        rows += table.assign(protocol=p).to_dict("records")
    return rows


def extra_runs(needed: Sequence[tuning.RunConfig], have: Sequence[tuning.RunConfig]) -> int:
    """Distinct runs of ``needed`` that are not among ``have`` (by their store keys)."""
    keys = {runstore.run_key(c) for c in have}
    return sum(runstore.run_key(c) not in keys for c in tuning.unique_configs(needed))


# --------------------------------------------------------------------------------------
# the findings the ablations judge
# --------------------------------------------------------------------------------------
def findings(numbers: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Judge the findings of :data:`cpbo_lite.report.ABLATION_FINDINGS` from the ablation
    numbers (``rows``: :func:`ablation_table`; ``paired``: per ablation key the paired
    bootstrap of the comfort occupant's improvement, default minus variant, ``mean``,
    ``ci_lo``, ``ci_hi``; ``monday_difference``: :func:`monday_difference`; ``default_beta``:
    the default's ``beta_growth``). Each: ``key``, ``statement``, ``holds`` (None when its
    numbers are missing or do not apply) and ``evidence``.

    Rules (the study's, :func:`cpbo_lite.study.findings`): one setting beats another when the
    interval of the mean paired difference over seeds lies above zero.
    """
    verdict: dict[str, tuple[bool | None, str]] = {}
    paired = numbers.get("paired", {})
    if (d := paired.get("a")) is not None:
        if numbers.get("default_beta") != "constant":
            verdict["constant_beta_beats_sqrt"] = (
                None, f"the default beta grows as {numbers.get('default_beta')}: no constant "
                      "beta to judge")  # fmt: skip
        else:
            verdict["constant_beta_beats_sqrt"] = (
                d["ci_lo"] > 0,
                f"default - beta sqrt, comfort occupant: {d['mean']:+.1f} pp "
                f"[{d['ci_lo']:+.1f}, {d['ci_hi']:+.1f}] over {d['n']} seeds",
            )
    if (m := numbers.get("monday_difference")) is not None:
        ok = math.isfinite(m["ci_lo"]) if m.get("ci_lo") is not None else False
        verdict["evening_removes_carry_over"] = (
            (m["ci_lo"] > 0) if ok else None,
            (f"Friday's bound on Monday's daytime mean, morning - evening: {m['mean']:+.2f} K/K "
             f"[{m['ci_lo']:+.2f}, {m['ci_hi']:+.2f}] over {m['n_seeds']} seeds") if ok
            else "too few Mondays to fit",
        )  # fmt: skip
    out = []
    for key, statement in ABLATION_FINDINGS.items():
        holds, evidence = verdict.get(key, (None, "not recorded"))
        out.append({"key": key, "statement": statement, "holds": holds, "evidence": evidence})
    return out
