"""The explorer's model: a design, its evaluation as plain arrays for the views, and the page's query string.

Nothing here knows the web framework. A :class:`Subject` is what the app explores (a leg mechanism or a walker);
:meth:`Subject.view` evaluates one :class:`Design` and returns a :class:`View` (mm, N, N m, mm^3, degrees), or a
view with ``ok`` False that names the failing step and its crank-angle ranges. Values typed into the page are
checked by :func:`parse_number` and :meth:`Subject.check`, which raise :class:`~linkwear.errors.InvalidInputError`
with a one-line message (shown inline; never a traceback).
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass, field
from urllib.parse import parse_qsl, urlencode

import numpy as np

from ..errors import InvalidInputError, LinkwearError, assembly_failure_text
from ..evaluate import MAX_LOAD_N, SPEED_RANGE_REV_S, Settings, evaluate
from ..units import rev_s_to_rad_s

WEAR_FORMAT = "{:.4e}"
"""How the page shows the total wear [mm^3]: five significant figures (the browser test compares at these)."""

LENGTH_SPAN = (0.5, 1.6)
"""A length slider's range, as fractions of the starting length (a typed value outside it widens the slider)."""

LOAD_SLIDER_MAX_N = 200.0
"""The load slider's end [N] (the number field accepts up to :data:`linkwear.evaluate.MAX_LOAD_N`)."""


@dataclass(frozen=True)
class Design:
    """One design as the page shows it: link lengths [mm] in the mechanism's order, mode, speed, load."""

    lengths_mm: tuple
    assembly: str
    speed_rev_s: float
    load_N: float

    def replace(self, **changes) -> Design:
        return dataclasses.replace(self, **changes)

    def with_length(self, index: int, value_mm: float) -> Design:
        lengths = list(self.lengths_mm)
        lengths[index] = float(value_mm)
        return self.replace(lengths_mm=tuple(lengths))


@dataclass(frozen=True)
class Pose:
    """One leg's points at every crank angle: ``pos_mm`` (n_theta, n_point, 2) [mm], ``segments`` (n_seg, 2) point
    indices of the bars, ``foot`` the foot point's index, ``stance`` (n_theta,) bool, ``crank`` the crank's
    ground pivot index."""

    pos_mm: np.ndarray
    segments: np.ndarray
    foot: int
    stance: np.ndarray
    crank: int
    points: tuple


@dataclass(frozen=True)
class View:
    """What the page draws for one design.

    ``pin_force_N`` (n_theta, n_line) [N] is every pin's force magnitude for a leg, and each leg's largest pin
    force for a walker (whose ``wear_mm3`` still has every pin). ``ok`` False: ``message`` names the failing
    step and ``failure`` is the report of :meth:`linkwear.evaluate.Evaluation.failure` (``angles_deg`` its
    crank-angle ranges)."""

    design: Design
    ok: bool
    message: str = ""
    failure: dict | None = None
    theta_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))
    poses: tuple = ()
    pin_names: tuple = ()  # of the wear bars
    pin_force_N: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    wear_mm3: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_Nm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    metrics: tuple = ()
    total_wear_mm3: float = math.nan

    @property
    def total_wear_text(self) -> str:
        return WEAR_FORMAT.format(self.total_wear_mm3) if self.ok else "-"


def parse_number(label: str, text, *, low: float, high: float = math.inf, unit: str = "mm", open_low=True) -> float:
    """The number typed in a field, checked: finite, above ``low`` (or at it, ``open_low`` False), at most ``high``.

    Raises
    ------
    InvalidInputError
        One line naming the field, the value and the reason (for an empty field, text, NaN, or out of range).
    """
    raw = "" if text is None else str(text).strip()
    if not raw:
        raise InvalidInputError(f"{label}: the field is empty; type a number [{unit}].")
    try:
        value = float(raw)
    except ValueError:
        raise InvalidInputError(f"{label}: {raw!r} is not a number [{unit}].") from None
    if not math.isfinite(value):
        raise InvalidInputError(f"{label}: {raw!r} is not a finite number [{unit}].")
    if value < low or (open_low and value == low) or value > high:
        span = f"{'(' if open_low else '['}{low:g}, {high:g}]" if math.isfinite(high) else f"> {low:g}"
        if not math.isfinite(high) and not open_low:
            span = f">= {low:g}"
        raise InvalidInputError(f"{label}: {value:g} {unit} is out of range; it must be {span} {unit}.")
    return value


def _segments(mech) -> tuple:
    """The bars of a mechanism as point-index pairs, (n_seg, 2) int, and the point names."""
    points = tuple(mech.points)
    index = {name: n for n, name in enumerate(points)}
    pairs = [(index[a], index[b]) for body in mech.bodies for a, b in body.bars if a in index and b in index]
    return np.array(pairs, dtype=int).reshape(-1, 2), points


def _pose(ev) -> Pose:
    mech = ev.mechanism
    segments, points = _segments(mech)
    crank = mech.bodies[mech.crank_body].name
    pivot = next((p.point for p in mech.pins if set(p.bodies) == {crank, "ground"}), points[0])
    return Pose(
        pos_mm=ev.pos[0] * 1e3,
        segments=segments,
        foot=points.index(mech.foot_point),
        stance=np.asarray(ev.stance[0], dtype=bool),
        crank=points.index(pivot),
        points=points,
    )


class Subject:
    """What the app explores: a leg mechanism (``kind`` ``"leg"``) or a walker (``"walker"``).

    Parameters
    ----------
    mechanism : Mechanism, or None for a walker
    walker : Walker, or None
    angles : crank angles per revolution (default: 361 for a leg, as ``linkwear evaluate``; 360 for a walker)
    """

    def __init__(self, mechanism=None, walker=None, *, angles: int | None = None):
        if (mechanism is None) == (walker is None):
            raise InvalidInputError("The explorer takes one mechanism or one walker.")
        self.walker = walker
        self.mechanism = mechanism if walker is None else walker.legs[0].mechanism
        self.kind = "leg" if walker is None else "walker"
        self.angles = angles or (361 if walker is None else _walker_angles())
        self.name = (walker or mechanism).name
        self.length_names = tuple(self.mechanism.length_names)
        self.assemblies = tuple(self.mechanism.assemblies) if walker is None else (walker.legs[0].assembly,)
        self.method = "dense"
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ designs
    def start(self, lengths_m=None, *, assembly=None, speed_rev_s=None, load_N=20.0) -> Design:
        """The starting design: the given lengths [m] (default: the mechanism's, or the walker's first leg's)."""
        if lengths_m is None:
            lengths_m = self.mechanism.lengths({}) if self.walker is None else self.walker.legs[0].lengths
        mode = self.assemblies[0] if self.walker is not None else self.mechanism.assembly(assembly).name
        speed = speed_rev_s if speed_rev_s is not None else (self.walker.speed_rev_s if self.walker else 1.0)
        design = Design(tuple(float(v) * 1e3 for v in np.ravel(lengths_m)), mode, float(speed), float(load_N))
        return self.check(design)

    def check(self, design: Design) -> Design:
        """``design`` if every value is acceptable; else InvalidInputError naming the first bad field."""
        if len(design.lengths_mm) != len(self.length_names):
            raise InvalidInputError(f"A design of {self.name!r} has {len(self.length_names)} lengths.")
        for name, value in zip(self.length_names, design.lengths_mm, strict=True):
            parse_number(f"length {name}", value, low=0.0)
        if design.assembly not in self.assemblies:
            raise InvalidInputError(f"assembly: {design.assembly!r} is not one of {', '.join(self.assemblies)}.")
        lo, hi = SPEED_RANGE_REV_S
        parse_number("crank speed", design.speed_rev_s, low=lo, high=hi, unit="rev/s", open_low=False)
        parse_number("load", design.load_N, low=0.0, high=MAX_LOAD_N, unit="N", open_low=False)
        return design

    def settings(self, design: Design, method: str | None = None) -> Settings:
        return Settings(
            angles=self.angles,
            omega=rev_s_to_rad_s(design.speed_rev_s),
            load=design.load_N,
            method=method or self.method,
        )

    # ------------------------------------------------------------------ views
    def view(self, design: Design, method: str | None = None) -> View:
        """Evaluate ``design`` (checked first) and return what the page draws (``method``: default
        :attr:`method`, the dense path until :meth:`warm_fast` has switched it)."""
        design = self.check(design)
        lengths = np.array(design.lengths_mm) * 1e-3
        settings = self.settings(design, method)
        if method is None:
            with self._lock:
                return self._view(design, lengths, settings)
        return self._view(design, lengths, settings)

    def _view(self, design, lengths, settings) -> View:
        if self.walker is None:
            return self._leg_view(design, lengths, settings)
        return self._walker_view(design, lengths, settings)

    def _leg_view(self, design: Design, lengths, settings) -> View:
        from ..records import evaluation_record

        ev = evaluate(self.mechanism, lengths[None], assembly=design.assembly, settings=settings)
        if not ev.assembles[0]:
            report = ev.failure(0)
            text = assembly_failure_text(self.mechanism.name, ev.assembly, report)
            return View(design, False, message=text, failure=report)
        record = evaluation_record(ev)
        pins = tuple(p.name for p in self.mechanism.pins)
        return View(
            design,
            True,
            theta_deg=np.degrees(ev.theta),
            poses=(_pose(ev),),
            pin_names=pins,
            pin_force_N=ev.pin_force_mag[0],
            wear_mm3=ev.wear_mean[0] * 1e9,
            torque_Nm=ev.crank_torque[0],
            metrics=_leg_metrics(record),
            total_wear_mm3=record["wear_total_mean_m3"] * 1e9,
        )

    def _walker_view(self, design: Design, lengths, settings) -> View:
        from ..evaluate_walker import evaluate_walker, machine_summary

        wev = evaluate_walker(self.walker, lengths[None], settings=settings)
        if not wev.assembles[0]:
            bad = next(ev for ev in wev.legs if not ev.assembles[0])
            report = bad.failure(0)
            text = assembly_failure_text(self.mechanism.name, bad.assembly, report)
            return View(design, False, message=text, failure=report)
        summary = {k: float(np.asarray(v)[0]) for k, v in machine_summary(wev).items()}
        names = [f"L{g.legs[0] + 1} {p.name}" for g in wev.groups for p in wev.legs[0].mechanism.pins]
        return View(
            design,
            True,
            theta_deg=np.degrees(wev.theta),
            poses=tuple(_pose(ev) for ev in wev.legs),
            pin_names=tuple(names),
            pin_force_N=np.stack([ev.pin_force_mag[0].max(axis=1) for ev in wev.legs], axis=1),
            wear_mm3=np.concatenate([ev.wear_mean[0] for ev in wev.legs]) * 1e9,
            torque_Nm=wev.crank_torque[0],
            metrics=_walker_metrics(summary),
            total_wear_mm3=summary["machine_wear_total"] * 1e9,
        )

    def warm_fast(self) -> bool:
        """Compile the fast path and switch to it if it gives the dense path's numbers for the start design.

        Run in a background thread: the first views come from the dense path, which needs no compile; once
        compiled, the fast path gives the same numbers (to 1e-9 relative, ``tests/test_fast.py``) in a fraction
        of the time. A mechanism the fast path does not run (sliders, too many bodies) stays on the dense path.
        """
        from .. import fast

        if not fast.AVAILABLE:
            return False
        design = self.start()
        try:
            dense = self.view(design, "dense")
            quick = self.view(design, "fast")
        except (LinkwearError, ValueError, TypeError):
            quick = None
        agree = quick is not None and dense.ok and quick.ok
        agree = agree and math.isclose(quick.total_wear_mm3, dense.total_wear_mm3, rel_tol=1e-9)
        agree = agree and np.allclose(quick.pin_force_N, dense.pin_force_N, rtol=1e-7, atol=1e-9)
        with self._lock:
            self.method = "fast" if agree else "dense"
        return agree


def _walker_angles() -> int:
    from ..evaluate_walker import WALKER_ANGLES

    return WALKER_ANGLES


def _leg_metrics(record: dict) -> tuple:
    """(label, value text) rows of a leg's gait metrics and totals, from its ``evaluate --json`` record."""
    gait = record["gait"]
    return (
        ("step [mm]", f"{gait['step_mm']:.2f}"),
        ("clearance [mm]", f"{gait['clearance_mm']:.2f}"),
        ("duty [-]", f"{gait['duty']:.3f}"),
        ("flatness [-]", f"{gait['flatness']:.4f}"),
        ("ripple [-]", f"{gait['ripple']:.3f}"),
        ("total wear [mm^3]", WEAR_FORMAT.format(record["wear_total_mean_m3"] * 1e9)),
        ("crank torque peak [N m]", f"{record['crank_torque_peak_Nm']:.4f}"),
        ("min transmission [deg]", f"{record['transmission_angle_min_deg']:.1f}"),
        ("assembly margin [-]", f"{record['assembly_margin']:.4f}"),
    )


def _walker_metrics(summary: dict) -> tuple:
    """(label, value text) rows of a walker's machine summary."""
    return (
        ("walking speed [mm/s]", f"{summary['walking_speed'] * 1e3:.1f}"),
        ("feet in contact", f"{summary['feet_in_contact_min']:.0f}-{summary['feet_in_contact_max']:.0f}"),
        ("body bob [mm]", f"{summary['body_bob'] * 1e3:.2f}"),
        ("foot slip [mm]", f"{summary['foot_slip'] * 1e3:.2f}"),
        ("total wear [mm^3]", WEAR_FORMAT.format(summary["machine_wear_total"] * 1e9)),
        ("worst pin wear [mm^3]", WEAR_FORMAT.format(summary["worst_pin_wear"] * 1e9)),
        ("shaft torque peak [N m]", f"{summary['machine_torque_peak']:.4f}"),
        ("motor power peak [W]", f"{summary['motor_power_peak']:.3f}"),
        ("flywheel [kg m^2]", f"{summary['flywheel_inertia']:.3g}"),
    )


# ---------------------------------------------------------------------------------------------- the URL
def to_query(subject: Subject, design: Design) -> str:
    """The page's query string for ``design``: ``mechanism``, ``assembly``, ``speed``, ``load`` and NAME=MM."""
    items = [("mechanism", subject.name), ("assembly", design.assembly)]
    items += [("speed", f"{design.speed_rev_s:.6g}"), ("load", f"{design.load_N:.6g}")]
    items += [(n, f"{v:.10g}") for n, v in zip(subject.length_names, design.lengths_mm, strict=True)]
    return urlencode(items)


def from_query(subject: Subject, start: Design, arguments: dict) -> Design:
    """The design a page's query (``{name: [bytes or str, ...]}``, as the server parses it) asks for.

    Unknown names are refused; a link for another mechanism is refused; every value is checked (InvalidInputError)."""
    values = {}
    for key, raw in arguments.items():
        item = raw[-1] if isinstance(raw, (list, tuple)) else raw
        values[str(key)] = item.decode("utf-8", "replace") if isinstance(item, bytes) else str(item)
    if values.get("mechanism", subject.name) != subject.name:
        raise InvalidInputError(f"link: it is for {values['mechanism']!r}; this explorer shows {subject.name!r}.")
    known = {"mechanism", "assembly", "speed", "load", *subject.length_names}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InvalidInputError(f"link: {unknown[0]!r} is not a setting of {subject.name!r}.")
    lengths = tuple(
        parse_number(f"length {n}", values[n], low=0.0) if n in values else v
        for n, v in zip(subject.length_names, start.lengths_mm, strict=True)
    )
    design = start.replace(
        lengths_mm=lengths,
        assembly=values.get("assembly", start.assembly),
        speed_rev_s=float(parse_number("crank speed", values.get("speed", start.speed_rev_s), low=0.0, unit="rev/s")),
        load_N=float(parse_number("load", values.get("load", start.load_N), low=0.0, unit="N", open_low=False)),
    )
    return subject.check(design)


def parse_query_string(text: str) -> dict:
    """A query string (``a=1&b=2``) as ``{name: [value]}``."""
    out: dict = {}
    for k, v in parse_qsl(text, keep_blank_values=True):
        out.setdefault(k, []).append(v)
    return out


def speed_slider_range() -> tuple:
    """The crank-speed slider's range [rev/s]."""
    lo, hi = SPEED_RANGE_REV_S
    return max(lo, 0.05), min(hi, 5.0)
