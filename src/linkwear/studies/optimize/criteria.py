"""How a design is judged: objectives f1, f2 and constraints against the baseline; dominance and hypervolume."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymoo.indicators.hv import HV

from ... import validate

REFERENCE_POINT = (1.1, 1.1)
"""Hypervolume reference point in the baseline-normalised (f1, f2) plane (the baseline is (1, 1))."""

PENALTY = 1.0e3
"""Objective values given to designs that do not assemble or have undefined metrics (finite, never NaN)."""

MIN_VIOLATION = 1.0e-6
"""Smallest assembly-constraint violation of a design that does not assemble (when its margin is not negative)."""

CONSTRAINTS = ("step", "clearance", "duty", "assembly")
TRANSMISSION = "transmission"
"""The optional fifth constraint: transmission_angle_min >= the study's ``min_transmission``."""
METRICS = ("flatness", "ripple", "step", "clearance", "duty", "wear_total", "wear_peak")
"""The metrics whose change against the baseline the study reports."""


@dataclass(frozen=True)
class Criteria:
    """How a design is judged: objectives and constraints against the baseline's metrics.

    Attributes
    ----------
    baseline : dict of float, the baseline's :func:`design_metrics` (SI units)
    weight : float [-], flatness weight of f1
    floors : (float, float, float) [-], floors of step, clearance and duty relative to the baseline
    wear : "mean" | "exact", the form of total wear in f2
    min_transmission : float or None [rad], the smallest transmission angle a design may have (None: no such
        constraint, and :meth:`judge` gives the four constraints of :data:`CONSTRAINTS`)
    """

    baseline: dict
    weight: float
    floors: tuple
    wear: str = "mean"
    min_transmission: float | None = None

    def __post_init__(self):
        if self.min_transmission is not None and not np.isfinite(self.baseline.get("transmission_angle_min", np.nan)):
            validate.fail(
                "min_transmission",
                "left off: the baseline's transmission_angle_min is not finite",
                self.min_transmission,
                "give a baseline that assembles",
            )

    @property
    def constraints(self) -> tuple:
        """The names of the constraints, in the order of the columns of G."""
        return CONSTRAINTS + ((TRANSMISSION,) if self.min_transmission is not None else ())

    def gait_error(self, metrics: dict, weight: float | None = None) -> np.ndarray:
        """f1 = w flat/flat0 + (1 - w) ripple/ripple0, shape (n_design,) [-] (NaN where undefined)."""
        w = self.weight if weight is None else weight
        b = self.baseline
        return w * metrics["flatness"] / b["flatness"] + (1.0 - w) * metrics["ripple"] / b["ripple"]

    def wear_ratio(self, metrics: dict) -> np.ndarray:
        """f2 = total wear / total wear0, shape (n_design,) [-]."""
        return metrics["wear_total"] / self.baseline["wear_total"]

    def valid(self, metrics: dict) -> np.ndarray:
        """Designs that assemble and whose every judged metric is finite, shape (n_design,) bool."""
        ok = np.asarray(metrics["assembles"], dtype=bool).copy()
        for name in METRICS:
            ok &= np.isfinite(metrics[name])
        return ok

    def judge(self, metrics: dict) -> tuple:
        """Objectives F, shape (n, 2), and constraints G <= 0, shape (n, 4) (step, clearance, duty, assembly), or
        (n, 5) with ``min_transmission`` - transmission_angle_min [rad] when :attr:`min_transmission` is set.

        Notes
        -----
        Never NaN or infinite: a design that does not assemble (or has undefined metrics) gets F =
        :data:`PENALTY` and gait constraints equal to the floors (as if its metrics were 0); its assembly
        constraint is -margin (positive: the margin is negative), at least :data:`MIN_VIOLATION`; its transmission
        constraint is ``min_transmission`` (as if its angle were 0), as is that of a design whose angle is NaN.
        """
        ok = self.valid(metrics)
        f = np.stack([self.gait_error(metrics), self.wear_ratio(metrics)], axis=1)
        f = np.where(ok[:, None], f, PENALTY)
        g = np.empty((ok.size, len(CONSTRAINTS)))
        for n, name in enumerate(CONSTRAINTS[:3]):
            ratio = np.where(ok, metrics[name] / self.baseline[name], 0.0)
            g[:, n] = self.floors[n] - ratio
        margin = np.nan_to_num(np.asarray(metrics["margin"], dtype=float), nan=-1.0, posinf=1.0, neginf=-1.0)
        g[:, 3] = np.where(ok, np.minimum(-margin, 0.0), np.maximum(-margin, MIN_VIOLATION))
        if self.min_transmission is None:
            return f, g
        angle = np.asarray(metrics["transmission_angle_min"], dtype=float)
        angle = np.where(ok & np.isfinite(angle), angle, 0.0)
        return f, np.column_stack([g, self.min_transmission - angle])


def dominates(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each row of ``a`` Pareto-dominates ``b`` (minimisation); broadcasts over leading axes."""
    return np.all(a <= b, axis=-1) & np.any(a < b, axis=-1)


def nondominated(f: np.ndarray) -> np.ndarray:
    """Mask of the rows of ``f``, shape (n, n_obj), that no other row dominates."""
    if len(f) == 0:
        return np.zeros(0, dtype=bool)
    return ~dominates(f[None, :, :], f[:, None, :]).any(axis=1)


def hypervolume(f: np.ndarray, reference_point=REFERENCE_POINT) -> float:
    """Hypervolume of the points ``f``, shape (n, 2), below ``reference_point`` (0 when there are none)."""
    ref = np.asarray(reference_point, dtype=float)
    f = np.asarray(f, dtype=float).reshape(-1, ref.size)
    f = f[np.all(f < ref, axis=1)]
    return float(HV(ref_point=ref)(f)) if len(f) else 0.0


def baseline_dominated(f: np.ndarray) -> bool:
    """True when there is at least one design and every row of ``f`` dominates the baseline (1, 1)."""
    return bool(len(f)) and bool(np.all(dominates(np.asarray(f), np.ones(2))))
