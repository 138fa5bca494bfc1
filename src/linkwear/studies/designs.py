"""Which designs a study compares: resolving ``--design`` / ``--baseline`` specs to full link lengths.

A spec is a list of items. Each item is a file, a row of a designs CSV, or a ``NAME=MM`` length; the files
and rows are read first, in order, and the ``NAME=MM`` items override them. A file is

- a study summary (JSON) with ``representative.lengths_mm``, as ``linkwear optimize`` writes it (or
  ``design_lengths_mm``, as the sensitivity and tolerance studies write it),
- a JSON or TOML file with a top-level ``lengths_mm`` table, or
- a JSON or TOML file of ``NAME = MM`` entries only.

``lengths_mm`` is a mapping of link name to length [mm] (links it leaves out keep the mechanism's default), or a
list with one length per link in the mechanism's order. A row is ``FILE.csv:LABEL``: the row of ``front.csv``
(or any CSV with a ``design`` or ``sample`` column and ``NAME_mm`` columns) whose label is LABEL, e.g.
``front.csv:D3``. An empty spec is the mechanism's default lengths.

Files are untrusted: they are read with :mod:`json`, :mod:`tomllib` and :mod:`csv` only, at most
:data:`MAX_DESIGN_FILE_BYTES` long, and every problem is a one-line InvalidInputError naming the option.
"""

from __future__ import annotations

import csv
import io
import json
import tomllib
from pathlib import Path

import numpy as np

from .. import validate
from ..errors import InvalidInputError
from ..mechanism import Mechanism

MAX_DESIGN_FILE_BYTES = 20_000_000
"""Largest design file (summary, lengths file or CSV) read [bytes]."""


def resolve_lengths(mech: Mechanism, spec=None, *, option: str = "--design", overrides_mm=None) -> np.ndarray:
    """Full link lengths of the design that ``spec`` describes.

    Parameters
    ----------
    mech : Mechanism
    spec : list of str, file paths and ``NAME=MM`` items (None or empty: the mechanism's defaults)
    option : str, the option name used in error messages
    overrides_mm : mapping of link name -> mm applied last (e.g. ``--set``), or None

    Returns
    -------
    ndarray, shape (n_length,) [m]
    """
    items = list(spec or [])
    files = [item for item in items if "=" not in item]
    sets = [item for item in items if "=" in item]
    overrides = {}
    for path in files:
        overrides.update(_read_lengths(mech, path, option))
    overrides.update(_parse_items(sets, option))
    overrides.update(overrides_mm or {})
    return mech.lengths(overrides)


def _parse_items(items, option: str) -> dict:
    lengths = {}
    for item in items:
        name, _, value = item.partition("=")
        if not name.strip():
            raise InvalidInputError(f"The '{option}' option takes files and NAME=MM lengths; got {item!r}.")
        try:
            lengths[name.strip()] = float(value)
        except ValueError:
            raise InvalidInputError(
                f"The '{option}' length of link {name.strip()!r} must be a finite positive number [mm]; got {value!r}."
            ) from None
    return lengths


def _read_lengths(mech: Mechanism, path: str, option: str) -> dict:
    file, row = Path(path), None
    if not _is_file(file) and ":" in path:
        head, _, label = path.rpartition(":")
        if _is_file(Path(head)) and label:
            file, row = Path(head), label
    if not _is_file(file):
        raise InvalidInputError(
            f"The '{option}' option takes files, FILE.csv:ROW and NAME=MM lengths; {path[:200]!r} is neither an "
            "existing file nor FILE.csv:ROW nor NAME=MM."
        )
    if row is not None or file.suffix.lower() == ".csv":
        if row is None:
            raise InvalidInputError(
                f"The '{option}' CSV file {path!r} holds many designs; name one row, e.g. {path + ':D1'!r}."
            )
        return _csv_row(mech, file, row, option)
    data = _load(file, option)
    where = f"The '{option}' file {str(file)!r}"
    summary_of = data.get("mechanism")
    if isinstance(summary_of, str) and summary_of != mech.name:
        raise InvalidInputError(f"{where} describes a design of {summary_of!r}, not of {mech.name!r}.")
    if "representative" in data:
        rep = data["representative"]
        if not isinstance(rep, dict) or "lengths_mm" not in rep:
            raise InvalidInputError(f"{where} has no representative design (the study found none with f1 <= 1).")
        lengths = rep["lengths_mm"]
    elif "lengths_mm" in data:
        lengths = data["lengths_mm"]
    elif isinstance(data.get("design_lengths_mm"), dict):
        lengths = data["design_lengths_mm"]
    elif data and all(key in mech.length_names for key in data):
        lengths = data  # a file of NAME = MM entries
    elif "claims" in data and "stages" in data:
        folder = file.parent / "stages"
        raise InvalidInputError(
            f"{where} is the summary of 'linkwear reproduce'; its optimised designs are in "
            f"{str(folder / 'optimize-MODE' / 'summary.json')!r} and front.csv there (MODE: paper or strandbeest)."
        )
    else:
        raise InvalidInputError(
            f"{where} has neither 'representative.lengths_mm' nor 'lengths_mm', and is not a file of NAME = MM "
            f"entries for the links of {mech.name!r} ({', '.join(mech.length_names)})."
        )
    return _as_mapping(mech, lengths, str(file), option)


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long, or with a NUL byte
        return False


def _read_text(file: Path, option: str) -> str:
    try:
        size = file.stat().st_size
        if size > MAX_DESIGN_FILE_BYTES:
            raise InvalidInputError(
                f"The '{option}' file {str(file)!r} has {size} bytes; at most {MAX_DESIGN_FILE_BYTES} are read."
            )
        return file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = " ".join(str(exc).split())
        raise InvalidInputError(f"The '{option}' file {str(file)!r} cannot be read: {reason}.") from None


def _load(file: Path, option: str) -> dict:
    text = _read_text(file, option)
    try:
        data = tomllib.loads(text) if file.suffix.lower() == ".toml" else json.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        reason = " ".join(str(exc).split())
        kind = "TOML" if file.suffix.lower() == ".toml" else "JSON"
        raise InvalidInputError(f"The '{option}' file {str(file)!r} cannot be read as {kind}: {reason}.") from None
    except (ValueError, RecursionError, MemoryError):  # too deep, or an integer of thousands of digits
        raise InvalidInputError(
            f"The '{option}' file {str(file)!r} cannot be read: it nests too deeply or holds too long a number."
        ) from None
    if not isinstance(data, dict):
        raise InvalidInputError(f"The '{option}' file {str(file)!r} must hold a JSON object or TOML table.")
    return data


def _csv_row(mech: Mechanism, file: Path, label: str, option: str) -> dict:
    """The lengths [mm] of the row labelled ``label`` of a designs CSV (``front.csv`` and the like)."""
    where = f"The '{option}' CSV file {str(file)!r}"
    try:
        rows = list(csv.reader(io.StringIO(_read_text(file, option), newline="")))
    except csv.Error as exc:
        raise InvalidInputError(f"{where} cannot be read as CSV: {exc}.") from None
    if not rows:
        raise InvalidInputError(f"{where} is empty.")
    header = rows[0]
    key = next((k for k in ("design", "sample") if k in header), None)
    columns = {n: header.index(f"{n}_mm") for n in mech.length_names if f"{n}_mm" in header}
    if key is None or not columns:
        raise InvalidInputError(
            f"{where} has no 'design' column or no NAME_mm columns for the links of {mech.name!r}; it is not a "
            "designs table such as front.csv."
        )
    labels = [r[header.index(key)] for r in rows[1:] if len(r) == len(header)]
    for r in rows[1:]:
        if len(r) == len(header) and r[header.index(key)] == label:
            return {name: _csv_number(r[col], name, where) for name, col in columns.items()}
    shown = ", ".join(labels[:5]) + (", ..." if len(labels) > 5 else "")
    raise InvalidInputError(f"{where} has no row {label!r} in its '{key}' column (rows: {shown or 'none'}).")


def _csv_number(text: str, name: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InvalidInputError(f"{where}: the length of link {name!r} is not a number; got {text[:40]!r}.") from None


def _as_mapping(mech: Mechanism, lengths, path: str, option: str) -> dict:
    if isinstance(lengths, dict):
        mapping = dict(lengths)
    elif isinstance(lengths, list) and len(lengths) == mech.n_lengths:
        mapping = dict(zip(mech.length_names, lengths, strict=True))
    else:
        shown = repr(lengths)
        raise InvalidInputError(
            f"The 'lengths_mm' of the '{option}' file {path!r} must be a NAME: MM table or a list of "
            f"{mech.n_lengths} lengths ({', '.join(mech.length_names)}); got {shown[:60]}."
        )
    for name, value in mapping.items():
        if name not in mech.length_names:
            raise InvalidInputError(
                f"The '{option}' file {path!r} names unknown link {str(name)[:40]!r}; the links of {mech.name!r} are "
                f"{', '.join(mech.length_names)}."
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidInputError(
                f"The '{option}' file {path!r}: the length of link {name!r} must be a number [mm]; "
                f"got {repr(value)[:40]}."
            )
    return mapping


def default_variables(mech: Mechanism) -> tuple:
    """The design links: every link except those that place the ground points or size the crank.

    For the Jansen leg these are b..k (the frame offsets a, l and the crank m stay fixed, as in the paper).
    """
    fixed = set(mech.crank.length.names)
    for x, y in mech.ground.values():
        fixed |= set(x.names) | set(y.names)
    return tuple(n for n in mech.length_names if n not in fixed)


def check_variables(mech: Mechanism, names) -> tuple:
    """``names`` (default: :func:`default_variables`) checked against the mechanism's links."""
    if not names:
        return default_variables(mech)
    for name in names:
        validate.link_name("variables", name, mech.length_names)
    if len(set(names)) != len(names):
        validate.fail("variables", "distinct link names", list(names))
    return tuple(names)
