"""The package's structure: imports that form no cycle, computing modules that load no
plotting, comfort model or Dask, one owner for the environment, and a module map (DEVELOPING.md) that lists
every module."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

from cpbo_lite import config, runstore

PACKAGE = config.repo_root() / "cpbo_lite"
#: Modules that draw figures (and so import matplotlib); every other module computes.
PLOTTING_MODULES: frozenset[str] = frozenset(
    {"cpbo_lite.plotting", "cpbo_lite.diagram", "cpbo_lite.pipeline"}
)


def package_modules() -> list[str]:
    """Every module of the package, by dotted name (``__init__`` as its package)."""
    out = []
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = p.relative_to(PACKAGE.parent).with_suffix("").parts
        out.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return out


def package_imports() -> dict[str, set[str]]:
    """For each module, the package modules it imports, at its top or inside a function:
    the run store's reading of a module's imports (:func:`cpbo_lite.runstore._imported_modules`,
    the one that decides which modules a run key hashes)."""
    mods = package_modules()
    paths = sorted(PACKAGE.rglob("*.py"))  # the same order as package_modules()
    return {name: {m for m in runstore._imported_modules(name, p) if m in mods and m != name}
            for name, p in zip(mods, paths, strict=True)}


def test_no_import_cycles_in_the_package() -> None:
    """A module that needs another's import inside a function to load at all is a cycle in
    disguise: the graph of every import, wherever it is written, has none."""
    graph = package_imports()
    assert graph["cpbo_lite.tuning"] >= {"cpbo_lite.engine", "cpbo_lite.mpc"}  # the graph is read
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycles.append([*path[path.index(n):], n] if n in path else [m, n])
            elif n not in state:
                visit(n, [*path, n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert cycles == [], "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


#: Dask is loaded only when a sweep runs on it (``cpbo_lite.dispatch``).
HEAVY: tuple[str, ...] = ("matplotlib", "pythermalcomfort", "numba", "dask", "distributed")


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
    mods = [m for m in package_modules() if m not in PLOTTING_MODULES]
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


def _environment_reads(path: Path) -> list[tuple[int, str]]:
    """(line, source) of every read of ``os.environ`` / ``os.getenv`` in a file."""
    src = path.read_text(encoding="utf-8")
    lines = src.splitlines()
    hits = []
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Attribute) and node.attr in ("environ", "getenv"):
            hits.append((node.lineno, lines[node.lineno - 1].strip()))
    return hits


def test_every_cpbo_environment_variable_is_read_in_config() -> None:
    offenders = []
    for p in sorted(PACKAGE.rglob("*.py")):
        if p == PACKAGE / "config.py":
            continue
        for line, text in _environment_reads(p):
            if "CPBO" in text or "ENV_" in text:
                offenders.append(f"{p.relative_to(PACKAGE.parent)}:{line}: {text}")
    assert offenders == [], "read CPBO_* variables through cpbo_lite.config:\n" + "\n".join(
        offenders
    )
    # and config reads each variable it names
    reads = " ".join(t for _, t in _environment_reads(PACKAGE / "config.py"))
    assert "os.environ" in reads
    names = [v for k, v in vars(config).items() if k.startswith("ENV_")]
    assert names and all(n.startswith("CPBO_") for n in names)


#: The developer document whose "What is where" lists the package's modules.
MODULE_MAP = "DEVELOPING.md"


def _listed_modules() -> list[str]:
    """The modules the developer document's "What is where" lists, in its order."""
    text = (config.repo_root() / MODULE_MAP).read_text(encoding="utf-8")
    section = text.split("## What is where", 1)[1].split("\n## ", 1)[0]
    rows = [line.split("|")[1].strip() for line in section.splitlines() if line.startswith("| `")]
    return [r.strip("`") for r in rows if r.startswith("`cpbo_lite/") and r.endswith(".py`")]


def test_the_module_map_lists_every_module_exactly() -> None:
    listed = _listed_modules()
    assert len(listed) == len(set(listed)), "a module is listed twice"
    on_disk = {str(p.relative_to(PACKAGE.parent)) for p in PACKAGE.rglob("*.py")
               if p.name != "__init__.py"}  # fmt: skip
    assert set(listed) - on_disk == set(), f"{MODULE_MAP} lists modules that do not exist"
    assert on_disk - set(listed) == set(), f"modules missing from {MODULE_MAP}'s What is where"


def test_every_test_of_the_quick_run_shares_its_worker() -> None:
    """The tests that make or read the quick run are the ones conftest keeps on one xdist
    worker: a new such test file outside that list would race the others for its folders."""
    from conftest import QUICK_RUN_MODULES

    tests_dir = config.repo_root() / "tests"
    uses = {p.stem for p in tests_dir.glob("test_*.py") if p.stem != "test_structure"
            and any(h in p.read_text(encoding="utf-8") for h in (
                "run_quick_notebooks", "finish_quick_run", "quick_notebook_section",
                "quick_run_calibration", "figures_dir(quick=True)", "executed_dir(",
                "site_dir(", "run_notebook("))}  # fmt: skip
    assert uses - QUICK_RUN_MODULES == set(), "add to conftest.QUICK_RUN_MODULES"
    assert QUICK_RUN_MODULES <= {p.stem for p in tests_dir.glob("test_*.py")}
