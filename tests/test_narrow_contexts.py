"""Fig. 6 when the contexts seen are narrow (less than one step of the mapping's grid of
contexts): the slope over them is taken between the grid contexts that bracket them, and
notebook 05 completes and says so, instead of failing on two paired points it cannot find."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from standin_building import SPEC, standin_arx

from cpbo_lite import analysis, config, executed
from cpbo_lite.arx import save_model

GRID = np.linspace(-10.0, 10.0, 41)  # the mapping's contexts (RunConfig.mapping_points)


def _mapping(slope: float) -> pd.DataFrame:
    """Two seeds' mappings with theta2* = 22 + slope z, acting everywhere (theta1* at Theta's
    top)."""
    return pd.DataFrame({"z": np.tile(GRID, 2), "theta2": np.tile(22.0 + slope * GRID, 2),
                         "theta1": config.THETA1_BOUNDS_EUR_PER_KWH[1],
                         "seed": np.repeat([0, 1], GRID.size)})  # fmt: skip


def test_a_wide_range_uses_the_grid_contexts_inside_it() -> None:
    window = analysis.context_window(GRID, (-4.45, 9.94))
    assert GRID[window].min() == -4.0 and GRID[window].max() == 9.5
    assert not analysis.narrow_contexts(GRID, (-4.45, 9.94))
    assert analysis.active_slope(_mapping(0.3), (-4.45, 9.94)) == (pytest.approx(0.3), "")


@pytest.mark.parametrize(
    ("z_range", "bracket"),
    [((2.1, 2.3), (2.0, 2.5)), ((2.0, 2.0), (2.0, 2.5)), ((2.2, 2.6), (2.0, 3.0)),
     ((-11.0, -10.5), (-10.0, -9.5)), ((12.0, 12.0), (9.5, 10.0))],
)  # fmt: skip
def test_a_narrow_range_uses_the_grid_contexts_bracketing_it(z_range, bracket) -> None:
    assert analysis.narrow_contexts(GRID, z_range)
    window = GRID[analysis.context_window(GRID, z_range)]
    assert (window.min(), window.max()) == bracket
    # the slope over the points where theta2 acts takes that window
    active = _mapping(-0.2)
    assert analysis.active_slope(active, z_range) == (pytest.approx(-0.2), "")
    z, line = analysis.active_line(active, z_range)  # Fig. 6's line through the same points
    assert np.diff(line)[0] == pytest.approx(-0.2 * np.diff(z)[0], abs=1e-12)
    assert analysis.active_share(active, z_range) == 1.0


@pytest.mark.slow
def test_notebook_05_completes_and_says_why_when_one_day_was_seen(tmp_path: Path) -> None:
    """One tuning day: every seed saw the same context, a range of width 0."""
    arx = save_model(standin_arx(), tmp_path / "arx_standin.json")
    env = {config.ENV_FIGURES_DIR: str(tmp_path / "figures"),
           config.ENV_RESULTS_DIR: str(tmp_path / "results"),
           "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent),
                                          os.environ.get("PYTHONPATH", "")])}  # fmt: skip
    out = tmp_path / "05.ipynb"
    with pytest.MonkeyPatch.context() as mp:
        for k, v in env.items():
            mp.setenv(k, v)
        executed.execute(
            config.repo_root() / "notebooks" / "05_context_theta_mapping.ipynb", out,
            parameters={"QUICK": True, "N_SEEDS": 1, "N_DAYS": 1, "GRID_SIZE": 4,
                        "N_WORKERS": 1, "ARX_PATH": str(arx), "BUILDING": SPEC},
        )  # fmt: skip
    numbers = json.loads((tmp_path / "figures" / "quick" / "numbers.json").read_text())
    m = numbers["context_mapping"]
    assert m["z_seen_c"][0] == m["z_seen_c"][1]
    # theta2*'s slope is fitted over the points where theta2 acts (theta1* at least the
    # cheapest daytime price), in the bracketing grid contexts: a number, or None with the
    # reason (fewer than two active points there), never a failure
    for occ in ("comfort", "energy"):
        slope, note = m[f"theta2_slope_{occ}"], m.get(f"theta2_slope_{occ}_note", "")
        assert (slope is not None and np.isfinite(slope) and not note) or (
            slope is None and "a slope needs 2" in note), (occ, slope, note)
    assert m["fmu"] == {"stand_in": SPEC}
    text = out.read_text()
    assert "less than one step of the grid" in text
