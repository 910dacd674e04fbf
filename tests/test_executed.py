"""Executed notebooks carry only what a reader should see (cpbo_lite.executed).

Fault injection on a synthetic notebook (stderr, absolute paths, a trailing repr, a
traceback), the source notebooks' plumbing tags, and the quick pipeline's executed copies.
"""

from __future__ import annotations

import nbformat
import pytest
from conftest import run_quick_notebooks
from notebook_checks import problems

from cpbo_lite import executed, pipeline
from cpbo_lite.config import repo_root

ROOT = repo_root()


def _cell(*outputs):
    c = nbformat.v4.new_code_cell("x = 1")
    c.outputs = list(outputs)
    return c


def test_clean_drops_stderr_and_relativises_papermill_paths():
    nb = nbformat.v4.new_notebook()
    nb.cells = [_cell(nbformat.v4.new_output("stream", name="stderr", text="\r 40%|####"),
                      nbformat.v4.new_output("stream", name="stdout", text="kept\n"))]  # fmt: skip
    nb.metadata["papermill"] = {"input_path": str(ROOT / "notebooks" / "00_x.ipynb"),
                                "output_path": str(ROOT / "build" / "00_x.ipynb")}  # fmt: skip
    assert len(problems(nb)) == 3  # the stderr output and the two paths
    executed.clean(nb)
    assert [o.text for o in nb.cells[0].outputs] == ["kept\n"]
    assert nb.metadata["papermill"]["input_path"] == "notebooks/00_x.ipynb"
    assert problems(nb) == []


@pytest.mark.parametrize(
    ("output", "finding"),
    [
        (nbformat.v4.new_output("stream", name="stdout", text=f"saved {ROOT}/data/m.json\n"),
         "absolute path"),
        (nbformat.v4.new_output("stream", name="stdout", text="see /home/someone/x.csv\n"),
         "absolute path"),
        (nbformat.v4.new_output("execute_result", data={"text/plain": "PosixPath('figures/n.json')"},
                                execution_count=1), "trailing repr"),
        (nbformat.v4.new_output("execute_result", data={"text/plain": "<foo.Bar object at 0x7f3a>"},
                                execution_count=1), "trailing repr"),
        (nbformat.v4.new_output("error", ename="ValueError", evalue="bad",
                                traceback=["Traceback (most recent call last)", "ValueError"]),
         "traceback"),
    ],
)  # fmt: skip
def test_problems_are_found(output, finding):
    nb = nbformat.v4.new_notebook()
    nb.cells = [_cell(output)]
    found = problems(nb, "nb")
    assert any(finding in f for f in found), found


def test_units_are_not_paths():
    nb = nbformat.v4.new_notebook()
    out = nbformat.v4.new_output("stream", name="stdout", text="0.09 EUR/kWh, 1.1 K/h, 3 /day\n")
    nb.cells = [_cell(out)]
    assert problems(nb) == []


def test_shown_path():
    assert executed.shown_path(ROOT / "data" / "results") == "data/results"
    assert executed.shown_path("/somewhere/else") == "/somewhere/else"


def test_source_notebooks_tag_their_plumbing_and_have_no_outputs():
    for name in (*pipeline.NOTEBOOKS, pipeline.STUDY_NOTEBOOK):
        nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
        code = [c for c in nb.cells if c.cell_type == "code"]
        assert all(not c.outputs and c.execution_count is None for c in code), name
        params = [c for c in code if "parameters" in c.metadata.get("tags", [])]
        assert len(params) == 1 and "remove-cell" in params[0].metadata["tags"], name
        for c in code:
            tags = c.metadata.get("tags", [])
            if "record_numbers(" in c.source and not c.source.startswith(("import", "from")):
                assert "remove-cell" in tags, (name, c.source[:40])
            if any(k in c.source for k in ("repo_root()", "results_dir()", "save_model(")):
                assert {"remove-cell", "remove-input"} & set(tags), (name, c.source[:40])


@pytest.mark.slow
def test_quick_executed_notebooks_are_clean(weather_file):
    run_quick_notebooks("05")
    for name in pipeline.NOTEBOOKS:
        path = ROOT / "build" / "notebooks-quick" / f"{name}.ipynb"
        nb = nbformat.read(path, as_version=4)
        assert problems(nb, name) == []
        assert nb.metadata["papermill"]["input_path"] == f"notebooks/{name}.ipynb"


def test_an_executed_copy_replaces_the_old_one_atomically(tmp_path, monkeypatch):
    """Papermill writes to a temporary file; only the cleaned copy replaces ``out`` (an old
    copy stays whole until then), and nothing temporary is left, after a failure too (the
    failed copy is moved to ``out``)."""
    import papermill as pm

    out = tmp_path / "01.ipynb"
    out.write_text("old")
    seen = []

    def fake(src, dest, **kw):
        seen.append(out.read_text())  # what a reader sees while the notebook runs
        nb = nbformat.v4.new_notebook()
        nb.cells = [_cell(nbformat.v4.new_output("stream", name="stderr", text="bar"))]
        nbformat.write(nb, dest)
        if kw["parameters"].get("fail"):
            raise pm.PapermillExecutionError(1, 1, "x", "ValueError", "boom", [])

    monkeypatch.setattr(pm, "execute_notebook", fake)
    executed.execute(tmp_path / "src.ipynb", out, parameters={})
    assert seen == ["old"] and nbformat.read(out, as_version=4).cells[0].outputs == []
    with pytest.raises(pm.PapermillExecutionError):
        executed.execute(tmp_path / "src.ipynb", out, parameters={"fail": True})
    assert nbformat.read(out, as_version=4).cells[0].outputs[0]["text"] == "bar"
    assert [p.name for p in tmp_path.iterdir()] == ["01.ipynb"]
