"""The study that goes with the artifact (notebook 06): how much of what was achievable the
tuners capture, and which of the paper's findings survive more seeds, noisy occupants and
other tuner settings.

Definitions (J_t the occupant's utility of day t, -R_T^sum = the sum of the occupant's loss
-J_t over the tuning period, as in Figs. 4-5, :func:`cpbo_lite.analysis.total_loss`):

* captured share of a tuner's run: (R_tuner - R_baseline) / (R_clairvoyant - R_baseline),
  the share of the clairvoyant's improvement over the baseline that the tuner achieves
  (1 = as good as the clairvoyant; 0 = no better than the baseline; below 0 worse);
* improvement over the baseline [%]: :func:`cpbo_lite.analysis.improvement_table`;
* confidence intervals: percentile bootstrap of the mean over seeds (:func:`bootstrap_ci`,
  seeded, so the same numbers give the same interval);
* noise scales: the Bradley-Terry scale s of the answers (``RunConfig.noise_scale``) is
  stated as a multiple of the day-to-day spread of J, the standard deviation of the
  baseline's daily J over the scored days (:func:`utility_spread`).

The sizes of a full and a quick study are :data:`FULL` and :data:`QUICK`
(:func:`study_sizes`); the paper's findings are judged from the recorded numbers by
:func:`findings` (the findings and what "several" and "about the same" mean are in the
table of targets, :mod:`cpbo_lite.report`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from . import analysis, clairvoyant, config, runstore, tuning
from .occupants import OCCUPANT_KINDS
from .pbo import PBOSettings
from .report import CLOSE_PP, FINDINGS, SEVERAL
from .runstore import RunResult

#: The tuned methods the study compares.
TUNERS: tuple[str, ...] = tuning.TUNED_METHODS
#: The tuner settings varied around their defaults (names of :class:`PBOSettings` fields).
VARIED_SETTINGS: tuple[str, ...] = ("B", "beta0", "lengthscales")


@dataclass(frozen=True, kw_only=True)
class StudySizes:
    """The sizes of a study run.

    Attributes
    ----------
    quick : the CI-sized study (figures and numbers of the quick run).
    n_seeds : seeds of the headline sweep (both tuners, both occupants).
    paper_seeds : the paper's number of seeds; the headline numbers are also given over
        the first ``paper_seeds`` seeds.
    noise_factors : noise scales of the answers, in units of the day-to-day spread of J.
    noise_seeds : seeds per noise scale, tuner and occupant.
    setting_factors : multipliers of each of :data:`VARIED_SETTINGS` around its default.
    setting_seeds : seeds per setting and tuner (comfort occupant).
    regret_seed : the seed whose runs are replayed for the instantaneous regret (None: no
        regret traces).
    regret_occupants : the occupants whose runs of ``regret_seed`` are replayed.
    ablation_seeds : seeds per row of the ablation table (:mod:`cpbo_lite.ablations`).
    ablation_n_boot : bootstrap resamples of the Monday effect's paired difference (each
        resample refits the regressions).
    n_boot : bootstrap resamples of a confidence interval.
    boot_seed : seed of the bootstrap.
    level : confidence level of the intervals.
    """

    quick: bool
    n_seeds: int
    paper_seeds: int
    noise_factors: tuple[float, ...]
    noise_seeds: int
    setting_factors: tuple[float, ...]
    setting_seeds: int
    regret_seed: int | None
    regret_occupants: tuple[str, ...]
    ablation_seeds: int
    ablation_n_boot: int = 1_000
    n_boot: int = 10_000
    boot_seed: int = 20_240_601
    level: float = 0.95

    def __post_init__(self) -> None:
        for name in ("n_seeds", "paper_seeds", "noise_seeds", "setting_seeds", "n_boot",
                     "ablation_seeds", "ablation_n_boot"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"StudySizes.{name} must be an integer >= 1, got {v!r}")
        if self.paper_seeds > self.n_seeds:
            raise ValueError(f"paper_seeds ({self.paper_seeds}) must be <= n_seeds "
                             f"({self.n_seeds})")  # fmt: skip
        for name in ("noise_factors", "setting_factors"):
            v = getattr(self, name)
            if not all(math.isfinite(f) and f > 0 for f in v):
                raise ValueError(f"StudySizes.{name} must be positive numbers, got {v!r}")
        if any(o not in OCCUPANT_KINDS for o in self.regret_occupants):
            raise ValueError(f"regret_occupants must be among {OCCUPANT_KINDS}, got "
                             f"{self.regret_occupants!r}")  # fmt: skip
        if not 0 < self.level < 1:
            raise ValueError(f"level must be in (0, 1), got {self.level}")


#: The full study: 32 seeds, two noise scales and two multipliers of each tuner setting with
#: eight seeds, the regret traces of seed 0 for both occupants, the paper's eight seeds per
#: row of the ablation table (sized to this 2-core machine's budget, see
#: benchmarks/bench_study.py).
FULL: StudySizes = StudySizes(
    quick=False, n_seeds=32, paper_seeds=config.N_SEEDS, noise_factors=(0.25, 1.0),
    noise_seeds=8, setting_factors=(0.5, 2.0), setting_seeds=8, regret_seed=0,
    regret_occupants=("energy", "comfort"), ablation_seeds=config.N_SEEDS,
)  # fmt: skip
#: The CI-sized study: the quick runs' days and grid, three seeds, one noise scale and one
#: multiplier with two seeds, two seeds per ablation row.
QUICK: StudySizes = StudySizes(
    quick=True, n_seeds=3, paper_seeds=2, noise_factors=(1.0,), noise_seeds=2,
    setting_factors=(2.0,), setting_seeds=2, regret_seed=0, regret_occupants=("comfort",),
    ablation_seeds=2, ablation_n_boot=200, n_boot=2_000,
)  # fmt: skip


def study_sizes(quick: bool) -> StudySizes:
    """:data:`QUICK` or :data:`FULL`."""
    return QUICK if quick else FULL


# --------------------------------------------------------------------------------------
# the runs
# --------------------------------------------------------------------------------------
def setting_variants(base: PBOSettings, factors: Sequence[float]) -> dict[str, PBOSettings]:
    """Each of :data:`VARIED_SETTINGS` multiplied by each factor, the others at ``base``;
    names like ``"B x0.5"``."""
    out = {}
    for name in VARIED_SETTINGS:
        for f in factors:
            v = getattr(base, name)
            new = tuple(float(x) * f for x in v) if isinstance(v, tuple) else float(v) * f
            out[f"{name} x{f:g}"] = dataclasses.replace(base, **{name: new})
    return out


def utility_spread(baseline_days: pd.DataFrame, occupant: str) -> float:
    """The day-to-day spread of J: the standard deviation (ddof 1) of the baseline's daily
    loss -J_t over the days the occupant answers on (column ``occupied``, when there)."""
    rows = baseline_days
    if "occupied" in rows.columns:
        rows = rows[rows["occupied"].astype(bool)]
    loss = rows[analysis.LOSS_COLUMN[occupant]].dropna()
    if len(loss) < 2:
        raise ValueError("need at least two scored baseline days for the spread of J")
    return float(loss.std(ddof=1))


def noise_configs(
    sizes: StudySizes, spreads: Mapping[str, float], **common: Any
) -> dict[tuple[str, float], list[tuning.RunConfig]]:
    """Per (occupant, noise factor), the tuned runs with answers at noise scale
    ``factor * spreads[occupant]``."""
    out = {}
    for occ in OCCUPANT_KINDS:
        for f in sizes.noise_factors:
            out[(occ, f)] = tuning.sweep_configs(
                seeds=range(sizes.noise_seeds), occupants=(occ,), include_baseline=False,
                noise_scale=float(f * spreads[occ]), **common,
            )  # fmt: skip
    return out


# --------------------------------------------------------------------------------------
# statistics
# --------------------------------------------------------------------------------------
def bootstrap_ci(
    values: Sequence[float] | np.ndarray, *, n_boot: int, seed: int, level: float = 0.95
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (``n_boot`` resamples with
    replacement, drawn with ``seed``). One value gives (value, value)."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"values must be a non-empty 1-d array of finite numbers, got {v!r}")
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [a, 1.0 - a])
    return float(lo), float(hi)


def summary(values: Sequence[float] | np.ndarray, sizes: StudySizes) -> dict[str, float]:
    """Mean, median, min and max (:func:`cpbo_lite.analysis.summarize_improvement`), the
    mean's bootstrap interval (``ci_lo``, ``ci_hi``, ``ci_half``), standard deviation and
    count of per-seed values."""
    v = np.asarray(values, dtype=float)
    lo, hi = bootstrap_ci(v, n_boot=sizes.n_boot, seed=sizes.boot_seed, level=sizes.level)
    return {**analysis.summarize_improvement(v), "ci_lo": lo, "ci_hi": hi,
            "ci_half": (hi - lo) / 2.0, "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "n": int(v.size)}  # fmt: skip


def headline(
    days: pd.DataFrame, occupant: str, seeds: Sequence[int], sizes: StudySizes
) -> dict[str, Any]:
    """The headline numbers of notebooks 03-04 over ``seeds``: per tuner the improvement
    over the baseline [%] (:func:`cpbo_lite.analysis.improvement_table`, :func:`summary`)
    and the seeds worse than the baseline; the paired difference contextual - static per
    seed [percentage points]."""
    keep = days[(days["method"] == "baseline") | days["seed"].isin(list(seeds))]
    imp = analysis.improvement_table(keep, occupant, TUNERS)
    table = imp.pivot_table(index="seed", columns="method", values="improvement_pct")
    worse = analysis.seeds_worse_than_baseline(imp, TUNERS)
    out: dict[str, Any] = {"n_seeds": len(table)}
    for m in TUNERS:
        out[m] = summary(table[m], sizes)
        out[m]["worse_than_baseline"] = worse[m]
    out["cpbo_minus_pbo"] = summary(table["cpbo"] - table["pbo"], sizes)
    return out


def captured_share(
    tuned_loss: pd.Series | np.ndarray, baseline_loss: float, clairvoyant_loss: float
) -> np.ndarray:
    """(R_tuner - R_baseline) / (R_clairvoyant - R_baseline) per run, from the losses
    -R_T^sum (so: (L_base - L_tuner) / (L_base - L_clairvoyant)). Raises a ValueError when
    the clairvoyant is not better than the baseline (the share is undefined)."""
    gain = float(baseline_loss) - float(clairvoyant_loss)
    if not (math.isfinite(gain) and gain > 0):
        raise ValueError(
            f"the clairvoyant's loss {clairvoyant_loss} is not below the baseline's "
            f"{baseline_loss}: the captured share is undefined"
        )
    return (float(baseline_loss) - np.asarray(tuned_loss, dtype=float)) / gain


def cumulative_utility(days: pd.DataFrame, occupant: str) -> pd.DataFrame:
    """Cumulative utility R_t^sum per day (rows) for each method (columns ``baseline``,
    ``pbo``, ``cpbo``, ``clairvoyant``; the tuners' mean over their seeds) and the tuners'
    lowest and highest seed (``pbo_min``, ``pbo_max``, ...)."""
    out = {}
    for m in ("baseline", *TUNERS, "clairvoyant"):
        sel = days[days["method"] == m]
        if m != "baseline":
            sel = sel[sel["occupant"] == occupant]
        if sel.empty:
            continue
        cum = -analysis.cumulative_loss(sel, occupant)
        out[m] = cum.mean(axis=1)
        if m in TUNERS:
            out[f"{m}_min"], out[f"{m}_max"] = cum.min(axis=1), cum.max(axis=1)
    return pd.DataFrame(out)


def loss_of(days: pd.DataFrame, method: str, occupant: str) -> pd.Series:
    """-R_T^sum per seed of ``method``'s runs for ``occupant`` (the baseline serves both)."""
    sel = days[days["method"] == method]
    if method != "baseline":
        sel = sel[sel["occupant"] == occupant]
    if sel.empty:
        raise ValueError(f"no runs of method {method!r} for occupant {occupant!r}")
    return analysis.total_loss(sel, occupant)


def captured(days: pd.DataFrame, occupant: str, sizes: StudySizes) -> dict[str, Any]:
    """Per tuner: the captured share over its seeds (:func:`summary`), and the three
    losses it is made of."""
    base = float(loss_of(days, "baseline", occupant).iloc[0])
    clair = float(loss_of(days, "clairvoyant", occupant).iloc[0])
    out: dict[str, Any] = {"baseline_loss": base, "clairvoyant_loss": clair,
                           "clairvoyant_improvement_pct": 100.0 * (base - clair) / base}  # fmt: skip
    for m in TUNERS:
        out[m] = summary(captured_share(loss_of(days, m, occupant), base, clair), sizes)
    return out


# --------------------------------------------------------------------------------------
# which of the paper's findings survive
# --------------------------------------------------------------------------------------
def findings(numbers: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Judge the findings of :data:`cpbo_lite.report.FINDINGS` from a study's numbers (the
    ``study`` section's layout: ``seeds_all`` = :func:`headline` per occupant over all seeds,
    ``noise`` and ``settings`` = lists of rows with ``cpbo_minus_pbo_ci_lo``). Each finding:
    ``key``, ``statement``, ``holds`` (True/False; None when its numbers are missing) and
    ``evidence``.

    Rules: a tuner beats another (or the baseline) when the interval of the mean paired
    difference lies above zero; "about the same" when that interval lies within
    +-:data:`cpbo_lite.report.CLOSE_PP` points; "several" is at least
    :data:`cpbo_lite.report.SEVERAL` seeds; a ranking holds under noise or across settings
    when it holds in every variant studied (the noiseless row of the noise table,
    ``noise_factor`` 0, is the reference, not a variant).
    """
    verdict: dict[str, tuple[bool, str]] = {}
    seeds = numbers.get("seeds_all", {})
    e, c = seeds.get("energy"), seeds.get("comfort")
    if e:
        verdict["energy_both_beat_baseline"] = (
            all(e[m]["ci_lo"] > 0 for m in TUNERS),
            ", ".join(f"{m}: {e[m]['mean']:.1f} % [{e[m]['ci_lo']:.1f}, {e[m]['ci_hi']:.1f}]"
                      for m in TUNERS),  # fmt: skip
        )
        d = e["cpbo_minus_pbo"]
        verdict["energy_tuners_close"] = (
            -CLOSE_PP <= d["ci_lo"] and d["ci_hi"] <= CLOSE_PP,
            f"contextual - static {d['mean']:.2f} pp [{d['ci_lo']:.2f}, {d['ci_hi']:.2f}]",
        )
    if c:
        k = c["cpbo"]
        verdict["comfort_cpbo_beats_baseline"] = (
            k["ci_lo"] > 0,
            f"{k['mean']:.1f} % [{k['ci_lo']:.1f}, {k['ci_hi']:.1f}]",
        )
        w = c["pbo"]["worse_than_baseline"]
        verdict["comfort_pbo_sometimes_worse"] = (w >= SEVERAL, f"{w} of {c['n_seeds']} seeds")
        d = c["cpbo_minus_pbo"]
        verdict["comfort_cpbo_beats_pbo"] = (
            d["ci_lo"] > 0,
            f"contextual - static {d['mean']:.2f} pp [{d['ci_lo']:.2f}, {d['ci_hi']:.2f}]",
        )
    for key, part, name in (("comfort_ranking_under_noise", "noise", "noise_factor"),
                            ("comfort_ranking_across_settings", "settings", "setting")):  # fmt: skip
        rows = [r for r in numbers.get(part, []) if r.get("occupant", "comfort") == "comfort"
                and r.get("noise_factor", 1.0) != 0]  # noise 0: the noiseless reference
        if rows:
            ok = [r["cpbo_minus_pbo_ci_lo"] > 0 for r in rows]
            verdict[key] = (
                all(ok),
                f"holds in {sum(ok)} of {len(ok)} ("
                + ", ".join(f"{r[name]}: {r['cpbo_minus_pbo_mean']:.1f} pp" for r in rows)
                + ")",
            )
    out = []
    for key, statement in FINDINGS.items():  # every finding, in the table's order
        holds, evidence = verdict.get(key, (None, "not recorded"))
        out.append({"key": key, "statement": statement, "holds": holds, "evidence": evidence})
    return out


def variant_row(
    days: pd.DataFrame, occupant: str, sizes: StudySizes, **label: Any
) -> dict[str, Any]:
    """One row of the noise or settings table: ``label``, the occupant, and per tuner the
    mean improvement over the baseline with its interval, and the paired difference."""
    seeds = sorted(int(s) for s in days.loc[days["method"] != "baseline", "seed"].unique())
    h = headline(days, occupant, seeds, sizes)
    row: dict[str, Any] = {**label, "occupant": occupant, "n_seeds": h["n_seeds"]}
    for m in (*TUNERS, "cpbo_minus_pbo"):
        for k in ("mean", "ci_lo", "ci_hi"):
            row[f"{m}_{k}"] = h[m][k]
    return row


# --------------------------------------------------------------------------------------
# the clairvoyant tuner's runs
# --------------------------------------------------------------------------------------
def clairvoyant_configs(
    configs: Sequence[tuning.RunConfig], sizes: StudySizes
) -> list[clairvoyant.ClairvoyantConfig]:
    """One clairvoyant run per occupant (on the days, building, ARX model, MPC and grid of
    the sweep's first tuned run), then the replays of the tuned runs of
    ``sizes.regret_seed`` for ``sizes.regret_occupants`` (none without a regret seed)."""
    base = next(c for c in configs if not c.is_baseline)
    out = [clairvoyant.ClairvoyantConfig(run=dataclasses.replace(base, occupant=o), occupant=o)
           for o in OCCUPANT_KINDS]  # fmt: skip
    if sizes.regret_seed is None:
        return out
    return out + [clairvoyant.ClairvoyantConfig(run=c, occupant=c.occupant, replay=True)
                  for c in configs if not c.is_baseline and c.seed == sizes.regret_seed
                  and c.occupant in sizes.regret_occupants]  # fmt: skip


def search_cost(results: Sequence[RunResult]) -> dict[str, float]:
    """What the clairvoyant runs' searches cost, over the days they searched ({} when none
    did): ``candidates_per_day_mean`` (distinct controllers simulated per run and day),
    ``candidate_day_core_s`` (worker core time per candidate day [s]),
    ``search_wall_s_per_day`` (wall time per day for all runs' searches [s]) and
    ``days_searched``."""
    search = pd.concat([r.days for r in results], ignore_index=True) if results else None
    searched = search[search["n_candidates"] > 0] if search is not None else []
    if not len(searched):
        return {}
    return {"candidates_per_day_mean": float(searched["n_candidates"].mean()),
            "candidate_day_core_s": float(searched["search_core_s"].sum()
                                          / searched["n_candidates"].sum()),
            "search_wall_s_per_day": float(searched.drop_duplicates("day")["search_wall_s"].mean()),
            "days_searched": int(searched["day"].nunique())}  # fmt: skip


def regret_numbers(replays: Sequence[RunResult]) -> dict[str, dict[str, float]]:
    """Per replayed tuner run (keyed by its label, e.g. ``cpbo-comfort-s0``): the mean and
    the sum of its instantaneous regret r_t over the days searched, and
    ``max_abs_j_vs_stored``, the largest |J_t| difference between the replay and the stored
    run (0 up to round-off: the replay is the run)."""
    out = {}
    for r in replays:
        d, searched = r.days, r.days["n_candidates"] > 0
        out[r.config.run.label()] = {
            "mean": float(d.loc[searched, "regret"].mean()),
            "sum": float(d.loc[searched, "regret"].sum()),
            "max_abs_j_vs_stored": float((d["J"] - d["J_stored"]).abs().max()),
        }
    return out


def variant_days(
    baseline_days: pd.DataFrame,
    variants: Mapping[Any, Sequence[tuning.RunConfig]],
    runs: Sequence[RunResult],
) -> dict[Any, pd.DataFrame]:
    """Per variant (e.g. a noise scale or a tuner setting), the baseline's days followed by
    those of the ``runs`` whose key is one of the variant's configurations' (for
    :func:`variant_row`)."""
    out = {}
    for name, cs in variants.items():
        keys = {runstore.run_key(c) for c in cs}
        out[name] = pd.concat([baseline_days] + [r.days for r in runs if r.key in keys],
                              ignore_index=True)  # fmt: skip
    return out
