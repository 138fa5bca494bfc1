"""A study's Pareto front for the explorer, read from a results folder (``linkwear optimize`` or ``reproduce``).

The folder is named on the command line, never by the browser. Only ``summary.json`` (JSON) and ``front.csv``
(CSV) are read, each at most :data:`linkwear.studies.designs.MAX_DESIGN_FILE_BYTES` long: nothing is unpickled or
evaluated, and every problem is a one-line :class:`~linkwear.errors.InvalidInputError` naming the file.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import InvalidInputError
from ..studies.designs import MAX_DESIGN_FILE_BYTES


@dataclass(frozen=True)
class Front:
    """A study's front: ``labels`` (D1, D2, ...), the two objectives ``x``/``y`` named ``x_name``/``y_name``, and
    each design's ``lengths_mm`` ({link: mm}); ``subject`` is the mechanism or walker name of the study,
    ``walker`` whether it is a walker study, ``baseline_mm`` the study's baseline lengths (or None)."""

    folder: Path
    subject: str
    walker: bool
    assembly: str | None
    labels: tuple
    x_name: str
    y_name: str
    x: tuple
    y: tuple
    lengths_mm: tuple
    baseline_mm: dict | None
    speed_rev_s: float | None
    load_N: float | None


def front_file(folder) -> Path:
    """The ``front.csv`` of a results folder: in it, or in one of its immediate subfolders (``reproduce``)."""
    root = Path(folder)
    if (root / "front.csv").is_file():
        return root / "front.csv"
    found = sorted(p for p in root.glob("*/front.csv") if p.is_file())
    if not found:
        raise InvalidInputError(f"{root}: no front.csv in this results folder (nor in its subfolders).")
    return found[0]


def _read(path: Path) -> str:
    try:
        size = path.stat().st_size
        if size > MAX_DESIGN_FILE_BYTES:
            raise InvalidInputError(f"{path}: {size} bytes is larger than the {MAX_DESIGN_FILE_BYTES} read.")
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{path}: cannot be read ({exc.__class__.__name__}: {exc}).") from None


def _summary(path: Path) -> dict:
    if not path.is_file():
        return {}
    try:
        data = json.loads(_read(path))
    except json.JSONDecodeError as exc:
        raise InvalidInputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}).") from None
    return data if isinstance(data, dict) else {}


def _number(text: str, column: str, where: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{where}: column {column!r} holds {text!r}, not a number.") from None
    if not math.isfinite(value):
        raise InvalidInputError(f"{where}: column {column!r} holds {text!r}, not a finite number.")
    return value


def _objectives(header: list) -> tuple:
    """The two objective columns: ``f1``/``f2`` (a leg study), else the first two between ``seed`` and the lengths."""
    if "f1" in header and "f2" in header:
        return "f1", "f2"
    start = header.index("seed") + 1 if "seed" in header else 1
    names = []
    for name in header[start:]:
        if name.endswith("_mm"):
            break
        names.append(name)
    if len(names) < 2:
        raise InvalidInputError("front.csv: no two objective columns (f1, f2 or the ones before the lengths).")
    return names[0], names[1]


def _rows(path: Path) -> tuple:
    reader = csv.reader(io.StringIO(_read(path)))
    try:
        header = next(reader)
    except StopIteration:
        raise InvalidInputError(f"{path}: empty file; expected a header row.") from None
    rows = [row for row in reader if row]
    if any(len(row) != len(header) for row in rows):
        raise InvalidInputError(f"{path}: a row has not as many fields as the header ({len(header)}).")
    return header, rows


def _settings(summary: dict) -> tuple:
    settings = summary.get("settings") if isinstance(summary.get("settings"), dict) else {}
    speed, load = settings.get("speed_rev_s"), settings.get("load_N")
    ok = [isinstance(v, (int, float)) and not isinstance(v, bool) for v in (speed, load)]
    return (float(speed) if ok[0] else None), (float(load) if ok[1] else None)


def read_front(folder) -> Front:
    """The front of the study in ``folder`` (see the module's docstring)."""
    path = front_file(folder)
    summary = _summary(path.parent / "summary.json")
    header, rows = _rows(path)
    x_name, y_name = _objectives(header)
    links = [name[:-3] for name in header if name.endswith("_mm") and name not in ("step_mm", "clearance_mm")]
    label = header.index("design") if "design" in header else None
    out = {"labels": [], "x": [], "y": [], "lengths": []}
    for n, row in enumerate(rows):
        where = f"{path}, row {n + 2}"
        cells = dict(zip(header, row, strict=True))
        out["labels"].append(row[label] if label is not None else f"D{n + 1}")
        out["x"].append(_number(cells[x_name], x_name, where))
        out["y"].append(_number(cells[y_name], y_name, where))
        out["lengths"].append({k: _number(cells[f"{k}_mm"], f"{k}_mm", where) for k in links})
    baseline = summary.get("baseline", {}).get("lengths_mm") if isinstance(summary.get("baseline"), dict) else None
    subject = summary.get("walker") or summary.get("mechanism")
    speed, load = _settings(summary)
    return Front(
        folder=path.parent,
        subject=str(subject) if isinstance(subject, str) else "",
        walker="walker" in summary,
        assembly=summary.get("assembly") if isinstance(summary.get("assembly"), str) else None,
        labels=tuple(out["labels"]),
        x_name=x_name,
        y_name=y_name,
        x=tuple(out["x"]),
        y=tuple(out["y"]),
        lengths_mm=tuple(out["lengths"]),
        baseline_mm=baseline if isinstance(baseline, dict) else None,
        speed_rev_s=speed,
        load_N=load,
    )
