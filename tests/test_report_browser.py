"""The --quick report in a real browser: headless Chromium loads it offline, every image decodes, no errors, and
the findings come first, on the first screen.

The report is copied alone into an empty folder, so it can only show its figures if they are embedded. A small
probe script is added to the copy (the report itself has none): it records every error event (scripts and failed
resources) and, on load, each image's naturalWidth and where each heading is on the page, and writes them into
the DOM, which ``--dump-dom`` prints.
A screenshot of the report is kept in ``test-artifacts/`` (or ``$LINKWEAR_TEST_ARTIFACTS``).
"""

import html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from PIL import Image
from test_reproduce import quick_run

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
ARTIFACTS = Path(os.environ.get("LINKWEAR_TEST_ARTIFACTS", Path(__file__).resolve().parents[1] / "test-artifacts"))
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-extensions",
    "--disable-default-apps",
]
WIDTH = 1400

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")

PROBE_HEAD = """<script>window.__lwErrors = [];
window.addEventListener('error', function (e) {
  var t = e.target || {};
  window.__lwErrors.push(String(e.message || t.src || t.href || 'error event'));
}, true);</script>"""
PROBE_TAIL = """<script>window.addEventListener('load', function () {
  var images = Array.prototype.slice.call(document.images);
  var heads = Array.prototype.slice.call(document.querySelectorAll('h2[id], h3[id]'));
  var result = {n: images.length, widths: images.map(function (i) { return i.naturalWidth; }),
                alts: images.map(function (i) { return i.alt; }), errors: window.__lwErrors,
                headings: heads.map(function (h) {
                  return {id: h.id, top: h.getBoundingClientRect().top + window.scrollY}; })};
  var pre = document.createElement('pre'); pre.id = 'lw-probe'; pre.textContent = JSON.stringify(result);
  document.body.appendChild(pre);
});</script>"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    return quick_run(tmp_path_factory) / "report.html"


def _chromium(tmp_path, *args, timeout=120):
    profile = tmp_path / "profile"
    cmd = [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture(scope="module")
def probed(report, tmp_path_factory):
    """What the probe saw of the report, loaded alone (no files beside it) in a window WIDTH wide."""
    tmp_path = tmp_path_factory.mktemp("browser")
    alone = tmp_path / "alone"
    alone.mkdir()
    text = report.read_text(encoding="utf-8")
    assert "<script" not in text  # the report needs no scripts
    probed = text.replace("<head>", "<head>" + PROBE_HEAD, 1).replace("</body>", PROBE_TAIL + "</body>", 1)
    page = alone / "report.html"
    page.write_text(probed, encoding="utf-8")
    run = _chromium(tmp_path, f"--window-size={WIDTH},1000", "--virtual-time-budget=20000", "--dump-dom", page.as_uri())
    found = re.search(r'<pre id="lw-probe">(.*?)</pre>', run.stdout, re.S)
    assert found, f"the probe did not run; chromium said: {run.stderr[-2000:]}"
    return text, json.loads(html.unescape(found.group(1)))


def test_every_image_loads_and_no_errors(probed):
    text, result = probed
    expected = text.count("<img ")
    assert result["n"] == expected >= 23  # 10 figures x 2 modes, 2 mode figures, the animation
    broken = [alt for alt, width in zip(result["alts"], result["widths"], strict=True) if not width > 0]
    assert broken == []
    assert result["errors"] == []


def test_findings_come_first_on_screen(probed):
    _, result = probed
    order = ["findings", "wrong", "physical", "modes", "claims", "run", "figures", "tables"]
    assert [h["id"] for h in result["headings"] if h["id"] in order] == order  # in this order, each once
    top = {h["id"]: h["top"] for h in result["headings"]}
    assert [top[h] for h in order] == sorted(top[h] for h in order)
    assert top["findings"] < 1000 and top["wrong"] < 1000, "the findings start on the first screen"


def test_screenshot_is_kept(report, tmp_path):
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / "report-quick.png"
    shot.unlink(missing_ok=True)
    run = _chromium(
        tmp_path, f"--window-size={WIDTH},5000", "--hide-scrollbars", f"--screenshot={shot}", report.as_uri()
    )
    assert shot.is_file(), run.stderr[-2000:]
    with Image.open(shot) as im:
        assert im.size == (WIDTH, 5000)
        colours = im.convert("RGB").resize((64, 200)).getcolors(64 * 200)
    assert colours is None or len(colours) > 20  # a page with content, not a blank one
