"""The executed notebooks of a run as a static HTML site: ``python -m cpbo_lite.site``.

Full runs go to ``build/site/``, quick runs to ``build/site-quick/``; without ``--quick`` or
``--full`` the site is built for the run whose executed notebooks are newest. A site holds:

* ``index.html``: a summary box first (what reproduces, what does not and why:
  :func:`cpbo_lite.reproduction.summary_bullets`), the paper's claims with their verdicts,
  the run's figures, each with its caption, the notebook that makes it and the commit that
  recorded its numbers (the table of figures, :data:`cpbo_lite.report.FIGURES`; the study's
  Figs. 7-8 say that ``make study`` makes them when its notebook is not in the run), and the
  list of notebooks;
* ``reproduction.html``: the run's ``REPRODUCTION.md``;
* one page per executed notebook, rendered by nbconvert's HTML exporter with the template in
  ``cpbo_lite/site_template/`` (JupyterLab's, plus navigation), without the cells tagged as
  plumbing (``executed.HIDE_CELL_TAGS``, ``executed.HIDE_INPUT_TAGS``) and without prompts,
  titled in plain text and naming the commit(s) that recorded its numbers;
* ``figures/`` (the run's PNG figures and ``numbers.json``).

Equations are converted from TeX to MathML when the site is built (:func:`tex_to_mathml`,
with ``latex2mathml`` from the environment), which browsers render natively: the pages load
no script and nothing from the network, and open from the file system. Every image carries
its figure's caption (:data:`cpbo_lite.report.FIGURES`) as its alternative text.

The site is written to a temporary folder and moved into place when complete.
"""

from __future__ import annotations

import argparse
import html
import json
import logging
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import nbformat

from . import config, executed
from .config import figures_dir
from .numbers import numbers_path, read_numbers
from .report import FIGURES, NOTEBOOKS, STUDY_NOTEBOOK, section
from .reproduction import claims_table, section_commit, summary_bullets

_TEMPLATE_DIR = Path(__file__).with_name("site_template")
#: Class of the ``<code>`` that shows a TeX formula ``latex2mathml`` could not convert (the
#: site is still built; the browser test fails on it).
TEX_ERROR_CLASS: str = "cpbo-tex-error"
_log = logging.getLogger(__name__)
#: TeX operator names latex2mathml does not know, and what they stand for.
TEX_OPERATORS: dict[str, str] = {"arg": r"\operatorname{arg}"}


class SiteError(RuntimeError):
    """The site cannot be built: the message says what is missing or unreadable."""


@dataclass(frozen=True)
class Page:
    """One page of the site: file name, navigation label, title."""

    href: str
    label: str
    title: str


def last_run_is_quick() -> bool:
    """Whether the newest executed notebooks are the quick run's."""
    newest = {}
    for quick in (False, True):
        files = list(config.executed_dir(quick).glob("*.ipynb"))
        if files:
            newest[quick] = max(f.stat().st_mtime for f in files)
    if not newest:
        raise SiteError(
            f"no executed notebooks in {executed.shown_path(config.executed_dir(False))} or "
            f"{executed.shown_path(config.executed_dir(True))}: run make reproduce or make "
            "quick first"
        )
    return max(newest, key=newest.get)


def tex_to_mathml(tex: str, *, display: bool = False) -> str:
    """The TeX formula ``tex`` (without its ``$`` delimiters) as a MathML ``<math>`` element
    (``display="block"`` when ``display``), which browsers render natively.

    A formula ``latex2mathml`` cannot convert (or would show a command it does not know as
    text) is shown as its TeX source in a ``<code>`` of
    class :data:`TEX_ERROR_CLASS`, with a warning naming it: the site is still built.
    """
    from latex2mathml.converter import convert

    source = re.sub(r"\\(" + "|".join(TEX_OPERATORS) + r")(?![A-Za-z])",
                    lambda m: TEX_OPERATORS[m.group(1)], tex.strip())
    try:
        mathml = convert(source, display="block" if display else "inline")
        unknown = re.search(r">(\\[A-Za-z]+)<", mathml)  # a command it does not know, as text
        if unknown:
            raise ValueError(f"unknown command {unknown.group(1)}")
        return mathml
    except Exception as e:  # latex2mathml raises its own exceptions, and some builtins
        _log.warning("the site shows a TeX formula it could not convert to MathML (%s): %s",
                     e, tex)  # fmt: skip
        return f'<code class="{TEX_ERROR_CLASS}">{html.escape(tex)}</code>'


def _renderer_class():
    from nbconvert.filters.markdown_mistune import IPythonRenderer

    class MathMLRenderer(IPythonRenderer):
        """nbconvert's Markdown renderer with the math as MathML instead of TeX."""

        def block_math(self, body: str) -> str:
            return tex_to_mathml(body, display=True)

        def inline_math(self, body: str) -> str:
            return tex_to_mathml(body)

        def latex_environment(self, name: str, body: str) -> str:
            return tex_to_mathml(f"\\begin{{{name}}}{body}\\end{{{name}}}", display=True)

    return MathMLRenderer


def markdown_html(source: str, **renderer_options) -> str:
    """Markdown (with TeX math) as HTML with the math in MathML, as the site renders it."""
    from nbconvert.filters.markdown_mistune import MarkdownWithMath

    return MarkdownWithMath(renderer=_renderer_class()(escape=False, **renderer_options)).render(
        source)


def plain_text(markdown: str) -> str:
    """The text a reader sees of one line of Markdown: no markup, no TeX (a formula becomes
    its symbols, ``$\\theta_2^*(z)$`` gives ``θ2*(z)``); for ``<title>`` and navigation."""
    text = re.sub(r"<[^>]+>", "", markdown_html(markdown, exclude_anchor_links=True))
    return re.sub(r"\s+", " ", html.unescape(text)).strip()


#: The separators a notebook's heading puts after its number ("01 · ...", "03 — ...").
_NUMBER_SEP = re.compile(r"^(\d\d)\s*[·—–:-]\s*")


def notebook_page(name: str, nb: nbformat.NotebookNode) -> Page:
    """The page of notebook ``name``: its title is the notebook's first ``#`` heading in plain
    text with one separator after the number ("05 · What the contextual model learned:
    θ2*(z) (Fig. 6)"); its navigation label the same up to the first colon or parenthesis
    ("05 · What the contextual model learned"). Without a heading: the file name's words."""
    number, _, words = name.partition("_")
    heading = words.replace("_", " ")
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            m = re.search(r"^#\s+(.+)$", cell.source, flags=re.M)
            if m:
                heading = _NUMBER_SEP.sub("", plain_text(m.group(1)))
                break
    short = re.split(r"\s*[:(]", heading, maxsplit=1)[0].strip() or heading
    return Page(f"{name}.html", f"{number} · {short}", f"{number} · {heading}")


#: ``save_figure(fig, "NAME", ...)`` in a cell's source: the figure the cell draws.
_SAVED_FIGURE = re.compile(r"save_figure\(\s*[^,()]+,\s*[\"']([\w-]+)[\"']")


def figure_alts(nb: nbformat.NotebookNode) -> list[str]:
    """Give every image output of ``nb`` its figure's caption (:data:`cpbo_lite.report.FIGURES`)
    as alternative text (``metadata["cpbo"]["alt"]``, which the site's template writes): the
    figure is the one the cell saves with ``save_figure``. Returns the figure stems given."""
    captions = {f.stem: f.caption for f in FIGURES}
    given = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        saved = [s for s in _SAVED_FIGURE.findall(cell.source) if s in captions]
        images = [o for o in cell.get("outputs", []) if "image/png" in o.get("data", {})]
        for i, out in enumerate(images):
            if not saved:
                break
            stem = saved[min(i, len(saved) - 1)]
            out.setdefault("metadata", {}).setdefault("cpbo", {})["alt"] = captions[stem]
            given.append(stem)
    return given


def _exporter():
    from jinja2 import pass_context
    from nbconvert import HTMLExporter
    from traitlets.config import Config

    class SiteExporter(HTMLExporter):
        """nbconvert's HTML exporter with the Markdown's math as MathML (:func:`markdown_html`)."""

        @pass_context
        def markdown2html(self, context, source):
            cell = context.get("cell", {})
            return markdown_html(source, attachments=cell.get("attachments", {}),
                                 anchor_link_text=self.anchor_link_text,
                                 exclude_anchor_links=self.exclude_anchor_links)  # fmt: skip

    c = Config()
    c.TagRemovePreprocessor.enabled = True
    c.TagRemovePreprocessor.remove_cell_tags = set(executed.HIDE_CELL_TAGS)
    c.TagRemovePreprocessor.remove_input_tags = set(executed.HIDE_INPUT_TAGS)
    c.HTMLExporter.exclude_input_prompt = True
    c.HTMLExporter.exclude_output_prompt = True
    return SiteExporter(config=c, template_name="cpbo",
                        extra_template_basedirs=[str(_TEMPLATE_DIR)])  # fmt: skip


def _run_label(numbers: dict, quick: bool) -> str:
    commit = str(numbers.get("run", {}).get("git_commit", "unknown"))
    short = commit[:12] + (" (with uncommitted changes)" if commit.endswith("+dirty") else "")
    return f"{'quick (CI-sized) run' if quick else 'full run'} of commit {short}"


def _fmu_phrase(numbers: dict) -> str:
    """Which FMU of the building the run's sections recorded (``fmu`` records), for readers."""
    recs = [d["fmu"] for d in numbers.values() if isinstance(d, dict)
            and isinstance(d.get("fmu"), dict) and d["fmu"].get("sha256")]  # fmt: skip
    if not recs or all(r.get("ours") for r in recs):
        return "our own FMU of it"
    shas = sorted({str(r["sha256"])[:12] for r in recs if not r.get("ours")})
    return f"another FMU of it with BOPTEST's interface, sha256 {', '.join(shas)}…"


def notebook_commits(numbers: dict) -> dict[str, str]:
    """For each notebook, the commit(s) that recorded its sections of ``numbers``
    (:func:`cpbo_lite.reproduction.section_commit`), as a reader reads them: "commit
    `abc…`", or the commits with their sections when they differ."""
    by_nb: dict[str, dict[str, list[str]]] = {}
    for name, sec in numbers.items():
        if name == "run" or not isinstance(sec, dict):
            continue
        try:
            nb = section(name).notebook
        except KeyError:
            continue
        by_nb.setdefault(nb, {}).setdefault(section_commit(sec), []).append(name)
    out = {}
    for nb, commits in by_nb.items():
        shown = {("not recorded" if c == "–" else c): names for c, names in commits.items()}
        if len(shown) == 1:
            out[nb] = f"commit {next(iter(shown))}"
        else:
            out[nb] = "commits " + "; ".join(f"{c} ({', '.join(f'`{n}`' for n in names)})"
                                            for c, names in shown.items())  # fmt: skip
    return out


def _html_block(markdown: str, css_class: str) -> str:
    """``markdown`` rendered (math as MathML) inside a ``<div class=css_class>``, as one
    block of HTML a Markdown cell keeps as it is (no blank line in it)."""
    body = re.sub(r"\n\s*\n", "\n", markdown_html(markdown, exclude_anchor_links=True))
    return f'<div class="{css_class}">\n{body.strip()}\n</div>'


#: The page of the reproduction report (``REPRODUCTION.md``) on the site.
REPORT_PAGE = Page("reproduction.html", "Reproduction report", "Reproduction report")


def _index_notebook(pages: list[Page], figures: list[Path], quick: bool, run: str,
                    numbers: dict, fmu: str) -> nbformat.NotebookNode:  # fmt: skip
    by_href = {p.href.removesuffix(".html"): p for p in pages}
    known = {f.stem: f for f in FIGURES}
    order = {f.stem: i for i, f in enumerate(FIGURES)}
    commits = notebook_commits(numbers)
    has_report = any(p.href == REPORT_PAGE.href for p in pages)
    report_link = (f"[the reproduction report]({REPORT_PAGE.href})" if has_report
                   else "the reproduction report (`REPRODUCTION.md`, not written for this run)")  # fmt: skip
    summary = "## The answer first\n\n" + "\n".join(
        f"- {b}" for b in summary_bullets(numbers))
    if quick:
        summary += ("\n\n*A quick (CI-sized) run: fewer days and seeds than the paper, so its "
                    "numbers are not the paper's.*")
    md = [
        "# cpbo-lite: personalized building climate control with contextual preferential BO\n\n"
        "The reproducible artifact of *Personalized Building Climate Control with Contextual "
        "Preferential Bayesian Optimization*. An economic MPC heats a one-zone commercial "
        f"building (BOPTEST's `singlezone_commercial_hydronic`, here {fmu}); each "
        "day the occupant only says whether today was better than yesterday, and contextual "
        "preferential Bayesian optimisation learns from those answers and the day's mean "
        "outdoor temperature which MPC parameters to use tomorrow. "
        f"These pages are the executed notebooks of a {run}; "
        f"`{'make quick' if quick else 'make reproduce'}` regenerates them.",
        _html_block(summary, "cpbo-summary"),
        "## The paper's claims, judged on this run\n\n"
        f"Each claim's criterion and tolerance, and why, are in {report_link}, with both "
        "protocols' headline numbers, the FMU, inputs and commit of each section and every "
        "band CI holds a number to.\n\n"
        + _html_block(claims_table(numbers, full=False), "cpbo-claims"),
    ]
    figs = sorted(figures, key=lambda f: (order.get(f.stem, len(order)), f.stem))
    md.append("## Figures of this run\n\nEach figure links to its full-size image; the page of "
              "the notebook that makes it shows it with the notebook's text.")  # fmt: skip
    items = []
    for f in figs:
        entry = known.get(f.stem)  # a figure the table does not know: its stem, no link
        caption, nb = (entry.caption, entry.notebook) if entry else (f.stem, None)
        if nb in by_href:
            made = (f' Made in <a href="{by_href[nb].href}">{html.escape(by_href[nb].label)}'
                    "</a>" + (f", {_commit_html(commits[nb])}" if nb in commits else "") + ".")  # fmt: skip
        elif nb == STUDY_NOTEBOOK:
            made = (" Made by <code>make study</code> (notebook 06, the study beyond the paper), "
                    "whose executed notebook is not part of this run"
                    + (f"; {_commit_html(commits[nb])}" if nb in commits else "") + ".")  # fmt: skip
        else:
            made = ""
        src = f"figures/{html.escape(f.name)}"
        items.append(f'<figure><a href="{src}"><img src="{src}" alt="{html.escape(caption)}">'
                     f"</a><figcaption>{html.escape(caption)}{made}</figcaption></figure>")  # fmt: skip
    md.append('<div class="cpbo-figures">\n' + "\n".join(items) + "\n</div>")
    if STUDY_NOTEBOOK not in by_href and not any(f.stem in STUDY_FIGURES for f in figs):
        md.append("The study beyond the paper is not in this run: `make study` makes Figs. 7-8 "
                  "(notebook 06).")
    md.append("## Notebooks\n\n" + "\n".join(
        f"* [{p.title}]({p.href})" + (f" ({commits[p.href.removesuffix('.html')]})"
                                      if p.href.removesuffix(".html") in commits else "")
        for p in pages[1:]) + "\n\nAll recorded numbers: [numbers.json](figures/numbers.json).")
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell(s) for s in md]
    return nb


#: The figures of the study (notebook 06), which ``make study`` makes.
STUDY_FIGURES: frozenset[str] = frozenset(f.stem for f in FIGURES if f.notebook == STUDY_NOTEBOOK)


def _commit_html(text: str) -> str:
    """A commit phrase of :func:`notebook_commits` (Markdown code spans) as HTML."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))


def _report_notebook(markdown: str) -> nbformat.NotebookNode:
    """``REPRODUCTION.md`` as the site's report page: each table in a box of its own that
    scrolls sideways when the page is narrow, so the page itself never does."""
    blocks, table = [], []
    for line in markdown.splitlines() + [""]:
        if line.startswith("|"):
            table.append(line)
            continue
        if table:
            blocks.append(_html_block("\n".join(table), "cpbo-wide"))
            table = []
        blocks.append(line)
    text = "\n".join(blocks)
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell(text)]
    return nb


#: ``<code>`` mentions of the run's files that the site turns into links.
_FILE_MENTION = re.compile(r"<code>(?:\.\./)?(?:figures/)?([\w.*-]+)</code>")


def linkify(page_html: str, figure_names: set[str], *, has_report: bool) -> str:
    """``page_html`` with mentions of the run's files as links instead of code: ``REPRODUCTION.md``
    (the report page), ``numbers.json`` and each figure (``figures/NAME.*``, ``.png`` or
    ``.pdf``) the site holds."""

    def link(m: re.Match) -> str:
        name = m.group(1)
        if name == "REPRODUCTION.md" and has_report:
            return f'<a href="{REPORT_PAGE.href}">REPRODUCTION.md</a>'
        if name == "numbers.json":
            return '<a href="figures/numbers.json">numbers.json</a>'
        stem = re.sub(r"\.(\*|png|pdf)$", "", name)
        if stem != name and f"{stem}.png" in figure_names:
            return f'<a href="figures/{stem}.png">figures/{stem}.png</a>'
        return m.group(0)

    return _FILE_MENTION.sub(link, page_html)


def build(quick: bool | None = None, out: Path | None = None) -> Path:
    """Build the site of the full (``quick=False``) or quick run (None: the newest run).

    Returns the path of ``index.html``. Raises :class:`SiteError` when the run has no
    executed notebooks or one cannot be read.
    """
    if quick is None:
        quick = last_run_is_quick()
    src = config.executed_dir(quick)
    names = [n for n in (*NOTEBOOKS, STUDY_NOTEBOOK)
             if (src / f"{n}.ipynb").is_file()]
    if not names:
        raise SiteError(f"no executed notebooks in {executed.shown_path(src)}: run "
                        f"{'make quick' if quick else 'make reproduce'} first")  # fmt: skip
    notebooks = {}
    for n in names:
        try:
            notebooks[n] = nbformat.read(src / f"{n}.ipynb", as_version=4)
        except Exception as e:  # unreadable JSON or an invalid notebook
            raise SiteError(f"{executed.shown_path(src / f'{n}.ipynb')} is not a readable "
                            f"notebook ({e}); rerun the pipeline") from e  # fmt: skip
    figs_dir = figures_dir(quick)
    repro = figs_dir / "REPRODUCTION.md"
    pages = [Page("index.html", "Overview", "cpbo-lite")]
    pages += [notebook_page(n, notebooks[n]) for n in names]
    if repro.is_file():
        pages.append(REPORT_PAGE)
    for nb in notebooks.values():
        figure_alts(nb)
    figures = sorted(figs_dir.glob("*.png"))
    numbers = read_numbers(quick)
    run = _run_label(numbers, quick)
    commits = notebook_commits(numbers)
    footer = (f"cpbo-lite · {run} · generated by python -m cpbo_lite.site from "
              f"{executed.shown_path(src)}")  # fmt: skip

    out = Path(out) if out is not None else config.site_dir(quick)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        exporter = _exporter()
        page_nbs = {"index.html": _index_notebook(pages, figures, quick, run, numbers,
                                                  _fmu_phrase(numbers))}  # fmt: skip
        if repro.is_file():
            page_nbs[REPORT_PAGE.href] = _report_notebook(repro.read_text(encoding="utf-8"))
        page_nbs.update({f"{n}.html": notebooks[n] for n in names})
        figure_names = {f.name for f in figures}
        for i, page in enumerate(pages):
            nb = page_nbs[page.href]
            nb.metadata["title"] = page.title
            stem = page.href.removesuffix(".html")
            resources = {"cpbo": {
                "pages": [{"href": p.href, "label": p.label, "current": p is page} for p in pages],
                "prev": vars(pages[i - 1]) if i > 0 else None,
                "next": vars(pages[i + 1]) if i + 1 < len(pages) else None,
                "run": run,
                "commit": (f"Numbers on this page: {commits[stem]}." if stem in commits
                           else None),  # fmt: skip
                "footer": footer,
            }}  # fmt: skip
            text, _ = exporter.from_notebook_node(nb, resources=resources)
            text = linkify(text, figure_names, has_report=repro.is_file())
            (tmp / page.href).write_text(text, encoding="utf-8")
        (tmp / "figures").mkdir()
        for f in figures:
            shutil.copy2(f, tmp / "figures" / f.name)
        if numbers_path(quick).is_file():
            shutil.copy2(numbers_path(quick), tmp / "figures" / "numbers.json")
        (tmp / "site.json").write_text(json.dumps(
            {"quick": quick, "pages": [vars(p) for p in pages],
             "figures": [f.name for f in figures]}, indent=2) + "\n")  # fmt: skip
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return out / "index.html"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cpbo_lite.site", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the quick run (build/site-quick/)")
    g.add_argument("--full", action="store_true", help="the full run (build/site/)")
    args = ap.parse_args(argv)
    try:
        index = build(True if args.quick else False if args.full else None)
    except SiteError as e:
        print(f"[site] error: {e}", file=sys.stderr)
        return 1
    print(f"[site] wrote {executed.shown_path(index)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
