"""The run store: the code that enters a run's key is derived from the imports, and covers
every package module a run executes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cpbo_lite import runstore

TESTS = Path(__file__).resolve().parent

#: Simulates a baseline and a contextual-PBO day on the stand-in building in a fresh
#: interpreter and prints the package modules that were imported.
_PROBE = """
import json, sys, tempfile
sys.path.insert(0, {tests!r})
from standin_building import standin_arx
from cpbo_lite import tuning
from cpbo_lite.arx import save_model
from cpbo_lite.pbo import PBOSettings
arx = tempfile.mkdtemp() + "/arx.json"
save_model(standin_arx(), arx)
for method in ("baseline", "cpbo"):
    tuning.simulate(tuning.RunConfig(
        method=method, occupant="comfort", n_days=2, warmup_start_day=40, arx_path=arx,
        building="standin_building:StandInBuilding", pbo=PBOSettings(grid_size=4),
        mapping_points=3))
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] == "cpbo_lite")))
"""


def test_the_key_covers_every_module_a_run_imports() -> None:
    """A module a run executes but the key leaves out would let a code fix go unnoticed by
    the cached runs; the derived list must hold every module a run actually imported."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE.format(tests=str(TESTS))],
        capture_output=True, text=True, check=True, cwd=TESTS,
    )  # fmt: skip
    imported = set(json.loads(out.stdout.strip().splitlines()[-1]))
    derived = set(runstore.run_modules())
    assert imported - derived == set()
    assert {"cpbo_lite.tuning", "cpbo_lite.engine", "cpbo_lite.pbo.fast"} <= derived
    assert "cpbo_lite.plotting" not in derived  # runs do not plot


def test_imports_are_resolved_relative_to_their_module(tmp_path: Path) -> None:
    src = tmp_path / "tuner.py"
    src.write_text(
        "from __future__ import annotations\n"
        "import numpy as np\n"
        "from ..config import STEP_S\n"
        "from .fast import mle\n"
        "from .. import engine, kernels\n"
        "def f():\n"
        "    from ..arx import load_model\n"
    )
    found = set(runstore._imported_modules("cpbo_lite.pbo.tuner", src))
    assert {"cpbo_lite.config", "cpbo_lite.pbo.fast", "cpbo_lite.engine", "cpbo_lite.kernels",
            "cpbo_lite.arx"} <= found  # fmt: skip
    assert not any(m.startswith("numpy") or m == "__future__" for m in found)
    # a package's own __init__ resolves ``from .x`` inside the package
    init = tmp_path / "__init__.py"
    init.write_text("from .algebra import log_likelihood\n")
    assert "cpbo_lite.pbo.algebra" in runstore._imported_modules("cpbo_lite.pbo", init)


def test_code_hash_names_a_missing_module() -> None:
    assert runstore.code_sha256(["cpbo_lite.config"]) != runstore.code_sha256(["cpbo_lite.inputs"])
    with pytest.raises(ValueError, match="not a module"):
        runstore.code_sha256(["cpbo_lite.no_such_module"])
    with pytest.raises(ValueError, match="not a module"):
        runstore.run_modules("cpbo_lite.no_such_module")


class _Key:
    """A minimal keyed configuration."""

    def __init__(self, payload: dict) -> None:
        self.payload = payload

    def key_payload(self) -> dict:
        return self.payload

    def label(self) -> str:
        return "state"


def test_a_saved_state_is_read_back_exactly_or_not_at_all(tmp_path: Path) -> None:
    key = _Key({"what": "test", "n": 1})
    x = np.array([0.1, 1 / 3, -2.5e-300])
    runstore.write_state(key, b"\x00state\xff", {"x": x}, tmp_path)
    state, arrays = runstore.load_state(key, tmp_path)
    assert state == b"\x00state\xff" and arrays["x"].tobytes() == x.tobytes()  # exact floats
    assert runstore.load_state(_Key({"what": "test", "n": 2}), tmp_path) is None  # other key
    folder = runstore.run_path(key, tmp_path)
    (folder / "state.bin").write_bytes(b"\x00stAte\xff")  # damaged: its sha256 no longer fits
    assert runstore.load_state(key, tmp_path) is None
    runstore.write_state(key, b"new", {"x": x}, tmp_path)  # rewritten in place
    assert runstore.load_state(key, tmp_path)[0] == b"new"
    assert [p.name for p in tmp_path.iterdir()] == [folder.name]  # no temporary folders left
