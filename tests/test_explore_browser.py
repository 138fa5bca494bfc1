"""``linkwear explore`` in a real browser: Debian's chromium, headless, driven by Playwright (no downloads).

One server (on 127.0.0.1, a free port) is opened on a tiny results folder written in the ``optimize`` format,
so the page has its Pareto front. Each test loads the page afresh. The displayed total wear is compared with
``linkwear evaluate --json`` run as a separate process; the exported DXF is read back with ezdxf.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from linkwear.cli import main

CHROMIUM = Path("/usr/bin/chromium")
playwright_api = pytest.importorskip("playwright.sync_api", reason="Playwright for Python is not installed")
pytest.importorskip("bokeh", reason="bokeh is not installed")
if not CHROMIUM.exists():
    pytest.skip("Debian's chromium is not at /usr/bin/chromium", allow_module_level=True)

ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
BASE = {"a": 38.0, "b": 41.5, "c": 39.3, "d": 40.1, "e": 55.8, "f": 39.4, "g": 36.7, "h": 65.7}
BASE |= {"i": 49.0, "j": 50.0, "k": 61.9, "l": 7.8, "m": 15.0}
FRONT = [("D1", 0.8, 0.9, {"b": 43.0, "j": 51.0}), ("D2", 0.95, 0.7, {"b": 40.0, "k": 60.0})]
FRONT += [("D3", 1.05, 0.6, {"c": 40.5, "d": 41.0})]
WAIT_MS = 15_000
_STATE = "Bokeh.documents[0].get_model_by_name('state').data"
"""The page's state in the browser: its revision counter (the server sets it last) and its query string."""
_SHOWN_JS = f"() => Bokeh.documents.length > 0 && {_STATE}.revision[0] > 0"

_POINTS_JS = """(name) => {
  const doc = Bokeh.documents[0];
  const model = doc.get_model_by_name(name);
  const find = (v) => {
    if (v.model === model) return v;
    for (const c of (v.child_views ?? [])) { const r = find(c); if (r) return r; }
    return null;
  };
  for (const root of Bokeh.index) {
    const v = find(root);
    if (v) {
      const src = doc.get_model_by_name("pareto-source").data;
      const r = v.canvas_view.el.getBoundingClientRect();
      return src.x.map((x, i) => [r.left + v.frame.x_scale.compute(x), r.top + v.frame.y_scale.compute(src.y[i])]);
    }
  }
  return null;
}"""


def _write_results(folder: Path):
    """A results folder in the ``linkwear optimize`` format: summary.json and front.csv (three designs)."""
    folder.mkdir()
    summary = {"mechanism": "jansen", "assembly": "strandbeest", "settings": {"speed_rev_s": 1.0, "load_N": 20.0}}
    summary["baseline"] = {"lengths_mm": BASE}
    (folder / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    lines = [",".join(["design", "seed", *(f"{n}_mm" for n in BASE), "f1", "f2"])]
    for label, f1, f2, change in FRONT:
        lengths = BASE | change
        lines.append(",".join([label, "0", *(f"{lengths[n]:g}" for n in BASE), str(f1), str(f2)]))
    (folder / "front.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("explore")
    _write_results(root / "results")
    log = (root / "server.log").open("w+", encoding="utf-8")
    command = [sys.executable, "-m", "linkwear.cli", "explore", str(root / "results"), "--no-browser", "--port", "0"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=log, text=True, env=os.environ.copy())
    try:
        line = proc.stdout.readline()
        match = re.search(r"serving (http://127\.0\.0\.1:\d+/)\S*", line)
        assert match, f"no address printed: {line!r}"
        yield {"url": match.group(1), "log": root / "server.log"}
    finally:
        proc.terminate()
        proc.wait(timeout=20)
        log.close()


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as pw:
        chromium = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser, server):
    context = browser.new_context(viewport={"width": 1500, "height": 1100}, accept_downloads=True)
    page = context.new_page()
    page.problems = []
    page.on("console", lambda m: page.problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page.problems.append(str(e)))
    page.goto(server["url"])
    page.wait_for_function(_SHOWN_JS, timeout=WAIT_MS)
    page.locator(".lw-total-wear input").wait_for(timeout=WAIT_MS)
    yield page
    context.close()


def _revision(page) -> int:
    return int(page.evaluate(f"() => {_STATE}.revision[0]"))


def _after(page, action, *, since=None):
    """Run ``action`` and wait for the server's answer (the page's revision counter moves on)."""
    before = _revision(page) if since is None else since
    action()
    page.wait_for_function(f"() => {_STATE}.revision[0] > {before}", timeout=WAIT_MS)


def _total(page) -> str:
    return page.locator(".lw-total-wear input").input_value().strip()


def _evaluate_total(lengths: dict) -> str:
    """The total wear ``linkwear evaluate --json`` gives for ``lengths`` [mm], at the page's display precision."""
    sets = [f"{k}={v:g}" for k, v in lengths.items()]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["evaluate", "jansen", "--json", "--set", *sets]) == 0
    record = json.loads(out.getvalue())
    return f"{record['wear_total_mean_m3'] * 1e9:.4e}"


def _field(page, name: str) -> float:
    return float(page.locator(f".lw-field-{name} input").input_value())


def _type(page, name: str, text: str):
    box = page.locator(f".lw-field-{name} input")
    box.fill(text)
    box.press("Enter")


def test_the_page_loads_without_console_errors_and_shows_the_baseline_wear(page):
    assert _total(page) == _evaluate_total(BASE)
    assert page.url.split("?", 1)[1].startswith("mechanism=jansen")
    assert page.problems == []


def test_moving_a_slider_changes_the_total_wear_to_what_evaluate_gives(page):
    handle = page.locator(".lw-slider-c .noUi-handle")
    handle.focus()

    def press():
        for _ in range(5):
            handle.press("ArrowRight")

    _after(page, press)
    page.wait_for_function(  # the fifth step's answer (five steps of 0.1 mm)
        f"() => {_STATE}.url[0].includes('c=39.8&')", timeout=WAIT_MS
    )
    c = _field(page, "c")
    assert math.isclose(c, 39.8, abs_tol=1e-9)
    assert _total(page) == _evaluate_total(BASE | {"c": c})
    assert "c=39.8" in page.url
    assert page.problems == []


def test_a_design_that_does_not_assemble_says_where_and_keeps_the_last_good_one(page):
    good = _total(page)
    _after(page, lambda: _type(page, "b", "80"))
    status = page.locator(".lw-status .lw-text").inner_text()
    assert "does not assemble" in status and "step 'J2'" in status and "147.6-235.3" in status
    drawn = page.evaluate("() => Bokeh.documents[0].get_model_by_name('failure').text")
    assert "step J2" in drawn and "148-235" in drawn  # on the drawing too
    assert _total(page) == good  # the page never blanks
    assert page.problems == []


def test_clicking_a_pareto_point_loads_that_designs_lengths(page):
    points = page.evaluate(_POINTS_JS, "pareto")
    assert points and len(points) == len(FRONT)
    _after(page, lambda: page.mouse.click(*points[1]))
    label, _, _, change = FRONT[1]
    for name, value in (BASE | change).items():
        assert math.isclose(_field(page, name), value, abs_tol=1e-9), name
    assert _total(page) == _evaluate_total(BASE | change)
    assert label in page.locator(".lw-status .lw-text").inner_text()


def test_bad_values_get_an_inline_message_and_no_traceback(page, server):
    total = _total(page)
    message = page.locator(".lw-message-d .lw-text")
    for text, reason in (("-3", "out of range"), ("", "empty"), ("abc", "not a number"), ("nan", "not a finite")):
        _type(page, "d", text)
        page.wait_for_function(
            "(r) => Bokeh.documents[0].get_model_by_name('message-d').text.includes(r)", arg=reason, timeout=WAIT_MS
        )
        assert "length d" in message.inner_text() and reason in message.inner_text()
        assert _total(page) == total  # the design is unchanged
    _after(page, lambda: _type(page, "d", "40.5"))
    assert page.locator(".lw-message-d .lw-text").count() == 0  # a good value clears the message
    assert "Traceback" not in server["log"].read_text(encoding="utf-8")
    assert page.problems == []


def test_the_exported_dxf_downloads_and_its_holes_are_the_link_lengths(page, tmp_path):
    from linkwear.explore.app import export_function

    if export_function() is None:
        pytest.skip("the export module (linkwear.report.parts_files) is not in this tree yet")
    ezdxf = pytest.importorskip("ezdxf")
    import numpy as np

    with page.expect_download(timeout=WAIT_MS) as download:
        page.locator(".bk-btn-primary").click()
    path = tmp_path / download.value.suggested_filename
    download.value.save_as(path)
    assert path.suffix == ".dxf"
    circles = ezdxf.readfile(path).modelspace().query("CIRCLE[layer=='HOLES']")
    holes = np.array([(e.dxf.center.x, e.dxf.center.y) for e in circles])
    distances = np.linalg.norm(holes[:, None] - holes[None], axis=-1)
    # every link between two joints (h and i end at the foot point, a plate corner with no hole)
    for name in ("b", "c", "d", "e", "f", "g", "j", "k", "m"):
        assert np.abs(distances - BASE[name]).min() <= 1e-6, name


def test_an_exported_svg_opens_in_chromium_with_no_two_parts_overlapping(browser, tmp_path):
    """The whole 12-leg machine's sheet, as chromium lays it out: every part's outline has a box (it rendered),
    there are as many as the parts list counts, and no two boxes overlap (the browser's geometry, not ours)."""
    import csv

    assert main(["export", "strandbeest-12", "--out", str(tmp_path), "--format", "svg"]) == 0
    svg = tmp_path / "strandbeest-12-parts.svg"
    with (tmp_path / "strandbeest-12-parts.csv").open(encoding="utf-8") as fh:
        pieces = sum(int(row["count"]) for row in csv.DictReader(fh))
    context = browser.new_context()
    page = context.new_page()
    problems = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.goto(svg.resolve().as_uri())
    boxes = page.evaluate(
        """() => Array.from(document.querySelectorAll('#OUTLINE > *')).map((e) => {
             const b = e.getBBox(); return [b.x, b.y, b.x + b.width, b.y + b.height]; })"""
    )
    context.close()
    assert not problems, problems
    assert len(boxes) == pieces and all(x1 > x0 and y1 > y0 for x0, y0, x1, y1 in boxes)
    for i, (ax0, ay0, ax1, ay1) in enumerate(boxes):
        for bx0, by0, bx1, by1 in boxes[i + 1 :]:
            assert ax1 <= bx0 or bx1 <= ax0 or ay1 <= by0 or by1 <= ay0, "two parts overlap on the sheet"
