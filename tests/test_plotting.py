"""The figure writer (``cpbo_lite.plotting.save_figure``): a folder it cannot write in is one
error naming the folder and the variable that chose it."""

from __future__ import annotations

import os

import matplotlib.pyplot as plt
import pytest

from cpbo_lite import plotting
from cpbo_lite.config import FolderError


def test_figures_are_written_as_pdf_and_png(tmp_path, monkeypatch):
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    fig = plt.figure()
    paths = plotting.save_figure(fig, "f", quick=True)
    plt.close(fig)
    assert [p.name for p in paths] == ["f.pdf", "f.png"]
    assert all(p.parent == tmp_path / "figs" / "quick" and p.stat().st_size > 0 for p in paths)


@pytest.mark.parametrize("where", ["figs", "figs/quick"])
def test_a_figures_folder_that_is_a_file_is_one_error_naming_the_variable(where, tmp_path,
                                                                         monkeypatch):  # fmt: skip
    (tmp_path / where).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / where).write_text("a file")
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    fig = plt.figure()
    with pytest.raises(FolderError, match=rf"^{tmp_path / where} \(\$CPBO_FIGURES_DIR\) is a "
                                          r"file, not a folder: name a folder in "
                                          r"\$CPBO_FIGURES_DIR$"):  # fmt: skip
        plotting.save_figure(fig, "f", quick=True)
    plt.close(fig)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write in a read-only folder")
def test_a_read_only_figures_folder_is_one_error_naming_the_variable(tmp_path, monkeypatch):
    (tmp_path / "figs").mkdir(mode=0o555)
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    fig = plt.figure()
    for quick in (False, True):
        with pytest.raises(FolderError, match=r"figs \(\$CPBO_FIGURES_DIR\) is not writable"):
            plotting.save_figure(fig, "f", quick=quick)
    plt.close(fig)
