"""The site of the quick run (cpbo_lite.site), opened page by page in headless Chromium, at
1280 px and at 412 px (a phone) wide.

At 1280 px each page must load without console errors, show every figure image loaded with a
non-zero size, show no traceback, stderr output or absolute path, render its equations, and
its links must lead to pages and anchors that exist; the pager's "next" link is followed. At
both widths: a plain-text title (no TeX), every image with a figure's caption as alternative
text (and on the index the right caption and notebook under it), the summary box above the
first figure, the claims' verdict column on screen without horizontal scrolling, and one
equation laid out by the browser as a fraction. A full-page screenshot of every page at each
width goes to ``build/site-quick-screenshots/``.

Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package; without
them the test is skipped with a message saying what is missing (``.ci/run`` installs the
browser and sets ``CPBO_REQUIRE_BROWSER``, which turns that skip into a failure).
"""

from __future__ import annotations

import base64
import json
import os
import re
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest
from conftest import finish_quick_run
from notebook_checks import ABSOLUTE_PATH

from cpbo_lite import config, report, site

pytestmark = pytest.mark.slow

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
#: What Chromium needs here: no sandbox as root, no GPU, and nothing that calls the network.
FLAGS: tuple[str, ...] = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--window-size=1280,1000", "--hide-scrollbars",
)  # fmt: skip
#: The widths the pages are checked at [CSS px]: a desktop and a phone (412 px, a common
#: phone's viewport).
WIDTHS: tuple[int, ...] = (1280, 412)
SHOTS = config.build_dir() / "site-quick-screenshots"


def _require_browser() -> None:
    missing = [f"{p} (Debian package {pkg})" for p, pkg in
               ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")) if not p.exists()]  # fmt: skip
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("the Python package selenium (environment.lock)")
    if missing:
        msg = "the browser test needs " + " and ".join(missing) + "; .ci/run installs them"
        if os.environ.get("CPBO_REQUIRE_BROWSER"):
            pytest.fail(msg)
        pytest.skip(msg)


@pytest.fixture(scope="module")
def quick_site(weather_file) -> Path:
    finish_quick_run()
    return site.build(quick=True).parent


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    _require_browser()
    os.environ.setdefault("SE_OFFLINE", "true")  # never let Selenium Manager fetch anything
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in FLAGS:
        opts.add_argument(flag)
    opts.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    driver.set_script_timeout(60)
    yield driver
    driver.quit()


_PAGE_STATE = """
const done = arguments[arguments.length - 1];
const box = e => { const r = e.getBoundingClientRect();
  return {top: r.top + window.scrollY, bottom: r.bottom + window.scrollY, left: r.left,
          right: r.right, width: r.width, height: r.height}; };
const imgs = Array.from(document.images).map(i => ({
  src: (i.getAttribute('src') || '').slice(0, 60), alt: i.getAttribute('alt'),
  complete: i.complete, natural: [i.naturalWidth, i.naturalHeight], box: box(i),
  caption: (i.closest('figure') && i.closest('figure').querySelector('figcaption'))
    ? i.closest('figure').querySelector('figcaption').innerText : null,
  made: (i.closest('figure') && i.closest('figure').querySelector('figcaption a'))
    ? i.closest('figure').querySelector('figcaption a').getAttribute('href') : null}));
const outputs = Array.from(document.querySelectorAll('.jp-OutputArea-output'))
  .map(e => e.innerText).join('\\n');
const summary = document.querySelector('.cpbo-summary');
const verdicts = Array.from(document.querySelectorAll(
  '.cpbo-claims tr > :nth-child(2)')).map(c => ({text: c.innerText, box: box(c)}));
const claims = document.querySelector('.cpbo-claims table');
// one display equation with a fraction, as the browser laid it out
const frac = document.querySelector('math[display="block"] mfrac');
let fraction = null;
if (frac && frac.children.length == 2) {
  fraction = {num: box(frac.children[0]), den: box(frac.children[1]), math: box(frac.closest('math'))};
}
done({imgs: imgs, text: document.body.innerText, outputs: outputs, title: document.title,
      stderr: document.querySelectorAll('[data-mime-type="application/vnd.jupyter.stderr"]').length,
      math: document.querySelectorAll('math').length,
      tex_errors: document.querySelectorAll('.cpbo-tex-error').length,
      summary: summary ? box(summary) : null, verdicts: verdicts,
      claims: claims ? {scroll: claims.scrollWidth, client: claims.clientWidth} : null,
      fraction: fraction, scroll_width: document.documentElement.scrollWidth,
      width: window.innerWidth,
      links: Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href')),
      ids: Array.from(document.querySelectorAll('[id]')).map(e => e.id)});
"""


def _screenshot(driver, path: Path) -> None:
    """Full-page PNG of the current page."""
    m = driver.execute_cdp_cmd("Page.getLayoutMetrics", {})
    size = m["cssContentSize"]
    shot = driver.execute_cdp_cmd("Page.captureScreenshot", {
        "format": "png", "captureBeyondViewport": True,
        "clip": {"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1}})  # fmt: skip
    path.write_bytes(base64.b64decode(shot["data"]))


def _ids_of(page: Path) -> set[str]:
    return set(re.findall(r'\bid="([^"]+)"', page.read_text(encoding="utf-8")))


#: nbconvert's alternative text for an image that has none.
DEFAULT_ALT = "No description has been provided for this image"


def _layout_problems(href: str, state: dict, width: int) -> list[str]:
    """What is wrong with a page's title, images and layout at ``width`` px."""
    bad = []
    if re.search(r"[$\\]", state["title"]):
        bad.append(f"TeX in the title {state['title']!r}")
    captions = {f.stem: f.caption for f in report.FIGURES}
    notebook_of = {f.stem: f.notebook for f in report.FIGURES}
    for img in state["imgs"]:
        if not img["alt"] or img["alt"] == DEFAULT_ALT or img["alt"] not in captions.values():
            bad.append(f"image without its figure's caption as alt text: {img['src']} "
                       f"alt={img['alt']!r}")  # fmt: skip
        if href == "index.html":
            stem = Path(img["src"]).stem
            if img["alt"] != captions.get(stem) or not (img["caption"] or "").startswith(
                    captions.get(stem, "?")):
                bad.append(f"{stem}: caption or alt text not the table's: {img['caption']!r}")
            nb = notebook_of.get(stem)
            if img["made"] != f"{nb}.html" and "make study" not in (img["caption"] or ""):
                bad.append(f"{stem}: made in {img['made']!r}, not in {nb}")
    if href == "index.html":
        first_img = min((i["box"]["top"] for i in state["imgs"]), default=None)
        if state["summary"] is None:
            bad.append("no summary box")
        elif first_img is not None and state["summary"]["bottom"] > first_img:
            bad.append(f"the summary box ends at {state['summary']['bottom']:.0f} px, below "
                       f"the first figure at {first_img:.0f} px")  # fmt: skip
        if not state["verdicts"] or state["verdicts"][0]["text"].strip() != "verdict":
            bad.append("the claims table's second column is not the verdict")
        for v in state["verdicts"]:
            b = v["box"]
            if b["width"] <= 0 or b["left"] < 0 or b["right"] > width + 0.5:
                bad.append(f"verdict {v['text']!r} not on screen at {width} px: {b}")
                break
        if state["claims"] and state["claims"]["scroll"] > state["claims"]["client"]:
            bad.append(f"the claims table scrolls sideways: {state['claims']}")
    if state["scroll_width"] > width:
        bad.append(f"the page is {state['scroll_width']} px wide at {width} px")
    return bad


def _fraction_rendered(state: dict) -> bool:
    """The page's first display fraction is laid out as one: its numerator above its
    denominator, both with a size, inside a displayed equation."""
    f = state["fraction"]
    return bool(f) and f["num"]["height"] > 0 and f["den"]["height"] > 0 \
        and f["num"]["bottom"] <= f["den"]["top"] + 1 and f["math"]["height"] > 0


def test_quick_site_in_chromium(quick_site, browser):
    meta = json.loads((quick_site / "site.json").read_text())
    pages = [p["href"] for p in meta["pages"]]
    # every figure the run's notebooks make is on the index
    made = {f.stem for f in report.FIGURES if f"{f.notebook}.html" in pages}
    assert made <= {Path(f).stem for f in meta["figures"]}, made
    SHOTS.mkdir(parents=True, exist_ok=True)
    root = str(config.repo_root())
    failures: list[str] = []
    for width in WIDTHS:
        browser.set_window_size(width, 1000)
        failures += _check_pages(browser, quick_site, pages, meta, root, width)
    assert not failures, "\n".join(failures)
    assert sorted(p.name for p in SHOTS.glob("*.png")) == sorted(
        h.replace(".html", f"-{w}.png") for h in pages for w in WIDTHS
    )


def _check_pages(browser, quick_site: Path, pages: list[str], meta: dict, root: str,
                 width: int) -> list[str]:  # fmt: skip
    failures: list[str] = []
    fraction_seen = False
    for i, href in enumerate(pages):
        browser.get((quick_site / href).as_uri())
        state = browser.execute_async_script(_PAGE_STATE)
        logs = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
        _screenshot(browser, SHOTS / href.replace(".html", f"-{width}.png"))
        bad = _layout_problems(href, state, width)
        fraction_seen = fraction_seen or _fraction_rendered(state)
        if width != WIDTHS[0]:  # the rest does not depend on the width
            failures += [f"{href} at {width} px: {b}" for b in bad]
            continue
        bad += [f"console error: {e['message'][:160]}" for e in logs]
        if not state["imgs"] and href != site.REPORT_PAGE.href:
            bad.append("no figure on the page")
        if href == "index.html" and len(state["imgs"]) != len(meta["figures"]):
            bad.append(f"{len(state['imgs'])} images for {len(meta['figures'])} figures")
        for img in state["imgs"]:
            if not (img["complete"] and min(img["natural"]) > 0 and min(
                    img["box"]["width"], img["box"]["height"]) > 0):
                bad.append(f"image not loaded or of zero size: {img}")
        if "Traceback (most recent call last)" in state["text"] or state["stderr"]:
            bad.append("a traceback or stderr output is shown")
        m = ABSOLUTE_PATH.search(state["outputs"])
        if root in state["text"] or m:
            bad.append(f"an absolute path is shown: {m.group(0) if m else root}")
        if "$$" in state["text"] or "\\begin{" in state["text"] or state["tex_errors"]:
            bad.append(f"unrendered TeX in the text ({state['tex_errors']} not converted)")
        if href == "00_contextual_pbo.html" and state["math"] < 20:
            bad.append(f"only {state['math']} typeset equations")
        for link in state["links"]:
            parts = urlsplit(link)
            if parts.scheme in ("http", "https", "mailto"):
                continue  # outside the site: not followed (no network here)
            target = (
                (quick_site / href).parent / unquote(parts.path)
                if parts.path
                else quick_site / href
            )
            if not target.is_file():
                bad.append(f"broken link {link!r}")
            elif parts.fragment and not {parts.fragment, unquote(parts.fragment)} & (
                set(state["ids"]) if not parts.path else _ids_of(target)
            ):  # the HTML standard tries the fragment as written, then percent-decoded
                bad.append(f"link to a missing anchor {link!r}")
        if i + 1 < len(pages):  # the pager leads on
            browser.find_element("css selector", "a[rel=next]").click()
            if not browser.current_url.endswith("/" + pages[i + 1]):
                bad.append(f"'next' leads to {browser.current_url}, not {pages[i + 1]}")
        failures += [f"{href} at {width} px: {b}" for b in bad]
    if not fraction_seen:
        failures.append(f"no display equation laid out as a fraction at {width} px")
    return failures
