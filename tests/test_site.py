"""The site of the quick run (cpbo_lite.site), opened page by page in headless Chromium.

Each page must load without console errors, show every figure image loaded with a non-zero
size, show no traceback, stderr output or absolute path, render its equations, and its links
must lead to pages and anchors that exist; the pager's "next" link is followed. A full-page
screenshot of every page goes to ``build/site-quick-screenshots/``.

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
const report = () => {
  const imgs = Array.from(document.images).map(i => ({
    src: (i.getAttribute('src') || '').slice(0, 60), complete: i.complete,
    natural: [i.naturalWidth, i.naturalHeight],
    shown: [i.getBoundingClientRect().width, i.getBoundingClientRect().height]}));
  const outputs = Array.from(document.querySelectorAll('.jp-OutputArea-output'))
    .map(e => e.innerText).join('\\n');
  done({imgs: imgs, text: document.body.innerText, outputs: outputs,
        stderr: document.querySelectorAll('[data-mime-type="application/vnd.jupyter.stderr"]').length,
        math: document.querySelectorAll('mjx-container').length,
        links: Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href')),
        ids: Array.from(document.querySelectorAll('[id]')).map(e => e.id)});
};
if (window.MathJax && MathJax.startup) { MathJax.startup.promise.then(report); } else { report(); }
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


def test_quick_site_in_chromium(quick_site, browser):
    meta = json.loads((quick_site / "site.json").read_text())
    pages = [p["href"] for p in meta["pages"]]
    # every figure the run's notebooks make is on the index
    made = {f.stem for f in report.FIGURES if f"{f.notebook}.html" in pages}
    assert made <= {Path(f).stem for f in meta["figures"]}, made
    SHOTS.mkdir(parents=True, exist_ok=True)
    root = str(config.repo_root())
    failures: list[str] = []
    for i, href in enumerate(pages):
        browser.get((quick_site / href).as_uri())
        state = browser.execute_async_script(_PAGE_STATE)
        logs = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
        _screenshot(browser, SHOTS / href.replace(".html", ".png"))
        bad = [f"console error: {e['message'][:160]}" for e in logs]
        if not state["imgs"]:
            bad.append("no figure on the page")
        if href == "index.html" and len(state["imgs"]) != len(meta["figures"]):
            bad.append(f"{len(state['imgs'])} images for {len(meta['figures'])} figures")
        for img in state["imgs"]:
            if not (img["complete"] and min(img["natural"]) > 0 and min(img["shown"]) > 0):
                bad.append(f"image not loaded or of zero size: {img}")
        if "Traceback (most recent call last)" in state["text"] or state["stderr"]:
            bad.append("a traceback or stderr output is shown")
        m = ABSOLUTE_PATH.search(state["outputs"])
        if root in state["text"] or m:
            bad.append(f"an absolute path is shown: {m.group(0) if m else root}")
        if "$$" in state["text"] or "\\begin{" in state["text"]:
            bad.append("unrendered TeX in the text")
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
        failures += [f"{href}: {b}" for b in bad]
    assert not failures, "\n".join(failures)
    assert sorted(p.name for p in SHOTS.glob("*.png")) == sorted(
        h.replace(".html", ".png") for h in pages
    )
