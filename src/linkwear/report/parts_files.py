"""Files for fabrication from a sheet of parts (:mod:`linkwear.report.parts`): DXF, SVG and a parts list CSV.

All three are in mm. Both drawings have the same three layers: ``OUTLINE`` (cut: each part's outline, a closed
polyline of lines and arcs), ``HOLES`` (cut: a circle per hole) and ``LABELS`` (engrave or mark: the part's
name). The DXF is written by ezdxf (R2010, ``$INSUNITS`` = mm, outlines as closed LWPOLYLINEs with bulges); the
SVG is plain XML (width and height in mm, ``viewBox`` in mm, y up on the sheet drawn y down as SVG wants). The
parts list has one row per distinct part with its count.

:func:`export_bytes` is the in-memory API (the explorer's Export button); :func:`write_export` writes the same
files atomically into a folder (``linkwear export``).
"""

from __future__ import annotations

import csv
import io
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .. import validate
from ..errors import InvalidInputError
from ..files import write_bytes
from ..mechanism import SAFE_NAME, Mechanism
from ..units import m_to_mm
from . import parts as P

FORMATS = ("svg", "dxf")
"""Drawing formats; the parts list CSV is always written."""
LAYERS = {"OUTLINE": 1, "HOLES": 5, "LABELS": 3}
"""Layer name -> AutoCAD colour index (red cut, blue holes, green labels); the SVG uses the same colours."""
_SVG_COLOURS = {"OUTLINE": "#ff0000", "HOLES": "#0000ff", "LABELS": "#00a000"}
CSV_COLUMNS = (
    "part",
    "kind",
    "count",
    "source",
    "holes",
    "hole_distances_mm",
    "bbox_length_mm",
    "bbox_width_mm",
    "bar_width_mm",
    "hole_mm",
    "thickness_mm",
    "material",
    "notes",
)


# ------------------------------------------------------------------------------------------- geometry
def outline(part: P.Part, offset) -> list:
    """The part's outline at ``offset`` (2,) [m] on the sheet, as ``[(x_mm, y_mm, bulge)]`` of a closed polyline
    (a vertex's bulge = tan(arc angle / 4) of the stretch to the next vertex, counter-clockwise positive); a disc
    (one corner) is ``[(x_mm, y_mm, radius_mm)]`` instead."""
    c = np.asarray(part.corners) + np.asarray(offset)
    if len(c) == 1:
        return [(*m_to_mm(c[0]), float(m_to_mm(part.radius)))]
    n = len(c)
    d = np.roll(c, -1, axis=0) - c
    normals = np.stack([d[:, 1], -d[:, 0]], axis=1) / np.linalg.norm(d, axis=1)[:, None]
    out = []
    for i in range(n):
        j = (i + 1) % n
        (ax, ay), (bx, by) = normals[i], normals[j]
        turn = math.atan2(float(ax * by - ay * bx), float(ax * bx + ay * by))
        turn = turn if turn > 0 else turn + 2 * math.pi  # a bar's ends turn by pi (atan2 may give -pi)
        out.append((*m_to_mm(c[i] + part.radius * normals[i]), 0.0))
        out.append((*m_to_mm(c[j] + part.radius * normals[i]), math.tan(turn / 4)))
    return [(float(x), float(y), b) for x, y, b in out]


def label_spot(part: P.Part) -> tuple:
    """Where the label goes on the part and its text height: ``(x, y, height)`` [m], part coordinates."""
    height = min(0.35 * 2 * part.radius, 0.005)
    if part.kind == "disc" or len(part.holes) == 1 and len(part.corners) == 1:
        room = part.radius - part.hole / 2
        centre = part.corners[0] + np.array([0.0, part.hole / 2 + room / 2])
        return (*centre, max(min(height, 0.8 * room), 0.0005))
    if len(part.corners) == 2 and len(part.holes) == 2:
        room = np.linalg.norm(part.holes[1] - part.holes[0]) - part.hole - 0.002
        height = min(height, room / (0.6 * len(part.name)))
        centre = part.holes.mean(axis=0)
    else:
        centre = _open_spot(part)
    return (*centre, max(height, 0.001))


def _open_spot(part: P.Part) -> np.ndarray:
    """A point of a plate far from its holes: of the corners' mean and points along the lines between corners
    (inside the plate, which is convex): the mean if it is 4 mm clear of every hole, else the farthest."""
    c = part.corners
    steps = np.array([0.25, 0.5, 0.75])[:, None]
    candidates = [c.mean(axis=0)] + [c[i] + steps * (c[j] - c[i]) for i in range(len(c)) for j in range(i + 1, len(c))]
    points = np.vstack(candidates)
    if len(part.holes) == 0:
        return points[0]
    clearance = np.min(np.linalg.norm(points[:, None] - part.holes[None], axis=-1), axis=1)
    return points[0] if clearance[0] >= part.hole / 2 + 0.004 else points[int(np.argmax(clearance))]


def _copies(sheet: P.Sheet):
    for n, x, y in sheet.placements:
        yield sheet.parts[n], np.array([x, y])


# ------------------------------------------------------------------------------------------- DXF
def sheet_dxf(sheet: P.Sheet) -> bytes:
    """The sheet as a DXF (R2010, mm): layers OUTLINE, HOLES, LABELS."""
    import ezdxf
    from ezdxf.enums import TextEntityAlignment

    doc = ezdxf.new("R2010")
    doc.units = ezdxf.units.MM
    for name, colour in LAYERS.items():
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()
    for part, offset in _copies(sheet):
        shape = outline(part, offset)
        if len(shape) == 1:
            msp.add_circle(shape[0][:2], shape[0][2], dxfattribs={"layer": "OUTLINE"})
        else:
            msp.add_lwpolyline(shape, format="xyb", close=True, dxfattribs={"layer": "OUTLINE"})
        for hole in part.holes + offset:
            msp.add_circle(tuple(m_to_mm(hole)), float(m_to_mm(part.hole / 2)), dxfattribs={"layer": "HOLES"})
        x, y, height = label_spot(part)
        text = msp.add_text(part.name, height=float(m_to_mm(height)), dxfattribs={"layer": "LABELS"})
        text.set_placement(tuple(m_to_mm(np.array([x, y]) + offset)), align=TextEntityAlignment.MIDDLE_CENTER)
    stream = io.StringIO()
    doc.write(stream)
    return stream.getvalue().encode("utf-8")


# ------------------------------------------------------------------------------------------- SVG
def _num(value: float) -> str:
    return f"{value:.9f}".rstrip("0").rstrip(".") or "0"


def _svg_path(shape: list, height_mm: float) -> str:
    def at(x, y):
        return f"{_num(x)} {_num(height_mm - y)}"

    words = [f"M {at(*shape[0][:2])}"]
    for k in range(0, len(shape), 2):
        end, bulge = shape[k + 1], shape[k + 1][2]
        nxt = shape[(k + 2) % len(shape)]
        radius = float(np.hypot(nxt[0] - end[0], nxt[1] - end[1])) / (2 * math.sin(2 * math.atan(bulge)))
        words.append(f"L {at(*end[:2])}")
        words.append(f"A {_num(radius)} {_num(radius)} 0 0 0 {at(*nxt[:2])}")
    return " ".join(words) + " Z"


def sheet_svg(sheet: P.Sheet) -> bytes:
    """The sheet as an SVG (mm): one group per layer (OUTLINE, HOLES, LABELS), each element naming its part in
    ``data-part``."""
    w, h = float(m_to_mm(sheet.width)), float(m_to_mm(sheet.height))
    root = ET.Element(
        "svg",
        xmlns="http://www.w3.org/2000/svg",
        width=f"{_num(w)}mm",
        height=f"{_num(h)}mm",
        viewBox=f"0 0 {_num(w)} {_num(h)}",
    )
    ET.SubElement(root, "title").text = f"{sheet.name}: parts for fabrication (mm)"
    layers = {
        name: ET.SubElement(root, "g", id=name, fill="none", stroke=colour, attrib={"stroke-width": "0.1"})
        for name, colour in _SVG_COLOURS.items()
    }
    layers["LABELS"].set("fill", _SVG_COLOURS["LABELS"])
    layers["LABELS"].set("stroke", "none")
    for part, offset in _copies(sheet):
        shape = outline(part, offset)
        if len(shape) == 1:
            x, y, r = shape[0]
            ET.SubElement(layers["OUTLINE"], "circle", cx=_num(x), cy=_num(h - y), r=_num(r))
        else:
            ET.SubElement(layers["OUTLINE"], "path", d=_svg_path(shape, h))
        layers["OUTLINE"][-1].set("data-part", part.name)
        for hole in m_to_mm(part.holes + offset):
            attrs = {"cx": _num(hole[0]), "cy": _num(h - hole[1]), "r": _num(m_to_mm(part.hole / 2))}
            ET.SubElement(layers["HOLES"], "circle", attrs, attrib={"data-part": part.name})
        x, y, size = (float(v) for v in m_to_mm(np.array(label_spot(part)) + [*offset, 0.0]))
        attrs = {"x": _num(x), "y": _num(h - y), "font-size": _num(size), "text-anchor": "middle"}
        attrs.update({"dominant-baseline": "central", "font-family": "sans-serif", "data-part": part.name})
        ET.SubElement(layers["LABELS"], "text", attrs).text = part.name
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8", xml_declaration=False)


# ------------------------------------------------------------------------------------------- parts list
def parts_csv(sheet: P.Sheet) -> bytes:
    """The parts list: one row per distinct part (:data:`CSV_COLUMNS`), counts for the whole machine."""
    stream = io.StringIO()
    out = csv.writer(stream, lineterminator="\n")
    out.writerow(CSV_COLUMNS)
    o = sheet.options
    for part in sheet.parts:
        distances = "; ".join(f"{a}-{b} {m_to_mm(d):.6f}" for a, b, d in part.hole_distances())
        size = (f"{m_to_mm(v):.3f}" for v in (part.width, part.height))
        common = (f"{m_to_mm(o.bar_width):g}", f"{m_to_mm(o.hole):g}", f"{m_to_mm(o.thickness):g}", o.material)
        row = [part.name, part.kind, part.count, part.source, " ".join(part.hole_names), distances, *size]
        out.writerow([*row, *common, part.notes])
    return stream.getvalue().encode("utf-8")


# ------------------------------------------------------------------------------------------- the API
def check_formats(formats) -> tuple:
    """``formats`` checked: a non-empty list of :data:`FORMATS`, repeats dropped."""
    if isinstance(formats, str) or not isinstance(formats, (tuple, list)) or not formats:
        validate.fail("formats", "a non-empty list of " + ", ".join(FORMATS), formats)
    for item in formats:
        validate.option("formats", item, FORMATS)
    return tuple(dict.fromkeys(formats))


def export_sheet(design, lengths=None, assembly=None, **options) -> P.Sheet:
    """The laid-out sheet of a design or walker; the keywords are :func:`export_bytes`'s (without ``formats``)."""
    from ..walker import Walker

    layout_keys = ("sheet_width_mm", "gap_mm", "all_copies")
    sheet_args = {k: options.pop(k) for k in layout_keys if k in options}
    opts = P.part_options(**options)
    if isinstance(design, Walker):
        if lengths is not None or assembly is not None:
            raise InvalidInputError(
                "A walker is exported with its own legs' lengths and modes: give no 'lengths' or 'assembly' "
                f"(change the walker, e.g. linkwear.walker.with_overrides); got lengths={lengths!r}, "
                f"assembly={assembly!r}.",
                parameter="lengths",
            )
        parts = P.walker_parts(design, opts)
    elif isinstance(design, Mechanism):
        parts = P.design_parts(design, design.default_lengths() if lengths is None else lengths, assembly, opts)
    else:
        validate.fail("design", "a Mechanism or a Walker", type(design).__name__)
    name = design.name if SAFE_NAME.fullmatch(str(design.name)) else "design"
    return P.layout(parts, opts, name=name, **sheet_args)


def export_bytes(
    design,
    lengths=None,
    assembly=None,
    *,
    formats=FORMATS,
    bar_width_mm=12.0,
    thickness_mm=6.0,
    hole_mm=4.0,
    material="plywood 6 mm",
    sheet_width_mm=600.0,
    gap_mm=4.0,
    frame=True,
    all_copies=True,
) -> dict:
    """The fabrication files of a design or a whole walker, in memory: ``{file name: bytes}``.

    Parameters
    ----------
    design : Mechanism or Walker
    lengths : ndarray, shape (n_length,) [m], a mechanism's lengths (default: its defaults); None for a walker
    assembly : str, a mechanism's assembly mode (default: its default); None for a walker
    formats : drawings among ``("svg", "dxf")``; ``NAME-parts.csv`` (the parts list) is always included
    bar_width_mm, thickness_mm, hole_mm : part width (and corner diameter), thickness and hole diameter [mm]
    material : text for the parts list
    sheet_width_mm, gap_mm : the sheet's width and the space between parts and edges [mm]
    frame : also export the frame part (the ground pins); all_copies : lay out every copy (else one of each)

    Returns
    -------
    dict: ``NAME-parts.svg``, ``NAME-parts.dxf`` (as asked) and ``NAME-parts.csv``, NAME the design's name.

    Raises
    ------
    InvalidInputError (bad option, naming it) or AssemblyError (the design does not assemble at every angle).
    """
    kinds = check_formats(formats)
    sheet = export_sheet(
        design,
        lengths,
        assembly,
        bar_width_mm=bar_width_mm,
        thickness_mm=thickness_mm,
        hole_mm=hole_mm,
        material=material,
        frame=frame,
        sheet_width_mm=sheet_width_mm,
        gap_mm=gap_mm,
        all_copies=all_copies,
    )
    return sheet_files(sheet, kinds)


def sheet_files(sheet: P.Sheet, formats=FORMATS) -> dict:
    """``{NAME-parts.svg / .dxf (as asked), NAME-parts.csv: bytes}`` of a laid-out sheet."""
    writers = {"svg": sheet_svg, "dxf": sheet_dxf}
    out = {f"{sheet.name}-parts.{kind}": writers[kind](sheet) for kind in check_formats(formats)}
    out[f"{sheet.name}-parts.csv"] = parts_csv(sheet)
    return out


def write_files(files: dict, out_dir) -> list:
    """Write ``{file name: bytes}`` into the folder ``out_dir`` (made if missing), each file atomically; returns
    the paths. Make every file first (as :func:`export_bytes` does): bad input then writes nothing."""
    paths = []
    for name, data in files.items():
        path = Path(out_dir) / name
        write_bytes(path, data)
        paths.append(path)
    return paths


def write_export(design, out_dir, lengths=None, assembly=None, **options) -> list:
    """Write :func:`export_bytes`'s files (same keywords) into the folder ``out_dir``; returns their paths."""
    return write_files(export_bytes(design, lengths, assembly, **options), out_dir)
