"""Studies on a Dask cluster: identical to serial runs bit for bit, surviving a killed worker, failing fast.

Every scheduler and worker here listens on 127.0.0.1 only, and every process that a test starts is stopped in a
``finally`` (its whole process group, SIGTERM then SIGKILL) with bounded waits.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager

import numpy as np
import pytest

from linkwear import Settings
from linkwear.cli import main
from linkwear.errors import InvalidInputError
from linkwear.execution import DEFAULT_CHUNK, ClusterError, Executor, evaluate_batch
from linkwear.studies import optimize as opt
from linkwear.studies import sensitivity as sens
from linkwear.studies import tolerance as tol

distributed = pytest.importorskip("distributed")

SMALL = Settings(angles=30)
OPT = {"pop": 12, "gens": 3, "seeds": 1, "samples": 30, "settings": SMALL}
TOL = {"sigmas_pct": [0.5, 2.0], "builds": 40, "seed": 3, "assembly": "paper", "settings": SMALL, "progress": False}
SOBOL = {"n": 8, "seed": 5, "nan_policy": "shrink", "assembly": "paper", "settings": SMALL, "progress": False}
ENV = dict(os.environ, LINKWEAR_PROGRESS="0", PYTHONUNBUFFERED="1")


@pytest.fixture(scope="module")
def optimised(jansen, reference):
    return jansen.lengths(reference["paper_optimised"]["lengths_mm"])


@pytest.fixture(scope="module")
def cluster():
    loopback = {"dashboard_address": "127.0.0.1:0"}
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        scheduler_kwargs=loopback,
    ) as lc:
        yield lc


def _same_tolerance(a, b):
    for name in ("errors", "lengths", "assembles", "feasible", "wear", "step", "clearance", "duty"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.levels() == b.levels() and a.wear_baseline == b.wear_baseline and a.level_seeds == b.level_seeds


# ------------------------------------------------------------------------------------ LocalCluster studies
def test_quick_studies_on_a_local_cluster_equal_serial_runs_bit_for_bit(jansen, cluster):
    config = opt.StudyConfig.quick(**OPT)
    base = jansen.default_lengths()
    serial = (
        opt.run_optimization("jansen", assembly="paper", config=config, progress=False),
        sens.sobol_study(jansen, base, **SOBOL),
        tol.tolerance(jansen, base, base, **TOL),
    )
    with Executor("dask", scheduler=cluster.scheduler_address, chunk_size=8) as ex:
        dask = (
            opt.run_optimization("jansen", assembly="paper", config=config, progress=False, executor=ex),
            sens.sobol_study(jansen, base, executor=ex, **SOBOL),
            tol.tolerance(jansen, base, base, executor=ex, **TOL),
        )
    (o1, s1, t1), (o2, s2, t2) = serial, dask
    assert np.array_equal(o1.front.x, o2.front.x) and np.array_equal(o1.front.f, o2.front.f) and len(o1.front) > 0
    assert all(np.array_equal(a.history, b.history) for a, b in zip(o1.main.runs, o2.main.runs, strict=True))
    assert np.array_equal(o1.random.designs.f, o2.random.designs.f, equal_nan=True)
    assert o2.executor["backend"] == "dask" and o2.executor["workers"] == 2
    for name in ("S1", "S1_conf", "ST", "ST_conf", "bounds"):
        assert np.array_equal(getattr(s1, name), getattr(s2, name)), name
    assert s1.policy == s2.policy and s1.policy["shrink_steps"] > 0  # the assembly checks ran on the cluster too
    _same_tolerance(t1, t2)
    assert 0 < t1.assembles.sum() < t1.assembles.size  # Jansen is near its limit: some builds give NaNs


def test_the_cli_records_the_dask_backend_in_summary_json(cluster, tmp_path):
    design = ["b=40.5", "c=48.3", "d=38.2", "e=39.7", "f=45.6", "g=29.4", "h=49.5", "i=58.5", "j=57.6", "k=56.4"]
    args = [
        "tolerance",
        "--assembly",
        "paper",
        "--design",
        *design,
        "--builds",
        "20",
        "--sigmas",
        "1",
        "--angles",
        "30",
        "--out",
        str(tmp_path),
        "--scheduler",
        cluster.scheduler_address,
    ]
    assert main(args) == 0
    executor = json.loads((tmp_path / "summary.json").read_text())["executor"]
    assert executor == {
        "backend": "dask",
        "workers": 2,
        "threads": 2,
        "scheduler": cluster.scheduler_address,
        "chunk_size": DEFAULT_CHUNK,
    }


def test_a_service_ensemble_on_a_local_cluster_equals_the_serial_run_bit_for_bit(cluster):
    """Each member's start comes from the seed and its number alone, so where it runs does not matter."""
    from test_service_ensemble import _job

    from linkwear.studies import service as ens

    job = _job()
    serial = ens.run_ensemble(job, members=3, seed=11)
    with Executor("dask", scheduler=cluster.scheduler_address, chunk_size=1) as ex:
        remote = ens.run_ensemble(job, members=3, seed=11, executor=ex)
    assert json.dumps(remote) == json.dumps(serial)


# ------------------------------------------------------------------------- unreachable scheduler addresses
def _closed_port() -> int:
    """A loopback port that nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_fails_fast_in_one_line():
    address = f"tcp://127.0.0.1:{_closed_port()}"
    start = time.monotonic()
    with pytest.raises(InvalidInputError, match="Cannot reach the Dask scheduler") as info:
        with Executor("dask", scheduler=address):
            pass
    assert time.monotonic() - start < 10
    assert address in str(info.value) and "refused" in str(info.value) and "\n" not in str(info.value)


STUDY_COMMANDS = [
    ["optimize", "--quick"],
    ["sensitivity", "envelope", "--quick", "--design", "b=40"],
    ["sensitivity", "elasticity", "--quick"],
    ["sensitivity", "sobol", "--quick"],
    ["tolerance", "--quick", "--design", "b=40"],
    ["reproduce", "--quick"],
    ["service", "--assembly", "paper", "--pin", "G (c-ground)", "--max-cycles", "1", "--ensemble", "1"],
]


@pytest.mark.parametrize("command", STUDY_COMMANDS, ids=lambda c: " ".join(c[:2]))
@pytest.mark.parametrize("how", ["--scheduler", "DASK_SCHEDULER_ADDRESS"])
def test_every_study_command_exits_2_on_an_unreachable_scheduler(command, how, tmp_path, capsys, monkeypatch):
    address = f"tcp://127.0.0.1:{_closed_port()}"
    if how == "--scheduler":
        command = [*command, "--scheduler", address]
    else:
        monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)
    start = time.monotonic()
    assert main([*command, "--out", str(tmp_path / "out")]) == 2
    assert time.monotonic() - start < 10
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and address in err and "Cannot reach the Dask scheduler" in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_a_bad_scheduler_address_exits_2_in_one_line(capsys):
    assert main(["sensitivity", "elasticity", "--quick", "--scheduler", "udp://127.0.0.1:8786"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'--scheduler'" in err and "scheme 'udp'" in err


@pytest.mark.parametrize("address", ["tcp://[::1", "tcp://a..b:8786", "tcp://-x:1", "tcp://h:99999", "tcp://:8786"])
def test_a_malformed_scheduler_address_is_one_line_not_a_traceback(address, capsys):
    assert main(["tolerance", "--quick", "--design", "b=40", "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "'--scheduler'" in err, err


@contextmanager
def _silent_port():
    """A loopback port that accepts connections and never says a word (not a Dask scheduler)."""
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    held, stop = [], threading.Event()

    def accept():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except OSError:
                continue

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        server.close()


def test_a_port_that_accepts_but_never_answers_fails_within_the_timeout():
    with _silent_port() as address:
        start = time.monotonic()
        with pytest.raises(InvalidInputError, match="gave no Dask answer within 2 s") as info:
            with Executor("dask", scheduler=address, timeout=2.0):
                pass
        assert time.monotonic() - start < 8 and "\n" not in str(info.value)


def test_an_http_server_as_scheduler_ends_in_one_line_and_exits_cleanly(tmp_path):
    port = _closed_port()
    with open(tmp_path / "http.log", "w") as log:
        http = _spawn(["http.server", str(port), "--bind", "127.0.0.1", "--directory", str(tmp_path)], log)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        start = time.monotonic()
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "linkwear.cli",
                "tolerance",
                "--quick",
                "--design",
                "b=40",
                "--scheduler",
                f"tcp://127.0.0.1:{port}",
                "--out",
                str(tmp_path / "out"),
            ],
            capture_output=True,
            text=True,
            timeout=90,
            env=ENV,
        )
        assert time.monotonic() - start < 60
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
        assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
        assert "Dask" in proc.stderr and f"127.0.0.1:{port}" in proc.stderr
    finally:
        _stop(http)


# --------------------------------------------------------------- a real scheduler, two workers, one killed
def _spawn(args, log):
    """A subprocess in its own process group (so it and its children can be stopped together)."""
    return subprocess.Popen(
        [sys.executable, "-m", *args], stdout=log, stderr=subprocess.STDOUT, env=ENV, start_new_session=True
    )


def _stop(proc, grace=10.0):
    """SIGTERM the process group, then SIGKILL after ``grace`` seconds; returns the exit status."""
    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 10.0)):
        if proc.poll() is not None:
            break
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            continue
    return proc.poll()


@contextmanager
def real_cluster(directory, n_workers=2):
    """``dask scheduler`` and ``n_workers`` ``dask worker`` processes (one thread, no nanny) on 127.0.0.1."""
    port = _closed_port()
    address = f"tcp://127.0.0.1:{port}"
    logs, procs = [], []
    try:
        logs.append(open(directory / "scheduler.log", "w"))  # noqa: SIM115 - closed in finally
        procs.append(
            _spawn(
                [
                    "distributed.cli.dask_scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    str(port),
                    "--no-dashboard",
                    "--dashboard-address",
                    "127.0.0.1:0",
                    "--idle-timeout",
                    "120",
                ],
                logs[-1],
            )
        )
        for i in range(n_workers):
            logs.append(open(directory / f"worker{i}.log", "w"))  # noqa: SIM115 - closed in finally
            procs.append(
                _spawn(
                    [
                        "distributed.cli.dask_worker",
                        address,
                        "--name",
                        f"w{i}",
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--host",
                        "127.0.0.1",
                        "--no-dashboard",
                        "--death-timeout",
                        "30",
                    ],
                    logs[-1],
                )
            )
        with distributed.Client(address, timeout="30s", set_as_default=False) as client:
            client.wait_for_workers(n_workers, timeout=60)
            names = {w["name"]: a for a, w in client.scheduler_info()["workers"].items()}
        yield address, procs, names
    finally:
        for proc in procs[::-1]:
            _stop(proc)
        for log in logs:
            log.close()


class _KillsAWorker(Executor):
    """A Dask executor that SIGKILLs worker process ``victim`` once ``after`` chunks have come back."""

    def __init__(self, *args, victim, address, after, **kwargs):
        super().__init__(*args, **kwargs)
        self.victim, self.victim_address, self.after, self.results, self.held = victim, address, after, 0, None

    def _finished(self, future, progress):
        super()._finished(future, progress)
        self.results += 1
        if self.results == self.after:
            where = self.victim_address
            self.held = len(self._client.processing().get(where, ())) + len(self._client.has_what().get(where, ()))
            os.killpg(self.victim.pid, signal.SIGKILL)
            self.victim.wait(10)


def test_a_study_survives_a_killed_worker_with_the_serial_numbers(jansen, optimised, tmp_path):
    kwargs = {**TOL, "sigmas_pct": [1.0], "builds": 240}
    serial = tol.tolerance(jansen, optimised, jansen.default_lengths(), **kwargs)
    with real_cluster(tmp_path) as (address, procs, names):
        victim = procs[2]  # worker w1
        with _KillsAWorker("dask", scheduler=address, chunk_size=8, victim=victim, address=names["w1"], after=4) as ex:
            start = time.monotonic()
            survived = tol.tolerance(jansen, optimised, jansen.default_lengths(), executor=ex, **kwargs)
            assert time.monotonic() - start < 60
            left = len(ex._client.nthreads())
        _same_tolerance(serial, survived)
        assert victim.returncode == -signal.SIGKILL and ex.held > 0  # it died holding or running chunks
        assert ex.describe()["workers"] == 2 and left == 1
        lost = (tmp_path / "scheduler.log").read_text()
        assert "Remove worker" in lost and names["w1"] in lost
        _cli_exits_cleanly(address, tmp_path)
        _a_lost_scheduler_stops_the_batch_and_everything_ends(jansen, address, procs)


def _a_lost_scheduler_stops_the_batch_and_everything_ends(jansen, address, procs):
    """SIGKILL the scheduler mid-batch: a one-line ClusterError, the client closes, the last worker exits."""
    designs = jansen.default_lengths() * (1 + 0.01 * np.random.default_rng(7).standard_normal((400, 13)))
    ex = _KillsAWorker("dask", scheduler=address, chunk_size=8, victim=procs[0], address=address, after=2)
    start = time.monotonic()
    with pytest.raises(ClusterError, match="connection to the Dask scheduler .* was lost") as info:
        with ex:
            evaluate_batch(jansen, designs, assembly="paper", settings=SMALL, executor=ex)
    assert "\n" not in str(info.value) and ex._client is None and time.monotonic() - start < 30
    procs[1].wait(30)  # the surviving worker shuts itself down without its scheduler
    assert time.monotonic() - start < 40


def _cli_exits_cleanly(address, tmp_path):
    """``linkwear tolerance --scheduler ADDRESS`` in a fresh process finishes and exits: no hang on close."""
    out = tmp_path / "cli"
    design = ["b=40.5", "c=48.3", "d=38.2", "e=39.7", "f=45.6", "g=29.4", "h=49.5", "i=58.5", "j=57.6", "k=56.4"]
    cmd = [
        sys.executable,
        "-m",
        "linkwear.cli",
        "tolerance",
        "--assembly",
        "paper",
        "--design",
        *design,
        "--builds",
        "20",
        "--sigmas",
        "1",
        "--angles",
        "30",
        "--out",
        str(out),
        "--scheduler",
        address,
    ]
    run = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=90, start_new_session=True)
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads((out / "summary.json").read_text())["executor"]["workers"] == 1
