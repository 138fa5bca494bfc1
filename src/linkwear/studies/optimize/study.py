"""The whole optimisation study: every seed under each set of floors, merged fronts, and the random search."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...execution import Executor, spawn_seeds
from ...mechanism import Mechanism, load_mechanism
from ...space import DesignSpace
from .. import io
from .checkpoint import clear_checkpoints
from .configuration import StudyConfig, design_space
from .criteria import Criteria, nondominated
from .problem import LinkageProblem, baseline_metrics, describe, mixed_sample
from .records import Front, representative_record
from .runs import RandomSearch, random_search, run_seed
from .summary import settings_record, summary_record


# ------------------------------------------------------------------------------------------ merged fronts
def merge_fronts(runs: list) -> tuple:
    """The non-dominated, de-duplicated union of the runs' fronts, sorted by f1: ``(x, seed_index)``."""
    x = np.vstack([r.x for r in runs]) if runs else np.empty((0, 0))
    f = np.vstack([r.f for r in runs]) if runs else np.empty((0, 2))
    seed_index = np.concatenate([np.full(len(r.f), n) for n, r in enumerate(runs)]).astype(int)
    keep = nondominated(f)
    x, f, seed_index = x[keep], f[keep], seed_index[keep]
    _, first = np.unique(x, axis=0, return_index=True)
    first = np.sort(first)
    x, f, seed_index = x[first], f[first], seed_index[first]
    order = np.lexsort((f[:, 1], f[:, 0]))
    return x[order], seed_index[order]


# ---------------------------------------------------------------------------------------- floors and study
@dataclass(frozen=True)
class FloorRun:
    """The merged result of every seed under one set of floors.

    Attributes
    ----------
    floors : (float, float, float) [-], the step, clearance and duty floors
    runs : tuple of SeedRun
    front : Front, the merged non-dominated front, sorted by f1
    """

    floors: tuple
    runs: tuple
    front: Front

    @property
    def clearance_floor(self) -> float:
        return float(self.floors[1])


@dataclass(frozen=True)
class _Context:
    space: DesignSpace
    baseline: dict
    config: StudyConfig
    assembly: str
    executor: object
    seeds: tuple
    checkpoint_dir: Path | None
    resume: bool
    fingerprint: dict
    progress: bool
    log: object

    def problem(self, floors) -> LinkageProblem:
        criteria = Criteria(
            self.baseline, self.config.weight, tuple(floors), self.config.wear, self.config.min_transmission
        )
        return LinkageProblem(
            self.space, criteria, assembly=self.assembly, settings=self.config.settings, executor=self.executor
        )

    def path(self, name: str):
        return None if self.checkpoint_dir is None else self.checkpoint_dir / name


def _optimize_floors(ctx: _Context, floors: tuple) -> FloorRun:
    problem = ctx.problem(floors)
    runs = []
    for n, seed in enumerate(ctx.seeds):
        label = f"seed {n + 1}/{len(ctx.seeds)}, clearance floor {floors[1]:g}"
        run = run_seed(
            problem,
            mixed_sample(ctx.space, ctx.config.pop, seed, sigma=ctx.config.sigma),
            seed=seed,
            gens=ctx.config.gens,
            reference_point=ctx.config.reference_point,
            algorithm=ctx.config.algorithm,
            checkpoint=ctx.path(f"floor-{floors[1]:g}-seed-{n}.npz"),
            resume=ctx.resume,
            fingerprint={**ctx.fingerprint, "floors": list(floors), "seed": int(seed)},
            label=label if ctx.progress else None,
        )
        ctx.log(
            f"{label}: {len(run.history)} generations, {int(run.history[-1, 1])} evaluations, "
            f"{len(run.f)} front designs, hypervolume {run.hypervolume_final:.4f}"
        )
        runs.append(run)
    x, seed_index = merge_fronts(runs)
    return FloorRun(floors=tuple(floors), runs=tuple(runs), front=describe(problem, x, seed_index))


@dataclass(frozen=True)
class OptimizationResult:
    """Everything the study found; :meth:`summary` is the ``summary.json`` record.

    Attributes
    ----------
    mechanism : Mechanism
    assembly : str
    config : StudyConfig
    space : DesignSpace
    seeds : dict, ``{"base", "runs", "random"}``
    baseline : dict, the baseline's :func:`design_metrics` (floats)
    main : FloorRun, the run with ``config.floors``
    floors : tuple of FloorRun, one per clearance floor of ``config.clearance_floors``
    random : RandomSearch
    settings : dict, :func:`settings_record`
    executor : dict, where the batches ran
    """

    mechanism: Mechanism
    assembly: str
    config: StudyConfig
    space: DesignSpace
    seeds: dict
    baseline: dict
    main: FloorRun
    floors: tuple
    random: RandomSearch
    settings: dict
    executor: dict

    @property
    def criteria(self) -> Criteria:
        return Criteria(
            self.baseline, self.config.weight, self.main.floors, self.config.wear, self.config.min_transmission
        )

    @property
    def front(self) -> Front:
        return self.main.front

    @property
    def representative(self) -> dict | None:
        return representative_record(self.space, self.front, self.baseline, self.seeds["runs"])

    def summary(self) -> dict:
        """The JSON-ready summary (see docs/optimize.md for every key)."""
        return summary_record(self)


def run_optimization(
    mechanism="jansen",
    *,
    assembly: str | None = None,
    config: StudyConfig | None = None,
    baseline_mm: dict | None = None,
    executor: Executor | None = None,
    checkpoint_dir=None,
    resume: bool = False,
    progress: bool = True,
    log=None,
) -> OptimizationResult:
    """Run the whole optimisation study: NSGA-II per seed, merged front, floors and random search.

    Parameters
    ----------
    mechanism : Mechanism, or a built-in name or a description file path
    assembly : str, assembly mode (default: the mechanism's default)
    config : StudyConfig (default: the paper's settings)
    baseline_mm : mapping of link -> length [mm] overriding the mechanism's default baseline
    executor : Executor, where batches run (default: serial); the caller opens and closes it
    checkpoint_dir : path or None, where every run checkpoints each generation
    resume : bool, reuse finished runs in ``checkpoint_dir`` and continue an unfinished one
    progress : bool, progress bars on stderr
    log : callable(str) or None, told about each finished run

    Returns
    -------
    OptimizationResult
    """
    mech = load_mechanism(mechanism)
    mode = mech.assembly(assembly).name
    config = config or StudyConfig()
    space = design_space(mech, config, mech.lengths(baseline_mm))
    executor = executor or Executor()
    spawned = spawn_seeds(config.seed, config.seeds + 1)
    seeds = {"base": config.seed, "runs": spawned[1:], "random": spawned[0]}
    baseline = baseline_metrics(space, assembly=mode, settings=config.settings, wear=config.wear, executor=executor)
    record = settings_record(mech, mode, space, config)
    ctx = _context(space, baseline, config, mode, executor, seeds, checkpoint_dir, resume, record, progress, log)
    main = _optimize_floors(ctx, config.floors)
    floors = tuple(
        main if cf == config.floor else _optimize_floors(ctx, (config.floor, cf, config.floor))
        for cf in config.clearance_floors
    )
    return OptimizationResult(
        mechanism=mech,
        assembly=mode,
        config=config,
        space=space,
        seeds=seeds,
        baseline=baseline,
        main=main,
        floors=floors,
        random=_random_search(ctx, seeds["random"]),
        settings=_ran(record, main, floors),
        executor=executor.describe(),
    )


def _random_search(ctx: _Context, seed: int) -> RandomSearch:
    return random_search(
        ctx.problem(ctx.config.floors),
        ctx.config.samples,
        seed,
        checkpoint=ctx.path("random.npz"),
        resume=ctx.resume,
        fingerprint={**ctx.fingerprint, "random": int(seed)},
        progress="random search" if ctx.progress else None,
    )


def _ran(record: dict, main: FloorRun, floors: tuple) -> dict:
    """The settings ``record`` with the description of the algorithm objects that ran (one for every run)."""
    described = {run.algorithm for floor in (main, *floors) for run in floor.runs}
    if described != {record["algorithm"]}:  # the checkpoints' content key named another algorithm
        raise RuntimeError(f"The runs' algorithms {sorted(described)} are not the recorded {record['algorithm']!r}.")
    return {**record, "algorithm": described.pop()}


def _context(space, baseline, config, mode, executor, seeds, checkpoint_dir, resume, record, progress, log):
    directory = None if checkpoint_dir is None else Path(checkpoint_dir)
    if directory is not None and not resume and directory.is_dir():
        clear_checkpoints(directory)
    return _Context(
        space=space,
        baseline=baseline,
        config=config,
        assembly=mode,
        executor=executor,
        seeds=tuple(seeds["runs"]),
        checkpoint_dir=directory,
        resume=resume,
        fingerprint=io.content_key(space.mechanism, settings=record),
        progress=progress,
        log=log or (lambda message: None),
    )
