"""Plain-data records (JSON-ready dicts) of evaluations, with the unit in every key."""

from __future__ import annotations

import math

import numpy as np

from ..evaluate import Evaluation
from ..units import m_to_mm


def evaluation_record(ev: Evaluation, design: int = 0) -> dict:
    """One design's evaluation as a JSON-ready dict (the ``linkwear evaluate --json`` contract).

    Keys: ``mechanism``, ``assembly``, ``angles``, ``assembles``, ``lengths_mm``, ``settings``, and, for a
    design that assembles, ``gait``, ``pins``, the top-level totals and checks, and ``singular`` (with
    ``singular_reason`` when True: see :attr:`Evaluation.singular`); for one that does not, ``failure`` (first
    failing step, its angle ranges in degrees, and the margin; ``between_grid`` when it fails only between the
    grid angles).

    Strict JSON: a number that is not finite is ``null``, and ``null_reasons`` maps its key path (e.g.
    ``"cond_max"``, ``"pins[3].peak_force_N"``) to why.
    """
    record = _record(ev, design)
    reasons = {}
    if "cond_max" in record and ev.settings.method == "fast" and not np.isfinite(record["cond_max"]):
        reasons["cond_max"] = "not computed on the fast path, whose pivot test found every angle well-conditioned"
    record = _strict(record, "", reasons)
    if reasons:
        record["null_reasons"] = reasons
    return record


def _strict(value, path, reasons):
    """``value`` with every non-finite float replaced by None, its path and reason added to ``reasons``."""
    if isinstance(value, dict):
        return {k: _strict(v, f"{path}.{k}" if path else k, reasons) for k, v in value.items()}
    if isinstance(value, list):
        return [_strict(v, f"{path}[{n}]", reasons) for n, v in enumerate(value)]
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        reasons.setdefault(path, "not a number (the computation gave NaN)" if math.isnan(value)
                           else f"not finite (the computation overflowed to {float(value)})")  # fmt: skip
        return None
    return value


def _record(ev: Evaluation, design: int) -> dict:
    s = ev.settings
    record = {
        "mechanism": ev.mechanism.name,
        "source": ev.mechanism.source,
        "assembly": ev.assembly,
        "angles": int(s.angles),
        "assembles": bool(ev.assembles[design]),
        "lengths_mm": ev.lengths_mm(design),
        "settings": {k: v for k, v in s.record().items() if k != "angles"},
        "assembly_margin": float(ev.margin[design]),
    }
    if not ev.assembles[design]:
        record["failure"] = ev.failure(design)
        return record
    record["gait"] = {
        "duty": float(ev.duty[design]),
        "step_mm": float(m_to_mm(ev.step[design])),
        "clearance_mm": float(m_to_mm(ev.clearance[design])),
        "flatness": float(ev.flatness[design]),
        "ripple": float(ev.ripple[design]),
    }
    record["pins"] = [
        {
            "name": pin.name,
            "point": pin.point,
            "bodies": list(pin.bodies),
            "rotation_rad": float(ev.rotation[design, p]),
            "net_turns": int(ev.net_turns[design, p]),
            "regime": "slip-dominated" if ev.slip_dominated[design, p] else "load-dominated",
            "mean_force_N": float(ev.mean_force[design, p]),
            "peak_force_N": float(ev.peak_force[design, p]),
            "wear_mean_m3": float(ev.wear_mean[design, p]),
            "wear_exact_m3": float(ev.wear_exact[design, p]),
        }
        for p, pin in enumerate(ev.mechanism.pins)
    ]
    record.update(
        {
            "wear_total_mean_m3": float(ev.wear_total_mean[design]),
            "wear_total_exact_m3": float(ev.wear_total_exact[design]),
            "crank_wear_share": float(ev.crank_share[design]),
            "crank_torque_peak_Nm": float(ev.crank_torque_peak[design]),
            "crank_torque_max_Nm": float(ev.crank_torque_max[design]),
            "crank_torque_min_Nm": float(ev.crank_torque_min[design]),
            "crank_torque_cycle_integral_Nm_rad": float(ev.crank_torque_integral[design]),
            "energy_check_max_rel_diff": float(ev.energy_check[design]),
            "power_balance_residual": float(ev.power_residual[design]),
            "newton_euler_residual": float(ev.newton_euler_residual[design]),
            "cond_max": float(ev.cond_max[design]),
            "ill_conditioned_angles": int(ev.n_ill[design]),
            "singular": bool(ev.singular[design]),
        }
    )
    if record["singular"]:
        record["singular_reason"] = (
            f"{int(ev.n_ill[design])} crank angle(s) with cond(Phi_q^T) above {ev.settings.cond_threshold:g}: the "
            "linkage is at or near a lock-up there, and its forces, torque and wear are not meaningful numbers"
            if ev.n_ill[design] > 0 else "some reported numbers are not finite"
        )
    return record
