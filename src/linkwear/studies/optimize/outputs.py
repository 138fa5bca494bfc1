"""The study's data files: ``front.csv``, ``history.csv``, ``random.csv``, ``family.csv`` and ``summary.json``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .. import io
from .records import _seed_of, design_table, family_rows, max_link_change

if TYPE_CHECKING:
    from .study import OptimizationResult

DATA_FILES = ("front.csv", "history.csv", "random.csv", "family.csv", "summary.json")
"""The files :func:`write_outputs` writes; the figures (``pareto``, ``convergence``) are drawn by the report layer
(:func:`linkwear.report.figures_optimize.write_figures`)."""


def write_outputs(result: OptimizationResult, out_dir) -> dict:
    """Write the study's files atomically into ``out_dir``; returns ``{name: path}``.

    Files: ``front.csv``, ``history.csv``, ``random.csv``, ``family.csv`` and ``summary.json`` (data only; the
    figures are drawn by :func:`linkwear.report.figures_optimize.write_figures`).
    """
    out = Path(out_dir)
    summary = result.summary()
    paths = {name: out / name for name in DATA_FILES}
    _write_front(result, paths["front.csv"])
    io.write_csv(
        paths["history.csv"],
        ["seed", "generation", "n_eval", "hypervolume"],
        [[r.seed, int(g), int(n), float(h)] for r in result.main.runs for g, n, h in r.history],
    )
    _write_random(result, paths["random.csv"])
    rows = family_rows(result.space, result.front, result.baseline, result.seeds["runs"])
    io.write_csv(paths["family.csv"], list(rows[0]) if rows else ["design"], [list(r.values()) for r in rows])
    io.write_json(paths["summary.json"], summary)
    return paths


def _write_front(result, path):
    big = max_link_change(result.space, result.front)
    wear = 1.0 - result.front.metrics["wear_total"] / result.baseline["wear_total"]
    header, rows = design_table(result, result.front, (("wear_reduction", wear), ("max_link_change", big)))
    seeds = [_seed_of(result.front, i, result.seeds["runs"]) for i in range(len(result.front))]
    io.write_csv(
        path,
        ["design", "seed"] + header,
        [[f"D{i + 1}", seeds[i]] + row for i, row in enumerate(rows)],
    )


def _write_random(result, path):
    rnd = result.random
    header, rows = design_table(result, rnd.designs)
    assembles, feasible = rnd.designs.metrics["assembles"], rnd.feasible
    io.write_csv(
        path,
        ["sample", "assembles", "feasible"] + header,
        [[i, bool(assembles[i]), bool(feasible[i])] + row for i, row in enumerate(rows)],
    )
