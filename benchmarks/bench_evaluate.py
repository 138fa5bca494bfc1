"""Full evaluations per second: the fast path against the dense reference, latency, memory, and pylinkage.

Run by hand: ``python benchmarks/bench_evaluate.py [--json] [--batch 1000] [--repeat 5]``. Every figure is the
median over ``--repeat`` runs measured in this one process (min and max are printed too): the machine may be
shared, so compare ratios from one run rather than figures from different runs. The output names the CPU and
the 1-minute load average before and after the run, because the figures mean little without them.

A full evaluation is one design at 361 crank angles: kinematics with exact velocities and accelerations,
inverse dynamics with every pin force and the crank torque, both wear forms, the five gait metrics, the
assembly margin and the built-in checks. Where pylinkage is installed (``pip install pylinkage``; no linkwear
extra brings it), its numba-compiled kinematics-only trajectory of the same leg is timed as well.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import time

import numpy as np

from linkwear import Settings, evaluate, load_mechanism
from linkwear.kinematics import crank_angles, solve

ANGLES = 361


def perturbed_designs(n: int, seed: int = 0, spread: float = 0.03) -> np.ndarray:
    """``n`` Jansen designs with every length scaled by 1 + N(0, spread), shape (n, 13) [m]."""
    mech = load_mechanism("jansen")
    rng = np.random.default_rng(seed)
    return mech.default_lengths() * (1.0 + spread * rng.standard_normal((n, mech.n_lengths)))


def _times(function, repeat: int) -> list:
    out = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        out.append(time.perf_counter() - start)
    return out


def _stats(values) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def time_method(lengths, method: str, repeat: int) -> dict:
    """Designs per second of one batched call (no traces kept, as the studies call it)."""
    settings = Settings(angles=ANGLES, method=method)
    evaluate("jansen", lengths[:2], assembly="paper", settings=settings, traces=False)  # compile / warm up
    times = _times(lambda: evaluate("jansen", lengths, assembly="paper", settings=settings, traces=False), repeat)
    return _stats([lengths.shape[0] / t for t in times])


def time_single(lengths, repeat: int) -> dict:
    """Latency of one design on the fast path [ms]."""
    settings = Settings(angles=ANGLES, method="fast")  # the default, "auto", runs single designs densely
    one = lengths[:1]
    times = _times(lambda: evaluate("jansen", one, assembly="paper", settings=settings, traces=False), repeat * 20)
    return _stats([1e3 * t for t in times])


def pylinkage_rate(repeat: int) -> dict | None:
    """pylinkage's numba kinematics-only trajectories per second for the same Jansen leg, or None."""
    try:
        import pylinkage as pl
    except ImportError:
        return None
    mech = load_mechanism("jansen")
    kin = solve(mech, mech.default_lengths()[None], "paper", crank_angles(ANGLES), 2 * np.pi)
    start = {name: kin.pos[0, 0, mech.point_index(name)] for name in mech.points}
    mm = dict(zip(mech.length_names, mech.default_lengths(), strict=True))
    o, g = pl.Ground(0.0, 0.0, name="O"), pl.Ground(-mm["a"], -mm["l"], name="G")
    crank = pl.Crank(o, mm["m"], angular_velocity=2 * np.pi / ANGLES, name="J1")
    joints = {"O": o, "G": g, "J1": crank}
    for step in mech.steps:
        (p1, p2), (r1, r2) = step.parents, [e(mm) for e in step.exprs]
        x, y = start[step.point]
        joints[step.point] = pl.RRRDyad(joints[p1], joints[p2], r1, r2, x=x, y=y, name=step.point)
    linkage = pl.Linkage(list(joints.values()))
    linkage.step_fast(iterations=ANGLES)  # compile
    n = 200
    times = _times(lambda: [linkage.step_fast(iterations=ANGLES) for _ in range(n)], repeat)
    return {**_stats([n / t for t in times]), "version": pl.__version__}


def cpu_name() -> str:
    """The CPU's model name and its widest SIMD extension (what the numba kernels can use)."""
    try:
        text = open("/proc/cpuinfo", encoding="utf-8").read()
    except OSError:
        return platform.processor() or platform.machine()
    model = next((line.split(":", 1)[1].strip() for line in text.splitlines() if line.startswith("model name")), "?")
    flags = set(next((line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")), []))
    simd = next((name for name in ("avx512f", "avx2", "avx", "sse4_2") if name in flags), "no AVX")
    return f"{model}, {os.cpu_count()} CPUs, {simd.upper().replace('AVX512F', 'AVX-512')}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    lengths = perturbed_designs(args.batch)
    fast = time_method(lengths, "fast", args.repeat)
    dense = time_method(lengths[: max(50, args.batch // 10)], "dense", max(1, args.repeat // 2))
    single = time_single(lengths, args.repeat)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    pyl = pylinkage_rate(args.repeat)
    result = {
        "batch": args.batch,
        "angles": ANGLES,
        "repeat": args.repeat,
        "fast_designs_per_s": fast["median"],
        "fast_designs_per_s_min_max": [fast["min"], fast["max"]],
        "reference_designs_per_s": dense["median"],
        "reference_designs_per_s_min_max": [dense["min"], dense["max"]],
        "ratio": fast["median"] / dense["median"],
        "single_design_ms": single["median"],
        "single_design_ms_min_max": [single["min"], single["max"]],
        "peak_memory_mb": peak,
        "cpu": cpu_name(),
        "load_average_1min": [load_before, os.getloadavg()[0]],
    }
    if pyl is not None:
        result["pylinkage_trajectories_per_s"] = pyl["median"]
        result["pylinkage_trajectories_per_s_min_max"] = [pyl["min"], pyl["max"]]
        result["pylinkage_version"] = pyl["version"]
        result["fast_over_pylinkage"] = fast["median"] / pyl["median"]
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"batch of {args.batch} perturbed Jansen designs, {ANGLES} angles, medians of {args.repeat} runs")
    print(f"  on {result['cpu']}; 1-minute load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after")
    print(f"  fast path       {fast['median']:10.0f} designs/s  (min {fast['min']:.0f}, max {fast['max']:.0f})")
    print(f"  dense reference {dense['median']:10.0f} designs/s  (min {dense['min']:.0f}, max {dense['max']:.0f})")
    print(f"  ratio           {result['ratio']:10.1f} x")
    print(f"  single design   {single['median']:10.2f} ms")
    print(f"  peak memory     {peak:10.0f} MB")
    if pyl is not None:
        print(
            f"  pylinkage {pyl['version']} kinematics only {pyl['median']:10.0f} trajectories/s "
            f"(linkwear full evaluation / pylinkage kinematics = {result['fast_over_pylinkage']:.2f})"
        )


if __name__ == "__main__":
    main()
