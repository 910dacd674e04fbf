"""What the paper leaves open and what the project chose, next to what the paper says.

The paper gives no values for its tuner's settings (kernel, lengthscales, B, beta, grid,
theta_0), and does not say how its heating price relates to BOPTEST's, which PMV inputs are
its "standard default values", whether the simulated occupant answers with noise, or how
z_t is known on the morning of day t. :func:`tuner_choices` lists the tuner's settings read
from :class:`cpbo_lite.pbo.PBOSettings` itself (a field without a row is an error, so the
table cannot fall behind the code); :func:`other_choices` lists the rest, with the values
read from the code that uses them; :func:`markdown` formats a list for the README and the
notebooks. :func:`sqrt_beta_variant` is the variant whose width grows as sqrt(t), reported
beside the paper's constant beta.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import config
from .inputs import price_shape_mapped
from .occupants import ADAPTIVE_OFFSET_C, PMVSettings
from .pbo import SQRT_BETA0, PBOSettings
from .report import SQRT_BETA_SECTION, cell, signed
from .schedule import daytime_prices
from .tuning import RunConfig


@dataclass(frozen=True)
class Choice:
    """One thing the paper leaves open: what it is, what the paper says, what we use, why."""

    key: str  #: a PBOSettings field, or "price", "daytime", "pmv", "answers", "context"
    what: str
    paper: str
    ours: str
    why: str


_MEASURED = ("measured on the synthetic problems of `tests/test_pbo.py` "
             "(`python benchmarks/bench_pbo.py --defaults` reruns the sweep)")

def _range_text(bounds: tuple[float, float]) -> str:
    """``[lo, hi]`` as the paper writes an interval (``:g``, a typographic minus)."""
    return f"[{signed(bounds[0])}, {signed(bounds[1])}]"


def _theta_text(bounds: config.ThetaBounds) -> str:
    """Θ as ``[a, b] EUR/kWh × [c, d] °C``."""
    return f"{_range_text(bounds[0])} EUR/kWh × {_range_text(bounds[1])} °C"


#: For each field of PBOSettings (beta0 and beta_growth share a row): what it is, what the
#: paper says and why we chose our value.
_TUNER: dict[str, tuple[str, str, str]] = {
    "kernel": ("kernel k", "continuous and bounded by 1 (Sec. 3); no kernel named",
               "the squared exponential is continuous with k <= 1, as Sec. 3 requires"),
    "lengthscales": ("lengthscales of (θ1, θ2, z), inputs scaled to [0, 1]", "not given",
                     f"{_MEASURED}: 0.3 gave the lowest regret, 0.2 about as low, 0.5 more"),
    "B": ("RKHS norm bound B [logit units]", "assumed to exist (Sec. 3); no value",
          f"{_MEASURED}: B = 1 gave more regret at every lengthscale"),
    "beta0": ("confidence-set width β [nats]",
              "one constant β (Sec. 3 and Algorithm 1); no value",
              "the paper's one constant β; its value by a rule fixed before the sweep, "
              f"{_MEASURED}: the lowest mean cumulative regret of contextual PBO over 60 "
              "days, widths within one paired standard error of it tied, ties broken by "
              "static PBO's simple regret (β = 0.25, added below the grid afterwards, tied "
              "with 0.5 and lost the tie-break). The "
              "likelihood-ratio sets of Xu et al. (2024) widen as √t with the comparisons: "
              f"β(t) = {SQRT_BETA0:g} √(t + 1) (β0 from the same sweep) is reported beside "
              f"it (notebook 04, section `{SQRT_BETA_SECTION}`)"),
    "grid_size": ("grid of Θ searched by Algorithm 1",
                  "a grid search over Θ (Sec. 3); no resolution",
                  "θ2 in steps of {d2:.2f} °C and θ1 in steps of {d1:.4f} EUR/kWh; each "
                  "day's proposal solves one small convex problem per grid point, so the "
                  "grid's size is the tuner's cost"),
    "theta0": ("first parameter θ0", "required by Algorithm 1; the runs use 'different random "
               "initializations' (Sec. 5.2)", "each seed draws its own θ0, as the paper's runs"),
    "theta_bounds": ("Θ", f"{_theta_text(config.THETA_BOUNDS)} (Sec. 4.2)", "the paper's"),
    "context_bounds": ("context range 𝒵 (z scaled by it)",
                       f"{_range_text(config.CONTEXT_BOUNDS_C)} °C (Sec. 4.2)",
                       "the paper's; a day's z outside it is clipped to it"),
    "jitter": ("jitter added to the kernel matrix's diagonal", "not given (numerics)",
               "keeps the Cholesky factor of K defined when two days repeat one point"),
}


def _ours(s: PBOSettings, name: str) -> str:
    if name == "kernel":
        return {"se": "squared exponential (`se`)", "matern52": "Matérn 5/2 (`matern52`)"}.get(
            s.kernel, s.kernel)
    if name == "lengthscales":
        return ", ".join(f"{v:g}" for v in s.lengthscales)
    if name == "beta0":
        if s.beta_growth == "constant":
            return f"β = {s.beta0:g}, constant"
        return f"β(t) = {s.beta0:g} √(t + 1), t = comparisons so far"
    if name == "grid_size":
        return f"{s.grid_size} × {s.grid_size} = {s.grid_size ** 2} points"
    if name == "theta0":
        return ("drawn uniformly from Θ with the run's seed" if s.theta0 is None
                else f"{s.theta0[0]:g} EUR/kWh, {s.theta0[1]:g} °C")  # fmt: skip
    if name == "theta_bounds":
        (a, b), (c, d) = s.theta_bounds
        return f"[{a:g}, {b:g}] EUR/kWh × [{c:g}, {d:g}] °C"
    if name == "context_bounds":
        return f"[{s.context_bounds[0]:g}, {s.context_bounds[1]:g}] °C"
    return f"{getattr(s, name):g}"


def tuner_choices(settings: PBOSettings | None = None) -> list[Choice]:
    """The tuner's settings (default :class:`PBOSettings`) next to what the paper gives."""
    s = settings or PBOSettings()
    names = [f.name for f in dataclasses.fields(PBOSettings) if f.name != "beta_growth"]
    missing = [n for n in names if n not in _TUNER]
    if missing:
        raise KeyError(f"PBOSettings fields without a row in cpbo_lite.choices._TUNER: {missing}")
    (lo1, hi1), (lo2, hi2) = s.theta_bounds
    steps = {"d1": (hi1 - lo1) / (s.grid_size - 1), "d2": (hi2 - lo2) / (s.grid_size - 1)}
    return [Choice(n, _TUNER[n][0], _TUNER[n][1], _ours(s, n), _TUNER[n][2].format(**steps))
            for n in names]  # fmt: skip


def other_choices() -> list[Choice]:
    """The experiment's other open points: price, daytime, PMV inputs, noise, the context."""
    price = price_shape_mapped()
    shape = np.asarray(config.DK1_PRICE_SHAPE_EUR_PER_KWH)
    prices = daytime_prices()
    p_day, p_day_max = float(prices.min()), float(prices.max())
    lo1, hi1 = config.THETA1_BOUNDS_EUR_PER_KWH
    pmv = PMVSettings()
    noise = {f.name: f.default for f in dataclasses.fields(RunConfig)}["noise_scale"]
    return [
        Choice("price", "heating price p",
               "a 'highly dynamic' price read from BOPTEST; Θ1 = "
               f"{_range_text(config.THETA1_BOUNDS_EUR_PER_KWH)} EUR/kWh 'taken directly from "
               "BOPTEST' (Sec. 4)",
               f"BOPTEST's day of Nord Pool DK1 prices (hourly, {shape.min():.5f} to "
               f"{shape.max():.5f} EUR/kWh) mapped affinely onto Θ1 ({price.min():.4f} to "
               f"{price.max():.4f} EUR/kWh), constant within each hour, the same every day; "
               f"daytime prices {p_day:.4f} to {p_day_max:.4f} EUR/kWh",
               "no BOPTEST price of this test case spans Θ1 (its district heating costs a "
               "constant 0.0828 EUR/kWh); the mapping keeps BOPTEST's daily shape and the "
               f"paper's range. Hence any θ1 below {p_day:.4f} leaves θ2 without effect, as "
               f"every daytime price is above it ({100 * (p_day - lo1) / (hi1 - lo1):.0f} % "
               "of Θ1)"),
        Choice("daytime", "daytime", "'daytime' and 'night time' bounds; 'daytime hours when the "
               "occupant is present' for the discomfort (Sec. 4)",
               f"{config.DAYTIME_START_H:02.0f}:00-{config.DAYTIME_END_H:02.0f}:00",
               "BOPTEST's occupied hours of this test case (its comfort bounds); on which "
               "days the occupant is present is the protocol, reported both ways in "
               "`figures/REPRODUCTION.md`"),
        Choice("pmv", "PMV inputs", "'standard default values, except for indoor temperature' "
               "(Sec. 4.2)",
               f"air speed {pmv.air_speed_m_s:g} m/s, relative humidity "
               f"{pmv.rel_humidity_pct:g} %, {pmv.met:g} met, {pmv.clo:g} clo, external work "
               f"{pmv.external_work_met:g} met, mean radiant = air temperature, ISO "
               f"{pmv.iso_edition}",
               "ISO 7730's still indoor air, mid-range humidity, sedentary office work and "
               "winter indoor clothing; the zone model has no separate radiant temperature"),
        Choice("answers", "the occupant's answers", "q_t is modelled as Bernoulli with probability "
               "σ(J_t − J_{t−1}) (Sec. 3); the simulations' occupant is not described further",
               "noiseless, q_t = 1 exactly when J_t ≥ J_{t−1}" if noise == 0 else
               f"Bradley-Terry noise of scale {noise:g}",
               "the paper's definition of the indicator (Sec. 3); a noise scale is an option "
               "(`RunConfig.noise_scale`), so results are the tuner's, not an answer's luck"),
        Choice("context", "the context z_t",
               "the daily average outdoor temperature T_env (Sec. 4.2); "
               "Algorithm 1 needs z_t to propose θ_t, before day t",
               "the mean of the day's 96 outdoor temperatures of the weather file the building "
               "runs on: a perfect forecast, known in the morning; the comfort occupant's "
               f"T_env (target T_env + {ADAPTIVE_OFFSET_C:g} °C) is the same number",
               "the MPC's forecasts are the weather file too; a forecast error would be a "
               "second, unstated disturbance"),
    ]


def markdown(choices: list[Choice], keys: tuple[str, ...] | None = None) -> str:
    """A Markdown table: what, the paper, ours, why (only the rows of ``keys`` if given)."""

    if keys is not None:
        unknown = set(keys) - {c.key for c in choices}
        if unknown:
            raise KeyError(f"no choice {sorted(unknown)}; the keys are {[c.key for c in choices]}")
    rows = ["| | the paper | ours | why |", "|---|---|---|---|"]
    rows += [f"| {cell(c.what)} | {cell(c.paper)} | {cell(c.ours)} | {cell(c.why)} |"
             for c in choices if keys is None or c.key in keys]  # fmt: skip
    return "\n".join(rows)


#: The README's generated tables of choices lie between these two lines.
README_BEGIN = "<!-- choices: generated from the settings by cpbo_lite.choices -->"
README_END = "<!-- end of the generated choices -->"


def readme_block() -> str:
    """The README's block: the tuner's settings and the other choices."""
    return "\n".join([README_BEGIN, "", "The tuner (`PBOSettings`):", "",
                      markdown(tuner_choices()), "", "The experiment:", "",
                      markdown(other_choices()), "", README_END])  # fmt: skip


def sqrt_beta_variant(settings: PBOSettings) -> PBOSettings:
    """The variant of ``settings`` whose confidence-set width grows with the comparisons,
    beta(t) = SQRT_BETA0 * sqrt(t + 1) nats (:data:`cpbo_lite.pbo.SQRT_BETA0`), the growth
    of the likelihood-ratio sets of Xu et al. (2024); every other setting is kept."""
    if not isinstance(settings, PBOSettings):
        raise TypeError(f"settings must be a PBOSettings, got {type(settings).__name__}")
    return dataclasses.replace(settings, beta_growth="sqrt", beta0=SQRT_BETA0)
