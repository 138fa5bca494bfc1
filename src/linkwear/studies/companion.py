"""The companion clearance study in the recipe: the clearance-joint and service-life model of linkwear against each
claim of the companion study's abstract (the Jansen leg with clearance joints; only its abstract is public).

For each Jansen assembly mode (``paper``, the mode the paper's numbers come from, and ``strandbeest``, the physical
leg) two designs are compared: Jansen's holy numbers and an optimised design, the paper's printed optimised lengths
where they assemble in the mode, else linkwear's own representative of that mode's optimisation. Two stages per
mode:

- ``companion-MODE``: four ensembles of randomised starts (:mod:`linkwear.studies.service`): each design with its
  one, then its two, most loaded pins (by the ideal pin's peak force) as clearance joints, each member integrated
  over a few crank cycles at the initial clearance; and Jansen's most loaded pin at several clearances, from the
  centred start, for the force amplification and the journal's orbit;
- ``companion-service-MODE``: service to the clearance limit (the local, worn profile) for both designs, and
  Jansen once more with the uniform growth that the common assumption takes.

:func:`companion_entries` judges each claim with the same rules as the paper's (:func:`paper_claims.judge`).
Every choice the abstract leaves open is in :data:`MODEL_CHOICES`, and the report lists them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import evaluate_clearance as ec
from .. import service as sv
from ..evaluate import Settings, evaluate
from ..materials import load_pair
from ..units import m_to_mm
from . import paper as study
from . import paper_claims as pc
from . import service as ens
from . import statistics as st
from .stages import Context, Stage

MATERIAL = "steel-bronze"
START_CLEARANCE = 1e-4
"""Radial clearance of a new joint [m] (0.1 mm; the abstract does not give it)."""
DESIGNS = ("jansen", "optimised")
CONFIG_FIELDS = ("companion_members", "companion_cycles", "companion_clearances_mm", "seed")
SERVICE_FIELDS = (
    "companion_service_members",
    "companion_limit_mm",
    "companion_max_growth",
    "companion_first_growth",
    "seed",
)

MODEL_CHOICES = (
    "Clearance of a new joint 0.1 mm radial; journal radius 4 mm and pin length 8 mm (the paper's pin).",
    "Material: hardened steel on bronze (linkwear's steel-bronze pair: E, nu, mu, c_e and k_w), contact law "
    "Lankarani-Flores with linkwear's calibrated hysteresis factor, Ambrosio friction.",
    "The 16 starts randomise the crank phase (uniform over the cycle) and the journal's position (uniform over "
    "the clearance disc), from the recipe's seed; both designs get the same starts.",
    "'One clearance joint' is each design's most loaded pin by the ideal pin's peak force, 'two' its two most "
    "loaded pins; the wear of two joints is their sum.",
    "Per-cycle wear and peak force are those of a new joint over the first crank cycles from the start "
    "(companion_cycles), at the paper's stance load (20 N over the lowest 15 % of the foot's travel).",
    "The optimised design is the paper's printed optimised lengths where they assemble, else linkwear's "
    "representative design of that mode's optimisation (the companion's own lengths are not published).",
    "The load arc is the narrowest arc of the bearing that holds half of a new joint's wear; the local against "
    "uniform factor is the worn profile's largest depth over its mean depth at the end of service.",
    "p-values: two-sided Mann-Whitney U over the members of the two ensembles.",
)

_RATIO = {"basis": "design", "fmt": ".3g"}


def _significant(id: str, what: str) -> pc.Claim:
    """A claim that a difference between the ensembles is significant at p < 0.01 (close: p < 0.05)."""
    text = f"The {what} is significant, p < 0.01"
    return pc.Claim(id, text, 0.01, "-", "companion abstract", "upper", 0.0, 0.04, "design", fmt=".2g")


CLAIMS = (
    pc.Claim(
        "companion_wear_ratio_one_pin",
        "Per-cycle wear at one clearance joint lower for the optimised design "
        "by about 7-9 times (ensemble mean, Jansen / optimised)",
        (7.0, 9.0),
        "-",
        "companion abstract",
        "range",
        0.0,
        3.0,
        **_RATIO,
    ),
    pc.Claim(
        "companion_peak_ratio_one_pin",
        "Peak contact force at one clearance joint about 4 times lower for "
        "the optimised design (ensemble mean, Jansen / optimised)",
        4.0,
        "-",
        "companion abstract",
        "value",
        0.5,
        1.5,
        **_RATIO,
    ),
    pc.Claim(
        "companion_wear_ratio_two_pins",
        "With two clearance joints, about 1.7 times lower wear for the "
        "optimised design (ensemble mean of both joints' wear, Jansen / optimised)",
        1.7,
        "-",
        "companion abstract",
        "value",
        0.2,
        0.6,
        **_RATIO,
    ),
    _significant("companion_p_wear_one_pin", "wear difference at one joint"),
    _significant("companion_p_peak_one_pin", "peak-force difference at one joint"),
    _significant("companion_p_wear_two_pins", "wear difference at two joints"),
    pc.Claim(
        "companion_load_arc",
        "Wear concentrates on a load arc of about 10 degrees (Jansen, one joint)",
        10.0,
        "deg",
        "companion abstract",
        "value",
        3.0,
        10.0,
        "jansen",
        fmt=".3g",
    ),
    pc.Claim(
        "companion_uniform_underestimate",
        "Uniform clearance growth underestimates the local growth about "
        "36 times (Jansen, one joint, at the end of service)",
        36.0,
        "-",
        "companion abstract",
        "value",
        6.0,
        18.0,
        "jansen",
        fmt=".3g",
    ),
    pc.Claim(
        "companion_advantage_survives",
        "The optimised design's lower wear without clearance survives in the ensemble mean with clearance (one joint)",
        True,
        "-",
        "companion abstract",
        "equal",
        basis="design",
    ),
)
"""The companion abstract's claims, judged like the paper's (:func:`paper_claims.judge`)."""


def stages(config) -> list:
    """The companion stage group: two data stages per mode of ``config.companion_modes``."""
    out = []
    for mode in config.companion_modes:
        out.append(Stage(f"companion-{mode}", _stage_ensembles, mode, (f"optimize-{mode}",), CONFIG_FIELDS))
        out.append(Stage(f"companion-service-{mode}", _stage_service, mode, (f"optimize-{mode}",), SERVICE_FIELDS))
    return out


# ------------------------------------------------------------------------------------------------ setup
def settings_and_law(clearance: float = START_CLEARANCE) -> tuple:
    """The evaluation settings (dense, the material's wear coefficient) and the contact law of every run."""
    pair = load_pair(MATERIAL)
    settings = Settings(method="dense", **pair.settings_values())
    law = ec.ClearanceSettings(radial_clearance=clearance, hysteresis="calibrated", **pair.clearance_values())
    return settings, law


def designs(ctx: Context, mode: str) -> dict:
    """``{"jansen": (lengths, source), "optimised": (lengths, source)}`` of a mode (see the module's notes)."""
    mech = study.mechanism()
    out = {"jansen": (study.jansen_lengths(mech), "Jansen's holy numbers")}
    paper = study.paper_lengths(mech)
    ev = evaluate(mech, paper, assembly=mode, settings=Settings(method="dense"), traces=False)
    if bool(ev.assembles[0]):
        out["optimised"] = (paper, "the paper's printed optimised lengths")
        return out
    rep = ctx.result(f"optimize-{mode}")["representative"]
    if rep is not None:
        out["optimised"] = (mech.lengths(rep["lengths_mm"]), f"linkwear's representative design ({rep['design']})")
    return out


def _job(mode, lengths, pins, service) -> ens.ServiceJob:
    settings, law = settings_and_law()
    return ens.ServiceJob(study.mechanism(), lengths, mode, tuple(pins), settings, law, service)


SMALL_KEYS = (
    "member",
    "start_angle_deg",
    "start_offset",
    "start_direction_deg",
    "wear_m3_per_cycle",
    "peak_contact_force_N",
    "ideal_peak_force_N",
    "load_arc_deg",
)
"""The fields of an ensemble member that the claims use (the stage keeps only these)."""


def _progress(ctx: Context, what: str):
    """A progress callback of :func:`~linkwear.studies.service.run_ensemble` that logs every fourth member."""

    def tick(done: int, total: int):
        if done == total or done % 4 == 0:
            ctx.log(f"{what}: {done}/{total} members")

    return tick


# ------------------------------------------------------------------------------------------------ stages
def _stage_ensembles(ctx: Context, mode: str) -> list:
    """The four ensembles of new joints, the clearance sweep and the orbit (see the module's notes)."""
    cfg, mech = ctx.config, study.mechanism()
    settings, _ = settings_and_law()
    chosen = designs(ctx, mode)
    record = {"designs": {}, "ensembles": {}, "model_choices": list(MODEL_CHOICES)}
    service = sv.ServiceSettings(max_cycles=cfg.companion_cycles, cycles_per_block=cfg.companion_cycles)
    for key, (lengths, source) in chosen.items():
        record["designs"][key] = {"lengths_mm": [float(v) for v in m_to_mm(lengths)], "source": source}
        for n in (1, 2):
            pins = ens.most_loaded_pins(mech, lengths, mode, settings, n)
            job = _job(mode, lengths, pins, service)
            say = _progress(ctx, f"{key}, {n} new clearance pin(s)")
            members = ens.run_ensemble(
                job, members=cfg.companion_members, seed=cfg.seed, executor=ctx.executor, progress=say
            )
            record["ensembles"][f"{key}-{n}"] = {
                "pins": list(pins),
                "ideal_wear_m3_per_cycle": _ideal_wear(mech, lengths, mode, settings, pins),
                "members": [{k: m[k] for k in SMALL_KEYS} for m in members],
            }
            ctx.log(f"{key}, {n} clearance pin(s) {', '.join(pins)}: {len(members)} members")
    record["sweep"] = _sweep(ctx, mode, chosen["jansen"][0])
    return ctx.write_result(f"companion-{mode}", record)


def _ideal_wear(mech, lengths, mode: str, settings: Settings, pins) -> float:
    """The ideal (clearance-free) pins' exact-form wear per cycle, summed over ``pins`` [m^3]."""
    ev = evaluate(mech, lengths, assembly=mode, settings=settings, traces=False)
    names = [p.name for p in mech.pins]
    return float(sum(ev.wear_exact[0][names.index(p)] for p in pins))


def _sweep(ctx: Context, mode: str, lengths) -> dict:
    """Jansen's most loaded pin at each clearance of the recipe, from the centred start: peak contact force against
    the ideal pin's; the orbit of the run at the new joint's clearance (at most 4000 points)."""
    mech, cfg = study.mechanism(), ctx.config
    settings, _ = settings_and_law()
    pin = ens.most_loaded_pins(mech, lengths, mode, settings, 1)
    rows, orbit = [], None
    for c_mm in cfg.companion_clearances_mm:
        _, law = settings_and_law(c_mm * 1e-3)
        law = dataclasses.replace(law, cycles=cfg.companion_cycles)
        run = ec.simulate_clearance(mech, lengths, pins=pin, assembly=mode, settings=settings, law=law)
        summary = run.summary()[0]
        rows.append(
            {
                "clearance_mm": c_mm,
                "peak_contact_force_N": summary["peak_contact_force_N"],
                "ideal_peak_force_N": summary["ideal_peak_force_N"],
                "impacts_per_cycle": summary["impacts_per_cycle"],
                "wear_m3_per_cycle": summary["wear_m3_per_cycle"],
            }
        )
        if orbit is None or abs(c_mm * 1e-3 - START_CLEARANCE) < 1e-12:
            step = max(1, run.orbit.shape[0] // 4000)
            e = run.orbit[::step, 0] / law.radial_clearance
            orbit = {"clearance_mm": c_mm, "x": e[:, 0].tolist(), "y": e[:, 1].tolist()}
    return {"pin": pin[0], "rows": rows, "orbit": orbit}


def _stage_service(ctx: Context, mode: str) -> list:
    """Service to the limit for both designs (local profile), and Jansen with a uniform profile."""
    cfg, mech = ctx.config, study.mechanism()
    settings, _ = settings_and_law()
    limit = cfg.companion_limit_mm * 1e-3
    record = {"limit_mm": cfg.companion_limit_mm, "runs": {}}
    runs = [(key, lengths, "local") for key, (lengths, _) in designs(ctx, mode).items()]
    runs.append(("jansen", runs[0][1], "uniform"))
    for key, lengths, profile in runs:
        service = sv.ServiceSettings(
            limit=limit, max_growth=cfg.companion_max_growth, first_growth=cfg.companion_first_growth, profile=profile
        )
        pins = ens.most_loaded_pins(mech, lengths, mode, settings, 1)
        members = 1 if profile == "uniform" else cfg.companion_service_members
        say = _progress(ctx, f"{key}, {profile} profile, in service to {cfg.companion_limit_mm:g} mm")
        records = ens.run_ensemble(
            _job(mode, lengths, pins, service), members=members, seed=cfg.seed, executor=ctx.executor, progress=say
        )
        record["runs"][f"{key}-{profile}"] = {"pins": list(pins), "members": records}
        hours = np.mean([r["hours"] for r in records])
        ctx.log(f"{key} ({profile} profile): {hours:.3g} h to {cfg.companion_limit_mm:g} mm (mean of {members})")
    return ctx.write_result(f"companion-service-{mode}", record)


# ------------------------------------------------------------------------------------------------ claims
def load_results(ctx: Context) -> dict:
    """``{mode: {"ensembles": ..., "service": ...}}`` from the stages' ``result.json``."""
    return {
        mode: {"ensembles": ctx.result(f"companion-{mode}"), "service": ctx.result(f"companion-service-{mode}")}
        for mode in ctx.config.companion_modes
    }


def _wear(members) -> list:
    return [float(sum(m["wear_m3_per_cycle"])) for m in members]


def _peak(members) -> list:
    return [float(max(m["peak_contact_force_N"])) for m in members]


def mode_values(result: dict, seed: int) -> dict:
    """Every claim's value of one mode (None where the mode has no optimised design), with the comparisons."""
    e, s = result["ensembles"]["ensembles"], result["service"]["runs"]
    values = {
        "companion_load_arc": float(np.mean([m["load_arc_deg"][0] for m in e["jansen-1"]["members"]])),
        "companion_uniform_underestimate": float(np.mean([r["growth_ratio"][0] for r in s["jansen-local"]["members"]])),
    }
    compared = {}
    if "optimised-1" not in e:
        return {**{c.id: None for c in CLAIMS}, **values, "compare": compared}
    for name, n, measure in (("wear_one_pin", 1, _wear), ("peak_one_pin", 1, _peak), ("wear_two_pins", 2, _wear)):
        a, b = measure(e[f"jansen-{n}"]["members"]), measure(e[f"optimised-{n}"]["members"])
        compared[name] = st.compare(a, b, seed=seed)
    values.update(
        {
            "companion_wear_ratio_one_pin": compared["wear_one_pin"]["ratio"],
            "companion_peak_ratio_one_pin": compared["peak_one_pin"]["ratio"],
            "companion_wear_ratio_two_pins": compared["wear_two_pins"]["ratio"],
            "companion_p_wear_one_pin": compared["wear_one_pin"]["p_mannwhitney"],
            "companion_p_peak_one_pin": compared["peak_one_pin"]["p_mannwhitney"],
            "companion_p_wear_two_pins": compared["wear_two_pins"]["p_mannwhitney"],
            "companion_advantage_survives": _survives(e, compared["wear_one_pin"]["ratio"]),
        }
    )
    return {**values, "compare": compared}


def _survives(e: dict, ratio) -> bool | None:
    """Whether the optimised design wears less than Jansen's both without clearance (the ideal pins) and with it
    (the ensemble means), at one joint."""
    if ratio is None:
        return None
    ideal = e["jansen-1"]["ideal_wear_m3_per_cycle"] > e["optimised-1"]["ideal_wear_m3_per_cycle"]
    return bool(ideal and ratio > 1.0)


_CI = {
    "companion_wear_ratio_one_pin": "wear_one_pin",
    "companion_peak_ratio_one_pin": "peak_one_pin",
    "companion_wear_ratio_two_pins": "wear_two_pins",
}


def companion_entries(results: dict, seed: int) -> list:
    """One judged entry per claim and mode (:func:`paper_claims.judge` plus ``mode``, ``ci`` and ``note``)."""
    out = []
    for mode, result in results.items():
        values = mode_values(result, seed)
        for c in CLAIMS:
            entry = {**pc.judge(c, values[c.id]), "mode": mode}
            compare = values["compare"].get(_CI.get(c.id, ""))
            entry["ci"] = None if compare is None else [compare["ratio_ci_low"], compare["ratio_ci_high"]]
            if values[c.id] is None:
                entry["note"] = "no optimised design assembles in this mode"
            out.append(entry)
    return out


def companion_summary(results: dict, seed: int) -> dict:
    """The ``companion`` part of ``summary.json``: the judged claims, their counts, the model choices, the designs
    and the hours to the clearance limit of each mode."""
    entries = companion_entries(results, seed)
    hours = {}
    for mode, result in results.items():
        hours[mode] = {
            key: st.describe([m["hours"] for m in run["members"]], seed=seed)
            for key, run in result["service"]["runs"].items()
        }
    return {
        "claims": entries,
        "verdict_counts": {v: sum(e["verdict"] == v for e in entries) for v in pc.VERDICTS},
        "model_choices": list(MODEL_CHOICES),
        "designs": {mode: r["ensembles"]["designs"] for mode, r in results.items()},
        "hours_to_limit": hours,
        "limit_mm": next(iter(results.values()))["service"]["limit_mm"],
    }
