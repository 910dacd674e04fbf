"""Calibration of our emulator against BOPTEST's own FMU.

BOPTEST's reference trajectories (``../shared/reference/``) were computed under its baseline
controller with Copenhagen weather, starting from 20 C everywhere on day 28. We run ours the
same way and compare zone temperature, district-heating power and monthly energy. The bands
our numbers must fall in, and BOPTEST's monthly energies, are in the one table of targets,
:mod:`cpbo_lite.report` (section ``calibration``). Notebook 01 records the section
(:func:`calibrate`) and draws the figure (:func:`plot_calibration`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from . import config, report
from .building import Building, FMUInfo, check_fmu, ensure_fmu, record_label
from .schedule import occupied_mask

if TYPE_CHECKING:  # the figure's type; matplotlib is imported by the function that draws
    from matplotlib.figure import Figure

DAY_S = config.DAY_S


#: Days of the year of February and March (non-leap year, day 0 = 1 January).
FEB_DAYS: tuple[int, int] = (31, 59)
MAR_DAYS: tuple[int, int] = (59, 90)


def reference(name: str = "boptest_baseline_days28-37.csv") -> pd.DataFrame:
    """A BOPTEST reference trajectory indexed by ``time`` [s]."""
    p = config.shared_dir() / "reference" / name
    if not p.is_file():
        raise FileNotFoundError(f"BOPTEST reference {p} not found (the ../shared folder)")
    return pd.read_csv(p).set_index("time")


def run_baseline(
    start_day: float = 28.0,
    days: float = 9.0,
    *,
    fmu_path: str | Path | None = None,
    step_s: float = config.STEP_S,
) -> pd.DataFrame:
    """History of our FMU under its baseline control from ``start_day`` [day of year] for
    ``days`` days (20 C everywhere at the start), every ``step_s`` [s]."""
    with Building(fmu_path, step_s=step_s) as b:
        b.reset(start_day * DAY_S)
        for _ in range(int(round(days * DAY_S / step_s))):
            b.step()
        return b.history


def run_like_reference(ref: pd.DataFrame, *, fmu_path: str | Path | None = None) -> pd.DataFrame:
    """Our baseline sampled at the reference's instants (its step is 1558.3 s): the run starts
    at the reference's first time and steps by its mean spacing; the result is re-indexed on the
    reference times (the instants agree to a millisecond)."""
    t = ref.index.to_numpy(dtype=float)
    step = float((t[-1] - t[0]) / (len(t) - 1))
    hist = run_baseline(t[0] / DAY_S, step * (len(t) - 1) / DAY_S, fmu_path=fmu_path,
                        step_s=step)  # fmt: skip
    if len(hist) != len(t) or np.max(np.abs(hist.index.to_numpy() - t)) > 0.01:
        raise RuntimeError("our run does not land on the reference's sample times")
    hist.index = ref.index
    return hist


def _window(df: pd.DataFrame, d0: float, d1: float) -> pd.DataFrame:
    t = df.index.to_numpy()
    return df[(t >= d0 * DAY_S) & (t <= d1 * DAY_S)]


def _occupied_min_c(df: pd.DataFrame, column: str) -> float:
    occ = occupied_mask(df.index.to_numpy())
    return float(df[column][occ].min() - config.T0_K)


def monthly_energy_mwh(hist: pd.DataFrame, d0: int, d1: int) -> float:
    """District heating energy [MWh] between days ``d0`` and ``d1``.

    Uses the FMU's energy meter ``reaEHea_y`` when present, else the trapezoidal integral of
    ``reaQHea_y``.
    """
    t = hist.index.to_numpy()
    if "reaEHea_y" in hist:
        e = np.interp([d0 * DAY_S, d1 * DAY_S], t, hist["reaEHea_y"].to_numpy())
        return float((e[1] - e[0]) / 3.6e9)
    w = _window(hist, d0, d1)
    return float(np.trapezoid(w["reaQHea_y"], w.index) / 3.6e9)


def calibration_report(*, fmu_path: str | Path | None = None) -> dict[str, float]:
    """Metrics of our baseline against BOPTEST's (held to the bands of
    :mod:`cpbo_lite.report`).

    Two runs: days 28-37 from 20 C at day 28 (as the reference), and days 0-90 from 20 C at
    day 0 for the February and March energy.
    """
    ref = reference()
    ours = run_like_reference(ref, fmu_path=fmu_path)
    yr = run_baseline(0, 90, fmu_path=fmu_path)
    r, o = _window(ref, 29, 37), _window(ours, 29, 37)
    rep: dict[str, float] = {
        "rmse_tzon_29_37_k": float(np.sqrt(np.mean((o["reaTZon_y"] - r["reaTZon_y"]) ** 2)))
    }
    tz = o["reaTZon_y"].to_numpy()
    rep["min_occupied_35_37_c"] = _occupied_min_c(_window(ours, 35, 37), "reaTZon_y")
    rep["min_occupied_35_37_c_boptest"] = _occupied_min_c(_window(ref, 35, 37), "reaTZon_y")
    rep["bias_tzon_29_37_k"] = float(np.mean(tz - r["reaTZon_y"].to_numpy()))
    for d0, d1 in ((28, 35), (35, 37)):
        o, b = _window(ours, d0, d1)["reaQHea_y"], _window(ref, d0, d1)["reaQHea_y"]
        rep[f"mean_q_{d0}_{d1}_kw"] = float(o.mean() / 1e3)
        rep[f"mean_q_{d0}_{d1}_kw_boptest"] = float(b.mean() / 1e3)
        rep[f"max_q_{d0}_{d1}_kw"] = float(o.max() / 1e3)
        rep[f"max_q_{d0}_{d1}_kw_boptest"] = float(b.max() / 1e3)
    rep["feb_mwh"] = monthly_energy_mwh(yr, *FEB_DAYS)
    rep["mar_mwh"] = monthly_energy_mwh(yr, *MAR_DAYS)
    rep["feb_mwh_boptest"] = report.BOPTEST_FEB_MWH
    rep["mar_mwh_boptest"] = report.BOPTEST_MAR_MWH
    return rep


def check_report(rep: dict[str, float]) -> list[str]:
    """The calibration bands of :mod:`cpbo_lite.report` that ``rep`` misses (empty when
    all hold)."""
    return report.check({"calibration": rep}, quick=False, sections=("calibration",))


def skip_reason(fmu: FMUInfo) -> str | None:
    """Why the calibration is skipped on ``fmu``, or None when it runs: it calibrates our
    emulator against BOPTEST's reference trajectories (``../shared/reference/``), so it needs
    those, and it says nothing of another FMU."""
    if not fmu.ours:
        return (f"{fmu.label()} is not this project's emulator; the calibration compares our "
                "emulator with BOPTEST's reference trajectories (its parameters were fitted to "
                "them), which says nothing of another FMU")  # fmt: skip
    try:
        reference()
    except FileNotFoundError as e:
        return str(e)
    return None


def calibrate(record: dict[str, Any]) -> dict[str, Any]:
    """The ``calibration`` section of ``numbers.json`` for the building of ``record`` (a
    :func:`cpbo_lite.building.building_record`): :func:`calibration_report` and the record
    on our emulator; else ``{"skipped": why, "fmu": record}`` (:func:`skip_reason`; a
    stand-in building is not our emulator either)."""
    if not record.get("sha256"):
        return {"skipped": f"{record_label(record)} is not this project's emulator", "fmu": record}
    fmu = check_fmu(config.resolve(record["path"]))
    why = skip_reason(fmu)
    if why is not None:
        return {"skipped": why, "fmu": record}
    return {**calibration_report(fmu_path=fmu.path), "fmu": record}


def plot_calibration(*, fmu_path: str | Path | None = None, report: dict[str, float]) -> Figure:
    """Figure ``calibration``: zone temperature and heating power, ours vs BOPTEST, days 28-37,
    titled with the metrics of ``report`` (:func:`calibration_report`; the figure is saved by
    its caller, :func:`cpbo_lite.plotting.save_figure`)."""
    # imported here: the metrics above are computed without matplotlib
    import matplotlib.pyplot as plt

    from .plotting import COLORS

    ref = reference()
    ours = run_baseline(28, 9, fmu_path=fmu_path)
    fig, ax = plt.subplots(2, 1, figsize=(7.0, 4.6), sharex=True)
    for df, lab, col in ((ref, "BOPTEST", COLORS["measured"]), (ours, "cpbo-lite FMU", COLORS["model"])):
        d = df.index.to_numpy() / DAY_S
        ax[0].plot(d, df["reaTZon_y"] - config.T0_K, color=col, lw=1.0, label=lab)
        ax[1].plot(d, df["reaQHea_y"] / 1e3, color=col, lw=0.8, label=lab)
    ax[0].set_ylabel("zone air [°C]")
    ax[0].set_title(
        f"zone RMSE {report['rmse_tzon_29_37_k']:.2f} K (days 29-37); mean heat "
        f"{report['mean_q_28_35_kw']:.0f} vs {report['mean_q_28_35_kw_boptest']:.0f} kW (28-35), "
        f"{report['mean_q_35_37_kw']:.0f} vs {report['mean_q_35_37_kw_boptest']:.0f} kW (35-37)",
        fontsize=8,
    )
    ax[1].set_ylim(-10, 360)
    ax[1].legend(loc="upper right", ncol=2)
    ax[1].set_ylabel("district heating [kW]")
    ax[1].set_xlabel("day of the year")
    ax[1].text(
        0.01, 0.97,
        f"Feb {report['feb_mwh']:.1f} vs {report['feb_mwh_boptest']:.1f} MWh, "
        f"Mar {report['mar_mwh']:.1f} vs {report['mar_mwh_boptest']:.1f} MWh",
        transform=ax[1].transAxes, va="top", fontsize=8,
    )  # fmt: skip
    return fig


def main() -> int:
    """``python -m cpbo_lite.calibration``: print the metrics of our emulator (always: the
    calibration is our FMU's, whatever ``CPBO_FMU`` names), write figures/calibration.*."""
    fmu = ensure_fmu()
    print(f"calibration of {check_fmu(fmu).label()} against BOPTEST's reference trajectories")
    rep = calibration_report(fmu_path=fmu)
    for k, v in rep.items():
        print(f"{k:34s} {v:10.3f}")
    misses = check_report(rep)
    print("all calibration targets met" if not misses else "MISSED: " + "; ".join(misses))
    import matplotlib.pyplot as plt

    from .plotting import save_figure

    fig = plot_calibration(fmu_path=fmu, report=rep)
    for p in save_figure(fig, "calibration"):
        print(f"wrote {p}")
    plt.close(fig)
    return 0 if not misses else 1


if __name__ == "__main__":
    raise SystemExit(main())
