"""The companion clearance study in the reproduce report: its figures (stage ``figures-companion``) and its HTML
section (the claims judged, the model choices the abstract leaves open, the figures)."""

from __future__ import annotations

import html
import math

import numpy as np

from .. import service as sv
from ..studies import companion as comp
from ..studies import paper as study
from ..studies.stages import Context
from .figures import new_figure, save_figure
from .figures_service import growth_figure, profile_figure

FIGURES = (
    ("companion-orbit", "The journal's orbit in its bearing (Jansen, most loaded pin, new joint)"),
    ("companion-amplification", "Peak contact force over the ideal pin's, against the radial clearance"),
    ("companion-growth", "Clearance growth in service, each member and the ensemble's band (local and uniform)"),
    ("companion-profile", "The worn bearing of the median member, against uniform growth of the same volume"),
)
"""Per companion mode: ``figures/STEM-MODE.png`` (and ``.pdf``)."""
VERDICT_CLASS = {"reproduced": "ok", "close": "close", "not reproduced": "bad", "paper is wrong": "wrong"}


def _save(ctx: Context, fig, stem: str) -> list:
    out = ctx.out / "figures" / stem
    return save_figure(fig, out, dpi=ctx.config.dpi, formats=("png", "pdf"), min_dpi=study.MIN_DPI)


def _orbit(sweep: dict):
    fig = new_figure((5.0, 5.0), layout="constrained")
    ax = fig.add_subplot()
    ring = np.linspace(0.0, 2.0 * math.pi, 361)
    ax.plot(np.cos(ring), np.sin(ring), color="0.5", lw=1.0, label="|e| = c")
    orbit = sweep["orbit"]
    ax.plot(orbit["x"], orbit["y"], color="#d62728", lw=0.6, label="journal centre")
    ax.set_aspect("equal")
    ax.set_xlabel("e_x / c (bearing frame)")
    ax.set_ylabel("e_y / c")
    ax.set_title(f"{sweep['pin']}, c = {orbit['clearance_mm']:g} mm", fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    return fig


def _amplification(sweep: dict):
    fig = new_figure((6.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    c = [r["clearance_mm"] for r in sweep["rows"]]
    ratio = [r["peak_contact_force_N"] / r["ideal_peak_force_N"] for r in sweep["rows"]]
    ax.plot(c, ratio, "o-", color="#d62728", label="linkwear")
    ax.axhline(104.0 / 48.0, color="0.3", ls="--", lw=1.0, label="companion: about 104 N / 48 N")
    ax.set_xscale("log")
    ax.set_xlabel("radial clearance [mm]")
    ax.set_ylabel("peak contact force / ideal peak force")
    ax.set_title(f"{sweep['pin']}: force amplification", fontsize=10)
    ax.legend(fontsize=8)
    return fig


def _service_results(ctx: Context, mode: str, service: dict) -> list:
    """The service runs as the (label, job, members) triples of :mod:`linkwear.report.figures_service`."""
    out = []
    chosen = comp.designs(ctx, mode)
    for key, run in service["runs"].items():
        design, profile = key.rsplit("-", 1)
        settings = sv.ServiceSettings(limit=service["limit_mm"] * 1e-3, profile=profile)
        job = comp._job(mode, chosen[design][0], run["pins"], settings)
        out.append((f"{design}, {profile}", job, run["members"]))
    return out


def stage_figures(ctx: Context, mode=None) -> list:
    """Every companion figure (:data:`FIGURES`), per companion mode, PNG and PDF."""
    paths = []
    for mode in ctx.config.companion_modes:
        sweep = ctx.result(f"companion-{mode}")["sweep"]
        service = _service_results(ctx, mode, ctx.result(f"companion-service-{mode}"))
        clearance_mm = comp.START_CLEARANCE * 1e3
        figures = (
            _orbit(sweep),
            _amplification(sweep),
            growth_figure(service, clearance_mm),
            profile_figure([r for r in service if r[0].endswith("local")], clearance_mm),
        )
        for (stem, _), fig in zip(FIGURES, figures, strict=True):
            paths += _save(ctx, fig, f"{stem}-{mode}")
    return paths


def file_list(config) -> list:
    return [
        f"figures/{stem}-{mode}.{ext}"
        for stem, _ in FIGURES
        for mode in config.companion_modes
        for ext in ("png", "pdf")
    ]


# --------------------------------------------------------------------------------------------------- html
def _esc(text) -> str:
    return html.escape(str(text))


def _num(value, spec: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, list):
        return "[" + ", ".join(_num(v, spec) for v in value) + "]"
    return format(value, spec) if isinstance(value, (int, float)) else _esc(value)


def _row(e: dict) -> str:
    cls = VERDICT_CLASS[e["verdict"]]
    ci = (
        ""
        if not e.get("ci") or None in e["ci"]
        else f" <span class='small'>(95 % CI {_num(e['ci'], e['format'])})</span>"
    )
    return (
        f"<tr><td>{_esc(e['claim'])}</td><td>{_esc(e['mode'])}</td><td class='num'>{_num(e['paper'], e['format'])}"
        f"</td><td class='num'>{_num(e['linkwear'], e['format'])}{ci}</td><td class='num'>"
        f"{_num(e['difference'], e['format'])}</td><td class='{cls}'>{_esc(e['verdict'])}</td></tr>"
    )


def _hours_item(mode: str, key: str, d: dict, limit_mm: float) -> str:
    ci = "" if d["ci_low"] is None or d["n"] < 2 else ", 95 % CI " + _num([d["ci_low"], d["ci_high"]], ".3g")
    return f"<li>{_esc(mode)}, {_esc(key)}: {_num(d['mean'], '.3g')} h to {limit_mm:g} mm (n = {d['n']}{ci})</li>"


def section(summary: dict, out, figure) -> str:
    """The report's section on the companion study; ``figure(path, caption)`` embeds one figure."""
    c = summary["companion"]
    counts = ", ".join(f"{n} {v}" for v, n in c["verdict_counts"].items())
    head = "<tr><th>claim</th><th>mode</th><th>companion</th><th>linkwear</th><th>difference</th><th>verdict</th></tr>"
    rows = "".join(_row(e) for e in c["claims"])
    choices = "".join(f"<li>{_esc(t)}</li>" for t in c["model_choices"])
    hours = [
        _hours_item(mode, key, d, c["limit_mm"])
        for mode, runs in c["hours_to_limit"].items()
        for key, d in runs.items()
    ]
    parts = [
        "<h2 id='companion'>Beyond the paper: the companion clearance study</h2>",
        "<p>The companion study of the same leg with clearance joints is public only as its abstract. Each of its "
        f"claims beside linkwear's clearance-joint and service-life model ({_esc(counts)}):</p>",
        f"<div class='scroll'><table><thead>{head}</thead><tbody>{rows}</tbody></table></div>",
        f"<h3>Model choices the abstract leaves open</h3><ul>{choices}</ul>",
        f"<h3>Hours to the clearance limit</h3><ul>{''.join(hours)}</ul>",
    ]
    for mode in summary["settings"]["companion_modes"]:
        for stem, caption in FIGURES:
            parts.append(figure(out / "figures" / f"{stem}-{mode}.png", f"{caption} — {mode} mode"))
    return "".join(parts)
