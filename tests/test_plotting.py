"""The figure writer (``cpbo_lite.plotting.save_figure``): a folder it cannot write in is one
error naming the folder and the variable that chose it."""

from __future__ import annotations

import os

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from cpbo_lite import plotting
from cpbo_lite.config import FolderError


def test_figures_are_written_as_pdf_and_png(tmp_path, monkeypatch):
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    fig = plt.figure()
    paths = plotting.save_figure(fig, "f", quick=True)
    plt.close(fig)
    assert [p.name for p in paths] == ["f.pdf", "f.png"]
    assert all(p.parent == tmp_path / "figs" / "quick" and p.stat().st_size > 0 for p in paths)


@pytest.mark.parametrize("where", ["figs", "figs/quick"])
def test_a_figures_folder_that_is_a_file_is_one_error_naming_the_variable(where, tmp_path,
                                                                         monkeypatch):  # fmt: skip
    (tmp_path / where).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / where).write_text("a file")
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    fig = plt.figure()
    with pytest.raises(FolderError, match=rf"^{tmp_path / where} \(\$CPBO_FIGURES_DIR\) is a "
                                          r"file, not a folder: name a folder in "
                                          r"\$CPBO_FIGURES_DIR$"):  # fmt: skip
        plotting.save_figure(fig, "f", quick=True)
    plt.close(fig)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write in a read-only folder")
def test_a_read_only_figures_folder_is_one_error_naming_the_variable(tmp_path, monkeypatch):
    (tmp_path / "figs").mkdir(mode=0o555)
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    fig = plt.figure()
    for quick in (False, True):
        with pytest.raises(FolderError, match=r"figs \(\$CPBO_FIGURES_DIR\) is not writable"):
            plotting.save_figure(fig, "f", quick=quick)
    plt.close(fig)


def _week(n_days: int = 2):
    from cpbo_lite.config import DAY_S, STEP_S, STEPS_PER_DAY

    n = n_days * STEPS_PER_DAY
    t = 43 * DAY_S + STEP_S * np.arange(n)
    steps = pd.DataFrame({"time_s": t, "y_next_c": 20.0 + np.sin(np.arange(n) / 10),
                          "price": 0.09 + 0.01 * (np.arange(n) % STEPS_PER_DAY > 40)})  # fmt: skip
    theta1 = np.full(n, 0.095)
    cost = pd.Series([150.0, 160.0][:n_days], index=[43, 44][:n_days])
    return steps, np.full(n, 20.0), np.full(n, 26.0), theta1, steps["price"] > theta1, cost


def test_the_price_threshold_has_its_own_price_axis():
    """Fig. 3: theta1 is drawn with the price on an axis of prices, never on (or over) the
    temperature axis, where it would read as a temperature bound."""
    steps, lower, upper, theta1, above, cost = _week()
    fig = plotting.week_figure(steps, lower, upper, theta1, above.to_numpy(), cost,
                               q=pd.Series({44: 1.0}))  # fmt: skip
    by_line = {ln.get_label(): a for a in fig.axes for ln in a.get_lines()}
    temp, price = by_line["lower bound"], by_line["price threshold θ1"]
    assert temp is not price and "temperature" in temp.get_ylabel()
    assert "EUR/kWh" in price.get_ylabel()
    assert temp.get_position().y0 > price.get_position().y1  # the price panel lies below
    lo, hi = price.get_ylim()
    assert lo < 0.09 and hi > 0.1  # the prices and theta1 in view
    # the temperature axes has no twin sharing its area
    assert sum(a.bbox.bounds == temp.bbox.bounds for a in fig.axes) == 1
    plt.close(fig)


def test_fig6_has_at_most_five_legend_entries_of_eight_points():
    """Fig. 6: per occupant theta2* and the bound that acts, five legend entries at >= 8 pt,
    no fitted line."""

    rows = []
    for occ, slope in (("comfort", 0.4), ("energy", 0.0)):
        for seed in range(3):
            for z in np.linspace(-10, 10, 11):
                rows.append({"occupant": occ, "seed": seed, "z": z, "theta1": 0.1,
                             "theta2": min(26.0, 20.0 + slope * (z + 10))})  # fmt: skip
    fig = plotting.context_theta2_figure(pd.DataFrame(rows), (-4.0, 9.0), 0.0982)
    (legend,) = fig.legends
    texts = legend.get_texts()
    assert len(texts) <= 5 and min(t.get_fontsize() for t in texts) >= 8
    assert not any("fit" in t.get_text() for t in texts)
    assert {"comfort occupant", "energy occupant"} <= {t.get_text() for t in texts}
    plt.close(fig)
