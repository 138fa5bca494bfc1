"""The explorer's plot data: plain dicts of lists for the page's data sources, from a :class:`~.model.View`."""

from __future__ import annotations

import numpy as np

from .model import View


def angle_index(view: View, angle_deg: float) -> int:
    """The grid index of the crank angle nearest ``angle_deg`` [deg]."""
    n = view.theta_deg.size
    return int(round(float(angle_deg) % 360.0 / 360.0 * n)) % n


def bars(view: View, k: int) -> dict:
    """Every bar of every leg at angle index ``k``: ``xs``/``ys`` lists of two points [mm]."""
    xs, ys = [], []
    for pose in view.poses:
        at = pose.pos_mm[k]
        for a, b in pose.segments:
            xs.append([float(at[a, 0]), float(at[b, 0])])
            ys.append([float(at[a, 1]), float(at[b, 1])])
    return {"xs": xs, "ys": ys}


def points(view: View, k: int) -> dict:
    """Every joint of every leg at angle index ``k`` [mm]."""
    at = np.concatenate([pose.pos_mm[k] for pose in view.poses])
    return {"x": at[:, 0], "y": at[:, 1]}


def foot_paths(view: View) -> dict:
    """Each leg's foot path over the cycle, closed [mm]."""
    xs, ys = [], []
    for pose in view.poses:
        path = pose.pos_mm[:, pose.foot]
        xs.append(np.append(path[:, 0], path[0, 0]))
        ys.append(np.append(path[:, 1], path[0, 1]))
    return {"xs": xs, "ys": ys}


def stance_points(view: View) -> dict:
    """The foot positions in stance [mm]."""
    at = np.concatenate([pose.pos_mm[pose.stance, pose.foot] for pose in view.poses]).reshape(-1, 2)
    return {"x": at[:, 0], "y": at[:, 1]}


def cycle_columns(view: View) -> dict:
    """The crank angle ``x`` [deg] and one column ``p0``, ``p1``, ... per pin of its force magnitude [N]."""
    out = {"x": view.theta_deg}
    out.update({f"p{k}": view.pin_force_N[:, k] for k in range(view.pin_force_N.shape[1])})
    return out


def failure_spans(view: View) -> list:
    """The failing crank-angle ranges as at most two (from, to) spans within [0, 360) deg."""
    spans = []
    for a, b in (view.failure or {}).get("angles_deg", [])[:1]:
        if a <= b:
            spans.append((float(a), float(b)))
        else:  # the range crosses 0 deg
            spans += [(float(a), 360.0), (0.0, float(b))]
    return spans[:2]


def failure_wedges(good: View | None, bad: View) -> dict:
    """Wedges at the crank pivot of the last good drawing over the failing crank-angle ranges."""
    out = {"x": [], "y": [], "start": [], "end": []}
    if good is None or not good.poses:
        return out
    pose = good.poses[0]
    x, y = pose.pos_mm[0, pose.crank]
    for a, b in (bad.failure or {}).get("angles_deg", []):
        out["x"].append(float(x))
        out["y"].append(float(y))
        out["start"].append(float(a))
        out["end"].append(float(b))
    return out


def short_failure(view: View) -> str:
    """The drawing's note: the failing step and its crank-angle ranges."""
    report = view.failure or {}
    ranges = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in report.get("angles_deg", []))
    step = report.get("step", "?")
    return f"does not assemble: step {step} fails at {ranges} deg (drawn: the last good design)"


def metrics_columns(view: View | None, baseline: View | None) -> dict:
    """The gait metrics, one row each from the top: ``name``, the design's ``value``, the baseline's ``ghost``."""
    if view is None:
        return {"y": [], "name": [], "value": [], "ghost": []}
    base = dict(baseline.metrics) if baseline is not None and baseline.ok else {}
    names = [name for name, _ in view.metrics]
    return {
        "y": [9.0 - n for n in range(len(names))],
        "name": names,
        "value": [value for _, value in view.metrics],
        "ghost": [base.get(name, "") for name in names],
    }


def fitted(current: tuple, lo: float, hi: float, *, pad: float = 0.08, fill: float = 0.6) -> tuple | None:
    """A plot range for data in [lo, hi]: None (keep ``current``) while the data stay inside it and fill at least
    ``fill`` of it, else the data's span with ``pad`` of it on each side. Keeping the range keeps the axes, so
    a small change repaints the lines only."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return None
    span = max(hi - lo, 1e-12 + 1e-9 * max(abs(lo), abs(hi)))
    start, end = current
    inside = start is not None and end is not None and start <= lo and hi <= end
    if inside and span >= fill * (end - start):
        return None
    return lo - pad * span, hi + pad * span


def square(x_lo: float, x_hi: float, y_lo: float, y_hi: float, aspect: float) -> tuple:
    """Bounds around a box with equal scales on x and y for a frame ``aspect`` = width / height."""
    cx, cy = (x_lo + x_hi) / 2, (y_lo + y_hi) / 2
    w, h = x_hi - x_lo, y_hi - y_lo
    w, h = max(w, h * aspect), max(h, w / aspect)
    return (cx - w / 2, cx + w / 2), (cy - h / 2, cy + h / 2)


def extent(views) -> tuple:
    """``(x_lo, x_hi, y_lo, y_hi)`` [mm] of every point of every pose of ``views`` over the cycle."""
    pts = np.concatenate([pose.pos_mm.reshape(-1, 2) for v in views if v is not None and v.ok for pose in v.poses])
    pts = pts[np.isfinite(pts).all(axis=1)]
    return float(pts[:, 0].min()), float(pts[:, 0].max()), float(pts[:, 1].min()), float(pts[:, 1].max())
