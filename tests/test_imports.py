"""Importing the computing modules pays for no plotting, no comfort model and no Dask.

Every worker of a sweep and every notebook kernel imports :mod:`cpbo_lite.tuning`; matplotlib
and pythermalcomfort (which compiles its models with numba when imported) are loaded only by
the modules that draw and by the first PPD.
"""

from __future__ import annotations

import json
import subprocess
import sys

from cpbo_lite import config

#: The modules that draw (they import matplotlib on purpose).
DRAWING: frozenset[str] = frozenset({"cpbo_lite.plotting", "cpbo_lite.diagram",
                                     "cpbo_lite.pipeline"})  # fmt: skip
#: Dask is loaded only when a sweep runs on it (``cpbo_lite.dispatch``).
HEAVY: tuple[str, ...] = ("matplotlib", "pythermalcomfort", "numba", "dask", "distributed")


def computing_modules() -> list[str]:
    """Every module of the package except those that draw (found on disk, so that a new
    module is covered without editing this list)."""
    pkg = config.repo_root() / "cpbo_lite"
    mods = []
    for path in sorted(pkg.rglob("*.py")):
        parts = path.relative_to(pkg.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(parts)
        if name not in DRAWING:
            mods.append(name)
    return mods


_PROBE = """
import importlib, json, sys
for m in {modules!r}:
    importlib.import_module(m)
loaded = sorted({{m.split(".")[0] for m in sys.modules}} & set({heavy!r}))
from cpbo_lite.occupants import ppd_percent
ppd = float(ppd_percent(22.0))
after = sorted({{m.split(".")[0] for m in sys.modules}} & set({heavy!r}))
print(json.dumps({{"loaded": loaded, "ppd": ppd, "after_ppd": after}}))
"""


def test_computing_modules_do_not_import_plotting_or_the_comfort_model() -> None:
    mods = computing_modules()
    assert {"cpbo_lite.tuning", "cpbo_lite.engine", "cpbo_lite.pbo.tuner"} <= set(mods)
    out = subprocess.run(
        [sys.executable, "-c", _PROBE.format(modules=mods, heavy=HEAVY)],
        capture_output=True, text=True, check=True, cwd=config.repo_root(),
    )  # fmt: skip
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["loaded"] == [], f"importing {mods} loaded {res['loaded']}"
    # the first PPD loads the comfort model, and it works
    assert "pythermalcomfort" in res["after_ppd"]
    assert 5.0 <= res["ppd"] < 10.0
