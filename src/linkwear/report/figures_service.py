"""The figures of a service ensemble: the largest clearance against operating hours (each member, and the
ensemble's median with its 10-90 % band), and the worn bearing of the median member (polar)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .figures import new_figure, save_figure

FIGURE_FILES = ("service-growth.png", "service-profile.png")
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def member_hours(member: dict, omega: float, clearance_mm: float) -> tuple:
    """A member's history: hours after each block (from 0, at the initial clearance) and the largest local
    clearance [mm] there."""
    per_hour = omega / (2.0 * math.pi) * 3600.0
    hours = np.concatenate([[0.0], np.asarray(member["history_cycles"]) / per_hour])
    values = np.array([max(v) for v in member["history_clearance_max_m"]]) * 1e3
    return hours, np.concatenate([[clearance_mm], values])


def _name(label: str, job) -> str:
    """A design's name in a legend: ``design A`` for ``--compare``'s one-letter labels, the mechanism's name for a
    single design, else the label."""
    if label == "design":
        return job.mechanism.name
    return f"design {label}" if len(label) == 1 else label


def growth_figure(results: list, clearance_mm: float):
    """Largest clearance [mm] against hours: thin lines per member, the median and the 10-90 % band."""
    fig = new_figure((8.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    for (label, job, members), colour in zip(results, COLOURS, strict=False):
        curves = [member_hours(m, job.settings.omega, clearance_mm) for m in members]
        end = max(h[-1] for h, _ in curves)
        grid = np.linspace(0.0, end, 200)
        table = np.array([np.interp(grid, h, c) for h, c in curves])  # a member at its end holds its last value
        for h, c in curves:
            ax.plot(h, c, color=colour, lw=0.5, alpha=0.35)
        low, mid, high = np.percentile(table, [10, 50, 90], axis=0)
        name = _name(label, job)
        ax.fill_between(grid, low, high, color=colour, alpha=0.2, lw=0, label=f"{name}: 10-90 % of members")
        ax.plot(grid, mid, color=colour, lw=1.8, label=f"{name}: median")
    limit = results[0][1].service.limit * 1e3
    ax.axhline(limit, color="0.3", ls="--", lw=1.0, label=f"limit {limit:g} mm")
    ax.set_xlabel("operating hours")
    ax.set_ylabel("largest local clearance [mm]")
    ax.set_ylim(bottom=0.0)
    ax.set_title(f"Clearance growth in service ({len(results[0][2])} members, from {clearance_mm:g} mm)")
    ax.legend(fontsize=8, loc="upper left")
    return fig


def profile_figure(results: list, clearance_mm: float):
    """The worn bearing of each design's median-life member, pin by pin: local clearance around the bearing
    against the uniform growth of the same volume."""
    fig = new_figure((5.5 * len(results), 5.5), layout="constrained")
    for n, (label, job, members) in enumerate(results):
        ax = fig.add_subplot(1, len(results), n + 1, projection="polar")
        order = np.argsort([m["hours"] for m in members], kind="stable")
        member = members[int(order[len(order) // 2])]
        for k, pin in enumerate(job.pins):
            depth = np.asarray(member["depth_m"][k]) * 1e3
            angle = (np.arange(depth.size) + 0.5) * (2.0 * math.pi / depth.size)
            ring = np.append(angle, angle[0])
            local = np.append(clearance_mm + depth, clearance_mm + depth[0])
            ax.plot(ring, local, lw=1.4, label=f"{pin}: local")
            ax.plot(ring, np.full(ring.size, clearance_mm + depth.mean()), ls="--", lw=1.0, label=f"{pin}: uniform")
        ax.set_title(f"{_name(label, job)}, member {member['member']}: clearance [mm]", fontsize=9)
        ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.1, -0.15))
    return fig


def service_figures(results: list, folder) -> list:
    """Write :data:`FIGURE_FILES` (and a PDF of each) into ``folder``; returns their paths."""
    folder = Path(folder)
    clearance_mm = results[0][1].law.radial_clearance * 1e3
    out = []
    for name, make in zip(FIGURE_FILES, (growth_figure, profile_figure), strict=True):
        out += save_figure(make(results, clearance_mm), folder / Path(name).stem, formats=("png", "pdf"))
    return [Path(p) for p in out]
