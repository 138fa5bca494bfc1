"""The fast evaluation path: the mechanism's plan, and the compiled kernel that gives per-angle traces.

The dense reference (:func:`linkwear.dynamics.solve_dense`) solves the 3n x 3n system Φ_qᵀ λ = Q - M q̈ at every
angle. Here the same system is put into block-triangular form once per mechanism (a Dulmage-Mendelsohn
decomposition of its sparsity pattern: a maximum matching, then strongly connected components in topological
order). For a leg built of dyads the blocks are the dyads' statics, 3 x 3 to 6 x 6; inside each block the
constant ±1 force rows are eliminated with pivots fixed in advance, which leaves a 2 x 2 system per dyad, so the
per-angle work is O(bodies). :func:`run` evaluates a batch: with traces, one design at a time in the kernel
below; without (as every study calls it), 128 designs at a time in vector lanes, by the kernel that
:mod:`linkwear.fast_codegen` writes out for the mechanism's plan (the generic, table-driven
:mod:`linkwear.fast_batch` kernel where the generator does not cover a plan, or with LINKWEAR_GENERATED=0).
All run on threads over slices of the batch.

The block-triangular solve is exact (it is Gaussian elimination in a different order), so the fast path agrees
with the reference to rounding; `tests/test_fast.py` asserts agreement to 1e-9 relative. Two outputs differ by
design: cond(Φ_qᵀ) is not computed (NaN; the dense path computes it), and an angle counts as ill-conditioned when
a remaining pivot (or 2 x 2 determinant, relative to its entries) falls below max(1, reach) / cond_threshold,
reach being the largest lever arm. A design with any such angle is re-evaluated by the dense path, which solves
those angles by least squares, so the reported numbers keep the reference's meaning.

Without numba the evaluator falls back to the dense path with a one-line notice.
"""

from __future__ import annotations

import math
import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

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
    return Plan(ints=ints, floats=floats)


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
    summary : dict of ndarray, per design (see :data:`SUMMARY_SCALARS`, :data:`SUMMARY_PER_PIN`, ``ok``)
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
                       mech.stance_fraction, s.cond_threshold])  # fmt: skip
    i, f = plan.ints, plan.floats
    tables = (
        theta, consts, ground, radius, steps,
        i["ground"], i["crank"], f["crank"], i["step_kind"], i["step_p"], f["step_sign"], i["bars"], i["body_first"],
        i["pins"], i["foot"], i["nz"], i["blk_ptr"], i["blk_rows"], i["blk_cols"], i["in_ptr"], i["ins"],
        i["off_ptr"], i["offs"], i["pv_ptr"], i["pv"], i["tg_ptr"], i["tg"], i["cl_ptr"], i["cl"], i["rem_ptr"],
        i["rem"], len(mech.bodies), ok, scal, per_pin,
    )  # fmt: skip
    zeros = (i["zero_ptr"], i["zero"])
    if traces:
        trace_args = (traces, tr["pos"], tr["vel"], tr["step_margin"], tr["stance"], tr["pin_force"],
                      tr["crank_torque"], tr["energy_torque"], tr["ill"])  # fmt: skip
        _run_threads(kernel, tables + trace_args, n_design)
    else:
        lanes = (_lanes_last(ground), radius, _lanes_last(steps))
        _run_threads(batch_kernel(plan), tables[:2] + lanes + tables[5:] + zeros, n_design)
    summary = {name: scal[:, n] for n, name in enumerate(SUMMARY_SCALARS)}
    summary.update({name: per_pin[:, n] for n, name in enumerate(SUMMARY_PER_PIN)})
    summary["ok"] = ok
    return summary, (tr if traces else None)


GENERATED = os.environ.get("LINKWEAR_GENERATED", "1") != "0"
"""Use the batch kernel generated for the mechanism (:mod:`linkwear.fast_codegen`); LINKWEAR_GENERATED=0 runs
the generic table-driven kernel of :mod:`linkwear.fast_batch` instead (same plan, same numbers to rounding)."""


def batch_kernel(plan: Plan):
    """The summaries kernel for a plan: the generated one where it covers the plan, else the generic one."""
    from . import fast_batch, fast_codegen

    if GENERATED:
        try:
            function = fast_codegen.batch_kernel(plan)
        except OSError as error:  # pragma: no cover - no writable cache folder at all
            warnings.warn(f"linkwear: generated kernels unavailable ({error}); using the generic kernel", stacklevel=2)
            function = None
        if function is not None:
            return function
    return fast_batch.kernel


def assembly_margin(mech: Mechanism, lengths: np.ndarray, assembly: str, angles: int):
    """Which designs assemble at every crank angle, and their margin, from positions alone (fast).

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
    _run_threads(fast_batch.margin_kernel, args, n_design)
    return ok, margin


def _lanes_last(array):
    """(n_design, a, b) -> contiguous (a, b, n_design): the batch kernel's lanes read the design axis."""
    return np.ascontiguousarray(array.transpose(1, 2, 0))


THREADS = int(os.environ.get("LINKWEAR_THREADS", "0")) or (os.cpu_count() or 1)
"""Threads that share a batch (the kernel releases the GIL); set LINKWEAR_THREADS to override."""


_PIECE = 256
"""Designs per task handed to a thread (two chunks of the batch kernel), so tasks balance over busy cores."""


def _run_threads(function, args, n_design: int):
    """Run a kernel over the designs in slices of about :data:`_PIECE`, on :data:`THREADS` threads.

    The kernel releases the GIL. Slices are handed out as threads come free, so a core slowed by other work
    takes fewer of them; every design is computed by the same code whatever slice it is in.
    """
    threads = max(1, min(THREADS, n_design // 32))
    if threads == 1:
        function(*args, 0, n_design)
        return
    pieces = max(threads, -(-n_design // _PIECE))
    edges = np.linspace(0, n_design, pieces + 1).astype(int)
    with ThreadPoolExecutor(threads) as pool:
        for future in [pool.submit(function, *args, a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]:
            future.result()


def _jit(function=None, *, inline=False):
    """Compile with numba (cached on disk, GIL released) when it is installed; else leave as Python.

    ``inline=True`` inlines the function into its callers at numba's IR level: the hot helpers are called
    per angle, and a call that passes arrays costs reference-count updates on each of them.
    """
    if function is None:
        return lambda f: _jit(f, inline=inline)
    if not AVAILABLE:
        return function
    options = {"cache": True, "nogil": True, "error_model": "numpy"}
    if inline:
        options["inline"] = "always"
    return numba.njit(**options)(function)



@_jit
def wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi

@_jit
def kinematics(d, theta, omega, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, P, V, A, marg):
    """Pass 1: every point at every angle; returns (assembles, margin)."""
    n_t = theta.shape[0]
    ctr, tip = crank[0], crank[1]
    direction, phase = crank_f[0], crank_f[1]
    ok, worst = True, np.inf
    for t in range(n_t):
        for g in range(g_idx.shape[0]):
            k = g_idx[g]
            P[t, k, 0], P[t, k, 1] = ground[d, g, 0], ground[d, g, 1]
            V[t, k, 0] = V[t, k, 1] = A[t, k, 0] = A[t, k, 1] = 0.0
        ang = direction * theta[t] + phase
        c, s, r = math.cos(ang), math.sin(ang), radius[d]
        P[t, tip, 0], P[t, tip, 1] = P[t, ctr, 0] + r * c, P[t, ctr, 1] + r * s
        V[t, tip, 0], V[t, tip, 1] = -direction * omega * r * s, direction * omega * r * c
        A[t, tip, 0], A[t, tip, 1] = -omega * omega * r * c, -omega * omega * r * s
        for n in range(kind.shape[0]):
            i1, i2, o = sp[n, 0], sp[n, 1], sp[n, 2]
            e1, e2 = steps[d, n, 0], steps[d, n, 1]
            if kind[n] == 0:
                m = circle(P, V, A, t, i1, i2, o, e1, e2, sign[n])
            else:
                attach(P, V, A, t, i1, i2, o, e1, e2)
                m = 1.0
            marg[t, n] = m
            if m < 0.0:
                ok = False
            if m < worst:
                worst = m
    return ok, worst

@_jit(inline=True)
def circle(P, V, A, t, i1, i2, o, r1, r2, sgn):
    dx, dy = P[t, i2, 0] - P[t, i1, 0], P[t, i2, 1] - P[t, i1, 1]
    dist = math.sqrt(dx * dx + dy * dy)
    m = min(r1 + r2 - dist, dist - abs(r1 - r2)) / (r1 + r2)
    along = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist)
    h2 = r1 * r1 - along * along
    height = sgn * math.sqrt(h2) if h2 >= 0.0 else np.nan
    ux, uy = dx / dist, dy / dist
    x, y = P[t, i1, 0] + along * ux - height * uy, P[t, i1, 1] + along * uy + height * ux
    P[t, o, 0], P[t, o, 1] = x, y
    a1x, a1y, a2x, a2y = x - P[t, i1, 0], y - P[t, i1, 1], x - P[t, i2, 0], y - P[t, i2, 1]
    det = a1x * a2y - a1y * a2x
    b1 = a1x * V[t, i1, 0] + a1y * V[t, i1, 1]
    b2 = a2x * V[t, i2, 0] + a2y * V[t, i2, 1]
    vx, vy = (b1 * a2y - b2 * a1y) / det, (a1x * b2 - a2x * b1) / det
    V[t, o, 0], V[t, o, 1] = vx, vy
    w1x, w1y, w2x, w2y = vx - V[t, i1, 0], vy - V[t, i1, 1], vx - V[t, i2, 0], vy - V[t, i2, 1]
    c1 = a1x * A[t, i1, 0] + a1y * A[t, i1, 1] - (w1x * w1x + w1y * w1y)
    c2 = a2x * A[t, i2, 0] + a2y * A[t, i2, 1] - (w2x * w2x + w2y * w2y)
    A[t, o, 0], A[t, o, 1] = (c1 * a2y - c2 * a1y) / det, (a1x * c2 - a2x * c1) / det
    return m if m == m else np.inf  # NaN (an earlier step failed) does not lower the margin

@_jit(inline=True)
def attach(P, V, A, t, i1, i2, o, along, across):
    dx, dy = P[t, i2, 0] - P[t, i1, 0], P[t, i2, 1] - P[t, i1, 1]
    length = math.sqrt(dx * dx + dy * dy)
    u, v = along / length, across / length
    for X in (P, V, A):
        rx, ry = X[t, i2, 0] - X[t, i1, 0], X[t, i2, 1] - X[t, i1, 1]
        X[t, o, 0] = X[t, i1, 0] + u * rx - v * ry
        X[t, o, 1] = X[t, i1, 1] + u * ry + v * rx

@_jit
def mass_model(P, bars, n_body, rho):
    """Masses, inertias about the centre of mass, and bar masses, from the configuration at angle 0."""
    mass, inertia = np.zeros(n_body), np.zeros(n_body)
    bar_mass = np.empty(bars.shape[0])
    cmx, cmy = np.zeros(n_body), np.zeros(n_body)
    for k in range(bars.shape[0]):
        b, p, q = bars[k, 0], bars[k, 1], bars[k, 2]
        dx, dy = P[0, q, 0] - P[0, p, 0], P[0, q, 1] - P[0, p, 1]
        bar_mass[k] = rho * math.sqrt(dx * dx + dy * dy)
        mass[b] += bar_mass[k]
    for k in range(bars.shape[0]):
        b, p, q = bars[k, 0], bars[k, 1], bars[k, 2]
        w = 0.5 * bar_mass[k] / mass[b]
        cmx[b] += w * (P[0, p, 0] + P[0, q, 0])
        cmy[b] += w * (P[0, p, 1] + P[0, q, 1])
    for k in range(bars.shape[0]):
        b, p, q = bars[k, 0], bars[k, 1], bars[k, 2]
        dx, dy = P[0, q, 0] - P[0, p, 0], P[0, q, 1] - P[0, p, 1]
        mx, my = 0.5 * (P[0, p, 0] + P[0, q, 0]) - cmx[b], 0.5 * (P[0, p, 1] + P[0, q, 1]) - cmy[b]
        inertia[b] += bar_mass[k] * ((dx * dx + dy * dy) / 12.0 + mx * mx + my * my)
    return mass, inertia, bar_mass

@_jit(inline=True)
def body_state(P, V, A, t, bars, wbar, first, cm, phi):
    """Centre-of-mass position/velocity/acceleration and φ, φ̇, φ̈ of every body at angle t."""
    cm[:] = 0.0
    for k in range(bars.shape[0]):
        b, p, q = bars[k, 0], bars[k, 1], bars[k, 2]
        w = wbar[k]
        for j in range(2):
            cm[b, 0, j] += w * (P[t, p, j] + P[t, q, j])
            cm[b, 1, j] += w * (V[t, p, j] + V[t, q, j])
            cm[b, 2, j] += w * (A[t, p, j] + A[t, q, j])
    for b in range(first.shape[0]):
        p, q = first[b, 0], first[b, 1]
        dx, dy = P[t, q, 0] - P[t, p, 0], P[t, q, 1] - P[t, p, 1]
        vx, vy = V[t, q, 0] - V[t, p, 0], V[t, q, 1] - V[t, p, 1]
        ax, ay = A[t, q, 0] - A[t, p, 0], A[t, q, 1] - A[t, p, 1]
        sq = dx * dx + dy * dy
        cr = dx * vy - dy * vx
        phi[b, 0] = math.atan2(dy, dx)
        phi[b, 1] = cr / sq
        phi[b, 2] = (dx * ay - dy * ax) / sq - 2.0 * (dx * vx + dy * vy) * cr / (sq * sq)

@_jit(inline=True)
def solve_blocks(vals, rhs, lam, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg,
                 cl_ptr, cl, rem_ptr, rem, M, x, z, R, y, tiny):
    """Solve Φ_qᵀ λ = rhs block by block; returns False when a remaining pivot is below ``tiny``.

    Each block: planned eliminations on its constant force rows, a small dense solve with partial pivoting
    of what remains, then back-substitution (see :func:`_static_elimination`).
    """
    good = True
    for k in range(blk_ptr.shape[0] - 1):
        n = blk_ptr[k + 1] - blk_ptr[k]
        r0 = blk_ptr[k]
        for i in range(n):
            x[i] = rhs[blk_rows[r0 + i]]
            for j in range(n):
                M[i, j] = 0.0
        for e in range(in_ptr[k], in_ptr[k + 1]):
            M[ins[e, 0], ins[e, 1]] = vals[ins[e, 2]]
        for e in range(off_ptr[k], off_ptr[k + 1]):
            x[offs[e, 0]] -= vals[offs[e, 2]] * lam[offs[e, 1]]
        for s in range(pv_ptr[k], pv_ptr[k + 1]):
            f, c = pv[s, 0], pv[s, 1]
            inv = 1.0 / M[f, c]
            for e in range(tg_ptr[s], tg_ptr[s + 1]):
                r = tg[e]
                factor = M[r, c] * inv
                for q in range(cl_ptr[s], cl_ptr[s + 1]):
                    M[r, cl[q]] -= factor * M[f, cl[q]]
                x[r] -= factor * x[f]
        m = rem_ptr[k + 1] - rem_ptr[k]
        for i in range(m):
            y[i] = x[rem[rem_ptr[k] + i, 0]]
            for j in range(m):
                R[i, j] = M[rem[rem_ptr[k] + i, 0], rem[rem_ptr[k] + j, 1]]
        if m == 1:
            good = good and abs(R[0, 0]) > tiny
            y[0] = y[0] / R[0, 0]
        elif m == 2:  # Cramer's rule, the common case: the two moment equations of a dyad
            det = R[0, 0] * R[1, 1] - R[0, 1] * R[1, 0]
            big = max(abs(R[0, 0]), abs(R[0, 1]), abs(R[1, 0]), abs(R[1, 1]))
            good = good and abs(det) > tiny * big
            y0 = (y[0] * R[1, 1] - R[0, 1] * y[1]) / det
            y[1] = (R[0, 0] * y[1] - R[1, 0] * y[0]) / det
            y[0] = y0
        elif m > 2 and not gauss(R, y, m, tiny):
            good = False
        for i in range(m):
            z[rem[rem_ptr[k] + i, 1]] = y[i]  # z: the unknowns, by local column; x: right-hand sides, by row
        for s in range(pv_ptr[k + 1] - 1, pv_ptr[k] - 1, -1):
            f, c = pv[s, 0], pv[s, 1]
            acc = x[f]
            for q in range(cl_ptr[s], cl_ptr[s + 1]):
                acc -= M[f, cl[q]] * z[cl[q]]
            z[c] = acc / M[f, c]
        for j in range(n):
            lam[blk_cols[r0 + j]] = z[j]
    return good


@_jit(inline=True)
def gauss(M, x, n, tiny):
    """In-place Gaussian elimination with partial pivoting; the solution replaces x."""
    good = True
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[piv, c]):
                piv = r
        if abs(M[piv, c]) <= tiny:
            good = False
        if piv != c:
            for j in range(n):
                M[c, j], M[piv, j] = M[piv, j], M[c, j]
            x[c], x[piv] = x[piv], x[c]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            if f != 0.0:
                for j in range(c + 1, n):
                    M[r, j] -= f * M[c, j]
                x[r] -= f * x[c]
    for c in range(n - 1, -1, -1):
        acc = x[c]
        for j in range(c + 1, n):
            acc -= M[c, j] * x[j]
        x[c] = acc / M[c, c]
    return good

@_jit
def gait_metrics(P, V, foot, frac, out):
    n_t = P.shape[0]
    lo, hi = np.inf, -np.inf
    for t in range(n_t):
        lo, hi = min(lo, P[t, foot, 1]), max(hi, P[t, foot, 1])
    limit = lo + frac * (hi - lo)
    count, xmin, xmax, ysum, vsum = 0, np.inf, -np.inf, 0.0, 0.0
    stance = np.zeros(n_t, dtype=np.bool_)
    for t in range(n_t):
        if P[t, foot, 1] <= limit:
            stance[t] = True
            count += 1
            xmin, xmax = min(xmin, P[t, foot, 0]), max(xmax, P[t, foot, 0])
            ysum += P[t, foot, 1]
            vsum += abs(V[t, foot, 0])
    ymean, vmean = ysum / count, vsum / count
    yvar, vvar = 0.0, 0.0
    for t in range(n_t):
        if stance[t]:
            yvar += (P[t, foot, 1] - ymean) ** 2
            vvar += (abs(V[t, foot, 0]) - vmean) ** 2
    step = xmax - xmin
    out[1], out[2], out[3] = count / n_t, step, hi - ymean
    out[4], out[5] = math.sqrt(yvar / count) / step, math.sqrt(vvar / count) / vmean
    return stance

@_jit
def one_design(d, theta, consts, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, bars, first,
               pins, foot, nz, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg,
               cl_ptr, cl, rem_ptr, rem, n_body,
               ok, scal, per_pin, traces, t_pos, t_vel, t_marg, t_stance, t_force, t_torque, t_energy, t_ill):
    omega, load, grav, rho, wear_k, r_pin, frac, thr = (consts[0], consts[1], consts[2], consts[3],
                                                        consts[4], consts[5], consts[6], consts[7])
    n_t, n_pt, n_pin, n_nz = theta.shape[0], ground.shape[1] + 1 + kind.shape[0], pins.shape[0], nz.shape[0]
    P, V, A = np.empty((n_t, n_pt, 2)), np.empty((n_t, n_pt, 2)), np.empty((n_t, n_pt, 2))
    marg = np.empty((n_t, kind.shape[0]))
    assembled, worst = kinematics(d, theta, omega, ground, radius, steps, g_idx, crank, crank_f, kind, sp,
                                  sign, P, V, A, marg)
    scal[d, 0] = worst
    if traces:
        t_pos[d, :, :, :] = P
        t_vel[d, :, :, :] = V
        for t in range(n_t):
            for n in range(kind.shape[0]):
                m = marg[t, n]
                t_marg[d, t, n] = m if m != np.inf else np.nan
    if not assembled:
        return
    ok[d] = True
    stance = gait_metrics(P, V, foot[0], frac, scal[d])
    mass, inertia, bar_mass = mass_model(P, bars, n_body, rho)
    wbar = np.empty(bars.shape[0])
    for k in range(bars.shape[0]):
        wbar[k] = 0.5 * bar_mass[k] / mass[bars[k, 0]]
    cm, phi = np.empty((n_body, 3, 2)), np.empty((n_body, 3))
    body_state(P, V, A, 0, bars, wbar, first, cm, phi)
    reach = 0.0  # largest distance of a body's point from its centre of mass (constant: bodies are rigid)
    for k in range(bars.shape[0]):
        b = bars[k, 0]
        for p in (bars[k, 1], bars[k, 2]):
            reach = max(reach, math.hypot(P[0, p, 0] - cm[b, 0, 0], P[0, p, 1] - cm[b, 0, 1]))
    phis = np.empty((n_t, n_body))
    fmag = np.empty((n_t, n_pin))
    rhs, vals = np.empty(3 * n_body), np.empty(n_nz)
    lam, res = np.empty(2 * n_pin + 1), np.empty(3 * n_body)
    M, x, z = np.empty((3 * n_body, 3 * n_body)), np.empty(3 * n_body), np.empty(3 * n_body)
    R, y = np.empty((3 * n_body, 3 * n_body)), np.empty(3 * n_body)
    energy, drive, loadp = np.empty(n_t), np.empty(n_t), np.empty(n_t)
    t_peak, t_int, e_diff, f_peak, worst_f, worst_m = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    n_ill = 0
    tiny = max(1.0, reach) / thr  # Φ_qᵀ holds ±1 and lever arms up to `reach`
    fsum = np.zeros(n_pin)
    n_good = 0
    for t in range(n_t):
        body_state(P, V, A, t, bars, wbar, first, cm, phi)
        w = load if stance[t] else 0.0
        fb, fp = foot[1], foot[0]
        for b in range(n_body):
            rhs[3 * b] = -mass[b] * cm[b, 2, 0]
            rhs[3 * b + 1] = -mass[b] * grav - mass[b] * cm[b, 2, 1]
            rhs[3 * b + 2] = -inertia[b] * phi[b, 2]
            phis[t, b] = phi[b, 0]
        rhs[3 * fb + 1] += w
        rhs[3 * fb + 2] += (P[t, fp, 0] - cm[fb, 0, 0]) * w
        for e in range(n_nz):
            k, sg, pt, b = nz[e, 2], nz[e, 3], nz[e, 4], nz[e, 5]
            if k == 0:
                vals[e] = sg
            elif k == 1:
                vals[e] = -sg * (P[t, pt, 1] - cm[b, 0, 1])
            else:
                vals[e] = sg * (P[t, pt, 0] - cm[b, 0, 0])
        good = solve_blocks(vals, rhs, lam, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv,
                            tg_ptr, tg, cl_ptr, cl, rem_ptr, rem, M, x, z, R, y, tiny)
        if not good:
            n_ill += 1
        # forces, torque, residual and energy bookkeeping
        res[:] = 0.0
        for e in range(n_nz):
            res[nz[e, 0]] += vals[e] * lam[nz[e, 1]]
        for r in range(3 * n_body):
            res[r] -= rhs[r]
        for p in range(n_pin):
            fx, fy = -lam[2 * p], -lam[2 * p + 1]
            fmag[t, p] = math.sqrt(fx * fx + fy * fy)
            f_peak = max(f_peak, fmag[t, p])
            if good:
                fsum[p] += fmag[t, p]
            if traces:
                t_force[d, t, p, 0], t_force[d, t, p, 1] = fx, fy
        if good:
            n_good += 1
        tau = -crank_f[0] * lam[2 * n_pin]
        t_peak = max(t_peak, abs(tau))
        t_int += tau
        kin_power, app_power, e_t = 0.0, 0.0, 0.0
        for b in range(n_body):
            vx, vy, ax, ay = cm[b, 1, 0], cm[b, 1, 1], cm[b, 2, 0], cm[b, 2, 1]
            kin_power += mass[b] * (vx * ax + vy * ay) + inertia[b] * phi[b, 1] * phi[b, 2]
            app_power += -mass[b] * grav * vy
            e_t += 0.5 * mass[b] * (vx * vx + vy * vy) + 0.5 * inertia[b] * phi[b, 1] ** 2
            e_t += grav * mass[b] * cm[b, 0, 1]
            worst_f = max(worst_f, math.sqrt(res[3 * b] ** 2 + res[3 * b + 1] ** 2))
            worst_m = max(worst_m, abs(res[3 * b + 2]))
        # the foot load's power and moment contribution to the generalised force (applied at the foot point)
        app_power += w * (cm[fb, 1, 1] + (P[t, fp, 0] - cm[fb, 0, 0]) * phi[fb, 1])
        e_tau = (kin_power - app_power) / omega
        e_diff = max(e_diff, abs(e_tau - tau))
        energy[t], drive[t], loadp[t] = e_t, tau * omega, w * V[t, fp, 1]
        if traces:
            t_torque[d, t], t_energy[d, t], t_stance[d, t] = tau, e_tau, stance[t]
            t_ill[d, t] = not good
    scal[d, 6], scal[d, 7] = t_peak, t_int * 2.0 * math.pi / n_t
    scal[d, 8] = e_diff / t_peak
    dt = 2.0 * math.pi / n_t / omega
    pres, pmax = 0.0, 0.0
    for t in range(n_t):
        rate = (energy[(t + 1) % n_t] - energy[t - 1]) / (2.0 * dt)
        pres = max(pres, abs(drive[t] - (rate - loadp[t])))
        pmax = max(pmax, abs(drive[t]))
    scal[d, 9] = pres / pmax
    scal[d, 10] = max(worst_f, worst_m / reach) / f_peak
    scal[d, 11] = n_ill
    wear_and_rotation(d, phis, fmag, pins, fsum, n_good, n_t, wear_k, r_pin, per_pin)

@_jit
def wear_and_rotation(d, phis, fmag, pins, fsum, n_good, n_t, wear_k, r_pin, per_pin):
    for p in range(pins.shape[0]):
        a, b = pins[p, 1], pins[p, 2]
        rot, net, exact, peak = 0.0, 0.0, 0.0, 0.0
        for t in range(n_t):
            t1 = (t + 1) % n_t
            rel0 = (phis[t, a] if a >= 0 else 0.0) - (phis[t, b] if b >= 0 else 0.0)
            rel1 = (phis[t1, a] if a >= 0 else 0.0) - (phis[t1, b] if b >= 0 else 0.0)
            step = wrap(rel1 - rel0)
            rot += abs(step)
            net += step
            exact += 0.5 * (fmag[t, p] + fmag[t1, p]) * abs(step)
            peak = max(peak, fmag[t, p])
        mean = fsum[p] / n_good if n_good > 0 else np.nan
        per_pin[d, 0, p], per_pin[d, 1, p] = rot, math.floor(net / (2.0 * math.pi) + 0.5)
        per_pin[d, 2, p], per_pin[d, 3, p] = mean, peak
        per_pin[d, 4, p] = wear_k * mean * rot * r_pin
        per_pin[d, 5, p] = wear_k * r_pin * exact



@_jit
def kernel(theta, consts, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, bars, first, pins,
           foot, nz, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg, cl_ptr, cl,
           rem_ptr, rem, n_body, ok, scal, per_pin,
           traces, t_pos, t_vel, t_marg, t_stance, t_force, t_torque, t_energy, t_ill, start, stop):
    """Evaluate designs start..stop-1 (the caller splits a batch over threads)."""
    for d in range(start, stop):
        one_design(d, theta, consts, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, bars, first,
                   pins, foot, nz, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg,
                   cl_ptr, cl, rem_ptr, rem, n_body, ok, scal,
                   per_pin, traces, t_pos, t_vel, t_marg, t_stance, t_force, t_torque, t_energy, t_ill)
