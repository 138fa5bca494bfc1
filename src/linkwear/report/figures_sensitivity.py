"""Figures of the sensitivity and tolerance studies: envelope heat map, elasticity bars, Sobol bars, tolerance."""

from __future__ import annotations

import numpy as np

from ..units import rad_s_to_rev_s
from .figures import axes as _new_axes
from .figures import new_figure


def _axes(ax, size=(5.5, 4.0)):
    return _new_axes(ax, size, layout="constrained")


def plot_envelope(result, ax=None):
    """Heat map of the wear reduction [%] over crank speed [rev/s] x stance load [N], with the band in the title.

    Parameters
    ----------
    result : linkwear.studies.sensitivity.EnvelopeResult
    """
    ax = _axes(ax)
    red = 100 * result.reduction
    speeds, loads = rad_s_to_rev_s(result.speeds), result.loads
    mesh = ax.pcolormesh(loads, speeds, red, shading="nearest", cmap="viridis")
    for i, s in enumerate(speeds):
        for j, w in enumerate(loads):
            ax.text(w, s, f"{red[i, j]:.0f}", ha="center", va="center", fontsize=7, color="white")
    ax.figure.colorbar(mesh, ax=ax, label="total-wear reduction [%]")
    lo, hi = result.band
    ax.set(
        xlabel="stance load [N]",
        ylabel="crank speed [rev/s]",
        title=f"wear reduction {100 * lo:.1f}-{100 * hi:.1f} % ({result.wear_form}-force wear)",
    )
    return ax


def plot_elasticity(result, ax=None):
    """Bars of d ln W / d ln L per link, sorted; flagged links drawn as hatched markers at zero.

    Parameters
    ----------
    result : linkwear.studies.sensitivity.ElasticityResult
    """
    ax = _axes(ax)
    values, names, flags = result.values, list(result.names), result.flags
    order = sorted(range(len(names)), key=lambda i: (np.isnan(values[i]), values[i] if np.isfinite(values[i]) else 0))
    y = np.arange(len(order))
    for row, i in enumerate(order):
        if np.isfinite(values[i]):
            ax.barh(row, values[i], color="tab:green" if values[i] < 0 else "tab:red")
        else:
            ax.barh(row, 0.0, color="none", edgecolor="grey", hatch="//")
            ax.text(0.0, row, "  " + flags[i], va="center", fontsize=7, color="grey")
    ax.set_yticks(y, [names[i] for i in order])
    ax.invert_yaxis()
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set(
        xlabel=r"elasticity $\mathrm{d}\ln W / \mathrm{d}\ln L$ [-]",
        title=f"local elasticity of total wear (central differences, ±{100 * result.step:g} %)",
    )
    return ax


def plot_sobol(result, ax=None):
    """Grouped bars of S1 and ST per link with their 95 % confidence intervals as error bars.

    Parameters
    ----------
    result : linkwear.studies.sensitivity.SobolResult
    """
    ax = _axes(ax, (6.5, 4.0))
    x = np.arange(len(result.names))
    ax.bar(x - 0.2, result.S1, 0.4, yerr=result.S1_conf, capsize=3, label="first order $S_1$")
    ax.bar(x + 0.2, result.ST, 0.4, yerr=result.ST_conf, capsize=3, label="total effect $S_T$")
    ax.set_xticks(x, list(result.names))
    ax.axhline(0.0, color="black", lw=0.8)
    policy = result.policy
    box = policy.get("box_used")
    where = f"±{100 * box:.3g} % box" if box is not None else "box"
    quantity = "assembly indicator" if policy["quantity"] == "indicator" else "normalised total wear"
    ax.set(ylabel="Sobol index [-]", title=f"Sobol indices of the {quantity}, {where}, N={result.n}")
    ax.legend()
    return ax


def plot_tolerance(result, fig=None):
    """Two panels: reduction histograms of the feasible builds per level (dashed: nominal), feasible fraction.

    Parameters
    ----------
    result : linkwear.studies.tolerance.ToleranceResult

    Returns
    -------
    matplotlib Figure
    """
    fig = fig or new_figure((10, 4), layout="constrained")
    left, right = fig.subplots(1, 2)
    red = 100 * result.reduction
    finite = red[result.feasible]
    lo = float(np.percentile(finite, 1)) if finite.size > 1 else 0.0  # near-singular builds: off the axis
    bins = np.linspace(lo, max(finite.max(), lo + 1.0), 40) if finite.size > 1 else 20
    for i, sigma in enumerate(result.sigmas):
        data = red[i][result.feasible[i]]
        below = int((data < lo).sum())
        note = f", {below} below {lo:.0f} % not shown" if below else ""
        left.hist(data, bins=bins, histtype="step", lw=1.5, label=f"σ = {100 * sigma:g} % (n={data.size}{note})")
    left.axvline(100 * result.nominal_reduction, color="black", ls="--", label="nominal")
    left.set(xlabel="total-wear reduction [%]", ylabel="feasible builds", title="feasible builds")
    left.legend(fontsize=8)
    labels = [f"{100 * s:g} %" for s in result.sigmas]
    x = np.arange(len(labels))
    right.bar(x - 0.2, 100 * result.assembles.mean(axis=1), 0.4, color="lightgrey", label="assemble")
    right.bar(x + 0.2, 100 * result.feasible.mean(axis=1), 0.4, color="tab:blue", label="assemble + gait")
    right.set_xticks(x, labels)
    right.set(
        xlabel="σ (per link, fraction of nominal)",
        ylabel="builds [%]",
        ylim=(0, 105),
        title=f"feasible fraction (gait floor {result.floor:g} x baseline)",
    )
    right.legend(fontsize=8, loc="lower center")
    return fig
