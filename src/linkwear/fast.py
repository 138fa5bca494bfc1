"""The fast evaluation path: the mechanism's plan, and how a batch is run on the compiled kernels.

The dense reference (:func:`linkwear.dynamics.solve_dense`) solves the 3n x 3n system Φ_qᵀ λ = Q - M q̈ at every
angle. Here the same system is put into block-triangular form once per mechanism (a Dulmage-Mendelsohn
decomposition of its sparsity pattern: a maximum matching, then strongly connected components in topological
order). For a leg built of dyads the blocks are the dyads' statics, 3 x 3 to 6 x 6; inside each block the
constant ±1 force rows are eliminated with pivots fixed in advance, which leaves a 2 x 2 system per dyad, so the
per-angle work is O(bodies). :func:`run` evaluates a batch 128 designs at a time in vector lanes, by the kernel
that :mod:`linkwear.fast_codegen` writes out for the mechanism's plan (its ``kernel_traces`` variant when
per-angle traces are wanted). Where there is no generated kernel (a plan the generator does not cover, or
LINKWEAR_GENERATED=0), summaries come from the generic, table-driven :mod:`linkwear.fast_batch` kernel and
traces from the dense path. All kernels run on threads over slices of the batch.

The block-triangular solve is exact (it is Gaussian elimination in a different order), so the fast path agrees
with the reference to rounding; `tests/test_fast.py` asserts agreement to 1e-9 relative. cond(Φ_qᵀ) is not
computed (NaN; the dense path computes it). Instead the kernel tests each angle's remaining pivots (or 2 x 2
determinants, relative to their entries) against max(1, reach) / (cond_threshold / :data:`COND_BAND`), reach
being the largest lever arm. A design stays on the fast path only if every angle passes and its assembly margin
is at least :data:`COND_MARGIN` · max(1, 1 m / longest length) / cond_threshold (:func:`near_lockup`). Every
other design is re-evaluated by the dense path, which computes cond, flags the angles above the threshold and
solves them by least squares. So both paths classify the same angles as ill (`tests/test_numerics.py`). The
kernel's assembly test (margin >= 0) is then tightened to evaluate's rules: the margin tolerance, and the check
between grid angles (:func:`_assembly_edges`).

Compiled code is cached in a private folder (:func:`cache_folder`: owned by this user, writable by nobody else),
the first call of a kernel that has to compile says so on stderr (:class:`Compiling`), and mechanisms beyond
:data:`MAX_GENERATED_BODIES` / :data:`MAX_GENERIC_BODIES` bodies run on the generic kernel / the dense path.
Without numba the evaluator falls back to the dense path with a one-line notice.
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import sys
import tempfile
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:  # pragma: no cover - exercised by whichever environment runs the tests
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover
    numba = None
    AVAILABLE = False

from .mechanism import GROUND, Mechanism

# ----------------------------------------------------------------------------------------------- the plan
SUMMARY_SCALARS = (
    "margin", "duty", "step", "clearance", "flatness", "ripple", "torque_peak", "torque_integral",
    "energy_check", "power_residual", "newton_euler_residual", "n_ill",
)  # fmt: skip
SUMMARY_PER_PIN = ("rotation", "net_turns", "mean_force", "peak_force", "wear_mean", "wear_exact")


@dataclass(frozen=True)
class Plan:
    """Integer and float tables that describe one mechanism in one assembly mode to the kernel."""

    ints: dict
    floats: dict
    name: str = ""
    """The mechanism's name, for messages."""


_PLANS: dict = {}


def make_plan(mech: Mechanism, assembly: str) -> Plan:
    """Tables for the kernel (cached per mechanism object and mode)."""
    key = (id(mech), assembly)
    cached = _PLANS.get(key)
    if cached is not None and cached[0] is mech:
        return cached[1]
    plan = _make_plan(mech, assembly)
    if len(_PLANS) > 64:
        _PLANS.clear()
    _PLANS[key] = (mech, plan)
    return plan


def _make_plan(mech: Mechanism, assembly: str) -> Plan:
    """Tables for the kernel: points, steps, bars, pins, the Φ_qᵀ pattern and its block-triangular form."""
    index = {name: n for n, name in enumerate(mech.points)}
    branches = mech.assembly(assembly).branches
    steps = mech.steps
    body_of = {b.name: n for n, b in enumerate(mech.bodies)}
    bars = [(body_of[b.name], index[p], index[q]) for b in mech.bodies for p, q in b.bars]
    pins = [(index[p.point], _body(body_of, p.bodies[0]), _body(body_of, p.bodies[1])) for p in mech.pins]
    nz = _pattern(mech, pins)
    blocks = _blocks(nz, 3 * len(mech.bodies), 2 * len(mech.pins) + 1)
    ints = {
        "ground": np.array([index[g] for g in mech.ground], dtype=np.int64),
        "crank": np.array([index[mech.crank.center], index[mech.crank.tip], mech.crank_body], dtype=np.int64),
        "step_kind": np.array([0 if s.kind == "circle" else 1 for s in steps], dtype=np.int64),
        "step_p": np.array([[index[s.parents[0]], index[s.parents[1]], index[s.point]] for s in steps], dtype=np.int64),
        "bars": np.array(bars, dtype=np.int64).reshape(-1, 3),
        "body_first": np.array([[index[b.bars[0][0]], index[b.bars[0][1]]] for b in mech.bodies], dtype=np.int64),
        "pins": np.array(pins, dtype=np.int64).reshape(-1, 3),
        "foot": np.array([index[mech.foot_point], body_of[mech.foot_body]], dtype=np.int64),
        "nz": np.array(nz, dtype=np.int64).reshape(-1, 6),
        **blocks,
    }
    floats = {
        "step_sign": np.array([float(branches.get(s.point, 1)) for s in steps]),
        "crank": np.array([float(mech.crank.direction), mech.crank.phase]),
    }
    return Plan(ints=ints, floats=floats, name=mech.name)


def _body(body_of, name):
    return -1 if name == GROUND else body_of[name]


def _pattern(mech, pins) -> list:
    """Nonzeros of Φ_qᵀ as (row, col, kind, sign, point, body): kind 0 = sign, 1 = -sign·arm_y, 2 = sign·arm_x."""
    nz = []
    for p, (point, a, b) in enumerate(pins):
        for body, sign in ((a, 1), (b, -1)):
            if body < 0:
                continue
            nz += [(3 * body, 2 * p, 0, sign, point, body), (3 * body + 1, 2 * p + 1, 0, sign, point, body)]
            nz += [(3 * body + 2, 2 * p, 1, sign, point, body), (3 * body + 2, 2 * p + 1, 2, sign, point, body)]
    nz.append((3 * mech.crank_body + 2, 2 * len(pins), 0, 1, 0, mech.crank_body))
    return nz


def _blocks(nz, n_rows, n_cols) -> dict:
    """Block-triangular form of the pattern: blocks of (rows, cols) in solve order, and their nonzeros."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components, maximum_bipartite_matching

    rows = np.array([e[0] for e in nz])
    cols = np.array([e[1] for e in nz])
    pattern = csr_matrix((np.ones(len(nz)), (rows, cols)), shape=(n_rows, n_cols))
    match = maximum_bipartite_matching(pattern, perm_type="column")  # column matched to each row
    if n_rows != n_cols or np.any(match < 0):
        raise ValueError("the constraint Jacobian is structurally singular")
    owner = np.empty(n_cols, dtype=np.int64)
    owner[match] = np.arange(n_rows)
    # row r depends on row owner[c] for every column c it touches
    graph = csr_matrix((np.ones(len(nz)), (rows, owner[cols])), shape=(n_rows, n_rows))
    n_comp, label = connected_components(graph, directed=True, connection="strong")
    order = _topological(graph, label, n_comp)
    block_rows = [np.flatnonzero(label == comp) for comp in order]
    return _block_tables(nz, block_rows, match)


def _topological(graph, label, n_comp) -> list:
    """Components ordered so that every component comes after the ones it depends on."""
    deps = [set() for _ in range(n_comp)]
    coo = graph.tocoo()
    for r, s in zip(coo.row, coo.col, strict=True):
        if label[r] != label[s]:
            deps[label[r]].add(label[s])
    order, done = [], set()

    def visit(comp):
        if comp in done:
            return
        done.add(comp)
        for dep in sorted(deps[comp]):
            visit(dep)
        order.append(comp)

    for comp in range(n_comp):
        visit(comp)
    return order


def _block_tables(nz, block_rows, match) -> dict:
    ptr, brows, bcols = [0], [], []
    in_ptr, ins, off_ptr, offs = [0], [], [0], []
    elim = {"pv_ptr": [0], "pv": [], "tg_ptr": [0], "tg": [], "cl_ptr": [0], "cl": [], "rem_ptr": [0], "rem": [],
            "zero_ptr": [0], "zero": []}  # fmt: skip
    for rows in block_rows:
        cols = match[rows]
        local_row = {int(r): i for i, r in enumerate(rows)}
        local_col = {int(c): j for j, c in enumerate(cols)}
        entries = []
        for k, (r, c, kind, sign, *_rest) in enumerate(nz):
            if r in local_row:
                if c in local_col:
                    ins.append((local_row[r], local_col[c], k))
                    entries.append((local_row[r], local_col[c], float(sign) if kind == 0 else None))
                else:
                    offs.append((local_row[r], c, k))
        _static_elimination(entries, len(rows), elim)
        brows += list(rows)
        bcols += list(cols)
        ptr.append(len(brows))
        in_ptr.append(len(ins))
        off_ptr.append(len(offs))
    as_int = lambda x, w: np.array(x, dtype=np.int64).reshape(-1, w)  # noqa: E731
    tables = {
        "blk_ptr": np.array(ptr, dtype=np.int64),
        "blk_rows": np.array(brows, dtype=np.int64),
        "blk_cols": np.array(bcols, dtype=np.int64),
        "in_ptr": np.array(in_ptr, dtype=np.int64),
        "ins": as_int(ins, 3),
        "off_ptr": np.array(off_ptr, dtype=np.int64),
        "offs": as_int(offs, 3),
    }
    tables.update(
        {k: as_int(v, 2) if k in ("pv", "rem", "zero") else np.array(v, dtype=np.int64) for k, v in elim.items()}
    )
    return tables


_EXACT_PIVOTS = (1.0, -1.0, 2.0, -2.0, 4.0, -4.0, 0.5, -0.5)


def _static_elimination(entries, n, elim):
    """Plan Gaussian elimination of one block with pivots fixed in advance on constant entries.

    Force-balance rows of Φ_qᵀ hold only the constants ±1, and stay exact small integers while force rows
    are eliminated from each other, so pivoting on them needs no search and loses no accuracy. What is left
    (the moment rows, one per body of the block) is a small dense system solved at run time with partial
    pivoting. Records the pivots, their target rows and column lists, and the remaining rows/columns.
    """
    matrix = [dict() for _ in range(n)]
    for i, j, value in entries:
        matrix[i][j] = value
    structural = {(i, j) for i, j, _ in entries}
    ever = set(structural)  # every entry the run-time elimination reads or writes
    done_rows, done_cols = set(), set()
    while True:
        choice = None
        for i in range(n):
            row = matrix[i]
            if i in done_rows or any(v is None for v in row.values()):
                continue
            for j, v in sorted(row.items()):
                if j not in done_cols and v in _EXACT_PIVOTS:
                    key = (len(row), i, j)
                    if choice is None or key < choice[0]:
                        choice = (key, i, j)
        if choice is None:
            break
        _, f, c = choice
        pivot_row = matrix[f]
        targets = [r for r in range(n) if r not in done_rows and r != f and c in matrix[r]]
        columns = sorted(j for j in pivot_row if j != c)
        for r in targets:
            row, factor = matrix[r], None if matrix[r][c] is None else matrix[r][c] / pivot_row[c]
            for j in columns:
                ever.add((r, j))
                if factor is None or row.get(j, 0.0) is None or pivot_row[j] is None:
                    row[j] = None
                else:
                    row[j] = row.get(j, 0.0) - factor * pivot_row[j]
            del row[c]
        elim["pv"].append((f, c))
        elim["tg"] += targets
        elim["tg_ptr"].append(len(elim["tg"]))
        elim["cl"] += columns
        elim["cl_ptr"].append(len(elim["cl"]))
        done_rows.add(f)
        done_cols.add(c)
    rest_rows = [i for i in range(n) if i not in done_rows]
    rest_cols = [j for j in range(n) if j not in done_cols]
    elim["rem"] += list(zip(rest_rows, rest_cols, strict=True))
    elim["pv_ptr"].append(len(elim["pv"]))
    elim["rem_ptr"].append(len(elim["rem"]))
    # entries used at run time that Φ_qᵀ does not fill: the fill-in, and zeros of the remaining dense system
    rest = {(i, j) for i in rest_rows for j in rest_cols}
    elim["zero"] += sorted((ever | rest) - structural)
    elim["zero_ptr"].append(len(elim["zero"]))


def design_parameters(mech: Mechanism, lengths: np.ndarray):
    """Per-design inputs: ground coordinates (n_design, n_ground, 2), crank radius, step parameters [m]."""
    named = {name: lengths[:, n] for n, name in enumerate(mech.length_names)}
    n = lengths.shape[0]
    ground = np.stack(
        [np.stack([np.broadcast_to(x(named), (n,)), np.broadcast_to(y(named), (n,))], axis=-1)
         for x, y in mech.ground.values()], axis=1)  # fmt: skip
    radius = np.broadcast_to(mech.crank.length(named), (n,)).astype(float)
    steps = np.stack(
        [np.stack([np.broadcast_to(e(named), (n,)) for e in s.exprs], axis=-1) for s in mech.steps], axis=1
    )
    return np.ascontiguousarray(ground, dtype=float), np.ascontiguousarray(radius), np.ascontiguousarray(steps)


# --------------------------------------------------------------------------------------------- the kernel
def run(mech, lengths, assembly, settings, *, traces: bool):
    """Evaluate a batch on the fast path.

    Returns
    -------
    summary : dict of ndarray, per design (see :data:`SUMMARY_SCALARS`, :data:`SUMMARY_PER_PIN`, ``ok``, and
        ``dense``: the designs to evaluate on the dense path instead, see :data:`COND_MARGIN`)
    trace : dict of ndarray or None: ``pos``, ``vel`` (n_design, n_theta, n_point, 2), ``step_margin``,
        ``stance``, ``pin_force``, ``crank_torque``, ``energy_torque``, ``ill``
    """
    plan = make_plan(mech, assembly)
    ground, radius, steps = design_parameters(mech, lengths)
    n_design, n_theta = lengths.shape[0], settings.angles
    n_point, n_pin, n_step = len(mech.points), len(mech.pins), len(mech.steps)
    theta = 2.0 * np.pi * np.arange(n_theta) / n_theta
    scal = np.full((n_design, len(SUMMARY_SCALARS)), np.nan)
    per_pin = np.full((n_design, len(SUMMARY_PER_PIN), n_pin), np.nan)
    ok = np.zeros(n_design, dtype=np.bool_)
    shape_t = (n_design, n_theta) if traces else (0, n_theta)
    tr = {
        "pos": np.full(shape_t + (n_point, 2), np.nan),
        "vel": np.full(shape_t + (n_point, 2), np.nan),
        "step_margin": np.full(shape_t + (n_step,), np.nan),
        "stance": np.zeros(shape_t, dtype=np.bool_),
        "pin_force": np.full(shape_t + (n_pin, 2), np.nan),
        "crank_torque": np.full(shape_t, np.nan),
        "energy_torque": np.full(shape_t, np.nan),
        "ill": np.zeros(shape_t, dtype=np.bool_),
    }
    s = settings
    consts = np.array([s.omega, s.load, s.gravity, s.line_density, s.wear_coefficient, s.pin_radius,
                       mech.stance_fraction, s.cond_threshold / COND_BAND])  # fmt: skip
    i, f = plan.ints, plan.floats
    args = (
        theta, consts, _lanes_last(ground), radius, _lanes_last(steps),
        i["ground"], i["crank"], f["crank"], i["step_kind"], i["step_p"], f["step_sign"], i["bars"], i["body_first"],
        i["pins"], i["foot"], i["nz"], i["blk_ptr"], i["blk_rows"], i["blk_cols"], i["in_ptr"], i["ins"],
        i["off_ptr"], i["offs"], i["pv_ptr"], i["pv"], i["tg_ptr"], i["tg"], i["cl_ptr"], i["cl"], i["rem_ptr"],
        i["rem"], len(mech.bodies), ok, scal, per_pin, i["zero_ptr"], i["zero"],
    )  # fmt: skip
    if traces:
        function = trace_kernel(plan)
        if function is None:
            raise ValueError("no trace kernel for this mechanism: evaluate on the dense path (see trace_kernel)")
        trace_args = (tr["pos"], tr["vel"], tr["step_margin"], tr["stance"], tr["pin_force"], tr["crank_torque"],
                      tr["energy_torque"], tr["ill"])  # fmt: skip
        _run_threads(function, args + trace_args, n_design, _what(plan, function, traces=True))
    else:
        function = batch_kernel(plan)
        _run_threads(function, args, n_design, _what(plan, function, traces=False))
    summary = {name: scal[:, n] for n, name in enumerate(SUMMARY_SCALARS)}
    summary.update({name: per_pin[:, n] for n, name in enumerate(SUMMARY_PER_PIN)})
    summary["ok"] = ok
    _assembly_edges(mech, lengths, assembly, settings, summary, tr if traces else None)
    summary["dense"] = ok & ((summary["n_ill"] > 0) | near_lockup(lengths, summary["margin"], s.cond_threshold))
    return summary, (tr if traces else None)


def near_lockup(lengths, margin, cond_threshold: float) -> np.ndarray:
    """Designs whose margin is too small for the pivot test to be conclusive (see :data:`COND_MARGIN`).

    Parameters
    ----------
    lengths : ndarray, shape (n_design, n_length) [m]
    margin : ndarray, shape (n_design,) [-], the assembly margin
    cond_threshold : float [-]

    Returns
    -------
    ndarray, shape (n_design,) bool: margin < COND_MARGIN · max(1, 1 m / longest length) / cond_threshold
    """
    size = np.max(lengths, axis=1)  # [m]
    with np.errstate(invalid="ignore", divide="ignore"):
        return margin < COND_MARGIN * np.maximum(1.0, 1.0 / size) / cond_threshold


def _assembly_edges(mech, lengths, assembly, settings, summary, trace):
    """The rules of :mod:`linkwear.kinematics` at the edge of assembly, applied to the kernel's results in place.

    A design assembles only with a margin of at least :data:`~linkwear.kinematics.MARGIN_TOL` (the kernel tests
    >= 0) and only if it also assembles between the grid angles (:func:`~linkwear.kinematics.refine_margin`,
    from the traced step margins, or from the numpy kinematics of the designs whose margin is small). A design
    that fails either has NaN results, as any design that does not assemble, and its refined margin.
    """
    from . import kinematics

    ok, margin = summary["ok"], summary["margin"]
    traced = None if trace is None else trace["step_margin"]
    _between_grid(mech, lengths, assembly, kinematics.crank_angles(settings.angles), settings.omega, ok, margin, traced)
    for name, value in summary.items():
        if name not in ("ok", "margin"):
            value[~ok] = np.nan
    if trace is not None:
        for name in ("stance", "pin_force", "crank_torque", "energy_torque", "ill"):
            trace[name][~ok] = False if trace[name].dtype == bool else np.nan


def _grid_margins(mech, lengths, assembly, theta):
    """Every step's margin at each grid angle, shape (n_design, n_theta, n_step) [-], as
    :attr:`linkwear.kinematics.Kinematics.step_margin`, from the compiled positions kernel."""
    from . import fast_batch

    plan = make_plan(mech, assembly)
    ground, radius, steps = design_parameters(mech, lengths)
    i, f = plan.ints, plan.floats
    out = np.empty((lengths.shape[0], theta.size, len(mech.steps)))
    args = (theta, _lanes_last(ground), radius, _lanes_last(steps), i["ground"], i["crank"], f["crank"],
            i["step_kind"], i["step_p"], f["step_sign"], out)  # fmt: skip
    _run_threads(fast_batch.step_margin_kernel, args, lengths.shape[0], ("the step-margin kernel", MARGIN_SECONDS))
    return out


COND_BAND = 1e3
"""How far the fast path's pivot test stays from the dense path's cond(Φ_qᵀ) test (see :data:`COND_MARGIN`).

The fast path does not compute cond; it tests each angle's remaining pivots against max(1, reach) /
(cond_threshold / COND_BAND). Away from a lock-up, cond(Φ_qᵀ) is at most about 100 times the pivot test's
estimate max(1, reach) / smallest pivot (measured over the built-ins and random designs)."""

COND_MARGIN = 1e3
"""Near a lock-up a circle step's margin m tends to 0 and cond(Φ_qᵀ) grows like 1/m, faster than the pivot
test's estimate (like 1/√m), so the pivot test alone is not conclusive there. Φ_q mixes rows in metres with
unit rows, so cond(Φ_qᵀ) · m grows like 1 / size for legs smaller than a metre: with L the design's longest length,
cond(Φ_qᵀ) · m · min(1, L / 1 m) was about 14 at most for random designs of Jansen's leg up to 1e-10 from a
lock-up, at 1/100, 1/10, 1 and 10 times its size, and lower for the other built-ins (measured at 1/10, 1 and 10
times); cond(Φ_qᵀ) · m alone reached 2e4 for Jansen's leg at 1/100 scale (``tests/test_numerics.py``).

The rule (:func:`near_lockup`): a design stays on the fast path only when every angle passes the pivot test at
cond_threshold / :data:`COND_BAND` and its assembly margin is at least COND_MARGIN · max(1, 1 m / L) /
cond_threshold; both leave cond(Φ_qᵀ) at least 10 times below the threshold (with COND_MARGIN = 1e3, cond(Φ_qᵀ) ·
m · min(1, L) would have to reach 100; it stays below about 16). 1e4 with this size factor would send 12 times more
designs near Jansen's leg to the dense path (372 of 14271 at 2 % spread, six times the time) for no gain.
Every other design (an ill angle, or one these tests cannot decide) is handed to the dense path
(``summary["dense"]``), which computes cond and classifies the angles itself, so both paths classify the same
angles as ill for any threshold. At the default threshold 1e8 that is a margin below 1e-5 · max(1, 1 m / L)
(1.5e-4 for Jansen's leg, whose own margin is 0.012); the built-ins' defaults stay on the fast path."""


GENERATED = os.environ.get("LINKWEAR_GENERATED", "1") != "0"
"""Use the batch kernel generated for the mechanism (:mod:`linkwear.fast_codegen`); LINKWEAR_GENERATED=0 runs
the generic table-driven kernel of :mod:`linkwear.fast_batch` for summaries (same plan, same bits) and the
dense path for traces."""


MAX_GENERATED_BODIES = 20
"""Largest mechanism (in bodies) that gets a generated kernel. Its first compile grows slowly with the mechanism
(CPU time on a 2-core AMD EPYC, AVX2, once the shared helpers are compiled: Klann, 5 bodies, Jansen, 7, and
Strider, the largest built-in with 9, about 6-7 s each; a 19-body chain about 11 s); above this size the generic
kernel runs it, compiled once for every mechanism, and traces come from the dense path."""

MAX_GENERIC_BODIES = 80
"""Largest mechanism (in bodies) for the generic kernel, whose scratch matrix holds (3 x bodies)^2 numbers per
vector lane (60 MB at 80 bodies); larger ones are evaluated on the dense path."""

GENERIC_SECONDS = 30
"""Expected first compile of the generic kernel [s] (once per installation; cached afterwards)."""

MARGIN_SECONDS = 5
"""Expected first compile of the assembly-margin kernel [s] (once per installation; cached afterwards)."""


def too_large(mech: Mechanism) -> bool:
    """Whether the mechanism is too large for either fast kernel (then it runs on the dense path)."""
    if len(mech.bodies) > MAX_GENERIC_BODIES:
        _notice(f"{mech.name} has {len(mech.bodies)} bodies, more than the {MAX_GENERIC_BODIES} of the fast kernels; "
                "using the dense path")  # fmt: skip
        return True
    return False


def generated_size_ok(plan: Plan) -> bool:
    """Whether the plan is small enough for a generated kernel (:data:`MAX_GENERATED_BODIES`); says so if not."""
    n_body = len(plan.ints["body_first"])
    if n_body <= MAX_GENERATED_BODIES:
        return True
    _notice(f"{plan.name} has {n_body} bodies, more than the {MAX_GENERATED_BODIES} that generated kernels are "
            "made for (their compile time grows with the mechanism); using the generic kernel, and the dense "
            "path for traces")  # fmt: skip
    return False


def _what(plan: Plan, function, *, traces: bool):
    """What compiling ``function`` for the plan is, for :class:`Compiling`: its description and seconds."""
    from . import fast_batch, fast_codegen

    if function is fast_batch.kernel:
        return "the generic fast kernel", GENERIC_SECONDS
    kind = "trace-writing fast kernel" if traces else "fast kernel"
    return f"the {kind} for {plan.name or 'this mechanism'}", fast_codegen.compile_seconds(plan)


class Compiling:
    """Say on stderr that a kernel is compiling, if its first call has not returned after :data:`DELAY` s.

    One line names the kernel and the expected time; on a terminal it then counts the seconds in place, and
    elsewhere a line follows every :data:`EVERY` s, so that a compile never looks like a hang."""

    DELAY = 1.0
    EVERY = 10.0

    def __init__(self, what: str, seconds: float):
        self.what, self.seconds = what, seconds

    def __enter__(self):
        self.done = threading.Event()
        self.start = time.monotonic()
        self.shown = False
        self.thread = threading.Thread(target=self._watch, daemon=True)
        self.thread.start()
        return self

    def _watch(self):
        if self.done.wait(self.DELAY):
            return
        tty = sys.stderr.isatty()
        line = f"linkwear: compiling {self.what} (first use, about {self.seconds:.0f} s; cached afterwards)"
        print(line + (" ..." if tty else ""), end="" if tty else "\n", file=sys.stderr, flush=True)
        self.shown = True
        step = 1.0 if tty else self.EVERY
        while not self.done.wait(step):
            elapsed = time.monotonic() - self.start
            if tty:
                print(f"\r{line} ... {elapsed:.0f} s", end="", file=sys.stderr, flush=True)
            else:
                print(f"linkwear: still compiling {self.what} ({elapsed:.0f} s)", file=sys.stderr, flush=True)

    def __exit__(self, *exc):
        self.done.set()
        self.thread.join()
        if self.shown and sys.stderr.isatty():
            print(f" done in {time.monotonic() - self.start:.0f} s", file=sys.stderr, flush=True)
        return False


def batch_kernel(plan: Plan):
    """The summaries kernel for a plan: the generated one where it covers the plan, else the generic one."""
    from . import fast_batch

    module = _generated(plan)
    return fast_batch.kernel if module is None else module.kernel


def trace_kernel(plan: Plan):
    """The kernel that also writes per-angle traces: the generated one, or None where there is none (a plan
    the generator does not cover, LINKWEAR_GENERATED=0, no writable cache folder); the caller then evaluates
    on the dense path (the reference: the same traces to 1e-9, and cond as well)."""
    module = _generated(plan)
    return None if module is None else module.kernel_traces


def _generated(plan: Plan):
    """The plan's generated kernel module, or None (not covered, LINKWEAR_GENERATED=0, no cache folder)."""
    from . import fast_codegen

    if not GENERATED or not generated_size_ok(plan):
        return None
    try:
        return fast_codegen.module(plan)
    except OSError as error:  # pragma: no cover - no writable cache folder at all
        warnings.warn(f"linkwear: generated kernels unavailable ({error}); using the generic kernel and the "
                      "dense path for traces", stacklevel=3)  # fmt: skip
        return None


def traces_available(mech: Mechanism, assembly: str) -> bool:
    """Whether :func:`run` can give traces for this mechanism and mode (see :func:`trace_kernel`)."""
    return trace_kernel(make_plan(mech, assembly)) is not None


def assembly_margin(mech: Mechanism, lengths: np.ndarray, assembly: str, angles: int):
    """Which designs assemble at every crank angle, and their margin, from positions alone (fast).

    The same rules as :func:`linkwear.evaluate.evaluate`: a margin of at least
    :data:`~linkwear.kinematics.MARGIN_TOL`, and assembly between the grid angles.

    Returns
    -------
    assembles : ndarray, shape (n_design,) bool
    margin : ndarray, shape (n_design,) [-], as :attr:`linkwear.kinematics.Kinematics.margin`
    """
    from . import fast_batch

    plan = make_plan(mech, assembly)
    ground, radius, steps = design_parameters(mech, lengths)
    n_design = lengths.shape[0]
    ok, margin = np.zeros(n_design, dtype=np.bool_), np.full(n_design, np.nan)
    i, f = plan.ints, plan.floats
    theta = 2.0 * np.pi * np.arange(angles) / angles
    args = (theta, _lanes_last(ground), radius, _lanes_last(steps), i["ground"], i["crank"], f["crank"],
            i["step_kind"], i["step_p"], f["step_sign"], ok, margin)  # fmt: skip
    _run_threads(fast_batch.margin_kernel, args, n_design, ("the assembly-margin kernel", MARGIN_SECONDS))
    _between_grid(mech, lengths, assembly, theta, 1.0, ok, margin)
    return ok, margin


_REFINE_CHUNK = 256
"""Designs whose step margins are held at once by :func:`_between_grid` (8 x angles x steps bytes each)."""


def _between_grid(mech, lengths, assembly, theta, omega, ok, margin, traced=None):
    """evaluate's rules at the edge of assembly, in place on ``ok`` and ``margin`` (n_design,): a margin of at least
    :data:`~linkwear.kinematics.MARGIN_TOL`, and assembly between the grid angles for the designs whose margin is
    below :data:`~linkwear.kinematics.REFINE_BELOW`, from their step margins (``traced``, or the compiled positions
    kernel), :data:`_REFINE_CHUNK` designs at a time."""
    from . import kinematics

    with np.errstate(invalid="ignore"):
        ok &= margin >= kinematics.MARGIN_TOL
        near = np.flatnonzero(ok & (margin < kinematics.REFINE_BELOW))
    for start in range(0, near.size, _REFINE_CHUNK):
        these = near[start : start + _REFINE_CHUNK]
        if traced is not None:
            step_margin = traced[these]
        else:
            step_margin = _grid_margins(mech, lengths[these], assembly, theta)
        fails, refined, _, _ = kinematics.between_grid_failure(mech, lengths[these], assembly, theta, omega,
                                                               step_margin)  # fmt: skip
        ok[these[fails]] = False
        margin[these[fails]] = refined[fails]


def _lanes_last(array):
    """(n_design, a, b) -> contiguous (a, b, n_design): the batch kernel's lanes read the design axis."""
    return np.ascontiguousarray(array.transpose(1, 2, 0))


THREADS = int(os.environ.get("LINKWEAR_THREADS", "0")) or (os.cpu_count() or 1)
"""Threads that share a batch (the kernel releases the GIL); set LINKWEAR_THREADS to override."""


_PIECE = 256
"""Designs per task handed to a thread (two chunks of the batch kernel), so tasks balance over busy cores."""


def _run_threads(function, args, n_design: int, what=None):
    """Run a kernel over the designs in slices of about :data:`_PIECE`, on :data:`THREADS` threads.

    The kernel releases the GIL. Slices are handed out as threads come free, so a core slowed by other work
    takes fewer of them; every design is computed by the same code whatever slice it is in. ``what`` is
    ``(description, expected seconds)`` of the kernel's compile, announced if its first call takes a while.
    """
    if what is not None and AVAILABLE and not getattr(function, "signatures", True):
        with Compiling(*what):
            function(*args, 0, 0)  # no designs: loads the kernel from the cache, or compiles it
    threads = max(1, min(THREADS, n_design // 32))
    if threads == 1:
        function(*args, 0, n_design)
        return
    pieces = max(threads, -(-n_design // _PIECE))
    edges = np.linspace(0, n_design, pieces + 1).astype(int)
    pool = _thread_pool()
    futures = [pool.submit(function, *args, a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    wait(futures)  # every slice finished (also when one failed) before a result or an error is passed on
    for future in futures:
        future.result()


_POOL = {"pid": None, "pool": None}


def _thread_pool() -> ThreadPoolExecutor:
    """The process's pool of :data:`THREADS` threads for :func:`_run_threads`, started once (not per batch:
    starting threads cost more than a small batch's kernel, and the studies call it thousands of times). A forked
    worker process starts its own (the parent's threads do not exist there)."""
    if _POOL["pid"] != os.getpid():
        _POOL["pool"], _POOL["pid"] = ThreadPoolExecutor(THREADS, thread_name_prefix="linkwear-fast"), os.getpid()
    return _POOL["pool"]


def _jit(function=None, *, inline=False):
    """Compile with numba (GIL released) when it is installed; else leave as Python.

    The compiled form is cached in the private kernel folder (:func:`cache_folder`, under ``numba/``), not in
    numba's own places (``__pycache__`` next to the package, ``NUMBA_CACHE_DIR`` or a user-wide folder), so that
    every cache index numba loads (a pickle) sits in a folder that only this user can write; without such a
    folder nothing is cached. ``inline=True`` inlines the function into its callers at numba's IR level: the
    hot helpers are called per angle, and a call that passes arrays costs reference-count updates on each of them.
    """
    if function is None:
        return lambda f: _jit(f, inline=inline)
    if not AVAILABLE:
        return function
    options = {"nogil": True, "error_model": "numpy"}
    if inline:
        options["inline"] = "always"
    folder = cache_folder()
    with numba_cache_in(folder):
        return numba.njit(cache=folder is not None, **options)(function)


# ------------------------------------------------------------------------------------- the private cache
CACHE_ENV = "LINKWEAR_CACHE_DIR"


class numba_cache_in:  # noqa: N801 - used like a function, in ``with`` statements
    """While active, numba functions decorated with ``cache=True`` keep their cache in ``folder/numba``.

    numba picks a function's cache place when it is decorated, from ``numba.config.CACHE_DIR`` (or the
    locator classes named in ``NUMBA_CACHE_LOCATOR_CLASSES``); both are set for the decoration only.
    """

    def __init__(self, folder):
        self.folder = folder

    def __enter__(self):
        if numba is None or self.folder is None:
            return self
        config = numba.core.config
        self.saved = (config.CACHE_DIR, getattr(config, "CACHE_LOCATOR_CLASSES", ""))
        config.CACHE_DIR = str(Path(self.folder) / "numba")
        if hasattr(config, "CACHE_LOCATOR_CLASSES"):
            config.CACHE_LOCATOR_CLASSES = ""
        return self

    def __exit__(self, *exc):
        if numba is not None and self.folder is not None:
            config = numba.core.config
            config.CACHE_DIR = self.saved[0]
            if hasattr(config, "CACHE_LOCATOR_CLASSES"):
                config.CACHE_LOCATOR_CLASSES = self.saved[1]
        return False


def _uid():
    return os.getuid() if hasattr(os, "getuid") else None


def not_private(path) -> str | None:
    """Why ``path`` may not hold linkwear's cache (another owner, or writable by group or others), or None.

    A symbolic link counts as its target, and must itself be owned by this user."""
    try:
        st, link = os.stat(path), os.lstat(path)
    except OSError as error:
        return f"cannot be read ({error.strerror})"
    uid = _uid()
    if uid is not None and (st.st_uid != uid or link.st_uid != uid):
        return f"is owned by another user (uid {st.st_uid if st.st_uid != uid else link.st_uid}, not {uid})"
    if uid is not None and st.st_mode & 0o022:
        return f"can be written by other users (mode {stat.S_IMODE(st.st_mode):04o}; linkwear needs 0700)"
    return None


def _private_dir(folder: Path, own: int = 0) -> str | None:
    """Create ``folder`` (and its missing parents) with mode 0700; why it may not be used, or None.

    Checked: the folder, the parents made here, and ``own`` more parents that are linkwear's."""
    created = []
    for parent in reversed([folder, *folder.parents]):
        if not parent.exists():
            try:
                parent.mkdir(mode=0o700)
                created.append(parent)
            except FileExistsError:  # another process made it just now
                pass
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder} is not a folder")
    for path in [folder, *list(folder.parents)[:own], *created]:
        problem = not_private(path)
        if problem:
            return f"{path} {problem}"
    probe = folder / f".probe-{os.getpid()}"
    probe.write_text("")
    probe.unlink()
    return None


def scrub(folder: Path) -> list:
    """Delete from the cache folder what linkwear did not write: entries owned by another user, writable by
    others, or symbolic links. Returns the paths removed."""
    removed = []
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = Path(root) / name
            if path.is_symlink() or not_private(path):
                try:
                    shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()
                except OSError:  # pragma: no cover - the folder is ours, so this does not happen
                    continue
                removed.append(path)
        dirs[:] = [d for d in dirs if (Path(root) / d).exists()]
    return removed


_FOLDERS: dict = {}
_FOLDER_LOCK = threading.RLock()


def cache_folder() -> Path | None:
    """The private folder for generated kernels and numba's cache files, or None (then nothing is cached).

    The first usable one of ``$LINKWEAR_CACHE_DIR``, ``$XDG_CACHE_HOME/linkwear/kernels`` (default
    ``~/.cache/linkwear/kernels``) and ``linkwear-UID`` in the temp directory. Missing folders are made with
    mode 0700. A folder that another user owns, or that others can write to, is never used: linkwear says so
    in one line on stderr and works in a fresh private folder instead (removed at exit), which this process's
    workers inherit through ``LINKWEAR_CACHE_DIR``. Entries that linkwear did not write are removed
    (:func:`scrub`) before anything in the folder is read.
    """
    chosen = os.environ.get(CACHE_ENV)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates = [Path(chosen)] if chosen else []
    candidates.append(Path(base) / "linkwear" / "kernels")
    candidates.append(Path(tempfile.gettempdir()) / f"linkwear-{_uid() or 0}")
    key = tuple(candidates)
    with _FOLDER_LOCK:
        if key not in _FOLDERS:
            folder = _choose(candidates, chosen)
            if folder is not None:
                clean(folder)
            _FOLDERS[key] = folder
        return _FOLDERS[key]


def clean(folder: Path):
    """:func:`scrub` the folder, and say in one line what was removed."""
    removed = scrub(folder)
    if removed:
        _notice(f"removed {len(removed)} file(s) that linkwear did not write from the kernel cache folder {folder} "
                f"(e.g. {removed[0].name})")  # fmt: skip


def _choose(candidates, chosen):
    for n, folder in enumerate(candidates):
        try:
            problem = _private_dir(folder, own=1 if n == len(candidates) - 2 else 0)  # ~/.cache/linkwear too
        except OSError:
            continue  # cannot be made or written: try the next one
        if problem:
            fresh = _fresh_folder()
            where = f"a fresh private folder {fresh}" if fresh else "no cache (every run compiles)"
            _notice(f"not using the kernel cache folder: {problem}; using {where}")
            return fresh
        if chosen and folder != Path(chosen):
            _notice(f"{CACHE_ENV}={chosen} is not writable; generated kernels go to {folder}")
        return folder
    fresh = _fresh_folder()
    if fresh is None:
        _notice("no writable folder for compiled kernels (set LINKWEAR_CACHE_DIR); nothing is cached")
    return fresh


def _fresh_folder() -> Path | None:
    try:
        fresh = Path(tempfile.mkdtemp(prefix="linkwear-kernels-"))  # mode 0700, this user's
    except OSError:
        return None
    atexit.register(shutil.rmtree, fresh, True)
    os.environ[CACHE_ENV] = str(fresh)  # pool and local Dask workers started from here share it
    return fresh


_NOTICES: set = set()


def _notice(message: str):
    """One line on stderr, once per process."""
    if message not in _NOTICES:
        _NOTICES.add(message)
        print(f"linkwear: {message}", file=sys.stderr, flush=True)
