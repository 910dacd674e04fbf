"""The FMU a run uses: opening it checks it, an unusable one gets one line naming it and what is
wrong (never a traceback), a user's FMU is only ever read (our emulator is built only when it is
the one used), another FMU's forecasts come from its own resources as BOPTEST serves them and
the price is always the project's."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from standin_fmu import variables as standin_variables

from cpbo_lite import config, pipeline
from cpbo_lite.building import Building, FMUError, check_fmu
from cpbo_lite.emulator import build
from cpbo_lite.emulator import variables as V
from cpbo_lite.inputs import heating_price
from cpbo_lite.schedule import cheapest_daytime_price, daytime_mask

DAY = config.DAY_S
ROOT = config.repo_root()


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _rezip(src: Path, out: Path, edit: Callable[[dict[str, bytes]], None]) -> Path:
    """A copy of the FMU ``src`` at ``out`` with its members edited by ``edit``."""
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    edit(members)
    with zipfile.ZipFile(out, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    return out


def _md(reals: list[V.Var], bools: list[V.Var], **kw) -> bytes:
    guid = "{00000000-0000-0000-0000-000000000000}"
    return build.model_description(guid, reals, bools, model_identifier="wrapped", **kw).encode()


def _without(names: set[str]) -> Callable[[dict[str, bytes]], None]:
    def edit(m: dict[str, bytes]) -> None:
        reals, bools = standin_variables()
        m["modelDescription.xml"] = _md([v for v in reals if v.name not in names], bools)

    return edit


def _real_activation(m: dict[str, bytes]) -> None:
    reals, bools = standin_variables()
    act = V.Var(name="oveValRad_activate", kind="input", unit="1", min=0.0, max=1.0)
    m["modelDescription.xml"] = _md([*reals, act], [v for v in bools if v.name != act.name])


def _version(v: str) -> Callable[[dict[str, bytes]], None]:
    def edit(m: dict[str, bytes]) -> None:
        m["modelDescription.xml"] = m["modelDescription.xml"].replace(
            b'fmiVersion="2.0"', f'fmiVersion="{v}"'.encode()
        )

    return edit


def _model_exchange(m: dict[str, bytes]) -> None:
    md = m["modelDescription.xml"].decode()
    md = re.sub(r"<CoSimulation[^>]*/>", '<ModelExchange modelIdentifier="wrapped"/>', md)
    m["modelDescription.xml"] = md.encode()


def _no_ghi(m: dict[str, bytes]) -> None:
    for n in [n for n in m if n.startswith("resources/") and n.endswith(".csv")]:
        m[n] = m[n].replace(b"HGloHor", b"HGloHorX")


def _drop(prefix: str) -> Callable[[dict[str, bytes]], None]:
    def edit(m: dict[str, bytes]) -> None:
        for n in [n for n in m if n.startswith(prefix)]:
            del m[n]

    return edit


def _garble_binary(m: dict[str, bytes]) -> None:
    m["binaries/linux64/wrapped.so"] = b"\x7fELF not really a shared library"


#: name -> (how to make the faulty file from the stand-in, words the message must hold)
FAULTS: dict[str, tuple[Callable[[Path, Path], Path], list[str]]] = {
    "typo'd path": (lambda s, d: d / "wraped.fmu", ["no such file"]),
    "a folder": (lambda s, d: d, ["is a folder"]),
    "not a zip": (lambda s, d: _write(d / "notes.fmu", b"hello"), ["not a zip archive"]),
    "zip without model description": (
        lambda s, d: _rezip(s, d / "w.fmu", _drop("modelDescription")),
        ["no modelDescription.xml"]),
    "broken XML": (
        lambda s, d: _rezip(s, d / "w.fmu", lambda m: m.update(
            {"modelDescription.xml": b"<fmiModelDescription fmiVersion="})),
        ["not valid XML"]),
    "FMI 1.0": (lambda s, d: _rezip(s, d / "w.fmu", _version("1.0")), ["FMI version 1.0", "2.0"]),
    "FMI 3.0": (lambda s, d: _rezip(s, d / "w.fmu", _version("3.0")), ["FMI version 3.0", "2.0"]),
    "model exchange": (lambda s, d: _rezip(s, d / "w.fmu", _model_exchange), ["model-exchange"]),
    "no binary": (lambda s, d: _rezip(s, d / "w.fmu", _drop("binaries/")),
                  ["no binary for this platform", "binaries/linux64/wrapped.so"]),
    "missing variables": (
        lambda s, d: _rezip(s, d / "w.fmu", _without({"oveValRad_y", "reaQHea_y"})),
        ["oveValRad_y missing (the valve position applied",
         "reaQHea_y missing (district-heating power"]),
    "wrong type": (lambda s, d: _rezip(s, d / "w.fmu", _real_activation),
                   ["oveValRad_activate is a Real input, need a Boolean input"]),
    "missing forecast point": (lambda s, d: _rezip(s, d / "w.fmu", _no_ghi),
                               ["forecast point HGloHor", "irradiation"]),
    "binary that does not load": (lambda s, d: _rezip(s, d / "w.fmu", _garble_binary),
                                  ["cannot be instantiated"]),
}  # fmt: skip


def _write(p: Path, data: bytes) -> Path:
    p.write_bytes(data)
    return p


@pytest.fixture()
def standin_copy(standin_fmu: Path, tmp_path: Path) -> Path:
    """A copy of the stand-in for BOPTEST's wrapped.fmu, as a user would name it."""
    return Path(shutil.copy(standin_fmu, tmp_path / "wrapped.fmu"))


@pytest.mark.parametrize("fault", list(FAULTS))
def test_an_unusable_fmu_gets_one_line_naming_it_and_what_is_wrong(
    fault: str, standin_fmu: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    make, words = FAULTS[fault]
    d = tmp_path / "user"
    d.mkdir()
    bad = make(standin_fmu, d)
    before = _sha256(bad) if bad.is_file() else None
    cwd = Path.cwd()
    with pytest.raises(FMUError) as err:
        Building(bad).close()
    assert Path.cwd() == cwd  # fmpy's failed load leaves it elsewhere; the wrapper restores it
    msg = str(err.value)
    assert msg.startswith(f"FMU {bad}") and "\n" not in msg, msg
    for w in words:
        assert w in msg, msg
    # the pipeline says the same in one line on stderr, exits 1, and touches nothing
    monkeypatch.setenv(config.ENV_FMU, str(bad))
    capsys.readouterr()
    assert pipeline.main(["--quick", "--check"]) == 1
    err_text = capsys.readouterr().err
    assert err_text.count("\n") == 1, err_text
    assert err_text.startswith(f"[pipeline] error: FMU {bad} (named by CPBO_FMU): ")
    assert words[0] in err_text
    assert (_sha256(bad) if bad.is_file() else None) == before
    assert sorted(p.name for p in d.iterdir()) == ([] if bad == d or not bad.exists()
                                                     else [bad.name])  # fmt: skip


@pytest.mark.slow
def test_the_command_line_reports_a_bad_fmu_without_a_traceback(tmp_path: Path) -> None:
    bad = _write(tmp_path / "wrapped.fmu", b"not an FMU")
    env = {**os.environ, config.ENV_FMU: str(bad)}
    res = subprocess.run([sys.executable, "-m", "cpbo_lite.pipeline", "--quick"],
                         capture_output=True, text=True, env=env, cwd=tmp_path)  # fmt: skip
    assert res.returncode == 1
    assert res.stderr == (f"[pipeline] error: FMU {bad} (named by CPBO_FMU): not an FMU: not a "
                          "zip archive\n")  # fmt: skip
    assert bad.read_bytes() == b"not an FMU"


def test_missing_variables_are_named_in_one_error(standin_fmu: Path, tmp_path: Path) -> None:
    bad = _rezip(standin_fmu, tmp_path / "w.fmu", _without({"oveValRad_y", "reaTZon_y"}))
    with pytest.raises(FMUError, match=r"lacks what the pipeline needs: oveValRad_y missing "
                       r"\(.*\); reaTZon_y missing \(zone air temperature"):  # fmt: skip
        check_fmu(bad)


@pytest.mark.slow
def test_the_pipeline_checks_a_users_fmu_and_only_reads_it(standin_copy: Path) -> None:
    """``CPBO_FMU`` at a copy of the stand-in: the pipeline checks it, says it is not ours and
    that the calibration (our emulator's) is skipped and why, and leaves the file as it was."""
    before = _sha256(standin_copy)
    env = {**os.environ, config.ENV_FMU: str(standin_copy)}
    res = subprocess.run([sys.executable, "-m", "cpbo_lite.pipeline", "--quick", "--check"],
                         capture_output=True, text=True, env=env)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert f"] FMU {standin_copy} (sha256 {before[:12]}" in res.stdout
    assert "calibration: skipped, " in res.stdout and "not this project's emulator" in res.stdout
    assert _sha256(standin_copy) == before
    assert sorted(p.name for p in standin_copy.parent.iterdir()) == ["wrapped.fmu"]


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
@pytest.mark.parametrize("target", ["reproduce", "quick", "lab"])
def test_make_builds_our_emulator_only_when_it_is_used(target: str, standin_copy: Path) -> None:
    """``make reproduce/quick/lab`` build our emulator when it is the FMU used, never when
    ``CPBO_FMU`` names another (``make -n`` lists the commands a target would run)."""
    def commands(**env: str) -> str:
        full = {k: v for k, v in os.environ.items() if k != config.ENV_FMU} | env
        return subprocess.run(["make", "-n", target], cwd=ROOT, env=full, capture_output=True,
                              text=True, check=True).stdout  # fmt: skip

    assert "cpbo_lite.emulator.build" in commands()
    named = commands(CPBO_FMU=str(standin_copy))
    assert "cpbo_lite.emulator.build" not in named and "wrapped.fmu" not in named


def test_another_fmus_forecast_is_its_resources_and_the_projects_price(
    standin_copy: Path,
) -> None:
    """On an FMU that is not ours the weather forecast is its own resources' (the weather it
    then simulates, irradiation included: nothing shifted), and the price the project's, the
    one source :func:`cheapest_daytime_price` reads too (its resources say 0.0828 EUR/kWh)."""
    with Building(standin_copy) as b:
        assert not b.info.ours and b.energy_source == "reaQHea_y every 30 s"
        b.reset(43 * DAY)
        fc = b.forecast(96)
        for _ in range(96):
            b.step()
        h = b.history.loc[fc.index]
    np.testing.assert_allclose(fc["TDryBul"], h["weaSta_reaWeaTDryBul_y"], rtol=1e-9)
    np.testing.assert_allclose(fc["HGloHor"], h["weaSta_reaWeaHGloHor_y"], rtol=1e-6, atol=1e-6)
    assert fc["HGloHor"].max() > 50
    np.testing.assert_array_equal(fc["PriceDistrictHeatingPower"], heating_price(fc.index))
    day = daytime_mask(fc.index.to_numpy())
    assert fc["PriceDistrictHeatingPower"][day].min() == cheapest_daytime_price()


def test_our_fmu_is_known_as_ours_and_keeps_its_corrections(emulator_fmu: Path) -> None:
    info = check_fmu(emulator_fmu)
    assert info.ours and info.has_meter
    assert info.forecast_files == {"TDryBul": "resources/weather.csv",
                                   "HGloHor": "resources/weather.csv"}  # fmt: skip
    assert info.record() == {"path": "data/fmu/singlezone_commercial_hydronic.fmu",
                             "sha256": _sha256(info.path), "ours": True,
                             "built_from": info.built_from}  # fmt: skip
    assert set(info.built_from) == {"weather", "occupancy"}
