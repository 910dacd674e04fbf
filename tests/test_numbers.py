"""The numbers file: concurrent writers lose nothing, it is readable by all, and a broken
file is named in the error."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from cpbo_lite import config, numbers
from cpbo_lite.emulator import build
from cpbo_lite.numbers import provenance, read_numbers, record_numbers

#: Records ``N`` sections ``<tag>-<i>`` to the quick numbers file, one read-modify-write each.
_WRITER = """
import sys
from cpbo_lite.numbers import record_numbers
tag, n = sys.argv[1], int(sys.argv[2])
for i in range(n):
    record_numbers(f"{tag}-{i}", {"i": i, "values": list(range(50))}, quick=True)
"""


def test_concurrent_writers_lose_no_section(tmp_path: Path, monkeypatch) -> None:
    """Four processes recording 25 sections each at once: all 100 are there (without a lock
    on the read-modify-write about 40 % of them were lost with two writers)."""
    env = {**os.environ, "CPBO_FIGURES_DIR": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER, f"w{k}", "25"], env=env)
             for k in range(4)]  # fmt: skip
    assert [p.wait(120) for p in procs] == [0] * 4
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path))
    got = numbers.read_numbers(quick=True)
    assert sorted(got) == sorted(f"w{k}-{i}" for k in range(4) for i in range(25))
    assert all(got[f"w{k}-{i}"]["i"] == i for k in range(4) for i in range(25))
    # readable by all (a temporary file's 0600 would hide it from other users)
    assert stat.S_IMODE(numbers.numbers_path(quick=True).stat().st_mode) == 0o644
    assert not [p.name for p in (tmp_path / "quick").iterdir() if ".tmp-" in p.name]


def test_a_broken_numbers_file_is_named_and_kept(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path))
    p = numbers.numbers_path()
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text('{"run": {"quick": fal')
    with pytest.raises(ValueError, match=rf"{p}.*not valid JSON"):
        numbers.read_numbers()
    with pytest.raises(ValueError, match="not valid JSON"):
        numbers.record_numbers("x", {"a": 1})
    assert p.read_text() == '{"run": {"quick": fal'  # nothing was lost or overwritten
    p.write_text("[1, 2]")
    with pytest.raises(ValueError, match="JSON object"):
        numbers.read_numbers()


def test_a_section_records_the_hashes_of_what_produced_it(emulator_fmu, tmp_path, monkeypatch):
    """A section with an ``fmu`` record gets its provenance, read from the artifacts used: the
    FMU's sha256, the weather and occupancy files our FMU records it was built from, and the
    ARX model file's sha256; another FMU's inputs are its own (None)."""
    from cpbo_lite.building import building_record
    from cpbo_lite.files import file_sha256

    monkeypatch.setenv(config.ENV_FIGURES_DIR, str(tmp_path))
    rec = building_record(fmu_path=emulator_fmu)
    arx = tmp_path / "arx.json"
    arx.write_text("{}")
    record_numbers("mpc_validation", {"x": 1, "fmu": rec}, arx_model=arx)
    prov = read_numbers()["mpc_validation"]["provenance"]
    stamp = build.read_stamp(emulator_fmu)["inputs"]
    assert prov == {"fmu_sha256": file_sha256(emulator_fmu), "arx_model_sha256": file_sha256(arx),
                    "weather_sha256": stamp["weather"]["sha256"],
                    "occupancy_sha256": stamp["occupancy"]["sha256"]}  # fmt: skip
    other = {"path": "wrapped.fmu", "sha256": "b" * 64, "ours": False}
    assert provenance(other) == {"fmu_sha256": "b" * 64, "weather_sha256": None,
                                 "occupancy_sha256": None, "arx_model_sha256": None}  # fmt: skip
    record_numbers("contextual_pbo_toy", {"x": 1})  # no building: no provenance
    assert "provenance" not in read_numbers()["contextual_pbo_toy"]


def test_a_numbers_file_that_is_a_folder_is_one_error_naming_the_variable(tmp_path, monkeypatch):
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path))
    p = numbers.numbers_path()
    p.mkdir(parents=True)
    for call in (numbers.read_numbers, lambda: numbers.record_numbers("x", {"a": 1})):
        with pytest.raises(ValueError, match=rf"^{p} \(in \$CPBO_FIGURES_DIR\) cannot be read "
                                             r"as the numbers file.*CPBO_FIGURES_DIR$"):  # fmt: skip
            call()


def test_a_figures_folder_that_is_a_file_is_refused_naming_the_variable(tmp_path, monkeypatch):
    from cpbo_lite.config import FolderError

    (tmp_path / "figs").write_text("not a folder")
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    with pytest.raises(FolderError, match=r"figs \(\$CPBO_FIGURES_DIR\) is a file, not a folder"):
        numbers.record_numbers("x", {"a": 1}, quick=True)
    assert (tmp_path / "figs").read_text() == "not a folder"


def test_recording_in_a_section_keeps_the_rest_of_the_file(tmp_path, monkeypatch):
    monkeypatch.setenv(config.ENV_FIGURES_DIR, str(tmp_path))
    record_numbers("run", {"a": 1, "b": {"c": 2}}, quick=True)
    record_numbers("other", {"x": 3}, quick=True)
    numbers.record_in_section("run", "timeline", {"site_s": float("nan"), "n": 4}, quick=True)
    numbers.record_in_section("new", "k", [1, 2], quick=True)
    # every section records the commit that wrote it (not compared here)
    got = {k: {kk: vv for kk, vv in v.items() if kk != "git_commit"}
           for k, v in read_numbers(True).items()}  # fmt: skip
    assert got == {"run": {"a": 1, "b": {"c": 2}, "timeline": {"site_s": None, "n": 4}},
                   "other": {"x": 3}, "new": {"k": [1, 2]}}  # fmt: skip
    before = read_numbers(True)["other"]
    numbers.record_in_section("run", "a", 5, quick=True)
    assert read_numbers(True)["run"]["a"] == 5 and read_numbers(True)["other"] == before
