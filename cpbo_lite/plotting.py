"""One plotting style and one way to write figures, so that every figure matches.

Full runs write to ``figures/``; quick (CI-sized) runs write to ``figures/quick/`` and never
overwrite the committed full-run figures (:func:`cpbo_lite.config.figures_dir`). Computing
modules do not import this one (it imports matplotlib).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # headless runs fall back to Agg by themselves
import numpy as np
import pandas as pd

from .config import DAY_S, STEP_S, figures_dir

#: Method colours of the paper's Fig. 4: baseline blue, static PBO orange, contextual green.
COLORS: dict[str, str] = {
    "baseline": "tab:blue",
    "pbo": "tab:orange",
    "cpbo": "tab:green",
    "measured": "black",
    "model": "tab:red",
}
LABELS: dict[str, str] = {"baseline": "Baseline", "pbo": "PBO", "cpbo": "Contextual PBO"}

#: The artifact's matplotlib style, applied when this module is imported.
STYLE: dict[str, object] = {
    "figure.dpi": 110,
    "savefig.dpi": 200,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "pdf.fonttype": 42,
}
plt.rcParams.update(STYLE)


def save_figure(fig: plt.Figure, name: str, *, quick: bool = False) -> list[Path]:
    """Write ``fig`` as ``NAME.pdf`` and ``NAME.png``; return the paths written.

    Parameters
    ----------
    fig : matplotlib Figure.
    name : file stem, e.g. ``"fig2_system_id"``.
    quick : write to ``figures/quick/`` instead of ``figures/``.

    Raises
    ------
    :class:`cpbo_lite.config.FolderError` naming the folder and ``CPBO_FIGURES_DIR`` when
    the folder is a file, cannot be made or is not writable.
    """
    if not name or "/" in name or name.endswith((".pdf", ".png")):
        raise ValueError(f"name must be a bare file stem like 'fig2_system_id', got {name!r}")
    out = figures_dir(quick, create=True)
    paths = []
    for ext in ("pdf", "png"):
        p = out / f"{name}.{ext}"
        # metadata without dates so that the same data gives the same file
        meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
        fig.savefig(p, bbox_inches="tight", metadata=meta)
        paths.append(p)
    return paths


def _spans(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) indices of each run of True in ``mask``."""
    m = np.asarray(mask, bool)
    starts = np.flatnonzero(m & ~np.r_[False, m[:-1]])
    ends = np.flatnonzero(m & ~np.r_[m[1:], False])
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def week_figure(
    steps: pd.DataFrame,
    lower_c: np.ndarray,
    upper_c: np.ndarray,
    theta1: np.ndarray,
    above: np.ndarray,
    daily_cost: pd.Series,
    *,
    q: pd.Series | None = None,
    baseline: pd.DataFrame | None = None,
    baseline_cost: pd.Series | None = None,
    day_text: dict[int, str] | None = None,
    title: str = "",
) -> plt.Figure:
    """Fig. 3 (either reading): a closed-loop week in the paper's style (Sec. 5.1).

    Upper panel: the realised zone temperature (blue), the lower bound (solid black) and
    the upper bound (dotted black) at the ends of the steps; on a second axis the heating
    price (blue shaded) and the price threshold theta1 (thin dotted; absent where NaN), and
    grey where ``above`` (the price is above theta1 in the occupied hours, so the lower
    bound is 20 C instead of theta2). Lower panel: each day's heating cost, with the answer
    q_t written on the bar where ``q`` has one.

    Parameters
    ----------
    steps : the MPC's step table (``time_s``, ``y_next_c``, ``price``), one row per step.
    lower_c, upper_c : the bounds on each step's outcome y_next_c [degC] (one per row).
    theta1 : the price threshold in force during each step [EUR/kWh] (NaN: none).
    above : per step, whether to shade it grey.
    daily_cost : cost per day of the year [EUR].
    q : the answer per day of the year (NaN: none), written on the cost bars.
    baseline, baseline_cost : the baseline's step table and daily costs, drawn thin (Fig. 3a).
    day_text : a short label per day of the year written at the top of the upper panel.
    title : the upper panel's title.
    """
    t_start = steps["time_s"].to_numpy(float) / DAY_S
    t_end = t_start + STEP_S / DAY_S
    price = steps["price"].to_numpy(float)
    fig, (ax, axc) = plt.subplots(
        2, 1, figsize=(7.5, 5.0), gridspec_kw={"height_ratios": [2.2, 1]}, constrained_layout=True
    )
    axp = ax.twinx()
    axp.fill_between(t_start, price, step="post", color="tab:blue", alpha=0.15, lw=0,
                     label="price")  # fmt: skip
    axp.step(t_start, theta1, where="post", color="navy", lw=0.7, ls=":",
             label="price threshold θ1")  # fmt: skip
    axp.set_ylim(0.08, 0.104)
    axp.set_ylabel("price [EUR/kWh]")
    axp.grid(False)
    for i, j in _spans(above):
        ax.axvspan(t_start[i], t_end[j], color="0.85", lw=0)
    if baseline is not None:
        ax.plot(baseline["time_s"].to_numpy(float) / DAY_S + STEP_S / DAY_S,
                baseline["y_next_c"], color="0.5", lw=0.7, label="baseline")  # fmt: skip
    ax.plot(t_end, steps["y_next_c"], color="tab:blue", lw=1.1, label="zone temperature")
    ax.step(t_end, lower_c, where="pre", color="black", lw=0.9, label="lower bound")
    ax.plot(t_end, upper_c, color="black", lw=0.9, ls=":", label="upper bound")
    ax.fill_between([], [], color="0.85", label="price > θ1 (lower bound 20 °C)")
    ax.set_ylabel("zone temperature [°C]")
    ax.set_xlim(t_start[0], t_end[-1])
    ax.set_ylim(14.0, 28.0)
    ax.set_zorder(axp.get_zorder() + 1)
    ax.patch.set_visible(False)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = axp.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=4,
              fontsize=6.5)  # fmt: skip
    for d, text in (day_text or {}).items():
        ax.text(d + 0.5, 27.7, text, ha="center", va="top", fontsize=6)
    if title:
        fig.suptitle(title, fontsize=9)
    days = daily_cost.index.to_numpy()
    x = days + 0.5  # a day's bar under the middle of that day in the upper panel
    if baseline_cost is not None:
        axc.bar(x - 0.2, baseline_cost.to_numpy(), width=0.4, color="0.6", label="baseline")
        axc.bar(x + 0.2, daily_cost.to_numpy(), width=0.4, color="tab:blue", label="MPC")
        axc.legend(loc="upper left", ncol=2, fontsize=7)
    else:
        axc.bar(x, daily_cost.to_numpy(), width=0.6, color="tab:blue")
    if q is not None:
        for d, v in q.items():
            if np.isfinite(v) and d in daily_cost.index:
                axc.text(d + 0.5, daily_cost[d], f"$q_{{{d}}}$ = {int(v)}", ha="center",
                         va="bottom", fontsize=7)  # fmt: skip
        axc.set_ylim(0, 1.18 * float(daily_cost.max()))
    axc.set_xticks(x, [str(d) for d in days])
    axc.set_xlim(t_start[0], t_end[-1])
    axc.set_xlabel("day of the year")
    axc.set_ylabel("daily cost [EUR]")
    return fig
