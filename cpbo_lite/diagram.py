"""Fig. 1 of the paper: the outer tuning loop (occupant, contextual PBO, MPC, building)."""

from __future__ import annotations

import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

#: Boxes of the diagram: key -> (x centre, y centre, label), in axes units [0, 1].
BOXES: dict[str, tuple[float, float, str]] = {
    "occupant": (0.15, 0.74, "Occupant\n(latent utility $J(\\theta, z)$)"),
    "pbo": (0.15, 0.3, "Contextual PBO\n$\\theta_{t+1} = \\arg\\max_\\theta \\max_{\\tilde J \\in"
            " \\mathcal{B}_t}$\n$\\tilde J(\\theta, z_{t+1}) - \\tilde J(\\theta_t, z_t)$"),
    "mpc": (0.6, 0.3, "Economic MPC\n(ARX model, horizon 16 h)"),
    "building": (0.6, 0.74, "Building\n(FMU, 900 s steps)"),
    "context": (0.91, 0.3, "Context $z_t$\n(mean outdoor\ntemperature)"),
}  # fmt: skip
BOX_W, BOX_H = 0.27, 0.24


def _anchor(key: str, side: str) -> tuple[float, float]:
    x, y, _ = BOXES[key]
    w = 0.15 if key == "context" else BOX_W
    dx = {"left": -w / 2, "right": w / 2}.get(side, 0.0)
    dy = {"top": BOX_H / 2, "bottom": -BOX_H / 2}.get(side, 0.0)
    return x + dx, y + dy


def draw_problem_setting() -> plt.Figure:
    """Draw the tuning loop of the paper's Fig. 1 and return the figure."""
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    ax.set_axis_off()
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.02, 1)
    colors = {"occupant": "#fde3c8", "pbo": "#d5ecd4", "mpc": "#d6e4f5",
              "building": "#eeeeee", "context": "#ffffff"}  # fmt: skip
    for key, (x, y, text) in BOXES.items():
        w = 0.15 if key == "context" else BOX_W
        ax.add_patch(
            FancyBboxPatch(
                (x - w / 2, y - BOX_H / 2), w, BOX_H,
                boxstyle="round,pad=0.01,rounding_size=0.02",
                fc=colors[key], ec="black", lw=1.0,
                ls="--" if key == "context" else "-",
            )
        )  # fmt: skip
        ax.text(x, y, text, ha="center", va="center", fontsize=8)

    def arrow(a: tuple[float, float], b: tuple[float, float], label: str, **kw) -> None:
        ax.add_patch(FancyArrowPatch(a, b, arrowstyle="-|>", mutation_scale=12, lw=1.2, **kw))
        mx, my = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
        ax.text(mx, my + 0.035, label, ha="center", va="bottom", fontsize=7.5)

    arrow(_anchor("building", "left"), _anchor("occupant", "right"), "")
    ax.text(0.375, 0.90, "closed-loop day $t$\n(temperature, cost)", ha="center", fontsize=7.5)
    arrow(_anchor("occupant", "bottom"), _anchor("pbo", "top"), "")
    ax.text(0.165, 0.52, "preference $q_t$:\ntoday $\\succ$ yesterday?", fontsize=7.5,
            va="center")  # fmt: skip
    arrow(_anchor("pbo", "right"), _anchor("mpc", "left"), "")
    ax.text(0.375, 0.33, "$\\theta_{t+1}$\n$= (\\theta_1, \\theta_2)$", ha="center", fontsize=7.5)
    arrow(_anchor("mpc", "top"), _anchor("building", "bottom"), "")
    ax.text(0.615, 0.52, "valve $u_k$\n(every 900 s)", fontsize=7.5, va="center")
    arrow((0.91, 0.74), (0.91, 0.42), "")
    ax.text(0.925, 0.6, "weather\nforecast", fontsize=7, va="center")
    arrow(_anchor("context", "left"), _anchor("mpc", "right"), "", color="0.3")
    ax.add_patch(FancyArrowPatch((0.91, 0.18), (0.15, 0.18), connectionstyle="bar,fraction=-0.1",
                                 arrowstyle="-|>", mutation_scale=12, lw=1.0, color="0.3",
                                 ls="--"))  # fmt: skip
    ax.text(0.53, 0.115, "$z_{t+1}$", fontsize=7.5, ha="center", va="bottom", color="0.3")
    return fig
