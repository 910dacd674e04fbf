"""Fig. 1 of the paper: the outer tuning loop (occupant, contextual PBO, MPC, building).

The notation is that of the paper's Algorithm 1: on day t the tuner proposes theta_t at the
day's context z_t, the MPC runs the day with it, and at the end of the day the occupant's
answer q_t compares day t with day t - 1. The weather drives the building, its forecast feeds
the MPC, and its daily mean is the context z_t, which feeds the tuner and (as T_env) the
comfort-focused occupant.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

#: Boxes of the diagram: key -> (x centre, y centre, width, label), in axes units [0, 1].
BOXES: dict[str, tuple[float, float, float, str]] = {
    "weather": (0.11, 0.78, 0.21, "Weather\n(outdoor temperature,\nsolar irradiance)"),
    "building": (0.44, 0.78, 0.20, "Building\n(FMU, 900 s steps)"),
    "occupant": (0.80, 0.78, 0.30, "Occupant\nlatent utility $J(\\theta_t, z_t)$"),
    "context": (0.11, 0.30, 0.21, "Context $z_t$:\nthe day's mean\noutdoor temperature"),
    "mpc": (0.44, 0.30, 0.20, "Economic MPC\n(ARX model,\n16 h horizon)"),
    "pbo": (0.80, 0.30, 0.30, "Contextual PBO (Algorithm 1)\n$\\theta_t = \\arg\\max_{\\theta"
            "\\in\\Theta}\\, \\max_{\\tilde J\\in\\mathcal{B}_t}$\n$\\tilde J(\\theta, z_t)"
            " - \\tilde J(\\theta_{t-1}, z_{t-1})$"),
}  # fmt: skip
BOX_H = 0.26
FILL: dict[str, str] = {"weather": "#ffffff", "building": "#eeeeee", "occupant": "#fde3c8",
                        "context": "#ffffff", "mpc": "#d6e4f5", "pbo": "#d5ecd4"}  # fmt: skip
#: Colour of the loop's signals and of the weather's and context's.
LOOP, WEATHER = "black", "0.4"
FONT, BOX_FONT = 7.0, 7.0


def _side(key: str, side: str, shift: float = 0.0) -> tuple[float, float]:
    """A point on a box's side ("left", "right", "top", "bottom"), moved along it by ``shift``."""
    x, y, w, _ = BOXES[key]
    if side in ("left", "right"):
        return x + (w / 2 if side == "right" else -w / 2), y + shift
    return x + shift, y + (BOX_H / 2 if side == "top" else -BOX_H / 2)


def _arrow(ax: Axes, a: tuple[float, float], b: tuple[float, float], color: str,
           ls: str = "-") -> None:
    """An arrow from a to b whose head has the colour of its shaft."""
    ax.add_patch(FancyArrowPatch(a, b, arrowstyle="-|>", mutation_scale=11, lw=1.1, ls=ls,
                                 color=color, shrinkA=0, shrinkB=0))  # fmt: skip


def _path(ax: Axes, points: list[tuple[float, float]], color: str, ls: str = "-") -> None:
    """A polyline through ``points`` ending in an arrow (head in the line's colour)."""
    xs, ys = zip(*points[:-1], strict=True)
    ax.plot(xs, ys, color=color, lw=1.1, ls=ls, solid_capstyle="butt")
    _arrow(ax, points[-2], points[-1], color, ls)


def draw_problem_setting() -> plt.Figure:
    """Draw the tuning loop of the paper's Fig. 1 and return the figure."""
    fig, ax = plt.subplots(figsize=(7.5, 3.5))
    ax.set_axis_off()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    for key, (x, y, w, text) in BOXES.items():
        dashed = key in ("weather", "context")
        ax.add_patch(FancyBboxPatch((x - w / 2, y - BOX_H / 2), w, BOX_H,
                                    boxstyle="round,pad=0.005,rounding_size=0.02",
                                    fc=FILL[key], ec="black", lw=1.0,
                                    ls="--" if dashed else "-"))  # fmt: skip
        ax.text(x, y, text, ha="center", va="center", fontsize=BOX_FONT)

    def label(x: float, y: float, text: str, color: str = LOOP, **kw) -> None:
        ax.text(x, y, text, fontsize=FONT, color=color, **kw)

    # the closed loop of day t
    _arrow(ax, _side("pbo", "left"), _side("mpc", "right"), LOOP)
    label(0.595, 0.32, "$\\theta_t = (\\theta_1, \\theta_2)$\nonce a day", ha="center",
          va="bottom")
    _arrow(ax, _side("mpc", "top", -0.04), _side("building", "bottom", -0.04), LOOP)
    label(0.395, 0.54, "valve\n$u_k$", ha="right", va="center")
    _arrow(ax, _side("building", "bottom", 0.04), _side("mpc", "top", 0.04), LOOP)
    label(0.485, 0.54, "$y_k$", ha="left", va="center")
    _arrow(ax, _side("building", "right"), _side("occupant", "left"), LOOP)
    label(0.595, 0.80, "day $t$:\n$y$, cost $c_t$", ha="center", va="bottom")
    _arrow(ax, _side("occupant", "bottom"), _side("pbo", "top"), LOOP)
    label(0.785, 0.54, "$q_t$: day $t$ preferred\nover day $t-1$?", ha="right", va="center")
    # the weather: it drives the building, its forecast feeds the MPC, its mean is z_t
    _arrow(ax, _side("weather", "right"), _side("building", "left"), WEATHER)
    label(0.28, 0.80, "drives", color=WEATHER, ha="center", va="bottom")
    _arrow(ax, _side("weather", "bottom", 0.06), _side("mpc", "left", 0.08), WEATHER)
    label(0.255, 0.50, "forecast", color=WEATHER, ha="right", va="center")
    _arrow(ax, _side("weather", "bottom", -0.03), _side("context", "top", -0.03), WEATHER)
    label(0.07, 0.54, "daily\nmean", color=WEATHER, ha="right", va="center")
    # the context feeds the tuner, and the comfort occupant's T_env
    x0, y0 = _side("context", "bottom")
    xp, yp = _side("pbo", "bottom")
    y_bus, x_edge = 0.05, 0.99
    _path(ax, [(x0, y0), (x0, y_bus), (xp, y_bus), (xp, yp)], WEATHER)
    label(0.44, y_bus + 0.015, "$z_t$", color=WEATHER, ha="center", va="bottom")
    xo, yo = _side("occupant", "right")
    _path(ax, [(xp, y_bus), (x_edge, y_bus), (x_edge, yo), (xo, yo)], WEATHER, ls="--")
    label(x_edge - 0.01, 0.54, "$T_\\mathrm{env} = z_t$\n(comfort\noccupant)", color=WEATHER,
          ha="right", va="center")
    return fig
