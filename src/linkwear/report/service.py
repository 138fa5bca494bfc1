"""What ``linkwear service`` writes: ``summary.json`` (ensemble statistics and, with two designs, their
comparison), ``members.csv`` (one row per member and pin) and the figures (clearance growth with the ensemble's
band, the worn bearing profile)."""

from __future__ import annotations

import math

import numpy as np

from ..files import write_csv, write_json
from ..studies import statistics as st
from ..units import m_to_mm
from .tables import text_table

SUMMARY_FILE, MEMBERS_FILE, HISTORY_FILE = "summary.json", "members.csv", "history.csv"
SCALARS = ("cycles", "hours", "distance_m")
"""Per-member quantities of the whole design."""
PER_PIN = (
    "wear_m3_per_cycle",
    "peak_contact_force_N",
    "life_wear_m3_per_cycle",
    "load_arc_deg",
    "growth_ratio",
)
"""Per-member, per-pin quantities (see :func:`linkwear.studies.service.member_record`)."""
COMPARED = ("hours", "wear_m3_per_cycle_total", "peak_contact_force_N_max")
"""What ``--compare`` tests: life, the design's wear per cycle (summed over its clearance pins) and its largest
peak contact force."""


def derived(member: dict) -> dict:
    """A member's design-level values: ``wear_m3_per_cycle_total`` and ``peak_contact_force_N_max``."""
    return {
        "wear_m3_per_cycle_total": float(sum(member["wear_m3_per_cycle"])),
        "peak_contact_force_N_max": float(max(member["peak_contact_force_N"])),
    }


def design_statistics(job, members: list, seed: int) -> dict:
    """One ensemble's record: the design, its pins, and each quantity's :func:`statistics.describe`."""
    values = {name: [m[name] for m in members] for name in SCALARS}
    for name in ("wear_m3_per_cycle_total", "peak_contact_force_N_max"):
        values[name] = [derived(m)[name] for m in members]
    per_pin = []
    for k, pin in enumerate(job.pins):
        entry = {"pin": pin, "ideal_peak_force_N": members[0]["ideal_peak_force_N"][k]}
        for name in PER_PIN:
            entry[name] = st.describe([m[name][k] for m in members], seed=seed)
        per_pin.append(entry)
    reached = [m["hours"] for m in members if m["reached_limit"]]
    return {
        "lengths_mm": [float(v) for v in m_to_mm(job.lengths)],
        "pins": list(job.pins),
        "reached_limit_fraction": float(np.mean([m["reached_limit"] for m in members])),
        "hours_to_limit": st.describe(reached, seed=seed) if reached else None,
        **{name: st.describe(v, seed=seed) for name, v in values.items()},
        "per_pin": per_pin,
    }


def service_summary(results: list, *, seed: int, material) -> dict:
    """The summary of one or two ensembles ``[(label, job, members)]``."""
    job = results[0][1]
    service = job.service
    summary = {
        "command": "service",
        "mechanism": job.mechanism.name,
        "assembly": job.assembly,
        "material": material,
        "seed": int(seed),
        "ensemble": len(results[0][2]),
        "settings": job.settings.record(),
        "clearance_settings": job.law.record(),
        "service_settings": {
            "limit_mm": service.limit * 1e3,
            "max_cycles": service.max_cycles,
            "cycles_per_block": service.cycles_per_block,
            "max_growth": service.max_growth,
            "profile": service.profile,
            "scheme": service.scheme,
            "rate_tolerance": service.rate_tolerance,
            "first_growth": service.first_growth,
            "wear": service.wear,
            "max_blocks": service.max_blocks,
            "spread_deg": math.degrees(service.spread),
        },
        "starts": "per member (crank angle, journal offset and direction): members.csv; the clearance settings' "
        "start fields are not used",
        "designs": {label: design_statistics(j, members, seed) for label, j, members in results},
    }
    if len(results) == 2:
        (_, _, a), (_, _, b) = results
        summary["compare"] = {name: st.compare(_column(a, name), _column(b, name), seed=seed) for name in COMPARED}
        censored = sum(not m["reached_limit"] for m in a + b)
        summary["compare"]["hours"]["censored_members"] = censored  # lives stopped by the horizon, not the limit
    return summary


def _column(members: list, name: str) -> list:
    return [m[name] if name in m else derived(m)[name] for m in members]


def member_rows(results: list) -> tuple:
    """``(header, rows)`` of ``members.csv``: one row per design, member and clearance pin."""
    start = ("start_angle_deg", "start_offset", "start_direction_deg")
    header = ["design", "member", *start, *SCALARS, "reached_limit", "blocks", "pin", "ideal_peak_force_N", *PER_PIN]
    rows = []
    for label, job, members in results:
        for m in members:
            head = [label, m["member"], *(m[k] for k in start), *(m[k] for k in SCALARS), m["reached_limit"]]
            for k, pin in enumerate(job.pins):
                rows.append([*head, m["blocks"], pin, m["ideal_peak_force_N"][k], *(m[n][k] for n in PER_PIN)])
    return header, rows


def history_rows(results: list) -> tuple:
    """``(header, rows)`` of ``history.csv``: each member's largest local clearance per pin after every block."""
    header = ["design", "member", "block", "cycles", "hours", "pin", "clearance_max_mm"]
    rows = []
    for label, job, members in results:
        per_hour = job.settings.omega / (2.0 * math.pi) * 3600.0
        for m in members:
            for n, (cycles, values) in enumerate(zip(m["history_cycles"], m["history_clearance_max_m"], strict=True)):
                for pin, value in zip(job.pins, values, strict=True):
                    rows.append([label, m["member"], n + 1, cycles, cycles / per_hour, pin, value * 1e3])
    return header, rows


def write_service(results: list, folder, *, seed: int, material, stream=None) -> dict:
    """Write ``summary.json`` (last: it marks the run finished), ``members.csv`` and the figures into
    ``folder``; returns the summary."""
    from .figures_service import service_figures

    summary = service_summary(results, seed=seed, material=material)
    write_csv(folder / MEMBERS_FILE, *member_rows(results))
    write_csv(folder / HISTORY_FILE, *history_rows(results))
    written = [folder / MEMBERS_FILE, folder / HISTORY_FILE, *service_figures(results, folder)]
    summary["files"] = [p.name for p in written] + [SUMMARY_FILE]
    write_json(folder / SUMMARY_FILE, summary)
    if stream is not None:
        for path in [*written, folder / SUMMARY_FILE]:
            print(f"wrote {path}", file=stream)
    return summary


def _ci(d: dict, scale: float = 1.0, fmt: str = ".4g") -> str:
    if d["mean"] is None:
        return "-"
    text = f"{d['mean'] * scale:{fmt}}"
    if d["ci_low"] is not None and d["n"] > 1:
        text += f" [{d['ci_low'] * scale:{fmt}}, {d['ci_high'] * scale:{fmt}}]"
    return text


def service_text(summary: dict) -> str:
    """The summary as text: per design, life and per-pin wear and forces (mean [95 % CI]); then the comparison."""
    s = summary["service_settings"]
    lines = [
        f"{summary['mechanism']} ({summary['assembly']}): {summary['ensemble']} members (seed {summary['seed']}), "
        f"clearance {summary['clearance_settings']['radial_clearance_mm']:g} -> {s['limit_mm']:g} mm, "
        f"{s['profile']} profile, material {summary['material'] or 'default (steel on steel)'}",
        "values: ensemble mean [95 % bootstrap CI of the mean]",
        "",
    ]
    for label, d in summary["designs"].items():
        rows = [
            ["hours in service", _ci(d["hours"])],
            ["hours to the limit (members at it)", "-" if d["hours_to_limit"] is None else _ci(d["hours_to_limit"])],
            ["cycles in service", _ci(d["cycles"])],
            ["distance walked [km]", _ci(d["distance_m"], 1e-3)],
            ["members at the limit", f"{100.0 * d['reached_limit_fraction']:.0f} %"],
        ]
        for pin in d["per_pin"]:
            rows += [
                [f"{pin['pin']}: wear per cycle, new [m^3]", _ci(pin["wear_m3_per_cycle"])],
                [f"{pin['pin']}: peak contact force, new [N]", _ci(pin["peak_contact_force_N"])],
                [f"{pin['pin']}: ideal pin's peak force [N]", f"{pin['ideal_peak_force_N']:.4g}"],
                [f"{pin['pin']}: load arc (half the wear) [deg]", _ci(pin["load_arc_deg"])],
                [f"{pin['pin']}: local / uniform growth", _ci(pin["growth_ratio"])],
            ]
        lines += [f"design {label}", text_table(["", "value"], rows, align="lr"), ""]
    if "compare" in summary:
        rows = [
            [
                name,
                f"{c['ratio']:.4g}" if c["ratio"] is not None else "-",
                f"{c['p_mannwhitney']:.3g}",
                f"{c['rank_biserial']:+.2f}",
            ]
            for name, c in summary["compare"].items()
        ]
        lines += [
            "A against B",
            text_table(["quantity", "mean A / mean B", "p (Mann-Whitney)", "r"], rows, align="lrrr"),
        ]
    return "\n".join(lines).rstrip() + "\n"
