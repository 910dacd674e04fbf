"""The table of targets (cpbo_lite.report): the bands and their check, the paper's values,
the figures, sections, claims and findings, and that the table agrees with the notebooks."""

from __future__ import annotations

import ast
import inspect
import math
import re

import nbformat
import pytest

from cpbo_lite import config, pipeline, report
from cpbo_lite.config import figures_dir, repo_root
from cpbo_lite.numbers import read_numbers

ALL_NOTEBOOKS = (*report.NOTEBOOKS, report.STUDY_NOTEBOOK)


def all_in_band(quick: bool) -> dict:
    """Numbers on which every band of a full (or quick) run holds."""
    numbers: dict = {}
    for b in report.BANDS:
        bounds = b.bounds(quick)
        if bounds is None:
            continue
        lo, hi = bounds
        v = lo if math.isfinite(lo) else (hi if math.isfinite(hi) else 0.0)
        if b.relative_to is not None:  # a relative band: our value equals the reference
            numbers.setdefault(b.section, {})[b.relative_to] = v = 100.0
        numbers.setdefault(b.section, {})[b.key] = v
    return numbers


# --- the bands ----------------------------------------------------------------------------
@pytest.mark.parametrize("quick", [False, True])
def test_numbers_inside_their_bands_pass(quick: bool) -> None:
    assert report.check(all_in_band(quick), quick=quick) == []


def test_committed_full_run_numbers_hold_their_bands():
    numbers = read_numbers(quick=False)
    assert numbers, "figures/numbers.json of the last full run is missing: run make reproduce"
    assert numbers["run"]["quick"] is False
    problems = report.check(numbers, quick=False)
    assert problems == [], "\n".join(problems)


def test_a_number_outside_its_band_is_named_with_band_and_notebook() -> None:
    numbers = all_in_band(False)
    numbers["system_identification"]["mae_test_c"] = 0.9
    (msg,) = report.check(numbers, quick=False)
    assert "system_identification.mae_test_c = 0.9" in msg
    assert "[0.0, 0.45]" in msg and "01_system_identification" in msg


def test_a_relative_band_holds_the_deviation_from_its_reference() -> None:
    numbers = all_in_band(False)
    cal = numbers["calibration"]
    cal["feb_mwh_boptest"] = report.BOPTEST_FEB_MWH
    cal["feb_mwh"] = 0.74 * report.BOPTEST_FEB_MWH  # 26 % below, the band is 25 %
    (msg,) = report.check(numbers, quick=False)
    assert "calibration.feb_mwh" in msg and "-26.0 % of calibration.feb_mwh_boptest" in msg
    cal["feb_mwh"] = 0.76 * report.BOPTEST_FEB_MWH
    assert report.check(numbers, quick=False) == []
    del cal["feb_mwh_boptest"]
    (msg,) = report.check(numbers, quick=False)
    assert "calibration.feb_mwh_boptest missing" in msg


def test_a_missing_number_is_reported() -> None:
    numbers = all_in_band(False)
    del numbers["context_mapping"]
    msgs = report.check(numbers, quick=False)
    assert len(msgs) == 2 and all("missing" in m and "05_context" in m for m in msgs)


# --- the paper's values -------------------------------------------------------------------
def test_paper_values_come_from_the_table() -> None:
    assert report.paper_value("system_identification", "mae_train_c") == 0.21
    assert report.paper_value("energy_occupant", "cost_reduction_cpbo_max_pct") == 18.6
    assert report.paper_value("energy_occupant", "cost_reduction_pbo_max_pct") == 18.6
    assert report.paper_value("comfort_occupant", "n_seeds") == 8
    with pytest.raises(KeyError, match="no target"):
        report.target("energy_occupant", "nothing")
    with pytest.raises(KeyError, match="no band"):
        report.band("energy_occupant", "cost_reduction_weekdays_cpbo_pct")
    with pytest.raises(KeyError, match="states no value"):
        report.paper_value("mpc_validation", "fallbacks")


def _string_literals(module) -> list[str]:
    """Every string constant of ``module``'s source (the literal parts of f-strings too)."""
    tree = ast.parse(inspect.getsource(module))
    return [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
            and isinstance(n.value, str)]  # fmt: skip


def test_the_paper_values_in_the_texts_come_from_the_table() -> None:
    """The claims' statements and criteria and the bands' reasons state the paper's values
    as the table holds them (``PAPER_*``), and no string of the table retypes one."""
    lo, hi = config.CONTEXT_BOUNDS_C
    rendered = {
        "arx_train_mae": f"{report.PAPER_ARX_MAE_TRAIN_C:.2f} °C",
        "arx_test_mae": f"{report.PAPER_ARX_MAE_TEST_C:.2f} °C",
        "energy_up_to_18_6": f"{report.PAPER_COST_REDUCTION_MAX_PCT:g} %",
        "comfort_up_to_23": f"{report.PAPER_COMFORT_IMPROVEMENT_MAX_PCT:g} %",
        "context_range": f"[{report.signed(lo)}, {report.signed(hi)}] °C",
        "eight_runs_two_months": f"{config.N_SEEDS} seeds × {config.TUNING_DAYS} days",
        "pbo_worse_in_several": f"at least {report.SEVERAL} seeds",
    }
    claims = {c.key: c for c in report.CLAIMS}
    for key, text in rendered.items():
        assert text in claims[key].criterion, (key, claims[key].criterion)
    for key in ("arx_train_mae", "arx_test_mae", "energy_up_to_18_6", "comfort_up_to_23"):
        assert rendered[key] in claims[key].statement
    assert f"paper {report.PAPER_ARX_MAE_TEST_C:.2f}" in report.band(
        "system_identification", "mae_test_c").why
    # (0.30 °C is also the training error's band, "<= 0.30 °C": the paper's test MAE is
    # looked for as the texts state it)
    typed = [rendered[k] for k in ("arx_train_mae", "energy_up_to_18_6", "comfort_up_to_23",
                                   "context_range")]  # fmt: skip
    typed += ["0.21", "18.6", "paper 0.30", "is 0.30", "− 0.30", "−10", "8 seeds", "60 days"]
    retyped = [(t, s) for s in _string_literals(report) for t in typed if t in s]
    assert retyped == []


# --- figures, sections, claims, findings --------------------------------------------------
def _saved_figures(notebook: str) -> list[str]:
    """The figure stems a notebook's cells save with :func:`cpbo_lite.plotting.save_figure`."""
    nb = nbformat.read(repo_root() / "notebooks" / f"{notebook}.ipynb", as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    return re.findall(r"save_figure\([^,]+,\s*\"(\w+)\"", code)


def test_every_figure_a_run_writes_has_a_caption_and_its_notebook() -> None:
    """Every figure a notebook saves is in the table with that notebook (so the site links
    each figure to the page that makes it), the pipeline itself draws none, and every figure
    of the committed full run is in the table."""
    saved = {stem: nb for nb in ALL_NOTEBOOKS for stem in _saved_figures(nb)}
    assert {"fig1_problem_setting", "calibration"} <= set(saved)
    assert saved == {f.stem: f.notebook for f in report.FIGURES}
    assert all(f.caption for f in report.FIGURES)
    assert "save_figure" not in inspect.getsource(pipeline)
    committed = {p.stem for p in figures_dir(False).glob("*.png")}
    assert committed <= set(saved), committed - set(saved)


def test_sections_claims_and_findings_name_what_exists() -> None:
    stems = {f.stem for f in report.FIGURES}
    for s in report.SECTIONS:
        assert s.notebook in ALL_NOTEBOOKS and (s.figure is None or s.figure in stems), s
    for t in report.TARGETS:
        assert t.kind in report.KINDS and t.notebook in ALL_NOTEBOOKS, t
        assert (t.full is None) <= (t.quick is None), t  # a quick band only with a full one
    assert report.section("energy_occupant_everyday").twinned
    assert report.TWINNED_SECTIONS == ("energy_occupant", "comfort_occupant",
                                       "energy_occupant_days", "comfort_occupant_days",
                                       "context_mapping")  # fmt: skip
    assert report.NO_FMU_SECTIONS == {"contextual_pbo_toy"}
    for c in report.CLAIMS:
        assert c.kind in report.KINDS and (c.figure is None or c.figure in stems), c.key
        assert all(nb in ALL_NOTEBOOKS for nb in c.notebook.split(", ")), c.key
    kinds = {c.key: c.kind for c in report.CLAIMS}
    assert kinds["day45_example"] == report.ILLUSTRATION
    assert kinds["context_range"] == kinds["eight_runs_two_months"] == report.SETUP
    assert [h.key for h in report.HEADLINE][:2] == ["cost_reduction_pbo_pct",
                                                    "cost_reduction_cpbo_pct"]  # fmt: skip
    assert len(report.FINDINGS) == 7 and report.SEVERAL == 2


def test_a_value_that_rounds_to_zero_prints_without_a_sign() -> None:
    assert report.with_sign(-0.001, 2) == "0.00" and report.with_sign(0.004, 2) == "0.00"
    assert report.with_sign(-0.0, 1) == "0.0" and report.with_sign(0.0, 0) == "0"
    assert report.with_sign(-0.005001, 2) == "-0.01" and report.with_sign(0.33, 2) == "+0.33"
    assert report.with_sign(5.94, 1) == "+5.9" and report.with_sign(-5.2, 1) == "-5.2"
    assert report.signed(-0.0) == "0" and report.signed(-10.0) == "−10"
    with pytest.raises(ValueError, match="decimals"):
        report.with_sign(1.0, -1)


def test_a_flat_slope_is_judged_and_printed_without_a_sign() -> None:
    """The claims' text of a slope of -0.001 °C/°C (what a flat energy mapping gives) says
    0.00, not -0.00."""
    from cpbo_lite import claims

    nums = read_numbers(quick=False)
    mapping = dict(nums["context_mapping"], theta2_slope_energy=-0.001)
    verdicts = {v.claim.key: v for v in claims.evaluate({**nums, "context_mapping": mapping},
                                                        "occupied")}  # fmt: skip
    assert "dθ2*/dz = 0.00 °C/°C" in verdicts["theta2_flat_energy"].measured
