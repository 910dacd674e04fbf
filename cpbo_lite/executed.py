"""Executed notebooks as a reader sees them: what the pipeline keeps in them, and checks.

The pipeline runs each notebook with papermill and sends the kernel's stderr (progress bars,
warnings) to the terminal of the run; :func:`clean` then drops those stderr outputs from the
executed copy and writes papermill's record of the input and output paths relative to the
repository (so that a reader sees no stderr and no absolute path there). Plumbing cells are
tagged in the notebooks themselves (``remove-cell``: parameters, recording numbers; ``remove-input``:
cells whose printed mode or cache summary matters but whose code does not), the tag names
Jupyter Book and nbconvert's ``TagRemovePreprocessor`` understand.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import nbformat

from . import files
from .config import repo_root

#: Cell tags a rendering hides: the whole cell, or only its code.
HIDE_CELL_TAGS: tuple[str, ...] = ("remove-cell", "injected-parameters")
HIDE_INPUT_TAGS: tuple[str, ...] = ("remove-input",)


def shown_path(path: str | os.PathLike) -> str:
    """``path`` as a reader should see it: relative to the repository when inside it."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(repo_root()))
    except ValueError:
        return str(p)


def clean(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """Drop stderr stream outputs and make papermill's recorded paths relative (in place)."""
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs = [o for o in cell.outputs
                            if not (o.output_type == "stream" and o.name == "stderr")]  # fmt: skip
    pm = nb.metadata.get("papermill", {})
    for key in ("input_path", "output_path"):
        if pm.get(key):
            pm[key] = shown_path(pm[key])
    return nb


def execute(
    src: str | os.PathLike,
    out: str | os.PathLike,
    *,
    parameters: dict[str, Any],
    cwd: str | os.PathLike | None = None,
) -> Path:
    """Execute the notebook ``src`` with papermill into ``out`` as every run of a notebook
    should be executed: the ``python3`` kernel, no progress bar of papermill's, the kernel's
    stderr (progress bars, warnings) sent to this process's stderr as it comes, and the
    executed copy :func:`clean`-ed. ``cwd`` defaults to the notebooks' folder, ``src``'s.
    Papermill writes to a temporary file next to ``out``; the cleaned copy replaces ``out``
    atomically (:func:`cpbo_lite.files.atomic_write_bytes`), so ``out`` is never half written.

    Raises papermill's ``PapermillExecutionError`` when a cell fails (the executed copy, up to
    the failing cell, is moved to ``out`` uncleaned, as papermill wrote it).
    """
    import papermill as pm
    from traitlets.config import Config

    src, out = Path(src), Path(out)
    tmp = out.with_name(files.temp_name(out.name) + out.suffix)  # papermill wants .ipynb
    # the kernel's sockets are local files in a folder of their own (ipc transport), not
    # TCP ports, which the kernel warns about on every start (no encryption)
    try:
        with tempfile.TemporaryDirectory(prefix="cpbo-kernel-") as sockets:
            try:
                pm.execute_notebook(
                    str(src),
                    str(tmp),
                    parameters=parameters,
                    cwd=str(cwd if cwd is not None else src.parent),
                    kernel_name="python3",
                    progress_bar=False,
                    stderr_file=sys.stderr,
                    config=Config({"KernelManager": {"transport": "ipc",
                                                     "ip": f"{sockets}/kernel"}}),
                )
            except pm.PapermillExecutionError:
                os.replace(tmp, out)
                raise
        nb = nbformat.read(tmp, as_version=4)
        nb.metadata.get("papermill", {})["output_path"] = str(out)
        text = nbformat.writes(clean(nb))
        files.atomic_write_bytes(out, (text if text.endswith("\n") else text + "\n").encode())
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    return out
