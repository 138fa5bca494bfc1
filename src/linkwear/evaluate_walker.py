"""The evaluation of a whole walker: its legs' kinematics, the ground contact, each leg's dynamics, the machine.

A walker (:mod:`linkwear.walker`) is many legs on one crankshaft under one rigid frame. At every crank angle:

1. each leg's points, in frame coordinates (:func:`linkwear.walker.leg_mechanism`: phase, side and hip applied);
2. the frame's height and pitch on flat ground, so that the feet's compliant contact forces balance the weight of
   the frame, the payload and the legs, and its moment (:func:`linkwear.contact.ground_contact`);
3. every leg's inverse dynamics with its feet's contact forces as the per-angle foot load
   (:func:`linkwear.evaluate.evaluate`, on the dense or the fast path);
4. the machine: total crank torque, motor power, flywheel, body motion, foot slip, the least durable pin.

Legs that are the same in the plane (same mechanism, lengths, mode, phase, side and hip: the two lateral sides of
a Strandbeest) get the same contact forces, so each distinct leg is evaluated once and counted as often as it
occurs. ``load="paper"`` evaluates every leg under the paper's stance load instead, with no contact solve: a
one-leg walker then gives what :func:`linkwear.evaluate.evaluate` gives, bit for bit.

A design whose legs, moved on by P grid steps, are the same legs again (:func:`_periods`: a Strandbeest's three
throws 120 deg apart) is the same machine at the angle j + P as at j with its legs relabelled: its contact is
solved at its first P angles and carried to the others (:func:`_periodic_contact`), and then the legs of one
track carry the same loads at the track's angles, bit for bit, so the track is evaluated once for all of them
(:func:`_leg_evaluations`; likewise under the paper's load). The numbers are those of solving every angle and
every leg to the contact solver's tolerance.

Legs are grouped over the whole batch. With per-design ``phases``, two legs may coincide for some designs and not
for others; a batch then groups them as far as they coincide for every design, and a design's numbers can differ
in the last bits from its evaluation alone. The walker study evaluates such designs in sub-batches of designs
whose legs coincide alike (:func:`linkwear.studies.optimize.walker.evaluate_chunk`), so its numbers never depend
on the chunking or the executor.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np

from . import contact, dynamics, fast, fast_walker, kinematics, validate
from .evaluate import TORQUE_TRACES, Evaluation, Settings, evaluate, method_as_run, resolve_lengths
from .walker import Walker, leg_mechanism, load_walker

LOADS = ("contact", "paper")
"""The foot-load models of a walker: ``"contact"`` (the ground contact, the default) or ``"paper"`` (every leg
under the paper's stance-switched constant, ``Settings.load``)."""

DEFAULT_FLUCTUATION = 0.05
"""The default coefficient of crank-speed fluctuation C_s = (ω_max - ω_min) / ω_mean that the flywheel keeps to
(5 %: the usual figure for machinery driven by an electric motor in machine-design texts)."""


@dataclass(frozen=True)
class Track:
    """A leg mechanism in frame coordinates at one base phase, whose positions are computed once per batch.

    Legs that differ only by a phase that is a whole number of grid steps share a track: at shaft angle θ_j such
    a leg is the track at its own angle θ_(j + shift) (:attr:`Group.shift`)."""

    mechanism: object
    assembly: str
    lengths: np.ndarray


@dataclass(frozen=True, eq=False)
class Group:
    """Legs that are the same in the plane: one evaluation, counted ``len(legs)`` times.

    ``legs`` are the walker's leg indices; ``track`` the index of their :class:`Track`; ``shift`` (n_design,) int,
    the grid steps from the track's angle to theirs; ``feet`` the columns of :attr:`WalkerEvaluation.feet` of the
    first of them (the others' columns are ``copies``)."""

    legs: tuple
    track: int
    shift: np.ndarray
    feet: tuple
    copies: tuple

    @property
    def count(self) -> int:
        return len(self.legs)


@dataclass(frozen=True, eq=False)
class WalkerEvaluation:
    """What a walker evaluation gives, batched over designs (arrays lead with (n_design, n_theta)).

    Attributes
    ----------
    walker : Walker
    settings : Settings, as run (``omega`` is the walker's crank speed unless the caller's settings said otherwise)
    load : str, the foot-load model (:data:`LOADS`)
    theta : (n_theta,) [rad], the shaft's crank angle
    tracks : tuple of :class:`Track`
    groups : tuple of :class:`Group`
    legs : tuple of :class:`linkwear.evaluate.Evaluation`, one per group; its traces (if kept) are indexed by
        the shaft's angle, like every array here
    phases : (n_design, n_leg) [rad], every leg's phase
    feet : (n_design, n_theta, n_feet, 2) [m], every foot of the machine in frame coordinates
    foot_leg : (n_feet,) int, the walker leg each foot belongs to
    contact : :class:`linkwear.contact.Contact` or None (``load="paper"``)
    weight : (n_design,) [N], of frame, payload and legs
    centre : (n_design, n_theta, 2) [m], the machine's centre of mass in frame coordinates
    crank_torque : (n_design, n_theta) [N m], the whole machine's, in the shaft's driving direction
    energy_torque : (n_design, n_theta) [N m], the same from the power balance of every leg
    fluctuation : float, the coefficient of speed fluctuation the flywheel keeps to
    """

    walker: Walker
    settings: Settings
    load: str
    theta: np.ndarray
    tracks: tuple
    groups: tuple
    legs: tuple
    phases: np.ndarray
    feet: np.ndarray
    foot_leg: np.ndarray
    contact: object
    weight: np.ndarray
    centre: np.ndarray
    crank_torque: np.ndarray
    energy_torque: np.ndarray
    fluctuation: float = DEFAULT_FLUCTUATION

    @property
    def n_design(self) -> int:
        return self.feet.shape[0]

    @property
    def assembles(self) -> np.ndarray:
        """(n_design,) bool: every leg assembles at every angle."""
        return np.all([ev.assembles for ev in self.legs], axis=0)

    @property
    def supported(self) -> np.ndarray:
        """(n_design, n_theta) bool: the ground carries the machine at this angle (always True for ``"paper"``)."""
        if self.contact is None:
            return np.ones(self.feet.shape[:2], dtype=bool) & self.assembles[:, None]
        return self.contact.supported & self.assembles[:, None]

    @property
    def stands(self) -> np.ndarray:
        """(n_design,) bool: assembles, and supported at every crank angle."""
        return self.assembles & self.supported.all(axis=1)

    def group_of(self, index: int) -> int:
        """The index of the group (and of its evaluation in :attr:`legs`) of walker leg ``index``."""
        for n, group in enumerate(self.groups):
            if index in group.legs:
                return n
        raise IndexError(f"leg {index} is not a leg of walker {self.walker.name!r}")

    def leg(self, index: int) -> Evaluation:
        """The evaluation of walker leg ``index`` (shared with the legs that are the same in the plane)."""
        return self.legs[self.group_of(index)]

    def unsupported_ranges(self, design: int = 0) -> list:
        """The crank-angle ranges [deg] where design ``design`` is not supported: ``[[from, to], ...]``."""
        return contact.supported_ranges(self.supported[design], self.theta)


def evaluate_walker(
    walker,
    lengths=None,
    *,
    phases=None,
    settings: Settings | None = None,
    load: str = "contact",
    traces: bool = True,
    fluctuation: float = DEFAULT_FLUCTUATION,
) -> WalkerEvaluation:
    """Evaluate a batch of designs of a walker: ground contact, every leg's forces and wear, the machine's drive.

    Parameters
    ----------
    walker : Walker, or a built-in walker name or a walker file path
    lengths : ndarray (n_design, n_length) [m] of the mechanism that every leg shares, applied to every leg;
        default: each leg's own lengths
    phases : ndarray (n_design, n_leg) [rad], every leg's phase per design (default: the walker's). Phases that
        differ between designs must differ by whole grid steps (2π / angles).
    settings : Settings; default: ``Settings(omega=walker.omega, angles=WALKER_ANGLES)``. Its ``load`` is used by
        ``load="paper"`` only.
    load : ``"contact"`` (default) or ``"paper"`` (:data:`LOADS`)
    traces : keep the legs' per-angle traces (positions, pin forces...); the machine's per-angle torque is kept
        always
    fluctuation : the coefficient of speed fluctuation the flywheel keeps to (:data:`DEFAULT_FLUCTUATION`)

    Returns
    -------
    WalkerEvaluation
    """
    walker, settings = _checked(walker, settings, load, fluctuation)
    n_design, lengths = _design_lengths(walker, lengths)
    phases = _phases(walker, phases, n_design)
    tracks, groups = _tracks(walker, lengths, phases, settings.angles)
    theta = kinematics.crank_angles(settings.angles)
    method = method_as_run(tracks[0].mechanism, settings.method, n_design, settings.angles)
    run = dataclasses.replace(settings, method=method)
    pos = [_positions(t, theta, run) for t in tracks]
    glue = method == "fast" and fast_walker.kernel("gather") is not None  # compiled data movement
    feet, foot_leg = _feet(tracks, groups, pos, glue)
    period = _periods(groups, settings.angles)
    weight, centre = _weight(walker, tracks, groups, pos, run, glue)
    centre = _repeated(centre, period)
    found = None if load == "paper" else _contact(walker, groups, feet, weight, centre, run, period, glue)
    loads = _foot_loads(found, groups, _twins(groups, period), glue)
    with fast.shared_edges():  # the legs of a track share their assembly check
        legs = _leg_evaluations(tracks, groups, loads, run, traces)
    common = dict(walker=walker, settings=run, load=load, theta=theta, tracks=tracks, groups=groups, legs=legs)
    return WalkerEvaluation(
        **common,
        phases=phases,
        feet=feet,
        foot_leg=foot_leg,
        contact=found,
        weight=weight,
        centre=centre,
        crank_torque=sum(g.count * ev.crank_torque for g, ev in zip(groups, legs, strict=True)),
        energy_torque=sum(g.count * ev.energy_torque for g, ev in zip(groups, legs, strict=True)),
        fluctuation=fluctuation,
    )


WALKER_ANGLES = 360
"""The default crank-angle grid of a walker (1° steps): the usual phase offsets of walkers (60°, 90°, 120°, 180°
and their multiples) are whole grid steps, so the legs that differ only by phase share one position pass."""


# ------------------------------------------------------------------------------------------------ stages
def _checked(walker, settings, load, fluctuation) -> tuple:
    """The walker (loaded from a name or path) and the settings (the walker's defaults for None), checked."""
    walker = load_walker(walker) if not isinstance(walker, Walker) else walker
    settings = settings if settings is not None else Settings(omega=walker.omega, angles=WALKER_ANGLES)
    if not isinstance(settings, Settings):
        validate.fail("settings", "a linkwear.Settings", type(settings).__name__, kind="argument")
    validate.option("load", load, LOADS)
    validate.real("fluctuation", fluctuation, low=0.0, high=1.0, open_low=True, open_high=True, unit="-")
    return walker, settings


def _design_lengths(walker: Walker, lengths) -> tuple:
    """The number of designs and the lengths (n_design, n_length) [m] every leg shares, or None (each its own)."""
    if lengths is None:
        return 1, None
    mechs = {(leg.mechanism.name, leg.mechanism.path) for leg in walker.legs}
    if len(mechs) > 1:
        validate.fail(
            "lengths",
            "None for a walker whose legs run different mechanisms (each leg keeps its own lengths)",
            f"an array for {len(mechs)} mechanisms",
            kind="argument",
        )
    shared = resolve_lengths(walker.legs[0].mechanism, lengths)
    return shared.shape[0], shared


def _phases(walker: Walker, phases, n_design: int) -> np.ndarray:
    """Every leg's phase per design, (n_design, n_leg) [rad], checked."""
    if phases is None:
        return np.broadcast_to(np.array([leg.phase for leg in walker.legs]), (n_design, walker.n_legs)).copy()
    array = np.asarray(phases, dtype=float)
    if array.shape != (n_design, walker.n_legs) or not np.isfinite(array).all():
        validate.fail(
            "phases",
            f"a finite array of shape ({n_design}, {walker.n_legs}) [rad]",
            f"shape {array.shape}",
            kind="argument",
        )
    return array


def _tracks(walker: Walker, lengths, phases, n_theta: int) -> tuple:
    """The position tracks and the groups of legs that are the same in the plane (see :class:`Track`)."""
    step = 2.0 * np.pi / n_theta
    shifts = np.rint(phases / step).astype(np.int64)
    rest = phases - shifts * step
    tracks, track_of, found = [], {}, {}
    for n, leg in enumerate(walker.legs):
        base = rest[0, n] if np.all(np.abs(rest[:, n] - rest[0, n]) <= 1e-12) else None
        if base is None:
            validate.fail(
                f"phases[:, {n}]",
                f"phases that differ between designs by whole grid steps of {360.0 / n_theta:g} deg",
                "phases off the grid",
                kind="argument",
            )
        own = np.atleast_2d(leg.lengths) if lengths is None else lengths
        key = (id(leg.mechanism), leg.assembly, leg.side, tuple(leg.hip), float(base), own.tobytes())
        if key not in track_of:
            mech = _track_mechanism(leg, float(base))
            track_of[key] = len(tracks)
            tracks.append(Track(mech, leg.assembly, own))
        found.setdefault((track_of[key], shifts[:, n].tobytes()), []).append(n)
    return tuple(tracks), _groups(tracks, found, shifts)


_TRACK_MECHANISMS: dict = {}


def _track_mechanism(leg, base: float):
    """:func:`linkwear.walker.leg_mechanism` of the leg at phase ``base``, kept per mechanism object, side, hip and
    phase: the same object on every call, so that the fast path's tables and generated kernel (kept per mechanism
    object) are made once, not per batch."""
    key = (id(leg.mechanism), leg.side, tuple(leg.hip), base)
    hit = _TRACK_MECHANISMS.get(key)
    if hit is not None and hit[0] is leg.mechanism:
        return hit[1]
    mech = leg_mechanism(dataclasses.replace(leg, phase=base))
    if len(_TRACK_MECHANISMS) > 64:
        _TRACK_MECHANISMS.clear()
    _TRACK_MECHANISMS[key] = (leg.mechanism, mech)
    return mech


def _groups(tracks, found: dict, shifts) -> tuple:
    groups, column = [], 0
    for (track, _), legs in found.items():
        n_feet = len(foot_points(tracks[track].mechanism))
        feet = tuple(range(column, column + n_feet))
        copies = tuple(tuple(range(column + c * n_feet, column + (c + 1) * n_feet)) for c in range(1, len(legs)))
        column += n_feet * len(legs)
        groups.append(Group(tuple(legs), track, shifts[:, legs[0]].copy(), feet, copies))
    return tuple(groups)


def foot_points(mech) -> tuple:
    """The names of a mechanism's feet (its one foot for a description of one foot)."""
    feet = getattr(mech, "feet", None)
    if not feet:
        return (mech.foot_point,)
    return tuple(f.point if hasattr(f, "point") else f[0] for f in feet)


def _positions(track: Track, theta, settings) -> np.ndarray:
    """Every point of a track at every angle, (n_design, n_theta, n_point, 2) [m], frame coordinates."""
    if settings.method == "fast" and fast.AVAILABLE:
        return fast.grid_positions(track.mechanism, track.lengths, track.assembly, theta)
    return kinematics.solve(track.mechanism, track.lengths, track.assembly, theta, settings.omega).pos


def _shifted(values: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """values[d, (j + shift_d) mod n] along axis 1: a track's per-angle array at a group's shaft angles."""
    if not shift.any():
        return values
    if (shift == shift[0]).all():  # one shift for every design: a roll
        return np.roll(values, -int(shift[0]), axis=1)
    n = values.shape[1]
    index = (np.arange(n)[None, :] + shift[:, None]) % n
    return np.take_along_axis(values, index.reshape(index.shape + (1,) * (values.ndim - 2)), axis=1)


def _feet(tracks, groups, pos, glue: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Every foot of the machine, (n_design, n_theta, n_feet, 2) [m], and the leg each belongs to (``glue``: by the
    compiled gather, the same numbers)."""
    n_feet = sum(len(g.feet) * g.count for g in groups)
    out, owner = np.empty(pos[0].shape[:2] + (n_feet, 2)), np.empty(n_feet, dtype=int)
    if glue:
        for group in groups:
            for leg, columns in zip(group.legs, (group.feet, *group.copies), strict=True):
                owner[list(columns)] = leg
        for n, track in enumerate(tracks):
            _gathered(out, track, [g for g in groups if g.track == n], pos[n])
        return out, owner
    for group in groups:
        mech = tracks[group.track].mechanism
        index = [mech.point_index(name) for name in foot_points(mech)]
        first = slice(group.feet[0], group.feet[-1] + 1)
        _shifted_into(out[:, :, first], pos[group.track], index, group.shift)
        for leg, columns in zip(group.legs, (group.feet, *group.copies), strict=True):
            if columns is not group.feet:
                out[:, :, columns[0] : columns[-1] + 1] = out[:, :, first]
            owner[list(columns)] = leg
    return out, owner


def _gathered(out: np.ndarray, track: Track, groups: list, pos: np.ndarray) -> None:
    """:func:`_feet` of one track's groups by the compiled gather (:func:`linkwear.fast_walker._g_gather`)."""
    if not groups:
        return
    index = np.array([track.mechanism.point_index(name) for name in foot_points(track.mechanism)], dtype=np.int64)
    columns = np.full((len(groups), max(g.count for g in groups), index.size), -1, dtype=np.int64)
    for a, group in enumerate(groups):
        for r, cols in enumerate((group.feet, *group.copies)):
            columns[a, r] = cols
    shift = np.ascontiguousarray([g.shift for g in groups], dtype=np.int64)
    fast_walker.run("gather", (np.ascontiguousarray(pos), index, shift, columns, out), out.shape[0])


def _shifted_into(out: np.ndarray, pos: np.ndarray, index: list, shift: np.ndarray) -> None:
    """out[d, j, k] = pos[d, (j + shift_d) mod n, index[k]]: :func:`_shifted` of some points, written in place."""
    n = pos.shape[1]
    if not (shift == shift[0]).all():
        out[...] = _shifted(np.take(pos, index, axis=2), shift)
        return
    s = int(shift[0]) % n
    for k, p in enumerate(index):
        out[:, : n - s, k] = pos[:, s:, p]
        out[:, n - s :, k] = pos[:, :s, p]


def _weight(walker: Walker, tracks, groups, pos, settings, glue: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The machine's weight (n_design,) [N] and its centre of mass (n_design, n_theta, 2) [m] (``glue``: the sums
    over the points and the groups by compiled kernels, the same numbers).

    A design with a leg that does not assemble at some angle has no leg positions there: its weight and centre
    are the frame's and the payload's alone (its feet are NaN, so the contact finds it unsupported)."""
    n_design = pos[0].shape[0]
    frame = walker.frame_mass + walker.payload
    whole = np.all([_whole(p, glue) for p in pos], axis=0)
    mass = np.full(n_design, frame)
    moment = frame * np.broadcast_to(np.asarray(walker.frame_cm, dtype=float), pos[0].shape[:2] + (2,))
    track_moment = {}  # each track's mass moment at its own angles, (n_design, n_theta, 2) [kg m]
    for group in groups:
        if group.track not in track_moment:
            p = pos[group.track]
            first = np.where(whole[:, None, None], p[:, 0], 0.0)
            first[~whole] = np.arange(first.shape[1])[None, :, None]  # distinct points: bars of nonzero length
            props = dynamics.mass_properties(tracks[group.track].mechanism, first, settings.line_density)
            point_mass = np.einsum("db,dbp->dp", props.mass, props.weights) * whole[:, None]
            track_moment[group.track] = (point_mass.sum(axis=1), _leg_moment(point_mass, p, whole, glue))
        leg_mass, leg_moment = track_moment[group.track]
        mass = mass + group.count * leg_mass
        if not glue:
            moment = moment + group.count * _shifted(leg_moment, group.shift)
    if glue:
        values = np.stack([track_moment.get(n, (None, np.zeros_like(moment)))[1] for n in range(len(tracks))])
        index = np.array([g.track for g in groups], dtype=np.int64)
        shift = np.ascontiguousarray([g.shift for g in groups], dtype=np.int64)
        count = np.array([g.count for g in groups], dtype=float)
        fast_walker.run("shifted_sum", (moment, values, index, shift, count), n_design)
    return mass * settings.gravity, moment / mass[:, None, None]


def _whole(pos: np.ndarray, glue: bool) -> np.ndarray:
    """(n_design,) bool: every position of the design is finite."""
    if not glue:
        return np.isfinite(pos).all(axis=(1, 2, 3))
    out = np.empty(pos.shape[0], dtype=bool)
    fast_walker.run("whole", (np.ascontiguousarray(pos), out), pos.shape[0])
    return out


def _leg_moment(point_mass, pos, whole, glue: bool) -> np.ndarray:
    """A track's mass moment Σ_p m_p r_p at its angles, (n_design, n_theta, 2) [kg m], 0 where not ``whole``."""
    if glue:
        out = np.empty(pos.shape[:2] + (2,))
        fast_walker.run("moment", (np.ascontiguousarray(point_mass), np.ascontiguousarray(pos), whole, out), len(out))
        return out
    leg_moment = np.einsum("dp,dtpk->dtk", point_mass, pos)
    leg_moment[~whole] = 0.0  # NaN positions, no mass
    return leg_moment


def _contact(walker: Walker, groups, feet, weight, centre, settings, period, glue: bool = False):
    """The ground contact at every angle, with the drawbar resisting the direction of travel: compiled on the fast
    path, the numpy reference on the dense one (the same numbers; the dense path never waits on a compile).

    Where every leg occurs the same number of times c in the plane (a Strandbeest's two body sides), the copies'
    feet carry what the originals carry: the contact is solved for the originals under W / c (and D / c), which
    balances the same equations, and copied to the copies' columns. A design that repeats every ``period`` steps
    (:func:`_periods`) is solved at its first ``period`` angles alone, and the other angles take those forces on
    the relabelled legs (:func:`_periodic_contact`)."""
    method = "compiled" if settings.method == "fast" else "numpy"
    common = dict(stiffness=walker.contact_stiffness, exponent=walker.contact_exponent, method=method)
    counts = {g.count for g in groups}
    copies = counts.pop() if len(counts) == 1 else 1
    columns = [c for g in groups for c in g.feet] if copies > 1 else list(range(feet.shape[2]))
    own, load = _columns(feet, columns, glue), weight[:, None] / copies
    sources = _sources(groups, period, feet.shape[1], {c: n for n, c in enumerate(columns)})
    problem = (own, load, centre, period, sources)
    found = _periodic_contact(contact.ground_contact, problem, {}, common, glue)
    if walker.drawbar != 0.0:
        vel = _feet_velocity(own, 2.0 * np.pi / feet.shape[1], settings.omega)
        normal = _columns(found.normal, columns, glue)
        speed = np.nanmean(contact.ground_speed(vel, normal), axis=1)  # the direction of travel
        drawbar = -np.where(speed < 0.0, -1.0, 1.0)[:, None] * walker.drawbar / copies
        common["drawbar_point"] = walker.drawbar_point
        found = _periodic_contact(contact.ground_contact, problem, {"drawbar": drawbar}, common, glue)
    return found


def _columns(array: np.ndarray, index, glue: bool) -> np.ndarray:
    """np.take(array, index, axis=2) of an array (n_design, n_theta, n_feet[, 2]) (``glue``: compiled)."""
    if not glue:
        return np.take(array, index, axis=2)
    shape, index = array.shape, np.asarray(index, dtype=np.int64)
    if array.ndim == 4:  # the pairs (x, y) of the feet: columns 2 c and 2 c + 1 of the rows of 2 n_feet
        index = np.stack([2 * index, 2 * index + 1], axis=-1).reshape(-1)
    flat = np.ascontiguousarray(array).reshape(shape[0], shape[1], -1)
    out = np.empty(shape[:2] + (index.size,), dtype=array.dtype)
    fast_walker.run("columns", (flat, index, out), shape[0])
    return out.reshape(shape[:2] + (-1,) + shape[3:])


def _feet_velocity(feet, dtheta: float, omega: float) -> np.ndarray:
    """The feet's x velocity relative to the frame by periodic central differences (y left 0: the contact's
    sliding needs x alone), shape (n_design, n_theta, n_feet, 2) [m/s]."""
    return contact.feet_velocity(feet, dtheta, omega)


def _twins(groups, period: np.ndarray) -> list:
    """For each group, the first group of its track whose shift differs from its own by whole periods in every
    design (:func:`_periods`; itself if none comes earlier): at its track's angles its feet carry that group's
    load bit for bit, since the contact carried to the angles past the period copies the forces of the feet that
    stand where its feet stand (:func:`_sources`)."""
    return [
        next(m for m, h in enumerate(groups) if h.track == g.track and not ((g.shift - h.shift) % period).any())
        for g in groups
    ]


def _foot_loads(found, groups, twins: list, glue: bool = False) -> list:
    """Each group's foot load at its track's angles, (n_design, n_theta, n_feet, 2) [N]: the ground's force on its
    first leg's feet in frame coordinates (:meth:`linkwear.contact.Contact.force_frame`, the same operations on
    those columns alone), 0 where NaN; None for every group without a contact (the paper's load). A group whose
    twin (:func:`_twins`) is another group takes that group's load, the same array."""
    if found is None:
        return [None] * len(groups)
    if glue:
        return _foot_loads_compiled(found, groups, twins)
    s, c = np.sin(found.pitch)[..., None], np.cos(found.pitch)[..., None]
    out = []
    for n, group in enumerate(groups):
        if twins[n] != n:
            out.append(out[twins[n]])
            continue
        columns = list(group.feet)
        traction, normal = np.take(found.traction, columns, axis=-1), np.take(found.normal, columns, axis=-1)
        force = np.stack([c * traction + s * normal, c * normal - s * traction], axis=-1)
        out.append(_shifted(np.nan_to_num(force), -group.shift))
    return out


def _foot_loads_compiled(found, groups, twins: list) -> list:
    """:func:`_foot_loads` by the compiled kernel (:func:`linkwear.fast_walker._g_loads`): the same numbers."""
    s, c = np.sin(found.pitch), np.cos(found.pitch)
    traction, normal = np.ascontiguousarray(found.traction), np.ascontiguousarray(found.normal)
    out = []
    for n, group in enumerate(groups):
        if twins[n] != n:
            out.append(out[twins[n]])
            continue
        load = np.empty(s.shape + (len(group.feet), 2))
        columns, shift = np.array(group.feet, dtype=np.int64), np.ascontiguousarray(group.shift, dtype=np.int64)
        fast_walker.run("loads", (s, c, traction, normal, columns, shift, load), s.shape[0])
        out.append(load)
    return out


def _leg_evaluations(tracks, groups, loads, settings, traces: bool) -> tuple:
    """Every group's evaluation (:func:`_leg_evaluation`). Groups of one track under the same load bit for bit (the
    paper's load, or a machine that repeats: :func:`_periods`) have the same evaluation at the track's angles: it
    is made once, and each group takes it at its own shaft angles."""
    done, out = [], []
    for group, load in zip(groups, loads, strict=True):
        same = (e for track, other, e in done if track == group.track and (other is load or _same_load(other, load)))
        ev = next(same, None)
        if ev is None:
            ev = _leg_evaluation(tracks[group.track], load, settings, traces)
            done.append((group.track, load, ev))
        out.append(_at_shift(ev, group.shift))
    return tuple(out)


def _same_load(a, b) -> bool:
    """Whether two foot loads (arrays or None) are the same bit for bit."""
    if a is None or b is None:
        return a is None and b is None
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    return np.array_equal(np.ascontiguousarray(a).view(np.uint8), np.ascontiguousarray(b).view(np.uint8))


def _leg_evaluation(track: Track, load, settings, traces: bool) -> Evaluation:
    """A track's evaluation under its feet's load (:func:`_foot_loads`; None: the paper's load), at its angles."""
    keep = True if traces else TORQUE_TRACES  # the machine's torque sums the legs' torque traces
    return evaluate(
        track.mechanism, track.lengths, assembly=track.assembly, settings=settings, traces=keep, foot_load=load
    )


def _at_shift(ev: Evaluation, shift: np.ndarray) -> Evaluation:
    """A track's evaluation with its traces at a group's shaft angles (:func:`_shifted`)."""
    if not shift.any():
        return ev
    return dataclasses.replace(
        ev, **{n: _shifted(getattr(ev, n), shift) for n in _TRACES if getattr(ev, n) is not None}
    )


_TRACES = ("step_margin", "pos", "vel", "stance", "pin_force", "crank_torque", "energy_torque", "cond", "ill")
_TRACES += ("transmission_angle", "pressure_velocity", "slider_force", "slider_moment")


# ------------------------------------------------------------------------------------------- the period
def _periods(groups, n_theta: int) -> np.ndarray:
    """(n_design,) int: each design's period in grid steps, the least P dividing n_theta for which moving every
    leg on by P steps gives the same legs (on every track, the shifts of its legs, each as often as it occurs,
    are the same numbers mod n_theta once P is added); n_theta where nothing repeats.

    The machine at the shaft angle j + P is then the machine at j with its legs relabelled: the same feet, weight
    and centre of mass. A Strandbeest of three throws 120 deg apart repeats every third of a turn."""
    n_design = groups[0].shift.shape[0]
    period = np.full(n_design, n_theta)
    shifts = []  # per track, (n_design, n_leg): its legs' shifts
    for track in sorted({g.track for g in groups}):
        members = [g.shift % n_theta for g in groups if g.track == track for _ in range(g.count)]
        shifts.append(np.stack(members, axis=1))
    ordered = [np.sort(s, axis=1) for s in shifts]
    for p in [d for d in range(n_theta - 1, 0, -1) if n_theta % d == 0]:
        same = np.ones(n_design, dtype=bool)
        for s, o in zip(shifts, ordered, strict=True):
            same &= (np.sort((s + p) % n_theta, axis=1) == o).all(axis=1)
        period = np.where(same, p, period)
    return period


def _sources(groups, period: np.ndarray, n_theta: int, own: dict) -> np.ndarray:
    """(n_design, K, n_feet) int, K = n_theta / the least period: the column of the contact solved at the angles
    j < P (``own`` maps a foot's column to its column there) whose forces foot column c carries at the angle
    q P + j: the first foot of the group on the same track whose shift is c's group's plus q P steps (its foot
    is where c's foot is then: the same position, the same force)."""
    blocks = n_theta // int(period.min())
    n_feet = sum(len(g.feet) * g.count for g in groups)
    out = np.zeros((period.size, blocks, n_feet), dtype=np.int64)
    for q in range(blocks):
        for g in groups:
            target, free = (g.shift + q * period) % n_theta, np.ones(period.size, dtype=bool)
            for h in (h for h in groups if h.track == g.track):
                rows = np.flatnonzero(free & (h.shift % n_theta == target))
                free[rows] = False
                for columns in (g.feet, *g.copies):
                    out[rows[:, None], q, np.array(columns)[None, :]] = np.array([own[c] for c in h.feet])
    return out


def _repeated(values: np.ndarray, period: np.ndarray) -> np.ndarray:
    """values (n_design, n_theta, ...) with each design's angles from its period on those of its first period:
    values[d, j] = values[d, j mod period[d]] (in place)."""
    n = values.shape[1]
    for p in np.unique(period):
        if p < n:
            rows = np.flatnonzero(period == p)
            values[rows] = np.tile(values[rows, :p], (1, n // p) + (1,) * (values.ndim - 2))
    return values


_CONTACT_SCALARS = ("height", "pitch", "supported", "force_residual", "moment_residual", "converged")
_CONTACT_FEET = ("normal", "traction", "penetration", "in_contact")


def _periodic_contact(solve, problem: tuple, pull: dict, common: dict, glue: bool):
    """The contact at every angle and on every foot column, each design solved at its first ``period`` angles
    alone (``solve``: :func:`linkwear.contact.ground_contact`; every element is solved alone, so a design's
    numbers do not depend on the others) and its forces carried to the other angles by ``sources``
    (:func:`_sources`). ``problem``: own feet (n_design, n_theta, n_own, 2), weight (n_design, 1), centre,
    period, sources; ``pull``: per-design arrays (n_design, 1) of the solve."""
    own, load, centre, period, sources = problem
    n_design, n_theta = own.shape[:2]
    out = {}
    for p in np.unique(period):
        rows = np.flatnonzero(period == p)
        whole = rows.size == n_design and p == n_theta
        pick = (lambda a: a) if whole else (lambda a, r=rows, p=p: np.ascontiguousarray(a[r, :p]))
        part = solve(pick(own), load[rows], pick(centre), **{k: v[rows] for k, v in pull.items()}, **common)
        for name in _CONTACT_SCALARS:
            value = getattr(part, name)
            out.setdefault(name, np.empty((n_design, n_theta), dtype=value.dtype))
            out[name][rows] = value if p == n_theta else np.tile(value, (1, n_theta // p))
        for name in _CONTACT_FEET:
            out.setdefault(name, np.empty((n_design, n_theta, sources.shape[2]), dtype=getattr(part, name).dtype))
        _spread(part, sources[rows], rows, out, glue)
    return contact.Contact(**out)


def _spread(part, sources, rows, out: dict, glue: bool) -> None:
    """out[name][rows[i], j, c] = part.name[i, j mod p, sources[i, j // p, c]] for the per-foot arrays of the
    contact ``part`` solved at p angles (``glue``: by the compiled kernel, the same copies)."""
    arrays = [np.ascontiguousarray(getattr(part, name)) for name in _CONTACT_FEET]
    if glue:
        args = (*arrays, np.ascontiguousarray(sources), rows.astype(np.int64), *(out[n] for n in _CONTACT_FEET))
        fast_walker.run("spread", args, rows.size)
        return
    p, n_theta = arrays[0].shape[1], out["normal"].shape[1]
    for q in range(n_theta // p):
        index = np.broadcast_to(sources[:, q, None, :], (rows.size, p, sources.shape[2]))
        for name, array in zip(_CONTACT_FEET, arrays, strict=True):
            out[name][rows, q * p : (q + 1) * p] = np.take_along_axis(array, index, axis=2)


# ------------------------------------------------------------------------------------------- the machine
def machine_summary(wev: WalkerEvaluation) -> dict:
    """The whole machine's per-design quantities (see :func:`_machine_summary`); NaN for a design that does not
    assemble, without numpy's warnings about its empty rows."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _machine_summary(wev)


def _machine_summary(wev: WalkerEvaluation) -> dict:
    """The whole machine's per-design quantities (names of :mod:`linkwear.quantities`, scope ``walker``).

    Torque and power are the shaft's (the legs' sum); the flywheel keeps the speed fluctuation to
    ``wev.fluctuation``; the body's bob and pitch swing are peak to peak; foot slip sums, over the feet in contact,
    how far each slides against the ground per cycle when the frame moves at the load-weighted median speed of
    its feet (:func:`linkwear.contact.ground_speed`); the worst pin is the largest pin wear of any leg."""
    omega = wev.settings.omega
    ok = np.isfinite(wev.crank_torque).all(axis=1)  # every leg assembles at every angle
    torque = _rows(ok, lambda t: contact.torque_summary(t, omega), wev.crank_torque)
    out = {_MACHINE_NAMES.get(k, k): v for k, v in torque.items()}
    out |= _rows(
        ok, lambda t: {"flywheel_inertia": contact.flywheel_inertia(t, omega, wev.fluctuation)}, wev.crank_torque
    )
    out["stands"] = wev.stands
    out["supported_fraction"] = wev.supported.mean(axis=1)
    out |= _wear_summary(wev)
    out["machine_power_residual"] = _power_residual(wev)
    if wev.contact is not None:
        out |= _contact_summary(wev)
    return out


def _rows(ok, function, torque) -> dict:
    """``function(torque[ok])``'s arrays, NaN in the rows that are not ``ok``."""
    if ok.all():
        return function(torque)
    probe = function(np.zeros((1, torque.shape[1])))
    out = {k: np.full(torque.shape[0], np.nan) for k in probe}
    if ok.any():
        for k, v in function(torque[ok]).items():
            out[k][ok] = v
    return out


_MACHINE_NAMES = {
    "torque_peak": "machine_torque_peak",
    "torque_max": "machine_torque_max",
    "torque_min": "machine_torque_min",
    "torque_mean": "machine_torque_mean",
    "torque_rms": "machine_torque_rms",
    "torque_peak_to_peak": "machine_torque_peak_to_peak",
    "torque_ripple": "machine_torque_ripple",
    "power_mean": "motor_power_mean",
    "power_peak": "motor_power_peak",
}
"""The registry's names of :func:`linkwear.contact.torque_summary`'s keys, for the whole machine."""


def _contact_summary(wev: WalkerEvaluation) -> dict:
    found, omega = wev.contact, wev.settings.omega
    count = found.in_contact.sum(axis=2)
    dtheta = 2.0 * np.pi / wev.theta.size
    method = "compiled" if wev.settings.method == "fast" else "numpy"
    speed, slip = contact.ground_motion(wev.feet, found.normal, dtheta, omega, method=method)
    return {
        "body_bob": np.ptp(found.height, axis=1),
        "body_pitch_swing": np.ptp(found.pitch, axis=1),
        "feet_in_contact_min": count.min(axis=1),
        "feet_in_contact_max": count.max(axis=1),
        "walking_speed": np.nanmean(speed, axis=1),
        "foot_slip": slip,
        "contact_residual": np.nanmax(np.maximum(np.abs(found.force_residual), np.abs(found.moment_residual)), axis=1),
    }


def _wear_summary(wev: WalkerEvaluation) -> dict:
    """The machine's total pin wear, and its least durable pin (leg, pin index, wear) per design.

    Pins within :data:`TIE` of the largest wear count as equally worn (the legs that mirror one another wear
    alike, up to rounding): the first of them in leg order, then in pin order, is named, on every machine."""
    order = sorted(range(len(wev.groups)), key=lambda n: wev.groups[n].legs[0])
    per_leg = [(wev.groups[n], np.where(np.isnan(w := wev.legs[n].wear_mean), -np.inf, w)) for n in order]
    total = sum(g.count * np.where(np.isfinite(wear), wear, np.nan).sum(axis=1) for g, wear in per_leg)
    best = np.max([wear.max(axis=1) for _, wear in per_leg], axis=0)
    floor = best - TIE * np.abs(best)
    leg, pin = np.full(wev.n_design, -1), np.full(wev.n_design, -1)
    for g, wear in per_leg:
        hit = (wear >= floor[:, None]) & np.isfinite(best)[:, None]
        first = (leg < 0) & hit.any(axis=1)
        leg, pin = np.where(first, g.legs[0], leg), np.where(first, hit.argmax(axis=1), pin)
    return {
        "machine_wear_total": total,
        "worst_pin_wear": np.where(np.isfinite(best), best, np.nan),
        "worst_pin_leg": leg,
        "worst_pin_index": pin,
    }


TIE = 1e-9
"""Relative wear difference below which two pins count as equally worn (:func:`machine_summary`'s worst pin)."""


def _power_residual(wev: WalkerEvaluation) -> np.ndarray:
    """max |τ_multiplier - τ_energy| ω over the cycle / max |τ ω|: the machine's power balance (the legs' sum)."""
    gap = np.nanmax(np.abs(wev.crank_torque - wev.energy_torque), axis=1)
    return gap / np.nanmax(np.abs(wev.crank_torque), axis=1)
