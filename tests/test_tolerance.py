"""Manufacturing-tolerance Monte Carlo: the σ convention, counting of failed builds, feasibility, seeds, CLI."""

import json

import numpy as np
import pytest

from linkwear import Settings, evaluate
from linkwear.cli import main
from linkwear.errors import InvalidInputError
from linkwear.execution import Executor
from linkwear.studies import tolerance as tol

FAST = Settings(angles=45, method="dense")


@pytest.fixture(scope="module")
def optimised(jansen, reference):
    return jansen.lengths(reference["paper_optimised"]["lengths_mm"])


@pytest.fixture(scope="module")
def near_limit(jansen, optimised):
    """Jansen in paper mode sits 2 % from losing assembly (k): σ = 2 % breaks some builds."""
    return tol.tolerance(
        jansen,
        jansen.default_lengths(),
        jansen.default_lengths(),
        sigmas_pct=[0.5, 2.0],
        builds=60,
        seed=11,
        assembly="paper",
        settings=FAST,
        progress=False,
    )


def test_sigma_is_the_standard_deviation_of_the_relative_error():
    errors, seeds = tol.draw_errors(5, np.array([0.005, 0.02]), 4000, 10)
    assert errors.shape == (2, 4000, 10) and len(set(seeds)) == 2
    for level, sigma in enumerate((0.005, 0.02)):
        assert errors[level].std() == pytest.approx(sigma, rel=0.02)  # 40,000 draws: sd of the sd ~0.35 %
        assert abs(errors[level].mean()) < 4 * sigma / np.sqrt(errors[level].size)


def test_builds_carry_the_drawn_errors(jansen, near_limit):
    idx = [jansen.length_names.index(n) for n in near_limit.names]
    relative = near_limit.lengths[..., idx] / jansen.default_lengths()[idx] - 1
    assert np.allclose(relative, near_limit.errors, rtol=0, atol=1e-14)
    assert np.all(
        near_limit.lengths[..., [jansen.length_names.index(n) for n in "alm"]] == jansen.default_lengths()[[0, 11, 12]]
    )


def test_builds_that_do_not_assemble_are_counted_not_dropped(near_limit):
    levels = near_limit.levels()
    assert [lv["builds"] for lv in levels] == [60, 60]
    wide = levels[1]
    assert 0 < wide["n_assemble"] < 60 and wide["assemble_fraction"] == wide["n_assemble"] / 60
    assert np.array_equal(np.isnan(near_limit.wear), ~near_limit.assembles)
    assert np.all(near_limit.feasible <= near_limit.assembles)


def test_feasibility_and_reduction_agree_with_independent_evaluations(jansen, near_limit):
    lengths = near_limit.lengths[1, :8]
    ev = evaluate(jansen, lengths, assembly="paper", settings=FAST)
    base = evaluate(jansen, jansen.default_lengths(), assembly="paper", settings=FAST)
    with np.errstate(invalid="ignore"):
        meets = (ev.step >= 0.85 * base.step[0]) & (ev.clearance >= 0.85 * base.clearance[0])
        meets &= ev.duty >= 0.85 * base.duty[0]
    assert np.array_equal(near_limit.feasible[1, :8], meets & ev.assembles)
    assert np.allclose(near_limit.reduction[1, :8], 1 - ev.wear_total_mean / base.wear_total_mean[0], equal_nan=True)
    assert near_limit.nominal_reduction == 0.0 and near_limit.nominal_feasible


def test_level_summary_is_over_the_feasible_builds(near_limit):
    lv = near_limit.levels()[0]
    red = near_limit.reduction[0][near_limit.feasible[0]]
    assert lv["mean_reduction"] == pytest.approx(red.mean()) and lv["p5_reduction"] == pytest.approx(
        np.percentile(red, 5)
    )
    assert lv["feasible_fraction"] == near_limit.feasible[0].mean()


def test_same_seed_same_builds_serial_or_pooled_different_seed_differs(jansen, optimised):
    kwargs = {"sigmas_pct": [1.0], "builds": 12, "assembly": "paper", "settings": FAST, "progress": False}
    a = tol.tolerance(jansen, optimised, jansen.default_lengths(), seed=3, **kwargs)
    with Executor("process", workers=2, chunk_size=5) as ex:
        b = tol.tolerance(jansen, optimised, jansen.default_lengths(), seed=3, executor=ex, **kwargs)
    c = tol.tolerance(jansen, optimised, jansen.default_lengths(), seed=4, **kwargs)
    assert np.array_equal(a.wear, b.wear, equal_nan=True) and np.array_equal(a.errors, b.errors)
    assert a.levels() == b.levels() and not np.array_equal(a.errors, c.errors)


def test_a_resumed_run_equals_an_uninterrupted_one(jansen, optimised, tmp_path, monkeypatch):
    from linkwear.studies import sensitivity

    monkeypatch.setattr(sensitivity, "BLOCK", 10)
    kwargs = {
        "sigmas_pct": [1.0, 2.0],
        "builds": 15,
        "seed": 2,
        "assembly": "paper",
        "settings": FAST,
        "progress": False,
    }
    full = tol.tolerance(jansen, optimised, jansen.default_lengths(), **kwargs)
    path = tmp_path / "ck.npz"
    calls, stop = [], [3]  # the reference designs, one block of 10 builds, then the interruption
    original = sensitivity.evaluate_batch

    def counted(*args, **kw):
        calls.append(np.atleast_2d(args[1]).shape[0])
        if len(calls) == stop[0]:
            raise KeyboardInterrupt
        return original(*args, **kw)

    monkeypatch.setattr(sensitivity, "evaluate_batch", counted)
    with pytest.raises(KeyboardInterrupt):
        tol.tolerance(jansen, optimised, jansen.default_lengths(), checkpoint=path, **kwargs)
    assert path.is_file()
    calls.clear()
    stop[0] = None
    resumed = tol.tolerance(jansen, optimised, jansen.default_lengths(), checkpoint=path, **kwargs)
    assert calls == [2, 10, 10]  # the first block came from the checkpoint
    assert np.array_equal(full.wear, resumed.wear, equal_nan=True) and full.levels() == resumed.levels()


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"sigmas_pct": [0.0]}, "sigmas_pct"),
        ({"sigmas_pct": [50]}, "sigmas_pct"),
        ({"sigmas_pct": []}, "sigmas_pct"),
        ({"builds": 1}, "builds"),
        ({"builds": 2.5}, "builds"),
        ({"floor": 1.5}, "floor"),
        ({"variables": ["zz"]}, "variables"),
        ({"wear": "max"}, "wear"),
        ({"seed": -2}, "seed"),
    ],
)
def test_tolerance_rejects_bad_options(jansen, optimised, kwargs, word):
    """The library names the parameter (the CLI names its flag: test_the_cli_names_the_flag)."""
    with pytest.raises(InvalidInputError, match=f"'{word}'") as error:
        tol.tolerance(
            jansen,
            optimised,
            jansen.default_lengths(),
            **{"builds": 4, "assembly": "paper", "settings": FAST, "progress": False, **kwargs},
        )
    assert "--" not in str(error.value) and error.value.parameter == word


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["tolerance", "--design", "a=30", "--builds", "1"], "--builds must be an integer >= 2"),
        (["tolerance", "--design", "a=30", "--floor", "2"], "--floor must be a number in [0, 1]"),
        (["tolerance", "--design", "a=30", "--sigmas", "0"], "--sigmas must be a number in (0, 10]"),
        (["tolerance", "--design", "a=30", "--vars", "zz"], "--vars must be link names of the mechanism"),
        (["sensitivity", "sobol", "--n", "100"], "--n must be a power of 2 >= 4"),
        (["sensitivity", "elasticity", "--step", "0.7"], "--step must be a number in (0, 0.5)"),
    ],
)
def test_the_cli_names_the_flag(argv, flag, tmp_path, capsys):
    from linkwear.cli import main

    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("linkwear: error: ") and flag in err and err.count("\n") == 1, err


def test_design_must_assemble(jansen, optimised):
    with pytest.raises(InvalidInputError, match="design does not assemble"):
        tol.tolerance(
            jansen, optimised, jansen.default_lengths(), builds=4, assembly="strandbeest", settings=FAST, progress=False
        )


@pytest.fixture
def dense(monkeypatch):
    """Run the command on the dense reference solver, so the test does not wait for a JIT warm-up."""
    from linkwear.commands import sensitivity as commands

    original = commands.settings_from
    monkeypatch.setattr(commands, "settings_from", lambda args: original(args, method="dense"))


OPT = ["b=40.5", "c=48.3", "d=38.2", "e=39.7", "f=45.6", "g=29.4", "h=49.5", "i=58.5", "j=57.6", "k=56.4"]


def test_cli_tolerance_writes_levels_builds_and_figure(tmp_path, dense):
    out = tmp_path / "tol"
    argv = [
        "tolerance",
        "--assembly",
        "paper",
        "--angles",
        "30",
        "--design",
        *OPT,
        "--builds",
        "6",
        "--sigmas",
        "1",
        "2",
        "--seed",
        "9",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    keys = {"sigma_pct", "builds", "assemble_fraction", "feasible_fraction", "mean_reduction", "p5_reduction"}
    assert [lv["sigma_pct"] for lv in summary["levels"]] == [1.0, 2.0] and keys <= set(summary["levels"][0])
    assert summary["seed"] == 9 and len(summary["level_seeds"]) == 2
    assert len((out / "builds.csv").read_text().splitlines()) == 13 and (out / "tolerance.png").exists()


@pytest.mark.parametrize(
    "extra, word",
    [
        (["--sigmas", "-1"], "--sigmas"),
        (["--builds", "0"], "--builds"),
        (["--floor", "2"], "--floor"),
        ([], "--design"),
    ],
)
def test_cli_tolerance_rejects_bad_values(tmp_path, capsys, dense, extra, word):
    design = ["--design", *OPT] if word != "--design" else []
    assert main(["tolerance", "--assembly", "paper", *design, *extra, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert word in err and "\n" not in err
