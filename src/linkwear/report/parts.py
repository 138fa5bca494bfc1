"""Parts for fabrication: every link of a design (or of a whole walker) as a flat part laid out on one sheet.

A moving body with bars becomes one part: the convex hull of its points grown by half the bar width, so a
two-point link is a bar with rounded ends and a body of three or more points (a rigid triangle) a plate with
rounded corners. It has a hole at every point where a pin or a slider joins it (hole distance = link length);
a point that carries no joint (a foot point) is a corner of the plate, not a hole. The pose is the design's at
crank angle 0, after checking that it assembles at every crank angle of :data:`CHECK_ANGLES`.

- **Frame.** The ground is one separate part named ``frame``: a plate over every ground pin (a walker's: every
  leg's, in frame coordinates, coincident holes merged). How many frame plates a machine needs depends on how its
  legs stack along the shaft, which no description says: the parts list counts one.
- **Sliders.** A slider block (a body with one point) becomes a disc of diameter ``bar_width`` with its pin hole,
  to ride in a slot of that width. The guide's slot or rail is not drawn; the parts list names the guide.
- **Counts.** A walker's legs give the same part once with a count: the same mechanism and body with the same
  distances between its points (a left leg's plate is the right one's turned over).
- **Layout** (:func:`layout`): each part turned to its smallest bounding rectangle (long side along x), then
  shelf packing: parts sorted by height, placed left to right in rows ("shelves") of the sheet's width, a new
  row above when one is full, ``gap`` between all bounding rectangles. Bounding rectangles never overlap, so
  neither do the parts.

Everything here is SI (metres); the writers (:mod:`linkwear.report.parts_files`) turn it into mm at the file's
edge. Pure functions: no files are read or written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import validate
from ..errors import AssemblyError, InvalidInputError, assembly_failure_text
from ..kinematics import crank_angles, failure_report, solve
from ..mechanism import GROUND, Mechanism
from ..units import m_to_mm, mm_to_m

CHECK_ANGLES = 361
"""Crank angles at which a design must assemble before it is exported."""
MERGE_TOL = 1e-9
"""Distances [m] closer than this are the same (merged holes, identical parts)."""


@dataclass(frozen=True)
class PartOptions:
    """How parts are cut (SI): ``bar_width`` [m] (also the corner diameter), ``hole`` diameter [m],
    ``thickness`` [m], ``material`` (text for the parts list), ``frame`` (export the frame part)."""

    bar_width: float = mm_to_m(12.0)
    hole: float = mm_to_m(4.0)
    thickness: float = mm_to_m(6.0)
    material: str = "plywood 6 mm"
    frame: bool = True


@dataclass(frozen=True)
class Part:
    """One part, in its own coordinates: its bounding rectangle is [0, width] x [0, height].

    Attributes
    ----------
    name : str, the label cut on it (unique within an export)
    kind : str, ``"bar"`` (two points), ``"plate"`` (three or more), ``"disc"`` (a slider block), ``"frame"``
    count : int, how many the machine needs
    corners : ndarray, shape (n_corner, 2) [m], the convex hull of the body's points, counter-clockwise
    radius : float [m], the outline is ``corners`` grown by this (half the bar width)
    holes : ndarray, shape (n_hole, 2) [m], hole centres; ``hole_names`` their points' names
    hole : float [m], hole diameter
    source : str, what it is made from (``mechanism.body``); ``notes`` for the parts list
    """

    name: str
    kind: str
    count: int
    corners: np.ndarray
    radius: float
    holes: np.ndarray
    hole_names: tuple
    hole: float
    source: str
    notes: str = ""

    @property
    def width(self) -> float:
        return float(np.max(self.corners[:, 0]) + self.radius)

    @property
    def height(self) -> float:
        return float(np.max(self.corners[:, 1]) + self.radius)

    def hole_distances(self) -> list:
        """``[(name_i, name_j, distance [m])]`` for every pair of holes i < j."""
        n = len(self.hole_names)
        return [
            (self.hole_names[i], self.hole_names[j], float(np.linalg.norm(self.holes[i] - self.holes[j])))
            for i in range(n)
            for j in range(i + 1, n)
        ]


@dataclass(frozen=True)
class Sheet:
    """Parts laid out on one sheet: copy ``k`` of ``parts[placements[k][0]]`` has its bounding rectangle's lower
    left corner at ``placements[k][1:]`` [m]; the sheet is [0, width] x [0, height] [m]."""

    name: str
    parts: tuple
    placements: tuple
    width: float
    height: float
    options: PartOptions


# ------------------------------------------------------------------------------------------- options
def part_options(*, bar_width_mm=12.0, hole_mm=4.0, thickness_mm=6.0, material="plywood 6 mm", frame=True):
    """Checked :class:`PartOptions` from the mm values a user gives."""
    bar = validate.positive("bar_width_mm", bar_width_mm, unit="mm")
    hole = validate.positive("hole_mm", hole_mm, unit="mm")
    thick = validate.positive("thickness_mm", thickness_mm, unit="mm")
    if hole >= bar:
        validate.fail("hole_mm", f"less than the bar width ({bar:g} mm) [mm]", hole_mm, "a hole must leave material")
    text = material if isinstance(material, str) else None
    if text is None or not text.strip() or len(text) > 64 or not text.isprintable():
        validate.fail("material", "a printable text of 1 to 64 characters", material)
    if not isinstance(frame, bool):
        validate.fail("frame", "True or False", frame)
    return PartOptions(mm_to_m(bar), mm_to_m(hole), mm_to_m(thick), text.strip(), frame)


# ------------------------------------------------------------------------------------------- geometry
def hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of points, shape (n, 2) -> (n_corner, 2), counter-clockwise (monotone chain); points closer
    than :data:`MERGE_TOL` are one; one or two points are returned as they are."""
    unique = []
    for p in np.asarray(points, dtype=float):
        if all(np.linalg.norm(p - q) > MERGE_TOL for q in unique):
            unique.append(p)
    pts = sorted(map(tuple, unique))
    if len(pts) <= 2:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def chain(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(chain(pts) + chain(pts[::-1]), dtype=float)


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def upright(corners: np.ndarray, holes: np.ndarray, radius: float) -> tuple:
    """Turn and shift a part to its smallest bounding rectangle, long side along x, lower left corner at 0.

    The smallest rectangle has a side along a hull edge; of equal areas the first edge's is taken."""
    best = None
    n = len(corners)
    for i in range(max(n, 1)):
        edge = corners[(i + 1) % n] - corners[i] if n > 1 else np.array([1.0, 0.0])
        turn = _rotation(-math.atan2(edge[1], edge[0]))
        c = corners @ turn.T
        size = np.ptp(c, axis=0) + 2 * radius
        if best is None or size[0] * size[1] < best[0] - MERGE_TOL**2:
            best = (size[0] * size[1], turn, size)
    _, turn, size = best
    if size[1] > size[0]:
        turn = _rotation(math.pi / 2) @ turn
    c, h = corners @ turn.T, holes @ turn.T
    low = c.min(axis=0) - radius
    return c - low, h - low


# ------------------------------------------------------------------------------------------- one design
def pose(mechanism: Mechanism, lengths, assembly: str | None = None) -> dict:
    """Every point at crank angle 0 [m], ``{name: (2,) array}``, after checking the design assembles.

    Raises
    ------
    AssemblyError
        if it fails at any of :data:`CHECK_ANGLES` crank angles (the failing step named).
    """
    mode = mechanism.assembly(assembly).name
    row = np.asarray(lengths, dtype=float).reshape(1, -1)
    if row.shape[1] != mechanism.n_lengths or not np.all(np.isfinite(row)) or np.any(row <= 0):
        raise InvalidInputError(
            f"The 'lengths' argument must hold {mechanism.n_lengths} finite positive lengths [m] of mechanism "
            f"{mechanism.name!r}; got shape {np.shape(lengths)}.",
            parameter="lengths",
        )
    kin = solve(mechanism, row, mode, crank_angles(CHECK_ANGLES), 1.0)
    if not kin.assembles[0] or not np.all(np.isfinite(kin.pos)):
        failure = failure_report(mechanism, kin)
        raise AssemblyError(assembly_failure_text(mechanism.name, mode, failure), failure=failure)
    return {name: kin.pos[0, 0, n] for n, name in enumerate(mechanism.points)}


def jointed_points(mechanism: Mechanism, body: str) -> tuple:
    """The points of ``body`` (or of ``"ground"``) where a pin or slider joins it, in the mechanism's order."""
    joints = [j for j in (*mechanism.pins, *mechanism.sliders) if body in j.bodies]
    if body == GROUND:
        joints = [j for j in mechanism.pins if GROUND in j.bodies]
        names = {j.point for j in joints} | {mechanism.crank.center}
    else:
        names = {j.point for j in joints}
    return tuple(p for p in mechanism.points if p in names)


def body_shapes(mechanism: Mechanism, at: dict) -> list:
    """``[(body name, kind, points (n, 2) [m], hole names, notes)]`` of every moving body at the pose ``at``."""
    out = []
    for body in mechanism.bodies:
        holes = jointed_points(mechanism, body.name)
        points = np.array([at[p] for p in body.points])
        if body.point is not None:
            slider = mechanism.slider_of(body.name)
            note = f"slider block: rides a {GROUND if slider is None else slider.bodies[1]} guide (not drawn)"
            out.append((body.name, "disc", points, holes or (body.point,), note))
        else:
            out.append((body.name, "bar" if len(body.points) == 2 else "plate", points, holes, ""))
    return out


def _signature(points: np.ndarray, holes: np.ndarray) -> tuple:
    """What makes two parts the same: the distances between all their points and holes, rounded (a mirrored
    copy has the same)."""
    both = np.vstack([points, holes])
    d = np.linalg.norm(both[:, None] - both[None], axis=-1)
    return tuple(np.round(np.sort(d.ravel()) / MERGE_TOL).astype(np.int64))


def _make_part(name, kind, points, holes, hole_names, options, source, notes="", count=1) -> Part:
    radius = options.bar_width / 2
    corners, moved = upright(hull(np.vstack([points, holes])), np.asarray(holes, dtype=float), radius)
    part = Part(name, kind, count, corners, radius, moved, tuple(hole_names), options.hole, source, notes)
    for a, b, distance in part.hole_distances():
        if distance < options.hole:
            validate.fail(
                "hole_mm",
                f"at most the distance between holes {a} and {b} of part {name!r} ({m_to_mm(distance):.3f} mm) [mm]",
                float(m_to_mm(options.hole)),
                "holes closer than their diameter run into each other",
            )
    return part


def _unique(names: list) -> list:
    seen, out = {}, []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name}#{seen[name]}")
    return out


def collect_parts(designs, options: PartOptions, *, walker: bool = False) -> tuple:
    """The parts of ``designs`` = ``[(mechanism, lengths [m], assembly mode)]`` (a walker's legs, in frame
    coordinates), equal ones merged with a count, then the frame part (if ``options.frame``)."""
    groups, frame_at, frame_names = {}, [], []
    prefix = walker and len({m.name for m, _, _ in designs}) > 1
    for mech, lengths, assembly in designs:
        at = pose(mech, lengths, assembly)
        for body, kind, points, hole_names, notes in body_shapes(mech, at):
            holes = np.array([at[p] for p in hole_names])
            key = (mech.name, body, _signature(points, holes))
            if key in groups:
                groups[key]["count"] += 1
                continue
            label = f"{mech.name}-{body}" if prefix else body
            groups[key] = dict(name=label, kind=kind, points=points, holes=holes, hole_names=hole_names)
            groups[key].update(source=f"{mech.name}.{body}", notes=notes, count=1)
        for p in jointed_points(mech, GROUND):
            if all(np.linalg.norm(at[p] - q) > MERGE_TOL for q in frame_at):
                frame_at.append(at[p])
                frame_names.append(p)
    specs = list(groups.values())
    if options.frame and frame_at:
        notes = "ground pins of every leg" if walker else "ground pins"
        holes = np.array(frame_at)
        kind = "frame"
        specs.append(dict(name="frame", kind=kind, points=holes, holes=holes, hole_names=_unique(frame_names)))
        specs[-1].update(source="ground", notes=notes + "; count 1: how many plates depends on the build", count=1)
    names = _unique([s["name"] for s in specs])
    return tuple(
        _make_part(n, s["kind"], s["points"], s["holes"], s["hole_names"], options, s["source"], s["notes"], s["count"])
        for n, s in zip(names, specs, strict=True)
    )


def design_parts(mechanism: Mechanism, lengths, assembly: str | None = None, options: PartOptions | None = None):
    """The parts of one design: ``lengths`` shape (n_length,) [m], ``assembly`` its mode (default: the
    mechanism's). Raises :class:`~linkwear.errors.AssemblyError` if it does not assemble."""
    return collect_parts([(mechanism, lengths, assembly)], options or PartOptions())


def walker_parts(walker, options: PartOptions | None = None) -> tuple:
    """The parts of a whole walker (:class:`linkwear.walker.Walker`), each with the count of the machine."""
    from ..walker import leg_mechanism

    designs = [(leg_mechanism(leg), leg.lengths, leg.assembly) for leg in walker.legs]
    return collect_parts(designs, options or PartOptions(), walker=True)


# ------------------------------------------------------------------------------------------- the sheet
def layout(parts, options: PartOptions, *, name: str, sheet_width_mm=600.0, gap_mm=4.0, all_copies=True) -> Sheet:
    """Lay ``parts`` out on a sheet ``sheet_width_mm`` wide and as long as needed, by shelf packing of their
    bounding rectangles (module docstring), ``gap_mm`` apart and from the edges; every copy of a part
    (``all_copies``) or one of each."""
    width = mm_to_m(validate.positive("sheet_width_mm", sheet_width_mm, unit="mm"))
    gap = mm_to_m(validate.non_negative("gap_mm", gap_mm, unit="mm"))
    if not isinstance(all_copies, bool):
        validate.fail("all_copies", "True or False", all_copies)
    items = [(n, p) for n, p in enumerate(parts) for _ in range(p.count if all_copies else 1)]
    items.sort(key=lambda item: (-round(item[1].height / MERGE_TOL), item[0]))
    placements, x, y, shelf = [], gap, gap, 0.0
    for n, part in items:
        if part.width + 2 * gap > width:
            validate.fail(
                "sheet_width_mm",
                f"at least the length of part {part.name!r} plus two gaps "
                f"({m_to_mm(part.width + 2 * gap):.1f} mm) [mm]",
                sheet_width_mm,
            )
        if x + part.width + gap > width and x > gap:
            x, y, shelf = gap, y + shelf + gap, 0.0
        placements.append((n, x, y))
        x, shelf = x + part.width + gap, max(shelf, part.height)
    return Sheet(name, tuple(parts), tuple(placements), width, y + shelf + gap, options)
