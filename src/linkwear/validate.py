"""Checks of user-given values, with one message form: the parameter, the rule, the value given, and the fix.

Every check raises :class:`~linkwear.errors.InvalidInputError` with a message such as ``The 'box' setting must be
a number in (0, 1) [-]; got 1.5.`` and with ``error.parameter`` set to the parameter's name, so that a front end
can name its own spelling of it (the CLI names its flag, see :func:`linkwear.cli.main`). Library code names
parameters, never command-line flags.
"""

from __future__ import annotations

import math
import numbers

from .errors import InvalidInputError


def fail(name: str, rule: str, value, fix: str | None = None, *, kind: str = "setting"):
    """Raise the one-line error for parameter ``name``: it ``must be {rule}``; ``value`` is what was given."""
    text = f"The '{name}' {kind} must be {rule}; got {_show(value)}."
    if fix:
        text += f" {fix[0].upper()}{fix[1:]}" + ("" if fix.endswith(".") else ".")
    raise InvalidInputError(text, parameter=name)


def number(name: str, value, *, unit: str = "", fix: str | None = None, kind: str = "setting") -> float:
    """``value`` as a finite float; a bool, a string, NaN or an infinity is refused."""
    try:  # a real number, not a string: float("6") would pass here and fail much later
        out = float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool) else math.nan
    except (TypeError, ValueError, OverflowError):
        out = math.nan
    if not math.isfinite(out):
        fail(name, "a finite number" + _unit(unit), value, fix, kind=kind)
    return out


def real(
    name: str,
    value,
    *,
    low: float | None = None,
    high: float | None = None,
    open_low: bool = False,
    open_high: bool = False,
    unit: str = "",
    fix: str | None = None,
    kind: str = "setting",
) -> float:
    """A finite number in the interval given by ``low``/``high`` (closed unless ``open_low``/``open_high``)."""
    out = number(name, value, unit=unit, fix=fix, kind=kind)
    below = low is not None and (out <= low if open_low else out < low)
    above = high is not None and (out >= high if open_high else out > high)
    if below or above:
        fail(name, _interval(low, high, open_low, open_high) + _unit(unit), value, fix, kind=kind)
    return out


def positive(name: str, value, *, unit: str = "", fix: str | None = None, kind: str = "setting") -> float:
    """A finite number > 0."""
    return real(name, value, low=0.0, open_low=True, unit=unit, fix=fix, kind=kind)


def non_negative(name: str, value, *, unit: str = "", fix: str | None = None, kind: str = "setting") -> float:
    """A finite number >= 0."""
    return real(name, value, low=0.0, unit=unit, fix=fix, kind=kind)


def integer(
    name: str, value, *, low: int | None = None, high: int | None = None, fix: str | None = None, kind: str = "setting"
) -> int:
    """An integer (not a bool, not a float) in [low, high]."""
    import numpy as np

    whole = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not whole or (low is not None and value < low) or (high is not None and value > high):
        fail(name, "an integer" + _int_range(low, high), value, fix, kind=kind)
    return int(value)


def option(name: str, value, choices, *, fix: str | None = None, kind: str = "setting") -> str:
    """One of ``choices`` (strings)."""
    if not isinstance(value, str) or value not in choices:
        fail(name, "one of " + ", ".join(choices), value, fix, kind=kind)
    return value


def link_name(name: str, value, known, *, fix: str | None = None) -> str:
    """The name of one of the mechanism's lengths (``known``)."""
    if not isinstance(value, str) or value not in known:
        fail(name, "link names of the mechanism (" + ", ".join(known) + ")", value, fix)
    return value


def _unit(unit: str) -> str:
    return f" [{unit.strip('[]')}]" if unit else ""


def _interval(low, high, open_low, open_high) -> str:
    if low is not None and high is not None:
        return f"a number in {'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
    if low is not None:
        return f"a number {'>' if open_low else '>='} {low:g}" if low != 0 or not open_low else "a positive number"
    if high is not None:
        return f"a number {'<' if open_high else '<='} {high:g}"
    return "a finite number"


def _int_range(low, high) -> str:
    if low is not None and high is not None:
        return f" in [{low}, {high}]"
    if low is not None:
        return f" >= {low}"
    if high is not None:
        return f" <= {high}"
    return ""


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
