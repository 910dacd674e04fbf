"""The reproduction report (cpbo_lite.reproduction): every band and claim, the FMU of each
section, and the committed report and README block regenerated from the committed numbers."""

from __future__ import annotations

import re

from test_report import all_in_band

from cpbo_lite import pipeline, report, reproduction
from cpbo_lite.config import figures_dir, repo_root
from cpbo_lite.numbers import read_numbers


def test_report_lists_every_band(tmp_path) -> None:
    numbers = all_in_band(False)
    numbers["run"] = {"git_commit": "abc", "notebook_seconds": {"01": 3.0}}
    p = reproduction.write_markdown(numbers, tmp_path / "R.md")
    text = p.read_text()
    for b in report.BANDS:
        assert f"`{b.section}.{b.key}`" in text
    assert "abc" in text and "**no**" not in text


def test_report_names_each_sections_fmu_and_flags_a_mix(tmp_path) -> None:
    ours = {"path": "data/fmu/ours.fmu", "sha256": "a" * 64, "ours": True}
    theirs = {"path": "/u/wrapped.fmu", "sha256": "b" * 64, "ours": False}
    numbers = all_in_band(False)
    for sec in numbers.values():
        sec["fmu"] = ours
    text = reproduction.write_markdown(numbers, tmp_path / "R.md").read_text()
    assert ("| `system_identification` | 01_system_identification | – | FMU data/fmu/ours.fmu "
            "(our emulator, sha256 aaaa") in text
    # no FMU is flagged (the claims table may still say that a number is "not recorded")
    assert "Mixed FMUs" not in text and "FMU not recorded" not in text
    assert not re.search(r"^\| `[a-z_]+` \|.*\| not recorded \|$", text, re.M)  # no section's FMU
    numbers["energy_occupant"]["fmu"] = theirs
    numbers["calibration"] = {"skipped": "not our emulator", "fmu": theirs}
    del numbers["comfort_occupant"]["fmu"]
    text = reproduction.write_markdown(numbers, tmp_path / "R.md").read_text()
    assert "| `energy_occupant` | 03_energy_occupant | not recorded | FMU /u/wrapped.fmu (sha256 bbbb" in text
    assert "**Mixed FMUs: these sections ran on different FMUs" in text
    assert "| | | | skipped: not our emulator |" in text
    assert "| `comfort_occupant` | 04_comfort_occupant | not recorded | not recorded |" in text
    assert "**FMU not recorded for comfort_occupant**" in text


def test_readme_and_report_are_generated_from_the_committed_numbers():
    """The README's generated blocks and figures/REPRODUCTION.md are what the pipeline
    writes from the committed numbers.json (``python -m cpbo_lite.pipeline --report``)."""
    numbers = read_numbers(quick=False)
    readme = (repo_root() / "README.md").read_text(encoding="utf-8")
    for block, begin, end in pipeline.readme_blocks(numbers):
        assert begin + readme.split(begin, 1)[1].split(end, 1)[0] + end == block, (
            "README.md is stale: run python -m cpbo_lite.pipeline --report")
    committed = (figures_dir(False) / "REPRODUCTION.md").read_text(encoding="utf-8")
    expected = reproduction.write_markdown(numbers, repo_root() / "build" / "REPRODUCTION.md")
    assert committed == expected.read_text(encoding="utf-8"), (
        "figures/REPRODUCTION.md is stale: run python -m cpbo_lite.pipeline --report")


def test_the_claims_tables_put_the_verdict_second_and_keep_asterisks():
    from test_claims import holding

    numbers = holding()
    for full in (True, False):
        head, rule, *rows = reproduction.claims_table(numbers, full=full).splitlines()
        assert head.split("|")[2].strip() == "verdict", head
        assert all(r.split("|")[2].strip() == "holds" for r in rows), rows
    # the paper's θ2* keeps its asterisk (escaped, not read as emphasis)
    assert "θ2\\* does not depend on z" in reproduction.claims_table(numbers, full=False)


def test_the_summary_says_what_reproduces_and_what_does_not_from_the_run():
    """The summary's bullets follow the verdicts and quote the run's numbers: a claim that
    stops holding moves from "what reproduces" to "what does not", with what was measured;
    one that is undecided gets its bullet; the counts are the evaluation's."""
    from test_claims import FAILING, UNDECIDED, holding

    from cpbo_lite import claims

    numbers = holding()
    bullets = reproduction.summary_bullets(numbers)
    n = len(report.CLAIMS)
    assert bullets[0].startswith(f"**{n} of the paper's {n} claims hold**"), bullets[0]
    assert bullets[1].startswith("**What reproduces**:") and "MPC" in bullets[1]
    assert not any("does not reproduce" in b or "Undecided" in b for b in bullets)
    assert bullets[-1].startswith("**Why some verdicts depend on the protocol")
    FAILING["mpc_cheaper"][0](numbers)  # the MPC's week now costs more than the baseline's
    UNDECIDED["comfort_up_to_23"][0](numbers)
    verdicts = {v.claim.key: v for v in claims.evaluate(numbers, "occupied")}
    bullets = reproduction.summary_bullets(numbers)
    assert len(bullets) == 5, bullets
    assert bullets[0].startswith(f"**{n - 2} of the paper's {n} claims hold**")
    assert "1 does not, 1 is undecided" in bullets[0]
    fails, undecided = bullets[2], bullets[3]
    assert fails.startswith("**What does not reproduce**:")
    assert reproduction.cell(verdicts["mpc_cheaper"].measured) in fails
    assert "economic MPC" not in bullets[1]  # no longer listed as reproducing
    assert undecided.startswith("**Undecided") and "up to 23 %" in undecided
    assert reproduction.cell(verdicts["comfort_up_to_23"].measured) in undecided


def test_stars_in_the_claims_print_as_stars() -> None:
    """θ2* in a claim and dθ2*/dz in its measurement are escaped, so no Markdown renderer
    pairs them into emphasis (which would drop both stars)."""
    from nbconvert.filters.markdown_mistune import markdown2html_mistune

    md = reproduction.notebook_markdown(read_numbers(quick=False), "05_context_theta_mapping")
    html = markdown2html_mistune(md)
    assert "<em>" not in html and "θ2* does not depend on z" in html and "dθ2*/dz" in html
    assert reproduction.cell("a*b | c*") == "a\\*b \\| c\\*"
