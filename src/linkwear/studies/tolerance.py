"""Manufacturing-tolerance Monte Carlo: does a design's wear advantage survive Gaussian link-length errors?

Convention: at a level σ (e.g. 1 %), every design link of every build is L_i (1 + σ ε_i) with ε_i ~ N(0, 1)
independent, so σ is the standard deviation of the error as a fraction of each nominal length ("±1 %" means
σ = 1 %). The errors are drawn in the main process from ``np.random.default_rng`` with one child seed per level
(:func:`linkwear.execution.spawn_seeds`), so a seed gives the same builds, serial or pooled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from ..execution import spawn_seeds
from ..mechanism import load_mechanism
from .designs import check_variables
from .sensitivity import check_wear_form, evaluate_blocks, require_assembles, total_wear

DEFAULT_SIGMAS_PCT = (0.5, 1.0, 2.0)
"""Error levels σ [% of each nominal length] (the paper's ±0.5/1/2 %)."""
DEFAULT_BUILDS = 2000
"""Builds per level."""
DEFAULT_FLOOR = 0.85
"""Gait constraints: step, clearance and duty each >= floor x the baseline's (as in the optimisation study)."""
MAX_SIGMA_PCT = 10.0


@dataclass(frozen=True)
class ToleranceResult:
    """Every build of every tolerance level, and what it gives.

    Attributes
    ----------
    names : tuple of str, the links that carry errors
    sigmas : ndarray, shape (n_level,) [-], σ as a fraction of each nominal length
    seed : int; level_seeds : list of int, one child seed per level
    floor : float [-]
    errors : ndarray, shape (n_level, n_build, n_var) [-], relative errors σ ε
    lengths : ndarray, shape (n_level, n_build, n_length) [m]
    assembles, feasible : ndarray, shape (n_level, n_build) bool
    wear : ndarray, shape (n_level, n_build) [m^3 per cycle], NaN where a build does not assemble
    step, clearance, duty : ndarray, shape (n_level, n_build) [m], [m], [-]
    wear_baseline, wear_nominal : float [m^3 per cycle]
    baseline_gait, nominal_gait : dict with ``step`` [m], ``clearance`` [m], ``duty`` [-]
    nominal_feasible : bool, whether the error-free design meets the gait constraints
    wear_form : str
    """

    names: tuple
    sigmas: np.ndarray
    seed: int
    level_seeds: list
    floor: float
    errors: np.ndarray
    lengths: np.ndarray
    assembles: np.ndarray
    feasible: np.ndarray
    wear: np.ndarray
    step: np.ndarray
    clearance: np.ndarray
    duty: np.ndarray
    wear_baseline: float
    wear_nominal: float
    baseline_gait: dict
    nominal_gait: dict
    nominal_feasible: bool
    wear_form: str

    @property
    def reduction(self) -> np.ndarray:
        """1 - W_build / W_baseline, shape (n_level, n_build) [-], NaN where a build does not assemble."""
        return 1.0 - self.wear / self.wear_baseline

    @property
    def nominal_reduction(self) -> float:
        """1 - W_design / W_baseline of the error-free design [-]."""
        return 1.0 - self.wear_nominal / self.wear_baseline

    def levels(self) -> list:
        """One summary per level: ``sigma_pct``, ``builds``, ``assemble_fraction``, ``feasible_fraction``,
        ``mean_reduction`` and ``p5_reduction`` (over the feasible builds; None when none is feasible),
        ``n_assemble``, ``n_feasible``, ``mean_reduction_assembled``, ``seed``."""
        return [self._level(i) for i in range(self.sigmas.size)]

    def _level(self, i) -> dict:
        red, ok, feas = self.reduction[i], self.assembles[i], self.feasible[i]
        good = red[feas]
        return {
            "sigma_pct": float(100 * self.sigmas[i]),
            "builds": int(ok.size),
            "n_assemble": int(ok.sum()),
            "n_feasible": int(feas.sum()),
            "assemble_fraction": float(ok.mean()),
            "feasible_fraction": float(feas.mean()),
            "mean_reduction": float(good.mean()) if good.size else None,
            "p5_reduction": float(np.percentile(good, 5)) if good.size else None,
            "mean_reduction_assembled": float(red[ok].mean()) if ok.any() else None,
            "seed": int(self.level_seeds[i]),
        }


def check_sigmas(sigmas_pct) -> np.ndarray:
    """σ levels [%] -> fractions, each in (0, :data:`MAX_SIGMA_PCT`]."""
    values = list(sigmas_pct)
    if not values:
        validate.fail("sigmas_pct", f"one or more numbers in (0, {MAX_SIGMA_PCT:g}] [% of each length]", values)
    for value in values:
        validate.real("sigmas_pct", value, low=0.0, high=MAX_SIGMA_PCT, open_low=True, unit="% of each length")
    return np.asarray(values, dtype=float) / 100.0


def _check_counts(builds, floor):
    validate.integer("builds", builds, low=2)
    validate.real("floor", floor, low=0.0, high=1.0, unit="-")


def draw_errors(seed: int, sigmas: np.ndarray, builds: int, n_var: int) -> tuple:
    """Relative errors σ ε, shape (n_level, builds, n_var), and the child seed of each level."""
    seeds = spawn_seeds(seed, sigmas.size)
    eps = np.stack([np.random.default_rng(s).standard_normal((builds, n_var)) for s in seeds])
    return sigmas[:, None, None] * eps, seeds


def tolerance(
    mech,
    design,
    baseline,
    *,
    variables=None,
    sigmas_pct=DEFAULT_SIGMAS_PCT,
    builds=DEFAULT_BUILDS,
    seed=0,
    floor=DEFAULT_FLOOR,
    assembly=None,
    settings=None,
    wear="mean",
    executor=None,
    checkpoint=None,
    progress=True,
) -> ToleranceResult:
    """Monte Carlo of manufacturing errors on ``design``'s links, against ``baseline``.

    A build is feasible when it assembles and its step, clearance and duty are each >= ``floor`` x the
    baseline's. Builds that do not assemble are kept (``assembles`` False, NaN wear) and counted.

    Parameters
    ----------
    design, baseline : ndarray, shape (n_length,) [m], both must assemble
    sigmas_pct : sequence of float [%], σ as a percentage of each nominal length
    builds : int, builds per level
    seed : int >= 0

    Returns
    -------
    ToleranceResult
    """
    mech = load_mechanism(mech)
    names, sigmas = check_variables(mech, variables), check_sigmas(sigmas_pct)
    check_wear_form(wear)
    _check_counts(builds, floor)
    ref = require_assembles(
        mech, {"design": design, "baseline": baseline}, assembly=assembly, settings=settings, executor=executor
    )
    errors, seeds = draw_errors(seed, sigmas, builds, len(names))
    lengths = _built_lengths(mech, design, names, errors)
    label = "tolerance" if progress else None
    out = evaluate_blocks(
        mech,
        lengths.reshape(-1, mech.n_lengths),
        assembly=assembly,
        settings=settings,
        executor=executor,
        checkpoint=checkpoint,
        label=label,
    )
    drawn = {"names": names, "sigmas": sigmas, "seed": seed, "level_seeds": seeds, "errors": errors}
    return _tolerance_result(out, ref, drawn, lengths=lengths, floor=floor, wear=wear)


def _built_lengths(mech, design, names: list, errors: np.ndarray) -> np.ndarray:
    """Every build's link lengths [m], shape (n_level, builds, n_length): ``design`` with ``names`` scaled by
    1 + ``errors``."""
    n_level, builds = errors.shape[:2]
    idx = [mech.length_names.index(n) for n in names]
    lengths = np.repeat(np.asarray(design, dtype=float)[None, None, :], builds, axis=1).repeat(n_level, 0)
    lengths[..., idx] *= 1.0 + errors
    return lengths


def _tolerance_result(out: dict, ref: dict, drawn: dict, *, lengths, floor, wear) -> ToleranceResult:
    """The ToleranceResult of the builds' evaluation ``out``, the nominal and baseline summaries ``ref`` and the
    drawn errors ``drawn`` (names, sigmas, seed, level_seeds, errors)."""
    shape = lengths.shape[:2]
    base_gait, nominal_gait = _gait(ref["baseline"]), _gait(ref["design"])
    metrics = {k: out[k].reshape(shape) for k in ("assembles", "step", "clearance", "duty")}
    return ToleranceResult(
        names=drawn["names"],
        sigmas=drawn["sigmas"],
        seed=int(drawn["seed"]),
        level_seeds=drawn["level_seeds"],
        floor=float(floor),
        errors=drawn["errors"],
        lengths=lengths,
        assembles=metrics["assembles"],
        feasible=_meets(metrics, base_gait, floor) & metrics["assembles"],
        wear=total_wear(out, wear).reshape(shape),
        step=metrics["step"],
        clearance=metrics["clearance"],
        duty=metrics["duty"],
        wear_baseline=float(total_wear(ref["baseline"], wear)),
        wear_nominal=float(total_wear(ref["design"], wear)),
        baseline_gait=base_gait,
        nominal_gait=nominal_gait,
        nominal_feasible=bool(_meets(nominal_gait, base_gait, floor)),
        wear_form=wear,
    )


def _gait(summary: dict) -> dict:
    return {k: float(summary[k]) for k in ("step", "clearance", "duty")}


def _meets(values: dict, base: dict, floor: float):
    """step, clearance and duty each >= floor x the baseline's (NaN compares False)."""
    with np.errstate(invalid="ignore"):
        return np.logical_and.reduce([np.asarray(values[k]) >= floor * base[k] for k in ("step", "clearance", "duty")])
