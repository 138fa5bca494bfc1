"""The Exudyn cross-check: every built-in agrees with a forward simulation, the check can fail, and the CLI contract.

The agreement tests compare linkwear's inverse dynamics with Exudyn's forward-dynamics run of the same linkage
(an independent method: the motion, the accelerations and the multipliers all come from Exudyn's integrator).
"""

import json
import subprocess
import sys
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest

from linkwear import Settings, builtin_names, evaluate, load_mechanism
from linkwear.cli import main
from linkwear.errors import AssemblyError, InvalidInputError
from linkwear.mechanism import parse_mechanism
from linkwear.verify import (
    MIN_SETTLE_STEPS,
    STEPS_PER_SAMPLE,
    MissingDependencyError,
    rigid_model,
    simulate,
    time_grid,
    verify,
)

TOLERANCE = 1e-3  # the requirement: max |diff| / peak for the crank torque and every pin force
FOOT_TOL = 1e-9  # [m]: Exudyn's index-3 positions satisfy the constraints to round-off
OPTIMISED = "b=40.5 c=48.3 d=38.2 e=39.7 f=45.6 g=29.4 h=49.5 i=58.5 j=57.6 k=56.4".split()
CASES = [(name, mode) for name in builtin_names() for mode in load_mechanism(name).assemblies]


def jansen_text() -> str:
    return (resources.files("linkwear.mechanisms") / "jansen.toml").read_text(encoding="utf-8")


def edited(text: str, *edits) -> str:
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    return text


def assert_agrees(result, tolerance=TOLERANCE):
    assert result.torque_max_rel_diff <= tolerance, result.torque_max_rel_diff
    worst = {n: float(v) for n, v in zip(result.pin_names, result.pin_max_rel_diff, strict=True)}
    assert result.pin_force_max_rel_diff <= tolerance, worst
    assert result.foot_max_diff <= FOOT_TOL
    # the magnitude comparison is implied by the vector one (| |a| - |b| | <= |a - b|)
    assert np.all(result.pin_magnitude_max_rel_diff <= result.pin_max_rel_diff + 1e-15)


# ------------------------------------------------------------------------------- agreement, every built-in
@pytest.mark.parametrize("load", [20.0, 0.0], ids=["stance-load", "gravity-and-inertia-only"])
@pytest.mark.parametrize(("name", "mode"), CASES, ids=[f"{n}-{m}" for n, m in CASES])
def test_builtin_agrees_with_exudyn(name, mode, load):
    """Crank torque and every pin force within 1e-3 of their peaks at all 361 angles, default time step.

    Without the stance load the peaks are ~50x smaller and set by gravity and inertia alone, so the masses
    and inertias are checked at the scale of the peak too.
    """
    result = verify(name, assembly=mode, settings=Settings(load=load))
    assert result.theta.size == 361 and result.grid.steps_per_cycle == STEPS_PER_SAMPLE * 361
    assert_agrees(result)


def test_default_mode_wear_forces_and_torque_against_exudyn():
    """Strandbeest mode (the default): linkwear's wear, pin forces and crank torque against Exudyn's.

    Exudyn's forces and torque agree with linkwear's to ~5e-7 of their peaks at every angle at the default time
    step (docs/verify.md), so the tolerance here is 1e-6 of the peak. The wear is rebuilt from Exudyn's forces
    (the same Archard forms and linkwear's relative rotations, which the foot-path check ties to Exudyn's motion);
    a mean can be off by at most the per-angle bound, so the relative tolerance of each pin's wear is 1e-6 times
    its peak over its mean force."""
    from linkwear import wear

    tol = 1e-6
    ev = evaluate("jansen", settings=Settings(method="dense"))
    assert ev.assembly == "strandbeest"  # the default mode
    result = verify("jansen", settings=Settings(method="dense"))
    assert result.foot_max_diff <= FOOT_TOL
    force = np.linalg.norm(result.pin_force_exudyn, axis=-1)  # (n_theta, n_pin)
    peak = ev.peak_force[0]
    assert np.all(np.abs(force.max(axis=0) - peak) <= tol * peak)
    assert np.all(np.abs(force.mean(axis=0) - ev.mean_force[0]) <= tol * peak)
    assert np.all(np.linalg.norm(result.pin_force_exudyn - ev.pin_force[0], axis=-1).max(axis=0) <= tol * peak)
    s = ev.settings
    wear_mean = wear.wear_mean_force(force.mean(axis=0)[None], ev.rotation, s.wear_coefficient, s.pin_radius)[0]
    bound = tol * peak / ev.mean_force[0]
    assert np.all(np.abs(wear_mean / ev.wear_mean[0] - 1) <= bound)
    assert abs(wear_mean.sum() / ev.wear_total_mean[0] - 1) <= bound.max()
    steps = wear.rotation_steps(evaluate_relative_angles(ev))
    wear_exact = wear.wear_exact(force[None], steps, s.wear_coefficient, s.pin_radius)[0]
    assert np.all(np.abs(wear_exact / ev.wear_exact[0] - 1) <= bound)
    tau, peak_tau = result.torque_exudyn, ev.crank_torque_peak[0]
    assert abs(np.abs(tau).max() - peak_tau) <= tol * peak_tau
    assert abs(tau.max() - ev.crank_torque_max[0]) <= tol * peak_tau  # peak driving torque
    assert abs(tau.min() - ev.crank_torque_min[0]) <= tol * peak_tau  # peak braking torque
    assert ev.crank_torque_min[0] < 0 < ev.crank_torque_max[0]
    assert np.abs(tau - ev.crank_torque[0]).max() <= tol * peak_tau


def evaluate_relative_angles(ev):
    """φ_A - φ_B of every pin's two bodies, from the evaluation's point positions, shape (1, n_theta, n_pin)."""
    mech = ev.mechanism
    pos = ev.pos[0]
    phi = {}
    for body in mech.bodies:
        p, q = (mech.point_index(n) for n in body.bars[0])
        d = pos[:, q] - pos[:, p]
        phi[body.name] = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    zero = np.zeros(pos.shape[0])
    rel = [phi.get(pin.bodies[0], zero) - phi.get(pin.bodies[1], zero) for pin in mech.pins]
    return np.stack(rel, axis=-1)[None]


def test_dense_reference_method_agrees_too():
    """The check compares whichever solver Settings.method picks; the dense reference agrees as well."""
    result = verify("jansen", assembly="paper", settings=Settings(angles=120, method="dense"))
    assert result.settings.method == "dense"
    assert_agrees(result)


# --------------------------------------------------------------------- generality over the description
FOURBAR = """
name = "test_fourbar"
title = "crank-rocker four-bar with a coupler-triangle foot (test description)"
[lengths_mm]
a = 40.0
m = 12.0
c = 45.0
r = 35.0
p = 25.0
q = 15.0
s = 10.0
[ground]
A = [20.0, 10.0]
D = ["20 + a", 10.0]
[crank]
center = "A"
tip = "B"
length = "m"
direction = "cw"
phase_deg = 30.0
[[steps]]
point = "C"
from = ["B", "D"]
radii = ["c", "r"]
[[steps]]
point = "P"
kind = "attach"
from = ["B", "C"]
along = "p"
across = "-q"
[[steps]]
point = "E"
kind = "attach"
from = ["D", "C"]
along = "r"
across = "s"
[[bodies]]
name = "crank"
bars = [["B", "A"]]
[[bodies]]
name = "coupler"
bars = [["B", "C"], ["C", "P"], ["P", "B"]]
[[bodies]]
name = "rocker"
bars = [["D", "C"], ["C", "E"]]
[[pins]]
point = "A"
bodies = ["ground", "crank"]
[[pins]]
point = "B"
bodies = ["coupler", "crank"]
[[pins]]
point = "C"
bodies = ["rocker", "coupler"]
[[pins]]
point = "D"
bodies = ["rocker", "ground"]
[foot]
point = "P"
body = "coupler"
[assembly.up]
branches = { C = 1 }
[assembly.down]
branches = { C = -1 }
"""


@pytest.mark.parametrize("mode", ["up", "down"])
def test_fourbar_description_agrees(mode):
    """Crank off the origin, clockwise, with a phase; ground-first pins; bodies of 1, 2 and 3 bars."""
    mech = parse_mechanism(FOURBAR, path="<test fourbar>")
    result = verify(mech, assembly=mode, settings=Settings(angles=90))
    assert_agrees(result)
    assert np.max(np.abs(result.torque)) > 0.0


def test_ground_first_and_reversed_crank_bar():
    """Writing a pin's bodies the other way round flips its force; Exudyn follows the description's order."""
    variant = parse_mechanism(
        edited(
            jansen_text(),
            ('bodies = ["crank", "ground"]', 'bodies = ["ground", "crank"]'),
            ('bodies = ["c", "ground"]', 'bodies = ["ground", "c"]'),
            ('bars = [["O", "J1"]]', 'bars = [["J1", "O"]]'),
        ),
        path="<jansen, ground-first pins>",
    )
    settings = Settings(angles=120)
    result = verify(variant, assembly="paper", settings=settings)
    assert_agrees(result)
    base = evaluate("jansen", assembly="paper", settings=settings).pin_force[0]
    flipped = np.array([-1.0 if set(p.bodies) in ({"crank", "ground"}, {"c", "ground"}) else 1.0 for p in variant.pins])
    np.testing.assert_allclose(result.pin_force, base * flipped[None, :, None], rtol=0, atol=1e-9)


def test_clockwise_crank_with_phase():
    variant = parse_mechanism(
        edited(jansen_text(), ('direction = "ccw"', 'direction = "cw"'), ("phase_deg = 0.0", "phase_deg = 40.0")),
        path="<jansen, clockwise>",
    )
    for mode in variant.assemblies:
        assert_agrees(verify(variant, assembly=mode, settings=Settings(angles=120)))


def test_pairing_changes_pin_forces_not_torque():
    """At the three-body point J1, pairing k with the crank instead of with j redistributes the pin forces
    (both pairings confirmed by Exudyn) but leaves the crank torque unchanged."""
    variant = parse_mechanism(
        edited(
            jansen_text(),
            (
                'name = "J1 (j-k)"\npoint = "J1"\nbodies = ["j", "k"]',
                'name = "J1 (crank-k)"\npoint = "J1"\nbodies = ["crank", "k"]',
            ),
        ),
        path="<jansen, J1 paired crank-k>",
    )
    settings = Settings(angles=120)
    base = verify("jansen", assembly="paper", settings=settings)
    other = verify(variant, assembly="paper", settings=settings)
    assert_agrees(base)
    assert_agrees(other)
    peak = np.max(np.abs(base.torque))
    assert np.max(np.abs(other.torque - base.torque)) <= 1e-9 * peak
    assert np.max(np.abs(other.torque_exudyn - base.torque_exudyn)) <= 1e-5 * peak
    change = np.max(np.linalg.norm(other.pin_force - base.pin_force, axis=-1), axis=0)
    peaks = np.max(np.linalg.norm(base.pin_force, axis=-1), axis=0)
    crank_j = base.pin_names.index("J1 (crank-j)")
    assert change[crank_j] > 0.3 * peaks[crank_j]  # the crank-j pin no longer carries k's load
    pins_away = [n for n, name in enumerate(base.pin_names) if not name.startswith(("J1", "O"))]
    assert np.all(change[pins_away] <= 1e-9 * peaks[pins_away])  # elsewhere nothing changes


# ------------------------------------------------------------------------------------ the check can fail
@pytest.fixture(scope="module")
def paper_case():
    settings = Settings(angles=120, load=0.0)
    ev = evaluate("jansen", assembly="paper", settings=settings)
    mech = ev.mechanism
    model = rigid_model(mech, ev.lengths[0], "paper", settings, ev.stance[0])
    return ev, model, time_grid(model.period, 120)


def _rel(a, b):
    """max |a - b| / max |b| of two torque curves."""
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_check_detects_a_wrong_mass(paper_case):
    ev, model, grid = paper_case
    right = simulate(model, grid)
    assert _rel(right.crank_torque, ev.crank_torque[0]) <= TOLERANCE
    foot = ev.mechanism.body_index("foot")
    heavier = replace(model, mass=model.mass * np.where(np.arange(model.mass.size) == foot, 1.05, 1.0))
    assert _rel(simulate(heavier, grid).crank_torque, ev.crank_torque[0]) > 10 * TOLERANCE


def test_check_detects_a_shifted_load(paper_case):
    _, model, grid = paper_case
    settings = Settings(angles=120)
    ev = evaluate("jansen", assembly="paper", settings=settings)
    loaded = replace(model, load=settings.load * ev.stance[0])
    assert _rel(simulate(loaded, grid).crank_torque, ev.crank_torque[0]) <= TOLERANCE
    shifted = replace(loaded, load=np.roll(loaded.load, 1))
    assert _rel(simulate(shifted, grid).crank_torque, ev.crank_torque[0]) > 0.1


# ---------------------------------------------------------------------------------------- the time grid
def test_time_grid_rounding_and_settling():
    grid = time_grid(1.0, 361)
    assert grid.steps_per_cycle == STEPS_PER_SAMPLE * 361 and grid.settle_samples == 37
    coarse = time_grid(1.0, 361, steps_per_cycle=361)
    assert coarse.settle_samples * coarse.steps_per_sample >= MIN_SETTLE_STEPS
    assert time_grid(1.0, 90, steps_per_cycle=1000).steps_per_cycle == 1080
    fine = time_grid(0.5, 90, step_size=1e-4)
    assert fine.steps_per_cycle == 5040 and fine.step <= 1e-4
    assert time_grid(1.0, 90, settle_cycles=0).settle_samples == 0


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"steps_per_cycle": 0}, "steps_per_cycle"),
        ({"steps_per_cycle": 2.5}, "steps_per_cycle"),
        ({"step_size": -1e-3}, "step_size"),
        ({"step_size": float("nan")}, "step_size"),
        ({"step_size": 1e-3, "steps_per_cycle": 100}, "not both"),
        ({"settle_cycles": -0.1}, "settle_cycles"),
        ({"step_size": 1e-9}, "steps per revolution"),
        ({"lengths": np.ones((2, 13)) * 0.04}, "one design"),
    ],
)
def test_api_rejects_bad_arguments(kwargs, fragment):
    with pytest.raises(InvalidInputError, match=fragment):
        verify("jansen", **kwargs)


def test_api_design_that_does_not_assemble():
    mech = load_mechanism("jansen")
    lengths = mech.lengths(dict(item.split("=") for item in OPTIMISED))
    with pytest.raises(AssemblyError):
        verify(mech, lengths, assembly="strandbeest", settings=Settings(angles=60))


# ------------------------------------------------------------------------------------------- the CLI
def run(capsys, *args):
    code = main(["verify", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_contract(capsys, tmp_path):
    figure = tmp_path / "check.png"
    code, out, _ = run(capsys, "jansen", "--assembly", "paper", "--angles", "90", "--out", str(figure), "--json")
    assert code == 0
    record = json.loads(out)
    for key in ("mechanism", "assembly", "torque_max_rel_diff", "pin_force_max_rel_diff", "pins"):
        assert key in record, key
    assert record["mechanism"] == "jansen" and record["assembly"] == "paper"
    assert [p["name"] for p in record["pins"]] == [p.name for p in load_mechanism("jansen").pins]
    assert all(set(p) >= {"name", "max_rel_diff"} for p in record["pins"])
    assert record["pin_force_max_rel_diff"] == max(p["max_rel_diff"] for p in record["pins"])
    assert record["torque_max_rel_diff"] <= TOLERANCE and record["pin_force_max_rel_diff"] <= TOLERANCE
    assert record["steps_per_cycle"] == STEPS_PER_SAMPLE * 90 and record["passes"] is True
    assert record["exudyn_version"] == "1.13.6"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_step_options_reach_the_grid(capsys, tmp_path):
    out_file = str(tmp_path / "f.png")
    code, out, _ = run(capsys, "--angles", "90", "--steps-per-cycle", "1000", "--out", out_file, "--json")
    assert code == 0 and json.loads(out)["steps_per_cycle"] == 1080
    code, out, _ = run(capsys, "--angles", "90", "--step-size", "1e-3", "--speed", "2", "--out", out_file, "--json")
    record = json.loads(out)
    assert code == 0 and record["steps_per_cycle"] == 540 and record["step_size_s"] <= 1e-3


def test_text_report_and_pdf(capsys, tmp_path):
    figure = tmp_path / "check.pdf"
    code, out, _ = run(capsys, "--angles", "40", "--out", str(figure))
    assert code == 0
    for pin in load_mechanism("jansen").pins:
        assert pin.name in out
    assert "crank torque" in out and "PASS" in out and str(figure) in out
    assert figure.read_bytes()[:5] == b"%PDF-"


def test_exit_1_when_outside_tolerance(capsys, tmp_path):
    fast = ["--angles", "40", "--steps-per-cycle", "200", "--tolerance", "1e-14", "--out", str(tmp_path / "f.png")]
    code, out, _ = run(capsys, *fast)
    assert code == 1 and "FAIL" in out
    code, out, _ = run(capsys, *fast, "--json")
    assert code == 1 and json.loads(out)["passes"] is False


def test_exit_1_when_the_design_does_not_assemble(capsys, tmp_path):
    code, _, err = run(capsys, "--set", *OPTIMISED, "--angles", "60", "--out", str(tmp_path / "f.png"))
    assert code == 1 and "does not assemble" in err
    assert not (tmp_path / "f.png").exists()


def test_missing_exudyn_message(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "exudyn", None)  # makes `import exudyn` raise ImportError
    code, out, err = run(capsys, "--out", str(tmp_path / "f.png"))
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "pip install 'exudyn==1.13.6'" in err and "'.[verify]'" in err
    with pytest.raises(MissingDependencyError, match=r"pip install '\.\[verify\]'"):
        verify("jansen")


def test_exudyn_is_imported_lazily():
    code = (
        "import sys, linkwear, linkwear.verify, linkwear.cli; linkwear.cli.build_parser(); "
        "print('exudyn' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--step-size", "0"], "--step-size"),
        (["--step-size", "-1e-3"], "--step-size"),
        (["--step-size", "nan"], "--step-size"),
        (["--step-size", "abc"], "--step-size"),
        (["--step-size", "1e-9"], "steps per revolution"),
        (["--steps-per-cycle", "0"], "--steps-per-cycle"),
        (["--steps-per-cycle", "2.5"], "--steps-per-cycle"),
        (["--step-size", "1e-3", "--steps-per-cycle", "100"], "not allowed with"),
        (["--tolerance", "0"], "--tolerance"),
        (["--tolerance", "-1"], "--tolerance"),
        (["--tolerance", "inf"], "--tolerance"),
        (["--out", "figure.txt"], "--out"),
        (["--angles", "3"], "angles"),
        (["--speed", "0"], "--speed"),
        (["--load", "-1"], "load"),
        (["--assembly", "sideways"], "sideways"),
        (["--set", "b=-1"], "'b'"),
        (["--set", "zz=3"], "zz"),
        (["no-such-mechanism"], "no-such-mechanism"),
    ],
)
def test_bad_options_rejected(capsys, tmp_path, monkeypatch, args, fragment):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *args)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and fragment in err
    assert not list(tmp_path.iterdir())  # rejected before anything is written


def test_figure_draws_both_sides():
    from linkwear.report.figures_verify import figure_verify

    result = verify("jansen", assembly="paper", settings=Settings(angles=40))
    top, bottom = figure_verify(result).axes
    lines = {line.get_label(): line for line in top.get_lines()}
    np.testing.assert_array_equal(lines["Exudyn"].get_ydata(), result.torque_exudyn)
    np.testing.assert_array_equal(lines["linkwear, multipliers"].get_ydata(), result.torque)
    np.testing.assert_array_equal(lines["linkwear, energy method"].get_ydata(), result.torque_energy)
    assert len(bottom.get_lines()) == 2 * len(result.pin_names)
    assert bottom.get_lines()[0].get_xdata()[-1] == pytest.approx(360.0 * 39 / 40)
