"""Export for fabrication (linkwear export, linkwear.report.parts_files.export_bytes).

The files are read back by independent means: the DXF by ezdxf (outlines flattened to polygons by ezdxf's own
path tools), the SVG as XML with its path data parsed here, the CSV by the csv module. Hole distances are checked
against the kinematics' pose and the link lengths the description names, not against the export's own geometry.
"""

import csv
import io
import itertools
import re
import xml.etree.ElementTree as ET

import ezdxf
import numpy as np
import pytest
from ezdxf import path as dxfpath

from linkwear.cli import main
from linkwear.errors import AssemblyError, InvalidInputError
from linkwear.kinematics import solve
from linkwear.mechanism import GROUND, load_mechanism
from linkwear.report.parts_files import export_bytes
from linkwear.walker import leg_mechanism, load_walker

TOL_MM = 1e-6
SVG = "{http://www.w3.org/2000/svg}"


# ------------------------------------------------------------------------------------------- readers
def dxf_parts(data: bytes) -> list:
    """``[(label, polygon (n, 2) mm, hole centres (k, 2) mm, hole radii)]`` of every piece on the sheet."""
    doc = ezdxf.read(io.StringIO(data.decode("utf-8")))
    msp = doc.modelspace()
    assert doc.units == ezdxf.units.MM
    outlines = [
        np.array([(v.x, v.y) for v in dxfpath.make_path(e).flattening(0.001)])
        for e in msp.query("LWPOLYLINE CIRCLE")
        if e.dxf.layer == "OUTLINE"
    ]
    holes = [(np.array(e.dxf.center)[:2], e.dxf.radius) for e in msp.query("CIRCLE") if e.dxf.layer == "HOLES"]
    labels = [(e.dxf.text, np.array(e.dxf.align_point)[:2]) for e in msp.query("TEXT") if e.dxf.layer == "LABELS"]
    out = []
    for poly in outlines:
        inside = [h for h in holes if _inside(h[0], poly)]
        names = [t for t, at in labels if _inside(at, poly)]
        assert len(names) == 1, names
        out.append((names[0], poly, np.array([c for c, _ in inside]), [r for _, r in inside]))
    assert sum(len(p[2]) for p in out) == len(holes), "a hole outside every outline"
    return out


def _inside(point, poly) -> bool:
    """Ray casting: whether ``point`` is inside the closed polygon ``poly``."""
    x, y = point
    (x1, y1), (x2, y2) = poly.T, np.roll(poly, -1, axis=0).T
    crosses = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        hit = crosses & (x < x1 + (y - y1) * (x2 - x1) / (y2 - y1))
    return bool(np.count_nonzero(hit) % 2)


def svg_parts(data: bytes) -> list:
    """``[(label, polygon (n, 2) mm, arc radius, hole centres)]`` of every piece, y up (arcs flattened here)."""
    root = ET.fromstring(data)
    assert root.get("width").endswith("mm") and root.get("viewBox").startswith("0 0 ")
    height = float(root.get("viewBox").split()[3])
    layers = {g.get("id"): g for g in root.iter(f"{SVG}g")}
    holes = [np.array([float(c.get("cx")), height - float(c.get("cy"))]) for c in layers["HOLES"]]
    labels = [(t.text, np.array([float(t.get("x")), height - float(t.get("y"))])) for t in layers["LABELS"]]
    out = []
    for element in layers["OUTLINE"]:
        if element.tag == f"{SVG}circle":
            centre, radius = (
                np.array([float(element.get("cx")), height - float(element.get("cy"))]),
                float(element.get("r")),
            )
            poly = centre + radius * np.stack([np.cos(t := np.linspace(0, 2 * np.pi, 256)), np.sin(t)], axis=1)
        else:
            poly, radius = _path(element.get("d"), height)
        names = [t for t, at in labels if _inside(at, poly)]
        assert len(names) == 1, names
        out.append((names[0], poly, radius, np.array([h for h in holes if _inside(h, poly)])))
    assert sum(len(p[3]) for p in out) == len(holes), "a hole outside every outline"
    return out


def _path(d: str, height: float) -> tuple:
    """The outline path ``M L A L A ... Z`` as a polygon (y up, arcs flattened) and its arcs' radius. Each arc
    is followed by SVG's rule: sweep-flag 0 turns counter-clockwise in y-down coordinates read y up... that is,
    counter-clockwise here, small arc: its centre is left of the chord."""
    words = re.findall(r"[MLAZ]|-?[0-9.]+", d)
    poly, radii, k = [], [], 0
    while k < len(words):
        w = words[k]
        if w in "ML":
            poly.append(np.array([float(words[k + 1]), height - float(words[k + 2])]))
            k += 3
        elif w == "A":
            r, _, _, large, sweep = (float(v) for v in words[k + 1 : k + 6])
            end = np.array([float(words[k + 6]), height - float(words[k + 7])])
            poly.extend(_arc(poly[-1], end, r, counter_clockwise=sweep == 0, large=large == 1))
            radii.append(r)
            k += 8
        else:
            k += 1
    assert np.ptp(radii) < 1e-9
    return np.array(poly), radii[0]


def _arc(start, end, r, *, counter_clockwise: bool, large: bool) -> list:
    """Points along a circular arc from ``start`` to ``end`` (after ``start``), y up."""
    chord = end - start
    half = np.linalg.norm(chord) / 2
    left = np.array([-chord[1], chord[0]]) / (2 * half)
    # the centre is left of the chord for a small counter-clockwise arc (and for a large clockwise one)
    side = 1.0 if counter_clockwise != large else -1.0
    centre = (start + end) / 2 + side * np.sqrt(max(r * r - half * half, 0.0)) * left
    a0, a1 = (np.arctan2(*(p - centre)[::-1]) for p in (start, end))
    sweep = (a1 - a0) % (2 * np.pi) if counter_clockwise else -((a0 - a1) % (2 * np.pi))
    t = a0 + sweep * np.linspace(0, 1, 65)[1:]
    return list(centre + r * np.stack([np.cos(t), np.sin(t)], axis=1))


# ------------------------------------------------------------------------------------------- expected
def expected_distances(mech, lengths, assembly) -> dict:
    """``{body name: sorted hole distances [mm]}`` from the kinematics' pose at crank angle 0; every bar whose
    length a step or the crank names is checked to be that length."""
    kin = solve(mech, lengths[None], assembly, np.array([0.0]), 1.0)
    at = {p: kin.pos[0, 0, n] * 1e3 for n, p in enumerate(mech.points)}
    named = {n: v for n, v in zip(mech.length_names, lengths, strict=True)}
    fixed = {frozenset((mech.crank.center, mech.crank.tip)): float(mech.crank.length(named)) * 1e3}
    for step in mech.steps:
        if step.kind == "circle":
            for parent, expr in zip(step.parents, step.exprs, strict=True):
                fixed[frozenset((parent, step.point))] = float(expr(named)) * 1e3
    out = {}
    for body in [b.name for b in mech.bodies] + [GROUND]:
        # a slider's guide gets no hole (its slot is not drawn), the slider block does
        joints = [j for j in (*mech.pins, *(() if body == GROUND else mech.sliders)) if body in j.bodies]
        pins = sorted({j.point for j in joints} | ({mech.crank.center} if body == GROUND else set()))
        out["frame" if body == GROUND else body] = sorted(
            float(np.linalg.norm(at[p] - at[q])) for p, q in itertools.combinations(pins, 2)
        )
        for p, q in itertools.combinations(pins, 2):
            if frozenset((p, q)) in fixed:
                assert abs(np.linalg.norm(at[p] - at[q]) - fixed[frozenset((p, q))]) < TOL_MM
    return out


def _distances(holes) -> list:
    return sorted(float(np.linalg.norm(a - b)) for a, b in itertools.combinations(holes, 2))


def _check_no_overlap(boxes):
    for (a_lo, a_hi), (b_lo, b_hi) in itertools.combinations(boxes, 2):
        assert np.any(a_hi <= b_lo) or np.any(b_hi <= a_lo), "two parts overlap on the sheet"


# ------------------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("name", ["jansen", "klann", "strider", "slider-crank"])
def test_design_hole_distances_equal_link_lengths(name):
    mech = load_mechanism(name)
    files = export_bytes(mech, formats=("svg", "dxf"), hole_mm=3.0)
    want = expected_distances(mech, mech.default_lengths(), mech.default_assembly)
    pieces = dxf_parts(files[f"{name}-parts.dxf"])
    assert sorted(p[0] for p in pieces) == sorted(want)  # one piece per body, and the frame
    for label, _poly, holes, radii in pieces:
        assert np.allclose(radii, 1.5)
        got = _distances(holes)
        assert len(got) == len(want[label]) and np.allclose(got, want[label], atol=TOL_MM, rtol=0), label
    _check_no_overlap([(p[1].min(axis=0), p[1].max(axis=0)) for p in pieces])
    svg = svg_parts(files[f"{name}-parts.svg"])
    _check_no_overlap([(p[1].min(axis=0), p[1].max(axis=0)) for p in svg])
    for label, _, radius, holes in svg:
        assert np.isclose(radius, 6.0)
        assert np.allclose(_distances(holes), want[label], atol=TOL_MM, rtol=0), label


def test_slider_block_is_a_disc_with_its_pin_hole():
    rows = {
        r["part"]: r
        for r in csv.DictReader(
            io.StringIO(export_bytes(load_mechanism("slider-crank"))["slider-crank-parts.csv"].decode())
        )
    }
    assert rows["slider"]["kind"] == "disc" and rows["slider"]["holes"] == "B"
    assert float(rows["slider"]["bbox_length_mm"]) == pytest.approx(12.0)


@pytest.mark.parametrize("name", ["strandbeest-12", "klann-4"])
def test_walker_counts_and_distances(name):
    walker = load_walker(name)
    files = export_bytes(walker, formats=("dxf",))
    rows = list(csv.DictReader(io.StringIO(files[f"{name}-parts.csv"].decode())))
    mech = walker.legs[0].mechanism
    moving = [r for r in rows if r["kind"] != "frame"]
    # every leg has the same lengths: one part per body, legs x that body (left legs' plates turned over)
    assert sorted(r["part"] for r in moving) == sorted(b.name for b in mech.bodies)
    assert all(int(r["count"]) == walker.n_legs for r in moving)
    assert sum(int(r["count"]) for r in moving) == walker.n_legs * len(mech.bodies)
    pieces = dxf_parts(files[f"{name}-parts.dxf"])
    counts = {r["part"]: int(r["count"]) for r in rows}
    assert {n: sum(p[0] == n for p in pieces) for n in counts} == counts
    _check_no_overlap([(p[1].min(axis=0), p[1].max(axis=0)) for p in pieces])
    for leg in walker.legs:
        want = expected_distances(leg_mechanism(leg), leg.lengths, leg.assembly)
        for label, _, holes, _ in pieces:
            if label != "frame":
                assert np.allclose(_distances(holes), want[label], atol=TOL_MM, rtol=0), label
    frame = [holes for label, _, holes, _ in pieces if label == "frame"][0]
    ground = set()
    for leg in walker.legs:
        m = leg_mechanism(leg)
        at = solve(m, leg.lengths[None], leg.assembly, np.array([0.0]), 1.0).pos[0, 0]
        for p in [j.point for j in m.pins if GROUND in j.bodies]:
            ground.add(tuple(np.round(at[m.point_index(p)] * 1e3, 6)))
    assert len(frame) == len(ground)


def test_one_each_and_changed_leg():
    walker = load_walker("strandbeest-12")
    rows = list(
        csv.DictReader(io.StringIO(export_bytes(walker, all_copies=False)["strandbeest-12-parts.csv"].decode()))
    )
    assert len(rows) == 8
    assert len(dxf_parts(export_bytes(walker, formats=("dxf",), all_copies=False)["strandbeest-12-parts.dxf"])) == 8


def test_csv_columns_and_options():
    mech = load_mechanism("jansen")
    lengths = mech.lengths({"j": 52.0})
    data = export_bytes(
        mech, lengths, "paper", formats=("svg",), bar_width_mm=10, thickness_mm=3, material="acrylic 3 mm"
    )
    assert set(data) == {"jansen-parts.svg", "jansen-parts.csv"}
    rows = {r["part"]: r for r in csv.DictReader(io.StringIO(data["jansen-parts.csv"].decode()))}
    for column in ("part", "count", "hole_distances_mm", "material", "bar_width_mm", "thickness_mm"):
        assert column in rows["j"]
    assert rows["j"]["hole_distances_mm"] == "J1-J2 52.000000"
    assert rows["j"]["material"] == "acrylic 3 mm" and rows["j"]["thickness_mm"] == "3"
    assert float(rows["j"]["bbox_width_mm"]) == pytest.approx(10.0)


@pytest.mark.parametrize(
    "kwargs, parameter",
    [
        ({"bar_width_mm": -1.0}, "bar_width_mm"),
        ({"bar_width_mm": float("nan")}, "bar_width_mm"),
        ({"hole_mm": 12.0}, "hole_mm"),
        ({"hole_mm": 20.0, "bar_width_mm": 30.0}, "hole_mm"),  # wider than the crank's 15 mm hole distance
        ({"thickness_mm": 0.0}, "thickness_mm"),
        ({"formats": ("pdf",)}, "formats"),
        ({"formats": "svg"}, "formats"),
        ({"material": "a\nb"}, "material"),
        ({"sheet_width_mm": 40.0}, "sheet_width_mm"),
    ],
)
def test_bad_options_rejected(kwargs, parameter):
    with pytest.raises(InvalidInputError) as info:
        export_bytes(load_mechanism("jansen"), **kwargs)
    assert info.value.parameter == parameter


def test_not_assembling_and_walker_with_lengths():
    mech = load_mechanism("jansen")
    with pytest.raises(AssemblyError, match="does not assemble"):
        export_bytes(mech, mech.lengths({"m": 40.0}))
    with pytest.raises(InvalidInputError):
        export_bytes(load_walker("strider"), mech.default_lengths())


@pytest.mark.parametrize(
    "args, status, flag",
    [
        (["--bar-width", "-2"], 2, "--bar-width"),
        (["--hole", "13"], 2, "--hole"),
        (["--format", "svg,png"], 2, "--format"),
        (["--thickness", "0"], 2, "--thickness"),
        (["--set", "m=40"], 1, "does not assemble"),
    ],
)
def test_command_bad_input_writes_nothing(tmp_path, capsys, args, status, flag):
    out = tmp_path / "parts"
    assert main(["export", "jansen", "--out", str(out), *args]) == status
    err = capsys.readouterr().err
    assert flag in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_command_writes_files(tmp_path, capsys):
    assert main(["export", "klann-4", "--out", str(tmp_path), "--format", "dxf", "--material", "MDF 4 mm"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["klann-4-parts.csv", "klann-4-parts.dxf"]
    assert "MDF 4 mm" in (tmp_path / "klann-4-parts.csv").read_text()
    assert main(["export", "strider", "--walker", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "strider-parts.svg").is_file()


def test_command_walker_options_and_out_file(tmp_path, capsys):
    assert main(["export", "klann-4", "--assembly", "paper", "--out", str(tmp_path / "a")]) == 2
    assert "'--assembly' option of export applies to a mechanism" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert main(["export", "jansen", "--out", str(tmp_path / "file")]) == 2
    assert "--out" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
