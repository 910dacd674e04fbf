"""The package's structure: one owner for the environment, no matplotlib in the computing
modules, and a README that lists every module."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

from cpbo_lite import config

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


def test_computing_modules_do_not_import_matplotlib() -> None:
    """Each worker process of a sweep imports the tuning loop; matplotlib is not its business
    (and would cost every worker its import). A fresh interpreter imports every computing
    module (if one of them imported matplotlib, it would be in ``sys.modules``)."""
    computing = [m for m in package_modules() if m not in PLOTTING_MODULES]
    assert "cpbo_lite.tuning" in computing and "cpbo_lite.engine" in computing
    code = (
        "import importlib, json, sys\n"
        f"for m in {computing!r}:\n"
        "    importlib.import_module(m)\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib')))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(r.stdout) == []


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


def _readme_modules() -> list[str]:
    """The modules the README's "What is where" lists, in its order."""
    text = (config.repo_root() / "README.md").read_text(encoding="utf-8")
    section = text.split("## What is where", 1)[1].split("\n## ", 1)[0]
    rows = [line.split("|")[1].strip() for line in section.splitlines() if line.startswith("| `")]
    return [r.strip("`") for r in rows if r.startswith("`cpbo_lite/") and r.endswith(".py`")]


def test_readme_lists_every_module_exactly() -> None:
    listed = _readme_modules()
    assert len(listed) == len(set(listed)), "a module is listed twice"
    on_disk = {str(p.relative_to(PACKAGE.parent)) for p in PACKAGE.rglob("*.py")
               if p.name != "__init__.py"}  # fmt: skip
    assert set(listed) - on_disk == set(), "README lists modules that do not exist"
    assert on_disk - set(listed) == set(), "modules missing from README's What is where"
