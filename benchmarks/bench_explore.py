"""Latency of ``linkwear explore``: from a slider change in the browser to the updated plots.

Starts the explorer (on 127.0.0.1, a free port) for the Jansen leg and for the 12-leg Strandbeest walker, opens
it in Debian's headless chromium (Playwright; nothing is downloaded), and times, in the page, from setting a
length slider's value to the frame drawn after the server's answer (the page's revision counter, which the
server sets last, has moved on). Each is timed once the server's fast path is compiled and in use (the first
views come from the dense path, which needs no compile); ``--dense`` times the dense path instead. Targets:
median <= 150 ms (leg), <= 300 ms (12-leg walker).

    python benchmarks/bench_explore.py [--changes N] [--only jansen|strandbeest-12]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import cpu  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update"]
ARGS += ["--disable-sync", "--no-first-run"]
TARGETS_MS = {"jansen": 150.0, "strandbeest-12": 300.0}

_CHANGE_JS = """async ([name, value]) => {
  const doc = Bokeh.documents[0];
  const state = doc.get_model_by_name("state");
  const before = state.data.revision[0];
  const answered = new Promise((resolve) => {
    const done = () => { if (state.data.revision[0] > before) resolve(); };
    state.change.connect(done);  // no polling: the page stays idle while the server works
  });
  const t0 = performance.now();
  doc.get_model_by_name(name).value = value;
  await answered;
  await new Promise((resolve) => requestAnimationFrame(() => resolve()));
  return performance.now() - t0;
}"""


def _start(subject: str, log_path: Path, dense: bool = False):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    log = log_path.open("w+", encoding="utf-8")
    command = [sys.executable, "-m", "linkwear.cli", "explore", subject, "--no-browser", "--port", "0"]
    command += ["--dense"] if dense else []
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=log, text=True, env=env)
    match = re.search(r"serving (\S+)", proc.stdout.readline())
    if not match:
        proc.terminate()
        raise SystemExit(f"bench_explore: the explorer for {subject} printed no address (see {log_path})")
    return proc, match.group(1), log


def _wait_for_fast(log_path: Path, timeout_s: float = 300.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if "fast path is compiled" in log_path.read_text(encoding="utf-8"):
            return True
        time.sleep(0.5)
    return False


def measure(browser, subject: str, changes: int, folder: Path, dense: bool = False) -> list:
    """Milliseconds from each slider change to the frame after the answer, for ``changes`` changes of ``b``."""
    log_path = folder / f"{subject}.log"
    proc, url, log = _start(subject, log_path, dense)
    try:
        if not dense and not _wait_for_fast(log_path):
            print(f"bench_explore: {subject}: the fast path did not compile; timing the dense path")
        page = browser.new_page(viewport={"width": 1500, "height": 1100})
        page.goto(url)
        page.wait_for_function(
            "() => Bokeh.documents.length > 0 && Bokeh.documents[0].get_model_by_name('state').data.revision[0] > 0",
            timeout=60_000,
        )
        page.wait_for_selector(".lw-total-wear input", timeout=60_000)
        times = []
        for n in range(changes + 2):  # two warm-up changes
            value = 41.5 + (0.2 if n % 2 == 0 else -0.2) * (1 + n % 3)
            elapsed = page.evaluate(_CHANGE_JS, ["slider-b", value])
            if n >= 2:
                times.append(elapsed)
        page.close()
        return times
    finally:
        proc.terminate()
        proc.wait(timeout=20)
        log.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--changes", type=int, default=20, help="slider changes timed per subject (default 20)")
    parser.add_argument("--dense", action="store_true", help="time the server's dense path (explore --dense)")
    parser.add_argument("--only", choices=list(TARGETS_MS), help="time one subject only")
    args = parser.parse_args(argv)
    from playwright.sync_api import sync_playwright

    print(f"CPU: {cpu()}")
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        for subject, target in TARGETS_MS.items():
            if args.only and subject != args.only:
                continue
            times = measure(browser, subject, args.changes, Path(tmp), args.dense)
            median = statistics.median(times)
            verdict = "ok" if median <= target else "OVER TARGET"
            path = "dense" if args.dense else "fast"
            print(
                f"{subject} ({path} path): slider change -> updated plots, median {median:.0f} ms "
                f"(min {min(times):.0f}, max {max(times):.0f}, n={len(times)}; target <= {target:.0f} ms: {verdict})"
            )
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
