"""Design records: the metrics a study judges, fronts of designs, the representative, the family, CSV rows."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ... import execution
from ... import quantities as Q
from ...space import DesignSpace
from ...units import m_to_mm
from .criteria import METRICS, Criteria, baseline_dominated, dominates

if TYPE_CHECKING:
    from .configuration import StudyConfig
    from .study import OptimizationResult


# ------------------------------------------------------------------------------------------- design metrics
def design_metrics(summary: dict, wear: str) -> dict:
    """The per-design quantities the study judges, from an :func:`~linkwear.execution.evaluate_batch` summary.

    Returns
    -------
    dict of ndarray, shape (n_design,) unless noted: ``assembles``, ``margin`` [-], ``flatness`` [-],
    ``ripple`` [-], ``step`` [m], ``clearance`` [m], ``duty`` [-], ``wear_total`` [m^3] (in form ``wear``),
    ``wear_peak`` [m^3] (largest pin), ``wear_pins`` (n_design, n_pin) [m^3], ``wear_total_mean``,
    ``wear_total_exact`` [m^3], ``crank_torque_peak`` [N m], ``transmission_angle_min`` [rad], ``pv_peak_max``
    [Pa m/s] (largest pin); NaN where a design does not assemble.
    """
    pins = summary["wear_mean"] if wear == "mean" else summary["wear_exact"]
    out = {
        k: np.asarray(summary[k])
        for k in (
            "assembles",
            "margin",
            "flatness",
            "ripple",
            "step",
            "clearance",
            "duty",
            "wear_total_mean",
            "wear_total_exact",
            "crank_torque_peak",
            "transmission_angle_min",
        )
    }
    pv = np.asarray(summary["pv_peak"])
    out["pv_peak_max"] = np.max(pv, axis=1) if pv.shape[1] else np.full(pv.shape[0], np.nan)
    out["wear_total"] = np.asarray(summary[f"wear_total_{wear}"])
    out["wear_pins"] = np.asarray(pins)
    out["wear_peak"] = np.max(pins, axis=1) if pins.shape[1] else np.full(pins.shape[0], np.nan)
    return out


def _empty_metrics(n_pin: int, wear: str) -> dict:
    summary = {k: np.empty((0,)) for k in execution.SUMMARY_FIELDS + ("wear_total_mean", "wear_total_exact")}
    summary.update(
        wear_mean=np.empty((0, n_pin)),
        wear_exact=np.empty((0, n_pin)),
        pv_peak=np.empty((0, n_pin)),
        transmission_angle_min=np.empty((0,)),
    )
    return design_metrics(summary, wear)


def _take(metrics: dict, index) -> dict:
    return {k: v[index] for k, v in metrics.items()}


# --------------------------------------------------------------------------------------------------- fronts
@dataclass(frozen=True)
class Front:
    """A set of designs with their objectives and metrics.

    Attributes
    ----------
    x : ndarray, shape (n, n_var) [m]
    lengths : ndarray, shape (n, n_length) [m]
    f : ndarray, shape (n, 2) [-]
    metrics : dict of ndarray, see :func:`design_metrics`
    seed_index : ndarray, shape (n,) int, which seed's run found each design (-1: not from a run)
    """

    x: np.ndarray
    lengths: np.ndarray
    f: np.ndarray
    metrics: dict
    seed_index: np.ndarray

    def __len__(self) -> int:
        return len(self.f)


# ------------------------------------------------------------------------------ representative and family
def changes(front: Front, baseline: dict, index: int) -> dict:
    """Relative change of each of :data:`METRICS` against the baseline for design ``index`` [-]."""
    return {name: float(front.metrics[name][index] / baseline[name] - 1.0) for name in METRICS}


def link_changes(space: DesignSpace, front: Front, index: int) -> dict:
    """Relative change of every link against the baseline [-]."""
    rel = front.lengths[index] / space.baseline - 1.0
    return {n: float(v) for n, v in zip(space.mechanism.length_names, rel, strict=True)}


def max_link_change(space: DesignSpace, front: Front) -> np.ndarray:
    """Largest |ΔL/L0| over the links of each design, shape (n,) [-]."""
    return np.max(np.abs(front.lengths / space.baseline - 1.0), axis=1) if len(front) else np.empty(0)


def representative_index(front: Front) -> int | None:
    """The minimum-wear design whose f1 is no worse than the baseline's (1), or None if there is none."""
    ok = np.flatnonzero(front.f[:, 0] <= 1.0)
    if not ok.size:
        return None
    return int(ok[np.lexsort((front.f[ok, 0], front.f[ok, 1]))[0]])


def representative_record(space, front: Front, baseline: dict, seeds: list) -> dict | None:
    """The representative design as a JSON-ready dict (lengths in mm, changes as fractions), or None."""
    i = representative_index(front)
    if i is None:
        return None
    delta = changes(front, baseline, i)
    pins = front.metrics["wear_pins"][i] / baseline["wear_pins"] - 1.0
    return {
        "design": f"D{i + 1}",
        "seed": _seed_of(front, i, seeds),
        "lengths_mm": {
            n: float(m_to_mm(v)) for n, v in zip(space.mechanism.length_names, front.lengths[i], strict=True)
        },
        "f1": float(front.f[i, 0]),
        "f2": float(front.f[i, 1]),
        "wear_reduction": -delta["wear_total"],
        "max_link_change": float(max_link_change(space, front)[i]),
        "changes": delta,
        "link_changes": link_changes(space, front, i),
        "pin_wear_changes": {p.name: float(v) for p, v in zip(space.mechanism.pins, pins, strict=True)},
        "metrics": metric_record(_take(front.metrics, i)),
    }


def representative_reason(front: Front, config: StudyConfig) -> str | None:
    """Why no design is the representative, and what to change, in one line (None when there is one)."""
    if representative_index(front) is not None:
        return None
    floor = f"{config.floor:g}"
    if not len(front):
        return (
            f"no design of the {config.seeds} run(s) met every constraint (it assembles, and step, clearance and "
            f"duty >= {floor} x the baseline's) in {config.gens} generations of {config.pop}; try more --gens, "
            "--pop or --seeds, or a lower --floor"
        )
    return (
        f"none of the {len(front)} front designs has f1 <= 1 (the gait objective, 1 for the baseline; the best "
        f"has {float(np.min(front.f[:, 0])):.3f}); try more --gens, --pop or --seeds, or a lower --floor than "
        f"{floor}"
    )


def nearest_dominating_record(space, front: Front, baseline: dict) -> dict | None:
    """The front design that dominates the baseline with the smallest largest-link change, or None."""
    dom = np.flatnonzero(dominates(front.f, np.ones(2))) if len(front) else np.empty(0, int)
    if not dom.size:
        return None
    big = max_link_change(space, front)
    i = int(dom[np.argmin(big[dom])])
    return {
        "design": f"D{i + 1}",
        "f1": float(front.f[i, 0]),
        "f2": float(front.f[i, 1]),
        "wear_reduction": float(1.0 - front.metrics["wear_total"][i] / baseline["wear_total"]),
        "max_link_change": float(big[i]),
    }


def _seed_of(front, i, seeds):
    k = int(front.seed_index[i])
    return int(seeds[k]) if k >= 0 else None


RECORDED = (
    "flatness",
    "ripple",
    "step",
    "clearance",
    "duty",
    "wear_total",
    "wear_peak",
    "wear_total_mean",
    "wear_total_exact",
    "crank_torque_peak",
    "margin",
)
"""The quantities of a design's record in ``summary.json`` and of its ``front.csv`` row, in order (names and
units from :mod:`linkwear.quantities`)."""
APPENDED = ("transmission_angle_min", "pv_peak_max")
"""Quantities recorded after :data:`RECORDED`: last in a ``summary.json`` metrics record, and the last columns of
``front.csv`` and ``random.csv`` (after the issued ones), in their record units (deg, MPa m/s)."""


def metric_record(m: dict) -> dict:
    """One design's metrics with the unit in every key (mm for step and clearance), named as in ``summary.json``
    (strict JSON: an :data:`APPENDED` quantity that is not finite is None)."""
    out = {Q.quantity(n).contracts["summary_json"]: float(Q.quantity(n).to_record(m[n])) for n in RECORDED}
    for n in APPENDED:  # null where not finite (strict JSON)
        value = float(Q.quantity(n).to_record(m[n]))
        out[Q.quantity(n).contracts["summary_json"]] = value if np.isfinite(value) else None
    return out


def family_rows(space, front: Front, baseline: dict, seeds: list) -> list:
    """Every front design in the style of the paper's Table "family": f1, f2, changes, largest link change."""
    big = max_link_change(space, front)
    rows = []
    for i in range(len(front)):
        row = {
            "design": f"D{i + 1}",
            "seed": _seed_of(front, i, seeds),
            "f1": float(front.f[i, 0]),
            "f2": float(front.f[i, 1]),
        }
        row.update(changes(front, baseline, i))
        row["max_link_change"] = float(big[i])
        rows.append(row)
    return rows


def family_selection(rows: list, representative: dict | None, at_most: int = 8) -> list:
    """At most ``at_most`` rows spread evenly over the front (by f1), always with both ends and the representative."""
    if len(rows) <= at_most:
        return list(rows)
    picks = set(np.linspace(0, len(rows) - 1, at_most - 1).round().astype(int).tolist())
    if representative is not None:
        picks.add(int(representative["design"][1:]) - 1)
    return [rows[i] for i in sorted(picks)]


def weight_check(criteria: Criteria, front: Front, weights) -> list:
    """The baseline re-judged under other flatness weights: is it still dominated by every front design?"""
    out = []
    for w in weights:
        f = np.stack([criteria.gait_error(front.metrics, w), front.f[:, 1]], axis=1)
        n_dom = int(dominates(f, np.ones(2)).sum()) if len(front) else 0
        out.append(
            {
                "weight": float(w),
                "baseline_dominated": baseline_dominated(f),
                "n_dominating": n_dom,
                "n_front": len(front),
            }
        )
    return out


def weight_independent(front: Front, baseline: dict) -> bool:
    """True when every front design lowers flatness, ripple and total wear at once (dominance for any w)."""
    m = front.metrics
    better = (m["flatness"] < baseline["flatness"]) & (m["ripple"] < baseline["ripple"])
    return bool(len(front)) and bool(np.all(better & (m["wear_total"] < baseline["wear_total"])))


# --------------------------------------------------------------------------------------------------- CSV rows
_METRIC_COLUMNS = tuple((Q.csv_column(n)[0], n, Q.csv_column(n)[1]) for n in RECORDED)
"""The front.csv columns of the metrics: (column, quantity, scale), from :func:`linkwear.quantities.csv_column`."""
_APPENDED_COLUMNS = tuple((Q.csv_column(n)[0], n, Q.csv_column(n)[1]) for n in APPENDED)


def design_table(result: OptimizationResult, front: Front, extra: tuple = ()) -> tuple:
    """Header and rows of a designs CSV: lengths [mm], f1, f2 (NaN where undefined), every metric of
    :data:`RECORDED`, the ``extra`` columns (pairs of name and values, one per design), then :data:`APPENDED`."""
    names = result.mechanism.length_names
    criteria = result.criteria
    f1, f2 = criteria.gait_error(front.metrics), criteria.wear_ratio(front.metrics)
    header = [f"{n}_mm" for n in names] + ["f1", "f2"] + [c for c, _, _ in _METRIC_COLUMNS]
    header += [c for c, _ in extra] + [c for c, _, _ in _APPENDED_COLUMNS]
    rows = []
    for i in range(len(front)):
        row = [float(m_to_mm(v)) for v in front.lengths[i]] + [float(f1[i]), float(f2[i])]
        row += [float(front.metrics[key][i] * scale) for _, key, scale in _METRIC_COLUMNS]
        row += [float(values[i]) for _, values in extra]
        row += [float(front.metrics[key][i] * scale) for _, key, scale in _APPENDED_COLUMNS]
        rows.append(row)
    return header, rows
