"""The executed notebooks of a run as a static HTML site: ``python -m cpbo_lite.site``.

Full runs go to ``build/site/``, quick runs to ``build/site-quick/``; without ``--quick`` or
``--full`` the site is built for the run whose executed notebooks are newest. A site holds:

* ``index.html``: the run's figures, each with its caption and a link to the notebook that
  makes it (the table of figures, :data:`cpbo_lite.report.FIGURES`), the reproduction table
  (``REPRODUCTION.md``) and the list of notebooks;
* one page per executed notebook, rendered by nbconvert's HTML exporter with the template in
  ``cpbo_lite/site_template/`` (JupyterLab's, plus navigation), without the cells tagged as
  plumbing (``executed.HIDE_CELL_TAGS``, ``executed.HIDE_INPUT_TAGS``) and without prompts;
* ``figures/`` (the run's PNG figures and ``numbers.json``) and ``_static/mathjax/``
  (MathJax 3, see :func:`mathjax_script`), so that nothing is loaded from the network and
  the pages open from the file system.

The site is written to a temporary folder and moved into place when complete.
"""

from __future__ import annotations

import argparse
import html
import json
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import nbformat

from . import config, executed
from .config import figures_dir
from .numbers import numbers_path, read_numbers
from .report import FIGURES, NOTEBOOKS, STUDY_NOTEBOOK

_TEMPLATE_DIR = Path(__file__).with_name("site_template")
#: MathJax 3, installed by npm from ``site_template/mathjax/package-lock.json`` (pinned with
#: its integrity hash) into ``build/npm/``: one file with TeX input, every TeX extension and
#: SVG output, which loads nothing else (no fonts), so pages also render from ``file://``.
MATHJAX_FILE: str = "node_modules/mathjax/es5/tex-svg-full.js"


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


def _title(nb: nbformat.NotebookNode, fallback: str) -> str:
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            m = re.search(r"^#\s+(.+)$", cell.source, flags=re.M)
            if m:
                return m.group(1).strip()
    return fallback


def _exporter():
    from nbconvert import HTMLExporter
    from traitlets.config import Config

    c = Config()
    c.TagRemovePreprocessor.enabled = True
    c.TagRemovePreprocessor.remove_cell_tags = set(executed.HIDE_CELL_TAGS)
    c.TagRemovePreprocessor.remove_input_tags = set(executed.HIDE_INPUT_TAGS)
    c.HTMLExporter.exclude_input_prompt = True
    c.HTMLExporter.exclude_output_prompt = True
    return HTMLExporter(config=c, template_name="cpbo",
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


def _index_notebook(pages: list[Page], figures: list[Path], quick: bool, run: str,
                    reproduction: str | None, fmu: str) -> nbformat.NotebookNode:  # fmt: skip
    by_href = {p.href.removesuffix(".html"): p for p in pages}
    known = {f.stem: f for f in FIGURES}
    order = {f.stem: i for i, f in enumerate(FIGURES)}
    md = [
        "# cpbo-lite: personalized building climate control with contextual preferential BO\n\n"
        "The reproducible artifact of *Personalized Building Climate Control with Contextual "
        "Preferential Bayesian Optimization*. An economic MPC heats a one-zone commercial "
        f"building (BOPTEST's `singlezone_commercial_hydronic`, here {fmu}); each "
        "day the occupant only says whether today was better than yesterday, and contextual "
        "preferential Bayesian optimisation learns from those answers and the day's mean "
        "outdoor temperature which MPC parameters to use tomorrow.\n\n"
        f"These pages are the executed notebooks of a {run}. "
        + (
            "A quick run uses fewer days and seeds than the paper: its numbers are not the "
            "paper's. "
            if quick
            else ""
        )
        + "`make reproduce` regenerates them.",
        "## Notebooks\n\n" + "\n".join(f"* [{p.title}]({p.href})" for p in pages[1:]),
    ]
    figs = sorted(figures, key=lambda f: (order.get(f.stem, len(order)), f.stem))
    md.append("## Figures of this run\n\nEach figure links to its full-size image; the page of "
              "the notebook that makes it shows it with the notebook's text.")  # fmt: skip
    items = []
    for f in figs:
        entry = known.get(f.stem)  # a figure the table does not know: its stem, no link
        caption, nb = (entry.caption, entry.notebook) if entry else (f.stem, None)
        link = (f' Made in <a href="{by_href[nb].href}">{html.escape(by_href[nb].label)}</a>.'
                if nb in by_href else "")  # fmt: skip
        src = f"figures/{html.escape(f.name)}"
        items.append(f'<figure><a href="{src}"><img src="{src}" alt="{html.escape(caption)}">'
                     f"</a><figcaption>{html.escape(caption)}{link}</figcaption></figure>")  # fmt: skip
    md.append('<div class="cpbo-figures">\n' + "\n".join(items) + "\n</div>")
    if reproduction:
        body = re.sub(r"^# .*\n", "", reproduction, count=1)
        md.append("## The paper's numbers and ours\n\n" + body
                  + "\n\nAll recorded numbers: [numbers.json](figures/numbers.json).")  # fmt: skip
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell(s) for s in md]
    nb.metadata["title"] = "cpbo-lite"
    return nb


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
    pages = [Page("index.html", "Overview", "cpbo-lite")]
    for n in names:
        number, _, words = n.partition("_")
        pages.append(Page(f"{n}.html", f"{number} · {words.replace('_', ' ')}",
                          _title(notebooks[n], n)))  # fmt: skip
    figs_dir = figures_dir(quick)
    figures = sorted(figs_dir.glob("*.png"))
    repro = figs_dir / "REPRODUCTION.md"
    numbers = read_numbers(quick)
    run = _run_label(numbers, quick)
    footer = (f"cpbo-lite · {run} · generated by python -m cpbo_lite.site from "
              f"{executed.shown_path(src)}")  # fmt: skip

    out = Path(out) if out is not None else config.site_dir(quick)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        exporter = _exporter()
        index_nb = _index_notebook(pages, figures, quick, run,
                                   repro.read_text() if repro.is_file() else None,
                                   _fmu_phrase(numbers))  # fmt: skip
        for i, page in enumerate(pages):
            nb = index_nb if i == 0 else notebooks[names[i - 1]]
            nb.metadata["title"] = page.title
            resources = {"cpbo": {
                "pages": [{"href": p.href, "label": p.label, "current": p is page} for p in pages],
                "prev": vars(pages[i - 1]) if i > 0 else None,
                "next": vars(pages[i + 1]) if i + 1 < len(pages) else None,
                "run": run,
                "footer": footer,
            }}  # fmt: skip
            html, _ = exporter.from_notebook_node(nb, resources=resources)
            (tmp / page.href).write_text(html, encoding="utf-8")
        (tmp / "figures").mkdir()
        for f in figures:
            shutil.copy2(f, tmp / "figures" / f.name)
        if numbers_path(quick).is_file():
            shutil.copy2(numbers_path(quick), tmp / "figures" / "numbers.json")
        _copy_mathjax(tmp / "_static" / "mathjax")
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


def mathjax_script() -> Path:
    """MathJax's combined script, installed with ``npm ci`` into ``build/npm/`` when missing
    or when the pinned lock file changed.

    Raises :class:`SiteError` when npm is not there or the install fails.
    """
    npm_dir = config.build_dir() / "npm"
    script = npm_dir / MATHJAX_FILE
    spec = _TEMPLATE_DIR / "mathjax"
    locks = [(spec / n, npm_dir / n) for n in ("package.json", "package-lock.json")]
    if script.is_file() and all(d.is_file() and d.read_bytes() == s.read_bytes() for s, d in locks):
        return script
    npm = shutil.which("npm")
    if npm is None:
        raise SiteError("the site's equations need MathJax, installed with npm, which is not on "
                        "PATH: install Node.js and npm (Debian: apt-get install npm)")  # fmt: skip
    npm_dir.mkdir(parents=True, exist_ok=True)
    for src, dst in locks:
        shutil.copy2(src, dst)
    done = subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts",
                           "--loglevel=error"], cwd=npm_dir, capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0 or not script.is_file():
        raise SiteError(f"npm ci in {executed.shown_path(npm_dir)} failed (exit "
                        f"{done.returncode}): {done.stderr.strip()[-500:]}")  # fmt: skip
    return script


def _copy_mathjax(dest: Path) -> None:
    script = mathjax_script()
    dest.mkdir(parents=True)
    shutil.copy2(script, dest / script.name)
    licence = script.parents[1] / "LICENSE"
    if licence.is_file():
        shutil.copy2(licence, dest / "LICENSE")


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
