"""Fig. 1: the tuning loop in the paper's notation, with arrowheads the colour of their shafts."""

from __future__ import annotations

import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch

from cpbo_lite.diagram import draw_problem_setting


def test_fig1_notation_and_arrow_colours():
    fig = draw_problem_setting()
    ax = fig.axes[0]
    texts = " ".join(t.get_text() for t in ax.texts)
    assert "z_{t+1}" not in texts and "theta_{t+1}" not in texts  # Algorithm 1: theta_t at z_t
    for s in ("\\theta_{t-1}, z_{t-1}", "\\mathcal{B}_t", "$q_t$", "T_\\mathrm{env} = z_t",
              "forecast", "drives"):
        assert s in texts, s
    arrows = [p for p in ax.patches if isinstance(p, FancyArrowPatch)]
    assert len(arrows) >= 10
    for a in arrows:  # a filled head: its face is the shaft's (edge) colour
        assert a.get_facecolor() == a.get_edgecolor()
    plt.close(fig)
