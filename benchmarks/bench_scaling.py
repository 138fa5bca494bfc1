"""Throughput of one batch on each backend: serial, a local process pool, and a Dask LocalCluster.

Run by hand: ``python benchmarks/bench_scaling.py [--json] [--batch 4096] [--angles 361] [--repeat 5]
[--workers 2] [--chunk-size 256]``. Every backend evaluates the same batch of perturbed Jansen designs (paper
mode) through :func:`linkwear.execution.evaluate_batch`. Each is warmed up first (pool and workers started,
kernel loaded); then the backends are timed in turn for ``--repeat`` rounds, so that a change in the machine's
load hits them alike. Prints the median and min-max designs/s per backend, and checks that every backend
returned the serial numbers bit for bit. ``--json`` prints one JSON object instead.

Backends: ``serial`` (one process; the compiled kernel splits the batch over LINKWEAR_THREADS threads, by
default every core), ``serial-1-thread`` (the same with one kernel thread: the per-core figure), ``process``
(a spawn pool of ``--workers`` processes, one kernel thread each) and ``dask`` (a LocalCluster of ``--workers``
one-thread worker processes on 127.0.0.1, reached over TCP like a remote cluster).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import time

import numpy as np

from linkwear import Settings, load_mechanism
from linkwear.execution import DEFAULT_CHUNK, Executor, evaluate_batch


def perturbed_designs(n: int, seed: int = 0, spread: float = 0.03) -> np.ndarray:
    """``n`` Jansen designs with every length scaled by 1 + N(0, spread), shape (n, 13) [m]."""
    rng = np.random.default_rng(seed)
    return MECH.default_lengths() * (1.0 + spread * rng.standard_normal((n, MECH.n_lengths)))


BACKENDS = ("serial", "serial-1-thread", "process", "dask")
MECH = load_mechanism("jansen")


def time_batch(executor: Executor, lengths, settings) -> tuple:
    """(wall time [s], summaries) of one batch on ``executor``."""
    start = time.perf_counter()
    out = evaluate_batch(MECH, lengths, assembly="paper", settings=settings, executor=executor)
    return time.perf_counter() - start, out


def _kernel_threads(n: int | None):
    """Set the serial kernel's thread count (None: leave it); returns the previous count."""
    from linkwear import fast

    previous = fast.THREADS
    if n is not None:
        fast.THREADS = n
    return previous


def run(args) -> dict:
    """Warm every backend up, then time them in turn, ``repeat`` rounds (so that load changes hit all alike)."""
    lengths = perturbed_designs(args.batch)
    settings = Settings(angles=args.angles)
    times = {name: [] for name in BACKENDS}
    with contextlib.ExitStack() as stack:
        executors = {name: stack.enter_context(stack.enter_context(_executor(name, args))) for name in BACKENDS}
        for ex in executors.values():  # warm-up: pools started, kernels loaded on every worker
            evaluate_batch(MECH, lengths[: 16 * ex.n_workers], assembly="paper", settings=settings, executor=ex)
        outputs = {}
        for _ in range(args.repeat):
            for name, ex in executors.items():
                previous = _kernel_threads(1 if name == "serial-1-thread" else None)
                try:
                    elapsed, outputs[name] = time_batch(ex, lengths, settings)
                finally:
                    _kernel_threads(previous)
                times[name].append(elapsed)
        described = {name: ex.describe() for name, ex in executors.items()}
    ref = outputs["serial"]
    results = {name: _figures(args.batch, times[name], described[name], outputs[name], ref) for name in BACKENDS}
    return {
        "batch": args.batch,
        "angles": args.angles,
        "repeat": args.repeat,
        "cpus": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "backends": results,
    }


def _figures(batch, times, described, out, ref) -> dict:
    rates = [batch / t for t in times]
    return {
        "designs_per_s": statistics.median(rates),
        "designs_per_s_min": min(rates),
        "designs_per_s_max": max(rates),
        "batch_s_median": statistics.median(times),
        "executor": described,
        "identical_to_serial": all(np.array_equal(ref[k], out[k], equal_nan=True) for k in ref),
    }


class _executor:
    """The Executor of one backend, with the LocalCluster it needs (closed on exit)."""

    def __init__(self, name, args):
        self.name, self.args, self.cluster = name, args, None

    def __enter__(self) -> Executor:
        chunk = self.args.chunk_size
        if self.name == "process":
            return Executor("process", workers=self.args.workers, chunk_size=chunk)
        if self.name == "dask":
            from distributed import LocalCluster

            self.cluster = LocalCluster(
                n_workers=self.args.workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            )
            return Executor("dask", scheduler=self.cluster.scheduler_address, chunk_size=chunk)
        return Executor("serial", chunk_size=chunk)

    def __exit__(self, *exc):
        if self.cluster is not None:
            self.cluster.close()
        return False


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=4096, help="designs per batch")
    parser.add_argument("--angles", type=int, default=361, help="crank angles per revolution")
    parser.add_argument("--repeat", type=int, default=5, help="timed batches per backend")
    parser.add_argument("--workers", type=int, default=2, help="pool processes and Dask workers")
    parser.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK, help="designs per task at most")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    result = run(args)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(
        f"batch of {args.batch} Jansen designs at {args.angles} angles, median of {args.repeat} "
        f"(load average {result['load_average_1min']:.1f} on {result['cpus']} CPUs):"
    )
    for name, r in result["backends"].items():
        workers, same = r["executor"]["workers"], r["identical_to_serial"]
        print(
            f"  {name:16s} {r['designs_per_s']:8.0f} designs/s (min {r['designs_per_s_min']:.0f}, max "
            f"{r['designs_per_s_max']:.0f}); {workers} worker(s), identical to serial: {same}"
        )


if __name__ == "__main__":
    main()
