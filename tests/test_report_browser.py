"""The ``ces-bench`` report in a real browser (issue 23): laid out for a 1280 px laptop.

A small report (two laws and the reference on one short road with two seeds, time traces,
the variance gain) is opened in headless Chromium (Debian's ``chromium`` package, driven
by Python playwright with its own node driver: no browser is downloaded).  Nothing of the
page may stick out of a 1280 px wide viewport (``document.documentElement.scrollWidth``,
and every table, figure, block of text and header within the viewport); a wide table
scrolls inside its own box.  A full-page screenshot is saved (``report_1280.png`` in the
test's folder, or at ``$CES_BENCH_SCREENSHOT``) to look at.

Skipped, with the reason, without Chromium (``apt-get install -y chromium``) or playwright
(``pip install playwright``, in the ``dev`` extra).
"""

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from controllers.report import parse_config, run_bench, write_report

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
#: Chromium flags: headless, no sandbox (containers), and nothing that reaches the network.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
WIDTH = 1280

SMALL = {
    "title": "browser check", "seeds": [0, 1], "processes": 1,
    "scenarios": [{"name": "C-25mps", "fidelity": "map", "duration_s": 2.0, "discard_s": 0.5,
                   "road": {"kind": "iso8608", "road_class": "C", "speed_m_s": 25.0},
                   "traces": True}],
    "controllers": ["passive_softest", {"law": "skyhook", "name": "sky4k",
                                        "c_sky_n_s_per_m": 4000.0}],
    "passive_sweep": {"currents_a": [1.6], "reference_current_a": 0.3},
    "frequency": {"fidelity": "map", "freq_hz": [0.5, 4.0, 10.0, 20.0], "settle_s": 0.3,
                  "measure_s": 0.3},
}

#: Elements that stick out of the viewport, with their extents [px].
OVERFLOW_JS = """() => {
  const W = document.documentElement.clientWidth;
  const out = [];
  for (const el of document.querySelectorAll(
      'table, img, pre, div.scroll, dl, p, ul, h1, h2, h3, h4, details')) {
    const box = el.parentElement && el.parentElement.closest('div.scroll');
    if (box) continue;  // inside a box that scrolls: clipped to it, the box is checked
    const r = el.getBoundingClientRect();
    if (r.width > 0 && (r.right > W + 0.5 || r.left < -0.5))
      out.push(`${el.tagName}.${el.className} ${Math.round(r.left)}-${Math.round(r.right)}`);
  }
  return {scrollWidth: document.documentElement.scrollWidth, clientWidth: W, out: out,
          tables: document.querySelectorAll('table').length,
          images: document.querySelectorAll('img').length,
          scrolling: [...document.querySelectorAll('div.scroll')].filter(
              d => d.scrollWidth > d.clientWidth).length};
}"""


def _browser():
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"no Chromium at {CHROMIUM} (Debian: apt-get install -y chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright; the dev extra)")
    return sync_playwright


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    sync_playwright = _browser()
    out = tmp_path_factory.mktemp("browser") / "report"
    write_report(run_bench(parse_config(SMALL)), out)
    return out, sync_playwright


def test_report_fits_a_laptop_screen(small_report):
    out, sync_playwright = small_report
    shot = Path(os.environ.get("CES_BENCH_SCREENSHOT") or out.parent / "report_1280.png")
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True,
            viewport={"width": WIDTH, "height": 900})
        try:
            page = ctx.new_page()
            page.goto((out / "index.html").resolve().as_uri())
            got = page.evaluate(OVERFLOW_JS)
            page.screenshot(path=str(shot), full_page=True)
            # a page wider than the viewport would scroll sideways: the check can fail
            page.set_viewport_size({"width": 700, "height": 900})
            narrow = page.evaluate(OVERFLOW_JS)
        finally:
            ctx.close()
    print(f"screenshot: {shot}")
    assert got["clientWidth"] == WIDTH
    assert got["scrollWidth"] <= WIDTH, got
    assert not got["out"], got["out"]
    # every table and figure of the report is there (4 groups per scenario among them)
    assert got["tables"] >= 1 + 4 + 2 and got["images"] == len(list(out.glob("*.png")))
    assert shot.is_file() and shot.stat().st_size > 10_000
    # on a phone-width window the page still does not scroll sideways: the wide tables
    # scroll inside their boxes instead
    assert narrow["scrollWidth"] <= 700 and narrow["scrolling"] >= 1, narrow
