"""Run the code blocks of README.md and docs/*.md: the machinery of ``tests/test_docs.py``.

The rules (what is run, how shown output is compared, what is changed before running) are documented at the
top of ``tests/test_docs.py`` and in the README's "Docs that run" section; this module implements them.
"""

from __future__ import annotations

import ast
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SHELL_LANGS = ("bash", "sh", "shell")
CONSOLE_LANGS = ("console",)
PYTHON_LANGS = ("python",)
DATA_LANGS = ("toml", "json", "text")
"""Blocks that are data or shown text, not code: TOML and JSON blocks are parsed, text blocks are not run."""

STUDIES = ("optimize", "sensitivity", "tolerance", "reproduce")
"""``linkwear`` subcommands that are studies: the test runs each one with ``--quick`` added."""

DOC_HOST = "scheduler-host"
DOC_PORT = "8786"
LOOPBACK = "127.0.0.1"
COMMAND_TIMEOUT = 600
"""Upper bound on one command or block [s]; a hang fails the test instead of blocking CI."""


# ---------------------------------------------------------------------------------------------- extraction
@dataclass(frozen=True)
class Block:
    """One fenced code block: the document (relative to the repository), the fence's line, its language, text."""

    doc: str
    line: int
    lang: str
    text: str

    @property
    def where(self) -> str:
        return f"{self.doc}:{self.line}"

    @property
    def first_line(self) -> str:
        return self.text.splitlines()[0] if self.text else ""


_FENCE = re.compile(r"^(\s*)```(.*)$")


def doc_files(root: Path = ROOT) -> list:
    """README.md and every docs/*.md, relative to ``root``."""
    return ["README.md"] + sorted(str(p.relative_to(root)) for p in (root / "docs").glob("*.md"))


def blocks(doc: str, root: Path = ROOT) -> list:
    """Every fenced block of ``doc``, in order. An unclosed fence raises ValueError."""
    lines = (root / doc).read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, lang = m.group(1), m.group(2).strip()
        j = i + 1
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        if j == len(lines):
            raise ValueError(f"{doc}:{i + 1}: unclosed code fence")
        body = [line[len(indent) :] if line.startswith(indent) else line for line in lines[i + 1 : j]]
        out.append(Block(doc, i + 1, lang, "\n".join(body) + "\n"))
        i = j + 1
    return out


# ---------------------------------------------------------------------------------------- console blocks
def console_commands(text: str) -> list:
    """``(command, expected_output_lines)`` for each ``$ `` prompt of a console block.

    A command continues on the next line when its line ends in a backslash. The lines up to the next prompt
    are the output the doc shows for it.
    """
    out, current, expect, continued = [], None, [], False
    for line in text.splitlines():
        if continued:
            current += "\n" + line
            continued = line.endswith("\\")
        elif line.startswith("$ "):
            if current is not None:
                out.append((current, expect))
            current, expect = line[2:], []
            continued = line.endswith("\\")
        elif current is None:
            raise ValueError(f"console block line before any '$ ' prompt: {line!r}")
        else:
            expect.append(line)
    if current is not None:
        out.append((current, expect))
    return out


def output_pattern(expected: list) -> re.Pattern:
    """The regular expression for shown output, with doctest-style ellipses.

    A line that is exactly ``...`` stands for any number of lines (none included); ``...`` inside a line
    stands for any text within that line. Everything else must match exactly, after trailing spaces are
    stripped from every line.
    """
    parts = []
    for line in expected:
        line = line.rstrip()
        if line == "...":
            parts.append(r"(?:[^\n]*\n)*?")
        else:
            parts.append(".*?".join(re.escape(piece) for piece in line.split("...")).replace(".*?", "[^\n]*?") + r"\n")
    return re.compile("".join(parts))


def output_matches(expected: list, actual: str) -> bool:
    """Whether ``actual`` (the command's stdout and stderr, as a terminal shows them) is what the doc shows."""
    lines = [line.rstrip() for line in actual.splitlines()]
    while lines and not lines[-1]:
        lines.pop()
    text = "".join(line + "\n" for line in lines)
    exp = list(expected)
    while exp and not exp[-1].strip():
        exp.pop()
    return output_pattern(exp).fullmatch(text) is not None


# ----------------------------------------------------------------------------------------- python blocks
_NUMBER = re.compile(r"^[-+]?\d+(?:\.(\d+))?(?:[eE][-+]?\d+)?(?=\s|$|,)")
_SHAPE = re.compile(r"^\((\s*\d+\s*,(?:\s*\d+\s*,?)*)\)(?=\s|$)")


def python_checks(source: str) -> tuple:
    """The block's source with its shown values turned into assertions, and the number of assertions.

    A line that is a bare expression followed by a comment is a shown value when the comment starts with
    - a shape of integers, ``# (100, 361, 10, 2) ...``: the value's ``numpy.shape`` must be that shape;
    - a number, ``# 0.572 ...``: the value must round to it at the digits shown (half a unit of the last
      digit; ``0.572`` accepts 0.5715 to 0.5725).
    Any other comment is prose: the expression is still evaluated.
    """
    tree = ast.parse(source)
    lines = source.splitlines()
    checks = {}
    for node in tree.body:
        if not isinstance(node, ast.Expr) or node.lineno != node.end_lineno:
            continue
        line = lines[node.lineno - 1]
        code, comment = line[: node.end_col_offset], line[node.end_col_offset :].strip()
        if not comment.startswith("#"):
            continue
        comment = comment[1:].strip()
        if m := _SHAPE.match(comment):
            shape = tuple(int(v) for v in m.group(1).replace(" ", "").strip(",").split(","))
            checks[node.lineno] = (
                f"assert __import__('numpy').shape({code.strip()}) == {shape!r}, "
                f"({code.strip()!r}, __import__('numpy').shape({code.strip()}))"
            )
        elif m := _NUMBER.match(comment):
            value = float(m.group(0))
            half = 0.5 * 10.0 ** -(len(m.group(1) or ""))
            if "e" in m.group(0).lower():
                mantissa, exponent = m.group(0).lower().split("e")
                digits = len(mantissa.split(".")[1]) if "." in mantissa else 0
                half = 0.5 * 10.0 ** (int(exponent) - digits)
            checks[node.lineno] = (
                f"assert abs(({code.strip()}) - {value!r}) <= {half!r} * (1 + 1e-9), ({code.strip()!r}, {code.strip()})"
            )
    out = [checks.get(i + 1, line) for i, line in enumerate(lines)]
    return "\n".join(out) + "\n", len(checks)


# ------------------------------------------------------------------------------------------- pip, pytest
_PIP = re.compile(r"(?:^|(?<=&&)|(?<=;))\s*(?:python -m )?pip install\s+(?P<spec>\S+)\s*(?P<comment>#.*)?")


def extras() -> dict:
    """The optional-dependency groups of pyproject.toml."""
    with open(ROOT / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)["project"]["optional-dependencies"]


def check_pip_spec(spec: str, comment: str | None = None) -> list:
    """Problems with a doc's ``pip install SPEC``: linkwear is installed from a clone, so SPEC is ``.`` or
    ``.[extra,...]`` with every extra defined in pyproject.toml; a ``# pkg==version`` comment must name a
    requirement of those extras."""
    spec = spec.strip("'\"")
    m = re.fullmatch(r"\.(?:\[(?P<extras>[A-Za-z0-9_,-]+)\])?", spec)
    if m is None:
        return [f"'pip install {spec}': linkwear is not on a package index; from a clone it is '.' or '.[EXTRA]'"]
    known = extras()
    wanted = m.group("extras").split(",") if m.group("extras") else []
    problems = [f"'pip install {spec}': no extra {e!r} in pyproject.toml" for e in wanted if e not in known]
    for pin in re.findall(r"[A-Za-z0-9_.\[\]-]+==[0-9A-Za-z.]+", comment or ""):
        if not any(pin in known.get(e, []) for e in wanted):
            problems.append(f"'pip install {spec}  # {pin}': {pin} is not a requirement of {wanted}")
    return problems


def ci_runs(command: str) -> bool:
    """Whether ``.ci/run`` runs the test command ``command`` (e.g. ``python -m pytest -q``)."""
    return any(command.strip() in line for line in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines())


# ----------------------------------------------------------------------------------------------- shell
@dataclass
class Prepared:
    """A shell text as the test runs it, and what was verified or started instead of run."""

    script: str
    pip_specs: list = field(default_factory=list)
    ci_commands: list = field(default_factory=list)
    servers: list = field(default_factory=list)


_TEST_CMD = re.compile(r"(?:^|(?<=&&)|(?<=;))\s*(?P<cmd>python -m pytest[^&;#\n]*)")
_STUDY = re.compile(r"^\s*linkwear (?:" + "|".join(STUDIES) + r")\b")


def add_quick(line: str) -> str:
    """``--quick`` appended to every study command of a shell line that does not already have it."""
    code, hash_, comment = line.partition(" #") if not line.lstrip().startswith("#") else ("", "", line)
    parts = re.split(r"(&&|;|\|\|)", code)
    for i, part in enumerate(parts):
        if _STUDY.match(part) and "--quick" not in part.split():
            parts[i] = part.rstrip() + " --quick" + (" " if part.endswith(" ") else "")
    return "".join(parts) + hash_ + comment


_SERVER = re.compile(r"^\s*dask (scheduler|worker)\b.*$")


def loopback_addresses(text: str, port: int) -> str:
    """The doc's cluster address (``scheduler-host``, port 8786) replaced by 127.0.0.1 and ``port``."""
    text = text.replace(f"{DOC_HOST}:{DOC_PORT}", f"{LOOPBACK}:{port}")
    text = re.sub(rf"--host\s+{DOC_HOST}\b", f"--host {LOOPBACK}", text)
    text = re.sub(rf"--port\s+{DOC_PORT}\b", f"--port {port}", text)
    return text


def non_loopback(text: str) -> list:
    """Addresses in ``text`` that are not loopback (``tcp://HOST``, ``--host HOST``, ``scheduler="..."``)."""
    hosts = re.findall(r"tcp://\[?([^\]/:\s'\"]+)", text) + re.findall(r"--host\s+(\S+)", text)
    return [h for h in hosts if h not in ("127.0.0.1", "localhost", "::1")]


def prepare_shell(text: str, port: int) -> Prepared:
    """The shell text with the documented changes applied (see tests/test_docs.py)."""
    prepared = Prepared("")
    out = []
    for line in loopback_addresses(text, port).splitlines():
        if _SERVER.match(line):
            prepared.servers.append(line.split("#")[0].strip())
            out.append(f"# started by the test: {line.strip()}")
            continue

        def pip(m):
            prepared.pip_specs.append((m.group("spec"), m.group("comment")))
            return " true "

        line = _PIP.sub(pip, line)

        def pytest_cmd(m):
            prepared.ci_commands.append(m.group("cmd").strip())
            return " true "

        line = _TEST_CMD.sub(pytest_cmd, line)
        out.append(add_quick(line))
    prepared.script = "\n".join(out) + "\n"
    return prepared


# ------------------------------------------------------------------------------------------ environment
def free_port() -> int:
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def make_env(bin_dir: Path) -> dict:
    """Environment for the blocks: ``linkwear``, ``python`` and ``dask`` run this tree with this interpreter."""
    bin_dir.mkdir(parents=True, exist_ok=True)
    shims = {
        "linkwear": f'exec "{sys.executable}" -m linkwear.cli "$@"',
        "python": f'exec "{sys.executable}" "$@"',
        "dask": f'exec "{sys.executable}" -m dask "$@"',
    }
    for name, line in shims.items():
        path = bin_dir / name
        path.write_text(f"#!/bin/sh\n{line}\n", encoding="utf-8")
        path.chmod(0o755)
    env = dict(os.environ)
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    env["PATH"] = f"{bin_dir}{os.pathsep}{env.get('PATH', '')}"
    src = str(ROOT / "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(MPLBACKEND="Agg", PYTHONUNBUFFERED="1", LINKWEAR_PROGRESS="0", PYTHONDONTWRITEBYTECODE="1")
    return env


def run(command: str, cwd: Path, env: dict, shell: bool = True) -> subprocess.CompletedProcess:
    """Run ``command`` with bash (``-e -o pipefail`` when ``shell``), stdout and stderr merged as on a terminal."""
    args = ["bash", "-e", "-o", "pipefail", "-c", command] if shell else ["bash", "-c", command]
    return subprocess.run(
        args,
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=COMMAND_TIMEOUT,
        start_new_session=True,
    )


class Servers:
    """The doc's ``dask scheduler`` / ``dask worker`` lines, started in the background on loopback."""

    def __init__(self, cwd: Path, env: dict):
        self.cwd, self.env, self.procs = cwd, env, []

    def start(self, line: str):
        kind = shlex.split(line)[1]
        line += " --no-dashboard" if kind == "scheduler" else f" --host {LOOPBACK} --no-dashboard"
        log = open(self.cwd / f"server-{len(self.procs)}.log", "w")  # noqa: SIM115 (closed in stop)
        proc = subprocess.Popen(
            ["bash", "-c", "exec " + line],
            cwd=self.cwd,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.procs.append((proc, log))
        if kind == "scheduler":
            self._wait_for_port(int(re.search(r"--port\s+(\d+)", line).group(1)), proc)

    @staticmethod
    def _wait_for_port(port: int, proc, timeout: float = 60.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if proc.poll() is not None:
                raise RuntimeError(f"the scheduler exited with status {proc.returncode}")
            with socket.socket() as s:
                if s.connect_ex((LOOPBACK, port)) == 0:
                    return
            time.sleep(0.2)
        raise RuntimeError(f"no scheduler on {LOOPBACK}:{port} after {timeout} s")

    def logs(self) -> str:
        out = []
        for i, (_, log) in enumerate(self.procs):
            log.flush()
            out.append(f"--- server {i}\n" + (self.cwd / f"server-{i}.log").read_text(errors="replace")[-3000:])
        return "\n".join(out)

    def stop(self):
        for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
            for proc, _ in self.procs:
                if proc.poll() is None:
                    try:
                        os.killpg(proc.pid, sig)
                    except ProcessLookupError:
                        pass
            for proc, _ in self.procs:
                try:
                    proc.wait(timeout=wait)
                except subprocess.TimeoutExpired:
                    pass
        for _, log in self.procs:
            log.close()
