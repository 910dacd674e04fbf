"""The run store: the code that enters a run's key is derived from the imports, and covers
every package module a run executes; stored runs are verified, replaced atomically, locked,
and the temporary folders of killed writers removed."""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import json
import os
import stat
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import files, runstore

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


_MODULE = '''"""A module."""
#: a constant
LIMIT = 60.0  # [s]


def f(x):
    """Scale ``x``."""
    return 2.0 * x + LIMIT


class C:
    """A class."""

    n: int = 3
    """Its size."""
'''


@pytest.mark.parametrize(
    "edit, same",
    [
        (lambda s: s.replace('"""Scale ``x``."""', '"""Scale ``x`` [K]; a longer docstring."""'),
         True),
        (lambda s: s.replace("# [s]", "# seconds, the solver's limit"), True),
        (lambda s: s.replace('"""A module."""', "").replace('"""Its size."""', '"""n."""'), True),
        (lambda s: s.replace("2.0 * x", "2.0*x"), True),  # layout
        (lambda s: s.replace("LIMIT = 60.0", "LIMIT = 61.0"), False),  # a constant
        (lambda s: s.replace("2.0 * x + LIMIT", "2.0 * (x + LIMIT)"), False),  # an expression
        (lambda s: s.replace("n: int = 3", "n: int = 4"), False),
    ],
    ids=["docstring", "comment", "docstrings-removed", "layout", "constant", "expression",
         "class-attribute"],
)
def test_the_code_digest_ignores_docstrings_and_comments_only(tmp_path: Path, edit, same):
    """A docstring or comment edit keeps the cached runs; a change to a computation does not."""
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text(_MODULE)
    b.write_text(edit(_MODULE))
    assert b.read_text() != _MODULE
    assert (runstore.code_digest(a) == runstore.code_digest(b)) is same


def test_code_hash_names_a_missing_module() -> None:
    assert runstore.code_sha256(["cpbo_lite.config"]) != runstore.code_sha256(["cpbo_lite.inputs"])
    with pytest.raises(ValueError, match="not a module"):
        runstore.code_sha256(["cpbo_lite.no_such_module"])
    with pytest.raises(ValueError, match="not a module"):
        runstore.run_modules("cpbo_lite.no_such_module")


# --- storage --------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Toy:
    """A minimal run configuration for the store (what :class:`runstore.Keyed` asks)."""

    name: str = "toy"
    seed: int = 0

    def key_payload(self) -> dict:
        return {"name": self.name, "seed": self.seed}

    def label(self) -> str:
        return f"{self.name}-s{self.seed}"


def toy_result(cfg: Toy = Toy(), n_days: int = 3) -> runstore.RunResult:
    rng = np.random.default_rng(cfg.seed)
    days = pd.DataFrame({"day": 42 + np.arange(n_days), "cost_eur": rng.random(n_days),
                         "q": [np.nan] + [1.0] * (n_days - 1)})  # fmt: skip
    return runstore.RunResult(
        config=cfg, key=runstore.run_key(cfg), days=days,
        mapping=pd.DataFrame({"z": [-10.0, 10.0], "theta1": [0.09, 0.1], "theta2": [20.0, 22.0]}),
        steps=pd.DataFrame({"time_s": 900.0 * np.arange(96 * n_days),
                            "y_next_c": rng.normal(21, 1, 96 * n_days)}),
        meta={"wall_s": 1.0},
    )  # fmt: skip


def test_a_stored_run_has_a_manifest_written_last_and_readable_files(tmp_path: Path) -> None:
    res = toy_result()
    path = runstore.write_run(res, tmp_path)
    manifest = json.loads((path / runstore.MANIFEST).read_text())
    assert manifest["key"] == res.key and set(manifest["files"]) == set(runstore.RUN_FILES)
    for name, entry in manifest["files"].items():
        blob = (path / name).read_bytes()
        assert entry["sha256"] == hashlib.sha256(blob).hexdigest() and entry["bytes"] == len(blob)
    assert manifest["files"]["days.csv"]["rows"] == 3
    assert manifest["files"]["steps.csv.gz"]["columns"] == ["time_s", "y_next_c"]
    # written last: no file is newer than the manifest
    m_time = (path / runstore.MANIFEST).stat().st_mtime_ns
    assert all((path / n).stat().st_mtime_ns <= m_time for n in runstore.RUN_FILES)
    # readable by all, like any file the project writes
    umask = os.umask(0)
    os.umask(umask)
    assert all(stat.S_IMODE((path / n).stat().st_mode) == 0o666 & ~umask
               for n in (*runstore.RUN_FILES, runstore.MANIFEST))  # fmt: skip
    assert stat.S_IMODE(path.stat().st_mode) == 0o777 & ~umask
    back = runstore.load_run(res.config, tmp_path)
    pd.testing.assert_frame_equal(back.days, res.days)
    # the same result gives the same bytes (no time stamps in the compressed steps)
    again = runstore.write_run(res, tmp_path)
    assert (again / "steps.csv.gz").read_bytes() == (path / "steps.csv.gz").read_bytes()


def test_replacing_a_stored_run_never_shows_it_missing(tmp_path: Path) -> None:
    """Readers during a rewrite see the old run or the new one, never nothing (the old store
    deleted the folder before renaming the new one in)."""
    res = toy_result()
    runstore.write_run(res, tmp_path)
    stop = threading.Event()
    misses: list[str] = []

    def read() -> None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            while not stop.is_set():
                try:
                    if runstore.load_run(res.config, tmp_path) is None:
                        misses.append("missing")
                except Exception as e:  # noqa: BLE001 - a failed read is a miss too
                    misses.append(repr(e))
        misses.extend(str(w.message) for w in caught)

    readers = [threading.Thread(target=read) for _ in range(2)]
    for t in readers:
        t.start()
    try:
        for _ in range(40):
            runstore.write_run(res, tmp_path)
    finally:
        stop.set()
        for t in readers:
            t.join()
    assert misses == []


def test_stale_temporary_folders_are_removed_but_not_a_live_writers(tmp_path: Path) -> None:
    """Of runs and of saved states alike (one writer, one cleaner)."""
    res = toy_result()
    path = runstore.write_run(res, tmp_path)
    stale = tmp_path / f".{path.name}.tmp-4242-0badcafe"  # left by a killed writer
    key = runstore.Key({"what": "stale"}, "state")
    state = runstore.write_state(key, b"abc", {"x": np.ones(2)}, tmp_path)
    stale_state = tmp_path / f".{state.name}.tmp-4242-0badcafe"
    other = runstore.run_path(Toy(seed=1), tmp_path)
    live = tmp_path / f".{other.name}.tmp-{os.getpid()}-00c0ffee"
    for d in (stale, stale_state, live):
        d.mkdir()
        (d / "days.csv").write_text("half written")
    lock = tmp_path / runstore.LOCK_DIR / f"{other.name}.lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)  # a live writer of the other run holds its lock
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(files.LockBusyError):
            with runstore.run_lock(Toy(seed=1), tmp_path, wait=False):
                pass
        gone = runstore.clean_stale(tmp_path)
    finally:
        os.close(fd)
    assert sorted(gone) == sorted([stale, stale_state]) and live.is_dir()
    assert runstore.load_run(res.config, tmp_path) is not None
    assert runstore.load_state(key, tmp_path)[0] == b"abc"
    assert runstore.clean_stale(tmp_path) == [live]  # its writer is gone now


def test_locks_are_reentrant_in_a_thread_and_exclusive_across_threads(tmp_path: Path) -> None:
    held = threading.Event()
    release = threading.Event()

    def holder() -> None:
        with runstore.run_lock(Toy(), tmp_path):
            held.set()
            release.wait(10)

    t = threading.Thread(target=holder)
    t.start()
    try:
        held.wait(10)
        with pytest.raises(files.LockBusyError):
            with runstore.run_lock(Toy(), tmp_path, wait=False):
                pass
    finally:
        release.set()
        t.join()
    with runstore.run_lock(Toy(), tmp_path, wait=False):
        with runstore.run_lock(Toy(), tmp_path, wait=False):  # the same thread: re-entrant
            runstore.write_run(toy_result(), tmp_path)  # which takes the lock again
    assert runstore.is_cached(Toy(), tmp_path)


# --- saved states: the same store, the same guarantees -----------------------------------
def test_a_saved_state_is_read_back_exactly_or_not_at_all(tmp_path: Path) -> None:
    key = runstore.Key({"what": "test", "n": 1}, "state")
    x = np.array([0.1, 1 / 3, -2.5e-300])
    runstore.write_state(key, b"\x00state\xff", {"x": x}, tmp_path)
    state, arrays = runstore.load_state(key, tmp_path)
    assert state == b"\x00state\xff" and arrays["x"].tobytes() == x.tobytes()  # exact floats
    other = runstore.Key({"what": "test", "n": 2}, "state")
    assert runstore.load_state(other, tmp_path) is None  # another key
    folder = runstore.run_path(key, tmp_path)
    (folder / "state.bin").write_bytes(b"\x00stAte\xff")  # damaged: its sha256 no longer fits
    with pytest.warns(runstore.StoredRunWarning, match=r"stored state state .*state\.bin"):
        assert runstore.load_state(key, tmp_path) is None
    runstore.write_state(key, b"new", {"x": x}, tmp_path)  # rewritten in place
    assert runstore.load_state(key, tmp_path)[0] == b"new"
    # no temporary folders left (the locks live in .locks/)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([folder.name, runstore.LOCK_DIR])


def test_a_saved_state_has_a_manifest_and_the_same_bytes_every_time(tmp_path: Path) -> None:
    key = runstore.Key({"what": "manifest"}, "state")
    arrays = {"time_s": 900.0 * np.arange(5), "y_c": np.linspace(20, 21, 5)}
    path = runstore.write_state(key, b"abc", arrays, tmp_path)
    manifest = json.loads((path / runstore.MANIFEST).read_text())
    assert manifest["key"] == runstore.run_key(key)
    assert set(manifest["files"]) == set(runstore.STATE_FILES)
    for name, entry in manifest["files"].items():
        blob = (path / name).read_bytes()
        assert entry["sha256"] == hashlib.sha256(blob).hexdigest() and entry["bytes"] == len(blob)
    before = {n: (path / n).read_bytes() for n in runstore.STATE_FILES}
    runstore.write_state(key, b"abc", arrays, tmp_path)  # (later: no time stamps in the files)
    assert {n: (path / n).read_bytes() for n in runstore.STATE_FILES} == before


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda p: (p / runstore.MANIFEST).unlink(), "manifest.json is missing"),
        (lambda p: (p / "arrays.npz").unlink(), "arrays.npz is missing"),
        (lambda p: (p / "arrays.npz").write_bytes((p / "arrays.npz").read_bytes()[:-9]),
         "arrays.npz has .* bytes"),
        (lambda p: (p / "config.json").write_text("{}"), "config.json has"),
    ],
    ids=["manifest-deleted", "arrays-deleted", "arrays-truncated", "sidecar-edited"],
)
def test_a_damaged_saved_state_is_reported_and_not_used(tmp_path: Path, damage, match) -> None:
    key = runstore.Key({"what": "damaged"}, "state")
    path = runstore.write_state(key, b"abc", {"x": np.ones(3)}, tmp_path)
    damage(path)
    with pytest.warns(runstore.StoredRunWarning, match=match):
        assert runstore.load_state(key, tmp_path) is None
    assert runstore.load_state(key, tmp_path, warn=False) is None


def test_a_saved_state_is_written_under_its_lock(tmp_path: Path) -> None:
    """A state is written as a run is: under its lock, so a held lock makes a second writer
    wait (and a writer never swaps in over another one's)."""
    key = runstore.Key({"what": "locked"}, "state")
    held = threading.Event()
    release = threading.Event()

    def holder() -> None:
        with runstore.run_lock(key, tmp_path):
            held.set()
            release.wait(10)

    t = threading.Thread(target=holder)
    t.start()
    try:
        held.wait(10)
        with pytest.raises(files.LockBusyError):
            with runstore.run_lock(key, tmp_path, wait=False):
                pass
        writer = threading.Thread(target=runstore.write_state,
                                  args=(key, b"abc", {"x": np.ones(2)}, tmp_path))  # fmt: skip
        writer.start()
        writer.join(0.5)
        assert writer.is_alive() and runstore.load_state(key, tmp_path) is None  # it waits
    finally:
        release.set()
        t.join()
    writer.join(10)
    assert runstore.load_state(key, tmp_path)[0] == b"abc"
