"""The paper's whole study as one recipe of named stages: ``linkwear reproduce``.

The recipe runs, in both Jansen assembly modes (``paper``: the mode the paper's numbers come from; ``strandbeest``:
the physical leg), the evaluations of the baseline and the optimised designs, the optimisation at the paper's
settings (:mod:`linkwear.studies.optimize`), the envelope, elasticities, Sobol indices
(:mod:`linkwear.studies.sensitivity`) and the tolerance Monte Carlo (:mod:`linkwear.studies.tolerance`), and the
torque cross-checks (energy method and Exudyn, :mod:`linkwear.verify`); then it draws every figure, writes every
table and builds ``summary.json`` and ``report.html``.

Each stage is a function that reads earlier stages' results from ``DIR/stages/<name>/`` and writes its own
outputs there (atomically): ``result.json`` and, for the stages whose objects later stages draw, ``result.npz``
(data only, see :func:`linkwear.studies.io.save_objects`), and last a marker ``done.json`` with the hash of its
settings (and of the stages it reads, the mechanism description's content and linkwear's version) and the
SHA-256 of every output. With ``resume=True`` a stage whose marker and hash are in place and whose outputs are
unchanged since (by content) is skipped; a stage whose output was edited, truncated or removed is redone; an unfinished
optimisation, Sobol or tolerance stage continues from its own checkpoints. Every random step is seeded from
:attr:`RecipeConfig.seed` and every seed is recorded, so a resumed run gives the same ``summary.json`` as an
uninterrupted one (only the ``timing`` key differs).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import sys
import time
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from .. import __version__
from ..evaluate import Settings, evaluate
from ..execution import Executor
from ..mechanism import load_mechanism
from ..report.records import evaluation_record
from ..units import m_to_mm, rev_s_to_rad_s
from . import io
from . import optimize as opt
from . import paper_claims as pc
from . import sensitivity as sens
from . import tolerance as tol

MECHANISM = "jansen"
MODES = ("paper", "strandbeest")
DESIGN_LABELS = {"jansen": "Jansen", "representative": "linkwear's optimum", "paper_design": "paper's lengths"}
"""The designs a stage compares: the baseline, linkwear's own representative, and the paper's printed lengths."""


# ------------------------------------------------------------------------------------------- configuration
MIN_DPI = 100
"""The lowest resolution of any figure or animation the recipe writes, quick or not: below it labels blur."""


@dataclass(frozen=True, kw_only=True)
class RecipeConfig:
    """Every setting of the recipe (the defaults are the paper's; :meth:`quick_settings` the small ones).

    Attributes
    ----------
    quick : bool, whether these are the small settings
    seed : int, the one recorded seed every study's seeds come from
    angles : int, crank angles of every evaluation (the paper's 361)
    fine_angles : int, a finer grid on which the baseline's peak forces are evaluated again (grid dependence)
    pop, gens, seeds, samples : int, NSGA-II population, generations, seeds; random-search samples
    clearance_floors : tuple of float, clearance floors re-optimised (the paper's 0.85, 0.90, 0.95)
    speeds_rev_s, loads_N : tuple of float, the envelope grid [rev/s], [N]
    elasticity_step : float [-], the relative step of the elasticities
    sobol_n : int, Sobol base samples; sobol_box : float [-], the box half-width about Jansen
    sigmas_pct : tuple of float [%], tolerance levels; builds : int, builds per level; tolerance_floor : float [-]
    verify_angles : int, crank angles of the Exudyn check; verify_steps_per_sample : int, time steps per sample
    gif_frames, gif_dpi : int, frames and resolution of the animation; dpi : int, of the PNG figures
    """

    quick: bool = False
    seed: int = 0
    angles: int = 361
    fine_angles: int = 721
    pop: int = opt.PAPER_POP
    gens: int = opt.PAPER_GENS
    seeds: int = opt.PAPER_SEEDS
    samples: int = opt.PAPER_SAMPLES
    clearance_floors: tuple = opt.PAPER_CLEARANCE_FLOORS
    speeds_rev_s: tuple = tuple(float(v) for v in sens.DEFAULT_SPEEDS_REV_S)
    loads_N: tuple = tuple(float(v) for v in sens.DEFAULT_LOADS_N)
    elasticity_step: float = 0.02
    sobol_n: int = 2048
    sobol_box: float = 0.10
    sigmas_pct: tuple = tol.DEFAULT_SIGMAS_PCT
    builds: int = tol.DEFAULT_BUILDS
    tolerance_floor: float = tol.DEFAULT_FLOOR
    verify_angles: int = 361
    verify_steps_per_sample: int = 10
    gif_frames: int = 48
    gif_dpi: int = MIN_DPI
    dpi: int = 150

    @classmethod
    def quick_settings(cls, **overrides) -> RecipeConfig:
        """The same recipe with small settings (well under two minutes for both modes)."""
        values = {
            "quick": True, "angles": 91, "fine_angles": 181, "pop": 16, "gens": 5, "seeds": 3, "samples": 100,
            "speeds_rev_s": (0.5, 4.0), "loads_N": (5.0, 100.0), "sobol_n": 32, "builds": 100,
            "verify_angles": 36, "verify_steps_per_sample": 4, "gif_frames": 6, "gif_dpi": MIN_DPI, "dpi": MIN_DPI,
        }  # fmt: skip
        values.update(overrides)
        return cls(**values)

    def record(self) -> dict:
        """JSON-ready settings (every field)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def settings(self, **overrides) -> Settings:
        """The evaluation settings of the studies (the fast path, :attr:`angles` crank angles)."""
        return Settings(angles=self.angles, **overrides)

    def dense(self, angles: int | None = None) -> Settings:
        """Settings of the traced single-design evaluations (the dense reference, which also gives cond)."""
        return Settings(angles=angles or self.angles, method="dense")

    def study_config(self) -> opt.StudyConfig:
        """The optimisation study's configuration."""
        return opt.StudyConfig(pop=self.pop, gens=self.gens, seeds=self.seeds, samples=self.samples,
                               clearance_floors=tuple(self.clearance_floors), seed=self.seed,
                               settings=self.settings())  # fmt: skip


# ----------------------------------------------------------------------------------------------- stages
@dataclass(frozen=True)
class Stage:
    """One named step of the recipe.

    Attributes
    ----------
    name : str, e.g. ``optimize-paper``
    run : callable(ctx, mode) -> list of Path, the files it wrote (the marker lists them)
    mode : str or None, the assembly mode the stage works in
    deps : tuple of str, the stages whose results it reads
    keys : tuple of str, the :class:`RecipeConfig` fields it depends on
    """

    name: str
    run: object
    mode: str | None
    deps: tuple
    keys: tuple


@dataclass
class Context:
    """What a stage sees: the output folder, the settings, the executor and a log."""

    out: Path
    config: RecipeConfig
    executor: Executor
    resume: bool
    log: object

    def dir(self, name: str) -> Path:
        return self.out / "stages" / name

    def result(self, name: str) -> dict:
        """An earlier stage's ``result.json`` (ResultsFileError, one line, when it cannot be read back)."""
        return io.read_json_object(self.dir(name) / "result.json", what="linkwear stage result")

    def objects(self, name: str, file: str = "result.npz"):
        """An earlier stage's objects, rebuilt from its ``result.npz`` (data only; never unpickled)."""
        path = self.dir(name) / file
        if not path.is_file():
            raise io.ResultsFileError(f"The stage result {str(path)!r} is missing; {io.FRESH}.")
        return io.load_objects(path)

    def write_result(self, name: str, record: dict, objects=None) -> list:
        """Write ``result.json`` (and ``result.npz`` with ``objects``) into the stage's folder; returns the paths."""
        paths = [self.dir(name) / "result.json"]
        io.write_json(paths[0], record)
        if objects is not None:
            paths.append(self.dir(name) / "result.npz")
            io.save_objects(paths[1], objects)
        return paths


def recipe(config: RecipeConfig) -> list:
    """The stages in the order they run."""
    stages = []
    for mode in MODES:
        stages += [
            Stage(f"evaluate-{mode}", _stage_evaluate, mode, (), ("angles", "fine_angles")),
            Stage(f"optimize-{mode}", _stage_optimize, mode, (),
                  ("angles", "pop", "gens", "seeds", "samples", "clearance_floors", "seed")),
            Stage(f"representative-{mode}", _stage_representative, mode, (f"optimize-{mode}",), ("angles",)),
            Stage(f"envelope-{mode}", _stage_envelope, mode, (f"optimize-{mode}",),
                  ("angles", "speeds_rev_s", "loads_N")),
            Stage(f"elasticity-{mode}", _stage_elasticity, mode, (), ("angles", "elasticity_step")),
            Stage(f"sobol-{mode}", _stage_sobol, mode, (), ("angles", "sobol_n", "sobol_box", "seed")),
            Stage(f"tolerance-{mode}", _stage_tolerance, mode, (f"optimize-{mode}",),
                  ("angles", "sigmas_pct", "builds", "tolerance_floor", "seed")),
            Stage(f"verify-{mode}", _stage_verify, mode, (f"optimize-{mode}",),
                  ("verify_angles", "verify_steps_per_sample")),
        ]  # fmt: skip
    data = tuple(s.name for s in stages)
    for mode in MODES:
        deps = tuple(n for n in data if n.endswith(f"-{mode}"))
        stages.append(Stage(f"figures-{mode}", _stage_figures, mode, deps, ("dpi",)))
    stages.append(Stage("figures-modes", _stage_figures_modes, None, (), ("dpi", "gif_frames", "gif_dpi")))
    stages.append(Stage("tables", _stage_tables, None, data, ()))
    everything = tuple(s.name for s in stages)
    stages.append(Stage("report", _stage_report, None, everything, ("quick",)))
    return stages


def stage_hash(stage: Stage, config: RecipeConfig, hashes: dict) -> str:
    """Hash of what a stage's outputs depend on: its settings, linkwear's version and its inputs' hashes."""
    record = config.record()
    text = json.dumps(
        {"stage": stage.name, "version": __version__, "settings": {k: record[k] for k in stage.keys},
         "deps": {d: hashes[d] for d in stage.deps}, "mechanism": io.mechanism_fingerprint(_mech())},
        sort_keys=True,
    )  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------------------ runner
class Progress:
    """One overall progress display: a line per stage on stderr (silent with LINKWEAR_PROGRESS=0)."""

    def __init__(self, total: int, stream=None):
        self.total, self.stream = total, stream or sys.stderr
        self.enabled = os.environ.get("LINKWEAR_PROGRESS", "") != "0"
        self.t0 = time.perf_counter()

    def _print(self, text: str):
        if self.enabled:
            print(text, file=self.stream, flush=True)

    def line(self, n: int, name: str, status: str):
        elapsed = time.perf_counter() - self.t0
        self._print(f"[{n:>2}/{self.total}] {name:<26} {status:<38} (total {elapsed:6.1f} s)")

    def note(self, name: str, message: str):
        self._print(f"        {name}: {message}")


def _marker(ctx: Context, stage: Stage) -> dict | None:
    """The stage's ``done.json`` (None when there is none; ResultsFileError, one line, when it is not a marker)."""
    path = ctx.dir(stage.name) / "done.json"
    if not path.exists():
        return None
    marker = io.read_json_object(path, what="linkwear stage marker", keys=("hash", "outputs", "wall_s"))
    outputs, digests = marker["outputs"], marker.get("sha256", {})
    inside = isinstance(outputs, list) and all(isinstance(p, str) and _inside(p) for p in outputs)
    if not inside or not isinstance(digests, dict) or not all(isinstance(d, str) for d in digests.values()):
        raise io.ResultsFileError(f"The file {str(path)!r} is not a linkwear stage marker; {io.FRESH}.")
    return marker


def _inside(relative: str) -> bool:
    """Whether a path recorded in a marker names a place inside the output folder."""
    path = Path(relative)
    return not path.is_absolute() and ".." not in path.parts


def _is_done(ctx: Context, stage: Stage, digest: str) -> bool:
    """Whether the stage finished with this ``digest`` and every output is still the file it wrote (by content)."""
    marker = _marker(ctx, stage)
    if marker is None or marker.get("hash") != digest:
        return False
    outputs, digests = marker["outputs"], marker.get("sha256", {})
    if any(p.endswith(".pkl") for p in outputs):  # written by a linkwear that pickled: never read, so redone
        return False
    return all((ctx.out / p).is_file() and digests.get(p) == io.file_fingerprint(ctx.out / p) for p in outputs)


def _prepare(ctx: Context, stage: Stage, digest: str):
    """Empty the stage's folder, except its checkpoints when resuming a stage started with the same settings."""
    folder = ctx.dir(stage.name)
    started = folder / "started.json"
    keep = ctx.resume and started.is_file() and io.read_json_object(
        started, what="linkwear stage record", keys=("hash",))["hash"] == digest  # fmt: skip
    if folder.is_dir():
        for item in folder.iterdir():
            if keep and item.name in ("checkpoints", "started.json"):
                continue
            shutil.rmtree(item) if item.is_dir() and not item.is_symlink() else item.unlink()
    io.write_json(started, {"stage": stage.name, "hash": digest})


def run_stage(ctx: Context, stage: Stage, digest: str) -> dict:
    """Run one stage and write its marker last; returns the marker."""
    _prepare(ctx, stage, digest)
    started = datetime.now(UTC).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    outputs = stage.run(ctx, stage.mode)
    marker = {
        "stage": stage.name,
        "hash": digest,
        "run_id": uuid.uuid4().hex,
        "outputs": sorted({str(Path(p).resolve().relative_to(ctx.out.resolve())) for p in outputs}),
        "sha256": {},
        "wall_s": round(time.perf_counter() - t0, 3),
        "started_at": started,
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    marker["sha256"] = {p: io.file_fingerprint(ctx.out / p) for p in marker["outputs"]}
    io.write_json(ctx.dir(stage.name) / "done.json", marker)
    return marker


def reproduce(out, *, config: RecipeConfig | None = None, executor: Executor | None = None, resume: bool = False,
              stream=None) -> dict:  # fmt: skip
    """Run the whole recipe into ``out``; returns the summary (also ``out/summary.json``).

    Parameters
    ----------
    out : path, the output folder (created)
    config : RecipeConfig (default: the paper's settings)
    executor : Executor, opened by the caller (default: serial)
    resume : bool, skip the stages that finished with the same settings, continue unfinished ones
    stream : file for the progress lines (default stderr)
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    io.refuse_links(out)  # stages are emptied and rewritten: never through a link out of the folder
    config = config or RecipeConfig()
    stages = recipe(config)
    progress = Progress(len(stages), stream)
    ctx = Context(out=out, config=config, executor=executor or Executor(), resume=resume, log=None)
    hashes, t0 = {}, time.perf_counter()
    started = datetime.now(UTC).isoformat(timespec="seconds")
    for n, stage in enumerate(stages, 1):
        hashes[stage.name] = digest = stage_hash(stage, config, hashes)
        if resume and _is_done(ctx, stage, digest):
            progress.line(n, stage.name, "skipped (finished in an earlier run)")
            continue
        progress.line(n, stage.name, "running")
        ctx.log = lambda message, name=stage.name: progress.note(name, message)
        if stage.name == "report":
            ctx.invocation = {"started_at": started, "wall_s": time.perf_counter() - t0, "resumed": resume}
        marker = run_stage(ctx, stage, digest)
        progress.line(n, stage.name, f"done in {marker['wall_s']:.1f} s")
    return _read_summary(out / "summary.json")


def _read_summary(path: Path) -> dict:
    """``summary.json`` as the report stage writes it (ResultsFileError, one line, for anything else)."""
    summary = io.read_json_object(path, what="linkwear reproduce summary", keys=("claims", "verdict_counts", "timing"))
    timing, counts = summary["timing"], summary["verdict_counts"]
    ok = isinstance(summary["claims"], list) and isinstance(counts, dict) and all(map(_number, counts.values()))
    times = ("compute_s", "this_invocation_wall_s")
    if not ok or not isinstance(timing, dict) or not all(_number(timing.get(k)) for k in times):
        raise io.ResultsFileError(f"The file {str(path)!r} is not a linkwear reproduce summary; {io.FRESH}.")
    return summary


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# ------------------------------------------------------------------------------------ the study stages
def _mech():
    return load_mechanism(MECHANISM)


def _jansen(mech):
    return mech.default_lengths()


def _paper_lengths(mech):
    return mech.lengths(pc.OPTIMISED_LENGTHS_MM)


def _stage_evaluate(ctx: Context, mode: str) -> list:
    """Jansen and the paper's printed optimised lengths, dense with traces; Jansen again on a finer grid."""
    mech, cfg = _mech(), ctx.config
    evs = {key: evaluate(mech, lengths, assembly=mode, settings=cfg.dense())
           for key, lengths in (("jansen", _jansen(mech)), ("paper_design", _paper_lengths(mech)))}  # fmt: skip
    fine = evaluate(mech, _jansen(mech), assembly=mode, settings=cfg.dense(cfg.fine_angles), traces=False)
    jansen = evs["jansen"]
    record = {key: evaluation_record(ev) for key, ev in evs.items()}
    record["fine"] = {
        "angles": cfg.fine_angles,
        "peak_force_N": {p.name: float(v) for p, v in zip(mech.pins, fine.peak_force[0], strict=True)},
        "crank_torque_peak_Nm": float(fine.crank_torque_peak[0]),
    }
    record["dof"] = 3 * len(mech.bodies) - 2 * len(mech.pins)
    record["foot_theta0_mm"] = [float(v) for v in m_to_mm(jansen.foot[0, 0])]
    if not evs["paper_design"].assembles[0]:
        from ..report.drawing import failure_message

        record["paper_design"]["failure_message"] = failure_message(evs["paper_design"])
    ctx.log(f"Jansen: duty {jansen.duty[0]:.3f}, step {m_to_mm(jansen.step[0]):.1f} mm, total wear "
            f"{1e15 * jansen.wear_total_mean[0]:.2f}e-15 m^3; the paper's optimised lengths "
            + ("assemble in this mode" if evs["paper_design"].assembles[0] else "do not assemble in this mode (a "
               "finding of the report)"))  # fmt: skip
    return ctx.write_result(f"evaluate-{mode}", record, evs)


def _stage_optimize(ctx: Context, mode: str) -> list:
    """NSGA-II at the recipe's settings (3 seeds, floors, weights, random baseline), resumable per generation."""
    name, mech = f"optimize-{mode}", _mech()
    folder = ctx.dir(name)
    result = opt.run_optimization(mech, assembly=mode, config=ctx.config.study_config(), executor=ctx.executor,
                                  checkpoint_dir=folder / "checkpoints", resume=ctx.resume, progress=False,
                                  log=ctx.log)  # fmt: skip
    paths = [Path(p) for p in opt.write_outputs(result, folder).values()]
    # issue 13 layering hook: the optimisation study no longer draws; until the recipe's figure stages move to the
    # report layer, this stage asks it for pareto/convergence (the same files as before, copied by _stage_figures)
    from ..report.figures_optimize import write_figures

    paths += [Path(p) for p in write_figures(result, folder).values()]
    record = result.summary()
    record["front_rows"] = opt.family_rows(result.space, result.front, result.baseline, result.seeds["runs"])
    rep = record["representative"]
    ctx.log(f"representative: none: {record['representative_reason']}" if rep is None else
            f"representative {rep['design']}: wear reduction {100 * rep['wear_reduction']:.1f} %, f1 "
            f"{rep['f1']:.3f}")  # fmt: skip
    return paths + ctx.write_result(name, record)


def _stage_representative(ctx: Context, mode: str) -> list:
    """linkwear's representative design, dense with traces (None when the front has no design with f1 <= 1)."""
    mech = _mech()
    rep = ctx.result(f"optimize-{mode}")["representative"]
    ev = None if rep is None else evaluate(mech, mech.lengths(rep["lengths_mm"]), assembly=mode,
                                           settings=ctx.config.dense())  # fmt: skip
    record = {"representative": rep, "record": None if ev is None else evaluation_record(ev)}
    return ctx.write_result(f"representative-{mode}", record, {"representative": ev})


def _assembling_designs(ctx: Context, mode: str) -> dict:
    mech = _mech()
    designs = {}
    rep = ctx.result(f"optimize-{mode}")["representative"]
    if rep is not None:
        designs["representative"] = mech.lengths(rep["lengths_mm"])
    check = sens.assembles_batch(mech, _paper_lengths(mech)[None], assembly=mode, settings=ctx.config.settings())
    if check[0]:
        designs["paper_design"] = _paper_lengths(mech)
    return designs


def _stage_envelope(ctx: Context, mode: str) -> list:
    """Wear reduction of each design against Jansen over the crank-speed x stance-load grid."""
    mech, cfg = _mech(), ctx.config
    results, record = {}, {"speeds_rev_s": list(cfg.speeds_rev_s), "loads_N": list(cfg.loads_N), "designs": {}}
    for key, lengths in _assembling_designs(ctx, mode).items():
        res = sens.envelope(mech, lengths, _jansen(mech), speeds=rev_s_to_rad_s(np.asarray(cfg.speeds_rev_s)),
                            loads=cfg.loads_N, assembly=mode, settings=cfg.settings(), executor=ctx.executor,
                            progress=False)  # fmt: skip
        i, j = np.unravel_index(np.argmin(res.reduction), res.reduction.shape)
        record["designs"][key] = {
            "band": list(res.band),
            "reduction": res.reduction,
            "min_at": {"speed_rev_s": float(cfg.speeds_rev_s[i]), "load_N": float(cfg.loads_N[j])},
            "min_at_fastest_lightest": bool(i == len(cfg.speeds_rev_s) - 1 and j == 0),
        }
        results[key] = res
        ctx.log(f"{DESIGN_LABELS[key]}: band {100 * res.band[0]:.1f}-{100 * res.band[1]:.1f} %")
    return ctx.write_result(f"envelope-{mode}", record, results)


def _stage_elasticity(ctx: Context, mode: str) -> list:
    """d ln W / d ln L of every design link at Jansen, by central differences."""
    mech = _mech()
    res = sens.elasticity(mech, _jansen(mech), step=ctx.config.elasticity_step, assembly=mode,
                          settings=ctx.config.settings(), executor=ctx.executor, progress=False)  # fmt: skip
    values = res.values
    record = {
        "step": res.step, "names": list(res.names), "ranking": res.ranking(), "flags": res.flags,
        "values": [float(v) if np.isfinite(v) else None for v in values],
        "assembles_plus": res.assembles_plus, "assembles_minus": res.assembles_minus,
    }  # fmt: skip
    ctx.log("ranking (most wear-reducing first): " + ", ".join(record["ranking"]))
    return ctx.write_result(f"elasticity-{mode}", record, res)


def _stage_sobol(ctx: Context, mode: str) -> list:
    """Sobol indices about Jansen: of the wear (``shrink``: the largest box where every design assembles) and of
    the assembly indicator over the paper's box (``indicator``)."""
    name, mech, cfg = f"sobol-{mode}", _mech(), ctx.config
    results, record = {}, {}
    for policy in ("shrink", "indicator"):
        res = sens.sobol_study(mech, _jansen(mech), box=cfg.sobol_box, n=cfg.sobol_n, seed=cfg.seed,
                               nan_policy=policy, assembly=mode, settings=cfg.settings(), executor=ctx.executor,
                               checkpoint=ctx.dir(name) / "checkpoints" / f"{policy}.npz",
                               progress=False)  # fmt: skip
        results[policy] = res
        record[policy] = {"indices": res.indices(), "policy": res.policy, "n": res.n, "seed": res.seed,
                          "sample_seed": res.sample_seed, "analyze_seed": res.analyze_seed}  # fmt: skip
        top = sorted(res.indices(), key=lambda i: -i["ST"])[:2]
        ctx.log(f"{policy} (box ±{100 * res.policy['box_used']:.3g} %): largest ST "
                + ", ".join(f"{i['name']} {i['ST']:.2f}" for i in top))  # fmt: skip
    return ctx.write_result(name, record, results)


def _stage_tolerance(ctx: Context, mode: str) -> list:
    """Monte Carlo of Gaussian link-length errors on each design, against Jansen."""
    name, mech, cfg = f"tolerance-{mode}", _mech(), ctx.config
    results, record = {}, {"designs": {}}
    for key, lengths in _assembling_designs(ctx, mode).items():
        res = tol.tolerance(mech, lengths, _jansen(mech), sigmas_pct=cfg.sigmas_pct, builds=cfg.builds, seed=cfg.seed,
                            floor=cfg.tolerance_floor, assembly=mode, settings=cfg.settings(), executor=ctx.executor,
                            checkpoint=ctx.dir(name) / "checkpoints" / f"{key}.npz", progress=False)  # fmt: skip
        results[key] = res
        record["designs"][key] = {"levels": res.levels(), "nominal_reduction": res.nominal_reduction,
                                  "nominal_feasible": res.nominal_feasible, "seed": res.seed,
                                  "level_seeds": res.level_seeds, "floor": res.floor}  # fmt: skip
        ctx.log(f"{DESIGN_LABELS[key]}: " + "; ".join(
            f"σ {lv['sigma_pct']:g} %: {100 * lv['feasible_fraction']:.0f} % feasible" for lv in res.levels()))
    return ctx.write_result(name, record, results)


def _stage_verify(ctx: Context, mode: str) -> list:
    """Crank torque and pin forces of each design against an Exudyn forward simulation (and the energy method).

    Without Exudyn (an optional dependency) the stage records why and keeps the energy-method comparison only.
    """
    from .. import verify as checks

    mech, cfg = _mech(), ctx.config
    designs = {"jansen": _jansen(mech), **_assembling_designs(ctx, mode)}
    settings = cfg.dense(cfg.verify_angles)  # Exudyn against the reference formulation, like every traced design
    try:
        checks.import_exudyn()
        missing = None
    except checks.MissingDependencyError as exc:
        missing = str(exc)
        ctx.log(f"Exudyn check skipped: {missing}")
    results, record = {}, {"designs": {}, "exudyn_missing": missing}
    for key, lengths in designs.items():
        if missing is None:
            res = checks.verify(mech, lengths, assembly=mode, settings=settings,
                                steps_per_cycle=cfg.verify_angles * cfg.verify_steps_per_sample)  # fmt: skip
            rec = res.record()
            rec.pop("wall_s")  # timing stays out of the deterministic record
            ctx.log(f"{DESIGN_LABELS[key]}: Exudyn torque {res.torque_max_rel_diff:.1e}, worst pin "
                    f"{res.pin_force_max_rel_diff:.1e}")  # fmt: skip
        else:
            res = evaluate(mech, lengths, assembly=mode, settings=settings)
            rec = {"mechanism": mech.name, "assembly": mode, "angles": cfg.verify_angles,
                   "torque_peak_Nm": float(res.crank_torque_peak[0]),
                   "energy_torque_max_rel_diff": float(res.energy_check[0]), "torque_max_rel_diff": None,
                   "pin_force_max_rel_diff": None, "steps_per_cycle": None}  # fmt: skip
        results[key] = res
        record["designs"][key] = rec
    return ctx.write_result(f"verify-{mode}", record, results)


# ---------------------------------------------------------------------------------------- figure stages
FIGURES = (
    ("schematic", "Schematic of the Jansen leg: link names a-m, joints J1-J5, foot F, ground pivots O and G, "
     "crank circle", "fig:schematic"),
    ("kinematics", "Kinematics: poses and foot path; stance and swing; foot velocity; relative rotation per pin",
     "fig:kin"),
    ("dynamics", "Dynamics: pin forces (stance shaded, five highest peaks highlighted); crank torque; force "
     "ranking; wear distribution", "fig:dyn"),
    ("pareto", "Merged Pareto front (blue), per-seed fronts (grey), random search, the representative ringed, "
     "Jansen at (1, 1)", "fig:pareto"),
    ("comparison", "Optimised vs Jansen: foot paths with linkages (left), per-pin wear (right)", "fig:cmp"),
    ("sensitivity", "Sensitivity: wear reduction over crank speed x stance load (left); elasticity of total wear "
     "to each link at Jansen (right)", "fig:sens"),
    ("sobol", "Sobol indices about Jansen: the wear over the largest box where every design assembles (left) and "
     "the assembly indicator over the paper's ±10 % box (right)", "fig:sobol"),
    ("tolerance", "Tolerance Monte Carlo: wear reduction of the feasible builds (left), feasible fraction (right)",
     "fig:tol"),
    ("torque-check", "Torque cross-check: multipliers vs the energy method vs Exudyn, one panel per design",
     "fig:verify"),
    ("convergence", "NSGA-II convergence: hypervolume against evaluations per seed, random search dashed",
     "fig:conv"),
)  # fmt: skip
"""(stem, caption, the paper's figure label): one figure per mode each, ``figures/<stem>-<mode>.png/.pdf``."""

MODE_FIGURES = (
    ("assembly-modes", "Jansen's holy numbers in both assembly modes at θ = 0: the paper's mode (left) and the "
     "physical Strandbeest leg (right)"),
    ("assembly-modes-paper-design", "The paper's optimised lengths in both assembly modes: they do not assemble "
     "as a physical leg"),
)  # fmt: skip
GIF = "modes.gif"
_MODE_FIGURE_DESIGNS = {"assembly-modes": "Jansen's holy numbers",
                        "assembly-modes-paper-design": "the paper's optimised lengths"}  # fmt: skip


def _figures_dir(ctx: Context) -> Path:
    return ctx.out / "figures"


def _save(ctx: Context, fig, stem: str) -> list:
    from ..report.figures_paper import save_figure

    return [Path(p) for p in save_figure(fig, _figures_dir(ctx) / stem, dpi=ctx.config.dpi)]


def _labelled(objects: dict, keys=("jansen", "representative", "paper_design")) -> dict:
    return {DESIGN_LABELS[k]: objects[k] for k in keys if objects.get(k) is not None}


def _stage_figures(ctx: Context, mode: str) -> list:
    """Every per-mode figure (see :data:`FIGURES`), PNG and PDF."""
    from ..report import figures_paper as fp
    from ..report import figures_sensitivity as fs

    evs = {**ctx.objects(f"evaluate-{mode}"), **ctx.objects(f"representative-{mode}")}
    evs = {k: ev for k, ev in evs.items() if ev is not None and bool(ev.assembles[0])}
    paths = _save(ctx, fp.plot_schematic(evs["jansen"]).figure, f"schematic-{mode}")
    paths += _save(ctx, fp.figure_kinematics(evs["jansen"]), f"kinematics-{mode}")
    paths += _save(ctx, fp.figure_dynamics(evs["jansen"]), f"dynamics-{mode}")
    paths += _copy_optimize_figures(ctx, mode)
    paths += _save(ctx, fp.figure_comparison(_labelled(evs)), f"comparison-{mode}")
    envelopes = ctx.objects(f"envelope-{mode}")
    envelope = envelopes.get("representative") or envelopes.get("paper_design")
    elasticity = ctx.objects(f"elasticity-{mode}")
    fig = fp.figure_sensitivity(envelope, elasticity) if envelope is not None else _note_figure(
        "no optimised design to compare: the front has no design with f1 <= 1", fs.plot_elasticity, elasticity)
    paths += _save(ctx, fig, f"sensitivity-{mode}")
    sobol = ctx.objects(f"sobol-{mode}")
    paths += _save(ctx, fp.figure_sobol({"wear (shrink policy)": sobol["shrink"],
                                         "assembly indicator": sobol["indicator"]}), f"sobol-{mode}")  # fmt: skip
    tolerances = ctx.objects(f"tolerance-{mode}")
    toler = tolerances.get("representative") or tolerances.get("paper_design")
    fig = fs.plot_tolerance(toler) if toler is not None else _note_figure("no optimised design to tolerance")
    paths += _save(ctx, fig, f"tolerance-{mode}")
    paths += _save(ctx, fp.figure_torque_check(_labelled(ctx.objects(f"verify-{mode}"))), f"torque-check-{mode}")
    return paths


def _note_figure(text: str, plot=None, result=None):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2 if plot else 1, figsize=(12.0 if plot else 6.0, 4.5))
    axes = np.atleast_1d(axes)
    axes[0].set_axis_off()
    axes[0].text(0.5, 0.5, text, ha="center", va="center", wrap=True, transform=axes[0].transAxes)
    if plot is not None:
        plot(result, axes[1])
    return fig


def _copy_optimize_figures(ctx: Context, mode: str) -> list:
    """The Pareto and convergence figures that the optimisation study drew (figures_optimize)."""
    paths = []
    for stem in ("pareto", "convergence"):
        for ext in ("png", "pdf"):
            target = _figures_dir(ctx) / f"{stem}-{mode}.{ext}"
            io.write_bytes(target, (ctx.dir(f"optimize-{mode}") / f"{stem}.{ext}").read_bytes())
            paths.append(target)
    return paths


def _stage_figures_modes(ctx: Context, mode=None) -> list:
    """Both assembly modes side by side (Jansen, and the paper's lengths), and the animation of both modes."""
    from ..report import drawing
    from ..report.figures_paper import animate_modes
    from .paper_findings import failure_detail

    mech, paths = _mech(), []
    settings = Settings(angles=drawing.DRAW_ANGLES, method="dense")
    for (stem, _), lengths in zip(MODE_FIGURES, (_jansen(mech), _paper_lengths(mech)), strict=True):
        fig, failures = drawing.draw_modes_side_by_side(mech, lengths, modes=MODES, settings=settings)
        for mode_name, message in failures.items():  # a finding, drawn as a note in its panel
            ctx.log(f"note: {_MODE_FIGURE_DESIGNS[stem]} do not assemble in mode {mode_name!r}, as its panel in "
                    f"{stem}.png says: {failure_detail(message)}")  # fmt: skip
        paths += _save(ctx, fig, stem)
    evs = {f"mode '{m}'": evaluate(mech, _jansen(mech), assembly=m, settings=settings) for m in MODES}
    paths.append(Path(animate_modes(evs, _figures_dir(ctx) / GIF, frames=ctx.config.gif_frames,
                                    dpi=ctx.config.gif_dpi)))  # fmt: skip
    return paths


# ------------------------------------------------------------------------------------ tables and report
def load_results(ctx: Context) -> dict:
    """Every data stage's ``result.json``: ``{mode: {"evaluate": ..., "optimize": ..., ...}}``."""
    kinds = ("evaluate", "optimize", "representative", "envelope", "elasticity", "sobol", "tolerance", "verify")
    return {mode: {kind: ctx.result(f"{kind}-{mode}") for kind in kinds} for mode in MODES}


def _stage_tables(ctx: Context, mode=None) -> list:
    """Every table of the paper (see :func:`linkwear.report.tables.paper_tables`), CSV, Markdown and LaTeX."""
    from ..report.latex import write_table
    from ..report.tables import paper_tables
    from .paper_findings import claim_entries

    results = load_results(ctx)
    paths = []
    for table in paper_tables(results, ctx.config.record(), claim_entries(results)):
        paths += list(write_table(table, ctx.out / "tables").values())
    return paths


def _stage_report(ctx: Context, mode=None) -> list:
    """``summary.json`` (the paper-vs-linkwear comparisons) and ``report.html`` (everything, self-contained)."""
    from ..report.html import write_report
    from ..report.tables import paper_tables

    results = load_results(ctx)
    summary = build_summary(ctx, results)
    path = ctx.out / "summary.json"
    io.write_json(path, summary)
    tables = paper_tables(results, ctx.config.record(), summary["claims"])
    report = write_report(ctx.out / "report.html", summary, tables, ctx.out,
                          figures=FIGURES, mode_figures=MODE_FIGURES, gif=GIF, modes=MODES)  # fmt: skip
    return [path, Path(report)]


# ------------------------------------------------------------------------------------------------ summary
def versions() -> dict:
    """Versions of everything the numbers depend on."""
    from importlib import metadata

    out = opt.versions()
    for name in ("scipy", "SALib", "matplotlib", "numba", "exudyn"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _seeds(results: dict, config: RecipeConfig) -> dict:
    out = {"base": config.seed}
    for mode, r in results.items():
        out[mode] = {
            "optimize": r["optimize"]["seeds"],
            "sobol": {p: {k: r["sobol"][p][k] for k in ("seed", "sample_seed", "analyze_seed")} for p in r["sobol"]},
            "tolerance": {k: {"seed": v["seed"], "level_seeds": v["level_seeds"]}
                          for k, v in r["tolerance"]["designs"].items()},  # fmt: skip
        }
    return out


def _timing(ctx: Context) -> dict:
    stages = {}
    for stage in recipe(ctx.config):
        marker = _marker(ctx, stage)
        stages[stage.name] = None if marker is None else marker["wall_s"]
    invocation = getattr(ctx, "invocation", {})
    return {
        "compute_s": round(sum(v for v in stages.values() if v), 2),
        "this_invocation_wall_s": round(invocation.get("wall_s", 0.0), 2),
        "this_invocation_started_at": invocation.get("started_at"),
        "resumed": invocation.get("resumed", False),
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "stages_s": stages,
    }


def build_summary(ctx: Context, results: dict) -> dict:
    """The ``summary.json`` record: settings, seeds, versions, executor, every claim judged, and the findings.

    Everything but ``timing`` is deterministic for given settings and seed.
    """
    from .paper_findings import claim_entries, findings

    entries = claim_entries(results)
    counts = {v: sum(e["verdict"] == v for e in entries) for v in pc.VERDICTS}
    hashes = {}
    for stage in recipe(ctx.config):
        hashes[stage.name] = stage_hash(stage, ctx.config, hashes)
    return {
        "title": "linkwear reproduce: Wang, Durability-Aware Multi-Objective Optimization of the Jansen Linkage",
        "linkwear_version": __version__,
        "quick": ctx.config.quick,
        "settings": ctx.config.record(),
        "seeds": _seeds(results, ctx.config),
        "versions": versions(),
        "executor": ctx.executor.describe(),
        "modes": list(MODES),
        "verdict_counts": counts,
        "claims": entries,
        "findings": findings(results),
        "files": _file_list(ctx),
        "stages": hashes,
        "timing": _timing(ctx),
    }


def _file_list(ctx: Context) -> dict:
    figures = [f"figures/{stem}-{mode}.{ext}" for stem, _, _ in FIGURES for mode in MODES for ext in ("png", "pdf")]
    figures += [f"figures/{stem}.{ext}" for stem, _ in MODE_FIGURES for ext in ("png", "pdf")]
    tables = sorted(str(p.relative_to(ctx.out)) for p in (ctx.out / "tables").glob("*.*"))
    return {"figures": figures, "animation": f"figures/{GIF}", "tables": tables, "report": "report.html",
            "summary": "summary.json"}  # fmt: skip
