"""The numbers every notebook records, in ``figures/numbers.json``, for tests to read.

Each notebook writes one section (e.g. ``system_identification``); sections of other
notebooks are kept. Quick runs write ``figures/quick/numbers.json``. A section that ran on a
building also records the hashes of what produced it (:func:`provenance`), and every
section the commit of the code that recorded it (``git_commit``, :func:`source_commit`).
"""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import config, files
from .config import DEFAULT_PROTOCOL, check_protocol, figures_dir, resolve


def section_name(base: str, protocol: str) -> str:
    """The section a protocol's numbers go to: ``base`` for the default protocol
    (:data:`cpbo_lite.config.DEFAULT_PROTOCOL`), ``base_<protocol>`` for another (e.g.
    ``energy_occupant_everyday``)."""
    check_protocol(protocol)
    return base if protocol == DEFAULT_PROTOCOL else f"{base}_{protocol}"


def source_commit(root: Path | None = None) -> str:
    """The git commit of the code in ``root`` (default: the repository), with ``+dirty`` when
    a tracked file outside ``figures/`` and ``data/`` (a run's own products) is modified;
    ``"unknown"`` outside a git checkout."""
    root = root or config.repo_root()
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True,
                                  check=True).stdout.strip()  # fmt: skip

        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!figures",
                    ":!data")  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


#: The lock file of the numbers files' read-modify-write, next to them (not committed).
LOCK_FILE: str = ".numbers.lock"


def numbers_path(quick: bool = False) -> Path:
    """Path of the numbers file for a full (``quick=False``) or quick run."""
    return figures_dir(quick) / "numbers.json"


def _clean(value: Any) -> Any:
    """Make numpy scalars and arrays JSON-friendly; NaN becomes None."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _read(p: Path) -> dict[str, Any]:
    if not p.exists():
        return {}
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as e:  # e.g. a folder, or not readable
        raise ValueError(
            f"{p} (in {config.named_by(config.ENV_FIGURES_DIR)}) cannot be read as the numbers "
            f"file ({e.strerror or e}): remove or fix it, or name another folder in "
            f"${config.ENV_FIGURES_DIR}"
        ) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(
            f"{p} is not valid JSON ({e}); restore it (git checkout) or delete it and rerun"
        ) from None
    if not isinstance(data, dict):
        raise ValueError(f"{p} must hold a JSON object of sections, got {type(data).__name__}")
    return data


def read_numbers(quick: bool = False) -> dict[str, Any]:
    """All recorded sections ({} when the file does not exist yet); a file that is not a
    JSON object raises a ValueError naming it."""
    return _read(numbers_path(quick))


def provenance(
    fmu: Mapping[str, Any] | None, arx_model: str | Path | None = None
) -> dict[str, str | None]:
    """The hashes of what produced a section, read from the artifacts it used: the FMU's
    sha256 (of ``fmu``, its :func:`cpbo_lite.building.building_record`), the sha256 of the
    weather and occupancy files that FMU was built from (what our emulator records in itself;
    None for another FMU, whose inputs are its own, and for a stand-in) and the sha256 of the
    ARX model file ``arx_model`` (None when the section used none)."""
    fmu = fmu or {}
    built = fmu.get("built_from") or {}
    return {
        "fmu_sha256": fmu.get("sha256"),
        "weather_sha256": (built.get("weather") or {}).get("sha256"),
        "occupancy_sha256": (built.get("occupancy") or {}).get("sha256"),
        "arx_model_sha256": None if arx_model is None else files.file_sha256(resolve(arx_model)),
    }


def record_numbers(
    section: str, values: dict[str, Any], *, quick: bool = False,
    arx_model: str | Path | None = None,
) -> Path:  # fmt: skip
    """Replace ``section`` of the numbers file with ``values``, keeping the other sections.

    Safe with several writers at once (notebooks, the pipeline): the read-modify-write holds
    a lock on the numbers file's folder, and the file is replaced atomically, readable by
    all (mode 0644).

    Parameters
    ----------
    section : e.g. ``"system_identification"``.
    values : flat or nested dict of JSON-able values (numpy values are converted); with an
        ``fmu`` record (the building the section ran on) the section also gets its
        ``provenance`` (:func:`provenance`). Every section gets ``git_commit``
        (:func:`source_commit`).
    quick : write the quick-run file instead of the full-run one.
    arx_model : the ARX model file the section's runs used (or, for notebook 01, wrote).
    """
    figures_dir(quick, create=True)  # a FolderError naming the variable when unusable
    p = numbers_path(quick)
    cleaned = _clean(values)
    if isinstance(values.get("fmu"), Mapping) or arx_model is not None:
        cleaned["provenance"] = provenance(values.get("fmu"), arx_model)
    cleaned.setdefault("git_commit", source_commit())
    with files.lock(p.parent / LOCK_FILE):
        data = _read(p)
        data[section] = cleaned
        text = json.dumps(data, indent=2, sort_keys=True) + "\n"
        files.atomic_write_bytes(p, text.encode())
    return p


def record_in_section(section: str, key: str, value: Any, *, quick: bool = False) -> Path:
    """Set ``key`` of ``section`` (made when missing) to ``value``, keeping everything else
    of the numbers file as it is (e.g. the pipeline's timeline in its ``run`` section, known
    only once the site is built); under the same lock as :func:`record_numbers`."""
    figures_dir(quick, create=True)
    p = numbers_path(quick)
    with files.lock(p.parent / LOCK_FILE):
        data = _read(p)
        sec = data.setdefault(section, {})
        if not isinstance(sec, dict):
            raise ValueError(f"{p}: section {section!r} is not a JSON object")
        sec[key] = _clean(value)
        text = json.dumps(data, indent=2, sort_keys=True) + "\n"
        files.atomic_write_bytes(p, text.encode())
    return p
