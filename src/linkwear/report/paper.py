"""The paper's figure, table and report stages, and the whole recipe of ``linkwear reproduce``.

The recipe (:func:`recipe`) is the study stages of :mod:`linkwear.studies.paper` (evaluations, optimisation,
sensitivity, tolerance and torque checks in both Jansen modes, data only), then the stages here: every figure
(:data:`FIGURES`, :data:`MODE_FIGURES` and the animation), every table, and last ``summary.json`` (every claim of
the paper judged, and the findings) and ``report.html``. Between them runs the companion clearance study
(:mod:`linkwear.studies.companion`, its figures in :mod:`linkwear.report.companion`), judged in ``summary.json``'s
``companion``. :func:`reproduce` runs it with the generic runner of
:mod:`linkwear.studies.stages`: each stage's marker records the SHA-256 of its outputs, and with ``resume=True``
the finished stages are skipped, an edited output is redone and an unfinished study continues from its
checkpoints. A resumed run gives the same ``summary.json`` as an uninterrupted one (only ``timing`` differs).
"""

from __future__ import annotations

import os
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from .. import __version__, validate
from ..evaluate import Settings, evaluate
from ..execution import Executor
from ..files import FRESH, ResultsFileError, read_json_object, write_bytes, write_json
from ..studies import companion as comp
from ..studies import paper as study
from ..studies import paper_claims as pc
from ..studies import stages
from ..studies.paper import DESIGN_LABELS, MIN_DPI, MODES, RecipeConfig
from ..studies.stages import Context, Stage
from . import companion as companion_report
from . import figures_optimize
from .figures import new_figure, save_figure

# ---------------------------------------------------------------------------------------- figure stages
FIGURES = (
    (
        "schematic",
        "Schematic of the Jansen leg: link names a-m, joints J1-J5, foot F, ground pivots O and G, crank circle",
        "fig:schematic",
    ),
    (
        "kinematics",
        "Kinematics: poses and foot path; stance and swing; foot velocity; relative rotation per pin",
        "fig:kin",
    ),
    (
        "dynamics",
        "Dynamics: pin forces (stance shaded, five highest peaks highlighted); crank torque; force "
        "ranking; wear distribution",
        "fig:dyn",
    ),
    (
        "pareto",
        "Merged Pareto front (blue), per-seed fronts (grey), random search, the representative ringed, "
        "Jansen at (1, 1)",
        "fig:pareto",
    ),
    ("comparison", "Optimised vs Jansen: foot paths with linkages (left), per-pin wear (right)", "fig:cmp"),
    (
        "sensitivity",
        "Sensitivity: wear reduction over crank speed x stance load (left); elasticity of total wear "
        "to each link at Jansen (right)",
        "fig:sens",
    ),
    (
        "sobol",
        "Sobol indices about Jansen: the wear over the largest box where every design assembles (left) and "
        "the assembly indicator over the paper's ±10 % box (right)",
        "fig:sobol",
    ),
    (
        "tolerance",
        "Tolerance Monte Carlo: wear reduction of the feasible builds (left), feasible fraction (right)",
        "fig:tol",
    ),
    (
        "torque-check",
        "Torque cross-check: multipliers vs the energy method vs Exudyn, one panel per design",
        "fig:verify",
    ),
    ("convergence", "NSGA-II convergence: hypervolume against evaluations per seed, random search dashed", "fig:conv"),
)
"""(stem, caption, the paper's figure label): one figure per mode each, ``figures/<stem>-<mode>.png/.pdf``."""

MODE_FIGURES = (
    (
        "assembly-modes",
        "Jansen's holy numbers in both assembly modes at θ = 0: the paper's mode (left) and the "
        "physical Strandbeest leg (right)",
    ),
    (
        "assembly-modes-paper-design",
        "The paper's optimised lengths in both assembly modes: they do not assemble as a physical leg",
    ),
)
GIF = "modes.gif"
_MODE_FIGURE_DESIGNS = {
    "assembly-modes": "Jansen's holy numbers",
    "assembly-modes-paper-design": "the paper's optimised lengths",
}


def _figures_dir(ctx: Context) -> Path:
    return ctx.out / "figures"


def _save(ctx: Context, fig, stem: str) -> list:
    """``figures/<stem>.png`` and ``.pdf``, at the recipe's resolution (never below :data:`MIN_DPI`)."""
    return save_figure(fig, _figures_dir(ctx) / stem, dpi=ctx.config.dpi, formats=("png", "pdf"), min_dpi=MIN_DPI)


def _labelled(objects: dict, keys=("jansen", "representative", "paper_design")) -> dict:
    return {DESIGN_LABELS[k]: objects[k] for k in keys if objects.get(k) is not None}


def _stage_figures(ctx: Context, mode: str) -> list:
    """Every per-mode figure (see :data:`FIGURES`), PNG and PDF."""
    from . import figures_paper as fp
    from . import figures_sensitivity as fs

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
    fig = (
        fp.figure_sensitivity(envelope, elasticity)
        if envelope is not None
        else _note_figure(
            "no optimised design to compare: the front has no design with f1 <= 1", fs.plot_elasticity, elasticity
        )
    )
    paths += _save(ctx, fig, f"sensitivity-{mode}")
    sobol = ctx.objects(f"sobol-{mode}")
    paths += _save(
        ctx,
        fp.figure_sobol({"wear (shrink policy)": sobol["shrink"], "assembly indicator": sobol["indicator"]}),
        f"sobol-{mode}",
    )
    tolerances = ctx.objects(f"tolerance-{mode}")
    toler = tolerances.get("representative") or tolerances.get("paper_design")
    fig = fs.plot_tolerance(toler) if toler is not None else _note_figure("no optimised design to tolerance")
    paths += _save(ctx, fig, f"tolerance-{mode}")
    paths += _save(ctx, fp.figure_torque_check(_labelled(ctx.objects(f"verify-{mode}"))), f"torque-check-{mode}")
    return paths


def _note_figure(text: str, plot=None, result=None):
    fig = new_figure((12.0 if plot else 6.0, 4.5))
    axes = np.atleast_1d(fig.subplots(1, 2 if plot else 1))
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
            write_bytes(target, (ctx.dir(f"optimize-{mode}") / f"{stem}.{ext}").read_bytes())
            paths.append(target)
    return paths


def _stage_figures_modes(ctx: Context, mode=None) -> list:
    """Both assembly modes side by side (Jansen, and the paper's lengths), and the animation of both modes."""
    from ..studies.paper_findings import failure_detail
    from . import drawing
    from .figures_paper import animate_modes

    mech, paths = study.mechanism(), []
    settings = Settings(angles=drawing.DRAW_ANGLES, method="dense")
    for (stem, _), lengths in zip(MODE_FIGURES, (study.jansen_lengths(mech), study.paper_lengths(mech)), strict=True):
        fig, failures = drawing.draw_modes_side_by_side(mech, lengths, modes=MODES, settings=settings)
        for mode_name, message in failures.items():  # a finding, drawn as a note in its panel
            ctx.log(
                f"note: {_MODE_FIGURE_DESIGNS[stem]} do not assemble in mode {mode_name!r}, as its panel in "
                f"{stem}.png says: {failure_detail(message)}"
            )
        paths += _save(ctx, fig, stem)
    evs = {f"mode '{m}'": evaluate(mech, study.jansen_lengths(mech), assembly=m, settings=settings) for m in MODES}
    paths.append(
        Path(animate_modes(evs, _figures_dir(ctx) / GIF, frames=ctx.config.gif_frames, dpi=ctx.config.gif_dpi))
    )
    return paths


# ------------------------------------------------------------------------------------ tables and report
def _stage_tables(ctx: Context, mode=None) -> list:
    """Every table of the paper (see :func:`linkwear.report.tables.paper_tables`), CSV, Markdown and LaTeX."""
    from ..studies.paper_findings import claim_entries
    from .latex import write_table
    from .tables import paper_tables

    results = study.load_results(ctx)
    paths = []
    for table in paper_tables(results, ctx.config.record(), claim_entries(results)):
        paths += list(write_table(table, ctx.out / "tables").values())
    return paths


def _stage_report(ctx: Context, mode=None) -> list:
    """``summary.json`` (the paper-vs-linkwear comparisons) and ``report.html`` (everything, self-contained)."""
    from .html import write_report
    from .tables import paper_tables

    results = study.load_results(ctx)
    summary = build_summary(ctx, results)
    path = ctx.out / "summary.json"
    write_json(path, summary)
    tables = paper_tables(results, ctx.config.record(), summary["claims"])
    report = write_report(
        ctx.out / "report.html",
        summary,
        tables,
        ctx.out,
        figures=FIGURES,
        mode_figures=MODE_FIGURES,
        gif=GIF,
        modes=MODES,
    )
    return [path, Path(report)]


# ------------------------------------------------------------------------------------------------ recipe
def recipe(config: RecipeConfig) -> list:
    """Every stage in the order they run: the study stages, then the figures, the tables and the report."""
    out = study.study_stages(config)
    data = tuple(s.name for s in out)
    extra = comp.stages(config)
    out += extra
    for mode in MODES:
        deps = tuple(n for n in data if n.endswith(f"-{mode}"))
        out.append(Stage(f"figures-{mode}", _stage_figures, mode, deps, ("dpi",)))
    out.append(Stage("figures-modes", _stage_figures_modes, None, (), ("dpi", "gif_frames", "gif_dpi")))
    out.append(Stage("figures-companion", companion_report.stage_figures, None, tuple(s.name for s in extra), ("dpi",)))
    out.append(Stage("tables", _stage_tables, None, data, ()))
    everything = tuple(s.name for s in out)
    out.append(Stage("report", _stage_report, None, everything, ("quick",)))
    return out


def reproduce(
    out,
    *,
    config: RecipeConfig | None = None,
    executor: Executor | None = None,
    resume: bool = False,
    stream=None,
    processes: int = 1,
) -> dict:
    """Run the whole recipe into ``out``; returns the summary (also ``out/summary.json``).

    Parameters
    ----------
    out : path, the output folder (created; it must hold no symbolic link)
    config : RecipeConfig (default: the paper's settings)
    executor : Executor, opened by the caller (default: serial)
    resume : bool, skip the stages that finished with the same settings, continue unfinished ones
    stream : file for the progress lines (default stderr)
    processes : int, worker processes for independent stages (1: one stage at a time, in this process). The
        workers are spawned, so a script that asks for more than one must guard its top level with
        ``if __name__ == "__main__":``; ``linkwear reproduce`` takes :func:`stage_processes`.
    """
    out = Path(out)
    config = config or RecipeConfig()
    ctx = Context(
        out=out,
        config=config,
        executor=executor or Executor(),
        resume=resume,
        log=None,
        draw={"optimize": figures_optimize.write_figures},
    )
    processes = validate.integer("processes", processes, low=1, high=64, kind="argument")
    stages.run_stages(
        ctx,
        recipe(config),
        study.fingerprint(),
        stream,
        processes=processes,
        before=(lambda: study.warm_kernels(config)) if processes > 1 else None,
    )
    return _read_summary(out / "summary.json")


STAGE_PROCESSES_ENV = "LINKWEAR_STAGE_PROCESSES"


def stage_processes(executor) -> int:
    """Worker processes that run the recipe's independent stages side by side: two on a machine with two cores
    or more when the batches run serially (the default), else one (a process pool or a Dask cluster already
    spreads the batches); ``$LINKWEAR_STAGE_PROCESSES`` sets it (1: one stage at a time). The numbers do not
    depend on it (each stage reads its inputs from files)."""
    chosen = os.environ.get(STAGE_PROCESSES_ENV, "").strip()
    if chosen:
        return validate.integer(
            STAGE_PROCESSES_ENV, int(chosen) if chosen.isdigit() else chosen, low=1, high=64, kind="variable"
        )
    return min(2, os.cpu_count() or 1) if executor.backend == "serial" else 1


def _read_summary(path: Path) -> dict:
    """``summary.json`` as the report stage writes it (ResultsFileError, one line, for anything else)."""
    summary = read_json_object(path, what="linkwear reproduce summary", keys=("claims", "verdict_counts", "timing"))
    timing, counts = summary["timing"], summary["verdict_counts"]
    ok = isinstance(summary["claims"], list) and isinstance(counts, dict) and all(map(_number, counts.values()))
    times = ("compute_s", "this_invocation_wall_s")
    if not ok or not isinstance(timing, dict) or not all(_number(timing.get(k)) for k in times):
        raise ResultsFileError(f"The file {str(path)!r} is not a linkwear reproduce summary; {FRESH}.")
    return summary


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# ------------------------------------------------------------------------------------------------ summary
def _timing(ctx: Context) -> dict:
    times = stages.stage_times(ctx, recipe(ctx.config))
    invocation = ctx.invocation
    return {
        "compute_s": round(sum(v for v in times.values() if v), 2),
        "this_invocation_wall_s": round(invocation.get("wall_s", 0.0), 2),
        "this_invocation_started_at": invocation.get("started_at"),
        "resumed": invocation.get("resumed", False),
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "stages_s": times,
    }


def build_summary(ctx: Context, results: dict) -> dict:
    """The ``summary.json`` record: settings, seeds, versions, executor, every claim judged, and the findings.

    Everything but ``timing`` is deterministic for given settings and seed.
    """
    from ..studies.paper_findings import claim_entries, findings

    entries = claim_entries(results)
    counts = {v: sum(e["verdict"] == v for e in entries) for v in pc.VERDICTS}
    hashes = stages.stage_hashes(recipe(ctx.config), ctx.config, study.fingerprint())
    return {
        "title": "linkwear reproduce: Wang, Durability-Aware Multi-Objective Optimization of the Jansen Linkage",
        "linkwear_version": __version__,
        "quick": ctx.config.quick,
        "settings": ctx.config.record(),
        "seeds": study.seed_record(results, ctx.config),
        "versions": study.versions(),
        "executor": ctx.executor.describe(),
        "modes": list(MODES),
        "verdict_counts": counts,
        "claims": entries,
        "companion": comp.companion_summary(comp.load_results(ctx), ctx.config.seed),
        "findings": findings(results),
        "files": _file_list(ctx),
        "stages": hashes,
        "timing": _timing(ctx),
    }


def _file_list(ctx: Context) -> dict:
    figures = [f"figures/{stem}-{mode}.{ext}" for stem, _, _ in FIGURES for mode in MODES for ext in ("png", "pdf")]
    figures += [f"figures/{stem}.{ext}" for stem, _ in MODE_FIGURES for ext in ("png", "pdf")]
    figures += companion_report.file_list(ctx.config)
    tables = sorted(str(p.relative_to(ctx.out)) for p in (ctx.out / "tables").glob("*.*"))
    return {
        "figures": figures,
        "animation": f"figures/{GIF}",
        "tables": tables,
        "report": "report.html",
        "summary": "summary.json",
    }
