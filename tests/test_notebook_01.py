"""Notebook 01 runs headless in quick mode on the FMU and writes Fig. 2, numbers and a model."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
NOTEBOOK = ROOT / "notebooks" / "01_system_identification.ipynb"


def _fmu_or_skip() -> None:
    try:
        from cpbo_lite.building import ensure_fmu

        ensure_fmu()
    except Exception as exc:  # noqa: BLE001 - no FMU (no compiler / weather): say why
        pytest.skip(f"the building FMU is not available here: {exc}")


def test_notebook_01_quick(tmp_path, monkeypatch):
    papermill = pytest.importorskip("papermill")
    _fmu_or_skip()
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figures"))
    model_path = tmp_path / "arx_model_quick.json"
    papermill.execute_notebook(
        str(NOTEBOOK),
        str(tmp_path / "out.ipynb"),
        parameters={"QUICK": True, "MODEL_PATH": str(model_path)},
        kernel_name="python3",
        progress_bar=False,
        cwd=str(ROOT / "notebooks"),
    )
    quick = tmp_path / "figures" / "quick"
    for ext in ("pdf", "png"):
        f = quick / f"fig2_system_id.{ext}"
        assert f.is_file() and f.stat().st_size > 5_000
    nums = json.loads((quick / "numbers.json").read_text())["system_identification"]
    # quick mode: the same excitation week, a 3-day test span. Sanity bands only (the targets
    # 0.30 / 0.45 C belong to the full run, checked below): a broken fit or misaligned data
    # gives errors of a kelvin or more
    assert 0.0 < nums["mae_train_c"] < 0.4
    assert 0.0 < nums["mae_test_c"] < 0.8
    assert nums["settings"]["quick"] is True and nums["n_train"] == 7 * 96
    model = json.loads(model_path.read_text())
    assert model["n"] == 10 and model["input_names"] == ["oveValRad_u", "TDryBul", "HGloHor"]
    assert model["span"]["start_s"] == 35 * 86400


def test_full_run_numbers_meet_targets():
    """The committed full-run numbers meet issue 4's targets (skips before the first full run)."""
    p = ROOT / "figures" / "numbers.json"
    if not p.is_file():
        pytest.skip("no full-run figures/numbers.json yet (run notebook 01)")
    nums = json.loads(p.read_text()).get("system_identification")
    if nums is None:
        pytest.skip("figures/numbers.json has no system_identification section yet")
    assert nums["settings"]["quick"] is False
    assert nums["mae_train_c"] <= 0.30
    assert nums["mae_test_c"] <= 0.45
