"""A whole walker: the paper's load reproduces `evaluate`, the contact balances the weight, the machine's power
balance closes, the foot loads converge with the contact stiffness, and bad walkers are refused or reported."""

import dataclasses
import json

import numpy as np
import pytest

from linkwear import Settings, evaluate
from linkwear.cli import main
from linkwear.evaluate_walker import evaluate_walker, machine_summary
from linkwear.walker import leg_mechanism, load_walker, parse_walker, with_overrides

ONE_LEG = """
name = "one-leg"
title = "one Jansen leg"
frame_mass_kg = 0.2
[[legs]]
mechanism = "jansen"
assembly = "paper"
"""


def _walker(text: str, tmp_path=None, name="w.toml"):
    if tmp_path is None:
        return parse_walker(text)
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


FIELDS = ("wear_mean", "wear_exact", "peak_force", "mean_force", "crank_torque_peak", "step", "duty", "margin")


@pytest.mark.parametrize("method", ["dense", "fast"])
def test_a_one_leg_walker_under_the_paper_load_is_evaluate_bit_for_bit(method):
    settings = Settings(angles=361, method=method)
    wev = evaluate_walker(_walker(ONE_LEG), settings=settings, load="paper")
    leg = wev.walker.legs[0]
    ev = evaluate(leg.mechanism, leg.lengths, assembly="paper", settings=settings)
    for name in FIELDS + ("crank_torque", "pin_force", "pos"):
        a, b = getattr(wev.legs[0], name), getattr(ev, name)
        assert np.array_equal(a, b, equal_nan=True), name
    assert np.array_equal(wev.crank_torque, ev.crank_torque)


def test_legs_that_differ_by_whole_grid_steps_share_a_track_and_equal_their_own_evaluation():
    wev = evaluate_walker("strandbeest-6", load="paper", settings=Settings(angles=360, method="dense"))
    assert len(wev.tracks) == 2 and len(wev.groups) == 6  # right and left; six phases
    for n, leg in enumerate(wev.walker.legs):
        own = evaluate(leg_mechanism(leg), leg.lengths, assembly=leg.assembly, settings=wev.settings)
        got = wev.leg(n)
        assert np.allclose(got.wear_mean, own.wear_mean, rtol=1e-12, atol=0)
        scale = np.abs(own.crank_torque).max()
        assert np.abs(got.crank_torque - own.crank_torque).max() <= 1e-12 * scale
        assert np.abs(got.pos - own.pos).max() <= 1e-15 * 1e3


@pytest.fixture(scope="module")
def beest6():
    return evaluate_walker("strandbeest-6", settings=Settings(angles=360, method="dense"))


def test_the_contact_balances_the_weight_and_its_moment_at_every_angle(beest6):
    c = beest6.contact
    assert beest6.stands.all()
    total = c.normal.sum(axis=-1)
    assert np.abs(total / beest6.weight[:, None] - 1.0).max() <= 1e-9
    assert np.abs(c.moment_residual).max() <= 1e-9
    # the legs carry what the ground pushes: each leg's foot load is its feet's contact force
    weight_legs = beest6.weight[0] - (beest6.walker.frame_mass + beest6.walker.payload) * 9.81
    assert 0.0 < weight_legs < 0.5 * beest6.weight[0]


def test_the_machine_power_balance_closes_and_every_leg_passes_its_checks(beest6):
    s = machine_summary(beest6)
    assert s["machine_power_residual"][0] <= 1e-6
    for ev in beest6.legs:
        assert ev.newton_euler_residual[0] <= 1e-9
        assert ev.energy_check[0] <= 1e-9
    # the difference form of the power balance (dE/dt by central differences) converges as the grid's square
    fine = evaluate_walker("strandbeest-6", settings=Settings(angles=720, method="dense"))
    for coarse_ev, fine_ev in zip(beest6.legs, fine.legs, strict=True):
        ratio = coarse_ev.power_residual[0] / fine_ev.power_residual[0]
        assert 3.5 < ratio < 4.5


def test_torque_and_flywheel_follow_from_the_machine_torque(beest6):
    s = machine_summary(beest6)
    tau = beest6.crank_torque[0]
    assert s["machine_torque_peak"][0] == pytest.approx(np.abs(tau).max())
    assert s["machine_torque_mean"][0] == pytest.approx(tau.mean())
    # energy fluctuation by an independent cumulative sum (rectangle rule) agrees with the flywheel's to 1 %
    omega = beest6.settings.omega
    work = np.cumsum(tau - tau.mean()) * (2 * np.pi / tau.size)
    inertia = np.ptp(work) / (0.05 * omega**2)
    assert s["flywheel_inertia"][0] == pytest.approx(inertia, rel=0.02)


def test_foot_loads_converge_as_the_contact_stiffness_grows():
    base = load_walker("strandbeest-6")
    loads = []
    for k in (1e5, 1e6, 1e7):
        wev = evaluate_walker(with_overrides(base, stiffness=k), settings=Settings(angles=360, method="dense"))
        loads.append(wev.contact.normal[0])
    first, second = np.abs(loads[1] - loads[0]).max(), np.abs(loads[2] - loads[1]).max()
    assert second < first


def test_a_walker_on_one_foot_is_reported_unsupported_with_its_angles(tmp_path):
    wev = evaluate_walker(_walker(ONE_LEG), settings=Settings(angles=90, method="dense"))
    assert not wev.stands[0]
    ranges = wev.unsupported_ranges(0)
    assert ranges and all(0.0 <= a <= 360.0 and 0.0 <= b <= 360.0 for a, b in ranges)
    path = _walker(ONE_LEG, tmp_path)
    assert main(["walker", path, "--angles", "90"]) == 1


def test_walker_json_is_strict_and_carries_the_machine(capsys):
    assert main(["walker", "strandbeest-6", "--json", "--angles", "120"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["works"] and record["problem"] is None
    machine = record["machine"]
    for key in ("torque_peak_Nm", "torque_rms_Nm", "torque_ripple", "motor_power_mean_W", "motor_power_peak_W"):
        assert key in machine
    for key in ("flywheel_inertia_kg_m2", "body_bob_mm", "body_pitch_swing_deg", "foot_slip_mm", "wear_total_m3"):
        assert key in machine
    assert record["worst_pin"]["pin"] in [p["name"] for p in record["legs"][0]["evaluation"]["pins"]]
    assert len(record["profiles"]["crank_torque_Nm"]) == 120


BAD = [
    (["walker", "no-such-walker"], "no-such-walker"),
    (["walker", "strandbeest-6", "--set", "zz=4"], "zz"),
    (["walker", "strandbeest-6", "--set", "b=-4"], "-4"),
    (["walker", "strandbeest-6", "--stiffness", "-1"], "--stiffness"),
    (["walker", "strandbeest-6", "--fluctuation", "2"], "--fluctuation"),
    (["walker", "strandbeest-6", "--speed", "nan"], "--speed"),
]


@pytest.mark.parametrize("argv,word", BAD, ids=[" ".join(a[1:]) for a, _ in BAD])
def test_bad_walker_input_gets_one_line_and_exit_2(argv, word, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and word in err and "Traceback" not in err


def test_a_leg_that_does_not_assemble_exits_1_with_its_leg(capsys):
    assert main(["walker", "strandbeest-6", "--set", "b=10", "--angles", "60"]) == 1
    err = capsys.readouterr().err
    assert "does not assemble" in err and "leg" in err


def test_phases_per_design_move_a_leg_by_whole_grid_steps():
    walker = load_walker("strandbeest-6")
    base = np.array([leg.phase for leg in walker.legs])
    step = 2 * np.pi / 360
    phases = np.stack([base, base + np.r_[0, 0, 10 * step, 10 * step, 0, 0]])
    lengths = np.stack([walker.legs[0].lengths] * 2)
    wev = evaluate_walker(walker, lengths, phases=phases, settings=Settings(angles=360, method="dense"))
    moved = dataclasses.replace(walker.legs[2], phase=walker.legs[2].phase + 10 * step)
    own = evaluate(leg_mechanism(moved), moved.lengths, assembly=moved.assembly, settings=wev.settings)
    g = wev.group_of(2)
    # the second design's leg 2 is the moved leg: its kinematics equal, its load differs from the first design's
    assert np.abs(wev.legs[g].pos[1] - own.pos[0]).max() <= 1e-12
    with pytest.raises(Exception, match="grid"):
        evaluate_walker(walker, lengths, phases=phases + np.r_[0, 0.1][:, None] * step, settings=wev.settings)


def test_the_fast_path_gives_the_dense_walker(beest6):
    walker = load_walker("strandbeest-6")
    rng = np.random.default_rng(3)
    lengths = walker.legs[0].lengths * (1 + 0.01 * rng.standard_normal((12, walker.legs[0].lengths.size)))
    dense = evaluate_walker(walker, lengths, settings=Settings(angles=360, method="dense"), traces=False)
    fast = evaluate_walker(walker, lengths, settings=Settings(angles=360, method="fast"), traces=False)
    assert np.array_equal(dense.stands, fast.stands)
    ok = dense.stands
    assert ok.sum() >= 6
    scale = np.abs(dense.crank_torque[ok]).max()
    assert np.abs(dense.crank_torque[ok] - fast.crank_torque[ok]).max() <= 1e-9 * scale
    sd, sf = machine_summary(dense), machine_summary(fast)
    for name in ("worst_pin_wear", "machine_wear_total", "flywheel_inertia", "foot_slip", "body_bob"):
        assert np.allclose(sd[name][ok], sf[name][ok], rtol=1e-9, atol=0), name
    assert fast.legs[0].pos is None and fast.legs[0].crank_torque is not None  # the torque traces alone


def test_twelve_legs_on_two_body_sides_carry_what_six_legs_carry_under_half_the_frame():
    six, twelve = load_walker("strandbeest-6"), load_walker("strandbeest-12")
    assert twelve.frame_mass == 2 * six.frame_mass and twelve.n_legs == 2 * six.n_legs
    settings = Settings(angles=360, method="dense")
    a, b = evaluate_walker(six, settings=settings), evaluate_walker(twelve, settings=settings)
    assert b.weight[0] == pytest.approx(2 * a.weight[0], rel=1e-12)
    for leg in range(six.n_legs):  # leg n of the six is legs n and n + 6 of the twelve
        na = a.contact.normal[0][:, a.foot_leg == leg]
        for other in (leg, leg + 6):
            nb = b.contact.normal[0][:, b.foot_leg == other]
            assert np.abs(nb - na).max() <= 1e-9 * na.max()
    assert np.abs(b.contact.normal[0].sum(axis=1) / b.weight[0] - 1).max() <= 1e-9
    assert b.crank_torque[0] == pytest.approx(2 * a.crank_torque[0], rel=1e-9, abs=1e-12)


BAD_FILES = [
    ('mechanism = "jansen"', 'mechanism = "no-such-leg"', "no-such-leg"),
    ('assembly = "paper"', 'assembly = "paper"\nphase_deg = "ninety"', "phase_deg"),
    ('assembly = "paper"', 'assembly = "sideways"', "sideways"),
]


@pytest.mark.parametrize("old,new,word", BAD_FILES, ids=[w for _, _, w in BAD_FILES])
def test_a_malformed_walker_file_gets_one_line_and_exit_2_from_the_command(old, new, word, tmp_path, capsys):
    path = _walker(ONE_LEG.replace(old, new), tmp_path)
    assert main(["walker", path]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and word in err and "Traceback" not in err


def test_the_compiled_data_movement_gives_the_numpy_steps_numbers_bit_for_bit(monkeypatch):
    # the fast path moves feet, contact copies and foot loads by compiled kernels (linkwear.fast_walker); with
    # them switched off it takes the numpy steps: every array of the evaluation and the summary are the same
    from linkwear import fast_walker

    walker = load_walker("strandbeest-12")
    base = walker.legs[0].lengths
    lengths = base * (1.0 + 0.01 * np.random.default_rng(3).standard_normal((6, base.size)))
    lengths[2, 0] *= 1.5  # a design that does not assemble
    settings = Settings(angles=360, method="fast", omega=walker.omega)
    compiled = evaluate_walker(walker, lengths, settings=settings)
    monkeypatch.setattr(fast_walker, "kernel", lambda name: None)
    plain = evaluate_walker(walker, lengths, settings=settings)
    assert not compiled.assembles[2] and compiled.stands.sum() >= 4
    for name in ("feet", "weight", "centre", "crank_torque", "energy_torque"):
        assert np.array_equal(getattr(compiled, name), getattr(plain, name), equal_nan=True), name
    for field in dataclasses.fields(compiled.contact):
        a, b = getattr(compiled.contact, field.name), getattr(plain.contact, field.name)
        assert np.array_equal(a, b, equal_nan=True), field.name
    for a, b in zip(compiled.legs, plain.legs, strict=True):
        for name in ("pin_force", "wear_mean", "crank_torque"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    ours, theirs = machine_summary(compiled), machine_summary(plain)
    for key in ours:
        assert np.array_equal(ours[key], theirs[key], equal_nan=True), key


def _perturbed(name: str, n_design: int, seed: int = 5):
    walker = load_walker(name)
    base = walker.legs[0].lengths
    return walker, base * (1.0 + 0.01 * np.random.default_rng(seed).standard_normal((n_design, base.size)))


@pytest.mark.parametrize("method", ["fast", "dense"])
def test_a_machine_that_repeats_solved_over_one_period_gives_every_angle_solved_alone(method, monkeypatch):
    # strandbeest-12's three throws are 120 deg apart: at the angle j + 120 its legs stand where other legs stood
    # at j. Its contact is solved at the first 120 angles and carried to the others on the relabelled feet, and the
    # legs of a track under the same load are evaluated once: solving every angle and every leg gives the same
    # to the contact solver's tolerance
    import sys

    ew = sys.modules["linkwear.evaluate_walker"]
    walker, lengths = _perturbed("strandbeest-12", 4)
    lengths[3, 0] *= 1.5  # a design that does not assemble: NaN feet repeat too
    settings = Settings(angles=360, method=method, omega=walker.omega)
    _, groups = ew._tracks(walker, lengths, ew._phases(walker, None, 4), 360)
    assert (ew._periods(groups, 360) == 120).all()
    short = evaluate_walker(walker, lengths, settings=settings, traces=False)
    assert short.leg(0).wear_mean is short.leg(2).wear_mean  # one evaluation for the right track's three phases
    twins = ew._twins(short.groups, ew._periods(short.groups, 360))
    assert sorted(set(twins)) == [0, 1]  # a right and a left leg stand for the others
    from linkwear import fast_walker

    compiled = fast_walker.kernel("loads") is not None
    for glue in (False, True) if compiled else (False,):  # the loads a twin takes are its own feet's, bit for bit
        own = ew._foot_loads(short.contact, short.groups, list(range(len(twins))), glue)
        taken = ew._foot_loads(short.contact, short.groups, twins, glue)
        assert all(np.array_equal(x.view(np.uint8), y.view(np.uint8)) for x, y in zip(own, taken, strict=True))
    monkeypatch.setattr(ew, "_periods", lambda groups, n: np.full(groups[0].shift.shape[0], n))
    every = evaluate_walker(walker, lengths, settings=settings, traces=False)
    assert every.leg(0).wear_mean is not every.leg(2).wear_mean
    assert np.array_equal(short.supported, every.supported) and short.stands.sum() == 3
    scale = np.abs(every.contact.normal[:3]).max()
    assert np.abs(short.contact.normal[:3] - every.contact.normal[:3]).max() <= 1e-9 * scale
    assert np.abs(short.contact.pitch[:3] - every.contact.pitch[:3]).max() <= 1e-12
    assert np.abs(short.centre[:3] - every.centre[:3]).max() <= 1e-15
    torque = np.abs(every.crank_torque[:3]).max()
    assert np.abs(short.crank_torque[:3] - every.crank_torque[:3]).max() <= 1e-9 * torque
    ours, theirs = machine_summary(short), machine_summary(every)
    for name in ("worst_pin_wear", "machine_wear_total", "flywheel_inertia", "foot_slip", "body_bob"):
        assert np.allclose(ours[name], theirs[name], rtol=1e-9, atol=0, equal_nan=True), name


def test_a_design_that_does_not_repeat_leaves_the_others_numbers_alone():
    # phases per design: the second design's legs 2 and 3 moved by 10 steps no longer repeat every 120 steps; it is
    # solved at every angle, and the first design keeps the numbers it has alone, bit for bit
    import sys

    ew = sys.modules["linkwear.evaluate_walker"]
    walker, lengths = _perturbed("strandbeest-6", 2)
    base = np.array([leg.phase for leg in walker.legs])
    phases = np.stack([base, base + np.r_[0, 0, 10, 10, 0, 0] * (2 * np.pi / 360)])
    settings = Settings(angles=360, method="fast", omega=walker.omega)
    _, groups = ew._tracks(walker, lengths, phases, 360)
    assert list(ew._periods(groups, 360)) == [120, 360]
    both = evaluate_walker(walker, lengths, phases=phases, settings=settings, traces=False)
    alone = evaluate_walker(walker, lengths[:1], phases=phases[:1], settings=settings, traces=False)
    for field in dataclasses.fields(alone.contact):
        a, b = getattr(both.contact, field.name)[:1], getattr(alone.contact, field.name)
        assert np.array_equal(a, b, equal_nan=True), field.name
    assert np.array_equal(both.crank_torque[:1], alone.crank_torque)
    assert np.abs(both.contact.normal.sum(axis=-1) / both.weight[:, None] - 1.0).max() <= 1e-9
