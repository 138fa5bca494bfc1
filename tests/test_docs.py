"""The docs run: every shell and Python block of README.md and docs/*.md is run, and its shown output compared.

The rules (also in the README, section "Docs that run"):

- **What runs.** Every fenced block tagged ``bash``, ``sh``, ``shell``, ``console`` or ``python``. Every fence
  must name a language; ``toml`` and ``json`` blocks are data and must parse (a JSON block that is one
  ``"key": value`` member is parsed inside braces); ``text`` blocks are shown text (a usage line, a message)
  and are not run. The blocks of one document run in order, in one fresh temporary folder that holds a copy
  of ``examples/`` (so ``examples/fourbar_leg.toml`` works as in a clone, and a later block sees the files an
  earlier one wrote). ``linkwear``, ``python`` and ``dask`` run this tree with the test's interpreter.
- **Shell blocks** (``bash``, ``sh``, ``shell``) run as one ``bash -e -o pipefail`` script: every command
  must succeed, and no output may hold a Python traceback. A command that is meant to fail is shown in a
  ``console`` block with its message.
- **Console blocks**: each ``$ `` line is a command (a trailing backslash continues it); the lines up to the
  next prompt are its output, compared with its stdout and stderr as a terminal shows them, after trailing
  spaces are stripped. Doctest's ellipsis: a line that is exactly ``...`` stands for any number of lines,
  ``...`` inside a line for any text within that line (used for wall times). Nothing else is loosened:
  every number shown must be the number printed. The exit status is free (the output says what happened).
- **Python blocks** run as a script and must exit 0. A bare expression with a comment that starts with a
  shape, ``ev.pin_force  # (100, 361, 10, 2) [N]``, asserts the value's shape; one whose comment starts with
  a number, ``x  # 0.572``, asserts that the value rounds to it at the digits shown.
- **What is changed before running**, by rule, for every block:
  - every study command (``linkwear optimize``, ``sensitivity``, ``tolerance``, ``reproduce``) runs with
    ``--quick`` added (the docs say what the full run costs);
  - ``pip install SPEC`` is not run: SPEC must be ``.`` or ``.[EXTRA,...]`` (linkwear is installed from a
    clone, not from an index) with every extra defined in pyproject.toml, and a ``# pkg==version`` comment
    must name one of that extra's requirements;
  - ``python -m pytest ...`` (the suite itself) is not run: ``.ci/run`` must run the same command;
  - the cluster address ``scheduler-host`` / port 8786 becomes 127.0.0.1 and a free port, ``dask
    scheduler`` and ``dask worker`` lines are started in the background (with ``--no-dashboard``, workers
    with ``--host 127.0.0.1``) and stopped when the document is done, and every address left in a block must
    be loopback: no test sends traffic anywhere but loopback.
- **Changes to single blocks** are listed in ``ADAPTED`` below with their reason; none is skipped
  (``SKIPPED`` is empty, and a test keeps both lists matched to real blocks).

Run one document with ``python -m pytest tests/test_docs.py -k verify``.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
import tomllib

import docrun
import pytest
from docrun import ROOT

DOCS = docrun.doc_files()
BLOCKS = [b for doc in DOCS for b in docrun.blocks(doc)]
RUN_LANGS = docrun.SHELL_LANGS + docrun.CONSOLE_LANGS + docrun.PYTHON_LANGS

VERIFY_SWEEP = "for mode in paper strandbeest; do for load in 20 0; do for n in"
VERIFY_SWEEP_RUN = (361,)


def _check_verify_sweep(output: str, doc_text: str) -> list:
    """The sweep's first step count gives the first row of docs/verify.md's convergence table (8 figures).

    Each figure must round to the one shown (half a unit of its last digit), with 0.1 % of that half unit
    to spare for round-off between platforms: one of the eight figures lies within 0.01 % of a rounding edge.
    """
    objects, decoder, i = [], json.JSONDecoder(), 0
    while (i := output.find("{", i)) >= 0:
        try:
            obj, end = decoder.raw_decode(output, i)
        except json.JSONDecodeError:
            i += 1
            continue
        objects.append(obj)
        i = end
    runs = [(mode, load, n) for mode in ("paper", "strandbeest") for load in (20, 0) for n in VERIFY_SWEEP_RUN]
    if len(objects) != len(runs):
        return [f"the verify sweep printed {len(objects)} JSON objects, expected {len(runs)}"]
    problems = []
    columns = [(m, load) for load in (20, 0) for m in ("paper", "strandbeest")]  # the table's column order
    for (mode, load, n), obj in zip(runs, objects, strict=True):
        row = re.search(rf"^\| \**{n} \(.*$", doc_text, flags=re.M)
        if row is None:
            problems.append(f"no row for {n} steps in the convergence table")
            continue
        cells = [c.strip().strip("*") for c in row.group(0).strip("|").split("|")]
        shown = cells[2 + columns.index((mode, load))].replace("*", "").split("/")
        for name, text in zip(("torque_max_rel_diff", "pin_force_max_rel_diff"), shown, strict=True):
            text = text.strip()
            mantissa, exponent = text.split("e")
            half = 0.5 * 10.0 ** (int(exponent) - len(mantissa.split(".")[1]))
            if abs(obj[name] - float(text)) > half * (1 + 1e-3):
                problems.append(f"verify {mode} load {load} n {n}: {name} {obj[name]:.2e}, the table says {text}")
    return problems


ADAPTED = {
    ("docs/verify.md", VERIFY_SWEEP): (
        "the whole sweep integrates for minutes (108300 steps take 36-40 s per run on a loaded 2-core machine); "
        "the test runs the first step count, 4 runs, and compares them with the table's first row",
        [("for n in 361 1444 3610 7220 18050 36100 108300;", "for n in 361;")],
        _check_verify_sweep,
    ),
}
"""(doc, the block's first line up to its length) -> (reason, [(old, new) text replacements], check or None)."""

SKIPPED: dict = {}
"""(doc, first line) -> reason, for a block that cannot run in CI at all. Kept empty."""


def _adaptation(block):
    for (doc, first), value in ADAPTED.items():
        if block.doc == doc and block.first_line.startswith(first):
            return value
    return None


def _skipped(block):
    return next(
        (r for (doc, first), r in SKIPPED.items() if block.doc == doc and block.first_line.startswith(first)), None
    )


# ------------------------------------------------------------------------------------------ the rules hold
def test_every_fence_names_a_known_language():
    bad = [f"{b.where}: ```{b.lang}" for b in BLOCKS if b.lang not in RUN_LANGS + docrun.DATA_LANGS]
    known = ", ".join(RUN_LANGS + docrun.DATA_LANGS)
    assert not bad, f"every code block must name one of {known}:\n" + "\n".join(bad)


def test_adaptations_and_skips_name_real_blocks():
    for doc, first in list(ADAPTED) + list(SKIPPED):
        hits = [b for b in BLOCKS if b.doc == doc and b.first_line.startswith(first)]
        assert len(hits) == 1, f"{doc}: {first!r} matches {len(hits)} blocks"
    for block in BLOCKS:
        adapted = _adaptation(block)
        for old, _ in adapted[1] if adapted else []:
            assert old in block.text, f"{block.where}: the adaptation's {old!r} is not in the block"


def test_data_blocks_parse():
    for block in BLOCKS:
        if block.lang == "toml":
            tomllib.loads(block.text)
        elif block.lang == "json":
            text = block.text.strip()
            json.loads("{" + text + "}" if text.startswith('"') else text)


def test_shell_changes_are_as_documented():
    """The rule-based changes, on the doc's own patterns (so a change in the rules shows here)."""
    p = docrun.prepare_shell('pip install ".[verify]" && linkwear reproduce   # note\n', 4321)
    assert p.script == " true && linkwear reproduce --quick  # note\n" and p.pip_specs == [('".[verify]"', None)]
    p = docrun.prepare_shell(
        "dask scheduler --host scheduler-host --port 8786\n"
        "linkwear optimize --scheduler tcp://scheduler-host:8786 --quick\n",
        4321,
    )
    assert p.servers == ["dask scheduler --host 127.0.0.1 --port 4321"]
    assert "linkwear optimize --scheduler tcp://127.0.0.1:4321 --quick\n" in p.script and "8786" not in p.script
    assert docrun.non_loopback("--scheduler tcp://scheduler-host:8786") == ["scheduler-host"]
    assert docrun.check_pip_spec("'linkwear[verify]'") and docrun.check_pip_spec("'.[bench]'")
    assert not docrun.check_pip_spec("'.[verify]'", "# exudyn==1.13.6")
    assert docrun.check_pip_spec("'.[verify]'", "# exudyn==0.0.1")
    assert docrun.output_matches(["a ... s", "...", "end"], "a 0.27 s\nx\ny\nend\n")
    assert not docrun.output_matches(["a ... s", "end"], "a 0.27 s\nx\nend\n")
    assert not docrun.output_matches(["value 1.16e-07"], "value 1.17e-07\n")
    source, n = docrun.python_checks("x = 0.5726\nx  # 0.572 with the defaults\n")
    assert n == 1 and "assert" in source


# ------------------------------------------------------------------------------------------ the docs run
RUNNABLE_DOCS = [doc for doc in DOCS if any(b.lang in RUN_LANGS for b in docrun.blocks(doc))]


@pytest.mark.parametrize("doc", RUNNABLE_DOCS)
def test_doc_runs(doc, tmp_path):
    work = tmp_path / "work"
    shutil.copytree(ROOT / "examples", work / "examples")
    env = docrun.make_env(tmp_path / "bin")
    port = docrun.free_port()
    servers = docrun.Servers(work, env)
    doc_text = (ROOT / doc).read_text(encoding="utf-8")
    problems, ran = [], 0
    try:
        for block in docrun.blocks(doc):
            if block.lang not in RUN_LANGS or _skipped(block):
                continue
            text = block.text
            adapted = _adaptation(block)
            for old, new in adapted[1] if adapted else []:
                text = text.replace(old, new)
            ran += 1
            if block.lang in docrun.PYTHON_LANGS:
                source, _ = docrun.python_checks(docrun.loopback_addresses(text, port))
                problems += [f"{block.where}: address {h!r} is not loopback" for h in docrun.non_loopback(source)]
                script = tmp_path / f"block-{block.line}.py"
                script.write_text(source, encoding="utf-8")
                proc = docrun.run(f'python "{script}"', work, env)
                output = proc.stdout
                if proc.returncode != 0 or "Traceback" in output:
                    problems.append(f"{block.where}: python block exits {proc.returncode}:\n{output[-4000:]}")
            elif block.lang in docrun.SHELL_LANGS:
                prepared = docrun.prepare_shell(text, port)
                problems += _verified_instead(block, prepared)
                if problems and any("not loopback" in p for p in problems):
                    continue
                for line in prepared.servers:
                    servers.start(line)
                proc = docrun.run(prepared.script, work, env)
                output = proc.stdout
                if proc.returncode != 0 or "Traceback" in output:
                    problems.append(
                        f"{block.where}: shell block exits {proc.returncode}:\n{prepared.script}\n"
                        f"{output[-4000:]}\n{servers.logs() if servers.procs else ''}"
                    )
            else:
                output = ""
                for command, expected in docrun.console_commands(text):
                    prepared = docrun.prepare_shell(command, port)
                    problems += _verified_instead(block, prepared)
                    proc = docrun.run(prepared.script, work, env, shell=False)
                    output += proc.stdout
                    if "Traceback" in proc.stdout or not docrun.output_matches(expected, proc.stdout):
                        problems.append(
                            f"{block.where}: $ {command}\nthe doc shows:\n"
                            + "\n".join(expected)
                            + f"\nlinkwear printed (exit {proc.returncode}):\n{proc.stdout[-4000:]}"
                        )
            if adapted and adapted[2] is not None:
                problems += [f"{block.where}: {p}" for p in adapted[2](output, doc_text)]
    finally:
        servers.stop()
    assert ran, f"{doc}: no block ran"
    assert not problems, f"{doc}: {len(problems)} problem(s)\n\n" + "\n\n".join(problems)


def _verified_instead(block, prepared) -> list:
    """Problems with what a block asks for but the test does not run: pip installs, the test suite, addresses."""
    problems = [
        f"{block.where}: {p}" for spec, comment in prepared.pip_specs for p in docrun.check_pip_spec(spec, comment)
    ]
    problems += [f"{block.where}: .ci/run does not run {c!r}" for c in prepared.ci_commands if not docrun.ci_runs(c)]
    problems += [
        f"{block.where}: address {h!r} is not loopback"
        for h in docrun.non_loopback(prepared.script + "\n".join(prepared.servers))
    ]
    return problems


# ----------------------------------------------------------------------------- what the docs found wrong
def _pip_commands(message: str) -> list:
    return re.findall(r"pip install ('[^']+'|\S+)", message)


@pytest.mark.parametrize("extra", ["verify", "dask"])
def test_missing_dependency_messages_name_what_can_be_installed(monkeypatch, extra):
    """linkwear is not on a package index: the hint names the extra's own pins, and '.[EXTRA]' for a clone."""
    from linkwear import InvalidInputError, LinkwearError

    if extra == "verify":
        from linkwear.verify import import_exudyn

        monkeypatch.setitem(sys.modules, "exudyn", None)  # `import exudyn` raises ImportError
        with pytest.raises(LinkwearError) as info:
            import_exudyn()
    else:
        from linkwear.execution import connect

        monkeypatch.setitem(sys.modules, "distributed", None)
        with pytest.raises(InvalidInputError) as info:
            connect("tcp://127.0.0.1:9")  # refused before any connection: the import comes first
    message = str(info.value)
    commands = _pip_commands(message)
    assert commands and "linkwear[" not in message, message
    clone = [c for c in commands if c.strip("'").startswith(".")]
    assert clone and not docrun.check_pip_spec(clone[0]) and extra in clone[0], message
    for requirement in docrun.extras()[extra]:
        assert requirement in message, (requirement, message)


def test_template_fourbar_copies_the_builtin_fourbar():
    """`new-mechanism --template fourbar` copies the built-in `fourbar`, like every other built-in name; the
    worked example is the default template, `fourbar_leg`."""
    from linkwear import load_mechanism
    from linkwear.commands.draw import new_mechanism_text
    from linkwear.mechanism import parse_mechanism
    from linkwear.templates import template_names

    copy = parse_mechanism(new_mechanism_text("copy", "fourbar"), path="copy.toml")
    builtin = load_mechanism("fourbar")
    assert copy.length_names == builtin.length_names
    assert list(copy.default_lengths_mm) == list(builtin.default_lengths_mm)
    assert list(copy.assemblies) == list(builtin.assemblies)
    default = parse_mechanism(new_mechanism_text("copy"), path="copy.toml")
    example = load_mechanism(str(ROOT / "examples" / "fourbar_leg.toml"))
    assert default.length_names == example.length_names and "fourbar_leg" in template_names()


def test_install_lines_in_code_and_docs_name_real_extras():
    """Every `pip install` in the docs, the sources, the benchmarks and the examples that installs linkwear
    installs it from a clone ('.' or '.[EXTRA]') with an extra that pyproject.toml defines."""
    files = [ROOT / d for d in DOCS] + [
        p for folder in ("src", "benchmarks", "examples") for p in sorted((ROOT / folder).rglob("*.py"))
    ]
    problems = []
    for path in files:
        text = path.read_text(encoding="utf-8")
        for spec in re.findall(r"pip install\s+((?:'[^']*'|\"[^\"]*\"|[^\s`'\"]+))", text):
            bare = spec.strip("'\"")
            if bare.startswith((".", "linkwear")):
                problems += [f"{path.relative_to(ROOT)}: {p}" for p in docrun.check_pip_spec(spec)]
    assert not problems, "\n".join(problems)


def test_readme_performance_figures_name_their_machine():
    """Speed depends on the CPU and on the load: the README's figures say which CPU (and vector unit) and what
    load they were measured under, and give the fast-to-reference ratio measured in the same run."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Performance", 1)[1].split("\n## ", 1)[0]
    table = section.split("\n\n| |", 1)[0]  # the paragraph that introduces the benchmark table
    assert re.search(r"AMD EPYC|Intel|Apple|ARM", table) and "AVX" in table, table
    assert "load average" in table, table
    assert re.search(r"^\| ratio[^|]*\| [\d,.]+ × ", section, flags=re.M), "the ratio of one run"
