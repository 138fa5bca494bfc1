"""The examples run, the worked example is physically sound, and docs/mechanism-format.md tells the truth."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from linkwear import InvalidInputError, Settings, evaluate, load_mechanism
from linkwear.mechanism import parse_mechanism
from linkwear.templates import FOURBAR

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
EXAMPLE = EXAMPLES / "fourbar_leg.toml"
DOC = ROOT / "docs" / "mechanism-format.md"
SETTINGS = Settings(angles=120)


@pytest.mark.parametrize("script", sorted(EXAMPLES.glob("*.py")), ids=lambda p: p.name)
def test_example_scripts_run(script, tmp_path):
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() and "Traceback" not in proc.stderr


def test_evaluate_custom_prints_gait_and_wear(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "evaluate_custom.py")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    for fragment in ("duty", "step", "total wear", "O (crank-ground)", "B (rocker-ground)"):
        assert fragment in proc.stdout


@pytest.fixture(scope="module")
def leg():
    return load_mechanism(str(EXAMPLE))


def test_example_assembles_and_balances_in_every_mode(leg):
    assert leg.assemblies and leg.default_assembly == "open"
    for mode in leg.assemblies:
        ev = evaluate(leg, assembly=mode, settings=SETTINGS)
        assert ev.assembles[0] and ev.margin[0] > 0.05, mode
        assert ev.newton_euler_residual[0] < 1e-9, mode
        assert ev.energy_check[0] < 1e-9, mode
        assert np.all(np.isfinite(ev.wear_mean)) and np.all(ev.wear_mean > 0)


def test_example_is_a_leg_in_its_default_mode(leg):
    """The properties the docs claim: foot below the frame, flat stance, about 50 mm step."""
    ev = evaluate(leg, settings=SETTINGS)
    foot_y = ev.foot[0, :, 1]
    ground_y = [ev.pos[0, 0, leg.point_index(name), 1] for name in leg.ground]
    assert foot_y.max() < min(ground_y) - 0.03
    assert 0.045 < ev.step[0] < 0.055 and ev.flatness[0] < 0.02 and 0.4 < ev.duty[0] < 0.6


def test_branch_rule_as_documented(leg):
    """Each circle step returns the X with sign((P2 - P1) x (X - P1)) = its branch sign, at every angle."""
    for mode, assembly in leg.assemblies.items():
        ev = evaluate(leg, assembly=mode, settings=SETTINGS)
        for step in (s for s in leg.steps if s.kind == "circle"):
            p1, p2, x = (ev.pos[0, :, leg.point_index(n)] for n in (*step.parents, step.point))
            d, r = p2 - p1, x - p1
            cross = d[:, 0] * r[:, 1] - d[:, 1] * r[:, 0]
            assert np.all(np.sign(cross) == assembly.branches[step.point]), (mode, step.point)


def test_attach_step_as_documented(leg):
    """The foot as an attach step (along u, across perp(u) = u turned +90 deg) lands on the circle step's foot."""
    lengths = dict(zip(leg.length_names, leg.default_lengths_mm, strict=True))
    a, c, coupler = lengths["foot_a"], lengths["foot_c"], lengths["coupler"]
    along = (a * a - c * c + coupler * coupler) / (2 * coupler)
    across = float(np.sqrt(a * a - along * along))  # branch +1: left of A -> C
    circle = '[[steps]]\npoint = "F"          # the foot: |F - A| = foot_a, |F - C| = foot_c\nkind = "circle"\n'
    circle += 'from = ["A", "C"]\nradii = ["foot_a", "foot_c"]\n'
    attach = f'[[steps]]\npoint = "F"\nkind = "attach"\nfrom = ["A", "C"]\nalong = {along!r}\nacross = {across!r}\n'
    assert circle in FOURBAR
    text = FOURBAR.replace(circle, attach).replace("branches = { C = 1, F = 1 }", "branches = { C = 1 }")
    text = text.replace("branches = { C = -1, F = 1 }", "branches = { C = -1 }")
    attached = parse_mechanism(text, path="attach.toml")
    ev_circle = evaluate(leg, settings=SETTINGS)
    ev_attach = evaluate(attached, settings=SETTINGS)
    assert np.max(np.abs(ev_attach.foot - ev_circle.foot)) < 1e-12


def test_example_file_template_and_doc_are_one_text():
    text = EXAMPLE.read_text(encoding="utf-8")
    assert text == FOURBAR
    blocks = re.findall(r"```toml\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert text in blocks, "the worked example in docs/mechanism-format.md differs from examples/fourbar_leg.toml"


def test_doc_expression_snippets_evaluate_as_documented(leg):
    """The expression table: bare numbers added are mm, numbers in products are factors."""
    cases = {"a + 3": 40.0 + 3.0, "0.5 * a": 20.0, "a / 2": 20.0, "2 * (a - 5)": 70.0, "2 * 3": 6.0, "-a": -40.0}
    for text, expected_mm in cases.items():
        mech = parse_mechanism(_one_length_mech(text), path="x.toml")
        ev = evaluate(mech, settings=Settings(angles=8))
        b = ev.pos[0, 0, mech.point_index("B")]
        assert abs(b[0] * 1e3 - expected_mm) < 1e-9, text
    with pytest.raises(InvalidInputError, match="multiplies or divides two lengths"):
        parse_mechanism(_one_length_mech("a * a"), path="x.toml")


def _one_length_mech(x_expr: str) -> str:
    """A crank-rocker whose rocker pivot B is at (x_expr, 0), with a = 40 mm."""
    return f"""
name = "probe"
[lengths_mm]
a = 40.0
[ground]
O = [0, 0]
B = ["{x_expr}", 0]
[crank]
center = "O"
tip = "A"
length = 1.0
[[steps]]
point = "C"
from = ["A", "B"]
radii = [200.0, 200.0]
[[bodies]]
name = "crank"
bars = [["O", "A"]]
[[bodies]]
name = "coupler"
bars = [["A", "C"]]
[[bodies]]
name = "rocker"
bars = [["B", "C"]]
[[pins]]
point = "O"
bodies = ["crank", "ground"]
[[pins]]
point = "A"
bodies = ["crank", "coupler"]
[[pins]]
point = "C"
bodies = ["coupler", "rocker"]
[[pins]]
point = "B"
bodies = ["rocker", "ground"]
[foot]
point = "C"
body = "coupler"
[assembly.up]
branches = {{ C = 1 }}
"""


# The mistakes of the table "What a mistake looks like": (what the doc says you write, old text, new text).
_MISTAKES = [
    ("name = fourbar_leg", 'name = "fourbar_leg"', "name = fourbar_leg"),
    ("[length_mm]", "[lengths_mm]", "[length_mm]"),
    ("coupler = -28.0", "coupler = 28.0 ", "coupler = -28.0"),
    ('radii = ["couplr", "rocker"]', 'radii = ["coupler", "rocker"]', 'radii = ["couplr", "rocker"]'),
    (
        'radii = ["coupler * rocker / 10", "rocker"]',
        'radii = ["coupler", "rocker"]',
        'radii = ["coupler * rocker / 10", "rocker"]',
    ),
    ('from = ["A", "F"]', 'from = ["A", "B"]', 'from = ["A", "F"]'),
    ('bars = [["B", "D"]]', 'bars = [["B", "C"]]', 'bars = [["B", "D"]]'),
    (
        'bodies = ["crank", "rocker"]',
        'point = "C"\nbodies = ["coupler", "rocker"]',
        'point = "C"\nbodies = ["crank", "rocker"]',
    ),
    ("branches = { C = 1 }", "branches = { C = 1, F = 1 }", "branches = { C = 1 }"),
    ("branches = { C = 1, F = 0 }", "branches = { C = 1, F = 1 }", "branches = { C = 1, F = 0 }"),
    ("the pin at B left out", '[[pins]]\nname = "B (rocker-ground)"\npoint = "B"\nbodies = ["rocker", "ground"]\n', ""),
    ('body = "rocker"', '[foot]\npoint = "F"\nbody = "coupler"', '[foot]\npoint = "F"\nbody = "rocker"'),
    ('a bar `["C", "O"]` added', 'bars = [["B", "C"]]', 'bars = [["B", "C"], ["C", "O"]]'),
]


@pytest.mark.parametrize("label,old,new", _MISTAKES, ids=[m[0] for m in _MISTAKES])
def test_documented_error_messages_are_the_real_ones(label, old, new):
    assert FOURBAR.count(old) >= 1, old
    text = FOURBAR.replace(old, new, 1)
    with pytest.raises(InvalidInputError) as info:
        evaluate(parse_mechanism(text, path="leg.toml"), settings=Settings(angles=60))
    message = str(info.value)
    row = next((line for line in DOC.read_text(encoding="utf-8").splitlines() if label in line and "|" in line), None)
    assert row is not None, f"no row for {label!r} in the doc's table"
    assert message in row, f"the doc says\n{row}\nbut linkwear says\n{message}"
    assert "\n" not in message
