"""The Jansen leg in the paper's mode reproduces the specified values; the physical mode differs as specified."""

import numpy as np
import pytest


def rel(a, b):
    return abs(a - b) / abs(b)


def test_per_pin_mean_force_wear_within_half_percent(paper_eval, reference):
    expected = np.array(reference["paper_mode"]["wear_per_pin_1e15_m3"])
    got = paper_eval.wear_mean[0] * 1e15
    assert np.all(np.abs(got - expected) / expected < 0.005), got


def test_total_wear_within_0p3_percent(paper_eval, reference):
    assert rel(paper_eval.wear_total_mean[0] * 1e15, reference["paper_mode"]["wear_total_mean_1e15_m3"]) < 0.003


def test_exact_wear_total(paper_eval, reference):
    assert rel(paper_eval.wear_total_exact[0] * 1e15, reference["paper_mode"]["wear_total_exact_1e15_m3"]) < 0.003
    # the paper: the exact form is 3-4 % above the mean-force form
    ratio = paper_eval.wear_total_exact[0] / paper_eval.wear_total_mean[0]
    assert 1.02 < ratio < 1.05


def test_peak_force_at_G_c_ground(paper_eval, jansen, reference):
    pin = [p.name for p in jansen.pins].index("G (c-ground)")
    assert rel(paper_eval.peak_force[0, pin], reference["paper_mode"]["peak_force_G_c_ground_N"]) < 0.005
    # and it is the largest force of any pin, as the paper says
    assert np.argmax(paper_eval.peak_force[0]) == pin


@pytest.mark.parametrize(
    "key,field,scale",
    [
        ("duty", "duty", 1.0),
        ("step_mm", "step", 1e3),
        ("clearance_mm", "clearance", 1e3),
        ("flatness", "flatness", 1.0),
        ("ripple", "ripple", 1.0),
    ],
)
def test_gait_metrics_within_one_percent(paper_eval, reference, key, field, scale):
    assert rel(getattr(paper_eval, field)[0] * scale, reference["paper_mode"][key]) < 0.01


def test_crank_torque_peak(paper_eval, reference):
    assert rel(paper_eval.crank_torque_peak[0], reference["paper_mode"]["crank_torque_peak_Nm"]) < 0.01


def test_condition_number_about_1e3_in_si(paper_eval):
    # the paper claims cond < 1e3; in SI units it is about 1.1e3 (spec), and no angle is ill-conditioned
    assert 1.0e3 < paper_eval.cond_max[0] < 1.3e3
    assert paper_eval.n_ill[0] == 0


def test_crank_share_and_regimes(paper_eval):
    assert 0.13 < paper_eval.crank_share[0] < 0.15  # paper: 14 %
    slip = paper_eval.slip_dominated[0]
    assert slip[:2].all() and not slip[2:].any()  # only O and J1 (crank-j) turn full circles
    assert np.allclose(paper_eval.rotation[0, :2], 2 * np.pi, rtol=1e-3)


def half_unit(value) -> float:
    """Half a unit in the last printed digit of a value read from the reference file (its rounding)."""
    text = repr(float(value))
    decimals = len(text.split(".")[1]) if "." in text and "e" not in text else 0
    return 0.5 * 10.0**-decimals


LENGTH_ROUNDING = 0.05  # [mm]: the paper prints the optimised lengths to 0.1 mm


def test_paper_optimised_wear_within_what_the_printed_lengths_support(optimised_eval, reference, jansen):
    """The published total wear of the optimised design, to the tolerance its 0.1 mm lengths support.

    Each printed length may be off by up to half its last digit (0.05 mm); the tolerance is the sum over the
    links of the largest change of the wear when that link moves by ±0.05 mm (about 1.0 %, worst case)."""
    from linkwear import evaluate

    opt = reference["paper_optimised"]
    assert optimised_eval.assembles[0]
    names = list(opt["lengths_mm"])
    designs = []
    for name in names:
        for sign in (1, -1):
            mm = dict(opt["lengths_mm"])
            mm[name] += sign * LENGTH_ROUNDING
            designs.append(jansen.lengths(mm))
    moved = evaluate(jansen, np.array(designs), assembly="paper", settings=optimised_eval.settings, traces=False)
    assert moved.assembles.all()
    base = optimised_eval.wear_total_mean[0]
    band = np.abs(moved.wear_total_mean.reshape(len(names), 2) - base).max(axis=1).sum()
    assert 0.005 < band / base < 0.02  # the rounding of the lengths matters at the 1 % level
    printed = opt["wear_total_mean_1e15_m3"] * 1e-15
    assert abs(base - printed) <= band + half_unit(opt["wear_total_mean_1e15_m3"]) * 1e-15
    # the spec re-derives 15.98 from these printed lengths on the same grid, so it holds to its printed digits
    assert abs(base * 1e15 - opt["wear_total_mean_1e15_m3"]) <= half_unit(opt["wear_total_mean_1e15_m3"])


@pytest.mark.parametrize(
    "key,field,scale",
    [
        ("duty", "duty", 1.0),
        ("step_mm", "step", 1e3),
        ("clearance_mm", "clearance", 1e3),
        ("flatness", "flatness", 1.0),
        ("ripple", "ripple", 1.0),
    ],
)
def test_paper_optimised_gait_to_the_printed_digits(optimised_eval, reference, key, field, scale):
    # the reference values are derived from the printed lengths on the same grid: they hold to their last digit
    expected = reference["paper_optimised"][key]
    assert abs(getattr(optimised_eval, field)[0] * scale - expected) <= half_unit(expected) * (1 + 1e-9)


def test_strandbeest_mode_foot_and_gait(beest_eval, reference):
    ref = reference["strandbeest_mode"]
    assert beest_eval.assembles[0]
    assert np.allclose(beest_eval.foot[0, 0] * 1e3, ref["foot_theta0_mm"], atol=1e-3)
    assert abs(beest_eval.duty[0] - ref["duty"]) < 0.01
    assert abs(beest_eval.step[0] * 1e3 - ref["step_mm"]) < 1.0


def test_paper_mode_foot_at_theta0(paper_eval):
    assert np.allclose(paper_eval.foot[0, 0] * 1e3, [11.398, -76.015], atol=1e-3)


def test_paper_optimised_does_not_assemble_as_strandbeest(jansen, reference):
    from linkwear import evaluate

    ev = evaluate(jansen, jansen.lengths(reference["paper_optimised"]["lengths_mm"]), assembly="strandbeest")
    assert not ev.assembles[0]
    assert ev.margin[0] < 0
    failure = ev.failure(0)
    assert failure["step"] == "J5" and failure["angles_deg"]
    assert np.isnan(ev.wear_total_mean[0])
