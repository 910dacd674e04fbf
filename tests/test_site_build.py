"""The site builder (cpbo_lite.site) on small synthetic runs: hidden plumbing, navigation,
figures, nothing loaded from the network, and clear errors for a missing or broken run.
(The real quick run's site is opened in Chromium by tests/test_site.py.)"""

from __future__ import annotations

import json
import re

import matplotlib.pyplot as plt
import nbformat
import pytest

from cpbo_lite import config, site


@pytest.fixture
def fake_run(tmp_path, monkeypatch):
    """A quick run with two executed notebooks and one figure, in tmp_path."""
    ex, out, figs = tmp_path / "executed", tmp_path / "site", tmp_path / "figures"
    ex.mkdir()
    monkeypatch.setattr(config, "executed_dir", lambda quick: ex)
    monkeypatch.setattr(config, "site_dir", lambda quick: out)
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(figs))
    mathjax = tmp_path / "tex-svg-full.js"
    mathjax.write_text("/* stand-in */")
    monkeypatch.setattr(site, "mathjax_script", lambda: mathjax)
    (figs / "quick").mkdir(parents=True)
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    fig.savefig(figs / "quick" / "fig2_system_id.png")
    plt.close(fig)
    (figs / "quick" / "REPRODUCTION.md").write_text(
        "# Reproduction report\n\n| a | b |\n|---|---|\n| 1 | 2 |\n"
    )
    for name in ("00_contextual_pbo", "01_system_identification"):
        nb = nbformat.v4.new_notebook()
        hidden = nbformat.v4.new_code_cell("SECRET_PLUMBING = 1")
        hidden.metadata["tags"] = ["remove-cell"]
        half = nbformat.v4.new_code_cell("print(HIDDEN_INPUT)")
        half.metadata["tags"] = ["remove-input"]
        half.outputs = [nbformat.v4.new_output("stream", name="stdout", text="shown output\n")]
        nb.cells = [nbformat.v4.new_markdown_cell(f"# {name[:2]} · Title of {name}\n\n$$x^2$$"),
                    hidden, half]  # fmt: skip
        nbformat.write(nb, ex / f"{name}.ipynb")
    return ex, out


def test_pages_navigation_and_hidden_plumbing(fake_run):
    ex, out = fake_run
    index = site.build(quick=True)
    assert index == out / "index.html"
    meta = json.loads((out / "site.json").read_text())
    hrefs = [p["href"] for p in meta["pages"]]
    assert hrefs == ["index.html", "00_contextual_pbo.html", "01_system_identification.html"]
    page = (out / "00_contextual_pbo.html").read_text()
    assert "SECRET_PLUMBING" not in page and "HIDDEN_INPUT" not in page
    assert "shown output" in page and "Title of 00_contextual_pbo" in page
    assert 'rel="next"' in page and 'href="01_system_identification.html"' in page
    # nothing is loaded from the network: every script and stylesheet is local
    for html in (out / h for h in hrefs):
        text = html.read_text()
        for url in re.findall(r'<(?:script|link)[^>]+(?:src|href)="([^"]+)"', text):
            assert not re.match(r"(https?:)?//", url), (html.name, url)
    home = index.read_text()
    assert 'src="figures/fig2_system_id.png"' in home and "Fig. 2." in home
    assert "<table>" in home  # the reproduction table
    assert (out / "figures" / "fig2_system_id.png").is_file()
    assert (out / "_static" / "mathjax" / "tex-svg-full.js").is_file()


def test_missing_run_and_broken_notebook_give_clear_errors(fake_run):
    ex, _ = fake_run
    (ex / "01_system_identification.ipynb").write_text("{not json")
    with pytest.raises(site.SiteError, match="01_system_identification.ipynb is not a readable"):
        site.build(quick=True)
    for f in ex.glob("*.ipynb"):
        f.unlink()
    with pytest.raises(site.SiteError, match="no executed notebooks.*make quick"):
        site.build(quick=True)


def test_a_failed_build_keeps_the_previous_site(fake_run, monkeypatch):
    ex, out = fake_run
    site.build(quick=True)
    before = (out / "index.html").read_text()

    def broken():
        raise site.SiteError("no MathJax")

    monkeypatch.setattr(site, "mathjax_script", broken)
    with pytest.raises(site.SiteError):
        site.build(quick=True)
    assert (out / "index.html").read_text() == before
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".site-")]
