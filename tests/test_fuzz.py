"""Fuzzing the edges (issue 12, item 6): Hypothesis draws malformed description files and command lines from the
classes of hostile and careless input, and every one must end with exit 1 or 2, exactly one line on stderr, no
traceback, and within a bounded time.

Most cases run in-process (``linkwear.cli.main`` with stdout and stderr captured); a few run as subprocesses under
a hard timeout, so that a hang fails the test instead of stalling it.
"""

import contextlib
import io
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from linkwear.cli import main

EXAMPLE = (Path(__file__).parents[1] / "examples" / "fourbar_leg.toml").read_text()
IN_PROCESS_SECONDS = 20.0
SUBPROCESS_SECONDS = 60.0
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)


def call(argv):
    """``main(argv)`` with stdout and stderr captured: (exit status, stdout, stderr, seconds)."""
    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue(), time.perf_counter() - start


def check(code, err, seconds, limit=IN_PROCESS_SECONDS):
    assert code in (1, 2), (code, err)
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert err.startswith("linkwear: ") and "linkwear: error: linkwear" not in err, err
    assert seconds < limit, (seconds, err)


# --------------------------------------------------------------------------------------- hostile payloads
def toml_value(draw_kind, size):
    """A TOML value of a hostile kind (none of them a valid name, length or expression here)."""
    return {
        "table": "{ x = 1, y = [2] }",
        "array": '["a", ["b"]]',
        "nested arrays": "[" * size + "]" * size,
        "huge integer": "9" * (size + 7),  # above every bound (1e6 mm, 360 deg, 1)
        "huge float": "1e308",
        "inf": "inf",
        "nan": "nan",
        "boolean": "true",
        "empty string": '""',
        "path": json.dumps("../" * (size % 7 + 1) + "UP"),
        "absolute path": json.dumps("/tmp/ABS"),
        "control characters": json.dumps("a\nb\x00"),
        "long expression": json.dumps("-pivot_x" + "*1" * (size + 130)),  # above 256 characters
        "deep expression": json.dumps("-" * min(size, 250) + "pivot_x") if size > 40 else json.dumps("-" * 100 + "x"),
        "chained sums": json.dumps("+".join(["pivot_x"] * max(size, 40))),
        "division by zero": json.dumps("pivot_x/(1-1)"),
        "unknown name": json.dumps("nope + 1"),
        "python code": json.dumps("__import__('os').system('touch PWNED')"),
    }[draw_kind]


KINDS = [
    "table",
    "array",
    "nested arrays",
    "huge integer",
    "huge float",
    "inf",
    "nan",
    "boolean",
    "empty string",
    "path",
    "absolute path",
    "control characters",
    "long expression",
    "deep expression",
    "chained sums",
    "division by zero",
    "unknown name",
    "python code",
]

# (line as it is in the example, its key, the kinds that are NOT a problem there and are skipped)
FIELDS = [
    ('name = "fourbar_leg"', "name", set()),
    ('default_assembly = "open"', "default_assembly", set()),
    ("stance_fraction = 0.15", "stance_fraction", set()),
    ("crank = 15.0", "crank", set()),
    ('B = ["-pivot_x", "pivot_y"]', "B", set()),
    ('center = "O"', "center", set()),
    ('length = "crank"', "length", set()),
    ('direction = "ccw"', "direction", set()),
    ("phase_deg = 0.0", "phase_deg", set()),
    ('from = ["A", "B"]', "from", set()),
    ('bars = [["O", "A"]]', "bars", set()),
    ('point = "F"', "point", set()),
    ('radii = ["coupler", "rocker"]', "radii", set()),
    ('kind = "circle"', "kind", set()),
    ('tip = "A"', "tip", set()),
    ('body = "coupler"', "body", set()),
    ("branches = { C = 1, F = 1 }", "branches", set()),
    (
        'name = "A (crank-coupler)"',
        "name",
        {
            "path",
            "absolute path",
            "long expression",
            "deep expression",
            "chained sums",
            "division by zero",
            "unknown name",
            "python code",
        },
    ),
]


@st.composite
def malformed_description(draw):
    """The example with one field replaced by a hostile value, or one of the structural classes of item 6."""
    structural = draw(
        st.sampled_from(
            ["field", "field", "field", "duplicate pin", "mode path", "list element", "huge file", "truncated"]
        )
    )
    size = draw(st.integers(min_value=1, max_value=6000))
    if structural == "duplicate pin":
        return EXAMPLE.replace('name = "A (crank-coupler)"', 'name = "O (crank-ground)"')
    if structural == "mode path":
        mode = draw(st.sampled_from(["x/../../../MODE_UP", "/abs", "", "a b", "..", "m" * 100]))
        return EXAMPLE.replace("[assembly.open]", f"[assembly.{json.dumps(mode)}]").replace(
            'default_assembly = "open"', f"default_assembly = {json.dumps(mode)}"
        )
    if structural == "list element":
        kind = draw(st.sampled_from(["table", "array", "huge integer", "boolean", "nested arrays"]))
        return EXAMPLE.replace('bodies = ["crank", "ground"]', f'bodies = [{toml_value(kind, size)}, "ground"]', 1)
    if structural == "huge file":
        return EXAMPLE + "\n# " + "x" * 1_000_001
    if structural == "truncated":
        return EXAMPLE[: draw(st.integers(min_value=0, max_value=len(EXAMPLE) // 3))]
    line, key, fine = draw(st.sampled_from(FIELDS))
    kind = draw(st.sampled_from([k for k in KINDS if k not in fine]))
    assert line in EXAMPLE, line
    return EXAMPLE.replace(line, f"{key} = {toml_value(kind, size)}", 1)


@FUZZ
@given(text=malformed_description(), command=st.sampled_from(["evaluate", "draw"]))
def test_malformed_descriptions_end_in_one_line(tmp_path_factory, text, command):
    folder = tmp_path_factory.mktemp("fuzz")
    leg = folder / "leg.toml"
    leg.write_text(text, encoding="utf-8")
    argv = [command, leg, "--angles", "36"] if command == "evaluate" else [command, leg, "--out", folder / "x.png"]
    code, out, err, seconds = call(argv)
    check(code, err, seconds)
    assert not (folder / "x.png").exists() and not Path("PWNED").exists()
    assert not list(folder.parent.glob("*UP*")) and not list(folder.parent.parent.glob("*UP*"))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("field", FIELDS, ids=lambda f: f[0][:24])
@pytest.mark.parametrize("size", [1, 400, 5000])
def test_every_field_with_every_hostile_kind_is_one_line(field, kind, size):
    """The whole grid of field x kind x size, parse only (fast): the classes that sampling may miss."""
    from linkwear.errors import InvalidInputError
    from linkwear.mechanism import parse_mechanism

    line, key, fine = field
    if kind in fine:
        pytest.skip("a valid value there")
    start = time.perf_counter()
    with pytest.raises(InvalidInputError) as info:
        parse_mechanism(EXAMPLE.replace(line, f"{key} = {toml_value(kind, size)}", 1), path="leg.toml")
    message = str(info.value)
    assert "\n" not in message and "leg.toml" in message and len(message) < 1000
    assert time.perf_counter() - start < 2.0


# ---------------------------------------------------------------------------------------- command lines
HOSTILE_OPTIONS = {
    "--angles": ["100000000", "-5", "3", "x", "1e3", "99999999999999999999"],
    "--speed": ["1e308", "5e-324", "0", "-1", "nan", "inf", "x"],
    "--load": ["1e308", "-1", "nan", "inf"],
    "--set": ["b=1e308", "b=-1", "b", "=3", "zz=4", "b=nan", "b=" + "9" * 400],
    "--design": ["nothing.json", "front.csv:", "b=", "/proc/self/mem", "x" * 5000],
    "--scheduler": [
        "tcp://[::1",
        "tcp://a..b:8786",
        "udp://127.0.0.1:1",
        "tcp://127.0.0.1:0",
        "tcp://h:99999",
        "tcp://127.0.0.1:x",
        ":::",
    ],
    "--out": ["/proc/linkwear-fuzz", "AFILE/sub"],
    "--assembly": ["../x", "nope", ""],
}
STUDY_OPTIONS = {
    "--pop": ["100000000", "0", "-3"],
    "--samples": ["1000000000", "0"],
    "--builds": ["1000000000", "0", "-1"],
    "--n": ["1073741824", "3", "0"],
    "--speeds": ["0.5:4:100000000", "1e308", "0", "a:b:c"],
    "--loads": ["1e308", "-5", "nan"],
    "--seed": ["-1"],
}
COMMANDS = {
    "evaluate": (["evaluate", "--angles", "36"], ["--angles", "--speed", "--load", "--set", "--design", "--assembly"]),
    "draw": (["draw", "fourbar"], ["--set", "--design", "--out", "--assembly"]),
    "optimize": (
        ["optimize", "--quick"],
        [
            "--angles",
            "--speed",
            "--load",
            "--set",
            "--scheduler",
            "--out",
            "--assembly",
            "--pop",
            "--samples",
            "--seed",
        ],
    ),
    "envelope": (
        ["sensitivity", "envelope", "--quick", "--design", "b=40"],
        ["--angles", "--speed", "--load", "--scheduler", "--out", "--speeds", "--loads", "--assembly"],
    ),
    "elasticity": (
        ["sensitivity", "elasticity", "--quick"],
        ["--angles", "--speed", "--load", "--scheduler", "--out", "--assembly", "--seed"],
    ),
    "sobol": (["sensitivity", "sobol", "--quick"], ["--angles", "--speed", "--scheduler", "--out", "--n"]),
    "tolerance": (
        ["tolerance", "--quick"],
        ["--angles", "--speed", "--load", "--design", "--scheduler", "--out", "--builds"],
    ),
    "reproduce": (["reproduce", "--quick"], ["--scheduler", "--out", "--seed"]),
}


@st.composite
def malformed_command(draw):
    name = draw(st.sampled_from(sorted(COMMANDS)))
    base, options = COMMANDS[name]
    option = draw(st.sampled_from(options))
    value = draw(st.sampled_from({**HOSTILE_OPTIONS, **STUDY_OPTIONS}[option]))
    argv = list(base)
    if name == "tolerance" and option != "--design":
        argv += ["--design", "b=40"]
    return argv + [option, value]


@FUZZ
@given(argv=malformed_command())
def test_malformed_command_lines_end_in_one_line(tmp_path_factory, argv):
    _check_in(tmp_path_factory.mktemp("cli"), argv)


def _check_in(folder, argv):
    """Run ``argv`` in ``folder`` (beside a file AFILE, with a default --out), and check its end: one line."""
    (folder / "AFILE").write_text("x")
    with contextlib.chdir(folder):
        if "--out" not in argv:
            argv = argv + (["--out", "x.png"] if argv[0] == "draw" else [] if argv[0] == "evaluate" else ["--out", "o"])
        code, out, err, seconds = call(argv)
    check(code, err, seconds)
    assert not (folder / "o" / "summary.json").exists()


def _grid():
    for name, (base, options) in sorted(COMMANDS.items()):
        for option in options:
            for value in {**HOSTILE_OPTIONS, **STUDY_OPTIONS}[option]:
                extra = ["--design", "b=40"] if name == "tolerance" and option != "--design" else []
                yield pytest.param([*base, *extra, option, value], id=f"{name} {option} {value[:20]}")


@pytest.mark.parametrize("argv", list(_grid()))
def test_every_command_with_every_hostile_option_is_one_line(argv, tmp_path):
    """The whole grid of command x option x value, in-process: the cases that sampling may miss."""
    _check_in(tmp_path, argv)


# ------------------------------------------------------------------------------- a few, as subprocesses
SUBPROCESS_CASES = [
    ["evaluate", "--speed", "1e308"],
    ["draw", "fourbar", "--gif", "x.gif", "--dpi", "600", "--frames", "360"],
    ["tolerance", "--design", "b=40", "--builds", "1000000000"],
    ["sensitivity", "sobol", "--n", "1073741824"],
    ["optimize", "--quick", "--scheduler", "tcp://[::1"],
    ["sensitivity", "envelope", "--design", "b=40", "--speeds", "0.5:4:100000000"],
]


@pytest.mark.parametrize("argv", SUBPROCESS_CASES, ids=lambda a: " ".join(a[:3]))
def test_hostile_command_lines_end_quickly_as_subprocesses(argv, tmp_path):
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "linkwear.cli", *argv],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=SUBPROCESS_SECONDS,
    )
    check(proc.returncode, proc.stderr, time.perf_counter() - start, SUBPROCESS_SECONDS)
    assert not list(tmp_path.iterdir())


def test_a_hostile_description_ends_quickly_as_a_subprocess(tmp_path):
    leg = tmp_path / "leg.toml"
    leg.write_text(EXAMPLE.replace('B = ["-pivot_x", "pivot_y"]', 'B = ["-pivot_x' + "*1" * 2500 + '", "pivot_y"]'))
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "linkwear.cli", "draw", str(leg)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=SUBPROCESS_SECONDS,
    )
    check(proc.returncode, proc.stderr, time.perf_counter() - start, SUBPROCESS_SECONDS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["leg.toml"]
