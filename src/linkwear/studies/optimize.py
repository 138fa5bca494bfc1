"""The optimisation study: NSGA-II over link lengths for gait quality against pin wear (the paper's Sections 5-6).

The study, as the paper runs it (its Table "NSGA-II settings") and as :class:`StudyConfig` defaults to:

- design variables: every link except those that place the frame and the crank (for Jansen: b...k, with a, l,
  m fixed), each in baseline x (1 ± 0.30);
- objectives, both normalised by the baseline evaluated at the same settings so that the baseline sits at
  exactly (1, 1): f1 = w flat/flat0 + (1 - w) ripple/ripple0 (w = 0.5) and f2 = total wear / total wear0
  (mean-force form);
- constraints: step, clearance and duty each >= floor x the baseline's value (floor 0.85), and assembly at every
  crank angle;
- NSGA-II (pymoo, SBX and polynomial mutation at pymoo's defaults), population 100, 80 generations, 3 seeds
  merged into one non-dominated front, a mixed initial population (half uniform in the box, half Gaussian with
  σ = 8 % about the baseline), 361 crank angles.

Every population is evaluated in one :func:`linkwear.execution.evaluate_batch` call. Each seed's run is an
ask/tell loop that checkpoints, after every generation, the designs evaluated so far with their objectives and
constraints (float64 arrays in an ``.npz``; data only, never a pickle). A resumed run rebuilds the algorithm from
its seed and replays it, answering the generations already evaluated from those arrays, so that the algorithm's
and the random generators' states are exactly those of an uninterrupted run; then it continues live and ends with
exactly the numbers of an uninterrupted run.
"""

from __future__ import annotations

import math
import random
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import Problem
from pymoo.indicators.hv import HV
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM

from .. import __version__, execution
from ..errors import InvalidInputError
from ..evaluate import Settings
from ..execution import Executor, spawn_seeds
from ..mechanism import Mechanism, load_mechanism
from ..space import DesignSpace
from ..units import m_to_mm
from . import io

# ----------------------------------------------------------------------------------------------- constants
PAPER_POP = 100
PAPER_GENS = 80
PAPER_SEEDS = 3
PAPER_SAMPLES = 2500
PAPER_FLOOR = 0.85
PAPER_WEIGHT = 0.5
PAPER_BOX = 0.30
PAPER_SIGMA = 0.08
PAPER_CLEARANCE_FLOORS = (0.85, 0.90, 0.95)
PAPER_WEIGHTS = (0.3, 0.5, 0.7)
"""The paper's settings (its Section 5, Table "NSGA-II settings", and Section 6 for floors and weights)."""

REFERENCE_POINT = (1.1, 1.1)
"""Hypervolume reference point in the baseline-normalised (f1, f2) plane (the baseline is (1, 1))."""

PENALTY = 1.0e3
"""Objective values given to designs that do not assemble or have undefined metrics (finite, never NaN)."""

MIN_VIOLATION = 1.0e-6
"""Smallest assembly-constraint violation of a design that does not assemble (when its margin is not negative)."""

WEAR_FORMS = ("mean", "exact")
CONSTRAINTS = ("step", "clearance", "duty", "assembly")
METRICS = ("flatness", "ripple", "step", "clearance", "duty", "wear_total", "wear_peak")
"""The metrics whose change against the baseline the study reports."""

QUICK = {"pop": 16, "gens": 5, "seeds": 2, "samples": 100}
QUICK_ANGLES = 60
"""``--quick``: tiny settings for a first look and for tests; only the main floor is optimised."""

_SAMPLING_STREAM = 1
"""The initial population of seed s is drawn from ``np.random.default_rng([_SAMPLING_STREAM, s])``."""

_FLAGS = {
    "pop": "--pop",
    "gens": "--gens",
    "seeds": "--seeds",
    "seed": "--seed",
    "samples": "--samples",
    "floor": "--floor",
    "clearance_floors": "--clearance-floors",
    "weight": "--weight",
    "wear": "--wear",
    "box": "--box",
    "variables": "--variables",
    "fixed": "--fixed",
}


# ------------------------------------------------------------------------------------------- configuration
@dataclass(frozen=True, kw_only=True)
class StudyConfig:
    """What the optimisation study does (the defaults are the paper's settings).

    Attributes
    ----------
    variables : tuple of str or None, the links that vary (None: every link not in ``fixed``)
    fixed : tuple of str or None, the links held at the baseline (None: those that place the frame and the
        crank, e.g. a, l, m for Jansen); give ``variables`` or ``fixed``, not both
    box : float [-], half-width of the box about each baseline length
    weight : float [-], flatness weight w of f1 (ripple gets 1 - w)
    wear : "mean" | "exact", the form of total wear in f2
    floor : float [-], step, clearance and duty must each be >= floor x the baseline's value
    clearance_floors : tuple of float [-], clearance floors re-optimised for the floors study
    weights : tuple of float [-], flatness weights under which the baseline is re-judged
    pop, gens, seeds : int, NSGA-II population, generations (the initial one counts as the first), seeds merged
    seed : int, the recorded seed every run's seed is spawned from
    samples : int, designs of the uniform random-search baseline
    sigma : float [-], relative standard deviation of the Gaussian half of the initial population
    settings : Settings, the operating point and crank-angle grid of every evaluation
    reference_point : (float, float), hypervolume reference point in the normalised (f1, f2) plane
    """

    variables: tuple | None = None
    fixed: tuple | None = None
    box: float = PAPER_BOX
    weight: float = PAPER_WEIGHT
    wear: str = "mean"
    floor: float = PAPER_FLOOR
    clearance_floors: tuple = PAPER_CLEARANCE_FLOORS
    weights: tuple = PAPER_WEIGHTS
    pop: int = PAPER_POP
    gens: int = PAPER_GENS
    seeds: int = PAPER_SEEDS
    seed: int = 0
    samples: int = PAPER_SAMPLES
    sigma: float = PAPER_SIGMA
    settings: Settings = field(default_factory=Settings)
    reference_point: tuple = REFERENCE_POINT

    def __post_init__(self):
        _check_int("pop", self.pop, 4)
        _check_int("gens", self.gens, 1)
        _check_int("seeds", self.seeds, 1)
        _check_int("seed", self.seed, 0)
        _check_int("samples", self.samples, 1)
        _check_range("box", self.box, 0.0, 1.0, closed=False)
        _check_range("weight", self.weight, 0.0, 1.0)
        _check_range("floor", self.floor, 0.0, 2.0)
        _check_range("sigma", self.sigma, 0.0, 1.0, closed=False)
        object.__setattr__(self, "clearance_floors", _check_tuple("clearance_floors", self.clearance_floors, 2.0))
        object.__setattr__(self, "weights", _check_tuple("weights", self.weights, 1.0))
        if self.wear not in WEAR_FORMS:
            _fail("wear", self.wear, f"one of {', '.join(WEAR_FORMS)}")
        if not isinstance(self.settings, Settings):
            _fail("settings", self.settings, "a linkwear Settings object")
        object.__setattr__(self, "variables", _check_names("variables", self.variables))
        object.__setattr__(self, "fixed", _check_names("fixed", self.fixed))
        if self.variables is not None and self.fixed is not None:
            _fail("fixed", list(self.fixed), "left out when the variables are given (the rest are fixed)")
        ref = tuple(self.reference_point)
        if len(ref) != 2 or not all(_finite(v) and float(v) > 0 for v in ref):
            _fail("reference_point", self.reference_point, "two finite positive numbers (f1, f2)")
        object.__setattr__(self, "reference_point", tuple(float(v) for v in ref))

    @classmethod
    def quick(cls, **overrides) -> StudyConfig:
        """Tiny settings (:data:`QUICK`, :data:`QUICK_ANGLES` angles, only the main floor); ``overrides`` win."""
        values = dict(QUICK)
        values["settings"] = Settings(angles=QUICK_ANGLES)
        values.update(overrides)
        values.setdefault("clearance_floors", (values.get("floor", PAPER_FLOOR),))
        return cls(**values)

    @property
    def floors(self) -> tuple:
        """The (step, clearance, duty) floors of the main run."""
        return (self.floor, self.floor, self.floor)


def _fail(name, value, what):
    flag = _FLAGS.get(name, name)
    raise InvalidInputError(f"The '{flag}' option of optimize must be {what}; got {value!r}.")


def _finite(value) -> bool:
    if isinstance(value, bool):
        return False
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def _check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        _fail(name, value, f"an integer >= {minimum}")


def _check_range(name, value, low, high, *, closed=True):
    ok = _finite(value) and (low <= float(value) <= high if closed else low < float(value) < high)
    if not ok:
        _fail(name, value, f"a number in {'[' if closed else '('}{low:g}, {high:g}{']' if closed else ')'}")


def _check_tuple(name, values, high) -> tuple:
    try:
        items = tuple(values)
    except TypeError:
        _fail(name, values, f"a list of numbers in [0, {high:g}]")
    if not all(_finite(v) and 0.0 <= float(v) <= high for v in items):
        _fail(name, values, f"a list of numbers in [0, {high:g}]")
    return tuple(float(v) for v in items)


def _check_names(name, values):
    if values is None:
        return None
    items = (values,) if isinstance(values, str) else tuple(values)
    if not items or not all(isinstance(v, str) and v for v in items) or len(set(items)) != len(items):
        _fail(name, values, "a list of distinct link names")
    return items


def default_fixed(mech: Mechanism) -> tuple:
    """The links that place the ground points and the crank (a, l and m for Jansen): fixed by default."""
    names = set(mech.crank.length.names)
    for exprs in mech.ground.values():
        for expr in exprs:
            names |= set(expr.names)
    return tuple(n for n in mech.length_names if n in names)


def design_space(mech: Mechanism, config: StudyConfig, baseline=None) -> DesignSpace:
    """The study's box: ``config.variables`` (or every link but ``config.fixed``) in baseline x (1 ± box)."""
    if config.variables is not None:
        variables = config.variables
    else:
        fixed = default_fixed(mech) if config.fixed is None else config.fixed
        for name in fixed:
            if name not in mech.length_names:
                _fail("fixed", list(fixed), f"link names of {mech.name!r} ({', '.join(mech.length_names)})")
        variables = tuple(n for n in mech.length_names if n not in fixed)
    for name in variables:
        if name not in mech.length_names:
            _fail("variables", list(variables), f"link names of {mech.name!r} ({', '.join(mech.length_names)})")
    if not variables:
        _fail("fixed", list(config.fixed or ()), "a list that leaves at least one link free")
    return DesignSpace.around(mech, variables, config.box, baseline)


# ----------------------------------------------------------------------------------- objectives, constraints
def design_metrics(summary: dict, wear: str) -> dict:
    """The per-design quantities the study judges, from an :func:`~linkwear.execution.evaluate_batch` summary.

    Returns
    -------
    dict of ndarray, shape (n_design,) unless noted: ``assembles``, ``margin`` [-], ``flatness`` [-],
    ``ripple`` [-], ``step`` [m], ``clearance`` [m], ``duty`` [-], ``wear_total`` [m^3] (in form ``wear``),
    ``wear_peak`` [m^3] (largest pin), ``wear_pins`` (n_design, n_pin) [m^3], ``wear_total_mean``,
    ``wear_total_exact`` [m^3], ``crank_torque_peak`` [N m]; NaN where a design does not assemble.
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
        )
    }
    out["wear_total"] = np.asarray(summary[f"wear_total_{wear}"])
    out["wear_pins"] = np.asarray(pins)
    out["wear_peak"] = np.max(pins, axis=1) if pins.shape[1] else np.full(pins.shape[0], np.nan)
    return out


def _empty_metrics(n_pin: int, wear: str) -> dict:
    summary = {k: np.empty((0,)) for k in execution.SUMMARY_FIELDS + ("wear_total_mean", "wear_total_exact")}
    summary.update(wear_mean=np.empty((0, n_pin)), wear_exact=np.empty((0, n_pin)))
    return design_metrics(summary, wear)


def _take(metrics: dict, index) -> dict:
    return {k: v[index] for k, v in metrics.items()}


@dataclass(frozen=True)
class Criteria:
    """How a design is judged: objectives and constraints against the baseline's metrics.

    Attributes
    ----------
    baseline : dict of float, the baseline's :func:`design_metrics` (SI units)
    weight : float [-], flatness weight of f1
    floors : (float, float, float) [-], floors of step, clearance and duty relative to the baseline
    wear : "mean" | "exact", the form of total wear in f2
    """

    baseline: dict
    weight: float
    floors: tuple
    wear: str = "mean"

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
        """Objectives F, shape (n, 2), and constraints G <= 0, shape (n, 4) (step, clearance, duty, assembly).

        Notes
        -----
        Never NaN or infinite: a design that does not assemble (or has undefined metrics) gets F =
        :data:`PENALTY` and gait constraints equal to the floors (as if its metrics were 0); its assembly
        constraint is -margin (positive: the margin is negative), at least :data:`MIN_VIOLATION`.
        """
        ok = self.valid(metrics)
        f = np.stack([self.gait_error(metrics), self.wear_ratio(metrics)], axis=1)
        f = np.where(ok[:, None], f, PENALTY)
        g = np.empty((ok.size, 4))
        for n, name in enumerate(CONSTRAINTS[:3]):
            ratio = np.where(ok, metrics[name] / self.baseline[name], 0.0)
            g[:, n] = self.floors[n] - ratio
        margin = np.nan_to_num(np.asarray(metrics["margin"], dtype=float), nan=-1.0, posinf=1.0, neginf=-1.0)
        g[:, 3] = np.where(ok, np.minimum(-margin, 0.0), np.maximum(-margin, MIN_VIOLATION))
        return f, g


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


# ------------------------------------------------------------------------------------------------- problem
class LinkageProblem(Problem):
    """The pymoo problem: a whole population per call, through :func:`~linkwear.execution.evaluate_batch`.

    Parameters
    ----------
    space : DesignSpace, the variables and their box [m]
    criteria : Criteria
    assembly : str, the assembly mode
    settings : Settings
    executor : Executor, where batches run

    Notes
    -----
    While a :class:`_Tape` is attached (``tape``), every evaluation is recorded on it, and evaluations it holds
    already are answered from it (the replay of a resumed run).
    """

    def __init__(self, space: DesignSpace, criteria: Criteria, *, assembly: str, settings: Settings, executor=None):
        xl, xu = space.pymoo_bounds()
        super().__init__(n_var=space.n_var, n_obj=2, n_ieq_constr=len(CONSTRAINTS), xl=xl, xu=xu)
        self.space, self.criteria, self.assembly, self.settings = space, criteria, assembly, settings
        self.executor = executor
        self.tape = None

    def metrics(self, x: np.ndarray, progress: str | None = None) -> dict:
        """:func:`design_metrics` of the designs ``x``, shape (n, n_var) [m], in one batched evaluation."""
        x = np.asarray(x, dtype=float).reshape(-1, self.space.n_var)
        if not len(x):
            return _empty_metrics(len(self.space.mechanism.pins), self.criteria.wear)
        summary = execution.evaluate_batch(
            self.space.mechanism,
            self.space.lengths(x),
            assembly=self.assembly,
            settings=self.settings,
            executor=self.executor or Executor(),
            progress=progress,
        )
        return design_metrics(summary, self.criteria.wear)

    def _evaluate(self, x, out, *args, **kwargs):
        tape = self.tape
        answer = tape.answer(x) if tape is not None else None
        if answer is None:
            f, g = self.criteria.judge(self.metrics(x))
            if tape is not None:
                tape.record(x, f, g)
            answer = (f, g)
        out["F"], out["G"] = answer

    def __getstate__(self):
        state = self.__dict__.copy()
        state["executor"] = state["tape"] = None
        return state


class _Tape:
    """The evaluations of one NSGA-II run, in order: ``(X, F, G)`` float64 arrays per call.

    Calls already on the tape are answered from it (checking that the algorithm asks for exactly the recorded
    designs); later calls are evaluated and recorded.
    """

    def __init__(self, calls=(), checkpoint=None):
        self.calls, self.n, self.checkpoint = list(calls), 0, checkpoint
        self.archive = io.ArrayArchive()  # the checkpoint's members so far (see _save_seed)

    @property
    def replaying(self) -> bool:
        return self.n < len(self.calls)

    def answer(self, x):
        if not self.replaying:
            return None
        sx, sf, sg = self.calls[self.n]
        x = np.asarray(x, dtype=float)
        if sx.shape != x.shape or not np.array_equal(sx, x):
            raise io.ResultsFileError(
                f"The checkpoint {str(self.checkpoint)!r} does not replay: evaluation {self.n + 1} of the resumed run "
                "asks for other designs than it recorded (another numpy or pymoo version?); "
                f"{io.FRESH}."
            )
        self.n += 1
        return sf.copy(), sg.copy()

    def record(self, x, f, g):
        self.calls.append(tuple(np.array(v, dtype=float) for v in (x, f, g)))
        self.n += 1


def baseline_metrics(space: DesignSpace, *, assembly: str, settings: Settings, wear: str, executor=None) -> dict:
    """The baseline design's :func:`design_metrics` as floats; InvalidInputError if it cannot be judged."""
    summary = execution.evaluate_batch(
        space.mechanism, space.baseline[None, :], assembly=assembly, settings=settings, executor=executor
    )
    m = _take(design_metrics(summary, wear), 0)
    if not bool(m["assembles"]):
        raise InvalidInputError(
            f"The baseline design of {space.mechanism.name!r} does not assemble in mode {assembly!r} "
            f"(margin {float(m['margin']):.4f}); optimize needs a baseline that assembles at every crank angle."
        )
    bad = [n for n in METRICS if not (np.isfinite(m[n]) and m[n] > 0)]
    if bad:
        raise InvalidInputError(
            f"The baseline design's {', '.join(bad)} must be positive to normalise the objectives and "
            f"constraints; got {', '.join(f'{float(m[n])!r}' for n in bad)}."
        )
    out = {k: (float(v) if np.ndim(v) == 0 else np.asarray(v, dtype=float)) for k, v in m.items()}
    out["assembles"] = True
    return out


# ------------------------------------------------------------------------------------------------- sampling
def mixed_sample(space: DesignSpace, n: int, seed: int, *, sigma: float = PAPER_SIGMA) -> np.ndarray:
    """The mixed initial population: n//2 uniform in the box, the rest Gaussian about the baseline.

    Parameters
    ----------
    n : int, population size
    seed : int, the run's seed; the draw uses ``np.random.default_rng([1, seed])``
    sigma : float [-], relative standard deviation: x = x0 (1 + sigma z), clipped to the box

    Returns
    -------
    ndarray, shape (n, n_var) [m]; rows 0..n//2-1 uniform, the rest Gaussian
    """
    rng = np.random.default_rng([_SAMPLING_STREAM, int(seed)])
    n_uniform = n // 2
    uniform = space.lower + (space.upper - space.lower) * rng.random((n_uniform, space.n_var))
    gauss = space.x_baseline * (1.0 + sigma * rng.standard_normal((n - n_uniform, space.n_var)))
    return np.vstack([uniform, np.clip(gauss, space.lower, space.upper)])


def uniform_sample(space: DesignSpace, n: int, seed: int) -> np.ndarray:
    """``n`` designs uniform in the box from ``np.random.default_rng(seed)``, shape (n, n_var) [m]."""
    rng = np.random.default_rng(int(seed))
    return space.lower + (space.upper - space.lower) * rng.random((n, space.n_var))


# ------------------------------------------------------------------------------------------------ one seed
@dataclass(frozen=True)
class SeedRun:
    """One NSGA-II run.

    Attributes
    ----------
    seed : int
    history : ndarray, shape (n_gen, 3): generation, evaluations so far, hypervolume of the feasible front
    x : ndarray, shape (n_front, n_var) [m], the final population's feasible non-dominated designs
    f : ndarray, shape (n_front, 2) [-], their objectives
    """

    seed: int
    history: np.ndarray
    x: np.ndarray
    f: np.ndarray

    @property
    def hypervolume_final(self) -> float:
        return float(self.history[-1, 2])


@contextmanager
def _caller_random_state():
    """Leave the caller's global ``np.random`` and ``random`` states as they were."""
    np_state, py_state = np.random.get_state(), random.getstate()
    try:
        yield
    finally:
        np.random.set_state(np_state)
        random.setstate(py_state)


def _new_state(problem, initial, seed, gens) -> dict:
    algorithm = NSGA2(
        pop_size=len(initial),
        sampling=initial,
        crossover=SBX(eta=15, prob=0.9),
        mutation=PM(eta=20),
        eliminate_duplicates=True,
    )
    algorithm.setup(problem, termination=("n_gen", gens), seed=int(seed), verbose=False)
    return {
        "algorithm": algorithm,
        "history": [],
        "np_random": np.random.RandomState(int(seed)).get_state(),
        "py_random": random.Random(int(seed)).getstate(),
    }


def _feasible(pop) -> tuple:
    x, f, cv = pop.get("X", "F", "CV")
    ok = cv.ravel() <= 0.0
    return x[ok], f[ok]


def _next_generation(state: dict, reference_point):
    """Ask, evaluate (one batch) and tell one generation; record its hypervolume and the random states."""
    np.random.set_state(state["np_random"])
    random.setstate(state["py_random"])
    algorithm = state["algorithm"]
    pop = algorithm.ask()
    algorithm.evaluator.eval(algorithm.problem, pop, algorithm=algorithm)
    algorithm.tell(infills=pop)
    _, f = _feasible(algorithm.pop)
    hv = hypervolume(f[nondominated(f)], reference_point)
    state["history"].append((len(state["history"]) + 1, algorithm.evaluator.n_eval, hv))
    state["np_random"], state["py_random"] = np.random.get_state(), random.getstate()


def _finished(state: dict, seed: int) -> SeedRun:
    x, f = _feasible(state["algorithm"].pop)
    keep = nondominated(f)
    x, f = x[keep], f[keep]
    order = np.lexsort((f[:, 1], f[:, 0]))
    return SeedRun(
        seed=int(seed), history=np.array(state["history"], dtype=float).reshape(-1, 3), x=x[order], f=f[order]
    )


SEED_FORMAT = "linkwear NSGA-II run"
RANDOM_FORMAT = "linkwear random search"


def read_checkpoint(path, key: dict, kind: str = SEED_FORMAT) -> tuple | None:
    """``(meta, arrays)`` of a checkpoint written with the content key ``key``, or None when there is none.

    Raises
    ------
    ResultsFileError
        One line, when the file is not such a checkpoint, or was written with other settings, another
        mechanism description or another linkwear version (saying which).
    """
    if path is None or not Path(path).exists():
        return None
    meta, arrays = io.load_arrays(path, what="linkwear optimize checkpoint")
    if meta.get("format") != kind or not isinstance(meta.get("key"), dict):
        raise io.ResultsFileError(f"The file {str(path)!r} is not a {kind} checkpoint; {io.FRESH}.")
    change = io.describe_difference(meta["key"], io.plain(key))
    if change is not None:
        raise io.ResultsFileError(
            f"The '--resume' option found a checkpoint {str(path)!r} written with other settings: {change}; "
            f"{io.FRESH}."
        )
    return meta, arrays


def _seed_calls(path, meta, arrays, problem) -> list:
    """The stored evaluations ``(X, F, G)`` of a checkpoint, each checked against the problem's shape."""
    columns = (problem.n_var, problem.n_obj, problem.n_ieq_constr)
    calls = []
    n = meta.get("calls")
    if not isinstance(n, int) or n < 0:
        raise io.ResultsFileError(f"The file {str(path)!r} is not a {SEED_FORMAT} checkpoint; {io.FRESH}.")
    for i in range(n):
        try:
            call = tuple(np.asarray(arrays[f"{k}{i}"]) for k in "xfg")
        except KeyError:
            raise io.ResultsFileError(f"The checkpoint {str(path)!r} is truncated (evaluation {i + 1} of {n} is "
                                      f"missing); {io.FRESH}.") from None  # fmt: skip
        shapes_ok = all(v.ndim == 2 and v.shape[1] == n for v, n in zip(call, columns, strict=True))
        if not shapes_ok or any(v.dtype != np.float64 for v in call) or len({len(v) for v in call}) != 1:
            raise io.ResultsFileError(f"The checkpoint {str(path)!r} holds malformed arrays; {io.FRESH}.")
        calls.append(call)
    return calls


def _save_seed(path, key, tape, state, done):
    archive = tape.archive  # the calls saved before are serialised already: a save only adds the new ones
    for i in range(len(archive) // 3, len(tape.calls)):
        for k, v in zip("xfg", tape.calls[i], strict=True):
            archive.add(f"{k}{i}", v)
    meta = {"format": SEED_FORMAT, "key": key, "calls": len(tape.calls), "generations": len(state["history"]),
            "done": bool(done)}  # fmt: skip
    archive.save(path, meta)


def run_seed(
    problem: LinkageProblem,
    initial: np.ndarray,
    *,
    seed: int,
    gens: int,
    reference_point=REFERENCE_POINT,
    checkpoint=None,
    resume: bool = False,
    fingerprint: dict | None = None,
    label: str | None = None,
) -> SeedRun:
    """Run NSGA-II for ``gens`` generations from ``initial``, checkpointing after every generation.

    Parameters
    ----------
    problem : LinkageProblem
    initial : ndarray, shape (pop, n_var) [m], the initial population
    seed : int, pymoo's seed (and of the global random states during the run)
    checkpoint : path or None, the ``.npz`` where every evaluation so far is stored after each generation
    resume : bool, continue from ``checkpoint`` if it exists: the run is replayed from its seed with the stored
        evaluations, then continued (a finished run is replayed whole, without evaluating anything)
    fingerprint : dict, the content key (settings, mechanism, version) the checkpoint must have been written with
    label : str, progress-bar label (None: no bar)

    Returns
    -------
    SeedRun
    """
    key = io.plain(fingerprint or {})
    found = read_checkpoint(checkpoint, key) if resume else None
    calls = _seed_calls(checkpoint, *found, problem) if found is not None else []
    replayed = found[0].get("generations", 0) if found is not None else 0
    state = _new_state(problem, initial, seed, gens)
    tape = _Tape(calls, checkpoint)
    problem.tape = tape
    bar = _bar(gens, label, min(int(replayed), gens) if isinstance(replayed, int) else 0)
    try:
        with _caller_random_state():
            while state["algorithm"].has_next():
                live = not tape.replaying
                _next_generation(state, reference_point)
                if live and checkpoint is not None:
                    _save_seed(checkpoint, key, tape, state, done=False)
                if live and bar is not None:
                    bar.update(1)
    finally:
        problem.tape = None
        bar.close() if bar is not None else None
    if tape.replaying:
        raise io.ResultsFileError(
            f"The checkpoint {str(checkpoint)!r} holds more evaluations than this run makes; {io.FRESH}."
        )
    result = _finished(state, seed)
    unchanged = found is not None and found[0].get("done") is True and len(tape.calls) == len(calls)
    if checkpoint is not None and not unchanged:
        _save_seed(checkpoint, key, tape, state, done=True)
    return result


def _bar(total, label, initial):
    if label is None:
        return None
    bar = execution.progress_bar(total, label)
    bar.unit = "gen"
    bar.update(initial)
    return bar


# ------------------------------------------------------------------------------------------ merged fronts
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


def describe(problem: LinkageProblem, x: np.ndarray, seed_index=None, progress: str | None = None) -> Front:
    """Evaluate designs ``x`` (one batch) and judge them: a :class:`Front`."""
    x = np.asarray(x, dtype=float).reshape(-1, problem.space.n_var)
    metrics = problem.metrics(x, progress=progress)
    f, _ = problem.criteria.judge(metrics)
    lengths = problem.space.lengths(x) if len(x) else np.empty((0, problem.space.mechanism.n_lengths))
    seeds = np.full(len(x), -1) if seed_index is None else np.asarray(seed_index, dtype=int)
    return Front(x=x, lengths=lengths, f=f, metrics=metrics, seed_index=seeds)


def baseline_dominated(f: np.ndarray) -> bool:
    """True when there is at least one design and every row of ``f`` dominates the baseline (1, 1)."""
    return bool(len(f)) and bool(np.all(dominates(np.asarray(f), np.ones(2))))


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
        return (f"no design of the {config.seeds} run(s) met every constraint (it assembles, and step, clearance and "
                f"duty >= {floor} x the baseline's) in {config.gens} generations of {config.pop}; try more --gens, "
                "--pop or --seeds, or a lower --floor")  # fmt: skip
    return (f"none of the {len(front)} front designs has f1 <= 1 (the gait objective, 1 for the baseline; the best "
            f"has {float(np.min(front.f[:, 0])):.3f}); try more --gens, --pop or --seeds, or a lower --floor than "
            f"{floor}")  # fmt: skip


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


def metric_record(m: dict) -> dict:
    """One design's metrics with the unit in every key (mm for step and clearance)."""
    return {
        "flatness": float(m["flatness"]),
        "ripple": float(m["ripple"]),
        "step_mm": float(m_to_mm(m["step"])),
        "clearance_mm": float(m_to_mm(m["clearance"])),
        "duty": float(m["duty"]),
        "wear_total_m3": float(m["wear_total"]),
        "wear_peak_m3": float(m["wear_peak"]),
        "wear_total_mean_m3": float(m["wear_total_mean"]),
        "wear_total_exact_m3": float(m["wear_total_exact"]),
        "crank_torque_peak_Nm": float(m["crank_torque_peak"]),
        "assembly_margin": float(m["margin"]),
    }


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


# ------------------------------------------------------------------------------------------- random search
@dataclass(frozen=True)
class RandomSearch:
    """The uniform random-search baseline over the same box.

    Attributes
    ----------
    seed : int
    designs : Front, every sample (objectives :data:`PENALTY` where a design does not assemble)
    g : ndarray, shape (n, 4), constraint values (<= 0: satisfied)
    """

    seed: int
    designs: Front
    g: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        """Samples that satisfy every constraint, shape (n,) bool."""
        return np.all(self.g <= 0.0, axis=1)

    def front_f(self) -> np.ndarray:
        """Objectives of the feasible non-dominated samples, shape (n_front, 2)."""
        f = self.designs.f[self.feasible]
        return f[nondominated(f)]


def random_search(
    problem: LinkageProblem,
    n: int,
    seed: int,
    *,
    checkpoint=None,
    resume: bool = False,
    fingerprint: str = "",
    progress: str | None = None,
) -> RandomSearch:
    """Evaluate ``n`` uniform samples of the box in one batch (reused from ``checkpoint``, an ``.npz``, on resume)."""
    key = io.plain(fingerprint or {})
    found = read_checkpoint(checkpoint, key, RANDOM_FORMAT) if resume else None
    x = uniform_sample(problem.space, n, seed)
    if found is not None:
        metrics = _stored_metrics(checkpoint, found[1], x, problem)
        designs = Front(x=x, lengths=problem.space.lengths(x), f=problem.criteria.judge(metrics)[0],
                        metrics=metrics, seed_index=np.full(len(x), -1))  # fmt: skip
    else:
        designs = describe(problem, x, progress=progress)
    _, g = problem.criteria.judge(designs.metrics)
    result = RandomSearch(seed=int(seed), designs=designs, g=g)
    if checkpoint is not None and found is None:
        arrays = {"x": x, **{f"metric_{k}": np.asarray(v) for k, v in designs.metrics.items()}}
        io.save_arrays(checkpoint, arrays, {"format": RANDOM_FORMAT, "key": key, "done": True})
    return result


def _stored_metrics(path, arrays, x, problem) -> dict:
    expected = _empty_metrics(len(problem.space.mechanism.pins), problem.criteria.wear)
    stored = arrays.get("x")
    ok = stored is not None and stored.shape == x.shape and np.array_equal(stored, x)
    metrics = {}
    for k, empty in expected.items():
        v = arrays.get(f"metric_{k}")
        ok = ok and v is not None and v.shape[:1] == (len(x),) and v.shape[1:] == empty.shape[1:]
        ok = ok and v.dtype.kind in "fb"
        metrics[k] = v
    if not ok:
        raise io.ResultsFileError(f"The checkpoint {str(path)!r} does not hold this random search; {io.FRESH}.")
    return metrics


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
        criteria = Criteria(self.baseline, self.config.weight, tuple(floors), self.config.wear)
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


def _clear_checkpoints(directory: Path):
    for pattern in ("floor-*-seed-*.npz", "random.npz"):
        for path in directory.glob(pattern):
            path.unlink()


def settings_record(mech: Mechanism, assembly: str, space: DesignSpace, config: StudyConfig) -> dict:
    """Everything needed to rerun the study, JSON-ready (lengths in mm, speed in rev/s)."""
    s = config.settings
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
        **s.record(),
        "reference_point": list(config.reference_point),
        "normalisation": "f1 = w flatness/flatness0 + (1-w) ripple/ripple0, f2 = wear/wear0, with the baseline "
        "evaluated at these settings (so the baseline is exactly (1, 1)); the hypervolume is "
        "computed in this plane with no further scaling, over feasible non-dominated points "
        "below the reference point",
        "algorithm": "pymoo NSGA2, SBX(eta=15, prob=0.9), PM(eta=20), eliminate_duplicates=True; the initial "
        "population counts as generation 1",
        "initial_population": f"pop//2 uniform in the box, the rest x0 (1 + sigma z) clipped to the box, from "
        f"numpy default_rng([{_SAMPLING_STREAM}, seed])",
        "random_search": "uniform in the box from numpy default_rng(random seed)",
        "penalty": PENALTY,
    }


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
        return Criteria(self.baseline, self.config.weight, self.main.floors, self.config.wear)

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
    rnd = random_search(
        ctx.problem(config.floors),
        config.samples,
        seeds["random"],
        checkpoint=ctx.path("random.npz"),
        resume=resume,
        fingerprint={**ctx.fingerprint, "random": int(seeds["random"])},
        progress="random search" if progress else None,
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
        random=rnd,
        settings=record,
        executor=executor.describe(),
    )


def _context(space, baseline, config, mode, executor, seeds, checkpoint_dir, resume, record, progress, log):
    directory = None if checkpoint_dir is None else Path(checkpoint_dir)
    if directory is not None and not resume and directory.is_dir():
        _clear_checkpoints(directory)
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


# --------------------------------------------------------------------------------------------------- outputs
_METRIC_COLUMNS = (
    ("flatness", "flatness", 1.0),
    ("ripple", "ripple", 1.0),
    ("step_mm", "step", 1e3),
    ("clearance_mm", "clearance", 1e3),
    ("duty", "duty", 1.0),
    ("wear_total_m3", "wear_total", 1.0),
    ("wear_peak_m3", "wear_peak", 1.0),
    ("wear_total_mean_m3", "wear_total_mean", 1.0),
    ("wear_total_exact_m3", "wear_total_exact", 1.0),
    ("crank_torque_peak_Nm", "crank_torque_peak", 1.0),
    ("assembly_margin", "margin", 1.0),
)


def design_table(result: OptimizationResult, front: Front) -> tuple:
    """Header and rows of a designs CSV: lengths [mm], f1, f2 (NaN where undefined) and every metric."""
    names = result.mechanism.length_names
    criteria = result.criteria
    f1, f2 = criteria.gait_error(front.metrics), criteria.wear_ratio(front.metrics)
    header = [f"{n}_mm" for n in names] + ["f1", "f2"] + [c for c, _, _ in _METRIC_COLUMNS]
    rows = []
    for i in range(len(front)):
        row = [float(m_to_mm(v)) for v in front.lengths[i]] + [float(f1[i]), float(f2[i])]
        row += [float(front.metrics[key][i] * scale) for _, key, scale in _METRIC_COLUMNS]
        rows.append(row)
    return header, rows


def write_outputs(result: OptimizationResult, out_dir) -> dict:
    """Write the study's files atomically into ``out_dir``; returns ``{name: path}``.

    Files: ``front.csv``, ``history.csv``, ``random.csv``, ``family.csv``, ``summary.json``, ``pareto.png``/``.pdf``
    and ``convergence.png``/``.pdf``.
    """
    out = Path(out_dir)
    summary = result.summary()
    paths = {name: out / name for name in ("front.csv", "history.csv", "random.csv", "family.csv", "summary.json")}
    _write_front(result, summary, paths["front.csv"])
    io.write_csv(
        paths["history.csv"],
        ["seed", "generation", "n_eval", "hypervolume"],
        [[r.seed, int(g), int(n), float(h)] for r in result.main.runs for g, n, h in r.history],
    )
    _write_random(result, paths["random.csv"])
    rows = family_rows(result.space, result.front, result.baseline, result.seeds["runs"])
    io.write_csv(paths["family.csv"], list(rows[0]) if rows else ["design"], [list(r.values()) for r in rows])
    io.write_json(paths["summary.json"], summary)
    paths.update(_write_figures(result, out))
    return paths


def _write_front(result, summary, path):
    header, rows = design_table(result, result.front)
    big = max_link_change(result.space, result.front)
    wear = 1.0 - result.front.metrics["wear_total"] / result.baseline["wear_total"]
    seeds = [_seed_of(result.front, i, result.seeds["runs"]) for i in range(len(result.front))]
    io.write_csv(
        path,
        ["design", "seed"] + header + ["wear_reduction", "max_link_change"],
        [[f"D{i + 1}", seeds[i]] + row + [float(wear[i]), float(big[i])] for i, row in enumerate(rows)],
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


def _write_figures(result, out: Path) -> dict:
    import io as _bytes

    from ..report import figures_optimize as figs

    paths = {}
    for name, plot in (("pareto", figs.plot_pareto), ("convergence", figs.plot_convergence)):
        fig = plot(result).figure
        for ext in ("png", "pdf"):
            buffer = _bytes.BytesIO()
            meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
            fig.savefig(buffer, format=ext, dpi=150, bbox_inches="tight", metadata=meta)
            paths[f"{name}.{ext}"] = out / f"{name}.{ext}"
            io.write_bytes(paths[f"{name}.{ext}"], buffer.getvalue())
        figs.close(fig)
    return paths


__all__ = [
    "Criteria",
    "FloorRun",
    "Front",
    "LinkageProblem",
    "OptimizationResult",
    "RandomSearch",
    "SeedRun",
    "StudyConfig",
    "baseline_dominated",
    "design_metrics",
    "design_space",
    "dominates",
    "hypervolume",
    "merge_fronts",
    "mixed_sample",
    "nondominated",
    "random_search",
    "run_optimization",
    "run_seed",
    "summary_record",
    "uniform_sample",
    "weight_check",
    "write_outputs",
]
