"""Wall time and peak memory of ``linkwear reproduce`` (the whole paper, both modes), with the time of each stage.

Run by hand: ``python benchmarks/bench_reproduce.py [--quick] [--workers N] [--out DIR] [--json]``. The command runs
as a child process from scratch (no ``--resume``) into ``--out`` (default: a temporary folder, removed afterwards).
Prints the total wall time, each stage's time (from the stages' ``done.json`` markers) and the peak memory: the
largest single process's peak RSS (``getrusage``), and, when psutil is installed, the peak of the summed RSS of
the whole process tree (the command and its pool workers), sampled every 0.2 s. ``--json`` prints one object.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from linkwear.report import paper as recipe_paper
from linkwear.studies import paper


def _tree_rss(proc) -> int:
    """Summed RSS [bytes] of a psutil process and its descendants (0 when they are gone)."""
    import psutil

    total = 0
    try:
        for p in [proc] + proc.children(recursive=True):
            try:
                total += p.memory_info().rss
            except psutil.Error:
                pass
    except psutil.Error:
        pass
    return total


def run(out: Path, *, quick: bool, workers: int | None) -> dict:
    """Run ``linkwear reproduce`` once into ``out``; return the wall time [s], peak memory [MB] and stage times."""
    cmd = [sys.executable, "-m", "linkwear.cli", "reproduce", "--out", str(out)]
    cmd += [] if workers is None else ["--workers", str(workers)]
    cmd += ["--quick"] if quick else []
    env = dict(os.environ, LINKWEAR_PROGRESS="0")
    start = time.perf_counter()
    child = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL)
    peak_tree = _watch(child)
    status = child.wait()
    wall = time.perf_counter() - start
    if status != 0:
        raise SystemExit(f"linkwear reproduce failed with exit status {status}")
    largest = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0  # kB on Linux
    markers = {p.parent.name: json.loads(p.read_text()) for p in (out / "stages").glob("*/done.json")}
    order = [s.name for s in recipe_paper.recipe(paper.RecipeConfig())]
    stages = {name: markers[name]["wall_s"] for name in order if name in markers}
    summary = json.loads((out / "summary.json").read_text())
    return {
        "wall_s": wall,
        "peak_rss_largest_process_MB": largest,
        "peak_rss_process_tree_MB": None if peak_tree is None else peak_tree / 2**20,
        "stages_s": stages,
        "verdict_counts": summary["verdict_counts"],
    }


def _watch(child) -> int | None:
    try:
        import psutil
    except ImportError:
        return None
    proc, peak = psutil.Process(child.pid), 0
    while child.poll() is None:
        peak = max(peak, _tree_rss(proc))
        time.sleep(0.2)
    return peak


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the --quick recipe instead of the paper's settings")
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes (default: none, as `linkwear reproduce` runs by default)",
    )
    parser.add_argument("--out", default=None, help="output folder (default: a temporary folder, then removed)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench-reproduce-"))
    try:
        figures = run(out, quick=args.quick, workers=args.workers)
    finally:
        if args.out is None:
            shutil.rmtree(out, ignore_errors=True)
    result = {"quick": args.quick, "workers": args.workers, "cpus": os.cpu_count(), **figures}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    tree = result["peak_rss_process_tree_MB"]
    largest = result["peak_rss_largest_process_MB"]
    workers = "serial" if (args.workers or 0) <= 1 else f"{args.workers} workers"
    print(
        f"linkwear reproduce ({'quick' if args.quick else 'full'} settings, {workers}, "
        f"{result['cpus']} CPUs): {result['wall_s']:.1f} s wall; peak RSS {largest:.0f} MB (largest process)"
        + ("" if tree is None else f", {tree:.0f} MB (whole process tree)")
    )
    for name, seconds in result["stages_s"].items():
        print(f"  {name:<28} {seconds:8.1f} s")
    print("  verdicts: " + ", ".join(f"{n} {v}" for v, n in result["verdict_counts"].items()))


if __name__ == "__main__":
    main()
