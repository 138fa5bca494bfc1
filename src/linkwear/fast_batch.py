"""The design-vectorised kernel of the fast path: per-design summaries for a batch, SIMD across designs.

:mod:`linkwear.fast` plans the mechanism (its construction steps and the block-triangular, statically pivoted
elimination of Φ_qᵀ λ = Q - M q̈). This module runs the plan on chunks of :data:`LANES` designs at once: every
array carries the design axis last, and every inner loop runs over that axis with the mechanism's indices
fixed, without branches or calls, so the compiler turns it into vector instructions. The only transcendental
functions on the hot path are the crank's sine and cosine, which all designs share, and an arctangent, which
:func:`atan2` computes with arithmetic alone (range reduction and a series accurate to a few units in the last
place).

:mod:`linkwear.fast_codegen` unrolls this kernel's passes for one plan into straight-line code (the default,
about 2.5 times as fast); it calls :func:`_init`, :func:`_setup` and :func:`_summaries` from here, and gives
the same bits. This table-driven kernel runs any plan, including those the generator does not cover.

Three passes per chunk: (1) kinematics for the assembly margin and the foot's height range (the stance
threshold), (2) kinematics, statics, forces, torque, energy and gait sums angle by angle, (3) per design, the
cycle quantities that need neighbouring angles: relative rotation, exact wear and the power balance.
"""

from __future__ import annotations

import math

import numpy as np

from .fast_core import (
    E_DIFF,
    FPEAK,
    FSUM,
    G_CNT,
    G_V,
    G_VV,
    G_XMAX,
    G_XMIN,
    G_Y,
    G_YY,
    HI,
    LANES,
    LIMIT,
    LO,
    N_GOOD,
    N_ILL,
    REACH,
    T_INT,
    T_PEAK,
    TINY,
    WORST,
    WORST_F,
    WORST_M,
    _jit,
)
from .fast_core import scratch_rows as _scratch_rows

_HALF_PI, _QUARTER_PI, _TAN_PI_8 = math.pi / 2, math.pi / 4, math.tan(math.pi / 8)
_ATAN = tuple((-1.0) ** n / (2 * n + 1) for n in range(13))  # atan z = Σ (-1)^n z^(2n+1)/(2n+1), |z| <= 0.2


@_jit(inline=True)
def atan2(y, x):
    """atan2 by arithmetic only (so loops that call it vectorise); agrees with math.atan2 to ~1e-16 [rad]."""
    ax, ay = abs(x), abs(y)
    hi, lo = max(ax, ay), min(ax, ay)
    t = lo / hi if hi > 0.0 else 0.0
    big = t > _TAN_PI_8
    u = (t - 1.0) / (t + 1.0) if big else t
    z = u / (1.0 + math.sqrt(1.0 + u * u))
    z2 = z * z
    p = _ATAN[12]
    for n in range(11, -1, -1):
        p = p * z2 + _ATAN[n]
    a = 2.0 * z * p + (_QUARTER_PI if big else 0.0)
    a = _HALF_PI - a if ay > ax else a
    a = math.pi - a if x < 0.0 else a
    return -a if y < 0.0 else a


scratch_rows = _jit(inline=True)(_scratch_rows)
"""First rows of the masses, inertias and bar weights in S (:func:`linkwear.fast_core.scratch_rows`), compiled."""

atan2_call = _jit(atan2.py_func) if hasattr(atan2, "py_func") else atan2
"""The same function compiled on its own: the generated kernels call it (LLVM inlines it), so numba types one
call per body instead of re-typing its statements at every call site."""


@_jit(inline=True)
def _kin(t, nk, c0, theta, omega, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, P, V, A, worst,
         derivs=True):
    """All points of the chunk's designs at crank angle t; lowers ``worst`` to the smallest step margin.

    With ``derivs=False`` only positions are computed (pass 1 needs nothing else)."""
    ctr, tip = crank[0], crank[1]
    direction, phase = crank_f[0], crank_f[1]
    ang = direction * theta[t] + phase
    c, s = math.cos(ang), math.sin(ang)
    for g in range(g_idx.shape[0]):
        q = g_idx[g]
        for k in range(nk):
            P[q, 0, k], P[q, 1, k] = ground[g, 0, c0 + k], ground[g, 1, c0 + k]
            V[q, 0, k] = V[q, 1, k] = A[q, 0, k] = A[q, 1, k] = 0.0
    for k in range(nk):
        r = radius[c0 + k]
        P[tip, 0, k], P[tip, 1, k] = P[ctr, 0, k] + r * c, P[ctr, 1, k] + r * s
        V[tip, 0, k], V[tip, 1, k] = -direction * omega * r * s, direction * omega * r * c
        A[tip, 0, k], A[tip, 1, k] = -omega * omega * r * c, -omega * omega * r * s
    for n in range(kind.shape[0]):
        i1, i2, o = sp[n, 0], sp[n, 1], sp[n, 2]
        if kind[n] == 0 and derivs:
            _circle(nk, c0, n, i1, i2, o, sign[n], steps, P, V, A, worst)
        elif kind[n] == 0:
            _circle_position(nk, c0, n, i1, i2, o, sign[n], steps, P, worst)
        else:
            _attach(nk, c0, n, i1, i2, o, steps, P, V, A)


@_jit(inline=True)
def _positions(t, nk, c0, theta, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, P, worst):
    """Positions only (what :func:`_kin` gives with ``derivs=False``, by the same arithmetic): the setup and
    the margin kernels need nothing else, and compile faster without the rates.

    ``worst`` has shape (1, nk), lowered to the smallest step margin, or (n_step, nk), each step's margin
    lowered to its own (an attached point's stays as it was: it always exists)."""
    ctr, tip = crank[0], crank[1]
    ang = crank_f[0] * theta[t] + crank_f[1]
    c, s = math.cos(ang), math.sin(ang)
    for g in range(g_idx.shape[0]):
        q = g_idx[g]
        for k in range(nk):
            P[q, 0, k], P[q, 1, k] = ground[g, 0, c0 + k], ground[g, 1, c0 + k]
    for k in range(nk):
        r = radius[c0 + k]
        P[tip, 0, k], P[tip, 1, k] = P[ctr, 0, k] + r * c, P[ctr, 1, k] + r * s
    for n in range(kind.shape[0]):
        i1, i2, o = sp[n, 0], sp[n, 1], sp[n, 2]
        if kind[n] == 0:
            _circle_position(nk, c0, n, i1, i2, o, sign[n], steps, P, worst[n if worst.shape[0] > 1 else 0])
        else:
            for k in range(nk):
                dx, dy = P[i2, 0, k] - P[i1, 0, k], P[i2, 1, k] - P[i1, 1, k]
                length = math.sqrt(dx * dx + dy * dy)
                u, v = steps[n, 0, c0 + k] / length, steps[n, 1, c0 + k] / length
                rx, ry = P[i2, 0, k] - P[i1, 0, k], P[i2, 1, k] - P[i1, 1, k]
                P[o, 0, k] = P[i1, 0, k] + u * rx - v * ry
                P[o, 1, k] = P[i1, 1, k] + u * ry + v * rx


@_jit(inline=True)
def _circle(nk, c0, n, i1, i2, o, sgn, steps, P, V, A, worst):
    """A circle step with its rates: closure (X - Pk)·(Ẋ - Ṗk) = 0 and once more differentiated."""
    _circle_position(nk, c0, n, i1, i2, o, sgn, steps, P, worst)
    for k in range(nk):
        x, y = P[o, 0, k], P[o, 1, k]
        a1x, a1y, a2x, a2y = x - P[i1, 0, k], y - P[i1, 1, k], x - P[i2, 0, k], y - P[i2, 1, k]
        idet = 1.0 / (a1x * a2y - a1y * a2x)
        b1 = a1x * V[i1, 0, k] + a1y * V[i1, 1, k]
        b2 = a2x * V[i2, 0, k] + a2y * V[i2, 1, k]
        vx, vy = (b1 * a2y - b2 * a1y) * idet, (a1x * b2 - a2x * b1) * idet
        V[o, 0, k], V[o, 1, k] = vx, vy
        w1x, w1y, w2x, w2y = vx - V[i1, 0, k], vy - V[i1, 1, k], vx - V[i2, 0, k], vy - V[i2, 1, k]
        e1 = a1x * A[i1, 0, k] + a1y * A[i1, 1, k] - (w1x * w1x + w1y * w1y)
        e2 = a2x * A[i2, 0, k] + a2y * A[i2, 1, k] - (w2x * w2x + w2y * w2y)
        A[o, 0, k], A[o, 1, k] = (e1 * a2y - e2 * a1y) * idet, (a1x * e2 - a2x * e1) * idet


@_jit(inline=True)
def _circle_position(nk, c0, n, i1, i2, o, sgn, steps, P, worst):
    for k in range(nk):
        r1, r2 = steps[n, 0, c0 + k], steps[n, 1, c0 + k]
        dx, dy = P[i2, 0, k] - P[i1, 0, k], P[i2, 1, k] - P[i1, 1, k]
        dist = math.sqrt(dx * dx + dy * dy)
        m = min(r1 + r2 - dist, dist - abs(r1 - r2)) / (r1 + r2)
        worst[k] = min(worst[k], m) if m == m else worst[k]
        inv = 1.0 / dist
        along = (r1 * r1 - r2 * r2 + dist * dist) * 0.5 * inv
        h2 = r1 * r1 - along * along
        height = sgn * math.sqrt(h2) if h2 >= 0.0 else np.nan
        ux, uy = dx * inv, dy * inv
        P[o, 0, k], P[o, 1, k] = P[i1, 0, k] + along * ux - height * uy, P[i1, 1, k] + along * uy + height * ux


@_jit(inline=True)
def _attach(nk, c0, n, i1, i2, o, steps, P, V, A):
    for k in range(nk):
        dx, dy = P[i2, 0, k] - P[i1, 0, k], P[i2, 1, k] - P[i1, 1, k]
        length = math.sqrt(dx * dx + dy * dy)
        u, v = steps[n, 0, c0 + k] / length, steps[n, 1, c0 + k] / length
        for X in (P, V, A):
            rx, ry = X[i2, 0, k] - X[i1, 0, k], X[i2, 1, k] - X[i1, 1, k]
            X[o, 0, k] = X[i1, 0, k] + u * rx - v * ry
            X[o, 1, k] = X[i1, 1, k] + u * ry + v * rx


@_jit(inline=True)
def _gait_sums(nk, x, y, vx, limit, load, w, cnt, xmin, xmax, ys, yys, vs, vvs):
    """Stance load and the stance sums of the gait metrics at one angle (one statement per lane loop).

    Heights are taken relative to the stance limit, so the sums of squares keep their precision.
    """
    for k in range(nk):
        w[k] = load if y[k] <= limit[k] else 0.0
    for k in range(nk):
        cnt[k] += 1.0 if y[k] <= limit[k] else 0.0
    for k in range(nk):
        xmin[k] = min(xmin[k], x[k]) if y[k] <= limit[k] else xmin[k]
    for k in range(nk):
        xmax[k] = max(xmax[k], x[k]) if y[k] <= limit[k] else xmax[k]
    for k in range(nk):
        ys[k] += y[k] - limit[k] if y[k] <= limit[k] else 0.0
    for k in range(nk):
        yys[k] += (y[k] - limit[k]) ** 2 if y[k] <= limit[k] else 0.0
    for k in range(nk):
        vs[k] += abs(vx[k]) if y[k] <= limit[k] else 0.0
    for k in range(nk):
        vvs[k] += vx[k] * vx[k] if y[k] <= limit[k] else 0.0


@_jit(inline=True)
def _accumulate(nk, out, w, a, b):
    """out += w (a + b), lane by lane."""
    for k in range(nk):
        out[k] += w[k] * (a[k] + b[k])


@_jit(inline=True)
def _bodies(nk, bars, wbar, first, P, V, A, cm, phi):
    """Centre-of-mass motion cm[b, {pos, vel, acc}, xy, k] and φ, φ̇, φ̈ in phi[b, 0..2, k]."""
    cm[:, :, :, :nk] = 0.0
    for e in range(bars.shape[0]):
        b, p, q = bars[e, 0], bars[e, 1], bars[e, 2]
        for j in range(2):  # one statement per loop: few arrays per loop, so the compiler vectorises it
            _accumulate(nk, cm[b, 0, j], wbar[e], P[p, j], P[q, j])
            _accumulate(nk, cm[b, 1, j], wbar[e], V[p, j], V[q, j])
            _accumulate(nk, cm[b, 2, j], wbar[e], A[p, j], A[q, j])
    for b in range(first.shape[0]):
        p, q = first[b, 0], first[b, 1]
        for k in range(nk):
            phi[b, 0, k] = atan2(P[q, 1, k] - P[p, 1, k], P[q, 0, k] - P[p, 0, k])
        for k in range(nk):
            dx, dy = P[q, 0, k] - P[p, 0, k], P[q, 1, k] - P[p, 1, k]
            vx, vy = V[q, 0, k] - V[p, 0, k], V[q, 1, k] - V[p, 1, k]
            ax, ay = A[q, 0, k] - A[p, 0, k], A[q, 1, k] - A[p, 1, k]
            sq = dx * dx + dy * dy
            cr = dx * vy - dy * vx
            phi[b, 1, k] = cr / sq
            phi[b, 2, k] = (dx * ay - dy * ax) / sq - 2.0 * (dx * vx + dy * vy) * cr / (sq * sq)


@_jit(inline=True)
def _mass_model(nk, c0, bars, n_body, rho, P, mass, inertia, wbar, cm0):
    """Masses, inertias about the centre of mass and bar weights from the configuration in P (angle 0)."""
    mass[:, :nk] = 0.0
    inertia[:, :nk] = 0.0
    cm0[:, :, :nk] = 0.0
    for e in range(bars.shape[0]):
        b, p, q = bars[e, 0], bars[e, 1], bars[e, 2]
        for k in range(nk):
            dx, dy = P[q, 0, k] - P[p, 0, k], P[q, 1, k] - P[p, 1, k]
            wbar[e, k] = rho * math.sqrt(dx * dx + dy * dy)  # the bar's mass, for now
            mass[b, k] += wbar[e, k]
    for e in range(bars.shape[0]):
        b, p, q = bars[e, 0], bars[e, 1], bars[e, 2]
        for k in range(nk):
            for j in range(2):
                cm0[b, j, k] += 0.5 * wbar[e, k] / mass[b, k] * (P[p, j, k] + P[q, j, k])
    for e in range(bars.shape[0]):
        b, p, q = bars[e, 0], bars[e, 1], bars[e, 2]
        for k in range(nk):
            dx, dy = P[q, 0, k] - P[p, 0, k], P[q, 1, k] - P[p, 1, k]
            mx = 0.5 * (P[p, 0, k] + P[q, 0, k]) - cm0[b, 0, k]
            my = 0.5 * (P[p, 1, k] + P[q, 1, k]) - cm0[b, 1, k]
            inertia[b, k] += wbar[e, k] * ((dx * dx + dy * dy) / 12.0 + mx * mx + my * my)
    for e in range(bars.shape[0]):
        b = bars[e, 0]
        for k in range(nk):
            wbar[e, k] = 0.5 * wbar[e, k] / mass[b, k]


@_jit(inline=True)
def _solve(nk, vals, rhs, lam, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg,
           cl_ptr, cl, rem_ptr, rem, zero_ptr, zero, M, x, z, good, tiny, factor):
    """The planned block elimination (:func:`linkwear.fast._static_elimination`), for the chunk's designs."""
    for blk in range(blk_ptr.shape[0] - 1):
        n, r0 = blk_ptr[blk + 1] - blk_ptr[blk], blk_ptr[blk]
        for i in range(n):
            for k in range(nk):
                x[i, k] = rhs[blk_rows[r0 + i], k]
        for e in range(zero_ptr[blk], zero_ptr[blk + 1]):
            M[zero[e, 0], zero[e, 1], :nk] = 0.0
        for e in range(in_ptr[blk], in_ptr[blk + 1]):
            i, j, v = ins[e, 0], ins[e, 1], ins[e, 2]
            for k in range(nk):
                M[i, j, k] = vals[v, k]
        for e in range(off_ptr[blk], off_ptr[blk + 1]):
            i, c, v = offs[e, 0], offs[e, 1], offs[e, 2]
            for k in range(nk):
                x[i, k] -= vals[v, k] * lam[c, k]
        for s in range(pv_ptr[blk], pv_ptr[blk + 1]):
            f, c = pv[s, 0], pv[s, 1]
            for e in range(tg_ptr[s], tg_ptr[s + 1]):
                r = tg[e]
                for k in range(nk):
                    factor[k] = M[r, c, k] / M[f, c, k]
                    x[r, k] -= factor[k] * x[f, k]
                for q in range(cl_ptr[s], cl_ptr[s + 1]):
                    j = cl[q]
                    for k in range(nk):
                        M[r, j, k] -= factor[k] * M[f, j, k]
        m, m0 = rem_ptr[blk + 1] - rem_ptr[blk], rem_ptr[blk]
        if m == 1:
            i0, j0 = rem[m0, 0], rem[m0, 1]
            for k in range(nk):
                good[k] = good[k] and abs(M[i0, j0, k]) > tiny[k]
                z[j0, k] = x[i0, k] / M[i0, j0, k]
        elif m == 2:
            i0, j0, i1, j1 = rem[m0, 0], rem[m0, 1], rem[m0 + 1, 0], rem[m0 + 1, 1]
            for k in range(nk):
                a, b, c, d = M[i0, j0, k], M[i0, j1, k], M[i1, j0, k], M[i1, j1, k]
                det = a * d - b * c
                big = max(max(abs(a), abs(b)), max(abs(c), abs(d)))
                good[k] = good[k] and abs(det) > tiny[k] * big
                z[j0, k] = (x[i0, k] * d - b * x[i1, k]) / det
                z[j1, k] = (a * x[i1, k] - c * x[i0, k]) / det
        elif m > 2:
            _dense_rest(nk, m, m0, rem, M, x, z, good, tiny)
        for s in range(pv_ptr[blk + 1] - 1, pv_ptr[blk] - 1, -1):
            f, c = pv[s, 0], pv[s, 1]
            for k in range(nk):
                z[c, k] = x[f, k]
            for q in range(cl_ptr[s], cl_ptr[s + 1]):
                j = cl[q]
                for k in range(nk):
                    z[c, k] -= M[f, j, k] * z[j, k]
            for k in range(nk):
                z[c, k] = z[c, k] / M[f, c, k]
        for j in range(n):
            for k in range(nk):
                lam[blk_cols[r0 + j], k] = z[j, k]


@_jit
def _dense_rest(nk, m, m0, rem, M, x, z, good, tiny):
    """A remainder larger than 2 x 2: Gaussian elimination with partial pivoting, design by design."""
    R, y = np.empty((m, m)), np.empty(m)
    for k in range(nk):
        for i in range(m):
            y[i] = x[rem[m0 + i, 0], k]
            for j in range(m):
                R[i, j] = M[rem[m0 + i, 0], rem[m0 + j, 1], k]
        if not gauss(R, y, m, tiny[k]):
            good[k] = False
        for i in range(m):
            z[rem[m0 + i, 1], k] = y[i]


@_jit(inline=True)
def _init(S, nk, n_pin):
    """Start values of the shared rows (extremes at ±inf, sums at zero)."""
    for r in range(FSUM + n_pin):
        S[r, :nk] = 0.0
    S[WORST, :nk] = S[LO, :nk] = S[G_XMIN, :nk] = np.inf
    S[HI, :nk] = S[G_XMAX, :nk] = -np.inf


@_jit
def _setup(c0, nk, theta, consts, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, bars, n_pin,
           n_body, ok, scal, S, P, V, A):
    """Between pass 1 and pass 2: margin and mask, stance limit, mass model at angle 0, ill-angle threshold.

    Returns whether any design of the chunk assembles (pass 2 is skipped when none does)."""
    any_ok = False
    for k in range(nk):
        scal[c0 + k, 0] = S[WORST, k]
        ok[c0 + k] = S[WORST, k] >= 0.0
        any_ok = any_ok or ok[c0 + k]
    if not any_ok:
        return False
    frac, thr = consts[6], consts[7]
    for k in range(nk):
        S[LIMIT, k] = S[LO, k] + frac * (S[HI, k] - S[LO, k])
    r_mass, r_inertia, r_bar, _ = scratch_rows(n_pin, n_body, bars.shape[0])
    mass, inertia, wbar = S[r_mass:r_inertia], S[r_inertia:r_bar], S[r_bar:r_bar + bars.shape[0]]
    cm0 = np.empty((n_body, 2, nk))
    _positions(0, nk, c0, theta, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, P,
               np.full((1, nk), np.inf))
    _mass_model(nk, c0, bars, n_body, consts[3], P, mass, inertia, wbar, cm0)
    reach = S[REACH]
    reach[:nk] = 0.0
    for e in range(bars.shape[0]):
        b = bars[e, 0]
        for p in (bars[e, 1], bars[e, 2]):
            for k in range(nk):
                dx, dy = P[p, 0, k] - cm0[b, 0, k], P[p, 1, k] - cm0[b, 1, k]
                reach[k] = max(reach[k], math.sqrt(dx * dx + dy * dy))
    for k in range(nk):
        S[TINY, k] = max(1.0, reach[k]) / thr
    return True


@_jit
def _finish(c0, nk, n_t, consts, pins, ok, scal, per_pin, S, PHI, FM, E, DRIVE, LOADP, acc):
    """Pass 3: what needs neighbouring angles (relative rotation, exact wear, power balance), then the summaries."""
    n_pin = pins.shape[0]
    _wear(c0, nk, n_t, pins, PHI, FM, S[FSUM:FSUM + n_pin], S[N_GOOD], consts[4], consts[5], ok, per_pin, acc)
    _summaries(c0, nk, n_t, consts, ok, scal, S, E, DRIVE, LOADP)


@_jit
def _summaries(c0, nk, n_t, consts, ok, scal, S, E, DRIVE, LOADP):
    """The power balance (it needs neighbouring angles' energy), then every per-design scalar of the chunk."""
    omega = consts[0]
    dt = 2.0 * math.pi / n_t / omega
    pres, pmax = np.zeros(nk), np.zeros(nk)
    for t in range(n_t):
        tm, tp = t - 1 if t > 0 else n_t - 1, t + 1 if t + 1 < n_t else 0
        for k in range(nk):
            rate = (E[tp, k] - E[tm, k]) / (2.0 * dt)
            pres[k] = max(pres[k], abs(DRIVE[t, k] - (rate - LOADP[t, k])))
            pmax[k] = max(pmax[k], abs(DRIVE[t, k]))
    for k in range(nk):
        d = c0 + k
        if not ok[d]:
            continue
        cnt = S[G_CNT, k]
        ym, vm = S[G_Y, k] / cnt, S[G_V, k] / cnt
        step = S[G_XMAX, k] - S[G_XMIN, k]
        scal[d, 1], scal[d, 2], scal[d, 3] = cnt / n_t, step, S[HI, k] - (ym + S[LIMIT, k])
        scal[d, 4] = math.sqrt(max(S[G_YY, k] / cnt - ym * ym, 0.0)) / step
        scal[d, 5] = math.sqrt(max(S[G_VV, k] / cnt - vm * vm, 0.0)) / vm
        scal[d, 6], scal[d, 7] = S[T_PEAK, k], S[T_INT, k] * 2.0 * math.pi / n_t
        scal[d, 8] = S[E_DIFF, k] / S[T_PEAK, k]
        scal[d, 9] = pres[k] / pmax[k]
        scal[d, 10] = max(S[WORST_F, k], S[WORST_M, k] / S[REACH, k]) / S[FPEAK, k]
        scal[d, 11] = S[N_ILL, k]


@_jit
def _chunk(c0, nk, theta, consts, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, bars, first, pins,
           foot, nz, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg, cl_ptr, cl,
           rem_ptr, rem, n_body, ok, scal, per_pin, zero_ptr, zero, S, PHI, FM, E, DRIVE, LOADP, M):
    omega, load, grav = consts[0], consts[1], consts[2]
    n_t, n_pin, n_nz, n_q = theta.shape[0], pins.shape[0], nz.shape[0], 3 * n_body
    n_pt = g_idx.shape[0] + 1 + kind.shape[0]
    L = nk  # lane count of this chunk (<= LANES): small batches allocate small arrays
    P, V, A = np.empty((n_pt, 2, L)), np.empty((n_pt, 2, L)), np.empty((n_pt, 2, L))
    _init(S, nk, n_pin)
    worst, lo, hi = S[WORST], S[LO], S[HI]
    fp, fb = foot[0], foot[1]
    # pass 1: assembly margin and the foot's height range
    for t in range(n_t):
        _kin(t, nk, c0, theta, omega, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, P, V, A, worst,
             False)
        for k in range(nk):
            lo[k], hi[k] = min(lo[k], P[fp, 1, k]), max(hi[k], P[fp, 1, k])
    if not _setup(c0, nk, theta, consts, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, bars, n_pin,
                  n_body, ok, scal, S, P, V, A):
        return
    r_mass, r_inertia, r_bar, _ = scratch_rows(n_pin, n_body, bars.shape[0])
    mass, inertia, wbar = S[r_mass:r_inertia], S[r_inertia:r_bar], S[r_bar:r_bar + bars.shape[0]]
    cm, phi = np.empty((n_body, 3, 2, L)), np.empty((n_body, 3, L))
    # pass 2: statics and sums, angle by angle
    rhs, vals, lam, res = np.empty((n_q, L)), np.empty((n_nz, L)), np.empty((2 * n_pin + 1, L)), np.empty((n_q, L))
    x, z = np.empty((n_q, L)), np.empty((n_q, L))
    good, w, factor = np.empty(L, dtype=np.bool_), np.empty(L), np.empty(L)
    for t in range(n_t):
        _kin(t, nk, c0, theta, omega, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, P, V, A, worst)
        _gait_sums(nk, P[fp, 0], P[fp, 1], V[fp, 0], S[LIMIT], load, w, S[G_CNT], S[G_XMIN], S[G_XMAX], S[G_Y],
                   S[G_YY], S[G_V], S[G_VV])
        good[:nk] = True
        _bodies(nk, bars, wbar, first, P, V, A, cm, phi)
        for b in range(n_body):
            for k in range(nk):
                rhs[3 * b, k] = -mass[b, k] * cm[b, 2, 0, k]
                rhs[3 * b + 1, k] = -mass[b, k] * grav - mass[b, k] * cm[b, 2, 1, k]
                rhs[3 * b + 2, k] = -inertia[b, k] * phi[b, 2, k]
                PHI[t, b, k] = phi[b, 0, k]
        for k in range(nk):
            rhs[3 * fb + 1, k] += w[k]
            rhs[3 * fb + 2, k] += (P[fp, 0, k] - cm[fb, 0, 0, k]) * w[k]
        for e in range(n_nz):
            kd, sg, pt, b = nz[e, 2], nz[e, 3], nz[e, 4], nz[e, 5]
            if kd == 0:
                vals[e, :nk] = sg
            elif kd == 1:
                for k in range(nk):
                    vals[e, k] = -sg * (P[pt, 1, k] - cm[b, 0, 1, k])
            else:
                for k in range(nk):
                    vals[e, k] = sg * (P[pt, 0, k] - cm[b, 0, 0, k])
        _solve(nk, vals, rhs, lam, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg,
               cl_ptr, cl, rem_ptr, rem, zero_ptr, zero, M, x, z, good, S[TINY], factor)
        _after_solve(t, nk, n_body, n_pin, n_nz, nz, vals, lam, rhs, res, mass, inertia, cm, phi, P, V, fp, fb, w,
                     grav, omega, crank_f[0], good, FM, S[FSUM:FSUM + n_pin], S[FPEAK], S[N_GOOD], S[N_ILL],
                     S[T_PEAK], S[T_INT], S[E_DIFF], S[WORST_F], S[WORST_M], E, DRIVE, LOADP)
    _finish(c0, nk, n_t, consts, pins, ok, scal, per_pin, S, PHI, FM, E, DRIVE, LOADP, M[0])


@_jit
def _after_solve(t, nk, n_body, n_pin, n_nz, nz, vals, lam, rhs, res, mass, inertia, cm, phi, P, V, fp, fb, w, grav,
                 omega, direction, good, FM, fsum, fpeak, n_good, n_ill, t_peak, t_int, e_diff, worst_f, worst_m,
                 E, DRIVE, LOADP):
    """Forces, torque, energy bookkeeping and the Newton-Euler residual at angle t."""
    res[:, :nk] = 0.0
    for e in range(n_nz):
        r, c = nz[e, 0], nz[e, 1]
        for k in range(nk):
            res[r, k] += vals[e, k] * lam[c, k]
    for p in range(n_pin):
        for k in range(nk):
            f = math.sqrt(lam[2 * p, k] ** 2 + lam[2 * p + 1, k] ** 2)
            FM[t, p, k] = f
            fpeak[k] = max(fpeak[k], f)
            fsum[p, k] += f if good[k] else 0.0
    kin_power, app_power, e_t = np.zeros(nk), np.zeros(nk), np.zeros(nk)
    for b in range(n_body):
        for k in range(nk):
            vx, vy, ax, ay = cm[b, 1, 0, k], cm[b, 1, 1, k], cm[b, 2, 0, k], cm[b, 2, 1, k]
            kin_power[k] += mass[b, k] * (vx * ax + vy * ay) + inertia[b, k] * phi[b, 1, k] * phi[b, 2, k]
            app_power[k] += -mass[b, k] * grav * vy
            e_t[k] += 0.5 * mass[b, k] * (vx * vx + vy * vy) + 0.5 * inertia[b, k] * phi[b, 1, k] ** 2
            e_t[k] += grav * mass[b, k] * cm[b, 0, 1, k]
            rf = math.sqrt((res[3 * b, k] - rhs[3 * b, k]) ** 2 + (res[3 * b + 1, k] - rhs[3 * b + 1, k]) ** 2)
            worst_f[k] = max(worst_f[k], rf)
            worst_m[k] = max(worst_m[k], abs(res[3 * b + 2, k] - rhs[3 * b + 2, k]))
    for k in range(nk):
        n_good[k] += 1.0 if good[k] else 0.0
        n_ill[k] += 0.0 if good[k] else 1.0
        tau = -direction * lam[2 * n_pin, k]
        t_peak[k] = max(t_peak[k], abs(tau))
        t_int[k] += tau
        app = app_power[k] + w[k] * (cm[fb, 1, 1, k] + (P[fp, 0, k] - cm[fb, 0, 0, k]) * phi[fb, 1, k])
        e_tau = (kin_power[k] - app) / omega
        e_diff[k] = max(e_diff[k], abs(e_tau - tau))
        E[t, k], DRIVE[t, k], LOADP[t, k] = e_t[k], tau * omega, w[k] * V[fp, 1, k]


@_jit(inline=True)
def _wear(c0, nk, n_t, pins, PHI, FM, fsum, n_good, wear_k, r_pin, ok, per_pin, acc):
    """Relative rotation, net turns, mean/peak force and both wear forms of every pin, for the chunk."""
    two_pi = 2.0 * math.pi
    for p in range(pins.shape[0]):
        a, b = pins[p, 1], pins[p, 2]
        acc[:, :nk] = 0.0
        for t in range(n_t):
            t1 = t + 1 if t + 1 < n_t else 0
            for k in range(nk):
                rel0 = (PHI[t, a, k] if a >= 0 else 0.0) - (PHI[t, b, k] if b >= 0 else 0.0)
                rel1 = (PHI[t1, a, k] if a >= 0 else 0.0) - (PHI[t1, b, k] if b >= 0 else 0.0)
                x = rel1 - rel0 + math.pi
                step = x - two_pi * math.floor(x / two_pi) - math.pi  # wrap to [-π, π)
                acc[0, k] += abs(step)
                acc[1, k] += step
                acc[2, k] += 0.5 * (FM[t, p, k] + FM[t1, p, k]) * abs(step)
                acc[3, k] = max(acc[3, k], FM[t, p, k])
        for k in range(nk):
            if ok[c0 + k]:
                mean = fsum[p, k] / n_good[k] if n_good[k] > 0 else np.nan
                per_pin[c0 + k, 0, p], per_pin[c0 + k, 1, p] = acc[0, k], math.floor(acc[1, k] / two_pi + 0.5)
                per_pin[c0 + k, 2, p], per_pin[c0 + k, 3, p] = mean, acc[3, k]
                per_pin[c0 + k, 4, p] = wear_k * mean * acc[0, k] * r_pin
                per_pin[c0 + k, 5, p] = wear_k * r_pin * acc[2, k]


@_jit
def kernel(theta, consts, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, bars, first, pins, foot,
           nz, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg, cl_ptr, cl, rem_ptr,
           rem, n_body, ok, scal, per_pin, zero_ptr, zero, start, stop):
    """Evaluate designs start..stop-1 in chunks of LANES (the large scratch arrays are made once per call).

    ``ground`` and ``steps`` come with the design axis last, (n_ground, 2, n_design) and (n_step, 2, n_design),
    so that the lanes read them contiguously."""
    n_t, n_pin, n_q = theta.shape[0], pins.shape[0], 3 * n_body
    PHI, FM = np.empty((n_t, n_body, LANES)), np.empty((n_t, n_pin, LANES))
    E, DRIVE, LOADP = np.empty((n_t, LANES)), np.empty((n_t, LANES)), np.empty((n_t, LANES))
    M = np.empty((n_q, n_q, LANES))
    S = np.empty((scratch_rows(n_pin, n_body, bars.shape[0])[3], LANES))
    for c0 in range(start, stop, LANES):
        nk = min(LANES, stop - c0)
        _chunk(c0, nk, theta, consts, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, bars, first,
               pins, foot, nz, blk_ptr, blk_rows, blk_cols, in_ptr, ins, off_ptr, offs, pv_ptr, pv, tg_ptr, tg,
               cl_ptr, cl, rem_ptr, rem, n_body, ok, scal, per_pin, zero_ptr, zero, S, PHI, FM, E, DRIVE, LOADP, M)


@_jit
def margin_kernel(theta, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, ok, margin, start, stop):
    """Assembly margin and mask only (kinematic positions, no dynamics) of designs start..stop-1."""
    n_pt = g_idx.shape[0] + 1 + kind.shape[0]
    for c0 in range(start, stop, LANES):
        nk = min(LANES, stop - c0)
        P = np.empty((n_pt, 2, nk))
        worst = np.full((1, nk), np.inf)
        for t in range(theta.shape[0]):
            _positions(t, nk, c0, theta, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, P, worst)
        for k in range(nk):
            margin[c0 + k] = worst[0, k]
            ok[c0 + k] = worst[0, k] >= 0.0


@_jit
def step_margin_kernel(theta, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, out, start, stop):
    """Every step's margin at every crank angle, out[d, t, n] (1 for an attached point, which always exists), of
    designs start..stop-1: what :attr:`linkwear.kinematics.Kinematics.step_margin` holds, from positions alone."""
    n_pt, n_step = g_idx.shape[0] + 1 + kind.shape[0], kind.shape[0]
    for c0 in range(start, stop, LANES):
        nk = min(LANES, stop - c0)
        P, worst = np.empty((n_pt, 2, nk)), np.empty((max(n_step, 1), nk))
        for t in range(theta.shape[0]):
            worst[:, :] = np.inf
            _positions(t, nk, c0, theta, ground, radius, steps, g_idx, crank, crank_f, kind, sp, sign, P, worst)
            for n in range(n_step):
                for k in range(nk):
                    out[c0 + k, t, n] = worst[n, k] if kind[n] == 0 else 1.0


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
