"""Compiled data movement of a walker evaluation on the fast path: the same numbers as the numpy steps it replaces.

A 12-leg walker's batch moves arrays of (design, crank angle, foot) through its stages: the feet gathered from the
tracks' positions at each group's angle shift, the contact of the distinct feet copied to their twins, each group's
foot load rotated to frame axes and shifted back to its track's angles. In numpy each is a strided gather over the
whole batch; here each is one pass design by design (a design's block stays in cache), on the fast path's threads.
Every kernel copies, or applies the numpy step's own operations in its order (so the numbers are equal bit for bit;
the sines and cosines come from numpy). Compiled on first use (:func:`kernel`), then loaded from linkwear's cache.
"""

from __future__ import annotations

import math
import threading

import numpy as np

_MAX = float(np.finfo(float).max)


def _g_gather(pos, index, shift, columns, out, start, stop):
    """out[d, j, columns[g, r, k]] = pos[d, (j + shift[g, d]) mod n, index[k]] for designs start..stop-1, every
    group g of one track, copy r (a column < 0: none) and foot k; pos (d, n, n_point, 2), out (d, n, n_out, 2)."""
    n = pos.shape[1]
    for d in range(start, stop):
        for g in range(columns.shape[0]):
            s = shift[g, d] % n
            for j in range(n):
                a = j + s - n if j + s >= n else j + s
                for r in range(columns.shape[1]):
                    for k in range(index.size):
                        c = columns[g, r, k]
                        if c >= 0:
                            out[d, j, c, 0] = pos[d, a, index[k], 0]
                            out[d, j, c, 1] = pos[d, a, index[k], 1]


def _g_columns(src, index, out, start, stop):
    """out[d, j, c] = src[d, j, index[c]] for designs start..stop-1 (np.take along the last axis)."""
    for d in range(start, stop):
        for j in range(src.shape[1]):
            for c in range(index.size):
                out[d, j, c] = src[d, j, index[c]]


def _g_finite(x):
    """np.nan_to_num of one number: NaN to 0, ±inf to ± the largest float."""
    if x != x:
        return 0.0
    if x > _MAX:
        return _MAX
    if x < -_MAX:
        return -_MAX
    return x


def _g_loads(s, c, traction, normal, columns, shift, out, start, stop):
    """One group's foot load at its track's angles: out[d, j, k] = R(−β)(T, N) of contact column columns[k] at the
    shaft angle (j − shift[d]) mod n, NaN to 0 (as :meth:`linkwear.contact.Contact.force_frame` and
    np.nan_to_num); s, c (d, n) the sine and cosine of the pitch, traction and normal (d, n, n_feet)."""
    n = s.shape[1]
    for d in range(start, stop):
        back = -shift[d] % n
        for j in range(n):
            a = j + back - n if j + back >= n else j + back
            for k in range(columns.size):
                t, f = traction[d, a, columns[k]], normal[d, a, columns[k]]
                out[d, j, k, 0] = _g_finite(c[d, a] * t + s[d, a] * f)
                out[d, j, k, 1] = _g_finite(c[d, a] * f - s[d, a] * t)


def _g_whole(pos, out, start, stop):
    """out[d] = every coordinate of design d's positions (n, n_point, 2) is finite."""
    for d in range(start, stop):
        good = True
        for j in range(pos.shape[1]):
            for p in range(pos.shape[2]):
                good = good and math.isfinite(pos[d, j, p, 0]) and math.isfinite(pos[d, j, p, 1])
        out[d] = good


def _g_moment(point_mass, pos, whole, out, start, stop):
    """out[d, j, k] = Σ_p point_mass[d, p] pos[d, j, p, k], added in the order of p as np.einsum("dp,dtpk->dtk")
    adds them; 0 for a design that is not ``whole``."""
    for d in range(start, stop):
        for j in range(pos.shape[1]):
            for k in range(2):
                total = 0.0
                for p in range(pos.shape[2]):
                    total += point_mass[d, p] * pos[d, j, p, k]
                out[d, j, k] = total if whole[d] else 0.0


def _g_shifted_sum(total, values, track, shift, count, start, stop):
    """total[d, j] = total[d, j] + count[g] values[track[g], d, (j + shift[g, d]) mod n] for every group g in
    order (the numpy loop ``total = total + count * _shifted(values, shift)``); total (d, n, 2)."""
    n = total.shape[1]
    for d in range(start, stop):
        for g in range(track.size):
            s = shift[g, d] % n
            for j in range(n):
                a = j + s - n if j + s >= n else j + s
                for k in range(2):
                    total[d, j, k] = total[d, j, k] + count[g] * values[track[g], d, a, k]


def _g_spread(
    normal, traction, penetration, touching, source, rows, o_normal, o_traction, o_penetration, o_touching, start, stop
):
    """o_x[rows[i], j, c] = x[i, j mod p, source[i, j // p, c]] for i in start..stop-1, x each of the contact's
    per-foot arrays (i, p, n_own) solved at p angles and o_x its (d, n, n_feet) at every angle."""
    p, n = normal.shape[1], o_normal.shape[1]
    for i in range(start, stop):
        d = rows[i]
        for j in range(n):
            q, r = j // p, j % p
            for c in range(source.shape[2]):
                s = source[i, q, c]
                o_normal[d, j, c] = normal[i, r, s]
                o_traction[d, j, c] = traction[i, r, s]
                o_penetration[d, j, c] = penetration[i, r, s]
                o_touching[d, j, c] = touching[i, r, s]


_KERNELS: dict = {}
_LOCK = threading.Lock()
_PARTS = ("gather", "columns", "loads", "whole", "moment", "shifted_sum", "spread")
_SECONDS = 3.0
"""About how long one of these kernels takes to compile (announced on stderr if it takes a while)."""


def kernel(name: str):
    """The compiled ``_g_<name>`` (a name of :data:`_PARTS`), or None where numba is not
    installed or its JIT is disabled; compiled (or loaded from the cache) at its first call."""
    with _LOCK:
        if not _KERNELS:
            from . import fast_core

            usable = fast_core.AVAILABLE and not fast_core.numba.config.DISABLE_JIT
            finite = fast_core._jit(_g_finite, inline=True) if usable else None
            globals()["_g_finite"] = finite if usable else _g_finite
            for part in _PARTS:
                function = globals()[f"_g_{part}"]
                _KERNELS[part] = fast_core._jit(function) if usable else None
        return _KERNELS[name]


def run(name: str, args: tuple, n: int) -> None:
    """Run kernel ``name`` over n designs on the fast path's threads, announcing its compile."""
    from . import fast

    fast._run_threads(kernel(name), args, n, (f"the walker {name} kernel", _SECONDS))
