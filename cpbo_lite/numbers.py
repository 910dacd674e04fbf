"""The numbers every notebook records, in ``figures/numbers.json``, for tests to read.

Each notebook writes one section (e.g. ``system_identification``); sections of other
notebooks are kept. Quick runs write ``figures/quick/numbers.json``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from .config import DEFAULT_PROTOCOL, check_protocol, figures_dir


def section_name(base: str, protocol: str) -> str:
    """The section a protocol's numbers go to: ``base`` for the default protocol
    (:data:`cpbo_lite.config.DEFAULT_PROTOCOL`), ``base_<protocol>`` for another (e.g.
    ``energy_occupant_everyday``)."""
    check_protocol(protocol)
    return base if protocol == DEFAULT_PROTOCOL else f"{base}_{protocol}"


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


def read_numbers(quick: bool = False) -> dict[str, Any]:
    """All recorded sections ({} when the file does not exist yet)."""
    p = numbers_path(quick)
    if not p.exists():
        return {}
    return json.loads(p.read_text())


def record_numbers(section: str, values: dict[str, Any], *, quick: bool = False) -> Path:
    """Replace ``section`` of the numbers file with ``values`` (atomic write).

    Parameters
    ----------
    section : e.g. ``"system_identification"``.
    values : flat or nested dict of JSON-able values (numpy values are converted).
    quick : write the quick-run file instead of the full-run one.
    """
    data = read_numbers(quick)
    data[section] = _clean(values)
    p = numbers_path(quick)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, suffix=".json.tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=2, sort_keys=True)
        f.write("\n")
    os.replace(tmp, p)
    return p
