"""Mechanism descriptions: loading built-ins and user files, and rejecting malformed ones with clear messages."""

from importlib import resources

import numpy as np
import pytest

from linkwear import InvalidInputError, evaluate, load_mechanism
from linkwear.mechanism import builtin_names, parse_mechanism

JANSEN = (resources.files("linkwear.mechanisms") / "jansen.toml").read_text()


def test_builtins_include_jansen_with_two_modes():
    assert "jansen" in builtin_names()
    mech = load_mechanism("jansen")
    assert set(mech.assemblies) == {"strandbeest", "paper"}
    assert mech.default_assembly == "strandbeest"
    assert len(mech.bodies) == 7 and len(mech.pins) == 10
    assert 3 * len(mech.bodies) - 2 * len(mech.pins) == 1


def test_user_file_reproducing_builtin_gives_identical_results(tmp_path):
    path = tmp_path / "my_leg.toml"
    path.write_text(JANSEN)
    for mode in ("paper", "strandbeest"):
        a, b = evaluate("jansen", assembly=mode), evaluate(str(path), assembly=mode)
        assert np.array_equal(a.pin_force, b.pin_force)
        assert np.array_equal(a.wear_mean, b.wear_mean)


def test_expressions_in_ground_points():
    text = JANSEN.replace('G = ["-a", "-l"]', 'G = ["-(a + l) + l", "-0.5*l - 0.5*l"]')
    mech = parse_mechanism(text)
    a = evaluate(mech, assembly="paper")
    b = evaluate("jansen", assembly="paper")
    assert np.allclose(a.pos, b.pos, atol=1e-15)


def _bad(text, *fragments):
    with pytest.raises(InvalidInputError) as info:
        parse_mechanism(text, path="leg.toml")
    message = str(info.value)
    assert "leg.toml" in message and "\n" not in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_malformed_toml():
    _bad("name = ", "not valid TOML")


def test_step_uses_point_before_it_is_defined():
    text = JANSEN.replace('from = ["J2", "G"]', 'from = ["J5", "G"]')
    _bad(text, "steps[1].from", "'J5'", "before it is defined")


def test_body_without_bars():
    text = JANSEN.replace('bars = [["G", "J4"]]', "bars = []")
    _bad(text, "bodies[4].bars", "'c'", "no bars")


def test_pin_on_unknown_body():
    text = JANSEN.replace('bodies = ["f", "foot"]', 'bodies = ["f", "shoe"]')
    _bad(text, "pins[9].bodies", "'shoe'", "unknown body")


def test_pin_point_not_on_body():
    text = JANSEN.replace('point = "J5"\nbodies = ["f", "foot"]', 'point = "J2"\nbodies = ["f", "foot"]')
    _bad(text, "pins[9].point", "'J2'")


def test_not_single_dof():
    text = JANSEN.replace('[[pins]]\nname = "J5 (f-foot)"\npoint = "J5"\nbodies = ["f", "foot"]\n', "")
    _bad(text, "3 degrees of freedom", "Grübler")


def test_unknown_length_in_expression():
    text = JANSEN.replace('radii = ["j", "b"]', 'radii = ["j", "bb"]')
    _bad(text, "steps[0].radii[1]", "'bb'")


@pytest.mark.parametrize("value", ["-41.5", "0.0", "nan", "inf", '"41.5"'])
def test_bad_default_length(value):
    text = JANSEN.replace("b = 41.5", f"b = {value}")
    _bad(text, "lengths_mm.b", "finite positive")


def test_branch_sign_must_be_plus_or_minus_one():
    text = JANSEN.replace("J2 = 1, J3 = 1", "J2 = 2, J3 = 1")
    _bad(text, "assembly.paper.branches.J2", "+1 or -1")


def test_missing_branch():
    text = JANSEN.replace("J2 = 1, J3 = 1, ", "")
    _bad(text, "assembly.paper.branches", "'J2'")


def test_unknown_top_level_field():
    _bad("colour = 'red'\n" + JANSEN, "'colour'", "not a known field")


def test_point_defined_twice():
    text = JANSEN.replace('point = "J3"\nkind', 'point = "J2"\nkind')
    _bad(text, "steps[1].point", "defined twice")


def test_body_bars_not_connected():
    text = JANSEN.replace('bars = [["J4", "J5"], ["J5", "F"], ["J4", "F"]]', 'bars = [["J4", "J5"], ["J2", "F"]]')
    _bad(text, "bodies[6].bars", "connected")


def test_non_rigid_body_is_caught_at_evaluation():
    # a bar between two points that the construction does not hold at a fixed distance
    text = JANSEN.replace('bars = [["J3", "J5"]]', 'bars = [["J3", "J5"], ["J5", "J2"]]')
    mech = parse_mechanism(text, path="leg.toml")
    with pytest.raises(InvalidInputError, match="not rigid"):
        evaluate(mech, assembly="paper")


def test_unknown_mechanism_name():
    with pytest.raises(InvalidInputError, match="Unknown mechanism 'nope'"):
        load_mechanism("nope")


def test_unknown_assembly_and_link(jansen):
    with pytest.raises(InvalidInputError, match="Unknown assembly mode 'upside'"):
        jansen.assembly("upside")
    with pytest.raises(InvalidInputError, match="Unknown link 'z'"):
        jansen.lengths({"z": 3.0})


@pytest.mark.parametrize("value", [-1.0, 0.0, float("nan"), float("inf"), "abc"])
def test_bad_override_length(jansen, value):
    with pytest.raises(InvalidInputError, match="link 'b'.*finite positive"):
        jansen.lengths({"b": value})


def test_attach_step_places_rigid_point():
    # put the foot point F by an attach step at the same place as the circle step
    mech = load_mechanism("jansen")
    ev = evaluate(mech, assembly="paper")
    f, j4, j5 = (ev.pos[0, 0, mech.point_index(n)] for n in ("F", "J4", "J5"))
    u = (j5 - j4) / np.linalg.norm(j5 - j4)
    along, across = float(np.dot(f - j4, u)) * 1e3, float(np.cross(np.r_[u, 0], np.r_[f - j4, 0])[2]) * 1e3
    text = JANSEN.replace(
        'point = "F"\nkind = "circle"\nfrom = ["J4", "J5"]\nradii = ["i", "h"]',
        f'point = "F"\nkind = "attach"\nfrom = ["J4", "J5"]\nalong = {along!r}\nacross = {across!r}',
    ).replace("J5 = -1, F = 1", "J5 = -1")
    attached = evaluate(parse_mechanism(text), assembly="paper")
    assert np.allclose(attached.pos, ev.pos, atol=1e-12)
    assert np.allclose(attached.vel, ev.vel, rtol=1e-9, atol=1e-12)
    assert np.allclose(attached.pin_force, ev.pin_force, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize(
    "old,new,field",
    [
        ("phase_deg = 0.0", "phase = 30.0", "crank.phase"),
        ('name = "crank"\nbars', 'name = "crank"\ncolour = "red"\nbars', "bodies[0].colour"),
        (
            'point = "O"\nbodies = ["crank", "ground"]',
            'point = "O"\nbody = "crank"\nbodies = ["crank", "ground"]',
            "pins[0].body",
        ),
        ('[foot]\npoint = "F"', '[foot]\nlabel = "toe"\npoint = "F"', "foot.label"),
        ('description = "the physical', 'descr = "x"\ndescription = "the physical', "assembly.strandbeest.descr"),
    ],
)
def test_misspelt_fields_are_rejected(old, new, field):
    assert old in JANSEN
    _bad(JANSEN.replace(old, new, 1), field, "not a field")


def test_dividing_by_a_length_is_rejected():
    _bad(JANSEN.replace('radii = ["j", "b"]', 'radii = ["j", "2 / b"]'), "steps[0].radii[1]", "divides by a length")
