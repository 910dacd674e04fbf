"""The quick notebooks 01 and 02 on an FMU with BOPTEST's interface only (the stand-in for
BOPTEST's wrapped.fmu, ``tests/standin_fmu/``), named by ``CPBO_FMU`` as a user would: they
complete, leave the user's file byte-identical, and their records (the ARX model file, the
sections of numbers.json) name its sha256; notebook 02 refuses a model fitted on another FMU."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import papermill as pm
import pytest

from cpbo_lite import config, executed
from cpbo_lite.building import ensure_fmu

pytestmark = pytest.mark.slow  # two notebooks in papermill kernels: about a minute

NOTEBOOKS = config.repo_root() / "notebooks"


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _execute(name: str, out_dir: Path, env: dict[str, str | None], **parameters) -> Path:
    """Run ``notebooks/<name>.ipynb`` with papermill under the environment ``env``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{name}.ipynb"
    with pytest.MonkeyPatch.context() as mp:
        for k, v in env.items():
            if v is None:
                mp.delenv(k, raising=False)
            else:
                mp.setenv(k, v)
        executed.execute(NOTEBOOKS / f"{name}.ipynb", out,
                         parameters={"QUICK": True, **parameters})  # fmt: skip
    return out


@pytest.fixture(scope="module")
def user(standin_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Notebooks 01 and 02 (quick) on a copy of the stand-in named by CPBO_FMU, with the
    figures, results and ARX model in the user's folder."""
    d = tmp_path_factory.mktemp("boptest_user")
    fmu = Path(shutil.copy(standin_fmu, d / "wrapped.fmu"))
    sha = _sha256(fmu)
    env = {config.ENV_FMU: str(fmu), config.ENV_FIGURES_DIR: str(d / "figures"),
           config.ENV_RESULTS_DIR: str(d / "results")}  # fmt: skip
    model = d / "arx_model_quick.json"
    for name in ("01_system_identification", "02_mpc_validation"):
        _execute(name, d, env, MODEL_PATH=str(model))
    numbers = json.loads((d / "figures" / "quick" / "numbers.json").read_text())
    return {"dir": d, "fmu": fmu, "sha": sha, "model": model, "numbers": numbers}


def test_the_notebooks_complete_and_leave_the_fmu_untouched(user: dict) -> None:
    assert _sha256(user["fmu"]) == user["sha"]
    figures = user["dir"] / "figures" / "quick"
    for stem in ("fig2_system_id", "fig3_closed_loop_week"):
        assert (figures / f"{stem}.png").stat().st_size > 5_000
    sysid, mpc = user["numbers"]["system_identification"], user["numbers"]["mpc_validation"]
    assert 0.0 < sysid["mae_train_c"] < 2.0 and 0.0 < sysid["mae_test_c"] < 5.0
    assert mpc["solves"] == config.QUICK.week_days * config.STEPS_PER_DAY and mpc["fallbacks"] == 0
    # the stand-in has no energy meter: its heat is reaQHea_y sampled every 30 s, so the costs
    # are those of a heated February day
    assert 0.0 < mpc["baseline_week_cost_eur"] and 0.0 < mpc["week_cost_eur"]


def test_the_records_name_the_fmu(user: dict) -> None:
    expected = {"path": str(user["fmu"]), "sha256": user["sha"], "ours": False}
    for section in ("system_identification", "mpc_validation"):
        assert user["numbers"][section]["fmu"] == expected, section
    assert json.loads(user["model"].read_text())["fitted_on"] == expected


def test_notebook_02_refuses_a_model_fitted_on_another_fmu(user: dict, weather_file: Path) -> None:
    """The model fitted on the stand-in, used with our emulator: a clear error naming both."""
    os.environ.setdefault("CPBO_WEATHER_FILE", str(weather_file))
    ensure_fmu()
    env = {config.ENV_FMU: None, config.ENV_FIGURES_DIR: str(user["dir"] / "other"),
           config.ENV_RESULTS_DIR: str(user["dir"] / "results")}  # fmt: skip
    with pytest.raises(pm.PapermillExecutionError) as err:
        _execute("02_mpc_validation", user["dir"] / "other", env, MODEL_PATH=str(user["model"]))
    assert err.value.ename == "ValueError"
    msg = err.value.evalue
    assert f"ARX model {user['model']} was fitted on FMU {user['fmu']}" in msg
    assert "(our emulator, sha256" in msg and "rerun notebook 01" in msg
