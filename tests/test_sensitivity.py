"""Sensitivity studies: the Sobol wrapper on Ishigami, NaN policies, elasticities, envelope, designs and the CLI."""

import json
import math

import numpy as np
import pytest

from linkwear import Settings, evaluate
from linkwear.cli import main
from linkwear.errors import InvalidInputError
from linkwear.studies import sensitivity as sens
from linkwear.studies.designs import check_variables, default_variables, resolve_lengths

FAST = Settings(angles=45, method="dense")
PAPER_GRID = Settings(angles=361, method="dense")

# ---------------------------------------------------------------------------------------------- Ishigami
ISHIGAMI = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3}
A, B = 7.0, 0.1


def ishigami(x):
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_indices():
    """Analytic S1 and ST (Ishigami & Homma 1990; Sobol' & Levitan 1999)."""
    pi = math.pi
    v1 = 0.5 * (1 + B * pi**4 / 5) ** 2
    v2 = A**2 / 8
    v13 = B**2 * pi**8 * 8 / 225
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def test_ishigami_indices_recovered_within_their_confidence_intervals():
    s1, st = ishigami_indices()
    assert s1 == pytest.approx([0.3139, 0.4424, 0.0], abs=1e-4)  # the published values
    res = sens.sobol_analyze(ishigami, ISHIGAMI, n=4096, seed=1)
    assert np.all(np.abs(res.S1 - s1) <= res.S1_conf)
    assert np.all(np.abs(res.ST - st) <= res.ST_conf)
    assert res.policy["n_failed"] == 0 and res.policy["quantity"] == "output"


def test_sobol_is_repeatable_bit_for_bit_and_depends_on_the_seed():
    a = sens.sobol_analyze(ishigami, ISHIGAMI, n=256, seed=3)
    b = sens.sobol_analyze(ishigami, ISHIGAMI, n=256, seed=3)
    c = sens.sobol_analyze(ishigami, ISHIGAMI, n=256, seed=4)
    for key in ("S1", "S1_conf", "ST", "ST_conf"):
        assert np.array_equal(getattr(a, key), getattr(b, key))
    assert not np.array_equal(a.ST, c.ST)


def test_seed_zero_is_repeatable_too():
    # SALib's analyze treats seed=0 as "no seed"; the wrapper must not pass it one
    a = sens.sobol_analyze(ishigami, ISHIGAMI, n=64, seed=0)
    b = sens.sobol_analyze(ishigami, ISHIGAMI, n=64, seed=0)
    assert np.array_equal(a.S1_conf, b.S1_conf) and a.analyze_seed != 0


def _undefined_where(mask_fn):
    def f(x):
        y = ishigami(x)
        return np.where(mask_fn(x), np.nan, y)

    return f


def test_nan_policy_error_says_how_many_and_where():
    f = _undefined_where(lambda x: x[:, 2] > 2.0)
    with pytest.raises(InvalidInputError) as info:
        sens.sobol_analyze(f, ISHIGAMI, n=64, seed=0)
    x = __import__("SALib.sample.sobol", fromlist=["sample"]).sample(
        ISHIGAMI, 64, calc_second_order=False, seed=sens.spawn_seeds(0, 2)[0]
    )
    expected = int((x[:, 2] > 2.0).sum())
    message = str(info.value)
    assert f"{expected} of {x.shape[0]} samples" in message
    assert "high x3" in message and "\n" not in message


def test_nan_policy_shrink_narrows_the_box_just_enough():
    f = _undefined_where(lambda x: np.abs(x[:, 0]) > 1.0)
    res = sens.sobol_analyze(f, ISHIGAMI, n=64, seed=2, nan_policy="shrink")
    scale = res.policy["scale"]
    assert scale == pytest.approx(sens.SHRINK_FACTOR ** res.policy["shrink_steps"])
    half = (res.bounds[:, 1] - res.bounds[:, 0]) / 2
    assert np.allclose(half, math.pi * scale) and np.allclose(res.bounds.mean(axis=1), 0.0)
    assert half[0] <= 1.0 / 0.9  # every sample inside |x1| <= 1, so the half-width cannot be much larger
    assert half[0] / sens.SHRINK_FACTOR > 1.0  # one step less would leave a sample outside
    assert res.policy["n_failed"] > 0 and np.all(np.isfinite(res.ST))


def test_nan_policy_indicator_analyses_the_definedness_indicator():
    f = _undefined_where(lambda x: x[:, 1] > 0.0)
    res = sens.sobol_analyze(f, ISHIGAMI, n=512, seed=0, nan_policy="indicator")
    assert res.policy["quantity"] == "indicator"
    assert res.S1[1] == pytest.approx(1.0, abs=0.1) and res.ST[1] == pytest.approx(1.0, abs=0.1)
    assert np.all(np.abs(res.ST[[0, 2]]) < 0.05)


def test_nan_policy_indicator_without_failures_analyses_the_output():
    a = sens.sobol_analyze(ishigami, ISHIGAMI, n=64, seed=5, nan_policy="indicator")
    b = sens.sobol_analyze(ishigami, ISHIGAMI, n=64, seed=5)
    assert a.policy["quantity"] == "output" and np.array_equal(a.ST, b.ST)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"n": 100}, "power of 2"),
        ({"n": 2}, "power of 2"),
        ({"nan_policy": "drop"}, "nan_policy"),
        ({"seed": -1}, "seed"),
    ],
)
def test_sobol_rejects_bad_options(kwargs, word):
    with pytest.raises(InvalidInputError, match=word):
        sens.sobol_analyze(ishigami, ISHIGAMI, **{"n": 64, **kwargs})


# ----------------------------------------------------------------------------------------- linkwear Sobol
def test_assembly_check_agrees_with_evaluate(jansen):
    rng = np.random.default_rng(0)
    lengths = jansen.default_lengths() * (1 + 0.05 * rng.standard_normal((40, jansen.n_lengths)))
    quick = sens.assembles_batch(jansen, lengths, assembly="paper", settings=FAST)
    full = evaluate(jansen, lengths, assembly="paper", settings=FAST).assembles
    assert np.array_equal(quick, full) and 0 < quick.sum() < quick.size


def test_linkwear_sobol_policies_about_jansen(jansen):
    base = jansen.default_lengths()
    with pytest.raises(InvalidInputError, match="high k"):
        sens.sobol_study(jansen, base, n=8, assembly="paper", settings=FAST, progress=False)
    res = sens.sobol_study(jansen, base, n=8, assembly="paper", settings=FAST, nan_policy="shrink", progress=False)
    assert 0 < res.policy["box_used"] < 0.02  # k +2 % alone already breaks assembly
    assert res.policy["box_used"] == pytest.approx(0.1 * 0.9 ** res.policy["shrink_steps"])
    half = (res.bounds[:, 1] - res.bounds[:, 0]) / 2 / base[[jansen.length_names.index(n) for n in res.names]]
    assert np.allclose(half, res.policy["box_used"]) and np.all(np.isfinite(res.ST))
    ind = sens.sobol_study(jansen, base, n=8, assembly="paper", settings=FAST, nan_policy="indicator", progress=False)
    assert ind.policy["quantity"] == "indicator" and ind.policy["n_failed"] == res.policy["n_failed"]
    assert ind.names[int(np.argmax(ind.ST))] in ("c", "k")


# -------------------------------------------------------------------------------------------- elasticity
def _ln_w(jansen, lengths, settings):
    return np.log(evaluate(jansen, lengths, assembly="paper", settings=settings).wear_total_mean)


@pytest.mark.parametrize("step", [0.01, 0.02])
def test_elasticity_equals_independent_central_differences(jansen, step):
    base = jansen.default_lengths()
    res = sens.elasticity(
        jansen, base, variables=["c", "h"], step=step, assembly="paper", settings=FAST, progress=False
    )
    for n, name in enumerate(res.names):
        i = jansen.length_names.index(name)
        up, down = base.copy(), base.copy()
        up[i] *= 1 + step
        down[i] *= 1 - step
        expected = (_ln_w(jansen, up, FAST) - _ln_w(jansen, down, FAST)) / (math.log(1 + step) - math.log(1 - step))
        assert res.values[n] == pytest.approx(expected[0], rel=1e-12)


def test_elasticity_ranking_matches_the_papers_account(jansen):
    """Paper: lengthening c and e cuts wear most, h and b increase it, k (+2 %) breaks assembly."""
    res = sens.elasticity(jansen, jansen.default_lengths(), assembly="paper", settings=PAPER_GRID, progress=False)
    ranking = res.ranking()
    assert ranking[:2] == ["c", "e"] and set(ranking[-2:]) == {"h", "b"}
    k = res.names.index("k")
    assert np.isnan(res.values[k]) and res.flags[k] == "assembly fails at +2 %" and "k" not in ranking
    assert res.assembles_minus[k]  # "k ± 2 % breaks assembly" holds only for +2 %


@pytest.mark.parametrize("kwargs", [{"step": 0.0}, {"step": 0.6}, {"variables": ["zz"]}, {"wear": "peak"}])
def test_elasticity_rejects_bad_options(jansen, kwargs):
    with pytest.raises(InvalidInputError):
        sens.elasticity(jansen, jansen.default_lengths(), assembly="paper", settings=FAST, progress=False, **kwargs)


def test_elasticity_needs_a_point_that_assembles(jansen, reference):
    optimised = jansen.lengths(reference["paper_optimised"]["lengths_mm"])
    with pytest.raises(InvalidInputError, match="does not assemble"):
        sens.elasticity(jansen, optimised, assembly="strandbeest", settings=FAST, progress=False)


# ---------------------------------------------------------------------------------------------- envelope
def test_envelope_matches_independent_evaluations_and_band(jansen, reference):
    optimised = jansen.lengths(reference["paper_optimised"]["lengths_mm"])
    base = jansen.default_lengths()
    speeds, loads = 2 * np.pi * np.array([0.5, 4.0]), np.array([5.0, 100.0])
    res = sens.envelope(
        jansen, optimised, base, speeds=speeds, loads=loads, assembly="paper", settings=FAST, progress=False
    )
    s = Settings(angles=FAST.angles, method="dense", omega=speeds[1], load=loads[0])
    w = evaluate(jansen, np.stack([optimised, base]), assembly="paper", settings=s).wear_total_mean
    assert res.reduction[1, 0] == pytest.approx(1 - w[0] / w[1], rel=1e-12)
    assert res.band == (res.reduction.min(), res.reduction.max())


def test_envelope_of_a_design_against_itself_is_zero(jansen):
    base = jansen.default_lengths()
    res = sens.envelope(
        jansen, base, base, speeds=[2.0, 20.0], loads=[0.0, 50.0], assembly="paper", settings=FAST, progress=False
    )
    assert np.array_equal(res.reduction, np.zeros((2, 2)))


def test_envelope_band_at_the_papers_corners(jansen, reference):
    """Paper: 48-56 % over 0.5-4 rev/s x 5-100 N; the issue accepts 45-58 % (measured 47.2-55.5 %, 8 x 8)."""
    optimised = jansen.lengths(reference["paper_optimised"]["lengths_mm"])
    res = sens.envelope(
        jansen,
        optimised,
        jansen.default_lengths(),
        speeds=2 * np.pi * np.array([0.5, 4.0]),
        loads=[5.0, 100.0],
        assembly="paper",
        settings=PAPER_GRID,
        progress=False,
    )
    lo, hi = res.band
    assert 0.45 <= lo <= hi <= 0.58


# ----------------------------------------------------------------------------------------------- designs
def test_designs_resolve_from_summaries_files_and_items(jansen, tmp_path):
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"representative": {"lengths_mm": {"b": 40.5, "c": 48.3}}}))
    table = tmp_path / "design.toml"
    table.write_text("[lengths_mm]\nc = 50.0\n")
    listed = tmp_path / "list.json"
    listed.write_text(json.dumps({"lengths_mm": list(range(1, jansen.n_lengths + 1))}))
    got = resolve_lengths(jansen, [str(summary), str(table), "d=33"])
    assert np.allclose(got, jansen.lengths({"b": 40.5, "c": 50.0, "d": 33.0}))
    assert np.allclose(resolve_lengths(jansen, [str(listed)]), np.arange(1, jansen.n_lengths + 1) * 1e-3)
    assert np.array_equal(resolve_lengths(jansen, None), jansen.default_lengths())


@pytest.mark.parametrize(
    "content, word",
    [
        (None, "neither an existing file"),
        ("{}", "lengths_mm"),
        ("[1, 2]", "JSON object"),
        ("{bad", "cannot be read"),
        ('{"lengths_mm": [1, 2]}', "list of 13"),
    ],
)
def test_designs_reject_bad_files(jansen, tmp_path, content, word):
    path = tmp_path / "d.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(InvalidInputError, match=word):
        resolve_lengths(jansen, [str(path)], option="--baseline")


def test_designs_reject_bad_items_and_variables(jansen):
    with pytest.raises(InvalidInputError, match="--design"):
        resolve_lengths(jansen, ["b=abc"])
    with pytest.raises(InvalidInputError, match="Unknown link"):
        resolve_lengths(jansen, ["zz=3"])
    with pytest.raises(InvalidInputError, match="'variables'"):
        check_variables(jansen, ["b", "b"])
    assert default_variables(jansen) == tuple("bcdefghijk")


# --------------------------------------------------------------------------------------------------- CLI
@pytest.fixture(autouse=False)
def dense(monkeypatch):
    """Run the commands on the dense reference solver, so these tests do not wait for a JIT warm-up."""
    from linkwear.commands import sensitivity as commands

    original = commands.settings_from
    monkeypatch.setattr(commands, "settings_from", lambda args: original(args, method="dense"))


OPT = ["b=40.5", "c=48.3", "d=38.2", "e=39.7", "f=45.6", "g=29.4", "h=49.5", "i=58.5", "j=57.6", "k=56.4"]
SMALL = ["--assembly", "paper", "--angles", "30"]


def test_cli_envelope_writes_band_figure_and_csv(tmp_path, dense):
    out = tmp_path / "env"
    assert (
        main(
            [
                "sensitivity",
                "envelope",
                *SMALL,
                "--design",
                *OPT,
                "--speeds",
                "1",
                "2",
                "--loads",
                "0:20:2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    lo, hi = summary["band"]
    assert lo <= hi and summary["speeds_rev_s"] == [1.0, 2.0] and summary["loads_N"] == [0.0, 20.0]
    assert (out / "envelope.png").stat().st_size > 0 and len((out / "envelope.csv").read_text().splitlines()) == 5


def test_cli_elasticity_flags_k(tmp_path, dense):
    out = tmp_path / "el"
    assert main(["sensitivity", "elasticity", *SMALL, "--vars", "c", "k", "--out", str(out)]) == 0
    entries = json.loads((out / "summary.json").read_text())["elasticities"]
    assert entries[1] == {"name": "k", "value": None, "flag": "assembly fails at +2 %"}
    assert isinstance(entries[0]["value"], float) and entries[0]["flag"] == ""


def test_cli_sobol_records_policy_and_is_repeatable(tmp_path, dense):
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert (
            main(
                [
                    "sensitivity",
                    "sobol",
                    *SMALL,
                    "--n",
                    "4",
                    "--vars",
                    "c",
                    "k",
                    "--nan-policy",
                    "indicator",
                    "--seed",
                    "7",
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
        runs.append(json.loads((out / "summary.json").read_text()))
        assert not (out / "checkpoint.npz").exists() and (out / "sobol.png").exists()
    assert runs[0]["indices"] == runs[1]["indices"] and runs[0]["policy"]["quantity"] == "indicator"
    assert set(runs[0]["indices"][0]) == {"name", "S1", "S1_conf", "ST", "ST_conf"} and runs[0]["seed"] == 7


BAD = [
    (["sensitivity", "sobol", "--nan-policy", "drop"], "--nan-policy"),
    (["sensitivity", "sobol", "--n", "3"], "--n"),
    (["sensitivity", "sobol", "--box", "1.5"], "--box"),
    (["sensitivity", "elasticity", "--step", "0"], "--step"),
    (["sensitivity", "elasticity", "--at", "middle"], "--at"),
    (["sensitivity", "envelope", "--design", *OPT, "--speeds", "-1"], "--speeds"),
    (["sensitivity", "envelope", "--design", *OPT, "--loads", "x"], "--loads"),
    (["sensitivity", "envelope"], "--design"),
    (["sensitivity", "elasticity", "--wear", "peak"], "--wear"),
    (["sensitivity", "elasticity", "--seed", "-1"], "--seed"),
    (["sensitivity", "elasticity", "--vars", "zz"], "--vars"),
    (["sensitivity", "elasticity", "--baseline", "/no/such/file.json"], "--baseline"),
    (["sensitivity", "elasticity", "--workers", "0"], "--workers"),
    (["sensitivity", "elasticity", "--speed", "0"], "--speed"),
    (["sensitivity", "sobol", "--angles", "3"], "angles"),
    (["sensitivity", "bogus"], "invalid choice"),
]


@pytest.mark.parametrize("argv, word", BAD)
def test_cli_rejects_bad_values_with_one_line_and_status_2(tmp_path, dense, capsys, argv, word):
    assert main([*argv, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert word in err and "\n" not in err and "Traceback" not in err


def test_cli_design_that_does_not_assemble_is_bad_input(tmp_path, dense, capsys):
    argv = ["sensitivity", "envelope", "--assembly", "strandbeest", "--design", *OPT, "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "does not assemble" in capsys.readouterr().err
