"""The experiments of notebooks 01 and 02: ARX identification and a closed-loop week.

Both drive a building (:class:`cpbo_lite.building.BuildingLike`) with the closed-loop engine
(:func:`cpbo_lite.engine.run_steps`) and return its step tables: notebook 01 a warm-up, a
week of randomised bang-bang excitation (training data) and two weeks under the baseline
controller (test data) with the ARX model fitted on them; notebook 02 a week under the
economic MPC and, from the same saved state, under the baseline controller.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from . import config
from .arx import ARXModel, ARXSettings, fit_arx, mae, predict_free_run, predict_one_step
from .building import BuildingLike
from .engine import (
    arx_data,
    arx_history,
    excitation_policy,
    last_y_c,
    mpc_policy,
    run_steps,
    sample_bounds,
    total_cost_eur,
    total_energy_kwh,
    violation_kh,
)
from .excitation import ExcitationSettings
from .mpc import MPCController, MPCSettings


def _run_days(building: BuildingLike, start_day: int, end_day: int, *args: Any,
              **kwargs: Any) -> pd.DataFrame:
    """:func:`cpbo_lite.engine.run_steps` from ``start_day`` to ``end_day`` [day of year]."""
    return run_steps(building, start_day * config.DAY_S,
                     (end_day - start_day) * config.STEPS_PER_DAY, *args, **kwargs)  # fmt: skip


def _warm_up(building: BuildingLike, start_day: int, end_day: int) -> pd.DataFrame:
    """Reset the building at ``start_day`` and run its baseline control up to ``end_day``."""
    building.reset(start_day * config.DAY_S)
    return _run_days(building, start_day, end_day)


# --- notebook 01 ------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class SysIdSettings:
    """The system-identification experiment (notebook 01; defaults: the full run's, see
    :func:`sysid_settings` for a quick one).

    Attributes
    ----------
    warmup_start_day : baseline warm-up from this day [day of year] (config: 28).
    excitation_start_day, excitation_end_day : training data under excitation (35-42).
    test_end_day : baseline test data from excitation_end_day to this day (56).
    excitation : the bang-bang settings (bounds, toggle probability, seed).
    arx : the ARX settings: order, and lambda selected from ``config.ARX_RIDGE_GRID``.
    """

    warmup_start_day: int = config.WARMUP_START_DAY
    excitation_start_day: int = config.EXCITATION_START_DAY
    excitation_end_day: int = config.EXCITATION_END_DAY
    test_end_day: int = config.TEST_END_DAY
    excitation: ExcitationSettings = field(default_factory=ExcitationSettings)
    arx: ARXSettings = field(
        default_factory=lambda: ARXSettings(ridge_grid=config.ARX_RIDGE_GRID)
    )

    def __post_init__(self) -> None:
        days = (
            self.warmup_start_day,
            self.excitation_start_day,
            self.excitation_end_day,
            self.test_end_day,
        )
        if not (0 <= days[0] <= days[1] < days[2] < days[3] <= 365):
            raise ValueError(
                "need 0 <= warmup_start_day <= excitation_start_day < excitation_end_day "
                f"< test_end_day <= 365, got {days}"
            )


def sysid_settings(
    quick: bool = False,
    *,
    warmup_start_day: int | None = None,
    excitation_start_day: int | None = None,
    excitation_end_day: int | None = None,
    test_end_day: int | None = None,
    seed: int | None = None,
    lower_c: float | None = None,
    upper_c: float | None = None,
    toggle_probability: float | None = None,
    n_arx: int | None = None,
    ridge_grid: tuple[float, ...] | None = None,
    validation_fraction: float | None = None,
) -> SysIdSettings:
    """Notebook 01's settings: the timeline of a full or quick run
    (:func:`cpbo_lite.config.run_sizes`), the defaults of :class:`ExcitationSettings` and
    :class:`SysIdSettings`' ARX settings, each replaced where an argument is not None."""

    def pick(obj: Any, **kw: Any) -> Any:
        return dataclasses.replace(obj, **{k: v for k, v in kw.items() if v is not None})

    size = config.run_sizes(quick)
    base = SysIdSettings(
        warmup_start_day=size.sysid_warmup_start_day,
        excitation_start_day=size.excitation_start_day,
        excitation_end_day=size.excitation_end_day,
        test_end_day=size.sysid_test_end_day,
    )
    return pick(
        base,
        warmup_start_day=warmup_start_day,
        excitation_start_day=excitation_start_day,
        excitation_end_day=excitation_end_day,
        test_end_day=test_end_day,
        excitation=pick(base.excitation, seed=seed, lower_c=lower_c, upper_c=upper_c,
                        toggle_probability=toggle_probability),
        arx=pick(base.arx, n=n_arx, ridge_grid=ridge_grid,
                 validation_fraction=validation_fraction),
    )  # fmt: skip


@dataclass
class SysIdResult:
    """Data and model of the identification experiment."""

    warmup: pd.DataFrame
    train: pd.DataFrame
    test: pd.DataFrame
    model: ARXModel
    y_hat_train: np.ndarray
    y_hat_test: np.ndarray
    mae_train_c: float
    mae_test_c: float


def run_identification(
    building: BuildingLike,
    settings: SysIdSettings | None = None,
    *,
    fitted_on: dict[str, Any] | None = None,
) -> SysIdResult:
    """Warm-up, excitation (training) and baseline (test) runs, ARX fit, open-loop MAEs.

    The MAEs are open-loop over each whole span [degC]: the free run starts from the span's
    first ``n`` measured temperatures and is fed only measured inputs afterwards.
    ``fitted_on`` is the building's record (:func:`cpbo_lite.building.building_record`), kept
    in the model so that runs on another building refuse it.
    """
    s = settings or SysIdSettings()
    warm = _warm_up(building, s.warmup_start_day, s.excitation_start_day)
    train = _run_days(building, s.excitation_start_day, s.excitation_end_day,
                      excitation_policy(s.excitation), y_now_c=last_y_c(warm),
                      controller="excitation")  # fmt: skip
    test = _run_days(building, s.excitation_end_day, s.test_end_day, y_now_c=last_y_c(train))
    y, U, t = arx_data(train)
    model = fit_arx(y, U, s.arx, time_s=t, info={"data": "excitation run (training span)"},
                    fitted_on=fitted_on)  # fmt: skip
    n = model.n
    y_hat_train = predict_free_run(model, y[:n], U)
    yt, Ut, _ = arx_data(test)
    y_hat_test = predict_free_run(model, yt[:n], Ut)
    return SysIdResult(
        warmup=warm,
        train=train,
        test=test,
        model=model,
        y_hat_train=y_hat_train,
        y_hat_test=y_hat_test,
        mae_train_c=mae(y_hat_train, y),
        mae_test_c=mae(y_hat_test, yt),
    )


#: A valve position within this of 0 or 1 counts as closed or fully open [-].
VALVE_SATURATED_TOL: float = 0.02


def arx_error_sources(res: SysIdResult) -> dict[str, float]:
    """Where the identified model errs: the valve's operating range in the training and the
    test data, and the ARX's one-step-ahead error after a closed or fully open valve and
    after a partly open one.

    Returns ``valve_saturated_share_{train,test}`` (share of steps with the valve within
    :data:`VALVE_SATURATED_TOL` of 0 or 1), ``valve_partial_median_test`` (median test
    opening when partly open), ``mae_one_step_{train,test}_c`` and
    ``mae_one_step_test_{saturated,partial}_c`` [degC], the last two over the test steps that
    follow a saturated / a partly open valve (NaN when there are none).
    """
    out: dict[str, float] = {}
    n, tol = res.model.n, VALVE_SATURATED_TOL
    for name, steps in (("train", res.train), ("test", res.test)):
        y, U, _ = arx_data(steps)
        valve = U[:, 0]
        sat = (valve <= tol) | (valve >= 1.0 - tol)
        err = np.abs(predict_one_step(res.model, y, U) - y[n:])
        out[f"valve_saturated_share_{name}"] = float(np.mean(sat))
        out[f"mae_one_step_{name}_c"] = float(np.mean(err))
        if name == "test":
            prev = sat[n - 1 : len(y) - 1]  # the input that drives each predicted step
            for key, mask in (("saturated", prev), ("partial", ~prev)):
                out[f"mae_one_step_test_{key}_c"] = (float(np.mean(err[mask])) if mask.any()
                                                     else float("nan"))  # fmt: skip
            partial = valve[~sat]
            out["valve_partial_median_test"] = (float(np.median(partial)) if partial.size
                                                else float("nan"))  # fmt: skip
    return out


def arx_error_text(sysid: dict[str, Any], paper_mae_test_c: float) -> str:
    """Why our open-loop test error differs from the paper's, in words generated from the
    numbers notebook 01 records (``sysid``: its section, with :func:`arx_error_sources`)."""
    ours, paper = float(sysid["mae_test_c"]), float(paper_mae_test_c)
    if ours <= paper:
        return (f"Our open-loop test error, {ours:.2f} °C, is at or below the paper's "
                f"{paper:.2f} °C.")  # fmt: skip
    a = 100 * sysid["valve_saturated_share_train"]
    b = 100 * sysid["valve_saturated_share_test"]
    p, q = sysid["mae_one_step_test_partial_c"], sysid["mae_one_step_test_saturated_c"]
    text = (f"Our open-loop test error, {ours:.2f} °C, is {ours - paper:.2f} °C above the "
            f"paper's {paper:.2f} °C. The two data sets use the valve differently: it is "
            f"closed or fully open in {a:.0f} % of the training steps (the bang-bang "
            f"excitation) but in {b:.0f} % of the test steps, where the baseline's PI "
            f"controller holds it partly open (median opening "
            f"{sysid['valve_partial_median_test']:.2f}). ")
    if not (np.isfinite(p) and np.isfinite(q)):
        return text + "The test data have no steps of one of the two kinds to compare."
    if p > q:
        return text + (
            f"The model errs more after a partly open valve: its one-step error is {p:.3f} °C "
            f"there against {q:.3f} °C after a closed or fully open one ({p / q:.1f} times). "
            "A model linear in the valve position is exact at 0 and 1 but interpolates in "
            f"between, from training data that are partly open in {100 - a:.0f} % of the "
            "steps.")
    return text + (
        f"That does not explain the gap, though: the one-step error after a partly open valve "
        f"({p:.3f} °C) is not above that after a closed or fully open one ({q:.3f} °C).")


# --- notebook 02 ------------------------------------------------------------------------


@dataclass
class ClosedLoopResult:
    """A closed-loop run and the baseline over the same span from the same state."""

    mpc: pd.DataFrame
    baseline: pd.DataFrame
    controller: MPCController
    theta: tuple[float, float]

    def summary(self) -> dict[str, float]:
        """Cost, violation and solver statistics of both runs."""
        out: dict[str, float] = {}
        for name, steps in (("mpc", self.mpc), ("baseline", self.baseline)):
            ctrl = self.controller
            _, lo, up = sample_bounds(steps, self.theta, ctrl.protocol, ctrl.settings)
            out[f"{name}_cost_eur"] = total_cost_eur(steps)
            out[f"{name}_violation_kh"] = violation_kh(steps["y_next_c"], lo, up)
            out[f"{name}_energy_kwh"] = total_energy_kwh(steps)
        out["cost_saving_pct"] = 100.0 * (1.0 - out["mpc_cost_eur"] / out["baseline_cost_eur"])
        solve = self.mpc["solve_ms"].to_numpy(float)
        out["solve_ms_median"] = float(np.median(solve))
        out["solve_ms_p95"] = float(np.percentile(solve, 95))
        out["solve_ms_max"] = float(np.max(solve))
        out["fallbacks"] = int(self.controller.fallbacks)
        out["solves"] = len(self.controller.records)
        return out

    def theta1_has_no_effect(self) -> bool:
        """Whether theta1 leaves the run unchanged. theta1 only chooses between theta2 and the
        high-price bound (20 C) on the occupied steps (:func:`cpbo_lite.engine.sample_bounds`),
        so at theta2 = 20 C every theta1 of Theta gives this run's lower bounds, hence the
        same run."""
        ctrl = self.controller
        lower = [sample_bounds(self.mpc, (th1, self.theta[1]), ctrl.protocol, ctrl.settings)[1]
                 for th1 in (self.theta[0], *config.THETA1_BOUNDS_EUR_PER_KWH)]  # fmt: skip
        same = all(np.array_equal(lower[0], lo) for lo in lower[1:])
        return bool(same and self.theta[1] == config.HIGH_PRICE_LOWER_BOUND_C)


def run_closed_loop(
    building: BuildingLike,
    model: ARXModel,
    theta: Sequence[float],
    *,
    start_day: int = config.FIG3_START_DAY,
    days: int = config.FIG3_DAYS,
    warmup_start_day: int = config.WARMUP_START_DAY,
    settings: MPCSettings | None = None,
    protocol: str = config.DEFAULT_PROTOCOL,
) -> ClosedLoopResult:
    """Warm up under the baseline, then run the MPC and (from the saved state) the baseline.

    Parameters
    ----------
    building : the building. When it saves and restores its state (``get_state``/``set_state``)
        the baseline continues from the state saved after the warm-up; when it cannot (an FMU
        without ``canGetAndSetFMUstate``), the warm-up is replayed from a reset, and it must
        end where it did the first time (else a RuntimeError says the FMU is not repeatable).
    model : the ARX model the MPC predicts with.
    theta : (theta1 [EUR/kWh], theta2 [degC]), fixed over the run; checked against Theta by
        the MPC (:class:`cpbo_lite.mpc.MPCController`), before the warm-up.
    start_day, days : the closed-loop span [day of year, days] (config: 43, 7).
    warmup_start_day : baseline from this day to ``start_day`` (config: 28).
    settings : the MPC's settings (default: the paper's).
    protocol : the days with occupied hours, where theta's bounds apply (default: weekdays).
    """
    if not 0 <= warmup_start_day < start_day or days < 1:
        raise ValueError(
            f"need 0 <= warmup_start_day < start_day and days >= 1, got "
            f"{warmup_start_day}, {start_day}, {days}"
        )
    ctrl = MPCController(model, theta, settings or MPCSettings(), protocol)
    end_day = start_day + days
    warm = _warm_up(building, warmup_start_day, start_day)
    ys, us = arx_history(warm, model.n)
    can_save = bool(getattr(building, "can_save_state", True))
    state = building.get_state() if can_save else None
    ctrl.initialise(ys, us)
    mpc_steps = _run_days(building, start_day, end_day, mpc_policy(ctrl), y_now_c=ys[-1],
                          controller="mpc")  # fmt: skip
    if state is not None:
        building.set_state(state)
    elif not _warm_up(building, warmup_start_day, start_day).equals(warm):
        raise RuntimeError(
            "the FMU cannot save its state and its warm-up replayed from a reset ended "
            "elsewhere than the first time: the MPC week's baseline needs a repeatable FMU"
        )
    base = _run_days(building, start_day, end_day, y_now_c=ys[-1])
    return ClosedLoopResult(mpc=mpc_steps, baseline=base, controller=ctrl, theta=ctrl.theta)
