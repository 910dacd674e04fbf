"""The run store: the keys of closed-loop runs, the hashes they are made of, and their storage.

A run is a pure function of its configuration, the files it reads and the code it executes,
so it is stored under a key that hashes all three: the sha256 of a canonical JSON *payload*
that the configuration declares (``key_payload()``, e.g.
:meth:`cpbo_lite.tuning.RunConfig.key_payload`). The code is that of every package module a
run can execute (:func:`code_sha256` over :func:`run_modules`, derived from the import graph
of :mod:`cpbo_lite.tuning`, so a new or moved module is covered), each taken as its syntax
tree without docstrings (:func:`code_digest`): an edited docstring or comment keeps the runs.

An *entry* of the store, a finished run (:func:`write_run`) or a saved state
(:func:`write_state`: a building's serialised state and exact arrays, e.g. the end of a
warm-up that many runs share), is a folder ``<label>-<key[:16]>`` of the results folder
holding its files, a ``config.json`` sidecar (key, payload) and ``manifest.json``, written
last, with the sha256 and size of every other file (and a table's rows and columns). An entry
is read only once it passes the manifest's checks; one that fails is reported
(:class:`StoredRunWarning`) and recomputed, never used. Entries are written under their lock
(:func:`run_lock`) into a temporary folder that is swapped into place in one atomic step
(:mod:`cpbo_lite.files`); :func:`clean_stale` deletes the temporary folders of killed
writers. What this guarantees a user is in DEVELOPING.md ("Results are cached and resumable").
"""

from __future__ import annotations

import ast
import contextlib
import dataclasses
import functools
import gzip
import hashlib
import io
import json
import math
import os
import shutil
import warnings
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from . import config, files

#: Bump when the loop's logic or the stored columns change: old cache entries then miss.
CACHE_VERSION: int = 2
#: The package whose modules' source enters the keys.
PACKAGE: str = __name__.partition(".")[0]
#: The module whose imports (transitively) make up the code of a run.
RUN_ENTRY_MODULE: str = f"{PACKAGE}.tuning"
_PACKAGE_DIR: Path = Path(__file__).resolve().parent


class Keyed(Protocol):
    """What the store needs of a run's configuration."""

    def key_payload(self) -> dict[str, Any]:
        """The canonical JSON-able description of everything the run's result depends on."""
        ...

    def label(self) -> str:
        """A short human-readable name, used in the run's folder name."""
        ...


@dataclass(frozen=True, eq=False)
class Key:
    """The key of an entry that is not a run (e.g. a saved state): its payload and label.

    Attributes
    ----------
    payload : what the key hashes (:func:`run_key`).
    name : the label, the first part of the entry's folder name.
    """

    payload: dict[str, Any]
    name: str

    def key_payload(self) -> dict[str, Any]:
        """The payload the key hashes."""
        return self.payload

    def label(self) -> str:
        """The entry's label."""
        return self.name


# --------------------------------------------------------------------------------------
# hashes
# --------------------------------------------------------------------------------------
def canonical(value: Any) -> Any:
    """A canonical JSON-able form of (nested) dataclasses, tuples and numpy values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            "__type__": type(value).__name__,
            **{f.name: canonical(getattr(value, f.name)) for f in dataclasses.fields(value)},
        }
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple):
        return [canonical(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"cannot put {type(value).__name__} into a run key")


def module_file(module: str) -> Path | None:
    """Source file of a module of this package (``__init__.py`` for a subpackage), or None
    when ``module`` names no module of it (e.g. a function imported from one)."""
    parts = module.split(".")
    if parts[0] != PACKAGE:
        return None
    base = _PACKAGE_DIR.joinpath(*parts[1:])
    for p in (base / "__init__.py", base.with_suffix(".py")):
        if p.is_file():
            return p
    return None


def _imported_modules(module: str, path: Path) -> list[str]:
    """Package modules that ``module`` (source at ``path``) imports anywhere in its code,
    including imports inside functions, and the packages they live in."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    here = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            # ``from .pkg import name``: ``name`` may itself be a module of ``pkg``
            found += [target, *(f"{target}.{a.name}" for a in node.names)]
    return [m for m in found if m == PACKAGE or m.startswith(PACKAGE + ".")]


@functools.cache
def run_modules(entry: str = RUN_ENTRY_MODULE) -> tuple[str, ...]:
    """Every package module that ``entry`` imports, directly or not (``entry`` included),
    sorted: the code a run can execute. Derived from the source's import statements."""
    seen: set[str] = set()
    todo = [entry]
    while todo:
        mod = todo.pop()
        path = module_file(mod)
        if mod in seen or path is None:
            continue
        seen.add(mod)
        todo += _imported_modules(mod, path)
        parent = mod.rpartition(".")[0]
        if parent:
            todo.append(parent)  # importing a module runs its package's __init__ first
    if entry not in seen:
        raise ValueError(f"{entry!r} is not a module of the {PACKAGE} package")
    return tuple(sorted(seen))


def _without_docstrings(tree: ast.AST) -> ast.AST:
    """``tree`` with every statement that is a bare string dropped (docstrings of modules,
    classes and functions, and the strings documenting attributes): they compute nothing."""
    for node in ast.walk(tree):
        for name in ("body", "orelse", "finalbody"):
            body = getattr(node, name, None)
            if isinstance(body, list):
                body[:] = [s for s in body if not (isinstance(s, ast.Expr)
                           and isinstance(s.value, ast.Constant)
                           and isinstance(s.value.value, str))]  # fmt: skip
    return tree


_CODE_MEMO: dict[str, str] = {}


def code_digest(path: str | Path) -> str:
    """sha256 of the code of the Python source file ``path``: the dump of its syntax tree
    (:func:`ast.dump`, without line numbers) with the docstrings dropped, so that an edited
    docstring, comment or layout gives the same digest and any change to what the code
    computes gives another. Memoised on the file's sha256. (A new Python version may dump a
    tree differently: then the runs are computed again once.)"""
    sha = files.file_sha256(path)
    if sha not in _CODE_MEMO:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"), filename=str(path))
        dump = ast.dump(_without_docstrings(tree))
        _CODE_MEMO[sha] = hashlib.sha256(dump.encode()).hexdigest()
    return _CODE_MEMO[sha]


def code_sha256(modules: Sequence[str] | None = None) -> str:
    """sha256 over the code (:func:`code_digest`) of ``modules`` (default
    :func:`run_modules`), in order."""
    h = hashlib.sha256()
    for m in run_modules() if modules is None else modules:
        path = module_file(m)
        if path is None:
            raise ValueError(f"{m!r} is not a module of the {PACKAGE} package")
        h.update(m.encode())
        h.update(code_digest(path).encode())
    return h.hexdigest()


def run_key(cfg: Keyed) -> str:
    """Hex key of a run: sha256 of its canonical JSON payload (``cfg.key_payload()``)."""
    blob = json.dumps(cfg.key_payload(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


# --------------------------------------------------------------------------------------
# storage
# --------------------------------------------------------------------------------------
def results_dir(cache_dir: str | Path | None = None) -> Path:
    """The results folder: ``cache_dir`` if given, else :func:`cpbo_lite.config.results_dir`."""
    return Path(cache_dir) if cache_dir is not None else config.results_dir()


def run_path(cfg: Keyed, cache_dir: str | Path | None = None) -> Path:
    """Folder of a run (or saved state) in the store: ``<label>-<key[:16]>``."""
    return results_dir(cache_dir) / f"{cfg.label()}-{run_key(cfg)[:16]}"


@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run.

    Attributes
    ----------
    config : its configuration (e.g. a :class:`cpbo_lite.tuning.RunConfig`).
    key : its key (:func:`run_key`).
    days : one row per day (``day``, ``z_c``, ``theta1``, ``theta2``, ``cost_eur``,
        ``discomfort``, ``ppd_mean_pct``, ``adaptive``, ``t_ave_c``, ``t_env_c``, ``J``,
        ``q``, MPC solve statistics, ...), plus ``method``, ``occupant``, ``seed``.
    mapping : theta*(z) of the final learned model on a context grid (tuned runs; empty for
        the baseline): ``z``, ``theta1``, ``theta2``.
    steps : one row per 900 s step, in the step-table convention of
        :mod:`cpbo_lite.engine` (``time_s`` the start of the step, temperatures in degC,
        ``*_next_*`` sampled at its end); a compact trajectory for diagnostics.
    meta : wall time, versions, label.
    """

    config: Keyed
    key: str
    days: pd.DataFrame
    mapping: pd.DataFrame
    steps: pd.DataFrame
    meta: dict[str, Any]


class StoredRunWarning(UserWarning):
    """A stored run (or saved state) failed its verification: it is recomputed, never used."""


#: The data files of a stored run, in the order they are written; the manifest comes last.
RUN_FILES: tuple[str, ...] = ("days.csv", "mapping.csv", "steps.csv.gz", "config.json")
#: The tables among :data:`RUN_FILES` (their row counts and columns enter the manifest).
_TABLES: dict[str, str] = {"days.csv": "days", "mapping.csv": "mapping", "steps.csv.gz": "steps"}
#: The data files of a saved state (:func:`write_state`); the manifest comes last.
STATE_FILES: tuple[str, ...] = ("state.bin", "arrays.npz", "config.json")
MANIFEST: str = "manifest.json"
MANIFEST_FORMAT: int = 1
#: Folder of the results folder that holds one lock file per run (or saved state).
LOCK_DIR: str = ".locks"


class _Invalid(Exception):
    """A stored entry failed its verification (the message says what failed)."""


def _lock_path(path: Path) -> Path:
    d = path.parent / LOCK_DIR
    d.mkdir(parents=True, exist_ok=True)
    return d / f"{path.name}.lock"


def run_lock(
    cfg: Keyed, cache_dir: str | Path | None = None, *, wait: bool = True
) -> contextlib.AbstractContextManager[Path]:
    """The lock of a run, or of a saved state when ``cfg`` is a state's key (a
    :func:`cpbo_lite.files.lock` file in the results folder's ``.locks/``), which whoever
    computes or writes it holds. With ``wait=False`` a lock held elsewhere raises
    :class:`cpbo_lite.files.LockBusyError`."""
    return files.lock(_lock_path(run_path(cfg, cache_dir)), wait=wait)


def _csv_bytes(df: pd.DataFrame, *, gz: bool = False, **kwargs: Any) -> bytes:
    text = df.to_csv(index=False, lineterminator="\n", **kwargs).encode()
    return gzip.compress(text, mtime=0) if gz else text  # the same table, the same bytes


def _json_bytes(value: Any) -> bytes:
    return (json.dumps(value, indent=2, sort_keys=True) + "\n").encode()


def _remove_temps(path: Path) -> list[Path]:
    """Delete the temporary folders of the entry at ``path`` (call with its lock held: then
    no live writer has one)."""
    gone = []
    for p in path.parent.iterdir():
        if files.temp_owner(p.name) == path.name and p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
            gone.append(p)
    return gone


def write_run(res: RunResult, cache_dir: str | Path | None = None) -> Path:
    """Store a finished run (:func:`_write_entry`); returns its folder.

    Raises
    ------
    ValueError when the run's result depended on the wall clock (``meta["timing_dependent"]``:
    a solver stopped by its time limit), which a store keyed by configuration must not hold.
    """
    if res.meta.get("timing_dependent"):
        raise ValueError(
            f"run {res.config.label()}: its result depended on the wall clock (an MPC solve "
            "stopped at its time limit), so it is not stored"
        )
    blobs = {
        "days.csv": _csv_bytes(res.days),
        "mapping.csv": _csv_bytes(res.mapping),
        "steps.csv.gz": _csv_bytes(res.steps, gz=True, float_format="%.6g"),
    }
    extra = {"config": canonical(res.config), "meta": canonical(res.meta)}
    tables = {name: getattr(res, attr) for name, attr in _TABLES.items()}
    return _write_entry(res.config, res.key, blobs, extra, tables, cache_dir)


def _write_entry(
    cfg: Keyed,
    key: str,
    blobs: dict[str, bytes],
    sidecar: dict[str, Any],
    tables: dict[str, pd.DataFrame],
    cache_dir: str | Path | None,
) -> Path:
    """Store the files ``blobs`` (name -> bytes, in the order written) and the sidecar
    ``config.json`` (key, label, payload and ``sidecar``) as the entry of ``cfg`` under
    ``key``, with their manifest written last; returns the entry's folder.

    Under the entry's lock (:func:`run_lock`) the files go to a temporary folder next to it,
    each flushed to disk, and the folder is swapped into place in one atomic step
    (:func:`cpbo_lite.files.replace_dir`): a writer killed at any point leaves the stored
    entry as it was. ``tables`` gives, for the files that hold one, the table (its rows and
    columns enter the manifest).
    """
    path = run_path(cfg, cache_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    head = {"key": key, "label": cfg.label(), "payload": cfg.key_payload()}
    blobs = {**blobs, "config.json": _json_bytes({**head, **sidecar})}
    listed: dict[str, Any] = {}
    for name, blob in blobs.items():
        listed[name] = {"sha256": hashlib.sha256(blob).hexdigest(), "bytes": len(blob)}
        if name in tables:
            listed[name].update(rows=len(tables[name]),
                                columns=[str(c) for c in tables[name].columns])  # fmt: skip
    manifest = {"format": MANIFEST_FORMAT, "key": key, "label": cfg.label(), "files": listed}
    with files.lock(_lock_path(path)):
        _remove_temps(path)  # left by a killed writer of this entry
        tmp = path.with_name(files.temp_name(path.name))
        os.mkdir(tmp)
        try:
            for name, blob in blobs.items():
                files.write_synced(tmp / name, blob)
            files.write_synced(tmp / MANIFEST, _json_bytes(manifest))
            files.replace_dir(tmp, path)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return path


def clean_stale(cache_dir: str | Path | None = None) -> list[Path]:
    """Delete the temporary folders that killed writers (of runs or saved states) left in the
    results folder.

    A temporary folder is stale when no process holds its entry's lock (a live writer holds
    it while it writes); those of live writers are kept. Returns the deleted folders.
    """
    root = results_dir(cache_dir)
    if not root.is_dir():
        return []
    gone: list[Path] = []
    owners = {owner for p in root.iterdir()
              if (owner := files.temp_owner(p.name)) is not None and p.is_dir()}  # fmt: skip
    for owner in sorted(owners):
        try:
            with files.lock(_lock_path(root / owner), wait=False):
                gone += _remove_temps(root / owner)
        except files.LockBusyError:
            continue  # a live writer
    return gone


def _read_entry(
    path: Path, key: str, names: Sequence[str]
) -> tuple[dict[str, bytes], dict[str, Any]] | None:
    """The verified bytes of a stored entry's files ``names`` (a run's :data:`RUN_FILES`, a
    state's :data:`STATE_FILES`) and its manifest; None when the entry is not stored;
    :class:`_Invalid` when it fails verification.

    The files are read through one handle of the entry's folder, so a concurrent swap of the
    folder (:func:`_write_entry`) cannot mix the files of two versions; a folder swapped for a
    new version while it was read is read again (up to five times).
    """
    for _ in range(5):
        try:
            dfd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
        except FileNotFoundError:
            return None
        except NotADirectoryError:
            raise _Invalid("it is not a folder") from None
        try:
            return _verified(dfd, key, names)
        except _Invalid:
            # a writer may have swapped in a new version and deleted this one meanwhile
            opened = os.fstat(dfd)
            try:
                now = os.stat(path)
            except FileNotFoundError:
                continue
            if (now.st_dev, now.st_ino) == (opened.st_dev, opened.st_ino):
                raise
        finally:
            os.close(dfd)
    raise _Invalid("it was replaced again and again while being read")


def _verified(
    dfd: int, key: str, names: Sequence[str]
) -> tuple[dict[str, bytes], dict[str, Any]]:
    """The verified files ``names`` of the entry's folder open as ``dfd`` and its manifest
    (see :func:`_read_entry`)."""

    def read(name: str) -> bytes:
        try:
            fd = os.open(name, os.O_RDONLY, dir_fd=dfd)
        except FileNotFoundError:
            raise _Invalid(f"{name} is missing") from None
        with os.fdopen(fd, "rb") as f:
            return f.read()

    try:
        manifest = json.loads(read(MANIFEST))
    except _Invalid:
        raise _Invalid(f"{MANIFEST} is missing (an unfinished or older entry)") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise _Invalid(f"{MANIFEST} is not valid JSON ({e})") from None
    if not isinstance(manifest, dict):
        raise _Invalid(f"{MANIFEST} is not a JSON object")
    entries = manifest.get("files")
    if (
        manifest.get("format") != MANIFEST_FORMAT
        or not isinstance(entries, dict)
        or set(entries) != set(names)
        or not all(isinstance(e, dict) and {"sha256", "bytes"} <= set(e)
                   for e in entries.values())
    ):  # fmt: skip
        raise _Invalid(f"{MANIFEST} is not a manifest of format {MANIFEST_FORMAT} "
                       f"listing {list(names)}")  # fmt: skip
    if manifest.get("key") != key:
        raise _Invalid(f"{MANIFEST} holds another entry's key")
    blobs: dict[str, bytes] = {}
    for name in names:
        blob, entry = read(name), entries[name]
        if len(blob) != entry["bytes"]:
            raise _Invalid(f"{name} has {len(blob)} bytes, its manifest says "
                           f"{entry['bytes']} (truncated or changed)")  # fmt: skip
        if hashlib.sha256(blob).hexdigest() != entry["sha256"]:
            raise _Invalid(f"{name} differs from its sha256 in {MANIFEST} (changed)")
        blobs[name] = blob
    try:
        sidecar = json.loads(blobs["config.json"])
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise _Invalid(f"config.json is not valid JSON ({e})") from None
    if not isinstance(sidecar, dict) or sidecar.get("key") != key:
        raise _Invalid("config.json holds another entry's key")
    return blobs, manifest


def _load(
    cfg: Keyed,
    cache_dir: str | Path | None,
    names: Sequence[str],
    parse: Callable[[dict[str, bytes], dict[str, Any]], Any],
    what: str,
    warn: bool,
) -> Any:
    """``parse`` of the verified files ``names`` and manifest of ``cfg``'s entry, or None when
    it is not stored or fails verification: the manifest names the entry's key and every file
    has the size and sha256 it records (:func:`_read_entry`), and ``parse`` accepts them. One
    that fails is reported (a :class:`StoredRunWarning` naming the ``what``, the entry and
    what failed, when ``warn``) and never used."""
    path = run_path(cfg, cache_dir)
    try:
        found = _read_entry(path, run_key(cfg), names)
        return None if found is None else parse(*found)
    except _Invalid as e:
        if warn:
            warnings.warn(f"stored {what} {cfg.label()} ({path}) failed verification: {e}; it "
                          "is recomputed, not used", StoredRunWarning, stacklevel=3)  # fmt: skip
        return None


def is_cached(cfg: Keyed, cache_dir: str | Path | None = None, *, warn: bool = True) -> bool:
    """Whether the finished run of ``cfg`` is in the store and passes the manifest's checks
    (:func:`_load`; one that fails counts as not cached)."""
    return _load(cfg, cache_dir, RUN_FILES, lambda *_: True, "run", warn) is not None


def load_run(
    cfg: Keyed, cache_dir: str | Path | None = None, *, warn: bool = True
) -> RunResult | None:
    """The stored result of ``cfg``, or None when it has not been computed or fails
    verification (:func:`_load`; its tables must also have the rows and columns the manifest
    records), so that the caller recomputes it."""

    def parse(blobs: dict[str, bytes], manifest: dict[str, Any]) -> RunResult:
        tables: dict[str, pd.DataFrame] = {}
        for name, attr in _TABLES.items():
            entry = manifest["files"][name]
            try:
                df = pd.read_csv(io.BytesIO(blobs[name]),
                                 compression="gzip" if name.endswith(".gz") else None)  # fmt: skip
            except pd.errors.EmptyDataError:
                df = pd.DataFrame(columns=entry.get("columns", []))
            except (ValueError, OSError, EOFError) as e:
                raise _Invalid(f"{name} cannot be read ({e})") from None
            rows, columns = entry.get("rows"), entry.get("columns")
            if len(df) != rows or [str(c) for c in df.columns] != columns:
                raise _Invalid(f"{name} has {len(df)} rows and columns {list(df.columns)}, its "
                               f"manifest says {rows} and {columns}")  # fmt: skip
            tables[attr] = df
        meta = json.loads(blobs["config.json"]).get("meta", {})
        return RunResult(config=cfg, key=manifest["key"], meta=meta, **tables)

    return _load(cfg, cache_dir, RUN_FILES, parse, "run", warn)


# --------------------------------------------------------------------------------------
# saved states
# --------------------------------------------------------------------------------------
def write_state(
    cfg: Keyed, state: bytes, arrays: dict[str, np.ndarray], cache_dir: str | Path | None = None
) -> Path:
    """Store a saved state under ``cfg``'s key (e.g. a :class:`Key`): ``state.bin`` (the
    bytes) and ``arrays.npz`` (exact arrays, without time stamps: the same arrays, the same
    bytes), as a run is stored (:func:`_write_entry`). Returns its folder."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            with z.open(info, "w") as f:
                np.lib.format.write_array(f, np.asarray(value), allow_pickle=False)
    blobs = {"state.bin": bytes(state), "arrays.npz": buf.getvalue()}
    return _write_entry(cfg, run_key(cfg), blobs, {}, {}, cache_dir)


def load_state(
    cfg: Keyed, cache_dir: str | Path | None = None, *, warn: bool = True
) -> tuple[bytes, dict[str, np.ndarray]] | None:
    """The saved state of ``cfg`` (bytes, arrays), or None when there is none under its key
    or it fails verification (:func:`_load`; the arrays must also load without pickles), so
    that the caller recomputes it."""

    def parse(blobs: dict[str, bytes], _: dict[str, Any]) -> tuple[bytes, dict[str, np.ndarray]]:
        try:
            with np.load(io.BytesIO(blobs["arrays.npz"]), allow_pickle=False) as npz:
                return blobs["state.bin"], {k: npz[k] for k in npz.files}
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
            raise _Invalid(f"arrays.npz cannot be read ({e})") from None

    return _load(cfg, cache_dir, STATE_FILES, parse, "state", warn)
