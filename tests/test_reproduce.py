"""linkwear reproduce: every output of a --quick run exists and parses, claims are judged, a killed run resumes."""

import contextlib
import csv
import html
import io
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import pytest
from PIL import Image

from linkwear import verify
from linkwear.cli import main
from linkwear.execution import Executor
from linkwear.report import drawing
from linkwear.report import paper as recipe_paper
from linkwear.report.figures_paper import figure_torque_check
from linkwear.report.html import render_report
from linkwear.report.latex import Table, to_csv, to_latex
from linkwear.studies import io as study_io
from linkwear.studies import paper, paper_findings, stages
from linkwear.studies import paper_claims as pc

CLAIM_KEYS = ("claim", "paper", "linkwear", "difference", "verdict")

PAPER_FIGURES = (
    "fig:schematic",
    "fig:kin",
    "fig:dyn",
    "fig:pareto",
    "fig:cmp",
    "fig:sens",
    "fig:sobol",
    "fig:tol",
    "fig:verify",
    "fig:conv",
)
"""Every \\label{fig:...} of the paper's LaTeX source."""
PAPER_TABLES = ("tab:holy", "tab:param", "tab:nsga", "tab:cmp", "tab:lengths", "tab:family", "tab:perjoint")
"""Every \\label{tab:...} of the paper's LaTeX source."""

PAPER_NUMBERS = (
    0.56,
    0.59,
    0.28,
    0.58,
    0.19,
    0.15,
    0.29,
    0.48,
    0.14,
    0.03,
    0.04,
    2.3,
    0.0281,
    0.0204,
    0.0956,
    0.0406,
    43.3,
    51.6,
    25.7,
    21.9,
    0.202,
    0.186,
    0.08,
    0.57,
    0.44,
    0.46,
    0.54,
    0.49,
    0.357,
    0.279,
    0.275,
    0.038,
    0.18,
    2500,
    243,
    1e-4,
    0.85,
    0.76,
    0.39,
    0.43,
    0.24,
    0.32,
    47.6,
    17.0,
    48.0,
    0.24,
    1e3,
    7,
    35.48,
    15.64,
    -0.85,
    -0.20,
    -0.82,
)
"""The numbers the paper's abstract and results state (its \\newcommand macros and Sections 3-6), as fractions."""


def quick_run(tmp_path_factory) -> Path:
    """One ``linkwear reproduce --quick`` per test session, shared by the checks (and the browser test).

    Its stderr (with the progress lines on) is kept beside it, in ``reproduce-quick.stderr``.
    """
    out = tmp_path_factory.getbasetemp() / "reproduce-quick"
    if not (out / "stages" / "report" / "done.json").is_file():
        err, progress = io.StringIO(), os.environ.pop("LINKWEAR_PROGRESS", None)
        try:
            with contextlib.redirect_stderr(err):
                assert main(["reproduce", "--quick", "--out", str(out)]) == 0
        finally:
            if progress is not None:
                os.environ["LINKWEAR_PROGRESS"] = progress
            (out.parent / "reproduce-quick.stderr").write_text(err.getvalue(), encoding="utf-8")
    return out


@pytest.fixture(scope="session")
def quick(tmp_path_factory):
    return quick_run(tmp_path_factory)


@pytest.fixture(scope="session")
def summary(quick):
    return json.loads((quick / "summary.json").read_text(encoding="utf-8"))


# ------------------------------------------------------------------------------------------- the files
def _check_png(path):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.width > 100 and im.height > 100


def _check_pdf(path):
    data = path.read_bytes()
    assert data.startswith(b"%PDF-") and b"%%EOF" in data[-64:]


def _check_csv(path):
    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))
    assert len(rows) >= 2, "a header and at least one row"
    assert all(len(r) == len(rows[0]) for r in rows)


def _check_markdown(path):
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.startswith("|")]
    cells = [len(re.split(r"(?<!\\)\|", ln)) for ln in lines]
    assert len(lines) >= 3 and len(set(cells)) == 1
    assert set(lines[1].replace("|", "").replace(":", "").replace("-", "")) == set()


def _check_latex(path):
    text = path.read_text(encoding="utf-8")
    for pair in (("\\begin{table}", "\\end{table}"), ("\\begin{tabular}", "\\end{tabular}")):
        assert text.count(pair[0]) == text.count(pair[1]) == 1
    unescaped = re.sub(r"\\[{}]", "", text)
    assert unescaped.count("{") == unescaped.count("}")
    spec = re.search(r"\\begin\{tabular\}\{([lrc]+)\}", text).group(1)
    body = text.split("\\toprule", 1)[1].split("\\bottomrule", 1)[0]
    assert "\\midrule" in body
    rows = [r for r in body.replace("\\midrule", "").split("\\\\") if r.strip()]
    assert rows and all(len(re.findall(r"(?<!\\)&", r)) == len(spec) - 1 for r in rows)
    assert "\\label{tab:" in text


def test_every_file_exists_and_parses(quick, summary):
    files = summary["files"]
    for name in files["figures"]:
        path = quick / name
        assert path.is_file() and path.stat().st_size > 0, name
        _check_png(path) if name.endswith(".png") else _check_pdf(path)
    with Image.open(quick / files["animation"]) as gif:
        assert gif.format == "GIF" and gif.n_frames == summary["settings"]["gif_frames"]
        assert gif.width > 2 * gif.height  # two modes side by side
    checks = {".csv": _check_csv, ".md": _check_markdown, ".tex": _check_latex}
    assert files["tables"]
    for name in files["tables"]:
        checks[Path(name).suffix](quick / name)
    assert json.loads((quick / "summary.json").read_text(encoding="utf-8"))["claims"]
    assert (quick / "report.html").stat().st_size > 100_000  # the figures are embedded


def test_every_figure_and_table_of_the_paper(quick, summary):
    labels = {label for _, _, label in recipe_paper.FIGURES}
    assert labels == set(PAPER_FIGURES)
    for stem, _, _ in recipe_paper.FIGURES:
        for mode in ("paper", "strandbeest"):
            assert f"figures/{stem}-{mode}.png" in summary["files"]["figures"]
            assert f"figures/{stem}-{mode}.pdf" in summary["files"]["figures"]
    tex = "".join((quick / n).read_text(encoding="utf-8") for n in summary["files"]["tables"] if n.endswith(".tex"))
    for label in PAPER_TABLES:
        assert f"\\label{{{label}" in tex, label


def test_tables_hold_the_paper_value_and_the_difference(quick):
    with open(quick / "tables" / "per-joint-paper.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    total = rows[-1]
    assert total["pin"] == "total"
    assert float(total["Jansen (paper)"]) == 35.48
    jansen, diff = float(total["Jansen"]), float(total["difference"])
    assert diff == pytest.approx(jansen - 35.48)
    assert sum(float(r["Jansen"]) for r in rows[:-1]) == pytest.approx(jansen)


def test_report_holds_every_section_claim_and_figure(quick, summary):
    text = (quick / "report.html").read_text(encoding="utf-8")
    for anchor in ("id='run'", "id='claims'", "id='modes'", "id='physical'", "id='figures'", "id='tables'"):
        assert anchor in text
    for entry in summary["claims"]:
        assert html.escape(entry["claim"]) in text, entry["id"]
    assert text.count("data:image/png;base64,") == sum(n.endswith(".png") for n in summary["files"]["figures"])
    assert text.count("data:image/gif;base64,") == 1
    assert 'src="figures/' not in text and "http://" not in text and "https://" not in text  # nothing external
    for key in ("linkwear", "numpy", "pymoo", "SALib"):
        assert summary["versions"][key] in text


def png_dpi(path) -> tuple:
    """(x, y) resolution [dpi] from a PNG's pHYs chunk (None if it has none), read from the bytes."""
    data = path.read_bytes()
    pos = 8
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        body = data[pos + 8 : pos + 8 + length]
        assert zlib.crc32(kind + body) == struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])[0]
        if kind == b"pHYs":
            x, y, unit = struct.unpack(">IIB", body)
            assert unit == 1, "pixels per metre"
            return (x * 0.0254, y * 0.0254)
        if kind == b"IEND":
            break
        pos += 12 + length
    return None


def test_every_figure_is_legible(quick, summary):
    pngs = sorted((quick / "figures").glob("*.png"))
    assert {f"figures/{p.name}" for p in pngs} == {n for n in summary["files"]["figures"] if n.endswith(".png")}
    for path in pngs:
        dpi = png_dpi(path)
        assert dpi is not None, f"{path.name} has no pHYs chunk"
        assert min(dpi) >= 99.99, (path.name, dpi)  # 100 dpi is 3937 px/m
    assert summary["settings"]["dpi"] >= 100 and summary["settings"]["gif_dpi"] >= 100
    with Image.open(quick / summary["files"]["animation"]) as gif:  # a GIF has no dpi: its size says it
        assert gif.size == (2 * round(drawing.FIGSIZE[0] * 100), round(drawing.FIGSIZE[1] * 100))


def test_expected_findings_are_notes_not_errors(quick):
    err = (quick.parent / "reproduce-quick.stderr").read_text(encoding="utf-8")
    n = len(recipe_paper.recipe(paper.RecipeConfig.quick_settings()))
    assert f"[{n}/{n}] report" in err, "the progress lines were captured"
    # the paper's optimised lengths are not a physical leg: a finding, said once, as a note
    notes = [ln for ln in err.splitlines() if "do not assemble" in ln]
    assert len(notes) == 2, notes  # the evaluation, and the drawing of both modes
    assert any(
        "figures-modes: note: the paper's optimised lengths do not assemble in mode 'strandbeest'" in ln and "J5" in ln
        for ln in notes
    ), notes
    assert "The design does not assemble" not in err  # the wording of an AssemblyError (exit 1 elsewhere)
    for line in err.splitlines():
        assert not re.search(r"\b(error|warning|traceback|exception)\b", line, re.I), line


def _section(text: str, start: str, end: str) -> str:
    return text[text.index(start) : text.index(end)]


def test_report_reads_findings_then_claims_then_settings(quick, summary):
    text = (quick / "report.html").read_text(encoding="utf-8")
    order = [
        "id='findings'",
        "id='wrong'",
        "id='physical'",
        "id='modes'",
        "id='claims'",
        "id='run'",
        "id='figures'",
        "id='tables'",
    ]
    positions = [text.index(anchor) for anchor in order]
    assert positions == sorted(positions), "findings, then the claims table, then settings, seeds and versions"
    assert text.index("<table") > text.index("id='findings'")  # nothing but the lead before the findings
    findings = _section(text, "id='findings'", "id='claims'")
    wrong = _section(findings, "id='wrong'", "id='physical'")
    n_wrong = summary["verdict_counts"]["paper is wrong"]
    assert n_wrong >= 5 and wrong.count("<li>") == n_wrong  # one plain sentence per claim the paper gets wrong
    # the numbers in the findings are this run's, in both legs
    modes = summary["findings"]["assembly_modes"]
    for mode in ("paper", "strandbeest"):
        assert f"duty of {modes[mode]['jansen']['duty']:.3f}" in wrong
        assert f"step of {modes[mode]['jansen']['step_mm']:.1f} mm" in wrong
    assert "not Jansen&#x27;s physical Strandbeest leg" in wrong
    assert "do not assemble as the physical leg: step &#x27;J5&#x27;" in wrong
    for statement in summary["findings"]["physical_leg"]:
        assert html.escape(statement) in findings
    settings = _section(text, "id='run'", "id='figures'")
    for key in ("linkwear", "numpy", "pymoo", "SALib"):
        assert summary["versions"][key] in settings
    assert str(summary["seeds"]["base"]) in settings and "recipe settings" in settings


def test_findings_follow_the_results(quick, summary):
    """The findings are derived, never written in: change a result and the words change with it."""
    changed = json.loads(json.dumps(summary))
    changed["findings"]["assembly_modes"]["strandbeest"]["jansen"].update(duty=0.777, step_mm=12.3)
    by_id = {e["id"]: e for e in changed["claims"]}
    by_id["cond_max"]["linkwear"] = 4321.0
    by_id["k_assembly"]["linkwear"] = "-2 %"
    wrong = paper_findings.paper_errors(changed["claims"], changed["findings"])
    assert any("duty of 0.777 and a step of 12.3 mm" in t for t in wrong)
    assert any("up to 4321" in t for t in wrong) and any("only k -2 % does" in t for t in wrong)
    by_id["k_assembly"]["verdict"] = "reproduced"  # a claim that holds is not listed as wrong
    assert len(paper_findings.paper_errors(changed["claims"], changed["findings"])) == len(wrong) - 1
    page = render_report(
        changed,
        [],
        quick,
        figures=recipe_paper.FIGURES,
        mode_figures=recipe_paper.MODE_FIGURES,
        gif=recipe_paper.GIF,
        modes=paper.MODES,
    )
    assert "duty of 0.777" in _section(page, "id='findings'", "id='claims'")


def test_latex_escapes_special_characters():
    table = Table("t", "50 % of x_1 & more", ["name", "value"], [["a_b", 0.5], ["c & d", None]], ["", ".2f"])
    text = to_latex(table)
    assert "50 \\% of x\\_1 \\& more" in text
    assert "a\\_b & 0.50 \\\\" in text and "c \\& d & -- \\\\" in text
    assert to_csv(table).splitlines() == ["name,value", "a_b,0.5", "c & d,"]


# ------------------------------------------------------------------------------------------- the claims
def test_summary_has_an_entry_for_every_claim(summary):
    entries = summary["claims"]
    assert all(all(k in e for k in CLAIM_KEYS) for e in entries)
    assert all(e["verdict"] in pc.VERDICTS for e in entries)
    assert len({e["id"] for e in entries}) == len(entries)
    stated = []
    for e in entries:
        stated += e["paper"] if isinstance(e["paper"], list) else [e["paper"]]
    numbers = [v for v in stated if isinstance(v, (int, float)) and not isinstance(v, bool)]
    for number in PAPER_NUMBERS:
        assert any(abs(v - number) <= 1e-9 * max(1.0, abs(number)) for v in numbers), number
    for name, (jansen, optimised, _) in pc.PER_JOINT_WEAR.items():
        assert jansen in numbers and optimised in numbers, name


def test_known_problems_are_reported_as_wrong(summary):
    by_id = {e["id"]: e for e in summary["claims"]}
    for cid in ("assembly_mode", "paper_design_physical", "cond_max", "energy_torque", "k_assembly", "jansen_ripple"):
        assert by_id[cid]["verdict"] == "paper is wrong", cid
        assert by_id[cid]["problem"]
    # the facts behind them: the physical leg walks differently, and cond exceeds 1e3 in SI units
    assert by_id["assembly_mode"]["linkwear"] > 0.5 > by_id["jansen_duty"]["linkwear"]
    assert by_id["cond_max"]["linkwear"] > 1e3
    assert by_id["paper_design_physical"]["linkwear"] is False


def test_differences_are_linkwear_minus_paper(summary):
    for e in summary["claims"]:
        if e["tolerance"]["kind"] == "value" and e["linkwear"] is not None:
            assert e["difference"] == pytest.approx(e["linkwear"] - e["paper"]), e["id"]


def test_verdict_bands():
    wear = pc.claim("r_wear")
    assert pc.verdict(wear, 0.557) == "reproduced"
    assert pc.verdict(wear, 0.53) == "close"
    assert pc.verdict(wear, 0.40) == "not reproduced"
    assert pc.verdict(wear, None) == "not reproduced"
    band = pc.claim("r_envelope")
    assert pc.verdict(band, [0.479, 0.557]) == "reproduced"
    assert pc.difference(band, [0.47, 0.55]) == pytest.approx([-0.01, -0.01])
    assert pc.verdict(pc.claim("cond_max"), 900.0) == "reproduced"
    assert pc.verdict(pc.claim("cond_max"), 1130.0) == "paper is wrong"
    assert pc.verdict(pc.claim("energy_torque"), 1e-15) == "paper is wrong"  # the claim itself is the problem
    assert pc.verdict(pc.claim("sobol_top"), ["k", "c"]) == "reproduced"
    assert pc.verdict(pc.claim("elasticity_reducing"), ["c", "j"]) == "not reproduced"


def test_the_same_paper_claims_as_the_tex_macros():
    # spot checks against the macros at the top of the paper's source
    assert pc.claim("r_wear").paper == 0.56 and pc.claim("r_link").paper == 0.29
    assert pc.claim("hv_seeds").paper == [0.357, 0.279, 0.275] and pc.claim("random_feasible").paper == 243
    assert pc.claim("sobol_k_s1").paper == 0.39 and pc.claim("tol_p5_1").paper == 0.24
    assert pc.OPTIMISED_LENGTHS_MM["e"] == 39.7 and pc.HOLY_NUMBERS_MM["k"] == 61.9


# ---------------------------------------------------------------------------------------- stages, resume
def test_stage_hash_follows_the_settings():
    base, other = paper.RecipeConfig.quick_settings(), paper.RecipeConfig.quick_settings(seed=1)
    hashes_a, hashes_b = {}, {}
    for stage in recipe_paper.recipe(base):
        hashes_a[stage.name] = paper.stage_hash(stage, base, hashes_a)
        hashes_b[stage.name] = paper.stage_hash(stage, other, hashes_b)
    same = {n for n in hashes_a if hashes_a[n] == hashes_b[n]}
    assert {"evaluate-paper", "elasticity-strandbeest", "figures-modes"} <= same
    assert not {"optimize-paper", "sobol-paper", "tolerance-strandbeest", "verify-paper", "report"} & same


def _markers(out: Path) -> dict:
    found = {}
    for path in (out / "stages").glob("*/done.json"):
        found[path.parent.name] = (json.loads(path.read_text(encoding="utf-8"))["run_id"], path.stat().st_mtime_ns)
    return found


def _without_timing(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "timing"}


def test_killed_run_resumes_without_redoing_stages(tmp_path, summary):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "linkwear.cli", "reproduce", "--quick", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    try:
        while len(_markers(out)) < 3 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    before = _markers(out)
    assert 3 <= len(before) < len(recipe_paper.recipe(paper.RecipeConfig.quick_settings())), "killed mid-run"
    assert not (out / "summary.json").exists()
    assert main(["reproduce", "--quick", "--out", str(out), "--resume"]) == 0
    after = _markers(out)
    assert all(after[name] == marker for name, marker in before.items()), "finished stages were redone"
    resumed = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert resumed["timing"]["resumed"] is True
    assert _without_timing(resumed) == _without_timing(summary)


def test_resume_of_a_finished_run_skips_every_stage(tmp_path, quick, summary, capsys, monkeypatch):
    monkeypatch.delenv("LINKWEAR_PROGRESS", raising=False)
    out = tmp_path / "done"
    shutil.copytree(quick, out)
    before = _markers(out)
    assert main(["reproduce", "--quick", "--out", str(out), "--resume"]) == 0
    assert _markers(out) == before
    assert capsys.readouterr().err.count("skipped (finished in an earlier run)") == len(before)
    assert _without_timing(json.loads((out / "summary.json").read_text(encoding="utf-8"))) == _without_timing(summary)


def test_verify_stage_without_exudyn(tmp_path, monkeypatch):
    def missing():
        raise verify.MissingDependencyError("The Exudyn cross-check needs the optional package exudyn.")

    monkeypatch.setattr(verify, "import_exudyn", missing)
    ctx = stages.Context(
        out=tmp_path,
        config=paper.RecipeConfig.quick_settings(),
        executor=Executor(),
        resume=False,
        log=lambda message: None,
    )
    study_io.write_json(ctx.dir("optimize-strandbeest") / "result.json", {"representative": None})
    paper._stage_verify(ctx, "strandbeest")
    record = ctx.result("verify-strandbeest")
    assert "exudyn" in record["exudyn_missing"]
    assert list(record["designs"]) == ["jansen"]  # the paper's lengths do not assemble as a physical leg
    jansen = record["designs"]["jansen"]
    assert jansen["torque_max_rel_diff"] is None and jansen["energy_torque_max_rel_diff"] < 1e-9
    fig = figure_torque_check({"Jansen": ctx.objects("verify-strandbeest")["jansen"]})
    assert "Exudyn not installed" in fig.axes[0].get_title()


# ------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seed", "-1"], "'--seed' option of reproduce"),
        (["--workers", "0"], "'--workers' option"),
        (["--chunk-size", "0"], "'--chunk-size' option"),
        (["--seed", "x"], "invalid int value"),
        (["--scheduler", "nonsense"], "'--scheduler' address"),
        (["--quick", "--bogus"], "unrecognized arguments"),
    ],
)
def test_bad_options_are_rejected(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    assert main(["reproduce", "--out", str(tmp_path / "x")] + argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_out_must_be_a_folder(tmp_path, capsys):
    path = tmp_path / "file"
    path.write_text("not a folder")
    assert main(["reproduce", "--quick", "--out", str(path)]) == 2
    assert "must name a folder" in capsys.readouterr().err


# ---------------------------------------------------------------------------------- the companion clearance study
def test_the_companion_study_judges_every_claim_of_its_abstract(quick, summary):
    from linkwear.studies import companion

    c = summary["companion"]
    modes = summary["settings"]["companion_modes"]
    assert len(c["claims"]) == len(companion.CLAIMS) * len(modes)
    for e in c["claims"]:
        assert all(k in e for k in ("claim", "paper", "linkwear", "difference", "verdict", "mode")), e
        assert e["verdict"] in pc.VERDICTS
    assert sum(c["verdict_counts"].values()) == len(c["claims"])
    assert c["model_choices"] and all(isinstance(t, str) for t in c["model_choices"])
    values = {e["id"]: e["linkwear"] for e in c["claims"] if e["mode"] == "paper"}
    # physical checks of the values: an arc of the bearing, a ratio of a local over a mean depth, p in (0, 1]
    assert 0.0 < values["companion_load_arc"] <= 180.0
    assert values["companion_uniform_underestimate"] >= 1.0
    assert 0.0 < values["companion_p_wear_one_pin"] <= 1.0
    text = (quick / "report.html").read_text(encoding="utf-8")
    assert "id='companion'" in text and text.index("id='claims'") < text.index("id='companion'") < text.index(
        "id='run'"
    )
    for e in c["claims"]:
        assert html.escape(e["claim"]) in text
    for stem, _ in __import__("linkwear.report.companion", fromlist=["FIGURES"]).FIGURES:
        for mode in modes:
            assert f"figures/{stem}-{mode}.png" in summary["files"]["figures"]


def test_the_companion_ensembles_are_the_service_machinery_from_the_recipe_seed(quick, summary):
    """The stage's members are those that the ensemble study gives for the recipe's seed (independent rerun of
    one member of the quick settings)."""
    import json as _json

    from linkwear.studies import companion
    from linkwear.studies import paper as study
    from linkwear.studies import service as ens

    stage = _json.loads((quick / "stages" / "companion-paper" / "result.json").read_text(encoding="utf-8"))
    first = stage["ensembles"]["jansen-1"]
    mech = study.mechanism()
    job = companion._job(
        "paper",
        mech.default_lengths(),
        first["pins"],
        companion.sv.ServiceSettings(
            max_cycles=summary["settings"]["companion_cycles"], cycles_per_block=summary["settings"]["companion_cycles"]
        ),
    )
    again = ens.run_members([(0, *ens.draw_starts(summary["seeds"]["base"], 1)[0])], job)[0]
    assert {k: again[k] for k in companion.SMALL_KEYS} == first["members"][0]
