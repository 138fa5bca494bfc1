"""What the optimisation study does: the paper's settings, :class:`StudyConfig` with its checks, and the box."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ... import validate
from ...errors import InvalidInputError
from ...evaluate import Settings
from ...mechanism import Mechanism
from ...space import DesignSpace, check_box
from ...wear import WEAR_FORMS
from .algorithm import AlgorithmSpec
from .criteria import REFERENCE_POINT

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

QUICK = {"pop": 16, "gens": 5, "seeds": 2, "samples": 100}
QUICK_ANGLES = 60
"""``--quick``: tiny settings for a first look and for tests; only the main floor is optimised."""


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
    algorithm : AlgorithmSpec, the pymoo algorithm and its operators (default: the paper's NSGA-II)
    min_transmission : float or None [rad], in (0, π/2]: every design must have a transmission angle of at least
        this (a fifth constraint); None (default): no such constraint, as in the paper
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
    algorithm: AlgorithmSpec = field(default_factory=AlgorithmSpec)
    min_transmission: float | None = None

    def __post_init__(self):
        for name, low in (("pop", 4), ("gens", 1), ("seeds", 1), ("seed", 0), ("samples", 1)):
            validate.integer(name, getattr(self, name), low=low)
        check_box(self.box)
        validate.real("weight", self.weight, low=0.0, high=1.0)
        validate.real("floor", self.floor, low=0.0, high=2.0)
        validate.real("sigma", self.sigma, low=0.0, high=1.0, open_low=True, open_high=True)
        object.__setattr__(self, "clearance_floors", _numbers("clearance_floors", self.clearance_floors, 2.0))
        object.__setattr__(self, "weights", _numbers("weights", self.weights, 1.0))
        validate.option("wear", self.wear, WEAR_FORMS)
        if not isinstance(self.settings, Settings):
            validate.fail("settings", "a linkwear Settings object", self.settings)
        if not isinstance(self.algorithm, AlgorithmSpec):
            validate.fail("algorithm", "an AlgorithmSpec", self.algorithm)
        object.__setattr__(self, "variables", _names("variables", self.variables))
        object.__setattr__(self, "fixed", _names("fixed", self.fixed))
        if self.variables is not None and self.fixed is not None:
            validate.fail("fixed", "left out when the variables are given (the rest are fixed)", list(self.fixed))
        object.__setattr__(self, "reference_point", _reference_point(self.reference_point))
        if self.min_transmission is not None:
            validate.real(
                "min_transmission", self.min_transmission, low=0.0, high=math.pi / 2, open_low=True, unit="rad"
            )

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


def _numbers(name, values, high) -> tuple:
    rule = f"a list of numbers in [0, {high:g}]"
    try:
        items = tuple(values)
    except TypeError:
        validate.fail(name, rule, values)
    try:
        return tuple(validate.real(name, v, low=0.0, high=high) for v in items)
    except InvalidInputError:
        validate.fail(name, rule, values)


def _names(name, values):
    if values is None:
        return None
    items = (values,) if isinstance(values, str) else tuple(values)
    if not items or not all(isinstance(v, str) and v for v in items) or len(set(items)) != len(items):
        validate.fail(name, "a list of distinct link names", values)
    return items


def _reference_point(values) -> tuple:
    rule = "two finite positive numbers (f1, f2)"
    ref = tuple(values)
    if len(ref) != 2:
        validate.fail("reference_point", rule, values)
    try:
        return tuple(validate.positive("reference_point", v) for v in ref)
    except InvalidInputError:
        validate.fail("reference_point", rule, values)


# ------------------------------------------------------------------------------------------------- the box
def default_fixed(mech: Mechanism) -> tuple:
    """The links that place the ground points and the crank (a, l and m for Jansen): fixed by default."""
    names = set(mech.crank.length.names)
    for exprs in mech.ground.values():
        for expr in exprs:
            names |= set(expr.names)
    return tuple(n for n in mech.length_names if n in names)


def design_space(mech: Mechanism, config: StudyConfig, baseline=None) -> DesignSpace:
    """The study's box: ``config.variables`` (or every link but ``config.fixed``) in baseline x (1 ± box)."""
    links = f"link names of {mech.name!r} ({', '.join(mech.length_names)})"
    if config.variables is not None:
        variables = config.variables
    else:
        fixed = default_fixed(mech) if config.fixed is None else config.fixed
        if any(name not in mech.length_names for name in fixed):
            validate.fail("fixed", links, list(fixed))
        variables = tuple(n for n in mech.length_names if n not in fixed)
    if any(name not in mech.length_names for name in variables):
        validate.fail("variables", links, list(variables))
    if not variables:
        validate.fail("fixed", "a list that leaves at least one link free", list(config.fixed or ()))
    return DesignSpace.around(mech, variables, config.box, baseline)
