"""The optimisation study: determinism, exact resume, finite values for pymoo, the front's properties, bad options."""

import ast
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from linkwear import Settings, execution
from linkwear.cli import main
from linkwear.errors import InvalidInputError
from linkwear.execution import Executor
from linkwear.studies import io as study_io
from linkwear.studies import optimize as opt

TINY = {"pop": 10, "gens": 3, "seeds": 2, "samples": 30, "settings": Settings(angles=30)}


def tiny(**overrides):
    return opt.StudyConfig.quick(**{**TINY, **overrides})


@pytest.fixture(scope="module")
def tiny_result():
    return opt.run_optimization("jansen", assembly="paper", config=tiny(), progress=False)


@pytest.fixture(scope="module")
def paper_problem(jansen):
    config = tiny()
    space = opt.design_space(jansen, config)
    baseline = opt.baseline_metrics(space, assembly="paper", settings=config.settings, wear="mean")
    criteria = opt.Criteria(baseline, 0.5, config.floors, "mean")
    return opt.LinkageProblem(space, criteria, assembly="paper", settings=config.settings)


def _same_front(a, b):
    assert np.array_equal(a.front.x, b.front.x)
    assert np.array_equal(a.front.f, b.front.f)
    for ra, rb in zip(a.main.runs, b.main.runs, strict=True):
        assert np.array_equal(ra.history, rb.history)
    assert np.array_equal(a.random.designs.f, b.random.designs.f)


# ------------------------------------------------------------------------------------------ determinism
def test_same_seed_gives_the_same_front_bit_for_bit(tiny_result):
    again = opt.run_optimization("jansen", assembly="paper", config=tiny(), progress=False)
    _same_front(tiny_result, again)
    assert again.summary() == tiny_result.summary()


def test_another_seed_gives_other_runs(tiny_result):
    other = opt.run_optimization("jansen", assembly="paper", config=tiny(seed=7), progress=False)
    assert other.seeds["runs"] != tiny_result.seeds["runs"]
    assert not np.array_equal(other.random.designs.x, tiny_result.random.designs.x)


def test_chunking_does_not_change_the_front(tiny_result):
    chunked = opt.run_optimization(
        "jansen", assembly="paper", config=tiny(), progress=False, executor=Executor("serial", chunk_size=3)
    )
    _same_front(tiny_result, chunked)


def test_a_process_pool_gives_the_serial_front():
    config = tiny(seeds=1, gens=2)
    serial = opt.run_optimization("jansen", assembly="paper", config=config, progress=False)
    with Executor("process", workers=2, chunk_size=4) as pool:
        pooled = opt.run_optimization("jansen", assembly="paper", config=config, progress=False, executor=pool)
    _same_front(serial, pooled)


def test_the_callers_global_random_state_is_left_alone():
    np.random.seed(123)
    expected = np.random.RandomState(123).random_sample(3)
    opt.run_optimization("jansen", assembly="paper", config=tiny(seeds=1, gens=2), progress=False)
    assert np.array_equal(np.random.random_sample(3), expected)


def test_mixed_sample_is_reproducible_and_mixed(paper_problem):
    space = paper_problem.space
    x = opt.mixed_sample(space, 101, seed=5)
    assert np.array_equal(x, opt.mixed_sample(space, 101, seed=5))
    assert not np.array_equal(x, opt.mixed_sample(space, 101, seed=6))
    assert x.shape == (101, space.n_var)
    assert np.all((x >= space.lower) & (x <= space.upper))
    rel = np.abs(x / space.x_baseline - 1.0)
    # uniform half spreads over the ±30 % box (std of U(-0.3, 0.3) is 0.173); Gaussian half has σ = 8 %
    assert 0.12 < np.std(x[:50] / space.x_baseline - 1.0) < 0.22
    assert 0.06 < np.std(x[50:] / space.x_baseline - 1.0) < 0.10
    assert rel[50:].mean() < rel[:50].mean()


# ----------------------------------------------------------------------------------------------- resume
def _interrupt_after(monkeypatch, calls):
    real = execution.evaluate_batch
    count = {"n": 0}

    def flaky(*args, **kwargs):
        count["n"] += 1
        if count["n"] > calls:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(execution, "evaluate_batch", flaky)


@pytest.mark.parametrize("calls", [2, 5])
def test_interrupted_then_resumed_equals_uninterrupted(tmp_path, monkeypatch, tiny_result, calls):
    # call 1 is the baseline, then one call per generation: 2 stops inside seed 1, 5 inside seed 2
    ckpt = tmp_path / "checkpoints"
    with monkeypatch.context() as m:
        _interrupt_after(m, calls)
        with pytest.raises(KeyboardInterrupt):
            opt.run_optimization("jansen", assembly="paper", config=tiny(), checkpoint_dir=ckpt, progress=False)
    state, _ = study_io.load_arrays(ckpt / "floor-0.85-seed-0.npz")
    assert state["done"] == (calls > 3)
    resumed = opt.run_optimization(
        "jansen", assembly="paper", config=tiny(), checkpoint_dir=ckpt, resume=True, progress=False
    )
    _same_front(tiny_result, resumed)
    assert resumed.summary() == tiny_result.summary()


def test_resume_after_a_kill_in_the_random_search_or_before_the_final_save(tmp_path, monkeypatch, tiny_result):
    # 1 baseline call + 2 seeds x 3 generations = 7 calls: the 8th is the random search
    ckpt = tmp_path / "random"
    with monkeypatch.context() as m:
        _interrupt_after(m, 7)
        with pytest.raises(KeyboardInterrupt):
            opt.run_optimization("jansen", assembly="paper", config=tiny(), checkpoint_dir=ckpt, progress=False)
    assert study_io.load_arrays(ckpt / "floor-0.85-seed-1.npz")[0]["done"] and not (ckpt / "random.npz").exists()
    with Executor("process", workers=2, chunk_size=4) as pool:  # another executor on resume: the same numbers
        resumed = opt.run_optimization(
            "jansen", assembly="paper", config=tiny(), checkpoint_dir=ckpt, resume=True, executor=pool, progress=False
        )
    _same_front(tiny_result, resumed)
    assert resumed.summary()["front"] == tiny_result.summary()["front"]
    # killed after the last generation was saved but before the run was marked finished
    ckpt, real = tmp_path / "final", opt.checkpoint.save_seed

    def save(path, key, tape, state, done):
        if done:
            raise KeyboardInterrupt
        real(path, key, tape, state, done)

    with monkeypatch.context() as m:
        m.setattr(opt.checkpoint, "save_seed", save)
        with pytest.raises(KeyboardInterrupt):
            opt.run_optimization("jansen", assembly="paper", config=tiny(), checkpoint_dir=ckpt, progress=False)
    meta, _ = study_io.load_arrays(ckpt / "floor-0.85-seed-0.npz")
    assert not meta["done"] and meta["generations"] == 3 and meta["calls"] == 3
    calls = []
    monkeypatch.setattr(execution, "evaluate_batch", lambda m, x, **k: calls.append(len(x)) or real_batch(m, x, **k))
    resumed = opt.run_optimization(
        "jansen", assembly="paper", config=tiny(), checkpoint_dir=ckpt, resume=True, progress=False
    )
    _same_front(tiny_result, resumed)
    assert resumed.summary() == tiny_result.summary()
    assert calls.count(tiny().pop) == 3  # seed 2's three generations; seed 1's are replayed from its checkpoint
    assert study_io.load_arrays(ckpt / "floor-0.85-seed-0.npz")[0]["done"]


real_batch = execution.evaluate_batch


def test_resume_refuses_checkpoints_of_other_settings(tmp_path):
    ckpt = tmp_path / "checkpoints"
    opt.run_optimization("jansen", assembly="paper", config=tiny(seeds=1, gens=2), checkpoint_dir=ckpt, progress=False)
    with pytest.raises(InvalidInputError, match="other settings"):
        opt.run_optimization(
            "jansen",
            assembly="paper",
            config=tiny(seeds=1, gens=2, weight=0.3),
            checkpoint_dir=ckpt,
            resume=True,
            progress=False,
        )


KILLER = """
import os, signal, sys
from linkwear import execution
from linkwear.cli import main
real, calls = execution.evaluate_batch, [0]
def killing(*args, **kwargs):
    calls[0] += 1
    if calls[0] > int(os.environ["KILL_AFTER"]):
        os.kill(os.getpid(), signal.SIGKILL)
    return real(*args, **kwargs)
execution.evaluate_batch = killing
sys.exit(main(sys.argv[1:]))
"""


def test_a_killed_cli_run_resumes_to_the_uninterrupted_outputs(tmp_path):
    args = [
        "optimize",
        "--assembly",
        "paper",
        "--quick",
        "--pop",
        "10",
        "--gens",
        "4",
        "--samples",
        "20",
        "--angles",
        "30",
    ]
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main(args + ["--out", str(whole)]) == 0
    # evaluate_batch calls: 1 baseline, then one per generation; after 7 the process is killed in seed 2's gen 3
    env = {**os.environ, "LINKWEAR_PROGRESS": "0", "KILL_AFTER": "7"}
    proc = subprocess.run(
        [sys.executable, "-c", KILLER, *args, "--out", str(killed)], env=env, timeout=120, capture_output=True
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    state, _ = study_io.load_arrays(killed / "checkpoints" / "floor-0.85-seed-1.npz")
    assert not state["done"] and state["generations"] == 2
    assert not (killed / "summary.json").exists()
    assert main(args + ["--out", str(killed), "--resume"]) == 0
    for name in ("front.csv", "history.csv", "random.csv", "family.csv", "summary.json"):
        assert (killed / name).read_bytes() == (whole / name).read_bytes(), name


# ------------------------------------------------------------------------------- what pymoo gets to see
def test_non_assembling_designs_reach_pymoo_finite_and_infeasible(paper_problem):
    space = paper_problem.space
    corners = np.array([space.lower, space.upper, np.where(np.arange(space.n_var) % 2, space.lower, space.upper)])
    x = np.vstack([space.x_baseline, corners])
    out = paper_problem.evaluate(x, return_as_dictionary=True)
    f, g = out["F"], out["G"]
    metrics = paper_problem.metrics(x)
    assert not metrics["assembles"][1:].all(), "the test needs a design that does not assemble"
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(g))
    bad = ~metrics["assembles"]
    assert np.all(g[bad, 3] > 0) and np.all(f[bad] == opt.PENALTY)
    assert np.allclose(g[bad, 3], np.maximum(-metrics["margin"][bad], opt.MIN_VIOLATION))
    assert np.array_equal(f[0], [1.0, 1.0]) and np.all(g[0] <= 0)


def test_undefined_metrics_are_infeasible_not_nan(paper_problem):
    m = paper_problem.metrics(paper_problem.space.x_baseline[None, :])
    m = {k: np.repeat(v, 3, axis=0) for k, v in m.items()}
    m["ripple"] = np.array([np.nan, np.inf, m["ripple"][2]])
    m["margin"] = np.array([np.nan, 0.01, 0.01])
    f, g = paper_problem.criteria.judge(m)
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(g))
    assert np.all(g[:2].max(axis=1) > 0) and np.all(g[2] <= 0)


def test_gait_constraints_follow_the_floor(paper_problem):
    m = paper_problem.metrics(paper_problem.space.x_baseline[None, :])
    m = {k: np.repeat(v, 2, axis=0) for k, v in m.items()}
    m["clearance"] = m["clearance"] * np.array([0.86, 0.84])
    _, g = paper_problem.criteria.judge(m)
    assert g[0, 1] < 0 < g[1, 1]
    assert np.allclose(g[:, 1], 0.85 - np.array([0.86, 0.84]))


# ---------------------------------------------------------------------------------- the front's properties
def test_front_is_feasible_nondominated_and_dominance_is_consistent(tiny_result):
    front = tiny_result.front
    assert len(front) >= 1
    _, g = tiny_result.criteria.judge(front.metrics)
    assert np.all(g <= 0)
    assert opt.nondominated(front.f).all()
    every = bool(np.all((front.f <= 1).all(axis=1) & (front.f < 1).any(axis=1)))
    assert tiny_result.summary()["baseline_dominated"] == every
    for run in tiny_result.main.runs:
        assert np.all(np.diff(run.history[:, 1]) > 0)
        assert np.all(np.isfinite(run.history))


def _synthetic_front(f):
    f = np.asarray(f, dtype=float)
    return opt.Front(
        x=np.zeros((len(f), 1)), lengths=np.zeros((len(f), 1)), f=f, metrics={}, seed_index=np.zeros(len(f), int)
    )


def test_representative_is_the_least_wear_design_no_worse_in_gait():
    front = _synthetic_front([[0.5, 0.9], [0.9, 0.6], [1.0, 0.55], [1.2, 0.4]])
    assert opt.representative_index(front) == 2
    assert opt.representative_index(_synthetic_front([[1.01, 0.5]])) is None


def test_representative_record_is_consistent(tiny_result):
    rep = tiny_result.representative
    f = tiny_result.front.f
    ok = f[:, 0] <= 1.0
    assert (rep is None) == (not ok.any())
    if rep is not None:
        assert rep["f1"] <= 1.0 and rep["f2"] == f[ok, 1].min()
        assert rep["wear_reduction"] == pytest.approx(1 - rep["f2"], rel=1e-12)
        assert 0 <= rep["max_link_change"] <= 0.30 + 1e-12


def test_random_search_counts_match_its_constraints(tiny_result):
    rec = tiny_result.summary()["random"]
    rnd = tiny_result.random
    assert rec["samples"] == 30
    assert rec["feasible"] == int(np.all(rnd.g <= 0, axis=1).sum()) <= rec["assembling"]
    assert np.all(rnd.designs.x >= tiny_result.space.lower) and np.all(rnd.designs.x <= tiny_result.space.upper)


def test_hypervolume_matches_rectangles():
    assert opt.hypervolume(np.array([[0.56, 0.44]])) == pytest.approx(0.54 * 0.66)
    two = np.array([[0.5, 0.8], [0.8, 0.5]])
    assert opt.hypervolume(two) == pytest.approx(0.6 * 0.3 + 0.3 * 0.6 - 0.3 * 0.3)  # union of two overlapping boxes
    assert opt.hypervolume(np.array([[1.2, 0.5]])) == 0.0


def test_nondominated_on_a_known_set():
    f = np.array([[1, 3], [2, 2], [3, 1], [2, 3], [3, 3], [1, 3]], dtype=float)
    assert opt.nondominated(f).tolist() == [True, True, True, False, False, True]


def test_weight_check_sees_a_design_that_trades_flatness_for_ripple(paper_problem):
    crit = paper_problem.criteria
    m = paper_problem.metrics(paper_problem.space.x_baseline[None, :])
    m = {k: np.repeat(v, 1, axis=0) for k, v in m.items()}
    m["flatness"], m["ripple"], m["wear_total"] = m["flatness"] * 1.3, m["ripple"] * 0.5, m["wear_total"] * 0.6
    front = opt.Front(
        x=np.zeros((1, 10)), lengths=np.zeros((1, 13)), f=np.array([[0.9, 0.6]]), metrics=m, seed_index=np.zeros(1, int)
    )
    checks = {c["weight"]: c["baseline_dominated"] for c in opt.weight_check(crit, front, (0.3, 0.5, 0.7))}
    # f1(w) = 1.3 w + 0.5 (1 - w): below 1 only for w < 0.625
    assert checks == {0.3: True, 0.5: True, 0.7: False}
    assert not opt.weight_independent(front, crit.baseline)


def test_baseline_is_exactly_one_one(paper_problem):
    f, g = paper_problem.criteria.judge(paper_problem.metrics(paper_problem.space.x_baseline[None, :]))
    assert f.tolist() == [[1.0, 1.0]]
    assert np.all(g <= 0)


def test_default_variables_are_the_papers(jansen):
    assert opt.default_fixed(jansen) == ("a", "l", "m")
    assert opt.design_space(jansen, opt.StudyConfig()).variables == tuple("bcdefghijk")


def test_strandbeest_mode_runs(tmp_path):
    res = opt.run_optimization("jansen", assembly="strandbeest", config=tiny(seeds=1), progress=False)
    paths = opt.write_outputs(res, tmp_path)
    summary = json.loads(paths["summary.json"].read_text())
    assert summary["assembly"] == "strandbeest"
    assert summary["front"]["n_designs"] == len(res.front)


# ------------------------------------------------------------------------------------------ the CLI
REQUIRED = {
    "seeds",
    "settings",
    "versions",
    "baseline_dominated",
    "representative",
    "random",
    "hypervolume_final",
    "floors",
}


def test_cli_writes_every_output(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(
        [
            "optimize",
            "--assembly",
            "paper",
            "--quick",
            "--pop",
            "16",
            "--gens",
            "4",
            "--samples",
            "30",
            "--angles",
            "30",
            "--clearance-floors",
            "0.85,0.9",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    assert "merged front" in capsys.readouterr().out
    for name in (
        "front.csv",
        "history.csv",
        "random.csv",
        "family.csv",
        "summary.json",
        "pareto.png",
        "convergence.png",
        "pareto.pdf",
        "convergence.pdf",
    ):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert REQUIRED <= set(s)
    assert set(s["representative"]) >= {"lengths_mm", "f1", "f2", "wear_reduction", "max_link_change"}
    assert set(s["random"]) >= {"samples", "feasible", "hypervolume", "dominates_representative"}
    assert [f["floor"] for f in s["floors"]] == [0.85, 0.9]
    assert len(s["hypervolume_final"]) == 2 and s["settings"]["pop"] == 16 and s["settings"]["angles"] == 30
    assert set(s["versions"]) >= {"linkwear", "numpy", "pymoo"}
    assert (out / "history.csv").read_text().splitlines()[0] == "seed,generation,n_eval,hypervolume"
    assert len((out / "random.csv").read_text().splitlines()) == 31


BAD = [
    (["--pop", "3"], "--pop must be an integer >= 4; got 3"),
    (["--gens", "0"], "--gens must be an integer >= 1"),
    (["--seeds", "0"], "--seeds must be"),
    (["--samples", "0"], "--samples must be"),
    (["--seed", "-1"], "--seed must be"),
    (["--floor", "-0.1"], "--floor must be a number in [0, 2]"),
    (["--floor", "nan"], "--floor must be"),
    (["--weight", "1.5"], "--weight must be"),
    (["--box", "1.2"], "--box must be a number in (0, 1) [-]; got 1.2"),
    (["--clearance-floors", "0.9,x"], "'--clearance-floors'"),
    (["--clearance-floors", "3"], "--clearance-floors must be"),
    (["--variables", "b,z"], "--variables must be link names of 'jansen'"),
    (["--fixed", "q"], "--fixed must be"),
    (["--variables", "b", "--fixed", "a"], "--fixed must be"),
    (["--fixed", "a,b,c,d,e,f,g,h,i,j,k,l,m"], "--fixed must be"),
    (["--wear", "median"], "invalid choice"),
    (["--assembly", "upside-down"], "Unknown assembly mode"),
    (["--angles", "4"], "'--angles'"),
    (["--speed", "0"], "'--speed'"),
    (["--workers", "0"], "'--workers'"),
    (["--chunk-size", "0"], "chunk_size"),
    (["--pop", "ten"], "invalid int value"),
    (["nosuchmechanism"], "nosuchmechanism"),
    (["--set", "b=-3"], "length of link 'b'"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_options_are_rejected_with_one_line(tmp_path, capsys, args, message):
    assert main(["optimize", "--quick", "--out", str(tmp_path / "x"), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "x" / "summary.json").exists()


def test_a_baseline_that_does_not_assemble_is_rejected(tmp_path, capsys):
    assert main(["optimize", "--assembly", "paper", "--quick", "--set", "k=70", "--out", str(tmp_path)]) == 2
    assert "does not assemble" in capsys.readouterr().err


def test_config_rejects_bad_python_values():
    with pytest.raises(InvalidInputError, match="'wear'") as error:
        opt.StudyConfig(wear="median")
    assert error.value.parameter == "wear" and "--" not in str(error.value)  # the library names no CLI flag
    with pytest.raises(InvalidInputError, match="'weights'"):
        opt.StudyConfig(weights=(0.3, 2.0))
    with pytest.raises(InvalidInputError, match="'reference_point'"):
        opt.StudyConfig(reference_point=(1.1,))
    with pytest.raises(InvalidInputError, match="'sigma'"):
        opt.StudyConfig(sigma=0.0)
    with pytest.raises(InvalidInputError, match="'pop'"):
        opt.StudyConfig(pop=True)
    with pytest.raises(InvalidInputError, match=r"The 'box' setting must be a number in \(0, 1\)") as error:
        opt.StudyConfig(box=1.0)  # the one check of a box half-width: the design space's
    assert error.value.parameter == "box"
    with pytest.raises(InvalidInputError, match="'settings'"):
        opt.StudyConfig(settings={"angles": 60})


def test_nearest_dominating_design_is_the_smallest_change_that_dominates(paper_problem):
    space = paper_problem.space
    scale = np.array([[1.25], [1.05], [1.10], [1.01]])
    lengths = space.baseline * np.ones((4, 1))
    lengths[:, space.index] *= scale
    f = np.array([[0.5, 0.5], [0.9, 0.8], [0.7, 0.9], [1.2, 0.4]])
    front = opt.Front(
        x=lengths[:, space.index],
        lengths=lengths,
        f=f,
        metrics={"wear_total": paper_problem.criteria.baseline["wear_total"] * f[:, 1]},
        seed_index=np.zeros(4, int),
    )
    near = opt.nearest_dominating_record(space, front, paper_problem.criteria.baseline)
    # design 4 changes least but does not dominate (f1 > 1); design 2 (5 %) is the nearest that does
    assert near["design"] == "D2"
    assert near["max_link_change"] == pytest.approx(0.05) and near["wear_reduction"] == pytest.approx(0.2)


# ------------------------------------------------------------------------------- the algorithm as configuration
PAPER_ALGORITHM = (
    "pymoo NSGA2, SBX(eta=15, prob=0.9), PM(eta=20), eliminate_duplicates=True; the initial population counts as "
    "generation 1"
)
"""``settings.algorithm`` of summary.json as the study wrote it before the algorithm was configuration."""


def test_the_default_algorithm_is_described_as_before(tiny_result):
    assert tiny_result.summary()["settings"]["algorithm"] == PAPER_ALGORITHM
    assert {run.algorithm for run in tiny_result.main.runs} == {PAPER_ALGORITHM}


def test_the_algorithm_record_is_read_from_the_pymoo_objects():
    from pymoo.core.variable import Real

    spec = opt.AlgorithmSpec()
    algorithm = opt.build_algorithm(spec, np.zeros((4, 2)))
    assert opt.describe_algorithm(algorithm, spec) == PAPER_ALGORITHM
    algorithm.mating.crossover.eta = Real(7.5)  # what the object holds is what is recorded
    assert "SBX(eta=7.5, prob=0.9)" in opt.describe_algorithm(algorithm, spec)


def test_a_configured_crossover_is_what_runs_and_what_summary_json_records():
    spec = opt.AlgorithmSpec(crossover=opt.OperatorSpec("SBX", {"eta": 10, "prob": 0.8}))
    res = opt.run_optimization("jansen", assembly="paper", config=tiny(seeds=1, algorithm=spec), progress=False)
    recorded = res.summary()["settings"]["algorithm"]
    assert recorded == PAPER_ALGORITHM.replace("SBX(eta=15, prob=0.9)", "SBX(eta=10, prob=0.8)")
    assert [run.algorithm for run in res.main.runs] == [recorded]


def test_resume_refuses_checkpoints_of_another_algorithm(tmp_path):
    where = {"assembly": "paper", "checkpoint_dir": tmp_path / "checkpoints", "progress": False}
    opt.run_optimization("jansen", config=tiny(seeds=1, gens=2), **where)
    other = opt.AlgorithmSpec(mutation=opt.OperatorSpec("PM", {"eta": 5}))
    with pytest.raises(InvalidInputError, match=r"other settings: .*algorithm"):
        opt.run_optimization("jansen", config=tiny(seeds=1, gens=2, algorithm=other), resume=True, **where)


@pytest.mark.parametrize(
    "spec, parameter",
    [
        (lambda: opt.AlgorithmSpec(crossover=opt.OperatorSpec("SBX", {"etaa": 3})), "crossover"),
        (lambda: opt.AlgorithmSpec(mutation=opt.OperatorSpec("BitflipMutation")), "mutation"),
        (lambda: opt.AlgorithmSpec(name="MOEAD"), "algorithm"),
        (lambda: opt.AlgorithmSpec(eliminate_duplicates="yes"), "eliminate_duplicates"),
        (lambda: opt.OperatorSpec("SBX", {"eta": float("nan")}), "params"),
        (lambda: opt.StudyConfig(algorithm="NSGA2"), "algorithm"),
    ],
)
def test_a_bad_algorithm_spec_is_refused_when_it_is_made(spec, parameter):
    with pytest.raises(InvalidInputError) as error:
        spec()
    assert error.value.parameter == parameter and str(error.value).count("\n") == 0


# ------------------------------------------------------------------------------------------- the package
PACKAGE = Path(opt.__file__).parent


def test_the_package_has_small_modules_and_short_functions():
    long = []
    for path in sorted(PACKAGE.glob("*.py")):
        text = path.read_text()
        if text.count("\n") > 400:
            long.append(f"{path.name}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                if node.end_lineno - first + 1 > 60:
                    long.append(f"{path.name}: {node.name} has {node.end_lineno - first + 1} lines")
    assert not long


def test_the_study_imports_nothing_from_the_report_layer():
    imports = []
    for path in sorted(PACKAGE.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                module = "." * node.level + (node.module or "")
                imports += [f"{path.name}: {module}"] if "report" in module else []
            elif isinstance(node, ast.Import):
                imports += [f"{path.name}: {a.name}" for a in node.names if "report" in a.name]
    assert not imports


def test_write_outputs_writes_data_files_and_the_report_layer_draws(tmp_path, tiny_result):
    from linkwear.report.figures_optimize import write_figures

    assert set(opt.write_outputs(tiny_result, tmp_path)) == set(opt.DATA_FILES)
    assert not list(tmp_path.glob("*.png"))
    figures = {f"{stem}.{ext}" for stem in ("pareto", "convergence") for ext in ("png", "pdf")}
    assert set(write_figures(tiny_result, tmp_path)) == figures
