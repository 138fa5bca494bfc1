"""The paper's numbers as data: every numeric claim of Wang's Jansen paper, with where it comes from.

Source: J. Wang, "Durability-Aware Multi-Objective Optimization of the Jansen Linkage: Trading Gait Quality
Against Joint Wear" (the LaTeX source's ``\\newcommand`` macros hold its headline numbers; tables and sections are
named by their LaTeX labels, e.g. ``tab:cmp``). The known problems are those of the project's model
specification ("What the paper gets wrong" in the README). Nothing here is computed: :mod:`linkwear.studies.paper`
reads these constants, evaluates the same quantities and judges each claim with :func:`judge`.

Fractions are plain fractions (0.56 for the paper's 56 %); lengths in mm, forces in N, torques in N m and wear in
1e-15 m^3 per cycle, as the paper prints them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# ------------------------------------------------------------------------------------------------- tables
HOLY_NUMBERS_MM = {
    "a": 38.0,
    "b": 41.5,
    "c": 39.3,
    "d": 40.1,
    "e": 55.8,
    "f": 39.4,
    "g": 36.7,
    "h": 65.7,
    "i": 49.0,
    "j": 50.0,
    "k": 61.9,
    "l": 7.8,
    "m": 15.0,
}
"""Table ``tab:holy``: Jansen's holy numbers [mm]."""

PARAMETERS = {
    "line_density_kg_m": 0.05,
    "speed_rev_s": 1.0,
    "load_N": 20.0,
    "pin_radius_mm": 4.0,
    "wear_coefficient_m3_N_m": 1e-13,
    "angles": 361,
}
"""Table ``tab:param`` (and Section 3: 361 crank angles)."""

NSGA_SETTINGS = {
    "pop": 100,
    "gens": 80,
    "seeds": 3,
    "crossover": "SBX (pymoo default eta, p)",
    "mutation": "polynomial (pymoo default)",
    "initial_population": "mixed: 50 % uniform + 50 % Gaussian (sigma = 8 %)",
    "sigma": 0.08,
    "angles": 361,
    "box": 0.30,
    "floor": 0.85,
    "samples": 2500,
}
"""Table ``tab:nsga`` and Section 5 (box ±30 %, floors 0.85) and Section 6.1 (2500 random samples)."""

OPTIMISED_LENGTHS_MM = {
    "b": 40.5,
    "c": 48.3,
    "d": 38.2,
    "e": 39.7,
    "f": 45.6,
    "g": 29.4,
    "h": 49.5,
    "i": 58.5,
    "j": 57.6,
    "k": 56.4,
}
"""Table ``tab:lengths``: the representative's printed lengths [mm] (0.1 mm resolution)."""

LENGTH_CHANGES = {
    "b": -0.02,
    "c": 0.23,
    "d": -0.05,
    "e": -0.29,
    "f": 0.16,
    "g": -0.20,
    "h": -0.25,
    "i": 0.19,
    "j": 0.15,
    "k": -0.09,
}
"""Table ``tab:lengths``, row "Change (%)"."""

COMPARISON = {
    "flatness": (0.0281, 0.0204, -0.28),
    "ripple": (0.0956, 0.0406, -0.58),
    "step_mm": (43.3, 51.6, 0.19),
    "clearance_mm": (25.7, 21.9, -0.15),
    "duty": (0.202, 0.186, -0.08),
    "wear_total": (None, None, -0.56),
    "wear_peak": (None, None, -0.59),
}
"""Table ``tab:cmp``: (Jansen, optimised, change) per metric; the wear rows give only the change."""

FAMILY = (
    {
        "design": "D1 (gait-leaning)",
        "f1": 0.558,
        "f2": 0.456,
        "wear": -0.54,
        "flatness": -0.29,
        "ripple": -0.60,
        "step": 0.17,
        "clearance": -0.15,
        "max_link_change": 0.29,
    },
    {
        "design": "D2",
        "f1": 0.558,
        "f2": 0.455,
        "wear": -0.55,
        "flatness": -0.29,
        "ripple": -0.60,
        "step": 0.17,
        "clearance": -0.15,
        "max_link_change": 0.29,
    },
    {
        "design": "D3",
        "f1": 0.563,
        "f2": 0.442,
        "wear": -0.56,
        "flatness": -0.29,
        "ripple": -0.59,
        "step": 0.18,
        "clearance": -0.15,
        "max_link_change": 0.29,
    },
    {
        "design": "D4 (wear-leaning)",
        "f1": 0.575,
        "f2": 0.441,
        "wear": -0.56,
        "flatness": -0.28,
        "ripple": -0.58,
        "step": 0.19,
        "clearance": -0.15,
        "max_link_change": 0.29,
    },
)
"""Table ``tab:family``: four front designs, changes against Jansen (fractions); max ΔL is an upper bound."""

PIN_NAMES = (
    "O (crank-ground)",
    "J1 (crank-j)",
    "J1 (j-k)",
    "J2 (j-rocker)",
    "J3 (rocker-f)",
    "G (rocker-ground)",
    "G (c-ground)",
    "J4 (k-c)",
    "J4 (c-foot)",
    "J5 (f-foot)",
)
PER_JOINT_WEAR = {
    "O (crank-ground)": (5.07, 4.06, -0.20),
    "J1 (crank-j)": (5.07, 4.06, -0.20),
    "J1 (j-k)": (1.21, 0.19, -0.85),
    "J2 (j-rocker)": (1.58, 0.93, -0.41),
    "J3 (rocker-f)": (1.15, 0.36, -0.69),
    "G (rocker-ground)": (3.81, 2.12, -0.44),
    "G (c-ground)": (9.90, 1.79, -0.82),
    "J4 (k-c)": (1.84, 0.48, -0.74),
    "J4 (c-foot)": (4.42, 1.19, -0.73),
    "J5 (f-foot)": (1.44, 0.46, -0.68),
}
"""Table ``tab:perjoint``: per-pin wear [1e-15 m^3 per cycle], Jansen, optimised, change."""
PER_JOINT_TOTAL = (35.48, 15.64, -0.56)

# ------------------------------------------------------------------------------------------- known problems
PROBLEMS = {
    "assembly_mode": "The paper's 'Jansen leg' is not the physical Strandbeest assembly but another assembly mode "
    "of the same linkage (the b-d-e rocker triangle folded below the line J1-G); the physical leg has a duty "
    "near 0.62 and a step near 68 mm, and the paper's optimised lengths do not assemble as a physical leg.",
    "ripple_grid": "The paper's ripple comes from a 1-degree grid that includes the end point twice; on the "
    "periodic grid of 361 angles it is about 2 % lower.",
    "cond": "cond(Phi_q^T) < 1e3 depends on units and formulation; for Jansen in SI units it is about 1.1e3.",
    "energy_identity": "The reduced 'energy method' is algebraically the same identity as the multiplier torque "
    "(both are tau omega = qdot^T (M qddot - Q)); their agreement checks bookkeeping and differentiation, not "
    "the physics. The independent check is an external multibody engine (Exudyn, below).",
    "k_assembly": "'k ± 2 % breaks assembly' holds only for +2 %; k - 2 % assembles.",
}
"""The paper's known problems (the project's model specification); a claim naming one is judged 'paper is wrong'."""

# ------------------------------------------------------------------------------------------------- claims
VERDICTS = ("reproduced", "close", "not reproduced", "paper is wrong")
KINDS = ("value", "range", "upper", "equal", "count", "mean")


@dataclass(frozen=True)
class Claim:
    """One number (or finding) the paper states.

    Attributes
    ----------
    id : str, a stable key
    claim : str, what the paper says, in words
    paper : float | list | bool | str, the paper's value (fractions for percentages)
    unit : str, the unit of ``paper`` ("-" for fractions and ratios)
    source : str, where in the paper (macro, table label or section)
    kind : str, how linkwear's value is compared (see :func:`judge`)
    tol, close : float, the bands of "reproduced" and "close", in ``unit`` (see :func:`judge`)
    basis : str, "jansen" (the baseline), "design" (the optimised design) or "study" (a study-wide result)
    problem : str or None, a key of :data:`PROBLEMS`
    always_wrong : bool, the problem is in the claim itself, whatever the number (else only when not reproduced)
    fmt : str, how numbers of this claim are shown (a format spec, e.g. ".1%")
    """

    id: str
    claim: str
    paper: object
    unit: str
    source: str
    kind: str = "value"
    tol: float = 0.0
    close: float = 0.0
    basis: str = "jansen"
    problem: str | None = None
    always_wrong: bool = False
    fmt: str = ".4g"


def _c(
    id,
    claim,
    paper,
    unit,
    source,
    kind="value",
    tol=0.0,
    close=0.0,
    basis="jansen",
    problem=None,
    always_wrong=False,
    fmt=".4g",
) -> Claim:
    return Claim(id, claim, paper, unit, source, kind, tol, close, basis, problem, always_wrong, fmt)


_PCT = {"tol": 0.006, "close": 0.05, "fmt": ".1%"}
"""A percentage printed to whole percent: reproduced within 0.6 points, close within 5 points."""
_PCT_DESIGN = {**_PCT, "basis": "design"}

_JANSEN = [
    _c("dof", "Grübler count of the 7-body, 10-joint leg: one degree of freedom", 1, "-", "Section 2", "equal"),
    _c(
        "jansen_duty",
        "Jansen duty factor (stance = lowest 15 % of the foot's height range)",
        0.202,
        "-",
        "macro \\dutyJ; Table tab:cmp; Section 2 (≈ 20 %)",
        tol=0.0006,
        close=0.01,
    ),
    _c("jansen_step", "Jansen step length", 43.3, "mm", "macro \\stepJ; Table tab:cmp", tol=0.06, close=1.0),
    _c("jansen_clearance", "Jansen ground clearance", 25.7, "mm", "macro \\clearJ; Table tab:cmp", tol=0.06, close=1.0),
    _c(
        "jansen_flatness",
        "Jansen stance flatness",
        0.0281,
        "-",
        "macro \\flatJ; Table tab:cmp",
        tol=0.00015,
        close=0.002,
    ),
    _c(
        "jansen_ripple",
        "Jansen stance velocity ripple",
        0.0956,
        "-",
        "macro \\vripJ; Table tab:cmp",
        tol=0.0003,
        close=0.005,
        problem="ripple_grid",
    ),
    _c(
        "jansen_wear_total",
        "Jansen total wear per cycle (mean-force form)",
        35.48,
        "1e-15 m^3",
        "Table tab:perjoint, total",
        tol=0.006,
        close=0.5,
    ),
    _c(
        "mean_force_gap",
        "the mean-force wear agrees with the exact integral on total wear to within 3-4 %",
        [0.03, 0.04],
        "-",
        "macros \\Rmferrlo, \\Rmferrhi; Section 4",
        "range",
        tol=0.001,
        close=0.02,
        fmt=".1%",
    ),
    _c(
        "crank_share",
        "the crank bearing's share of Jansen's total wear",
        0.14,
        "-",
        "macro \\Rcrankshare; Section 4",
        **_PCT,
    ),
    _c("peak_force_G", "the highest pin force is at G (c-ground), 47.6 N", 47.6, "N", "Section 3", tol=0.06, close=2.0),
    _c("peak_force_pin", "the pin with the highest force", "G (c-ground)", "-", "Section 3", "equal"),
    _c("peak_force_range", "pin forces peak at 17-48 N", [17.0, 48.0], "N", "Section 3", "range", tol=0.5, close=3.0),
    _c("torque_peak", "crank torque peak", 0.24, "N m", "Section 3", tol=0.006, close=0.03),
    _c(
        "torque_integral",
        "the crank torque integrates to about 0 over a cycle (|∮τdθ| / (2π peak))",
        0.0,
        "-",
        "Section 3",
        "upper",
        tol=0.01,
        close=0.05,
        fmt=".1e",
    ),
    _c(
        "cond_max",
        "every crank angle is well-conditioned: cond(Φ_qᵀ) < 1e3 (Jansen and optimised)",
        1e3,
        "-",
        "Section 3",
        "upper",
        problem="cond",
        fmt=".4g",
    ),
    _c("n_ill", "no crank angle is excluded as ill-conditioned (Jansen)", 0, "-", "Section 3", "count"),
    _c(
        "energy_torque",
        "the multiplier and the 'independent' energy-method torques agree to within 0.01 %",
        1e-4,
        "-",
        "macro \\Rverifytorque; Section 6.1",
        "upper",
        problem="energy_identity",
        always_wrong=True,
        fmt=".1e",
    ),
    _c(
        "power_balance",
        "the instantaneous power balance closes to within 3 %",
        0.03,
        "-",
        "macro \\Rverifypower; Section 6.1",
        "upper",
        fmt=".1e",
    ),
    _c(
        "assembly_mode",
        "the analysed leg is Jansen's Strandbeest leg: its duty is 0.202 (the physical leg's duty "
        "under the same definitions)",
        0.202,
        "-",
        "Sections 2 and 6; Table tab:cmp",
        tol=0.0006,
        close=0.01,
        problem="assembly_mode",
        always_wrong=True,
    ),
    _c(
        "paper_design_physical",
        "the paper's optimised lengths are a Jansen-type leg (they assemble as the physical leg)",
        True,
        "-",
        "Section 6 ('a sensible Jansen-type mechanism')",
        "equal",
        problem="assembly_mode",
        always_wrong=True,
    ),
]

_PINS = [
    _c(
        f"pin_wear_jansen_{n}",
        f"Jansen wear at pin {name}",
        PER_JOINT_WEAR[name][0],
        "1e-15 m^3",
        "Table tab:perjoint",
        tol=0.006,
        close=0.2,
    )
    for n, name in enumerate(PIN_NAMES)
] + [
    _c(
        f"pin_wear_optimised_{n}",
        f"optimised wear at pin {name}",
        PER_JOINT_WEAR[name][1],
        "1e-15 m^3",
        "Table tab:perjoint",
        tol=0.006,
        close=0.2,
        basis="design",
    )
    for n, name in enumerate(PIN_NAMES)
]

_DESIGN = [
    _c(
        "opt_flatness",
        "optimised stance flatness",
        0.0204,
        "-",
        "macro \\flatO; Table tab:cmp",
        tol=0.00015,
        close=0.002,
        basis="design",
    ),
    _c(
        "opt_ripple",
        "optimised stance velocity ripple",
        0.0406,
        "-",
        "macro \\vripO; Table tab:cmp",
        tol=0.0003,
        close=0.004,
        basis="design",
    ),
    _c(
        "opt_step",
        "optimised step length",
        51.6,
        "mm",
        "macro \\stepO; Table tab:cmp",
        tol=0.06,
        close=2.0,
        basis="design",
    ),
    _c(
        "opt_clearance",
        "optimised ground clearance",
        21.9,
        "mm",
        "macro \\clearO; Table tab:cmp",
        tol=0.06,
        close=1.5,
        basis="design",
    ),
    _c(
        "opt_duty",
        "optimised duty factor",
        0.186,
        "-",
        "macro \\dutyO; Table tab:cmp",
        tol=0.0006,
        close=0.01,
        basis="design",
    ),
    _c(
        "opt_wear_total",
        "optimised total wear per cycle (mean-force form)",
        15.64,
        "1e-15 m^3",
        "Table tab:perjoint, total",
        tol=0.006,
        close=1.0,
        basis="design",
    ),
    _c(
        "r_wear",
        "total-wear reduction of the representative",
        0.56,
        "-",
        "macro \\Rwear; abstract, Table tab:cmp",
        **_PCT_DESIGN,
    ),
    _c("r_peak", "peak (largest pin) wear reduction", 0.59, "-", "macro \\Rpeak; Table tab:cmp", **_PCT_DESIGN),
    _c("r_flat", "stance flatness improvement", 0.28, "-", "macro \\Rflat; abstract, Table tab:cmp", **_PCT_DESIGN),
    _c(
        "r_vrip",
        "stance velocity-ripple improvement",
        0.58,
        "-",
        "macro \\Rvrip; abstract, Table tab:cmp",
        **_PCT_DESIGN,
    ),
    _c("r_step", "step-length increase", 0.19, "-", "macro \\Rstep; Table tab:cmp", **_PCT_DESIGN),
    _c("r_clear", "ground-clearance reduction", 0.15, "-", "macro \\Rclear; Table tab:cmp", **_PCT_DESIGN),
    _c("r_duty", "duty-factor reduction", 0.08, "-", "macro \\Rduty; Table tab:cmp", **_PCT_DESIGN),
    _c(
        "r_link",
        "largest link-length change of the representative (≤ 29 %)",
        0.29,
        "-",
        "macro \\Rlink; abstract, Table tab:lengths",
        "upper",
        tol=0.006,
        close=0.05,
        basis="design",
        fmt=".1%",
    ),
    _c(
        "r_wear_exact",
        "total-wear reduction with the exact integral ∮F ds",
        0.56,
        "-",
        "macro \\Rwearint; Section 4",
        **_PCT_DESIGN,
    ),
    _c(
        "life_gain",
        "projected joint-life gain 1 / (1 - wear reduction)",
        2.3,
        "-",
        "macro \\Rlife; Section 6",
        tol=0.06,
        close=0.3,
        basis="design",
        fmt=".2f",
    ),
    _c(
        "pin_change_range",
        "wear falls at every pin, by 20 % to 85 %",
        [-0.85, -0.20],
        "-",
        "Section 6; Appendix, Table tab:perjoint",
        "range",
        tol=0.006,
        close=0.1,
        basis="design",
        fmt=".1%",
    ),
    _c("pins_all_lower", "wear decreases at every one of the ten pins", True, "-", "Appendix", "equal", basis="design"),
    _c(
        "pin_change_G",
        "the most-worn Jansen pin, G (c-ground), falls by 82 %",
        -0.82,
        "-",
        "Appendix",
        tol=0.006,
        close=0.05,
        basis="design",
        fmt=".1%",
    ),
    _c(
        "opt_peak_pin",
        "the optimised design's most-worn pin is the crank bearing O",
        "O (crank-ground)",
        "-",
        "Appendix",
        "equal",
        basis="design",
    ),
    _c(
        "r_envelope",
        "wear reduction over the 0.5-4 rev/s x 5-100 N envelope",
        [0.48, 0.56],
        "-",
        "macros \\Rbandlo, \\Rbandhi; abstract, Section 6",
        "range",
        tol=0.006,
        close=0.05,
        basis="design",
        fmt=".1%",
    ),
    _c(
        "envelope_dip",
        "the reduction dips only at high speed and low load (its minimum is at the highest speed and lowest load)",
        True,
        "-",
        "Section 6",
        "equal",
        basis="design",
    ),
    _c(
        "tol_feasible_1",
        "σ = 1 %: share of toleranced builds within the gait/clearance spec",
        0.49,
        "-",
        "macro \\Rtolfeas; Section 6",
        **_PCT_DESIGN,
    ),
    _c(
        "tol_mean_1",
        "σ = 1 %: mean wear reduction of the feasible builds",
        0.43,
        "-",
        "macro \\Rtolmean; Section 6",
        **_PCT_DESIGN,
    ),
    _c(
        "tol_p5_1",
        "σ = 1 %: 5th percentile of the feasible builds' wear reduction",
        0.24,
        "-",
        "macro \\Rtolpfive; Section 6",
        **_PCT_DESIGN,
    ),
    _c(
        "tol_mean_2",
        "σ = 2 %: mean wear reduction of the feasible builds",
        0.32,
        "-",
        "macro \\Rtoltwo; Section 6",
        **_PCT_DESIGN,
    ),
]

_STUDY = [
    _c(
        "front_size",
        "the merged front (3 seeds) holds seven non-dominated designs",
        7,
        "designs",
        "Section 6",
        "count",
        tol=0,
        close=3,
        basis="study",
    ),
    _c(
        "front_f1",
        "f1 (gait error, Jansen = 1) over the front",
        [0.56, 0.57],
        "-",
        "macros \\Rfonelo, \\Rfonehi; Section 6",
        "range",
        tol=0.006,
        close=0.05,
        basis="study",
        fmt=".3f",
    ),
    _c(
        "front_f2",
        "f2 (total wear, Jansen = 1) over the front",
        [0.44, 0.46],
        "-",
        "macros \\Rftwolo, \\Rftwohi; Section 6",
        "range",
        tol=0.006,
        close=0.05,
        basis="study",
        fmt=".3f",
    ),
    _c(
        "front_wear",
        "total-wear reduction along the front",
        [0.54, 0.56],
        "-",
        "macros \\Rfrontwearlo, \\Rwear; Section 6, Table tab:family",
        "range",
        tol=0.006,
        close=0.05,
        basis="study",
        fmt=".1%",
    ),
    _c(
        "front_ripple",
        "velocity-ripple reduction along the front",
        [0.58, 0.60],
        "-",
        "Section 6, Table tab:family",
        "range",
        tol=0.006,
        close=0.05,
        basis="study",
        fmt=".1%",
    ),
    _c(
        "front_max_link",
        "every front design changes each link by at most 29 %",
        0.29,
        "-",
        "Section 6",
        "upper",
        tol=0.006,
        close=0.05,
        basis="study",
        fmt=".1%",
    ),
    _c(
        "dominated", "Jansen is dominated by the entire front", True, "-", "abstract, Section 6", "equal", basis="study"
    ),
    _c(
        "weight_independent",
        "every front design improves flatness, ripple and wear at once (dominance for any weight)",
        True,
        "-",
        "Section 6",
        "equal",
        basis="study",
    ),
    _c(
        "weights_dominated",
        "with f1 weights 0.3, 0.5 and 0.7, Jansen stays dominated by every front design",
        True,
        "-",
        "Section 6",
        "equal",
        basis="study",
    ),
    _c(
        "floor_90",
        "clearance floor 0.90 x Jansen: total wear still falls by 54 %",
        0.54,
        "-",
        "macro \\Rfloornine; Section 6",
        tol=0.006,
        close=0.05,
        basis="study",
        fmt=".1%",
    ),
    _c(
        "floor_95",
        "clearance floor 0.95 x Jansen: total wear still falls by 49 %",
        0.49,
        "-",
        "macro \\Rfloorninefive; Section 6",
        tol=0.006,
        close=0.05,
        basis="study",
        fmt=".1%",
    ),
    _c(
        "floors_dominated",
        "Jansen stays Pareto-dominated under every clearance floor",
        True,
        "-",
        "Section 6",
        "equal",
        basis="study",
    ),
    _c(
        "hv_seeds",
        "final-generation hypervolume of the three seeds (compared by their mean)",
        [0.357, 0.279, 0.275],
        "-",
        "macros \\HVa, \\HVb, \\HVc; Section 6.1",
        "mean",
        tol=0.006,
        close=0.05,
        basis="study",
        fmt=".3f",
    ),
    _c(
        "hv_std",
        "standard deviation of the seeds' final hypervolumes",
        0.038,
        "-",
        "macro \\HVstd; Section 6.1",
        tol=0.006,
        close=0.03,
        basis="study",
        fmt=".3f",
    ),
    _c(
        "random_samples",
        "random-search samples",
        2500,
        "samples",
        "macro \\Nrandsamp; Section 6.1",
        "count",
        basis="study",
    ),
    _c(
        "random_feasible",
        "feasible random-search samples",
        243,
        "samples",
        "macro \\Nrandfeas; Section 6.1",
        "count",
        tol=12,
        close=75,
        basis="study",
    ),
    _c(
        "random_hv_gap",
        "the random search's hypervolume is 18 % below the optimiser's (a seed's mean)",
        0.18,
        "-",
        "macro \\Rhvgain; Section 6.1",
        **{**_PCT, "basis": "study"},
    ),
    _c(
        "random_dominates",
        "no random sample dominates the representative",
        False,
        "-",
        "Section 6.1",
        "equal",
        basis="study",
    ),
    _c(
        "elasticity_reducing",
        "lengthening c and e most reduces wear (elasticity at Jansen)",
        ["c", "e"],
        "-",
        "Section 6",
        "equal",
        basis="study",
    ),
    _c(
        "elasticity_increasing",
        "lengthening h and b most increases wear",
        ["b", "h"],
        "-",
        "Section 6",
        "equal",
        basis="study",
    ),
    _c(
        "k_assembly",
        "k ± 2 % already breaks assembly",
        "±2 %",
        "-",
        "Section 6",
        "equal",
        basis="study",
        problem="k_assembly",
    ),
    _c(
        "sobol_top",
        "two link lengths, c and k, dominate the total-wear variance (±10 % box)",
        ["c", "k"],
        "-",
        "Section 6",
        "equal",
        basis="study",
    ),
    _c(
        "sobol_c_st",
        "Sobol total effect of c",
        0.85,
        "-",
        "macro \\RsobolcST; Section 6",
        tol=0.05,
        close=0.15,
        basis="study",
        fmt=".2f",
    ),
    _c(
        "sobol_c_s1",
        "Sobol first-order index of c",
        0.15,
        "-",
        "macro \\RsobolcSone; Section 6",
        tol=0.05,
        close=0.15,
        basis="study",
        fmt=".2f",
    ),
    _c(
        "sobol_k_st",
        "Sobol total effect of k",
        0.76,
        "-",
        "macro \\RsobolkST; Section 6",
        tol=0.05,
        close=0.15,
        basis="study",
        fmt=".2f",
    ),
    _c(
        "sobol_k_s1",
        "Sobol first-order index of k",
        0.39,
        "-",
        "macro \\RsobolkSone; Section 6",
        tol=0.05,
        close=0.15,
        basis="study",
        fmt=".2f",
    ),
]

CLAIMS = tuple(_JANSEN + _PINS + _DESIGN + _STUDY)
"""Every claim, in the order the report lists them."""


def claim(id: str) -> Claim:
    """The claim with key ``id``."""
    for c in CLAIMS:
        if c.id == id:
            return c
    raise KeyError(id)


# ------------------------------------------------------------------------------------------------ verdicts
def difference(c: Claim, value):
    """linkwear - paper for numbers (per end for a range against a range), or None where it has no meaning."""
    if value is None or c.kind == "equal":
        return None
    if c.kind == "mean":
        return float(_mean(value) - _mean(c.paper))
    if c.kind == "range":
        lo, hi = c.paper
        if isinstance(value, (list, tuple)):
            return [float(value[0] - lo), float(value[1] - hi)]
        return float(min(0.0, value - lo) + max(0.0, value - hi))  # distance outside the range, signed
    return float(value - c.paper)


def _mean(values) -> float:
    return float(sum(values) / len(values))


def _gap(c: Claim, value) -> float:
    """The size of the disagreement, in the claim's unit (0 when the paper's statement holds exactly)."""
    diff = difference(c, value)
    if c.kind == "upper":
        return max(0.0, diff)
    if isinstance(diff, list):
        return max(abs(d) for d in diff)
    return abs(diff)


def _plain(value):
    """A collection of names as a sorted list (compared as a set); anything else as it is."""
    if isinstance(value, (list, tuple, set)) and all(isinstance(v, str) for v in value):
        return sorted(value)
    return value


def verdict(c: Claim, value) -> str:
    """ "reproduced", "close", "not reproduced" or "paper is wrong" for linkwear's ``value`` of claim ``c``.

    Notes
    -----
    ``value``: within ``tol`` of the paper's number reproduces, within ``close`` is close. ``range``: the gap is the
    distance outside the paper's range (or the worse end, for a range against a range). ``upper``: the paper's
    number is an upper bound. ``count``: as ``value``, on integers. ``mean``: the means of two lists. ``equal``:
    booleans, strings and sets of names must be equal. A claim with a known problem is "paper is wrong" when it is
    not reproduced, or always when the problem is in the claim itself (``always_wrong``).
    """
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        result = "not reproduced"
    elif c.kind == "equal":
        result = "reproduced" if _plain(value) == _plain(c.paper) else "not reproduced"
    else:
        gap = _gap(c, value)
        result = "reproduced" if gap <= c.tol + 1e-12 else "close" if gap <= c.close + 1e-12 else "not reproduced"
    if c.problem is not None and (c.always_wrong or result != "reproduced"):
        return "paper is wrong"
    return result


def judge(c: Claim, value) -> dict:
    """The summary entry of one claim: ``claim``, ``paper``, ``linkwear``, ``difference``, ``verdict`` and more."""
    entry = {
        "id": c.id,
        "claim": c.claim,
        "paper": list(c.paper) if isinstance(c.paper, tuple) else c.paper,
        "linkwear": value,
        "difference": difference(c, value),
        "verdict": verdict(c, value),
        "unit": c.unit,
        "source": c.source,
        "basis": c.basis,
        "tolerance": {"kind": c.kind, "reproduced": c.tol, "close": c.close},
        "format": c.fmt,
    }
    if c.problem is not None:
        entry["problem"] = PROBLEMS[c.problem]
    return entry
