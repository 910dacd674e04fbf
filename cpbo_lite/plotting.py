"""One plotting style and one way to write figures, so that every figure matches.

Full runs write to ``figures/``; quick (CI-sized) runs write to ``figures/quick/`` and never
overwrite the committed full-run figures (:func:`cpbo_lite.config.figures_dir`). Computing
modules do not import this one (it imports matplotlib).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # headless runs fall back to Agg by themselves

from .config import figures_dir

#: Method colours of the paper's Fig. 4: baseline blue, static PBO orange, contextual green.
COLORS: dict[str, str] = {
    "baseline": "tab:blue",
    "pbo": "tab:orange",
    "cpbo": "tab:green",
    "measured": "black",
    "model": "tab:red",
}
LABELS: dict[str, str] = {"baseline": "Baseline", "pbo": "PBO", "cpbo": "Contextual PBO"}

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


def apply_style() -> None:
    """Apply the artifact's matplotlib style."""
    plt.rcParams.update(STYLE)


def save_figure(fig: plt.Figure, name: str, *, quick: bool = False) -> list[Path]:
    """Write ``fig`` as ``NAME.pdf`` and ``NAME.png``; return the paths written.

    Parameters
    ----------
    fig : matplotlib Figure.
    name : file stem, e.g. ``"fig2_system_id"``.
    quick : write to ``figures/quick/`` instead of ``figures/``.
    """
    if not name or "/" in name or name.endswith((".pdf", ".png")):
        raise ValueError(f"name must be a bare file stem like 'fig2_system_id', got {name!r}")
    out = figures_dir(quick)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("pdf", "png"):
        p = out / f"{name}.{ext}"
        # metadata without dates so that the same data gives the same file
        meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
        fig.savefig(p, bbox_inches="tight", metadata=meta)
        paths.append(p)
    return paths


apply_style()
