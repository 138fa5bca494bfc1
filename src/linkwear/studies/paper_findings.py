"""linkwear's value of every claim of the paper, from the recipe's stage results, and the findings in words.

:func:`claim_entries` turns the stage results that :mod:`linkwear.studies.paper` loads (``{mode: {"evaluate": ...,
"optimize": ..., ...}}``, all JSON) into one judged entry per claim of :data:`paper_claims.CLAIMS`: the value in
the paper's mode (from linkwear's own optimisation for the optimised design), the paper's printed lengths evaluated
by linkwear, and the same quantity for the physical Strandbeest leg. :func:`findings` says what the study shows
about the two assembly modes and the physical leg; :func:`paper_errors` and :func:`paper_mode_statements` put the
judged claims in plain words for the report. Every number in these sentences comes from the results.
"""

from __future__ import annotations

import math

from ..quantities import QuantityError, pin_value, pin_values, record_value
from . import paper_claims as pc

SIGMA_1, SIGMA_2 = 1.0, 2.0
"""The tolerance levels the paper quotes [% of each length]."""


V = record_value
"""A per-design quantity of an evaluate record, by its name in :mod:`linkwear.quantities` (an unknown name or a
record without it raises :class:`linkwear.quantities.QuantityError`)."""


# ----------------------------------------------------------------------------------------------- views
class _Mode:
    """One mode's stage results, with the records of each design."""

    def __init__(self, results: dict, mode: str):
        self.all, self.mode, self.r = results, mode, results[mode]

    @property
    def jansen(self) -> dict:
        return self.r["evaluate"]["jansen"]

    @property
    def optimize(self) -> dict:
        return self.r["optimize"]

    def design(self, key: str) -> dict | None:
        """The evaluation record of a design (None when there is none or it does not assemble)."""
        rec = self.r["representative"]["record"] if key == "representative" else self.r["evaluate"][key]
        return rec if rec is not None and record_value(rec, "assembles") else None

    def designs(self) -> list:
        """Every record that assembles: Jansen, the representative, the paper's lengths."""
        return [d for d in (self.jansen, self.design("representative"), self.design("paper_design")) if d]


_pins = pin_values  # a per-pin quantity of an evaluate record, by its name in linkwear.quantities
_pin = pin_value


def _argmax_pin(rec: dict, name: str) -> str:
    values = _pins(rec, name)
    return rec["pins"][values.index(max(values))]["name"]


def _ratio(d: dict, j: dict, name: str) -> float:
    return record_value(d, name) / record_value(j, name)


def _level(m: _Mode, key: str, sigma: float) -> dict | None:
    design = m.r["tolerance"]["designs"].get(key)
    if design is None:
        return None
    return next((lv for lv in design["levels"] if abs(lv["sigma_pct"] - sigma) < 1e-9), None)


def _floor(m: _Mode, floor: float):
    return next((f for f in m.optimize["floors"] if abs(f["floor"] - floor) < 1e-9), None)


def _k_flag(m: _Mode) -> str | None:
    e = m.r["elasticity"]
    if "k" not in e["names"]:
        return None
    i = e["names"].index("k")
    step = f"{100 * e['step']:g} %"
    plus, minus = not e["assembles_plus"][i], not e["assembles_minus"][i]
    return f"±{step}" if plus and minus else f"+{step}" if plus else f"-{step}" if minus else "neither"


def _sobol(m: _Mode, name: str, index: str, policy: str = "shrink"):
    return next(i[index] for i in m.r["sobol"][policy]["indices"] if i["name"] == name)


def _sobol_top(m: _Mode, n: int = 2) -> list:
    indices = sorted(m.r["sobol"]["shrink"]["indices"], key=lambda i: -i["ST"])
    return [i["name"] for i in indices[:n]]


# ------------------------------------------------------------------------------------------ extractors
def _jansen_extractors() -> dict:
    J = lambda m: m.jansen  # noqa: E731
    gait = {
        "jansen_duty": "duty",
        "jansen_step": "step",
        "jansen_clearance": "clearance",
        "jansen_flatness": "flatness",
        "jansen_ripple": "ripple",
    }
    out = {cid: (lambda m, k, g=g: V(J(m), g)) for cid, g in gait.items()}
    out.update(
        {
            "dof": lambda m, k: m.r["evaluate"]["dof"],
            "jansen_wear_total": lambda m, k: 1e15 * V(J(m), "wear_total_mean"),
            "mean_force_gap": lambda m, k: V(J(m), "wear_total_exact") / V(J(m), "wear_total_mean") - 1.0,
            "crank_share": lambda m, k: V(J(m), "crank_share"),
            "peak_force_G": lambda m, k: _pin(J(m), "G (c-ground)", "peak_force"),
            "peak_force_pin": lambda m, k: _argmax_pin(J(m), "peak_force"),
            "peak_force_range": lambda m, k: [min(_pins(J(m), "peak_force")), max(_pins(J(m), "peak_force"))],
            "torque_peak": lambda m, k: V(J(m), "crank_torque_peak"),
            "torque_integral": lambda m, k: (
                abs(V(J(m), "crank_torque_integral")) / (2 * math.pi * V(J(m), "crank_torque_peak"))
            ),
            "cond_max": lambda m, k: max(V(d, "cond_max") for d in m.designs()),
            "n_ill": lambda m, k: max(V(d, "n_ill") for d in m.designs()),
            "energy_torque": lambda m, k: max(V(d, "energy_check") for d in m.designs()),
            "power_balance": lambda m, k: max(V(d, "power_residual") for d in m.designs()),
            "assembly_mode": lambda m, k: (
                V(m.all["strandbeest"]["evaluate"]["jansen"], "duty") if m.mode == "paper" else None
            ),
            "paper_design_physical": lambda m, k: (
                V(m.all["strandbeest"]["evaluate"]["paper_design"], "assembles") if m.mode == "paper" else None
            ),
        }
    )
    for n in range(len(pc.PIN_NAMES)):
        out[f"pin_wear_jansen_{n}"] = lambda m, k, n=n: 1e15 * _pins(J(m), "wear_mean")[n]
    return out


def _design_extractors() -> dict:
    def on(f):
        def wrapped(m, k):
            d = m.design(k)
            return None if d is None else f(d, m.jansen, m, k)

        return wrapped

    gait = {
        "opt_flatness": "flatness",
        "opt_ripple": "ripple",
        "opt_step": "step",
        "opt_clearance": "clearance",
        "opt_duty": "duty",
    }
    out = {cid: on(lambda d, j, m, k, g=g: V(d, g)) for cid, g in gait.items()}
    out.update(
        {
            "opt_wear_total": on(lambda d, j, m, k: 1e15 * V(d, "wear_total_mean")),
            "r_wear": on(lambda d, j, m, k: 1.0 - V(d, "wear_total_mean") / V(j, "wear_total_mean")),
            "r_peak": on(lambda d, j, m, k: 1.0 - max(_pins(d, "wear_mean")) / max(_pins(j, "wear_mean"))),
            "r_flat": on(lambda d, j, m, k: 1.0 - _ratio(d, j, "flatness")),
            "r_vrip": on(lambda d, j, m, k: 1.0 - _ratio(d, j, "ripple")),
            "r_step": on(lambda d, j, m, k: _ratio(d, j, "step") - 1.0),
            "r_clear": on(lambda d, j, m, k: 1.0 - _ratio(d, j, "clearance")),
            "r_duty": on(lambda d, j, m, k: 1.0 - _ratio(d, j, "duty")),
            "r_link": on(lambda d, j, m, k: max(abs(V(d, "lengths")[n] / v - 1.0) for n, v in V(j, "lengths").items())),
            "r_wear_exact": on(lambda d, j, m, k: 1.0 - V(d, "wear_total_exact") / V(j, "wear_total_exact")),
            "life_gain": on(lambda d, j, m, k: V(j, "wear_total_mean") / V(d, "wear_total_mean")),
            "pin_change_range": on(lambda d, j, m, k: [min(_pin_changes(d, j)), max(_pin_changes(d, j))]),
            "pins_all_lower": on(lambda d, j, m, k: all(c < 0 for c in _pin_changes(d, j))),
            "pin_change_G": on(
                lambda d, j, m, k: _pin(d, "G (c-ground)", "wear_mean") / _pin(j, "G (c-ground)", "wear_mean") - 1.0
            ),
            "opt_peak_pin": on(lambda d, j, m, k: _argmax_pin(d, "wear_mean")),
            "r_envelope": on(lambda d, j, m, k: _envelope(m, k, "band")),
            "envelope_dip": on(lambda d, j, m, k: _envelope(m, k, "min_at_fastest_lightest")),
            "tol_feasible_1": on(lambda d, j, m, k: _tol(m, k, SIGMA_1, "feasible_fraction")),
            "tol_mean_1": on(lambda d, j, m, k: _tol(m, k, SIGMA_1, "mean_reduction")),
            "tol_p5_1": on(lambda d, j, m, k: _tol(m, k, SIGMA_1, "p5_reduction")),
            "tol_mean_2": on(lambda d, j, m, k: _tol(m, k, SIGMA_2, "mean_reduction")),
        }
    )
    for n in range(len(pc.PIN_NAMES)):
        out[f"pin_wear_optimised_{n}"] = on(lambda d, j, m, k, n=n: 1e15 * _pins(d, "wear_mean")[n])
    return out


def _pin_changes(d: dict, j: dict) -> list:
    return [a / b - 1.0 for a, b in zip(_pins(d, "wear_mean"), _pins(j, "wear_mean"), strict=True)]


def _envelope(m: _Mode, key: str, field: str):
    design = m.r["envelope"]["designs"].get(key)
    return None if design is None else design[field]


def _tol(m: _Mode, key: str, sigma: float, field: str):
    level = _level(m, key, sigma)
    return None if level is None else level[field]


def _study_extractors() -> dict:
    O = lambda m: m.optimize  # noqa: E731, E741
    rows = lambda m: O(m)["front_rows"]  # noqa: E731
    return {
        "front_size": lambda m, k: O(m)["front"]["n_designs"],
        "front_f1": lambda m, k: O(m)["front"]["f1_range"],
        "front_f2": lambda m, k: O(m)["front"]["f2_range"],
        "front_wear": lambda m, k: O(m)["front"]["wear_reduction_range"],
        "front_ripple": lambda m, k: (
            [min(-r["ripple"] for r in rows(m)), max(-r["ripple"] for r in rows(m))] if rows(m) else None
        ),
        "front_max_link": lambda m, k: O(m)["front"]["max_link_change"],
        "dominated": lambda m, k: O(m)["baseline_dominated"],
        "weight_independent": lambda m, k: O(m)["weight_independent"],
        "weights_dominated": lambda m, k: all(w["baseline_dominated"] for w in O(m)["weights"]),
        "floor_90": lambda m, k: (_floor(m, 0.90) or {}).get("wear_reduction"),
        "floor_95": lambda m, k: (_floor(m, 0.95) or {}).get("wear_reduction"),
        "floors_dominated": lambda m, k: all(f["baseline_dominated"] for f in O(m)["floors"]),
        "hv_seeds": lambda m, k: O(m)["hypervolume_final"],
        "hv_std": lambda m, k: O(m)["hypervolume_final_std"],
        "random_samples": lambda m, k: O(m)["random"]["samples"],
        "random_feasible": lambda m, k: O(m)["random"]["feasible"],
        "random_hv_gap": lambda m, k: O(m)["random"]["hypervolume_below_seed_mean"],
        "random_dominates": lambda m, k: (
            O(m)["random"]["dominates_representative"] if O(m)["representative"] is not None else None
        ),
        "elasticity_reducing": lambda m, k: m.r["elasticity"]["ranking"][:2],
        "elasticity_increasing": lambda m, k: m.r["elasticity"]["ranking"][-2:],
        "k_assembly": lambda m, k: _k_flag(m),
        "sobol_top": lambda m, k: _sobol_top(m),
        "sobol_c_st": lambda m, k: _sobol(m, "c", "ST"),
        "sobol_c_s1": lambda m, k: _sobol(m, "c", "S1"),
        "sobol_k_st": lambda m, k: _sobol(m, "k", "ST"),
        "sobol_k_s1": lambda m, k: _sobol(m, "k", "S1"),
    }


EXTRACTORS = {**_jansen_extractors(), **_design_extractors(), **_study_extractors()}
"""Claim id -> f(mode view, design key) -> linkwear's value (None where it cannot be had)."""


# ------------------------------------------------------------------------------------------------ notes
def _note(c: pc.Claim, m: _Mode) -> str | None:
    r = m.r
    if c.id == "peak_force_G":
        fine = r["evaluate"]["fine"]
        return (
            f"On {fine['angles']} angles the peak is {fine['peak_force_N']['G (c-ground)']:.2f} N: the peaks sit "
            "at the first stance sample, where the load steps on, so they depend on the grid."
        )
    if c.id == "energy_torque":
        v = r["verify"]["designs"]
        if r["verify"].get("exudyn_missing"):
            return f"The independent Exudyn check did not run: {r['verify']['exudyn_missing']}"
        worst = max(d["torque_max_rel_diff"] for d in v.values())
        pins = max(d["pin_force_max_rel_diff"] for d in v.values())
        return (
            f"The independent check: an Exudyn forward simulation agrees with the multiplier torque to {worst:.1e} "
            f"of the peak and with every pin force to {pins:.1e} (worst over {len(v)} designs)."
        )
    if c.id.startswith("sobol"):
        s, i = r["sobol"]["shrink"]["policy"], r["sobol"]["indicator"]
        ind = ", ".join(
            f"{x['name']} S_T {x['ST']:.2f} (S1 {x['S1']:.2f})"
            for x in sorted(i["indices"], key=lambda x: -x["ST"])[:2]
        )
        return (
            f"linkwear analyses the wear over ±{100 * s['box_used']:.3g} % (shrink policy), the largest box about "
            f"Jansen where every sample assembles: in the paper's ±{100 * s['box_requested']:g} % box "
            f"{s['n_failed']} of {s['n_samples']} samples do not assemble. Over ±{100 * s['box_requested']:g} % "
            f"the assembly indicator gives {ind}."
        )
    if c.id.startswith("hv"):
        return (
            "Hypervolume in the Jansen-normalised (f1, f2) plane with reference point "
            f"{tuple(m.optimize['reference_point'])}; the paper does not state its reference point."
        )
    if c.id == "random_samples":
        return "A setting of the study (the paper's), not a result."
    if c.basis == "design":
        rep = m.optimize["representative"]
        if rep is None:
            return "linkwear's optimisation found no front design with f1 <= 1 (no representative)."
        return f"linkwear's own representative {rep['design']} (seed {rep['seed']}), not the paper's printed lengths."
    return None


# ---------------------------------------------------------------------------------------------- entries
def _value(c: pc.Claim, m: _Mode, key: str = "representative"):
    """linkwear's value of claim ``c``, or None where the results cannot give one (no such design, no data).

    A quantity look-up that fails (:class:`linkwear.quantities.QuantityError`: a name not in the table, or a record
    without it) is raised, never turned into None: a renamed quantity must not flip a claim's verdict.
    """
    try:
        return _clean(EXTRACTORS[c.id](m, key))
    except QuantityError:
        raise
    except (KeyError, TypeError, ValueError, ZeroDivisionError, StopIteration):
        return None


def _clean(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def claim_entries(results: dict) -> list:
    """One judged entry per claim (see :func:`paper_claims.judge`), with the paper's lengths and the physical leg.

    Each entry has ``claim``, ``paper``, ``linkwear`` (paper mode; linkwear's own optimum for a design claim),
    ``difference``, ``verdict``, ``note``; for a design claim in paper mode ``paper_design`` {``linkwear``,
    ``difference``, ``verdict``} (the paper's printed lengths evaluated by linkwear); and ``strandbeest``
    {``linkwear``, ``difference``} (the same quantity for the physical leg; the paper makes no claim about it).
    """
    paper, beest = _Mode(results, "paper"), _Mode(results, "strandbeest")
    out = []
    for c in pc.CLAIMS:
        entry = pc.judge(c, _value(c, paper))
        entry["note"] = _note(c, paper)
        if c.basis == "design":
            value = _value(c, paper, "paper_design")
            entry["paper_design"] = {
                "linkwear": value,
                "difference": pc.difference(c, value),
                "verdict": pc.verdict(c, value),
            }
        value = _value(c, beest)
        entry["strandbeest"] = {"linkwear": value, "difference": pc.difference(c, value)}
        out.append(entry)
    return out


# --------------------------------------------------------------------------------------------- findings
def _metrics(rec: dict) -> dict:
    return {
        "duty": V(rec, "duty"),
        "step_mm": V(rec, "step"),
        "clearance_mm": V(rec, "clearance"),
        "flatness": V(rec, "flatness"),
        "ripple": V(rec, "ripple"),
        "wear_total_1e15_m3": 1e15 * V(rec, "wear_total_mean"),
        "crank_share": V(rec, "crank_share"),
        "crank_torque_peak_Nm": V(rec, "crank_torque_peak"),
        "peak_force_N": max(_pins(rec, "peak_force")),
        "peak_force_pin": _argmax_pin(rec, "peak_force"),
    }


def assembly_modes(results: dict) -> dict:
    """Both legs from the same holy numbers, and whether the paper's lengths assemble in each mode."""
    out = {}
    for mode, r in results.items():
        ev = r["evaluate"]
        paper_design = ev["paper_design"]
        out[mode] = {
            "foot_theta0_mm": ev["foot_theta0_mm"],
            "jansen": _metrics(ev["jansen"]),
            "paper_design_assembles": V(paper_design, "assembles"),
            "paper_design_failure": paper_design.get("failure_message"),
            "paper_design": _metrics(paper_design) if V(paper_design, "assembles") else None,
        }
    return out


def _representative(m: _Mode) -> dict | None:
    rep = m.optimize["representative"]
    if rep is None:
        return None
    keep = ("design", "seed", "lengths_mm", "f1", "f2", "wear_reduction", "max_link_change", "changes")
    return {k: rep[k] for k in keep}


def _mode_summary(m: _Mode) -> dict:
    o = m.optimize
    env = {k: v["band"] for k, v in m.r["envelope"]["designs"].items()}
    tol = {k: v["levels"] for k, v in m.r["tolerance"]["designs"].items()}
    checks = {
        k: {
            "exudyn_torque": v["torque_max_rel_diff"],
            "exudyn_pin_force": v["pin_force_max_rel_diff"],
            "energy_method": v["energy_torque_max_rel_diff"],
            "steps_per_cycle": v["steps_per_cycle"],
        }
        for k, v in m.r["verify"]["designs"].items()
    }
    return {
        "jansen": _metrics(m.jansen),
        "front_size": o["front"]["n_designs"],
        "jansen_dominated": o["baseline_dominated"],
        "n_dominating": o.get("n_dominating_baseline"),
        "weight_independent": o["weight_independent"],
        "representative": _representative(m),
        "floors": [
            {"floor": f["floor"], "wear_reduction": f["wear_reduction"], "baseline_dominated": f["baseline_dominated"]}
            for f in o["floors"]
        ],
        "envelope_band": env,
        "tolerance_levels": tol,
        "elasticity_ranking": m.r["elasticity"]["ranking"],
        "k_flag": _k_flag(m),
        "sobol_top": _sobol_top(m),
        "checks": checks,
    }


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f} %"


def _physical_statements(results: dict) -> list:
    paper, beest = _Mode(results, "paper"), _Mode(results, "strandbeest")
    j, jp = _metrics(beest.jansen), _metrics(paper.jansen)
    pd = results["strandbeest"]["evaluate"]["paper_design"]
    out = [
        f"As the physical leg, Jansen's holy numbers give a duty of {j['duty']:.3f} and a step of "
        f"{j['step_mm']:.1f} mm (the paper's mode: {jp['duty']:.3f} and {jp['step_mm']:.1f} mm), with a flatness "
        f"of {j['flatness']:.4f} and a ripple of {j['ripple']:.3f}.",
        f"Its total pin wear is {j['wear_total_1e15_m3']:.1f}e-15 m³ per cycle, "
        f"{j['wear_total_1e15_m3'] / jp['wear_total_1e15_m3']:.1f} times the paper mode's; the crank bearing carries "
        f"{_pct(j['crank_share'])} of it (the paper, for its mode: {_pct(pc.claim('crank_share').paper)}), and the "
        f"highest pin force is {j['peak_force_N']:.1f} N "
        f"at {j['peak_force_pin']}.",
        "The paper's optimised lengths cannot be built as a physical leg: they do not assemble in its mode"
        + (f" (step {pd['failure']['step']!r} cannot close)." if pd.get("failure") else ".")
        if not V(pd, "assembles")
        else "The paper's optimised lengths assemble as a physical leg.",
    ]
    return out + _physical_study_statements(beest)


def failure_detail(message: str) -> str:
    """The part of an assembly failure message after its head ("The design does not assemble as ...: ")."""
    return message.split(": ", 1)[1].rstrip(".") if ": " in message else message.rstrip(".")


def _dominating(s: dict) -> str:
    n, total = s["n_dominating"], s["front_size"]
    if n == total:
        return "every one of which dominates Jansen"
    return "none of which dominates Jansen" if n == 0 else f"{n} of which dominate Jansen"


def _physical_study_statements(m: _Mode) -> list:
    s = _mode_summary(m)
    rep = s["representative"]
    if rep is None:
        return [
            f"Re-optimised with the paper's objectives and constraints, the physical leg's merged front holds "
            f"{s['front_size']} designs and none has a gait error f1 <= 1, so there is no representative."
        ]
    ch = rep["changes"]
    out = [
        f"Re-optimised with the paper's objectives and constraints, the physical leg's merged front holds "
        f"{s['front_size']} designs, {_dominating(s)}. The representative cuts total wear by "
        f"{_pct(rep['wear_reduction'])} (flatness {ch['flatness']:+.0%}, ripple {ch['ripple']:+.0%}, step "
        f"{ch['step']:+.0%}, clearance {ch['clearance']:+.0%}) with a largest "
        f"link change of {_pct(rep['max_link_change'])}.",
    ]
    band = s["envelope_band"].get("representative")
    if band:
        out.append(
            f"Its wear reduction stays within {_pct(band[0])} to {_pct(band[1])} over the speed x load envelope."
        )
    level = _level(m, "representative", SIGMA_1)
    if level:
        out.append(
            f"Under σ = 1 % manufacturing errors, {_pct(level['feasible_fraction'])} of the builds stay within "
            f"the gait spec, with a mean wear reduction of {_pct(level['mean_reduction'])}."
        )
    out.append(
        f"The links that govern its wear most (Sobol S_T, shrink policy) are {' and '.join(s['sobol_top'])}; "
        f"lengthening {', '.join(s['elasticity_ranking'][:2])} reduces wear most at Jansen."
    )
    return out


def findings(results: dict) -> dict:
    """What the study says: both assembly modes, per-mode summaries, and statements about the physical leg."""
    return {
        "assembly_modes": assembly_modes(results),
        "modes": {mode: _mode_summary(_Mode(results, mode)) for mode in results},
        "physical_leg": _physical_statements(results),
    }


# ------------------------------------------------------------------------------------------ in plain words
def _text(value, spec: str) -> str:
    """A value as the report prints it: lists in brackets, numbers with ``spec``, booleans yes/no."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_text(v, spec) for v in value) + "]"
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return format(value, spec)
    return str(value)


def paper_errors(entries: list, findings: dict) -> list:
    """What the paper gets wrong, one plain sentence (or two) per claim judged "paper is wrong", with linkwear's
    numbers.

    Parameters
    ----------
    entries : list of dict, the judged claims (:func:`claim_entries`)
    findings : dict, :func:`findings` of the same results

    Returns
    -------
    list of str: the assembly-mode finding first, then in the order of the claims
    """
    by_id = {e["id"]: e for e in entries}
    modes = findings["assembly_modes"]
    out = []
    first = ("assembly_mode", "paper_design_physical")  # the finding that changes what the paper's numbers mean
    for e in sorted(entries, key=lambda e: e["id"] not in first):  # stable: otherwise in the order of the claims
        if e["verdict"] != "paper is wrong":
            continue
        out.append(_paper_error(e, by_id, modes))
    return out


def _paper_error(e: dict, by_id: dict, modes: dict) -> str:
    """The sentence(s) of :func:`paper_errors` for one claim judged "paper is wrong"."""
    cid, value, spec = e["id"], e["linkwear"], e["format"]
    if cid == "assembly_mode":
        p, b = modes["paper"]["jansen"], modes["strandbeest"]["jansen"]
        duty, step = by_id["jansen_duty"], by_id["jansen_step"]
        return (
            "The leg the paper analyses is not Jansen's physical Strandbeest leg. The same link lengths close in "
            "more than one way, and the paper's numbers belong to another assembly mode of them, with the b-d-e "
            f"rocker triangle folded below the line J1-G: there linkwear finds a duty of {p['duty']:.3f} and a "
            f"step of {p['step_mm']:.1f} mm (the paper: {duty['paper']:.3f} and {step['paper']:.1f} mm). As the "
            f"physical leg the same lengths walk with a duty of {b['duty']:.3f} and a step of {b['step_mm']:.1f} "
            "mm."
        )
    if cid == "paper_design_physical":
        failure = modes["strandbeest"]["paper_design_failure"]
        return (
            "The paper calls its optimised lengths a Jansen-type leg, but they do not assemble as the physical "
            "leg"
            + (f": {failure_detail(failure)}." if failure else ".")
            + " They make a leg only in the paper's own assembly mode."
        )
    return _claim_error(e, cid, value, spec)


def _claim_error(e: dict, cid: str, value, spec) -> str:
    """The sentence of :func:`paper_errors` for a claim other than the assembly-mode ones."""
    if cid == "cond_max":
        return (
            f"The paper says every crank angle is well-conditioned, cond(Φ_qᵀ) < {e['paper']:g}; linkwear finds "
            f"up to {_text(value, '.4g')} (SI units). Such a bound depends on the units and the formulation, so "
            "it says little about the mechanism."
        )
    if cid == "energy_torque":
        return (
            "The paper's 'independent' energy-method check of the crank torque is the same identity as the "
            f"multiplier torque, so their agreement (linkwear: {_text(value, '.1e')}) checks bookkeeping, not "
            "physics." + (f" {e['note']}" if e.get("note") else "")
        )
    if cid == "k_assembly":
        breaks = {"neither": "neither sign does"}.get(value, f"only k {value} does") if value else "n/a"
        return f"The paper says that changing k by {e['paper']} breaks assembly; {breaks} (linkwear, at Jansen)."
    if cid == "jansen_ripple":
        return (
            f"The paper's Jansen velocity ripple, {_text(e['paper'], spec)}, comes from a crank-angle grid that "
            f"counts its end point twice; on a periodic grid linkwear finds {_text(value, spec)}."
        )
    return (
        f"{e['claim']}: the paper {_text(e['paper'], spec)}, linkwear {_text(value, spec)}. {e.get('problem') or ''}"
    ).strip()


def paper_mode_statements(entries: list) -> list:
    """How far the paper's own numbers hold in its own assembly mode, in plain words (from the judged claims)."""
    by_id = {e["id"]: e for e in entries}
    out = []
    for basis, what in (
        ("jansen", "about Jansen's leg"),
        ("design", "about the optimised design"),
        ("study", "about the optimisation and sensitivity studies"),
    ):
        group = [e for e in entries if e["basis"] == basis]
        if not group:
            continue
        n = {v: sum(e["verdict"] == v for e in group) for v in pc.VERDICTS}
        out.append(
            f"Of the paper's {len(group)} claims {what}, linkwear reproduces {n['reproduced']}, comes close "
            f"on {n['close']}, does not reproduce {n['not reproduced']}, and finds {n['paper is wrong']} "
            "wrong."
        )
    wear = by_id.get("r_wear")
    if wear is not None:
        pd = (wear.get("paper_design") or {}).get("linkwear")
        own = wear["linkwear"]
        text = f"The paper says its optimised design cuts total wear by {_pct(wear['paper'])}"
        if pd is not None:
            text += f"; its printed lengths, evaluated by linkwear, cut it by {_pct(pd)}"
        text += (
            f", and linkwear's own optimisation at the run's settings finds a design that cuts it by {_pct(own)}."
            if own is not None
            else ", and linkwear's own optimisation at the run's settings "
            "finds no design with a gait error no worse than Jansen's."
        )
        out.append(text)
    return out
