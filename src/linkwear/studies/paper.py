"""The paper's study stages: the evaluations, studies and checks of ``linkwear reproduce``, both Jansen modes.

In each Jansen assembly mode (``paper``: the mode the paper's numbers come from; ``strandbeest``: the physical
leg) the stages evaluate the baseline and the paper's optimised lengths, run the optimisation at the paper's
settings (:mod:`linkwear.studies.optimize`), the envelope, elasticities, Sobol indices
(:mod:`linkwear.studies.sensitivity`) and the tolerance Monte Carlo (:mod:`linkwear.studies.tolerance`), and the
torque cross-checks (energy method and Exudyn, :mod:`linkwear.verify`). Each writes data only: ``result.json``
and, for the stages whose objects are drawn later, ``result.npz`` (see :func:`linkwear.studies.io.save_objects`).

The stages are data for the generic runner (:mod:`linkwear.studies.stages`: markers with the SHA-256 of every
output, resume, redo); the figure, table and report stages that follow them, and ``reproduce`` itself, are
:mod:`linkwear.report.paper`. Every random step is seeded from :attr:`RecipeConfig.seed` and every seed is
recorded, so a resumed run gives the same ``summary.json`` as an uninterrupted one (only ``timing`` differs).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import assembly_failure_text
from ..evaluate import Settings, evaluate
from ..mechanism import load_mechanism
from ..records import evaluation_record
from ..units import m_to_mm, rev_s_to_rad_s
from . import io, stages
from . import optimize as opt
from . import paper_claims as pc
from . import sensitivity as sens
from . import tolerance as tol
from .stages import Context, Stage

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
    companion_modes : tuple of str, the modes of the companion clearance study (:mod:`linkwear.studies.companion`)
    companion_members : int, members of each ensemble of new joints; companion_cycles : float, cycles each
    companion_clearances_mm : tuple of float [mm], the clearances of the force-amplification sweep
    companion_service_members : int, members of the service runs to the limit ``companion_limit_mm`` [mm], with
        blocks of at most ``companion_max_growth`` (the first: ``companion_first_growth`` of that)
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
    companion_modes: tuple = MODES
    companion_members: int = 16
    companion_cycles: float = 2.0
    companion_clearances_mm: tuple = (0.05, 0.1, 0.2, 0.4)
    companion_service_members: int = 4
    companion_limit_mm: float = 0.5
    companion_max_growth: float = 0.1
    companion_first_growth: float = 0.1

    @classmethod
    def quick_settings(cls, **overrides) -> RecipeConfig:
        """The same recipe with small settings (well under two minutes for both modes)."""
        values = {
            "quick": True,
            "angles": 91,
            "fine_angles": 181,
            "pop": 16,
            "gens": 5,
            "seeds": 3,
            "samples": 100,
            "speeds_rev_s": (0.5, 4.0),
            "loads_N": (5.0, 100.0),
            "sobol_n": 32,
            "builds": 100,
            "verify_angles": 36,
            "verify_steps_per_sample": 4,
            "gif_frames": 6,
            "gif_dpi": MIN_DPI,
            "dpi": MIN_DPI,
            "companion_modes": ("paper",),
            "companion_members": 2,
            "companion_cycles": 1.0,
            "companion_clearances_mm": (0.1, 0.4),
            "companion_service_members": 1,
            "companion_limit_mm": 0.15,
            "companion_max_growth": 0.4,
            "companion_first_growth": 1.0,
        }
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
        return opt.StudyConfig(
            pop=self.pop,
            gens=self.gens,
            seeds=self.seeds,
            samples=self.samples,
            clearance_floors=tuple(self.clearance_floors),
            seed=self.seed,
            settings=self.settings(),
        )


# ----------------------------------------------------------------------------------------------- stages
def study_stages(config: RecipeConfig) -> list:
    """The data stages, in the order they run (the whole recipe: :func:`linkwear.report.paper.recipe`)."""
    out = []
    for mode in MODES:
        out += [
            Stage(f"evaluate-{mode}", _stage_evaluate, mode, (), ("angles", "fine_angles")),
            Stage(
                f"optimize-{mode}",
                _stage_optimize,
                mode,
                (),
                ("angles", "pop", "gens", "seeds", "samples", "clearance_floors", "seed"),
            ),
            Stage(f"representative-{mode}", _stage_representative, mode, (f"optimize-{mode}",), ("angles",)),
            Stage(
                f"envelope-{mode}", _stage_envelope, mode, (f"optimize-{mode}",), ("angles", "speeds_rev_s", "loads_N")
            ),
            Stage(f"elasticity-{mode}", _stage_elasticity, mode, (), ("angles", "elasticity_step")),
            Stage(f"sobol-{mode}", _stage_sobol, mode, (), ("angles", "sobol_n", "sobol_box", "seed")),
            Stage(
                f"tolerance-{mode}",
                _stage_tolerance,
                mode,
                (f"optimize-{mode}",),
                ("angles", "sigmas_pct", "builds", "tolerance_floor", "seed"),
            ),
            Stage(
                f"verify-{mode}",
                _stage_verify,
                mode,
                (f"optimize-{mode}",),
                ("verify_angles", "verify_steps_per_sample"),
            ),
        ]
    return out


def warm_kernels(config: RecipeConfig):
    """Compile (or load) the fast kernels the stages use, once, before stages start side by side in worker
    processes (which then load them from the kernel cache instead of each compiling them)."""
    from .. import execution, fast

    mech = mechanism()
    lengths = np.repeat(mech.default_lengths()[None], 2, axis=0)
    for mode in MODES:
        execution.evaluate_batch(mech, lengths, assembly=mode, settings=config.settings())
    fast.assembly_margin(mech, lengths, MODES[0], config.angles)
    fast._grid_margins(mech, lengths, MODES[0], np.zeros(1))


def fingerprint() -> dict:
    """What every stage's hash covers besides its settings: the content of the Jansen description."""
    return {"mechanism": io.mechanism_fingerprint(mechanism())}


def stage_hash(stage: Stage, config: RecipeConfig, hashes: dict) -> str:
    """Hash of what a stage's outputs depend on: its settings, linkwear's version, its inputs' hashes and the
    mechanism description's content (see :func:`linkwear.studies.stages.stage_hash`)."""
    return stages.stage_hash(stage, config, hashes, fingerprint())


# ------------------------------------------------------------------------------------ the study stages
def mechanism():
    """The mechanism of the paper (the built-in Jansen description)."""
    return load_mechanism(MECHANISM)


def jansen_lengths(mech):
    """Jansen's holy numbers [m]."""
    return mech.default_lengths()


def paper_lengths(mech):
    """The paper's printed optimised lengths [m]."""
    return mech.lengths(pc.OPTIMISED_LENGTHS_MM)


def _stage_evaluate(ctx: Context, mode: str) -> list:
    """Jansen and the paper's printed optimised lengths, dense with traces; Jansen again on a finer grid."""
    mech, cfg = mechanism(), ctx.config
    evs = {
        key: evaluate(mech, lengths, assembly=mode, settings=cfg.dense())
        for key, lengths in (("jansen", jansen_lengths(mech)), ("paper_design", paper_lengths(mech)))
    }
    fine = evaluate(mech, jansen_lengths(mech), assembly=mode, settings=cfg.dense(cfg.fine_angles), traces=False)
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
        ev = evs["paper_design"]
        record["paper_design"]["failure_message"] = assembly_failure_text(ev.mechanism.name, ev.assembly, ev.failure(0))
    ctx.log(
        f"Jansen: duty {jansen.duty[0]:.3f}, step {m_to_mm(jansen.step[0]):.1f} mm, total wear "
        f"{1e15 * jansen.wear_total_mean[0]:.2f}e-15 m^3; the paper's optimised lengths "
        + (
            "assemble in this mode"
            if evs["paper_design"].assembles[0]
            else "do not assemble in this mode (a finding of the report)"
        )
    )
    return ctx.write_result(f"evaluate-{mode}", record, evs)


def _stage_optimize(ctx: Context, mode: str) -> list:
    """NSGA-II at the recipe's settings (3 seeds, floors, weights, random baseline), resumable per generation."""
    name, mech = f"optimize-{mode}", mechanism()
    folder = ctx.dir(name)
    result = opt.run_optimization(
        mech,
        assembly=mode,
        config=ctx.config.study_config(),
        executor=ctx.executor,
        checkpoint_dir=folder / "checkpoints",
        resume=ctx.resume,
        progress=False,
        log=ctx.log,
    )
    paths = [Path(p) for p in opt.write_outputs(result, folder).values()]
    if "optimize" in ctx.draw:  # the report layer's figures of the result (pareto, convergence), beside its data
        paths += [Path(p) for p in ctx.draw["optimize"](result, folder).values()]
    record = result.summary()
    record["front_rows"] = opt.family_rows(result.space, result.front, result.baseline, result.seeds["runs"])
    rep = record["representative"]
    ctx.log(
        f"representative: none: {record['representative_reason']}"
        if rep is None
        else f"representative {rep['design']}: wear reduction {100 * rep['wear_reduction']:.1f} %, f1 {rep['f1']:.3f}"
    )
    return paths + ctx.write_result(name, record)


def _stage_representative(ctx: Context, mode: str) -> list:
    """linkwear's representative design, dense with traces (None when the front has no design with f1 <= 1)."""
    mech = mechanism()
    rep = ctx.result(f"optimize-{mode}")["representative"]
    ev = (
        None
        if rep is None
        else evaluate(mech, mech.lengths(rep["lengths_mm"]), assembly=mode, settings=ctx.config.dense())
    )
    record = {"representative": rep, "record": None if ev is None else evaluation_record(ev)}
    return ctx.write_result(f"representative-{mode}", record, {"representative": ev})


def _assembling_designs(ctx: Context, mode: str) -> dict:
    mech = mechanism()
    designs = {}
    rep = ctx.result(f"optimize-{mode}")["representative"]
    if rep is not None:
        designs["representative"] = mech.lengths(rep["lengths_mm"])
    check = sens.assembles_batch(mech, paper_lengths(mech)[None], assembly=mode, settings=ctx.config.settings())
    if check[0]:
        designs["paper_design"] = paper_lengths(mech)
    return designs


def _stage_envelope(ctx: Context, mode: str) -> list:
    """Wear reduction of each design against Jansen over the crank-speed x stance-load grid."""
    mech, cfg = mechanism(), ctx.config
    results, record = {}, {"speeds_rev_s": list(cfg.speeds_rev_s), "loads_N": list(cfg.loads_N), "designs": {}}
    for key, lengths in _assembling_designs(ctx, mode).items():
        res = sens.envelope(
            mech,
            lengths,
            jansen_lengths(mech),
            speeds=rev_s_to_rad_s(np.asarray(cfg.speeds_rev_s)),
            loads=cfg.loads_N,
            assembly=mode,
            settings=cfg.settings(),
            executor=ctx.executor,
            progress=False,
        )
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
    mech = mechanism()
    res = sens.elasticity(
        mech,
        jansen_lengths(mech),
        step=ctx.config.elasticity_step,
        assembly=mode,
        settings=ctx.config.settings(),
        executor=ctx.executor,
        progress=False,
    )
    values = res.values
    record = {
        "step": res.step,
        "names": list(res.names),
        "ranking": res.ranking(),
        "flags": res.flags,
        "values": [float(v) if np.isfinite(v) else None for v in values],
        "assembles_plus": res.assembles_plus,
        "assembles_minus": res.assembles_minus,
    }
    ctx.log("ranking (most wear-reducing first): " + ", ".join(record["ranking"]))
    return ctx.write_result(f"elasticity-{mode}", record, res)


def _stage_sobol(ctx: Context, mode: str) -> list:
    """Sobol indices about Jansen: of the wear (``shrink``: the largest box where every design assembles) and of
    the assembly indicator over the paper's box (``indicator``)."""
    name, mech, cfg = f"sobol-{mode}", mechanism(), ctx.config
    results, record = {}, {}
    for policy in ("shrink", "indicator"):
        res = sens.sobol_study(
            mech,
            jansen_lengths(mech),
            box=cfg.sobol_box,
            n=cfg.sobol_n,
            seed=cfg.seed,
            nan_policy=policy,
            assembly=mode,
            settings=cfg.settings(),
            executor=ctx.executor,
            checkpoint=ctx.dir(name) / "checkpoints" / f"{policy}.npz",
            progress=False,
        )
        results[policy] = res
        record[policy] = {
            "indices": res.indices(),
            "policy": res.policy,
            "n": res.n,
            "seed": res.seed,
            "sample_seed": res.sample_seed,
            "analyze_seed": res.analyze_seed,
        }
        top = sorted(res.indices(), key=lambda i: -i["ST"])[:2]
        ctx.log(
            f"{policy} (box ±{100 * res.policy['box_used']:.3g} %): largest ST "
            + ", ".join(f"{i['name']} {i['ST']:.2f}" for i in top)
        )
    return ctx.write_result(name, record, results)


def _stage_tolerance(ctx: Context, mode: str) -> list:
    """Monte Carlo of Gaussian link-length errors on each design, against Jansen."""
    name, mech, cfg = f"tolerance-{mode}", mechanism(), ctx.config
    results, record = {}, {"designs": {}}
    for key, lengths in _assembling_designs(ctx, mode).items():
        res = tol.tolerance(
            mech,
            lengths,
            jansen_lengths(mech),
            sigmas_pct=cfg.sigmas_pct,
            builds=cfg.builds,
            seed=cfg.seed,
            floor=cfg.tolerance_floor,
            assembly=mode,
            settings=cfg.settings(),
            executor=ctx.executor,
            checkpoint=ctx.dir(name) / "checkpoints" / f"{key}.npz",
            progress=False,
        )
        results[key] = res
        record["designs"][key] = {
            "levels": res.levels(),
            "nominal_reduction": res.nominal_reduction,
            "nominal_feasible": res.nominal_feasible,
            "seed": res.seed,
            "level_seeds": res.level_seeds,
            "floor": res.floor,
        }
        ctx.log(
            f"{DESIGN_LABELS[key]}: "
            + "; ".join(
                f"σ {lv['sigma_pct']:g} %: {100 * lv['feasible_fraction']:.0f} % feasible" for lv in res.levels()
            )
        )
    return ctx.write_result(name, record, results)


def _stage_verify(ctx: Context, mode: str) -> list:
    """Crank torque and pin forces of each design against an Exudyn forward simulation (and the energy method).

    Without Exudyn (an optional dependency) the stage records why and keeps the energy-method comparison only.
    """
    from .. import verify as checks

    mech, cfg = mechanism(), ctx.config
    designs = {"jansen": jansen_lengths(mech), **_assembling_designs(ctx, mode)}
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
            res = checks.verify(
                mech,
                lengths,
                assembly=mode,
                settings=settings,
                steps_per_cycle=cfg.verify_angles * cfg.verify_steps_per_sample,
            )
            rec = res.record()
            rec.pop("wall_s")  # timing stays out of the deterministic record
            ctx.log(
                f"{DESIGN_LABELS[key]}: Exudyn torque {res.torque_max_rel_diff:.1e}, worst pin "
                f"{res.pin_force_max_rel_diff:.1e}"
            )
        else:
            res = evaluate(mech, lengths, assembly=mode, settings=settings)
            rec = {
                "mechanism": mech.name,
                "assembly": mode,
                "angles": cfg.verify_angles,
                "torque_peak_Nm": float(res.crank_torque_peak[0]),
                "energy_torque_max_rel_diff": float(res.energy_check[0]),
                "torque_max_rel_diff": None,
                "pin_force_max_rel_diff": None,
                "steps_per_cycle": None,
            }
        results[key] = res
        record["designs"][key] = rec
    return ctx.write_result(f"verify-{mode}", record, results)


# ------------------------------------------------------------------------------------------ results
def load_results(ctx: Context) -> dict:
    """Every data stage's ``result.json``: ``{mode: {"evaluate": ..., "optimize": ..., ...}}``."""
    kinds = ("evaluate", "optimize", "representative", "envelope", "elasticity", "sobol", "tolerance", "verify")
    return {mode: {kind: ctx.result(f"{kind}-{mode}") for kind in kinds} for mode in MODES}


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


def seed_record(results: dict, config: RecipeConfig) -> dict:
    """Every seed the studies used, from their results (``summary.json``'s ``seeds``)."""
    out = {"base": config.seed}
    for mode, r in results.items():
        out[mode] = {
            "optimize": r["optimize"]["seeds"],
            "sobol": {p: {k: r["sobol"][p][k] for k in ("seed", "sample_seed", "analyze_seed")} for p in r["sobol"]},
            "tolerance": {
                k: {"seed": v["seed"], "level_seeds": v["level_seeds"]} for k, v in r["tolerance"]["designs"].items()
            },
        }
    return out
