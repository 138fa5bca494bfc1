"""The explorer's model without a browser: checked fields, the URL, a results folder's front, the views."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest

from linkwear import Settings, evaluate
from linkwear.cli import build_parser
from linkwear.errors import InvalidInputError
from linkwear.explore import drawing, model
from linkwear.explore.results import read_front
from linkwear.mechanism import load_mechanism


@pytest.fixture(scope="module")
def jansen():
    return model.Subject(load_mechanism("jansen"))


@pytest.mark.parametrize(
    "text, reason",
    [("", "empty"), ("abc", "not a number"), ("nan", "not a finite"), ("inf", "not a finite"), ("-3", "out of range")],
)
def test_a_bad_field_value_is_one_line_naming_the_field_and_the_reason(text, reason):
    with pytest.raises(InvalidInputError) as info:
        model.parse_number("length b", text, low=0.0)
    assert str(info.value).startswith("length b: ") and reason in str(info.value) and "\n" not in str(info.value)


def test_zero_is_refused_for_a_length_and_accepted_for_a_load():
    with pytest.raises(InvalidInputError):
        model.parse_number("length b", "0", low=0.0)
    assert model.parse_number("load", "0", low=0.0, high=100.0, unit="N", open_low=False) == 0.0


def test_the_view_gives_evaluate_s_total_wear_and_pin_forces(jansen):
    design = jansen.start().with_length(2, 40.0)
    view = jansen.view(design)
    ev = evaluate(
        "jansen", lengths_mm=dict(zip(jansen.length_names, design.lengths_mm, strict=True)), settings=Settings()
    )
    assert view.ok
    assert view.total_wear_mm3 == pytest.approx(ev.wear_total_mean[0] * 1e9, rel=1e-12)
    assert np.allclose(view.pin_force_N, ev.pin_force_mag[0], rtol=1e-12, atol=1e-12)
    assert view.wear_mm3.sum() == pytest.approx(view.total_wear_mm3, rel=1e-12)  # the bars add up to the total
    pose = view.poses[0]
    assert np.allclose(pose.pos_mm[:, pose.crank], pose.pos_mm[0, pose.crank])  # the crank pivot is on the ground


def test_a_design_that_does_not_assemble_names_the_step_and_its_angles(jansen):
    view = jansen.view(jansen.start().with_length(1, 80.0))
    report = evaluate("jansen", lengths_mm={"b": 80.0}, settings=Settings(method="dense")).failure(0)
    assert not view.ok and view.failure == report
    assert f"step {report['step']!r}" in view.message
    assert drawing.failure_spans(view) == [tuple(report["angles_deg"][0])]
    assert report["step"] in drawing.short_failure(view)


def test_a_range_across_zero_is_two_spans():
    view = model.View(None, False, failure={"angles_deg": [[283.2, 99.7]]})
    assert drawing.failure_spans(view) == [(283.2, 360.0), (0.0, 99.7)]


def test_the_query_string_round_trips_and_refuses_what_it_does_not_know(jansen):
    design = jansen.start().with_length(3, 41.25).replace(speed_rev_s=1.5, load_N=12.0)
    query = model.parse_query_string(model.to_query(jansen, design))
    assert model.from_query(jansen, jansen.start(), query) == design
    for bad in ({"mechanism": ["klann"]}, {"zz": ["1"]}, {"b": ["-1"]}, {"b": ["x"]}, {"assembly": ["none"]}):
        with pytest.raises(InvalidInputError):
            model.from_query(jansen, jansen.start(), bad)


def _results(folder, rows):
    folder.mkdir()
    base = dict(zip("abcdefghijklm", load_mechanism("jansen").default_lengths_mm, strict=True))
    summary = {"mechanism": "jansen", "assembly": "paper", "baseline": {"lengths_mm": base}}
    (folder / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    header = ["design", "seed", *(f"{n}_mm" for n in base), "f1", "f2", "step_mm"]
    lines = [",".join(header)] + [",".join(r) for r in rows]
    (folder / "front.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return base


def test_a_results_folder_gives_the_front_and_its_designs(tmp_path):
    values = [f"{v:g}" for v in load_mechanism("jansen").default_lengths_mm]
    base = _results(tmp_path / "run", [["D1", "0", *values[:1], "43", *values[2:], "0.8", "0.9", "60"]])
    front = read_front(tmp_path / "run")
    assert (front.subject, front.assembly, front.labels, front.x, front.y) == (
        "jansen",
        "paper",
        ("D1",),
        (0.8,),
        (0.9,),
    )
    assert front.lengths_mm[0] == base | {"b": 43.0}  # step_mm is a metric, not a link
    args = build_parser().parse_args(["explore", str(tmp_path / "run"), "--no-browser"])
    from linkwear.commands.explore import prepare

    subject, start, got, baseline = prepare(args)
    assert subject.name == "jansen" and start.assembly == "paper" and got == front
    assert baseline.lengths_mm == tuple(base.values())


@pytest.mark.parametrize("cell, reason", [("abc", "not a number"), ("nan", "not a finite")])
def test_a_malformed_front_is_one_line_naming_the_file(tmp_path, cell, reason):
    values = [f"{v:g}" for v in load_mechanism("jansen").default_lengths_mm]
    _results(tmp_path / "run", [["D1", "0", cell, *values[1:], "0.8", "0.9", "60"]])
    with pytest.raises(InvalidInputError, match=reason):
        read_front(tmp_path / "run")


def test_a_folder_without_a_front_is_refused(tmp_path):
    with pytest.raises(InvalidInputError, match="no front.csv"):
        read_front(tmp_path)


def test_the_command_refuses_a_bad_port():
    args = build_parser().parse_args(["explore", "jansen", "--port", "70000", "--no-browser"])
    from linkwear.commands.explore import prepare

    with pytest.raises(InvalidInputError, match="--port"):
        prepare(args)


def test_a_walker_view_gives_the_machine_s_total_wear():
    from linkwear.evaluate_walker import evaluate_walker, machine_summary
    from linkwear.walker import load_walker

    walker = load_walker("strandbeest-6")
    subject = model.Subject(walker=walker)
    view = subject.view(subject.start())
    wev = evaluate_walker(
        walker, np.array(subject.start().lengths_mm)[None] * 1e-3, settings=subject.settings(subject.start())
    )
    assert view.ok and len(view.poses) == len(wev.groups)
    assert math.isclose(view.total_wear_mm3, machine_summary(wev)["machine_wear_total"][0] * 1e9, rel_tol=1e-12)


def test_without_bokeh_the_command_says_what_to_install(monkeypatch, capsys):
    import docrun

    from linkwear.cli import main

    monkeypatch.setitem(sys.modules, "bokeh", None)  # `import bokeh` raises ImportError
    assert main(["explore", "jansen", "--no-browser"]) == 2
    message = capsys.readouterr().err
    assert "pip install '.[explore]'" in message and message.count("\n") == 1
    for requirement in docrun.extras()["explore"]:
        assert requirement in message


def test_a_port_in_use_is_one_line(capsys):
    import socket

    from linkwear.cli import main

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["explore", "jansen", "--no-browser", "--port", str(port)]) == 2
    message = capsys.readouterr().err
    assert f"port {port}" in message and message.count("\n") == 1


def test_a_page_never_starts_blank(jansen):
    from linkwear.explore.app import ExplorerApp

    start = jansen.start()
    link = ExplorerApp(jansen, start, query=model.parse_query_string("b=80"))  # a link to a design that fails
    assert link.view.ok and link.view.design == start and link.design.lengths_mm[1] == 80.0
    assert "step J2" in link.fail_label.text
    failing = ExplorerApp(jansen, start.with_length(1, 80.0))  # a starting design that fails
    assert failing.view.ok and failing.view.design.lengths_mm == start.lengths_mm
    bad = ExplorerApp(jansen, start, query=model.parse_query_string("zz=3"))
    assert bad.view.design == start and "zz" in bad.status.text
