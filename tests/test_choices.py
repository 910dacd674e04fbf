"""What the paper leaves open and what the project chose (cpbo_lite.choices)."""

from __future__ import annotations

import dataclasses

import pytest

from cpbo_lite import choices
from cpbo_lite.pbo import PBOSettings


def test_the_tuner_table_lists_every_setting_from_the_dataclass():
    rows = choices.tuner_choices(PBOSettings(grid_size=8, beta_growth="constant", beta0=2.0))
    fields = {f.name for f in dataclasses.fields(PBOSettings)} - {"beta_growth"}
    assert {r.key for r in rows} == fields
    ours = {r.key: r.ours for r in rows}
    assert ours["grid_size"].startswith("8 × 8") and ours["beta0"] == "β = 2, constant"
    assert "√(t + 1)" in {r.key: r.ours for r in choices.tuner_choices()}["beta0"]
    with pytest.raises(KeyError, match="no choice"):
        choices.markdown(rows, keys=("nothing",))


def test_the_constant_beta_variant_keeps_the_mean_width():
    s = PBOSettings()
    v = choices.constant_beta_variant(s, 60)
    assert v.beta_growth == "constant" and v.beta(0) == v.beta(58) == pytest.approx(
        sum(s.beta(t) for t in range(59)) / 59)
    assert s.beta(3) == pytest.approx(0.5 * 2.0)
    with pytest.raises(ValueError, match="beta_growth"):
        PBOSettings(beta_growth="linear")
