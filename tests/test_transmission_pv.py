"""The transmission angle and the bearing p·v check: the dense path against the reference functions on its own
traces, the Jansen leg's measured minimum and flag, the four-bar's closed form, the records, the optimiser's
constraint, and the fast path's gap (until its generated kernel computes them)."""

import json
import math

import numpy as np
import pytest
from test_kinematics import BX_MM, BY_MM, OMEGA, fourbar

from linkwear import Settings, dynamics, evaluate, kinematics, wear
from linkwear.cli import main
from linkwear.errors import InvalidInputError
from linkwear.evaluate import _relative_angles
from linkwear.records import evaluation_record
from linkwear.studies import optimize as opt

DENSE = Settings(angles=90, method="dense")
J4_MIN_DEG = 8.647986282597477
"""Jansen's smallest transmission angle, at J4 (the k-c link pair), 361 angles, both modes (measured)."""


@pytest.fixture(scope="module", params=["paper", "strandbeest"])
def jansen_ev(request, jansen):
    return evaluate(jansen, assembly=request.param, settings=DENSE)


def test_the_dense_values_are_the_reference_functions_on_its_traces(jansen, jansen_ev):
    ev = jansen_ev
    mu = kinematics.transmission_angle(jansen, ev.lengths, ev.pos)
    np.testing.assert_allclose(ev.transmission_angle, mu, rtol=1e-12, atol=0)
    np.testing.assert_allclose(ev.transmission_angle_min_steps, mu.min(axis=1), rtol=1e-12, atol=0)
    np.testing.assert_allclose(
        ev.transmission_angle_min, np.arccos(np.max(np.abs(np.cos(mu)), axis=(1, 2))), rtol=1e-12
    )
    kin = kinematics.solve(jansen, ev.lengths, ev.assembly, ev.theta, DENSE.omega)
    motion = dynamics.body_motion(jansen, kin, dynamics.mass_properties(jansen, kin.pos[:, 0], DENSE.line_density))
    rate = _relative_angles(jansen, motion, motion.phi_vel)
    pv = wear.pressure_velocity(ev.pin_force_mag, rate, DENSE.pin_radius, DENSE.pin_length)
    np.testing.assert_allclose(ev.pressure_velocity, pv, rtol=1e-12, atol=0)
    np.testing.assert_allclose(ev.pv_peak, pv.max(axis=1), rtol=1e-12, atol=0)
    assert ev.n_ill[0] == 0
    np.testing.assert_allclose(ev.pv_mean, pv.mean(axis=1), rtol=1e-12, atol=0)
    assert ev.pv_peak_max[0] == ev.pv_peak[0].max()


def test_the_crank_pin_pv_is_force_times_omega_over_twice_the_length(jansen_ev):
    # the crank-ground pin O turns at ω against the ground: p·v = |F| ω / (2 L)
    pin = [p.name for p in jansen_ev.mechanism.pins].index("O (crank-ground)")
    want = jansen_ev.pin_force_mag[0, :, pin] * DENSE.omega / (2 * DENSE.pin_length)
    np.testing.assert_allclose(jansen_ev.pressure_velocity[0, :, pin], want, rtol=1e-12)


@pytest.mark.parametrize("mode", ["paper", "strandbeest"])
def test_jansens_leg_is_flagged_below_30_degrees_at_j4(jansen, mode):
    ev = evaluate(jansen, assembly=mode, settings=Settings(method="dense"))
    assert math.degrees(ev.transmission_angle_min[0]) == pytest.approx(J4_MIN_DEG, rel=1e-9)
    assert not ev.transmission_ok[0]
    record = evaluation_record(ev)
    steps = record["transmission_angle_min_steps_deg"]
    assert min(steps, key=steps.get) == "J4" and steps["J4"] == record["transmission_angle_min_deg"]
    assert record["transmission_ok"] is False
    assert evaluate(
        jansen, assembly=mode, settings=Settings(method="dense", transmission_limit=math.radians(8))
    ).transmission_ok[0]


def test_the_four_bar_minimum_is_the_closed_form():
    # the crank starts pointing at B: the grid holds both collinear angles, where |cos μ| = 7/12 is the largest
    mech = fourbar(phase=math.degrees(math.atan2(BY_MM, BX_MM)))
    ev = evaluate(mech, settings=Settings(angles=360, omega=OMEGA, method="dense"))
    assert ev.transmission_angle_min[0] == pytest.approx(math.acos(7.0 / 12.0), rel=1e-13)
    assert ev.transmission_angle_min_steps.shape == (1, 1)


def test_a_design_that_does_not_assemble_has_nan_and_is_not_ok(jansen):
    ev = evaluate(jansen, jansen.lengths({"b": 80.0}), settings=DENSE)
    assert not ev.assembles[0] and np.isnan(ev.transmission_angle_min[0]) and np.all(np.isnan(ev.pv_peak))
    assert not ev.transmission_ok[0]


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("pin_length", 0.0),
        ("pin_length", -1e-3),
        ("pin_length", math.nan),
        ("transmission_limit", 0.0),
        ("transmission_limit", 2.0),
    ],
)
def test_bad_settings_are_refused_naming_the_parameter(name, value):
    with pytest.raises(InvalidInputError, match=f"'{name}'") as info:
        Settings(**{name: value})
    assert info.value.parameter == name


def test_the_settings_record_them_in_si():
    record = Settings().record()
    assert record["pin_length_m"] == 8e-3 and record["transmission_limit_rad"] == math.radians(30)


def test_evaluate_json_is_strict_and_shows_them(capsys):
    assert main(["evaluate", "jansen", "--assembly", "paper", "--angles", "60", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["transmission_ok"] is False and record["transmission_angle_min_deg"] > 0
    assert all(p["pv_peak_MPa_m_s"] >= p["pv_mean_MPa_m_s"] > 0 for p in record["pins"])
    assert record["pv_peak_max_MPa_m_s"] == max(p["pv_peak_MPa_m_s"] for p in record["pins"])
    assert main(["evaluate", "jansen", "--assembly", "paper", "--angles", "60"]) == 0
    text = capsys.readouterr().out
    assert "min transmission angle" in text and "peak p.v [MPa m/s]" in text


# ------------------------------------------------------------------------------------------- the fast path
def test_the_fast_path_carries_the_fields(jansen):
    ev = evaluate(
        jansen,
        np.repeat(jansen.default_lengths()[None], 3, axis=0),
        assembly="paper",
        settings=Settings(angles=60, method="fast"),
        traces=False,
    )
    assert ev.transmission_angle_min.shape == (3,) and ev.transmission_angle_min_steps.shape == (3, 5)
    assert ev.pv_peak.shape == ev.pv_mean.shape == (3, len(jansen.pins))


def test_the_fast_path_agrees_with_the_dense_one(jansen):
    lengths = jansen.default_lengths()[None]
    fast = evaluate(jansen, lengths, assembly="paper", settings=Settings(angles=60, method="fast"))
    dense = evaluate(jansen, lengths, assembly="paper", settings=Settings(angles=60, method="dense"))
    for name in (
        "transmission_angle_min",
        "transmission_angle_min_steps",
        "pv_peak",
        "pv_mean",
        "transmission_angle",
        "pressure_velocity",
    ):
        np.testing.assert_allclose(getattr(fast, name), getattr(dense, name), rtol=1e-9, atol=0, err_msg=name)


# ------------------------------------------------------------------------------------------- the optimiser
TINY = {"pop": 20, "gens": 6, "seeds": 1, "samples": 100, "settings": Settings(angles=30, method="dense")}


@pytest.fixture(scope="module")
def baseline_min(jansen):
    ev = evaluate(jansen, assembly="paper", settings=TINY["settings"])
    return float(ev.transmission_angle_min[0])


def test_with_a_limit_every_front_design_meets_it(baseline_min):
    limit = baseline_min + math.radians(2.0)
    config = opt.StudyConfig.quick(**TINY, min_transmission=limit)
    result = opt.run_optimization("jansen", assembly="paper", config=config, progress=False)
    assert len(result.front) > 0
    assert np.all(result.front.metrics["transmission_angle_min"] >= limit)
    assert result.summary()["settings"]["min_transmission_rad"] == limit
    assert not np.all(result.random.designs.metrics["transmission_angle_min"] >= limit)  # the limit binds


def test_without_a_limit_or_with_one_that_never_binds_the_front_is_the_default_runs():
    default = opt.run_optimization("jansen", assembly="paper", config=opt.StudyConfig.quick(**TINY), progress=False)
    config = opt.StudyConfig.quick(**TINY, min_transmission=1e-9)
    loose = opt.run_optimization("jansen", assembly="paper", config=config, progress=False)
    assert np.array_equal(default.front.x, loose.front.x) and np.array_equal(default.front.f, loose.front.f)
    assert default.summary()["settings"]["min_transmission_rad"] is None
    assert default.criteria.judge(default.front.metrics)[1].shape[1] == 4


def test_the_constraint_is_nan_safe(jansen):
    baseline = {
        "flatness": 1.0,
        "ripple": 1.0,
        "step": 1.0,
        "clearance": 1.0,
        "duty": 1.0,
        "wear_total": 1.0,
        "wear_peak": 1.0,
        "transmission_angle_min": 0.5,
    }
    c = opt.Criteria(baseline, 0.5, (0.85, 0.85, 0.85), "mean", min_transmission=0.4)
    metrics = {k: np.array([v, v, np.nan]) for k, v in baseline.items()}
    metrics |= {
        "assembles": np.array([True, True, False]),
        "margin": np.array([0.1, 0.1, -0.1]),
        "transmission_angle_min": np.array([0.5, np.nan, np.nan]),
    }
    _, g = c.judge(metrics)
    assert np.all(np.isfinite(g)) and g.shape == (3, 5)
    assert g[0, 4] == pytest.approx(-0.1) and g[1, 4] == g[2, 4] == 0.4


def test_bad_limits_are_refused():
    with pytest.raises(InvalidInputError, match="'min_transmission'"):
        opt.StudyConfig(min_transmission=2.0)
    assert main(["optimize", "--quick", "--min-transmission", "95"]) == 2


def test_the_constraint_runs_on_the_fast_path():
    config = opt.StudyConfig.quick(**{**TINY, "settings": Settings(angles=30)}, min_transmission=math.radians(10))
    result = opt.run_optimization("jansen", assembly="paper", config=config, progress=False)
    assert np.all(result.front.metrics["transmission_angle_min"] >= math.radians(10))


def test_the_papers_tables_show_them(jansen):
    from linkwear.report.tables import table_comparison, table_per_joint

    record = evaluation_record(evaluate(jansen, assembly="paper", settings=Settings(angles=60, method="dense")))
    results = {"paper": {"evaluate": {"jansen": record, "paper_design": record}, "representative": {"record": None}}}
    joints = table_per_joint(results, "paper")
    assert joints.columns[-2:] == ["peak p.v, Jansen [MPa m/s]", "peak p.v, linkwear's optimum [MPa m/s]"]
    assert [r[-2] for r in joints.rows[:-1]] == [p["pv_peak_MPa_m_s"] for p in record["pins"]]
    rows = {r[0]: r for r in table_comparison(results, "paper").rows}
    assert rows["min transmission angle [deg]"][1] == record["transmission_angle_min_deg"]
    assert rows["peak p.v, largest pin [MPa m/s]"][2] is None  # no paper value
