"""What the paper leaves open and what the project chose (cpbo_lite.choices)."""

from __future__ import annotations

import dataclasses

import pytest

from cpbo_lite import choices
from cpbo_lite.pbo import SQRT_BETA0, PBOSettings
from cpbo_lite.report import SQRT_BETA_SECTION


def test_the_tuner_table_lists_every_setting_from_the_dataclass():
    rows = choices.tuner_choices(PBOSettings(grid_size=8, beta_growth="constant", beta0=2.0))
    fields = {f.name for f in dataclasses.fields(PBOSettings)} - {"beta_growth"}
    assert {r.key for r in rows} == fields
    ours = {r.key: r.ours for r in rows}
    assert ours["grid_size"].startswith("8 × 8") and ours["beta0"] == "β = 2, constant"
    default = {r.key: r for r in choices.tuner_choices()}["beta0"]
    assert default.ours == f"β = {PBOSettings().beta0:g}, constant"
    assert SQRT_BETA_SECTION in default.why and f"{SQRT_BETA0:g} √(t + 1)" in default.why
    sqrt_row = {r.key: r.ours for r in choices.tuner_choices(PBOSettings(beta_growth="sqrt"))}
    assert "√(t + 1)" in sqrt_row["beta0"]
    with pytest.raises(KeyError, match="no choice"):
        choices.markdown(rows, keys=("nothing",))


def test_the_sqrt_beta_variant_changes_only_the_width():
    s = PBOSettings(grid_size=7, B=2.0, lengthscales=(0.2, 0.4, 0.5))
    v = choices.sqrt_beta_variant(s)
    assert v.beta_growth == "sqrt" and v.beta0 == SQRT_BETA0
    assert v.beta(0) == pytest.approx(SQRT_BETA0) and v.beta(8) == pytest.approx(3 * SQRT_BETA0)
    assert dataclasses.replace(v, beta_growth=s.beta_growth, beta0=s.beta0) == s
    with pytest.raises(TypeError, match="settings"):
        choices.sqrt_beta_variant({"beta0": 0.5})
