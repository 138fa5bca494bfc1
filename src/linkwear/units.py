"""Unit conversions: the only place where non-SI units (mm, rev/s, degrees) appear.

:func:`mm` marks the unit at a call of the Python API: ``evaluate(leg, mm([...]))``.
"""

import math

MM = 1e-3
"""One millimetre [m]."""


def mm_to_m(value):
    """Convert millimetres to metres; works on scalars and arrays."""
    return value * MM


def m_to_mm(value):
    """Convert metres to millimetres; works on scalars and arrays."""
    return value / MM


def rev_s_to_rad_s(value):
    """Convert a speed in revolutions per second to rad/s."""
    return value * 2.0 * math.pi


def rad_s_to_rev_s(value):
    """Convert a speed in rad/s to revolutions per second."""
    return value / (2.0 * math.pi)


MAX_PLAUSIBLE_M = 5.0
"""Link lengths above this [m] make the Python API warn that they look like millimetres (a walking leg's links
are centimetres to a metre or two)."""
MIN_PLAUSIBLE_MM = 1.0
"""Link lengths given in mm that are all below this make the Python API warn that they look like metres."""


class UnitWarning(UserWarning):
    """Lengths that look like the wrong unit (millimetres passed as metres, or metres as millimetres)."""


def mm(value):
    """Lengths in millimetres, as metres: ``evaluate(leg, mm([40.5, 48.3, ...]))``; scalars and arrays."""
    import numpy as np

    from .errors import InvalidInputError

    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        array = None
    if array is None or array.dtype.kind not in "iuf":
        raise InvalidInputError(f"linkwear.units.mm takes numbers [mm] (a number or an array); got {value!r:.60}.")
    return mm_to_m(array.astype(float))
