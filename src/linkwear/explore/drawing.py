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
    return f"does not assemble: step {step} fails at crank angles {ranges} deg (drawn: the last good design)"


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
