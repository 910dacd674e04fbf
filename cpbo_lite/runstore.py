"""The run store: keys of closed-loop runs, the hashes they are made of, and their storage.

A run is a pure function of its configuration, the files it reads and the code it executes,
so it is stored under a key that hashes all three: the sha256 of a canonical JSON *payload*
that the configuration itself declares (``key_payload()``, e.g.
:meth:`cpbo_lite.tuning.RunConfig.key_payload`): the settings the run depends on, the sha256
of its input files (:func:`file_sha256`) and the sha256 of the source of every package module
a run can execute (:func:`code_sha256` over :func:`run_modules`). That module list is derived
from the import graph of :mod:`cpbo_lite.tuning`, not kept by hand, so a new or moved module
still invalidates the runs that used the old code.

A finished run is a folder ``<label>-<key[:16]>`` in the results folder
(:func:`cpbo_lite.config.results_dir`, default ``data/results/``) holding ``days.csv``,
``mapping.csv``, ``steps.csv.gz`` and a ``config.json`` sidecar with the full key, the
configuration, the payload and the run's metadata. It is written atomically (to a temporary
folder, then renamed), so an interrupted run leaves nothing behind.

A *saved state* (:func:`write_state`, :func:`load_state`) is stored the same way, under a key
of its own payload: a building's serialised state and the exact arrays that go with it (e.g.
the end of a warm-up that many runs share), checked against their sha256 when read.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from . import config
from .inputs import sha256_of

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


_HASH_CACHE: dict[tuple[str, float, int], str] = {}


def file_sha256(path: str | Path) -> str:
    """sha256 of a file (memoised on path, mtime and size)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p} does not exist")
    st = p.stat()
    memo = (str(p.resolve()), st.st_mtime, st.st_size)
    if memo not in _HASH_CACHE:
        _HASH_CACHE[memo] = sha256_of(p)
    return _HASH_CACHE[memo]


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


def code_sha256(modules: Sequence[str] | None = None) -> str:
    """sha256 over the source files of ``modules`` (default :func:`run_modules`), in order."""
    h = hashlib.sha256()
    for m in run_modules() if modules is None else modules:
        path = module_file(m)
        if path is None:
            raise ValueError(f"{m!r} is not a module of the {PACKAGE} package")
        h.update(m.encode())
        h.update(file_sha256(path).encode())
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
    """Folder of a run in the store: ``<label>-<key[:16]>``."""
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


def write_run(res: RunResult, cache_dir: str | Path | None = None) -> Path:
    """Write a run atomically (to a temporary folder, then renamed into place); its folder."""

    def write(tmp: Path) -> None:
        res.days.to_csv(tmp / "days.csv", index=False)
        res.mapping.to_csv(tmp / "mapping.csv", index=False)
        res.steps.to_csv(tmp / "steps.csv.gz", index=False, float_format="%.6g")
        sidecar = {
            "key": res.key,
            "config": canonical(res.config),
            "payload": res.config.key_payload(),
            "meta": canonical(res.meta),
        }
        (tmp / "config.json").write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n")

    return _write_folder(run_path(res.config, cache_dir), write)


def _write_folder(path: Path, write: Callable[[Path], None]) -> Path:
    """Create the folder ``path`` atomically: ``write(tmp)`` fills a temporary folder next to
    it, which is then renamed into place (replacing an older one)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    try:
        write(tmp)
        if path.exists():
            shutil.rmtree(path, ignore_errors=True)
        try:
            os.replace(tmp, path)
        except OSError:
            if not (path / "config.json").is_file():
                raise
            shutil.rmtree(tmp, ignore_errors=True)  # another process wrote it meanwhile
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path


def write_state(
    cfg: Keyed, state: bytes, arrays: dict[str, np.ndarray], cache_dir: str | Path | None = None
) -> Path:
    """Store a saved state under ``cfg``'s key: ``state.bin`` (the bytes), ``arrays.npz``
    (exact float arrays) and ``config.json`` (key, payload, both files' sha256)."""

    def write(tmp: Path) -> None:
        (tmp / "state.bin").write_bytes(state)
        np.savez(tmp / "arrays.npz", **{k: np.asarray(v) for k, v in arrays.items()})
        sidecar = {
            "key": run_key(cfg),
            "payload": cfg.key_payload(),
            "sha256": {f: sha256_of(tmp / f) for f in ("state.bin", "arrays.npz")},
        }
        (tmp / "config.json").write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n")

    return _write_folder(run_path(cfg, cache_dir), write)


def load_state(
    cfg: Keyed, cache_dir: str | Path | None = None
) -> tuple[bytes, dict[str, np.ndarray]] | None:
    """The saved state of ``cfg`` (bytes, arrays), or None when there is none under its key
    or its files do not match the sha256 recorded with them (then it is recomputed)."""
    path = run_path(cfg, cache_dir)
    try:
        sidecar = json.loads((path / "config.json").read_text())
        if sidecar.get("key") != run_key(cfg):
            return None
        sums = sidecar["sha256"]
        if any(sha256_of(path / f) != sums[f] for f in ("state.bin", "arrays.npz")):
            return None
        with np.load(path / "arrays.npz", allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        return (path / "state.bin").read_bytes(), arrays
    except (OSError, ValueError, KeyError, TypeError):
        return None


def is_cached(cfg: Keyed, cache_dir: str | Path | None = None) -> bool:
    """Whether the finished run of ``cfg`` is in the store (its sidecar names its key)."""
    side = run_path(cfg, cache_dir) / "config.json"
    return side.is_file() and json.loads(side.read_text()).get("key") == run_key(cfg)


def load_run(cfg: Keyed, cache_dir: str | Path | None = None) -> RunResult | None:
    """The stored result of ``cfg``, or None when it has not been computed."""
    path = run_path(cfg, cache_dir)
    side = path / "config.json"
    if not side.is_file():
        return None
    sidecar = json.loads(side.read_text())
    key = run_key(cfg)
    if sidecar.get("key") != key:  # a truncated-key collision: treat as missing
        return None
    try:
        mapping = pd.read_csv(path / "mapping.csv")
    except pd.errors.EmptyDataError:
        mapping = pd.DataFrame(columns=["z", "theta1", "theta2"])
    return RunResult(
        config=cfg,
        key=key,
        days=pd.read_csv(path / "days.csv"),
        mapping=mapping,
        steps=pd.read_csv(path / "steps.csv.gz"),
        meta=sidecar.get("meta", {}),
    )
