"""Figures of the paper reproduced from evaluations: schematic, kinematics, dynamics, designs compared, torque check.

Each figure of the paper has one function here (or, for the studies, in :mod:`figures_optimize` and
:mod:`figures_sensitivity`); every function takes evaluations or study results and returns a matplotlib Figure.
Evaluations must hold traces (``evaluate(..., traces=True)``) and the design drawn is design 0. The animated GIF
of several assembly modes side by side is :func:`animate_modes`.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.patches import Rectangle

from ..files import write_bytes
from ..units import m_to_mm
from . import drawing
from .figures import axes as _axes
from .figures import new_figure

STANCE_SHADE = {"color": "#d62728", "alpha": 0.08, "lw": 0}
HIGHLIGHT = 5
"""Pins highlighted in the force plot (the highest peaks); the rest are grey."""
DESIGN_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple")


# ----------------------------------------------------------------------------------------------- helpers
def _deg(ev) -> np.ndarray:
    return np.degrees(ev.theta)


def _shade_stance(ax, ev, design: int = 0):
    """Shade the stance samples' crank-angle spans (each sample covers its half-steps either side)."""
    deg, stance = _deg(ev), ev.stance[design]
    half = 180.0 / deg.size
    edges = np.flatnonzero(np.diff(np.concatenate([[False], stance, [False]]).astype(int)))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(deg[start] - half, deg[stop - 1] + half, **STANCE_SHADE)


def _angle_axis(ax):
    ax.set_xlabel("crank angle θ [deg]")
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(np.arange(0, 361, 90))
    ax.grid(alpha=0.3)


def _pin_names(ev) -> list:
    return [p.name for p in ev.mechanism.pins]


def _figure(size, ncols=2, nrows=2, **adjust):
    """A figure with fixed margins (no layout engine: a layout pass costs as much as a draw)."""
    fig = new_figure(size)
    grid = fig.subplots(nrows, ncols)
    margins = {"left": 0.1, "right": 0.97, "bottom": 0.08, "top": 0.9, "wspace": 0.45, "hspace": 0.4}
    margins.update(adjust)
    if nrows == 1:
        margins.update(bottom=adjust.get("bottom", 0.12), top=adjust.get("top", 0.82))
    fig.subplots_adjust(**margins)
    return fig, np.atleast_1d(grid).ravel()


def _label(ev) -> str:
    return f"{ev.mechanism.name}, mode '{ev.assembly}'"


# --------------------------------------------------------------------------------------------- schematic
def plot_schematic(ev, ax=None, *, angle_deg: float = 30.0):
    """The linkage with its link names, joints, ground pivots and crank circle (the paper's Fig. 1).

    Parameters
    ----------
    ev : Evaluation with traces
    ax : matplotlib Axes or None (a new figure of :data:`drawing.FIGSIZE`)
    angle_deg : float [deg], the crank angle drawn

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        ax = drawing.new_figure().add_subplot()
    drawing.draw_linkage(ev, 0, drawing.angle_index(ev, angle_deg), ax, labels=True, legend=True)
    ax.set_title("Schematic: " + ax.get_title(), fontsize=9)
    return ax


# -------------------------------------------------------------------------------------------- kinematics
def plot_poses(ev, ax=None, *, poses: int = 8):
    """Several poses of the linkage (thin lines) over the foot path, stance part thick."""
    ax = _axes(ax)
    mech, pos = ev.mechanism, m_to_mm(ev.pos[0])
    index = {name: n for n, name in enumerate(mech.points)}
    for k in drawing.frame_indices(ev.theta.size, poses):
        shade = 0.25 + 0.5 * k / ev.theta.size
        for body in mech.bodies:
            for p, q in body.bars:
                ax.plot(*pos[k, [index[p], index[q]]].T, color=str(shade), lw=0.9)
    foot = m_to_mm(ev.foot[0])
    ax.plot(*np.vstack([foot, foot[:1]]).T, color="tab:blue", lw=1.2, label="foot path")
    stance = np.where(ev.stance[0][:, None], foot, np.nan)
    ax.plot(*stance.T, color="tab:red", lw=3.0, label="stance")
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title=f"poses and foot path ({poses} poses)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    return ax


def plot_stance(ev, ax=None):
    """Foot height over the crank angle, the stance threshold and the stance samples shaded."""
    ax = _axes(ax)
    y = m_to_mm(ev.foot[0][:, 1])
    threshold = y.min() + ev.mechanism.stance_fraction * (y.max() - y.min())
    _shade_stance(ax, ev)
    ax.plot(_deg(ev), y, color="tab:blue", lw=1.5, label="foot height")
    ax.axhline(
        threshold,
        color="tab:red",
        ls="--",
        lw=1,
        label=f"stance threshold (lowest {100 * ev.mechanism.stance_fraction:g} %)",
    )
    ax.set(ylabel="y_F [mm]", title=f"stance and swing: duty {ev.duty[0]:.3f}, step {m_to_mm(ev.step[0]):.1f} mm")
    _angle_axis(ax)
    ax.legend(fontsize=7)
    return ax


def plot_foot_velocity(ev, ax=None):
    """Horizontal and vertical foot velocity over the crank angle, stance shaded."""
    ax = _axes(ax)
    v = ev.foot_vel[0]
    _shade_stance(ax, ev)
    ax.plot(_deg(ev), v[:, 0], color="tab:blue", lw=1.5, label="v_x")
    ax.plot(_deg(ev), v[:, 1], color="tab:orange", lw=1.2, label="v_y")
    ax.axhline(0.0, color="black", lw=0.6)
    ax.set(ylabel="foot velocity [m/s]", title=f"foot velocity: stance ripple {ev.ripple[0]:.4f}")
    _angle_axis(ax)
    ax.legend(fontsize=7)
    return ax


def plot_rotation(ev, ax=None):
    """Relative rotation Δφ per pin per cycle; slip-dominated pins (full turns) in a second colour."""
    ax = _axes(ax)
    names, rot = _pin_names(ev), np.degrees(ev.rotation[0])
    colours = ["tab:orange" if s else "tab:blue" for s in ev.slip_dominated[0]]
    ax.barh(np.arange(len(names)), rot, color=colours)
    ax.set_yticks(np.arange(len(names)), names, fontsize=7)
    ax.invert_yaxis()
    ax.set(xlabel="relative rotation Δφ per cycle [deg]", title="relative rotation per pin")
    ax.legend(
        handles=[
            Rectangle((0, 0), 1, 1, color="tab:orange", label="slip-dominated"),
            Rectangle((0, 0), 1, 1, color="tab:blue", label="load-dominated"),
        ],
        fontsize=7,
        loc="lower right",
    )
    ax.grid(alpha=0.3, axis="x")
    return ax


def figure_kinematics(ev):
    """The paper's Fig. 2: poses and foot path; stance and swing; foot velocity; relative rotation per pin."""
    fig, axes = _figure((11.0, 8.5), left=0.08, wspace=0.35)
    plot_poses(ev, axes[0])
    plot_stance(ev, axes[1])
    plot_foot_velocity(ev, axes[2])
    plot_rotation(ev, axes[3])
    fig.suptitle(f"Kinematics: {_label(ev)}, {ev.theta.size} crank angles")
    return fig


# ---------------------------------------------------------------------------------------------- dynamics
def plot_pin_forces(ev, ax=None, *, highlight: int = HIGHLIGHT):
    """|F| of every pin over the crank angle, stance shaded; the ``highlight`` highest peaks in colour."""
    ax = _axes(ax)
    mag, names = ev.pin_force_mag[0], _pin_names(ev)
    top = set(np.argsort(-ev.peak_force[0])[:highlight].tolist())
    _shade_stance(ax, ev)
    for p, name in enumerate(names):
        if p in top:
            ax.plot(_deg(ev), mag[:, p], lw=1.4, label=f"{name} (peak {ev.peak_force[0, p]:.1f} N)")
        else:
            ax.plot(_deg(ev), mag[:, p], color="0.7", lw=0.8)
    ax.set(ylabel="pin force |F| [N]", title=f"pin reaction forces (grey: the other {len(names) - len(top)})")
    _angle_axis(ax)
    ax.legend(fontsize=6.5)
    return ax


def plot_crank_torque(ev, ax=None):
    """Crank torque over the crank angle (multipliers, and the energy method dashed), stance shaded."""
    ax = _axes(ax)
    _shade_stance(ax, ev)
    ax.plot(_deg(ev), ev.crank_torque[0], color="tab:blue", lw=1.5, label="multipliers")
    ax.plot(_deg(ev), ev.energy_torque[0], color="tab:orange", lw=1.0, ls="--", label="energy method")
    ax.axhline(0.0, color="black", lw=0.6)
    title = f"crank torque: peak {ev.crank_torque_peak[0]:.3f} N m\n∮τdθ = {ev.crank_torque_integral[0]:.1e} N m rad"
    ax.set(ylabel="crank torque [N m]", title=title)
    _angle_axis(ax)
    ax.legend(fontsize=7)
    return ax


def plot_force_ranking(ev, ax=None):
    """Peak and cycle-mean |F| per pin, sorted by the peak."""
    ax = _axes(ax)
    names = _pin_names(ev)
    order = np.argsort(-ev.peak_force[0])
    y = np.arange(len(names))
    ax.barh(y - 0.2, ev.peak_force[0, order], 0.4, label="peak |F|", color="tab:red")
    ax.barh(y + 0.2, ev.mean_force[0, order], 0.4, label="mean |F|", color="tab:blue")
    ax.set_yticks(y, [names[i] for i in order], fontsize=7)
    ax.invert_yaxis()
    ax.set(xlabel="force [N]", title="peak / mean force ranking")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3, axis="x")
    return ax


def plot_wear(ev, ax=None):
    """Archard wear per pin per cycle, mean-force form and exact integral [1e-15 m^3]."""
    ax = _axes(ax)
    names = _pin_names(ev)
    y = np.arange(len(names))
    ax.barh(y - 0.2, 1e15 * ev.wear_mean[0], 0.4, label=f"mean-force (total {1e15 * ev.wear_total_mean[0]:.2f})")
    ax.barh(y + 0.2, 1e15 * ev.wear_exact[0], 0.4, label=f"exact ∮F ds (total {1e15 * ev.wear_total_exact[0]:.2f})")
    ax.set_yticks(y, names, fontsize=7)
    ax.invert_yaxis()
    ax.set(xlabel="wear per cycle [1e-15 m³]", title="Archard wear distribution")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3, axis="x")
    return ax


def figure_dynamics(ev):
    """The paper's Fig. 3: (a) pin forces, stance shaded; (b) crank torque; (c) force ranking; (d) wear."""
    fig, axes = _figure((11.5, 8.5), left=0.13, wspace=0.55)
    plot_pin_forces(ev, axes[0])
    plot_crank_torque(ev, axes[1])
    plot_force_ranking(ev, axes[2])
    plot_wear(ev, axes[3])
    fig.suptitle(f"Dynamics over the gait cycle: {_label(ev)}, {ev.settings.load:g} N stance load")
    return fig


# ------------------------------------------------------------------------------------ designs compared
def plot_foot_paths(designs: dict, ax=None, *, angle_deg: float = 0.0):
    """Foot paths of several designs (label -> Evaluation), each with its linkage at ``angle_deg``."""
    ax = _axes(ax)
    for n, (label, ev) in enumerate(designs.items()):
        colour = DESIGN_COLOURS[n % len(DESIGN_COLOURS)]
        mech, pos = ev.mechanism, m_to_mm(ev.pos[0])
        k = drawing.angle_index(ev, angle_deg)
        index = {name: i for i, name in enumerate(mech.points)}
        for body in mech.bodies:
            for p, q in body.bars:
                ax.plot(*pos[k, [index[p], index[q]]].T, color=colour, lw=1.0, alpha=0.55)
        foot = m_to_mm(ev.foot[0])
        ax.plot(*np.vstack([foot, foot[:1]]).T, color=colour, lw=1.6, label=label)
        ax.plot(*np.where(ev.stance[0][:, None], foot, np.nan).T, color=colour, lw=3.2)
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title=f"foot paths (thick: stance) and linkages at θ = {angle_deg:g}°")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    return ax


def plot_pin_wear(designs: dict, ax=None):
    """Per-pin mean-force wear of several designs, bars side by side, with each design's change vs the first."""
    ax = _axes(ax)
    evs = list(designs.values())
    names = _pin_names(evs[0])
    y = np.arange(len(names))
    width = 0.8 / len(evs)
    base = evs[0].wear_mean[0]
    for n, (label, ev) in enumerate(designs.items()):
        w = ev.wear_mean[0]
        offset = (n - (len(evs) - 1) / 2) * width
        ax.barh(
            y + offset,
            1e15 * w,
            width,
            color=DESIGN_COLOURS[n % len(DESIGN_COLOURS)],
            label=f"{label} (total {1e15 * w.sum():.2f})",
        )
        if n:
            for p in range(len(names)):
                ax.text(1e15 * w[p], y[p] + offset, f" {100 * (w[p] / base[p] - 1):+.0f}%", va="center", fontsize=6)
    ax.set_yticks(y, names, fontsize=7)
    ax.invert_yaxis()
    ax.set(xlabel="wear per cycle [1e-15 m³]", title="per-pin wear (change vs the first design)")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3, axis="x")
    return ax


def figure_comparison(designs: dict):
    """The paper's Fig. 5: foot paths with linkages (left), per-pin wear (right); ``designs``: label -> Evaluation."""
    fig, axes = _figure((12.0, 5.5), ncols=2, nrows=1, left=0.07, wspace=0.4)
    plot_foot_paths(designs, axes[0])
    plot_pin_wear(designs, axes[1])
    first = next(iter(designs.values()))
    fig.suptitle(f"Optimised vs Jansen: {_label(first)}")
    return fig


# ------------------------------------------------------------------------------------------ torque check
def figure_torque_check(verifications: dict):
    """The paper's Fig. 10, extended: crank torque from the multipliers, the energy method and Exudyn.

    Parameters
    ----------
    verifications : dict label -> linkwear.verify.Verification, one panel each; an Evaluation instead (when
        Exudyn is not installed) draws the multiplier and energy-method torques only
    """
    from .figures_verify import plot_verify_torque

    n = len(verifications)
    fig, axes = _figure((5.5 * n, 4.2), ncols=n, nrows=1)
    for ax, (label, result) in zip(axes, verifications.items(), strict=True):
        if not hasattr(result, "torque_exudyn"):
            plot_crank_torque(result, ax)
            ax.set_title(
                f"{label}\nExudyn not installed: multipliers vs energy method {result.energy_check[0]:.1e}", fontsize=9
            )
            continue
        plot_verify_torque(result, ax)
        energy = np.max(np.abs(result.torque_energy - result.torque)) / np.max(np.abs(result.torque))
        ax.set_title(
            f"{label}\nExudyn: max |Δ|/peak {result.torque_max_rel_diff:.1e}; energy method {energy:.1e}", fontsize=9
        )
    first = next(iter(verifications.values()))
    steps = getattr(getattr(first, "grid", None), "steps_per_cycle", None)
    name = first.mechanism if isinstance(first.mechanism, str) else first.mechanism.name
    fig.suptitle(
        f"Torque cross-check: {name}, mode '{first.assembly}'"
        + (f", {steps} Exudyn steps per revolution" if steps else "")
    )
    return fig


# -------------------------------------------------------------------------------------- studies, grouped
def figure_sensitivity(envelope, elasticity):
    """The paper's Fig. 6: the speed x load envelope (left) and the elasticities (right)."""
    from .figures_sensitivity import plot_elasticity, plot_envelope

    fig, axes = _figure((12.0, 4.8), ncols=2, nrows=1)
    plot_envelope(envelope, axes[0])
    plot_elasticity(elasticity, axes[1])
    return fig


def figure_sobol(results: dict):
    """The paper's Fig. 7, one panel per analysis (label -> linkwear.studies.sensitivity.SobolResult)."""
    from .figures_sensitivity import plot_sobol

    n = len(results)
    fig, axes = _figure((6.5 * n, 4.2), ncols=n, nrows=1)
    for ax, (label, result) in zip(axes, results.items(), strict=True):
        plot_sobol(result, ax)
        ax.set_title(f"{label}\n{ax.get_title()}", fontsize=9)
    return fig


# --------------------------------------------------------------------------------------------- animation
def animate_modes(evs: dict, path, *, frames: int = 72, fps: int = 12, dpi: int = 100):
    """Write a GIF of one crank revolution of several evaluations side by side (label -> Evaluation), atomically.

    Each panel is :func:`linkwear.report.drawing.render_frames` of one evaluation (design 0); the panels of a frame
    show the same crank-angle sample.

    Parameters
    ----------
    evs : dict label -> Evaluation with traces, all on the same crank-angle grid
    path : str or Path
    frames : int >= 2, frames per revolution
    fps : int >= 1
    dpi : int >= 1, of each panel (:data:`linkwear.report.drawing.FIGSIZE` inches)

    Returns
    -------
    path
    """
    from PIL import Image

    strips = [drawing.render_frames(ev, frames=frames, dpi=dpi, labels=False) for ev in evs.values()]
    images = []
    for parts in zip(*strips, strict=True):
        frame = Image.new("RGB", (sum(p.width for p in parts), max(p.height for p in parts)), "white")
        x = 0
        for part in parts:
            frame.paste(part.convert("RGB"), (x, 0))
            x += part.width
        images.append(frame)
    palette = images[0].quantize(colors=255, method=Image.Quantize.FASTOCTREE)
    quantized = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    buffer = io.BytesIO()
    quantized[0].save(
        buffer, format="GIF", save_all=True, append_images=quantized[1:], duration=int(1000 / fps), loop=0
    )
    write_bytes(path, buffer.getvalue())
    return path
