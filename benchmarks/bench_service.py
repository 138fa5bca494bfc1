"""Wall time of service ensembles: the default ensemble of one design, and how the cost grows with the ensemble's
size and the horizon, serially, on a local process pool and on a local Dask cluster.

Run by hand: ``python benchmarks/bench_service.py [--json] [--members 16] [--sizes 1 2 4] [--limits-mm 0.2 0.3]
[--backends process dask] [--skip-default]``.

The design is the paper's Jansen leg (``assembly="paper"``, 1 rev/s, the 20 N stance load) with its most loaded
pin in steel on bronze, from 0.1 mm to the limit, with the default service settings. ``default`` is what the issue
measures: ``--members`` members (16) to the 0.5 mm limit on every core. The scaling rows run smaller ensembles
(``--sizes``) to smaller limits (``--limits-mm``), so that the whole benchmark stays short. Every Dask scheduler
and worker listens on 127.0.0.1. The output names the CPU and the load average: compare ratios from one run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from _machine import cpu

from linkwear import Settings, load_mechanism
from linkwear.evaluate_clearance import ClearanceSettings
from linkwear.execution import Executor
from linkwear.materials import load_pair
from linkwear.service import ServiceSettings
from linkwear.studies.service import ServiceJob, most_loaded_pins, run_ensemble


def job(limit_mm: float) -> ServiceJob:
    mech, pair = load_mechanism("jansen"), load_pair("steel-bronze")
    settings = Settings(method="dense", **pair.settings_values())
    law = ClearanceSettings(radial_clearance=1e-4, hysteresis="calibrated", **pair.clearance_values())
    pins = most_loaded_pins(mech, mech.lengths(), "paper", settings, 1)
    return ServiceJob(mech, mech.lengths(), "paper", pins, settings, law, ServiceSettings(limit=limit_mm * 1e-3))


def timed(members: int, limit_mm: float, executor: Executor) -> dict:
    start = time.perf_counter()
    with executor:
        records = run_ensemble(job(limit_mm), members=members, seed=0, executor=executor)
    wall = time.perf_counter() - start
    return {
        "backend": executor.backend,
        "workers": executor.describe()["threads"],
        "members": members,
        "limit_mm": limit_mm,
        "wall_s": wall,
        "s_per_member": wall / members,
        "blocks": sum(r["blocks"] for r in records),
        "hours_mean": sum(r["hours"] for r in records) / members,
    }


def _dask_executor(workers: int):
    import distributed

    cluster = distributed.LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    return cluster, Executor("dask", scheduler=cluster.scheduler_address, chunk_size=1)


def run(args) -> dict:
    cores = os.cpu_count() or 1
    rows = []

    def executor(backend: str):
        if backend == "serial":
            return None, Executor("serial")
        if backend == "process":
            return None, Executor("process", workers=cores)
        return _dask_executor(cores)

    plan = [] if args.skip_default else [("process", args.members, 0.5)]
    plan += [("serial", n, lim) for n in args.sizes for lim in args.limits_mm]
    plan += [(b, max(args.sizes) * cores, args.limits_mm[0]) for b in args.backends]
    for backend, members, limit in plan:
        cluster, ex = executor(backend)
        try:
            rows.append(timed(members, limit, ex))
        finally:
            if cluster is not None:
                cluster.close()
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    return {"cpu": cpu(), "cores": cores, "load_average": list(os.getloadavg()), "rows": rows}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--members", type=int, default=16)
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 2])
    p.add_argument("--limits-mm", type=float, nargs="+", default=[0.15, 0.2])
    p.add_argument("--backends", nargs="*", default=["process", "dask"])
    p.add_argument("--skip-default", action="store_true")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    result = run(args)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"CPU: {result['cpu']} ({result['cores']} cores), load average {result['load_average']}")
    print(f"{'backend':8} {'workers':>7} {'members':>7} {'limit mm':>8} {'wall s':>8} {'s/member':>9} {'blocks':>6}")
    for r in result["rows"]:
        print(
            f"{r['backend']:8} {r['workers']:7d} {r['members']:7d} {r['limit_mm']:8.2f} {r['wall_s']:8.1f} "
            f"{r['s_per_member']:9.1f} {r['blocks']:6d}"
        )


if __name__ == "__main__":
    main()
