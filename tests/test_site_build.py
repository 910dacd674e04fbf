"""The site builder (cpbo_lite.site) on small synthetic runs: hidden plumbing, navigation,
plain-text titles, figures with their captions as alternative text, math as MathML, nothing
loaded from the network or needed from outside Python, and clear errors for a missing or
broken run. (The real quick run's site is opened in Chromium by tests/test_site.py.)"""

from __future__ import annotations

import json
import re

import matplotlib.pyplot as plt
import nbformat
import pytest

from cpbo_lite import config, report, site


@pytest.fixture
def fake_run(tmp_path, monkeypatch):
    """A quick run with two executed notebooks and one figure, in tmp_path."""
    ex, out, figs = tmp_path / "executed", tmp_path / "site", tmp_path / "figures"
    ex.mkdir()
    monkeypatch.setattr(config, "executed_dir", lambda quick: ex)
    monkeypatch.setattr(config, "site_dir", lambda quick: out)
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(figs))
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
        drawn = nbformat.v4.new_code_cell('fig = 1\nsave_figure(fig, "fig2_system_id")')
        drawn.outputs = [nbformat.v4.new_output("display_data", data={"image/png": "iVBORw0KGgo="})]
        nb.cells = [nbformat.v4.new_markdown_cell(
            f"# {name[:2]} — Title of {name}: $\\theta_2^*(z)$ (Fig. 6)\n\n$$\\frac{{x^2}}{{2}}$$\n\n"
            "See `figures/REPRODUCTION.md` and `figures/fig2_system_id.*`."),
            hidden, half, drawn]  # fmt: skip
        nbformat.write(nb, ex / f"{name}.ipynb")
    return ex, out


def test_pages_navigation_and_hidden_plumbing(fake_run, tmp_path, monkeypatch):
    ex, out = fake_run
    # the site needs no program outside Python (no node, npm or git on PATH)
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    index = site.build(quick=True)
    assert index == out / "index.html"
    meta = json.loads((out / "site.json").read_text())
    hrefs = [p["href"] for p in meta["pages"]]
    assert hrefs == ["index.html", "00_contextual_pbo.html", "01_system_identification.html",
                     "reproduction.html"]  # fmt: skip
    # titles in plain text (no TeX), one separator; labels the title up to its colon
    assert meta["pages"][1]["title"] == "00 · Title of 00_contextual_pbo: θ2*(z) (Fig. 6)"
    assert meta["pages"][1]["label"] == "00 · Title of 00_contextual_pbo"
    page = (out / "00_contextual_pbo.html").read_text()
    assert "<title>00 · Title of 00_contextual_pbo: θ2*(z) (Fig. 6)</title>" in page
    assert "SECRET_PLUMBING" not in page and "HIDDEN_INPUT" not in page
    assert "shown output" in page and "Title of 00_contextual_pbo" in page
    # math is MathML, no TeX left and no script to typeset it
    assert re.search(r"<math display=\"block\"[^>]*MathML", page)
    assert "<mfrac>" in page and "$$" not in page and "\\frac" not in page
    assert not re.search(r"<script[^>]*\bsrc=", page)
    # the image has its figure's caption as alternative text; file mentions are links
    caption = next(f.caption for f in report.FIGURES if f.stem == "fig2_system_id")
    assert f'alt="{caption}"' in page and "No description" not in page
    assert '<a href="reproduction.html">REPRODUCTION.md</a>' in page
    assert '<a href="figures/fig2_system_id.png">figures/fig2_system_id.png</a>' in page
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
    assert not (out / "_static").exists()
    # the summary box comes before the first figure, the claims' verdict is their 2nd column
    assert home.index('class="cpbo-summary"') < home.index('class="cpbo-claims"') < home.index("<img")
    assert re.search(r'class="cpbo-claims">\s*<table>\s*<thead>\s*<tr>\s*<th>paper</th>\s*'
                     r"<th>verdict</th>", home)
    assert "make study" in home  # the study's figures are not in this run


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

    def broken(*args, **kwargs):
        raise site.SiteError("broken on purpose")

    monkeypatch.setattr(site, "linkify", broken)
    with pytest.raises(site.SiteError):
        site.build(quick=True)
    assert (out / "index.html").read_text() == before
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".site-")]


def test_every_formula_of_the_notebooks_converts_to_mathml():
    """Every TeX formula in the notebooks' Markdown is one latex2mathml converts: the site
    would otherwise show it as TeX source (``site.TEX_ERROR_CLASS``)."""
    root = config.repo_root() / "notebooks"
    n = 0
    for path in sorted(root.glob("*.ipynb")):
        for cell in nbformat.read(path, as_version=4).cells:
            if cell.cell_type == "markdown":
                text = site.markdown_html(cell.source)
                assert site.TEX_ERROR_CLASS not in text, (path.name, cell.source[:200])
                n += text.count("<math ")
    assert n > 100, n  # the notebooks hold the paper's equations


def test_a_formula_that_cannot_convert_is_shown_as_tex_not_a_failure():
    for tex in ("x^", "\\left( x", "\\unknowncommand x"):
        text = site.markdown_html(f"a ${tex}$ b")
        assert f'<code class="{site.TEX_ERROR_CLASS}">' in text and "<math" not in text, text


def test_figure_alts_names_each_image_by_the_figure_its_cell_saves():
    nb = nbformat.v4.new_notebook()
    for stem in ("fig4_energy_occupant", "price_day"):
        c = nbformat.v4.new_code_cell(f'save_figure(fig, "{stem}", quick=QUICK)\nplt.show()')
        c.outputs = [nbformat.v4.new_output("display_data", data={"image/png": "x"})]
        nb.cells.append(c)
    assert site.figure_alts(nb) == ["fig4_energy_occupant", "price_day"]
    captions = {f.stem: f.caption for f in report.FIGURES}
    assert nb.cells[1].outputs[0].metadata["cpbo"]["alt"] == captions["price_day"]
