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
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from . import analysis
from .config import CONTEXT_BOUNDS_C, DAY_S, STEP_S, THETA2_BOUNDS_C, figures_dir
from .occupants import theta2_target_c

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

    Top panel: the realised zone temperature (blue), the lower bound (solid black) and the
    upper bound (dotted black) at the ends of the steps, grey where ``above`` (the price is
    above theta1 in the occupied hours, so the lower bound is 20 C instead of theta2).
    Middle panel, on its own price axis: the heating price (blue shaded) and the price
    threshold theta1 (navy; absent where NaN), so that theta1 is never read on the
    temperature axis; grey where ``above`` as above. Bottom panel: each day's heating cost,
    with the answer q_t written on the bar where ``q`` has one.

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
    title : the figure's title.
    """
    t_start = steps["time_s"].to_numpy(float) / DAY_S
    t_end = t_start + STEP_S / DAY_S
    price = steps["price"].to_numpy(float)
    fig, (ax, axp, axc) = plt.subplots(
        3, 1, figsize=(7.5, 5.8), gridspec_kw={"height_ratios": [2.2, 0.9, 1]},
        constrained_layout=True,
    )  # fmt: skip
    axp.sharex(ax)  # the cost panel keeps its own ticks, one under each day's middle
    ax.tick_params(axis="x", labelbottom=False)
    for a in (ax, axp):
        for i, j in _spans(above):
            a.axvspan(t_start[i], t_end[j], color="0.85", lw=0)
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
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=4, fontsize=7)
    for d, text in (day_text or {}).items():
        ax.text(d + 0.5, 27.7, text, ha="center", va="top", fontsize=6)
    if title:
        fig.suptitle(title, fontsize=9)
    axp.fill_between(t_start, price, step="post", color="tab:blue", alpha=0.25, lw=0,
                     label="heating price")  # fmt: skip
    axp.step(t_start, theta1, where="post", color="navy", lw=1.1,
             label="price threshold θ1")  # fmt: skip
    lo, hi = np.nanmin(np.r_[price, theta1]), np.nanmax(np.r_[price, theta1])
    pad = 0.08 * (hi - lo) if hi > lo else 0.001
    axp.set_ylim(lo - pad, hi + pad)
    axp.set_ylabel("price\n[EUR/kWh]")
    axp.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, fontsize=7)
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


#: Occupant colours of Fig. 6.
OCCUPANT_COLORS: dict[str, str] = {"comfort": "tab:orange", "energy": "tab:blue"}


def context_theta2_figure(
    mapping: pd.DataFrame,
    z_seen: tuple[float, float],
    cheapest_eur_per_kwh: float,
    *,
    title: str = "",
) -> plt.Figure:
    """Fig. 6: per occupant, the learned best daytime lower bound theta2*(z) and the bound
    that acts, against the context z.

    Upper panel, per occupant (colour): the effective daytime lower bound (theta2* where it
    acts, else 20 C; solid: median over seeds, band: interquartile range) and theta2*
    itself (dashed: median over seeds, acting or not), with the comfort occupant's target
    z + 20 C clipped to Theta (dotted) and the contexts seen in tuning (grey). Lower panel:
    the share of seeds whose theta2* acts at each z. No fitted line is drawn: the curves are
    steps, and the slope the claims judge is the notebook's number. Five legend entries.

    Parameters
    ----------
    mapping : the contextual runs' mapping (columns ``occupant``, ``seed``, ``z``,
        ``theta1``, ``theta2``; :attr:`cpbo_lite.tuning.Sweep.mapping` of method cpbo) [C].
    z_seen : the range of contexts seen in tuning [C].
    cheapest_eur_per_kwh : the cheapest daytime price: theta2* acts where theta1* >= it.
    title : the figure's title.
    """
    centre, (band_lo, band_hi) = analysis.SPREAD_CENTRE, analysis.SPREAD_BAND
    fig, (ax, axs) = plt.subplots(2, 1, figsize=(5.6, 6.0), sharex=True, layout="constrained",
                                  gridspec_kw={"height_ratios": [2.4, 1]})  # fmt: skip
    for a in (ax, axs):
        a.axvspan(*z_seen, color="0.9", lw=0)
    for occ, g in mapping.groupby("occupant"):
        col = OCCUPANT_COLORS[str(occ)]
        cur = analysis.mapping_curves(g, cheapest_eur_per_kwh)
        theta2 = analysis.spread(g.pivot_table(index="z", columns="seed", values="theta2"))
        ax.fill_between(cur.index, cur[band_lo], cur[band_hi], color=col, alpha=0.22, lw=0)
        ax.plot(cur.index, cur[centre], color=col, lw=1.6)
        ax.plot(theta2.index, theta2[centre], color=col, lw=1.0, ls="--")
        axs.plot(cur.index, 100 * cur["active_share"], color=col, lw=1.4)
    zz = np.linspace(*CONTEXT_BOUNDS_C, 101)
    ax.plot(zz, theta2_target_c(zz), color="black", lw=0.9, ls=":")
    ax.text(float(np.mean(z_seen)), THETA2_BOUNDS_C[1] + 0.25, "contexts seen in tuning",
            ha="center", va="bottom", fontsize=8, color="0.35")  # fmt: skip
    ax.set(ylabel="daytime lower bound [°C]",
           ylim=(THETA2_BOUNDS_C[0] - 0.3, THETA2_BOUNDS_C[1] + 0.8))  # fmt: skip
    handles = [
        Patch(color=OCCUPANT_COLORS["comfort"], label="comfort occupant"),
        Patch(color=OCCUPANT_COLORS["energy"], label="energy occupant"),
        (Patch(color="0.6", alpha=0.4, lw=0), Line2D([], [], color="0.2", lw=1.6)),
        Line2D([], [], color="0.2", lw=1.0, ls="--"),
        Line2D([], [], color="black", lw=0.9, ls=":"),
    ]
    labels = ["comfort occupant", "energy occupant",
              "bound that acts: median, IQR over seeds", "θ2* learned: median over seeds",
              "z + 20 °C clipped to Θ (comfort target)"]  # fmt: skip
    fig.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=8)
    axs.set(xlabel="context z: daily mean outdoor temperature [°C]",
            ylabel="θ2* acts\n[% of seeds]", ylim=(-5, 105))  # fmt: skip
    if title:
        fig.suptitle(title, fontsize=9)
    return fig


# --------------------------------------------------------------------------------------
# the tuners beside the reference policies (Figs. 4-5) and the comfort mechanism
# --------------------------------------------------------------------------------------
#: How the reference policies are drawn beside the tuners: the best constant theta in
#: hindsight and the rule that knows the comfort utility (:mod:`cpbo_lite.mechanism`).
REFERENCE_STYLE: dict[str, dict[str, object]] = {
    "best_constant": {"color": "0.25", "ls": "--", "marker": "D"},
    "rule": {"color": "tab:purple", "ls": (0, (1, 1.5)), "marker": "s"},
}
#: Width and height [in] of the figures of Secs. 5.1-5.2 (Figs. 4, 5 and the mechanism).
WIDE_FIGSIZE: tuple[float, float] = (7.2, 2.8)


def energy_figure(
    days: pd.DataFrame,
    references: dict[str, tuple[str, pd.DataFrame]] | None = None,
    *,
    methods: tuple[str, ...] = ("baseline", "pbo", "cpbo"),
    title: str = "",
) -> plt.Figure:
    """Fig. 4: cumulative cost [kEUR] (left) and running-average cost [EUR/day] (right) of
    ``methods`` (median over seeds, interquartile band; :data:`cpbo_lite.analysis.SPREAD_TEXT`)
    and of the reference policies.

    Parameters
    ----------
    days : per-day rows of the baseline and the energy occupant's tuned runs.
    references : key of :data:`REFERENCE_STYLE` -> (legend label, that policy's day rows).
    methods : the methods drawn with their spread, in :data:`COLORS`.
    title : the figure's title.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=WIDE_FIGSIZE)
    centre, (band_lo, band_hi) = analysis.SPREAD_CENTRE, analysis.SPREAD_BAND
    for m in methods:
        sel = days[days["method"] == m]
        for ax, tab, scale in ((ax1, analysis.cumulative_loss(sel, "energy"), 1e-3),
                               (ax2, analysis.running_average_loss(sel, "energy"), 1.0)):
            s = analysis.spread(tab) * scale
            ax.plot(s.index, s[centre], color=COLORS[m], label=LABELS[m])
            if tab.shape[1] > 1:
                ax.fill_between(s.index, s[band_lo], s[band_hi], color=COLORS[m], alpha=0.2,
                                lw=0, label=f"{LABELS[m]}: IQR over seeds")  # fmt: skip
    for key, (label, ref) in (references or {}).items():
        style = REFERENCE_STYLE[key]
        for ax, tab, scale in ((ax1, analysis.cumulative_loss(ref, "energy"), 1e-3),
                               (ax2, analysis.running_average_loss(ref, "energy"), 1.0)):
            ax.plot(tab.index, tab.iloc[:, 0] * scale, color=style["color"], ls=style["ls"],
                    lw=1.2, label=label)  # fmt: skip
    ax1.set(xlabel="day of the year", ylabel="cumulative cost [kEUR]")
    ax2.set(xlabel="day of the year", ylabel="running average cost [EUR/day]")
    ax1.legend(fontsize=6.5, loc="upper left")  # the cumulative costs rise to the right
    if title:
        fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    return fig


def improvement_boxplot(
    improvement: pd.DataFrame,
    references: dict[str, tuple[str, float]] | None = None,
    *,
    methods: tuple[str, ...] = ("pbo", "cpbo"),
    ylabel: str = "improvement of $-R_T^{sum}$ vs baseline [%]",
    title: str = "",
) -> plt.Figure:
    """Fig. 5: the tuners' improvement over the baseline per seed (box and points) and, to
    their right, each reference policy's (one run: a marker, and a line across the axes).

    Parameters
    ----------
    improvement : :func:`cpbo_lite.analysis.improvement_table`'s rows (``method``,
        ``improvement_pct``).
    references : key of :data:`REFERENCE_STYLE` -> (tick label, improvement [%]).
    methods : the tuners, one box each.
    ylabel, title : the axis label and the figure's title.
    """
    refs = references or {}
    groups = [improvement.loc[improvement["method"] == m, "improvement_pct"].to_numpy()
              for m in methods]  # fmt: skip
    fig, ax = plt.subplots(figsize=WIDE_FIGSIZE)
    bp = ax.boxplot(groups, patch_artist=True, widths=0.5,
                    medianprops={"color": "black", "lw": 1.6})  # visible on every box colour
    for patch, m in zip(bp["boxes"], methods, strict=True):
        patch.set_facecolor(COLORS[m])
        patch.set_alpha(0.5)
    for i, g in enumerate(groups, start=1):
        ax.plot(np.full(len(g), i), g, "k.", ms=4)
    ticks = [LABELS[m] for m in methods]
    for i, (key, (label, pct)) in enumerate(refs.items(), start=len(methods) + 1):
        style = REFERENCE_STYLE[key]
        ax.axhline(pct, color=style["color"], ls=style["ls"], lw=0.9)
        ax.plot([i], [pct], marker=style["marker"], color=style["color"], ms=7, ls="none")
        ticks.append(label)
    ax.set_xticks(range(1, len(ticks) + 1), ticks, fontsize=8)
    ax.set_xlim(0.4, len(ticks) + 0.6)
    ax.axhline(0.0, color="k", lw=0.8, ls=":")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return fig


def comfort_mechanism_figure(
    days: pd.DataFrame,
    residuals: pd.DataFrame,
    *,
    methods: tuple[str, ...] = ("pbo", "cpbo"),
    theta2_bounds_c: tuple[float, float] = (20.0, 26.0),
    cheapest_eur_per_kwh: float,
    offset_k: float | None = None,
    title: str = "",
) -> plt.Figure:
    """What drives the comfort result, in two panels.

    Left: each occupied day's theta2 [degC] chosen by each tuner (every seed) against the
    day's context z [degC], filled where theta2 acts (theta1 at or above the cheapest
    daytime price ``cheapest_eur_per_kwh`` [EUR/kWh]) and hollow where theta1 masks it (the
    bound is then 20 degC whatever theta2), with the occupant's target clip(z + 20,
    ``theta2_bounds_c``). Right: the MPC runs' daytime mean indoor temperature minus the
    Tuesday-Friday trend in (bound, z) (``residuals`` from
    :func:`cpbo_lite.mechanism.weekday_trend_residuals`) by day of the week, with the
    Mondays' mean ``offset_k`` [K].
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=WIDE_FIGSIZE, layout="constrained")
    lo, hi = theta2_bounds_c
    for k, m in enumerate(methods):
        sel = days[(days["method"] == m) & days["occupied"].astype(bool)]
        sel = sel[np.isfinite(sel["theta2"])]
        acts = sel["theta1"].to_numpy(float) >= cheapest_eur_per_kwh
        dx = 0.08 * (k - (len(methods) - 1) / 2)  # the tuners side by side at one z
        ax1.plot(sel["z_c"][acts] + dx, sel["theta2"][acts], "o", color=COLORS[m], ms=3.5,
                 label=f"{LABELS[m]}: θ2 acts")  # fmt: skip
        ax1.plot(sel["z_c"][~acts] + dx, sel["theta2"][~acts], "o", mfc="none", mec=COLORS[m],
                 ms=3.5, mew=0.8, label=f"{LABELS[m]}: masked by θ1")  # fmt: skip
    z = np.sort(days.loc[days["occupied"].astype(bool), "z_c"].unique())
    if z.size:
        zz = np.linspace(z.min(), z.max(), 50)
        ax1.plot(zz, np.clip(zz + 20.0, lo, hi), color=REFERENCE_STYLE["rule"]["color"],
                 lw=1.2, label="target clip(z + 20 °C)")  # fmt: skip
    ax1.set(xlabel="context z (daily mean outdoor temperature) [°C]",
            ylabel="θ2 [°C]", ylim=(lo - 0.5, hi + 0.5))  # fmt: skip
    ax1.set_title("θ2 chosen per occupied day", fontsize=8)
    names = ("Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun")
    present = sorted(residuals["weekday"].unique()) if len(residuals) else []
    data = [residuals.loc[residuals["weekday"] == d, "residual"].dropna().to_numpy()
            for d in present]  # fmt: skip
    if any(len(v) for v in data):
        ax2.boxplot([v if len(v) else [np.nan] for v in data], widths=0.5, showfliers=False,
                    medianprops={"color": "black"})  # the points are drawn below  # fmt: skip
    for i, v in enumerate(data, start=1):
        ax2.plot(np.full(len(v), i), v, "k.", ms=2.5, alpha=0.6)
    ax2.set_xticks(range(1, len(present) + 1), [names[d] for d in present])
    ax2.axhline(0.0, color="k", lw=0.8, ls=":")
    if offset_k is not None and np.isfinite(offset_k):
        ax2.axhline(offset_k, color="tab:red", lw=1.0, ls="--",
                    label=f"Mondays' mean: {offset_k:+.2f} K")  # fmt: skip
    ax2.set(xlabel="day of the week", ylabel="residual [K]")
    ax2.set_title("daytime mean minus the Tue-Fri trend in (bound, z)", fontsize=8)
    handles, labels = ax1.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    fig.legend(handles + h2, labels + l2, loc="outside lower center", ncol=3, fontsize=6.5)
    if title:
        fig.suptitle(title, fontsize=8)
    return fig
