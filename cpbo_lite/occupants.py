"""Simulated occupants: a day's utility J_t and the pairwise answer q_t (paper, Sec. 4.2).

Two occupant types judge each closed-loop day:

* energy-focused, ``J = -c_t`` with the day's heating bill
  ``c_t = integral of Q(tau) p(tau) dtau`` [EUR], ``Q`` = ``reaQHea_y`` [W] and ``p`` the
  heating price [EUR/kWh];
* comfort-focused, ``J = -d_t`` with the discomfort
  ``d_t = mean_daytime PPD(y) + 100 (T_ave - (T_env + 20))^2``, PPD [%] from the ISO 7730
  PMV model at the indoor air temperature ``y``, ``T_ave`` the daytime mean indoor
  temperature [C] and ``T_env`` the day's mean outdoor temperature [C].

At the end of day t the occupant answers ``q_t = 1`` ("prefer today") when
``J_t >= J_{t-1}``, else 0 (paper, Sec. 3). Optionally the answer is drawn from the
Bradley-Terry model of the paper, ``P(q_t = 1) = sigma((J_t - J_{t-1}) / s)``, with a noise
scale ``s`` in utility units and a seeded generator per day (so a resumed run draws the same
answers).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .config import STEP_S, THETA2_BOUNDS_C

if TYPE_CHECKING:
    import pandas as pd

#: Joules per kWh: W * s * EUR/kWh / J_PER_KWH = EUR.
J_PER_KWH: float = 3.6e6
#: Weight of the adaptive-comfort term (paper, Sec. 4.2: "100 (T_ave - (T_env + 20))^2").
ADAPTIVE_WEIGHT: float = 100.0
#: Offset of the preferred indoor temperature over the outdoor mean [K] (paper, Sec. 4.2).
ADAPTIVE_OFFSET_C: float = 20.0

OCCUPANT_KINDS: tuple[str, ...] = ("energy", "comfort")


@dataclass(frozen=True, kw_only=True)
class PMVSettings:
    """Inputs of the ISO 7730 PMV/PPD model other than the air temperature.

    The paper keeps "all parameters in the PMV model at standard default values, except for
    indoor temperature" (Sec. 4.2); the paper does not list them,
    so the values below are ISO 7730's for a sedentary office occupant in winter. The mean
    radiant temperature is the air temperature (the zone model has no separate radiant
    temperature; :func:`ppd_percent`).
    """

    #: Relative air speed [m/s]; 0.1 m/s is ISO 7730's still indoor air.
    air_speed_m_s: float = 0.1
    #: Relative humidity [%]; mid-range of ISO 7730's comfortable 30-70 %.
    rel_humidity_pct: float = 50.0
    #: Metabolic rate [met]; 1.2 met = sedentary office work (ISO 7730, Table B.1).
    met: float = 1.2
    #: Clothing insulation [clo]; 1.0 clo = typical winter indoor clothing (ISO 7730, Annex C).
    clo: float = 1.0
    #: External work [met]; 0 for office occupants (ISO 7730 default).
    external_work_met: float = 0.0
    #: ISO 7730 edition passed to pythermalcomfort (both editions use the same equations).
    iso_edition: str = "7730-2005"

    def __post_init__(self) -> None:
        checks = {
            "air_speed_m_s": (self.air_speed_m_s, 0.0, 1.0),
            "rel_humidity_pct": (self.rel_humidity_pct, 0.0, 100.0),
            "met": (self.met, 0.8, 4.0),
            "clo": (self.clo, 0.0, 2.0),
        }
        for name, (value, lo, hi) in checks.items():
            if not (lo <= value <= hi):
                raise ValueError(
                    f"PMVSettings.{name} must lie in [{lo}, {hi}] (ISO 7730 range), got {value}"
                )


def theta2_target_c(
    z_c: float | np.ndarray | pd.Series, bounds: tuple[float, float] = THETA2_BOUNDS_C
) -> np.ndarray | pd.Series:
    """The comfort occupant's preferred daytime mean indoor temperature z + 20 C, clipped to
    Theta's theta2 range ``bounds`` [C]: the theta2 that tracks the adaptive term's target
    (the rule of the reference policy, :func:`cpbo_lite.tuning.rule_theta`)."""
    return np.clip(z_c + ADAPTIVE_OFFSET_C, *bounds)



def ppd_percent(t_air_c: np.ndarray | float, settings: PMVSettings | None = None) -> np.ndarray:
    """Predicted percentage of dissatisfied [%] at air temperature(s) ``t_air_c`` [C].

    The radiant temperature equals the air temperature; the other inputs come from
    ``settings``. ISO 7730's applicability limits are *not* applied (pythermalcomfort would
    return NaN below 10 C or for |PMV| > 2), so a cold zone counts as dissatisfying (PPD
    tends to 100 %) instead of silently dropping out of the mean.
    """
    s = settings or PMVSettings()
    t = np.asarray(t_air_c, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("t_air_c must be finite temperatures in C (got NaN or inf)")
    flat = np.atleast_1d(t).ravel()
    res = _pmv_ppd_iso()(
        tdb=flat,
        tr=flat,
        vr=s.air_speed_m_s,
        rh=s.rel_humidity_pct,
        met=s.met,
        clo=s.clo,
        wme=s.external_work_met,
        model=s.iso_edition,
        limit_inputs=False,
        round_output=False,
    )
    return np.asarray(res.ppd, dtype=float).reshape(t.shape)


@functools.cache
def _pmv_ppd_iso() -> Callable[..., Any]:
    """pythermalcomfort's ISO 7730 PMV/PPD, imported at the first PPD: the package compiles
    its models with numba when imported (about a second), which a process that computes no
    PPD should not pay."""
    from pythermalcomfort.models import pmv_ppd_iso

    return pmv_ppd_iso


def energy_cost_eur(
    heating_power_w: np.ndarray, price_eur_per_kwh: np.ndarray, *, dt_s: float = STEP_S
) -> float:
    """The day's heating bill c_t = sum_k Q_k p_k dt [EUR].

    Parameters
    ----------
    heating_power_w : district-heating power per step [W] (``reaQHea_y``), taken as the
        step's mean (zero-order hold).
    price_eur_per_kwh : heating price during each step [EUR/kWh], same length.
    dt_s : step length [s], default 900 s.
    """
    q = np.asarray(heating_power_w, dtype=float)
    p = np.asarray(price_eur_per_kwh, dtype=float)
    if q.shape != p.shape or q.ndim != 1:
        raise ValueError(
            "heating_power_w and price_eur_per_kwh must be 1-D arrays of the same length, "
            f"got shapes {q.shape} and {p.shape}"
        )
    if dt_s <= 0:
        raise ValueError(f"dt_s must be > 0 s, got {dt_s}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(p))):
        raise ValueError("heating_power_w and price_eur_per_kwh must be finite")
    return float(np.sum(q * p) * dt_s / J_PER_KWH)


@dataclass(frozen=True)
class Discomfort:
    """The comfort-focused occupant's discomfort of one day and its parts."""

    ppd_mean_pct: float  #: mean daytime PPD [%]
    adaptive: float  #: 100 (T_ave - (T_env + 20))^2 [K^2, weighted]
    t_ave_c: float  #: daytime mean indoor temperature [C]
    t_env_c: float  #: the day's mean outdoor temperature [C]

    @property
    def total(self) -> float:
        """d_t = mean daytime PPD + adaptive term."""
        return self.ppd_mean_pct + self.adaptive


def discomfort(
    t_zone_c: np.ndarray,
    t_out_c: np.ndarray,
    daytime: np.ndarray,
    settings: PMVSettings | None = None,
) -> Discomfort:
    """Discomfort d_t of one day (paper, Sec. 4.2).

    Parameters
    ----------
    t_zone_c : indoor air temperature per step [C].
    t_out_c : outdoor dry-bulb temperature per step over the whole day [C]; its mean is
        T_env.
    daytime : boolean mask (same length as ``t_zone_c``) of the daytime steps, over which
        the PPD mean and T_ave are taken (uniform steps, so the time average is the mean).
    settings : PMV inputs other than the air temperature.
    """
    y = np.asarray(t_zone_c, dtype=float)
    mask = np.asarray(daytime, dtype=bool)
    t_out = np.asarray(t_out_c, dtype=float)
    if y.ndim != 1 or mask.shape != y.shape:
        raise ValueError(
            f"t_zone_c and daytime must be 1-D of the same length, got {y.shape} and {mask.shape}"
        )
    if not mask.any():
        raise ValueError("daytime mask selects no step; the day needs daytime samples")
    if t_out.size == 0 or not np.all(np.isfinite(t_out)):
        raise ValueError("t_out_c must be a non-empty array of finite temperatures in C")
    y_day = y[mask]
    ppd_mean = float(np.mean(ppd_percent(y_day, settings)))
    t_ave = float(np.mean(y_day))
    t_env = float(np.mean(t_out))
    adaptive = ADAPTIVE_WEIGHT * (t_ave - (t_env + ADAPTIVE_OFFSET_C)) ** 2
    return Discomfort(ppd_mean_pct=ppd_mean, adaptive=float(adaptive), t_ave_c=t_ave, t_env_c=t_env)


def utility(kind: str, *, cost_eur: float, discomfort_total: float) -> float:
    """J_t of an occupant of type ``kind``: -c_t (energy) or -d_t (comfort)."""
    if kind == "energy":
        return -float(cost_eur)
    if kind == "comfort":
        return -float(discomfort_total)
    raise ValueError(f"occupant kind must be one of {OCCUPANT_KINDS}, got {kind!r}")


@dataclass(frozen=True, kw_only=True)
class Occupant:
    """An occupant who answers "do you prefer today over yesterday?".

    Attributes
    ----------
    kind : "energy" (J = -c_t) or "comfort" (J = -d_t).
    noise_scale : Bradley-Terry scale s in J's units (EUR for energy, discomfort points for
        comfort); 0 (default) is the noiseless occupant, q = 1 iff J_t >= J_{t-1}: the
        paper's indicator of Sec. 3 (whether its simulated occupant answers noisily, the
        paper does not say).
    seed : seed of the answers' noise (only used when ``noise_scale > 0``).
    pmv : PMV inputs of the comfort occupant.
    """

    kind: str
    noise_scale: float = 0.0
    seed: int = 0
    pmv: PMVSettings = PMVSettings()

    def __post_init__(self) -> None:
        if self.kind not in OCCUPANT_KINDS:
            raise ValueError(f"Occupant.kind must be one of {OCCUPANT_KINDS}, got {self.kind!r}")
        if not (np.isfinite(self.noise_scale) and self.noise_scale >= 0):
            raise ValueError(f"Occupant.noise_scale must be >= 0, got {self.noise_scale}")

    def utility(self, *, cost_eur: float, discomfort_total: float) -> float:
        """This occupant's J_t of a day."""
        return utility(self.kind, cost_eur=cost_eur, discomfort_total=discomfort_total)

    def preference_probability(self, j_today: float, j_yesterday: float) -> float:
        """P(q_t = 1): 1/0 without noise, sigma((J_t - J_{t-1}) / s) with noise."""
        diff = float(j_today) - float(j_yesterday)
        if not np.isfinite(diff):
            raise ValueError(f"utilities must be finite, got {j_today} and {j_yesterday}")
        if self.noise_scale == 0:
            return 1.0 if diff >= 0 else 0.0
        x = diff / self.noise_scale
        # numerically stable logistic sigmoid
        return float(1.0 / (1.0 + np.exp(-x)) if x >= 0 else np.exp(x) / (1.0 + np.exp(x)))

    def feedback(self, j_today: float, j_yesterday: float, *, day: int) -> int:
        """q_t in {0, 1} for day ``day`` (an integer; it seeds that day's draw)."""
        p = self.preference_probability(j_today, j_yesterday)
        if self.noise_scale == 0:
            return int(p)
        rng = np.random.default_rng([int(self.seed), int(day)])
        return int(rng.random() < p)
