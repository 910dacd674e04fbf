"""The learner alone: preferential BO on a stand-in utility without the building.

Can the tuner learn the comfort occupant's ridge theta2*(z) = clip(z + 20, 20, 26) degC
from one comparison a day, over the tuning period's real contexts? The stand-in removes
everything but the learner and the rule that maps theta to a daytime bound:

* **The stand-in day.** The zone holds the day's daytime bound exactly: its daytime mean
  indoor temperature T_ave is the mean, over the day's occupied hours, of the lower bound
  the MPC's rule sets there (:func:`cpbo_lite.schedule.lower_bound_c` with the next-step
  prices: theta2 in the hours whose price is at or below theta1, the high-price 20 degC in
  the others; :func:`daytime_mean_c`). With ``masking=False`` (a counterfactual) T_ave is
  theta2 itself, as if theta1 admitted theta2 in every hour.
* **The utility.** J = -d with d the comfort occupant's discomfort of a day at that
  constant temperature (:func:`cpbo_lite.occupants.discomfort`: mean PPD +
  100 (T_ave - (z + 20))^2), answered without noise, q_t = 1[J_t >= J_prev], each occupied
  day against the previous occupied day (:class:`cpbo_lite.occupants.Occupant`).
* **The contexts.** z_t of the tuning days (:data:`cpbo_lite.config.TUNING_START_DAY`,
  :data:`cpbo_lite.config.TUNING_DAYS`) read from the weather file as the runs read them
  (:meth:`cpbo_lite.engine.ForecastReader.day_context_c`), on the protocol's occupied days
  only (:func:`cpbo_lite.schedule.occupied_day`).

A tuner's loss is the sum of d over the occupied days. Beside it, on the same stand-in:
the best constant theta2 of a scan (:data:`cpbo_lite.config.REFERENCE_THETA2_C`) at theta1 = max Theta1, the rule
theta2 = clip(z + 20, 20, 26) degC at theta1 = max Theta1 (:func:`cpbo_lite.occupants.theta2_target_c`,
which knows the utility), and BOPTEST's baseline day at :data:`cpbo_lite.config.BASELINE_OCCUPIED_SETPOINT_C`. The
learning share (:func:`cpbo_lite.mechanism.learning_share`) places the tuner between the best
constant (0) and the rule (1). :func:`standin_table` summarises settings variants over
seeds; ``python -m cpbo_lite.standin`` prints it for both protocols.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from . import config
from .analysis import relative_improvement_pct
from .engine import ForecastReader
from .inputs import Forecast, ForecastServer, heating_price, read_weather
from .mechanism import learning_share
from .occupants import Occupant, PMVSettings, discomfort, theta2_target_c
from .pbo import PBOSettings, PreferenceTuner
from .schedule import day_sample_times_s, lower_bound_c, occupied_day, occupied_mask


# --------------------------------------------------------------------------------------
# the contexts
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Contexts:
    """The occupied days a stand-in run answers on and their contexts.

    Attributes
    ----------
    days : the occupied days of the year, increasing.
    z_c : each day's context z_t [degC] (its mean forecast outdoor temperature).
    protocol : the protocol whose occupied hours the days have (:data:`config.PROTOCOLS`).
    """

    days: np.ndarray
    z_c: np.ndarray
    protocol: str

    def __post_init__(self) -> None:
        config.check_protocol(self.protocol, "Contexts.protocol")
        d, z = np.asarray(self.days), np.asarray(self.z_c, dtype=float)
        if d.ndim != 1 or d.shape != z.shape or d.size < 2:
            raise ValueError(f"Contexts.days and z_c must be 1-D of one length >= 2, got "
                             f"shapes {d.shape} and {z.shape}")  # fmt: skip
        if not (np.all(np.diff(d) > 0) and np.all(np.isfinite(z))):
            raise ValueError("Contexts.days must increase and Contexts.z_c be finite")
        if not np.all(occupied_day(d, self.protocol)):
            raise ValueError(f"Contexts.days must all be occupied days under {self.protocol!r}")


class _WeatherAt:
    """A building-like view of the weather file's forecast at one time: lets the runs' own
    context rule (:meth:`ForecastReader.day_context_c`) read z without a building."""

    def __init__(self, server: ForecastServer, time_s: float) -> None:
        self.server, self.time_s = server, float(time_s)

    def forecast_arrays(self, n_steps: int) -> Forecast:
        return self.server.window(self.time_s, n_steps)


def tuning_contexts(
    protocol: str = config.DEFAULT_PROTOCOL,
    *,
    start_day: int = config.TUNING_START_DAY,
    n_days: int = config.TUNING_DAYS,
    weather_path: str | None = None,
) -> Contexts:
    """The occupied days of the tuning period under ``protocol`` and their contexts z_t
    [degC], read from the weather file (:func:`cpbo_lite.inputs.read_weather`) by the runs'
    rule (:meth:`cpbo_lite.engine.ForecastReader.day_context_c`)."""
    config.check_protocol(protocol)
    w = read_weather(weather_path)
    t = w.index.to_numpy(float)
    server = ForecastServer({n: (t, w[n].to_numpy(float)) for n in ("TDryBul", "HGloHor")},
                            config.STEP_S)  # fmt: skip
    all_days = np.arange(start_day, start_day + n_days)
    days = all_days[np.asarray(occupied_day(all_days, protocol))]
    z = [ForecastReader(_WeatherAt(server, d * config.DAY_S)).day_context_c(int(d))  # type: ignore[arg-type]
         for d in days]  # fmt: skip
    return Contexts(days=days, z_c=np.array(z), protocol=protocol)


# --------------------------------------------------------------------------------------
# the stand-in day
# --------------------------------------------------------------------------------------
def _occupied_times(day: int, protocol: str) -> tuple[np.ndarray, np.ndarray]:
    """The day's sample times t_{k+1} [s] and its occupied-hours mask (a ValueError if the
    day has none)."""
    t = day_sample_times_s(day)
    occ = occupied_mask(t, protocol)
    if not occ.any():
        raise ValueError(f"day {day} has no occupied hours under protocol {protocol!r}")
    return t, occ


def daytime_mean_c(
    theta: Sequence[float], day: int, protocol: str = config.DEFAULT_PROTOCOL, *,
    masking: bool = True,
) -> float:  # fmt: skip
    """The stand-in's daytime mean indoor temperature T_ave [degC] of ``day`` under theta =
    (theta1 EUR/kWh, theta2 degC): the mean of the MPC's lower bounds over the occupied
    hours (:func:`cpbo_lite.schedule.lower_bound_c`, each bound on y(k+1) decided by the
    price p_{k+1}); with ``masking=False``, theta2 itself."""
    t, occ = _occupied_times(day, protocol)
    if not masking:
        return float(theta[1])
    return float(lower_bound_c(t, heating_price(t), theta, protocol)[occ].mean())


def day_discomfort(
    t_ave_c: float, z_c: float, day: int, protocol: str = config.DEFAULT_PROTOCOL,
    pmv: PMVSettings | None = None,
) -> float:  # fmt: skip
    """The comfort occupant's discomfort d of ``day`` with the zone at ``t_ave_c`` [degC]
    through its occupied hours and the day's mean outdoor temperature ``z_c`` [degC]
    (:func:`cpbo_lite.occupants.discomfort`)."""
    _, occ = _occupied_times(day, protocol)
    y = np.full(occ.shape, float(t_ave_c))
    return discomfort(y, np.array([float(z_c)]), occ, pmv).total


def policy_losses(
    theta1: float, theta2_c: Sequence[float], ctx: Contexts, *, masking: bool = True
) -> np.ndarray:
    """Discomfort d per occupied day of ``ctx`` under theta = (``theta1``, ``theta2_c[i]``)
    on day i."""
    th2 = np.asarray(theta2_c, dtype=float)
    if th2.shape != ctx.days.shape:
        raise ValueError(f"theta2_c needs one value per day of ctx ({ctx.days.size}), got "
                         f"shape {th2.shape}")  # fmt: skip
    return np.array([
        day_discomfort(daytime_mean_c((theta1, t2), int(d), ctx.protocol, masking=masking),
                       z, int(d), ctx.protocol)
        for d, z, t2 in zip(ctx.days, ctx.z_c, th2, strict=True)
    ])  # fmt: skip


# --------------------------------------------------------------------------------------
# the tuner on the stand-in and the reference policies
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TunerRun:
    """One seed of a tuner on the stand-in: per occupied day its theta, T_ave [degC], d
    and the answer q (None on the first day)."""

    theta: np.ndarray  #: (n_days, 2), theta1 EUR/kWh and theta2 degC
    t_ave_c: np.ndarray
    d: np.ndarray
    q: tuple[int | None, ...]

    @property
    def loss(self) -> float:
        """Sum of d over the occupied days."""
        return float(self.d.sum())


def run_tuner(
    settings: PBOSettings, ctx: Contexts, *, contextual: bool, seed: int, masking: bool = True,
    occupant: Occupant | None = None,
) -> TunerRun:  # fmt: skip
    """Algorithm 1 on the stand-in, day by day as the tuning loop runs it
    (:func:`cpbo_lite.tuning.run`): propose theta_t at z_t (clipped to the tuner's
    context bounds), live the day, answer q_t against the previous occupied day.

    ``occupant`` defaults to the noiseless comfort occupant; any comfort occupant answers
    with its own :meth:`Occupant.feedback`."""
    occ = Occupant(kind="comfort") if occupant is None else occupant
    if occ.kind != "comfort":
        raise ValueError(f"occupant must be a comfort occupant, got kind {occ.kind!r}")
    tuner = PreferenceTuner(settings, contextual=contextual, seed=seed)
    thetas, t_aves, ds, qs = [], [], [], []
    j_prev = math.nan
    for day, z in zip(ctx.days, ctx.z_c, strict=True):
        theta = tuner.propose(float(np.clip(z, *settings.context_bounds)))
        t_ave = daytime_mean_c(theta, int(day), ctx.protocol, masking=masking)
        d = day_discomfort(t_ave, float(z), int(day), ctx.protocol, occ.pmv)
        j = occ.utility(cost_eur=math.nan, discomfort_total=d)
        q = None
        if math.isfinite(j_prev):
            q = occ.feedback(j, j_prev, day=int(day))
            tuner.observe(q)
        j_prev = j
        thetas.append(theta)
        t_aves.append(t_ave)
        ds.append(d)
        qs.append(q)
    return TunerRun(np.array(thetas), np.array(t_aves), np.array(ds), tuple(qs))


@dataclass(frozen=True)
class References:
    """The reference policies' losses (sums of d over the occupied days) on one stand-in.

    Attributes
    ----------
    constant_losses : loss of each constant theta2 of the scan at theta1 = max Theta1.
    best_constant_c : the scan's best constant theta2 [degC].
    best_constant_loss : its loss.
    rule_loss : loss of theta2 = clip(z + 20, 20, 26) degC at theta1 = max Theta1.
    baseline_loss : loss of the baseline day, the zone at :data:`cpbo_lite.config.BASELINE_OCCUPIED_SETPOINT_C`.
    """

    constant_losses: dict[float, float]
    best_constant_c: float
    best_constant_loss: float
    rule_loss: float
    baseline_loss: float


def references(
    ctx: Contexts, *, masking: bool = True, theta1: float | None = None,
    scan_c: Sequence[float] = config.REFERENCE_THETA2_C,
) -> References:  # fmt: skip
    """The best constant theta2 of ``scan_c``, the rule and the baseline on ``ctx``;
    ``theta1`` defaults to the top of Theta1 (:data:`config.THETA1_BOUNDS_EUR_PER_KWH`)."""
    t1 = config.THETA1_BOUNDS_EUR_PER_KWH[1] if theta1 is None else float(theta1)
    if len(scan_c) == 0:
        raise ValueError("scan_c must hold at least one theta2 [degC]")
    n = ctx.days.size
    const = {float(c): float(policy_losses(t1, np.full(n, c), ctx, masking=masking).sum())
             for c in scan_c}  # fmt: skip
    best = min(const, key=lambda c: const[c])
    rule = policy_losses(t1, np.asarray(theta2_target_c(ctx.z_c)), ctx, masking=masking).sum()
    base = sum(day_discomfort(config.BASELINE_OCCUPIED_SETPOINT_C, z, int(d), ctx.protocol)
               for d, z in zip(ctx.days, ctx.z_c, strict=True))  # fmt: skip
    return References(constant_losses=const, best_constant_c=best,
                      best_constant_loss=const[best], rule_loss=float(rule),
                      baseline_loss=float(base))  # fmt: skip


def run_seeds(
    settings: PBOSettings, ctx: Contexts, *, contextual: bool = True, masking: bool = True,
    seeds: Sequence[int] = range(config.N_SEEDS), refs: References | None = None,
) -> pd.DataFrame:  # fmt: skip
    """Per seed: the tuner's loss, the references' losses, the improvement over the
    baseline day [%] and the learning share (0 = the best constant, 1 = the rule), for
    the tuner and, as columns ``*_constant`` and ``*_rule``, for the two references."""
    refs = references(ctx, masking=masking) if refs is None else refs
    rows = []
    for s in seeds:
        run = run_tuner(settings, ctx, contextual=contextual, seed=int(s), masking=masking)
        rows.append({"seed": int(s), "loss": run.loss})
    out = pd.DataFrame(rows)
    base = refs.baseline_loss
    out["best_constant_c"] = refs.best_constant_c
    out["loss_constant"] = refs.best_constant_loss
    out["loss_rule"] = refs.rule_loss
    out["loss_baseline"] = base
    out["improvement_pct"] = relative_improvement_pct(base, out["loss"])
    out["improvement_constant_pct"] = relative_improvement_pct(base, [refs.best_constant_loss])[0]
    out["improvement_rule_pct"] = relative_improvement_pct(base, [refs.rule_loss])[0]
    out["learning_share"] = learning_share(out["loss"].to_numpy(), refs.best_constant_loss,
                                           refs.rule_loss)  # fmt: skip
    return out


# --------------------------------------------------------------------------------------
# the table of variants
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Variant:
    """A row of :func:`standin_table`: tuner settings, contextual or static, masking."""

    name: str
    settings: PBOSettings
    contextual: bool = True
    masking: bool = True


def standard_variants(n_days: int, base: PBOSettings | None = None) -> list[Variant]:
    """The table's rows, each with and without masking: the tuner's settings as they come
    (``base``, default ``PBOSettings()``: the paper's constant beta), contextual and static;
    the beta0 sqrt(t + 1) variant (:func:`cpbo_lite.choices.sqrt_beta_variant`); the constant
    beta doubled; and the default with a z lengthscale halved and doubled. ``n_days`` (the
    occupied days of a run) is kept for callers and checked to hold comparisons."""
    from .choices import sqrt_beta_variant  # the variants' one owner; heavy imports

    if n_days < 2:
        raise ValueError(f"n_days must be >= 2 (a run with comparisons), got {n_days}")
    s0 = PBOSettings() if base is None else base
    sqrt = sqrt_beta_variant(s0)
    ls = s0.lengthscales
    kinds = [
        ("default", s0, True),
        ("default, static", s0, False),
        (f"beta {sqrt.beta0:g} sqrt(t+1)", sqrt, True),
        (f"beta constant {2 * s0.beta0:g}", dataclasses.replace(s0, beta0=2 * s0.beta0), True),
        (f"default, z lengthscale {ls[2] / 2:g}",
         dataclasses.replace(s0, lengthscales=(ls[0], ls[1], ls[2] / 2)), True),
        (f"default, z lengthscale {ls[2] * 2:g}",
         dataclasses.replace(s0, lengthscales=(ls[0], ls[1], ls[2] * 2)), True),
    ]  # fmt: skip
    return [Variant(name, s, contextual=c, masking=m)
            for m in (True, False) for name, s, c in kinds]  # fmt: skip


def _settings_text(s: PBOSettings) -> str:
    beta = f"{s.beta0:.3g}" if s.beta_growth == "constant" else f"{s.beta0:.3g} sqrt(t+1)"
    return f"beta {beta}, lengthscales {tuple(round(v, 3) for v in s.lengthscales)}"


def standin_table(
    ctx: Contexts, variants: Sequence[Variant], seeds: Sequence[int] = range(config.N_SEEDS)
) -> pd.DataFrame:
    """One row per variant: median and interquartile range (25-75 %) over ``seeds`` of the
    improvement over the baseline day [%] and of the learning share, the references'
    improvements [%], and the row's wall time [s] (for information only)."""
    refs = {m: references(ctx, masking=m) for m in {v.masking for v in variants}}
    rows = []
    for v in variants:
        t0 = time.perf_counter()
        r = run_seeds(v.settings, ctx, contextual=v.contextual, masking=v.masking,
                      seeds=seeds, refs=refs[v.masking])  # fmt: skip
        wall = time.perf_counter() - t0
        row: dict[str, object] = {"variant": v.name, "contextual": v.contextual,
                                  "masking": v.masking, "settings": _settings_text(v.settings)}
        for col, name in (("improvement_pct", "improvement"), ("learning_share", "share")):
            q25, med, q75 = np.quantile(r[col].to_numpy(), [0.25, 0.5, 0.75])
            row |= {f"{name}_median": med, f"{name}_q25": q25, f"{name}_q75": q75}
        row |= {"seeds_worse_than_baseline": int((r["improvement_pct"] < 0).sum()),
                "best_constant_c": refs[v.masking].best_constant_c,
                "improvement_constant_pct": float(r["improvement_constant_pct"].iloc[0]),
                "improvement_rule_pct": float(r["improvement_rule_pct"].iloc[0]),
                "n_days": int(ctx.days.size), "n_seeds": len(r), "wall_s": wall}  # fmt: skip
        rows.append(row)
    return pd.DataFrame(rows)


def format_table(table: pd.DataFrame) -> str:
    """The table as aligned text: medians with their interquartile ranges."""
    lines = [f"{'variant':44s} {'ctx':>3s} {'mask':>4s} {'improvement % [IQR]':>24s} "
             f"{'share [IQR]':>22s} {'worse':>5s} {'s':>6s}"]  # fmt: skip
    for _, r in table.iterrows():
        lines.append(
            f"{r['variant']:44s} {'yes' if r['contextual'] else 'no':>3s} "
            f"{'on' if r['masking'] else 'off':>4s} "
            f"{r['improvement_median']:+7.1f} [{r['improvement_q25']:+6.1f}, "
            f"{r['improvement_q75']:+6.1f}] "
            f"{r['share_median']:+6.2f} [{r['share_q25']:+5.2f}, {r['share_q75']:+5.2f}] "
            f"{r['seeds_worse_than_baseline']:5d} {r['wall_s']:6.1f}"
        )
    for m, g in table.groupby("masking", sort=False):
        r = g.iloc[0]
        lines.append(f"references, masking {'on' if m else 'off'}: best constant theta2 = "
                     f"{r['best_constant_c']:g} C {r['improvement_constant_pct']:+.1f} %, "
                     f"rule clip(z + 20, 20, 26) {r['improvement_rule_pct']:+.1f} %")  # fmt: skip
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> Mapping[str, pd.DataFrame]:
    """Print the stand-in's table for each protocol (``--seeds``, ``--protocols``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=config.N_SEEDS)
    ap.add_argument("--protocols", nargs="+", default=list(config.PROTOCOLS),
                    choices=config.PROTOCOLS)  # fmt: skip
    args = ap.parse_args(argv)
    out = {}
    for p in args.protocols:
        ctx = tuning_contexts(p)
        t0 = time.perf_counter()
        table = standin_table(ctx, standard_variants(ctx.days.size), range(args.seeds))
        print(f"\nprotocol {p!r}: {ctx.days.size} occupied days, {args.seeds} seeds, "
              f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
        print(format_table(table))
        out[p] = table
    return out


if __name__ == "__main__":
    main()
