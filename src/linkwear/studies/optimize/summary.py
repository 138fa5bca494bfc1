"""The ``summary.json`` record of a study: its settings (everything needed to rerun it) and what it found."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import numpy as np

from ... import __version__
from ...mechanism import Mechanism
from ...space import DesignSpace
from ...units import m_to_mm
from .algorithm import build_algorithm, describe_algorithm
from .configuration import StudyConfig
from .criteria import PENALTY, baseline_dominated, dominates, hypervolume
from .problem import MIXED_SAMPLING, UNIFORM_SAMPLING
from .records import (
    family_rows,
    family_selection,
    max_link_change,
    metric_record,
    nearest_dominating_record,
    representative_reason,
    representative_record,
    weight_check,
    weight_independent,
)

if TYPE_CHECKING:
    from .study import FloorRun, OptimizationResult


# -------------------------------------------------------------------------------------------------- settings
def settings_record(mech: Mechanism, assembly: str, space: DesignSpace, config: StudyConfig) -> dict:
    """Everything needed to rerun the study, JSON-ready (lengths in mm, speed in rev/s).

    ``algorithm`` describes the pymoo algorithm that ``config.algorithm`` builds, read from its objects (the study
    checks that every run's algorithm object gives the same description).
    """
    s = config.settings
    probe = np.repeat(space.x_baseline[None, :], config.pop, axis=0)  # an initial population of the right shape
    return {
        "mechanism": mech.name,
        "assembly": assembly,
        "baseline_lengths_mm": {n: float(m_to_mm(v)) for n, v in zip(mech.length_names, space.baseline, strict=True)},
        "variables": list(space.variables),
        "fixed": [n for n in mech.length_names if n not in space.variables],
        "box": config.box,
        "floor": config.floor,
        "floors": {"step": config.floor, "clearance": config.floor, "duty": config.floor},
        "clearance_floors": list(config.clearance_floors),
        "weight": config.weight,
        "weights": list(config.weights),
        "wear": config.wear,
        "pop": config.pop,
        "gens": config.gens,
        "seeds": config.seeds,
        "seed": config.seed,
        "samples": config.samples,
        "sigma": config.sigma,
        "min_transmission_rad": config.min_transmission,
        **s.record(),
        "reference_point": list(config.reference_point),
        "normalisation": "f1 = w flatness/flatness0 + (1-w) ripple/ripple0, f2 = wear/wear0, with the baseline "
        "evaluated at these settings (so the baseline is exactly (1, 1)); the hypervolume is "
        "computed in this plane with no further scaling, over feasible non-dominated points "
        "below the reference point",
        "algorithm": describe_algorithm(build_algorithm(config.algorithm, probe), config.algorithm),
        "initial_population": MIXED_SAMPLING,
        "random_search": UNIFORM_SAMPLING,
        "penalty": PENALTY,
    }


# --------------------------------------------------------------------------------------------------- records
def versions() -> dict:
    """Versions of what the numbers depend on."""
    import pymoo

    return {
        "linkwear": __version__,
        "numpy": np.__version__,
        "pymoo": pymoo.__version__,
        "python": sys.version.split()[0],
    }


def _range(values) -> list | None:
    values = np.asarray(values, dtype=float)
    return [float(values.min()), float(values.max())] if values.size else None


def front_record(result: OptimizationResult) -> dict:
    """Size, extent and hypervolume of the merged front."""
    front, ref = result.front, result.config.reference_point
    wear = 1.0 - front.metrics["wear_total"] / result.baseline["wear_total"] if len(front) else np.empty(0)
    return {
        "n_designs": len(front),
        "f1_range": _range(front.f[:, 0]),
        "f2_range": _range(front.f[:, 1]),
        "wear_reduction_range": _range(wear),
        "hypervolume": hypervolume(front.f, ref),
        "max_link_change": float(max_link_change(result.space, front).max()) if len(front) else None,
    }


def random_record(result: OptimizationResult) -> dict:
    """The random-search baseline against the optimiser."""
    rnd, ref = result.random, result.config.reference_point
    hv = hypervolume(rnd.front_f(), ref)
    hv_front = hypervolume(result.front.f, ref)
    hv_seeds = float(np.mean([r.hypervolume_final for r in result.main.runs]))
    rep = result.representative
    feasible_f = rnd.designs.f[rnd.feasible]
    dom_rep = bool(rep is not None and np.any(dominates(feasible_f, np.array([rep["f1"], rep["f2"]]))))
    return {
        "seed": rnd.seed,
        "samples": len(rnd.designs),
        "assembling": int(np.sum(rnd.designs.metrics["assembles"])),
        "feasible": int(rnd.feasible.sum()),
        "hypervolume": hv,
        "hypervolume_below_front": 1.0 - hv / hv_front if hv_front > 0 else None,
        "hypervolume_below_seed_mean": 1.0 - hv / hv_seeds if hv_seeds > 0 else None,
        "dominates_representative": dom_rep,
        "dominating_baseline": int(dominates(feasible_f, np.ones(2)).sum()),
    }


def floor_record(result: OptimizationResult, run: FloorRun) -> dict:
    """One clearance floor's re-optimised result."""
    rep = representative_record(result.space, run.front, result.baseline, result.seeds["runs"])
    return {
        "floor": run.clearance_floor,
        "floors": {"step": run.floors[0], "clearance": run.floors[1], "duty": run.floors[2]},
        "wear_reduction": None if rep is None else rep["wear_reduction"],
        "baseline_dominated": baseline_dominated(run.front.f),
        "n_front": len(run.front),
        "n_dominating_baseline": int(dominates(run.front.f, np.ones(2)).sum()) if len(run.front) else 0,
        "hypervolume_final": [r.hypervolume_final for r in run.runs],
        "representative_lengths_mm": None if rep is None else rep["lengths_mm"],
        "representative_clearance_change": None if rep is None else rep["changes"]["clearance"],
        "max_link_change": None if rep is None else rep["max_link_change"],
    }


def summary_record(result: OptimizationResult) -> dict:
    """The ``summary.json`` record of a study."""
    rep = result.representative
    hv_final = [r.hypervolume_final for r in result.main.runs]
    rows = family_rows(result.space, result.front, result.baseline, result.seeds["runs"])
    return {
        "mechanism": result.mechanism.name,
        "assembly": result.assembly,
        "seeds": result.seeds,
        "settings": result.settings,
        "versions": versions(),
        "executor": result.executor,
        "reference_point": list(result.config.reference_point),
        "normalisation": result.settings["normalisation"],
        "baseline": {
            "f1": 1.0,
            "f2": 1.0,
            "lengths_mm": result.settings["baseline_lengths_mm"],
            "metrics": metric_record(result.baseline),
        },
        "front": front_record(result),
        "baseline_dominated": baseline_dominated(result.front.f),
        "n_dominating_baseline": int(dominates(result.front.f, np.ones(2)).sum()) if len(result.front) else 0,
        "nearest_dominating": nearest_dominating_record(result.space, result.front, result.baseline),
        "weight_independent": weight_independent(result.front, result.baseline),
        "representative": rep,
        "representative_reason": representative_reason(result.front, result.config),
        "family": family_selection(rows, rep),
        "weights": weight_check(result.criteria, result.front, result.config.weights),
        "hypervolume_final": hv_final,
        "hypervolume_final_std": float(np.std(hv_final)),
        "random": random_record(result),
        "floors": [floor_record(result, run) for run in result.floors],
    }
