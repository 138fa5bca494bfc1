"""A resumable recipe of named stages: each stage is data, and the runner decides what to run, skip or redo.

A :class:`Stage` names a function, the one argument it is called with (e.g. an assembly mode), the stages whose
results it reads and the settings it depends on. Run in order, each stage reads earlier stages' results from
``OUT/stages/<name>/`` and writes its own outputs there (atomically); last, the runner writes a marker
``done.json`` with the stage's hash (:func:`stage_hash`: its settings, the hashes of the stages it reads,
linkwear's version and the recipe's fingerprint, e.g. the mechanism description's content) and the SHA-256 of
every output.

The rules (:func:`run_stages`): without ``resume`` every stage runs. With ``resume`` a stage whose marker holds the
same hash and whose outputs are all unchanged (by content) is skipped; any other is redone, keeping its own
``checkpoints/`` when it was started with the same hash (so an unfinished study continues from them). The
paper's recipe (:mod:`linkwear.studies.paper` and :mod:`linkwear.report.paper`) is one list of such stages.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import sys
import time
import uuid
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from .. import __version__
from . import io


@dataclass(frozen=True)
class Stage:
    """One named step of a recipe.

    Attributes
    ----------
    name : str, e.g. ``optimize-paper``; the folder ``OUT/stages/<name>/`` holds its outputs
    run : callable(ctx, mode) -> list of Path, the files it wrote (the marker lists them)
    mode : str or None, the argument the stage is called with (the paper's: an assembly mode)
    deps : tuple of str, the stages whose results it reads
    keys : tuple of str, the settings (fields of the recipe's configuration) it depends on
    """

    name: str
    run: object
    mode: str | None
    deps: tuple
    keys: tuple


@dataclass
class Context:
    """What a stage sees: the output folder, the settings, the executor and a log.

    ``config`` is the recipe's configuration (anything with a ``record()`` of its settings); ``invocation`` says
    when this invocation started, how long it has run and whether it resumes (for a stage that reports timing).
    ``draw`` holds what the layers above the studies lend a stage by name (e.g. ``"optimize"``: a function that
    draws an optimisation result's figures into a folder), so that a study stage never imports the report layer.
    """

    out: Path
    config: object
    executor: object
    resume: bool
    log: object
    invocation: dict = field(default_factory=dict)
    draw: dict = field(default_factory=dict)

    def dir(self, name: str) -> Path:
        return self.out / "stages" / name

    def result(self, name: str) -> dict:
        """An earlier stage's ``result.json`` (ResultsFileError, one line, when it cannot be read back)."""
        return io.read_json_object(self.dir(name) / "result.json", what="linkwear stage result")

    def objects(self, name: str, file: str = "result.npz"):
        """An earlier stage's objects, rebuilt from its ``result.npz`` (data only; never unpickled)."""
        path = self.dir(name) / file
        if not path.is_file():
            raise io.ResultsFileError(f"The stage result {str(path)!r} is missing; {io.FRESH}.")
        return io.load_objects(path)

    def write_result(self, name: str, record: dict, objects=None) -> list:
        """Write ``result.json`` (and ``result.npz`` with ``objects``) into the stage's folder; returns the paths."""
        paths = [self.dir(name) / "result.json"]
        io.write_json(paths[0], record)
        if objects is not None:
            paths.append(self.dir(name) / "result.npz")
            io.save_objects(paths[1], objects)
        return paths


def stage_hash(stage: Stage, config, hashes: dict, fingerprint: dict) -> str:
    """Hash of what a stage's outputs depend on: its settings, linkwear's version, its inputs' hashes and the
    recipe's ``fingerprint`` (a JSON-ready dict, e.g. ``{"mechanism": SHA-256 of the description}``)."""
    record = config.record()
    text = json.dumps(
        {
            "stage": stage.name,
            "version": __version__,
            "settings": {k: record[k] for k in stage.keys},
            "deps": {d: hashes[d] for d in stage.deps},
            **fingerprint,
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def stage_hashes(stages: list, config, fingerprint: dict) -> dict:
    """Every stage's :func:`stage_hash`, in order (a stage's hash covers those of the stages it reads)."""
    hashes = {}
    for stage in stages:
        hashes[stage.name] = stage_hash(stage, config, hashes, fingerprint)
    return hashes


# ------------------------------------------------------------------------------------------------ runner
class Progress:
    """One overall progress display: a line per stage on stderr (silent with LINKWEAR_PROGRESS=0)."""

    def __init__(self, total: int, stream=None):
        self.total, self.stream = total, stream or sys.stderr
        self.enabled = os.environ.get("LINKWEAR_PROGRESS", "") != "0"
        self.t0 = time.perf_counter()

    def _print(self, text: str):
        if self.enabled:
            print(text, file=self.stream, flush=True)

    def line(self, n: int, name: str, status: str):
        elapsed = time.perf_counter() - self.t0
        self._print(f"[{n:>2}/{self.total}] {name:<26} {status:<38} (total {elapsed:6.1f} s)")

    def note(self, name: str, message: str):
        self._print(f"        {name}: {message}")


def read_marker(ctx: Context, stage: Stage) -> dict | None:
    """The stage's ``done.json`` (None when there is none; ResultsFileError, one line, when it is not a marker)."""
    path = ctx.dir(stage.name) / "done.json"
    if not path.exists():
        return None
    marker = io.read_json_object(path, what="linkwear stage marker", keys=("hash", "outputs", "wall_s"))
    outputs, digests = marker["outputs"], marker.get("sha256", {})
    inside = isinstance(outputs, list) and all(isinstance(p, str) and _inside(p) for p in outputs)
    if not inside or not isinstance(digests, dict) or not all(isinstance(d, str) for d in digests.values()):
        raise io.ResultsFileError(f"The file {str(path)!r} is not a linkwear stage marker; {io.FRESH}.")
    return marker


def _inside(relative: str) -> bool:
    """Whether a path recorded in a marker names a place inside the output folder."""
    path = Path(relative)
    return not path.is_absolute() and ".." not in path.parts


def is_done(ctx: Context, stage: Stage, digest: str) -> bool:
    """Whether the stage finished with this ``digest`` and every output is still the file it wrote (by content)."""
    marker = read_marker(ctx, stage)
    if marker is None or marker.get("hash") != digest:
        return False
    outputs, digests = marker["outputs"], marker.get("sha256", {})
    if any(p.endswith(".pkl") for p in outputs):  # written by a linkwear that pickled: never read, so redone
        return False
    return all((ctx.out / p).is_file() and digests.get(p) == io.file_fingerprint(ctx.out / p) for p in outputs)


def prepare(ctx: Context, stage: Stage, digest: str):
    """Empty the stage's folder, except its checkpoints when resuming a stage started with the same settings."""
    folder = ctx.dir(stage.name)
    started = folder / "started.json"
    keep = (
        ctx.resume
        and started.is_file()
        and io.read_json_object(started, what="linkwear stage record", keys=("hash",))["hash"] == digest
    )
    if folder.is_dir():
        for item in folder.iterdir():
            if keep and item.name in ("checkpoints", "started.json"):
                continue
            shutil.rmtree(item) if item.is_dir() and not item.is_symlink() else item.unlink()
    io.write_json(started, {"stage": stage.name, "hash": digest})


def run_stage(ctx: Context, stage: Stage, digest: str) -> dict:
    """Run one stage and write its marker last; returns the marker."""
    prepare(ctx, stage, digest)
    started = datetime.now(UTC).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    outputs = stage.run(ctx, stage.mode)
    marker = {
        "stage": stage.name,
        "hash": digest,
        "run_id": uuid.uuid4().hex,
        "outputs": sorted({str(Path(p).resolve().relative_to(ctx.out.resolve())) for p in outputs}),
        "sha256": {},
        "wall_s": round(time.perf_counter() - t0, 3),
        "started_at": started,
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    marker["sha256"] = {p: io.file_fingerprint(ctx.out / p) for p in marker["outputs"]}
    io.write_json(ctx.dir(stage.name) / "done.json", marker)
    return marker


def run_stages(ctx: Context, stages: list, fingerprint: dict, stream=None, processes: int = 1, before=None) -> dict:
    """Run ``stages`` into ``ctx.out``, skipping finished ones when ``ctx.resume``; returns their hashes.

    With ``processes`` > 1, stages whose inputs are ready run side by side in that many worker processes (each
    reads its inputs from the files of the stages it names, so where it runs changes none of its numbers); the
    stages that more stages wait for start first, then the recipe's order. ``before()`` is called first, in this
    process, when any stage is to run (e.g. to compile the kernels once for all the workers).
    The output folder must hold no symbolic link (ResultsFileError, one line): stage folders are emptied and
    rewritten, never through a link out of the folder.
    """
    ctx.out.mkdir(parents=True, exist_ok=True)
    io.refuse_links(ctx.out)
    progress = Progress(len(stages), stream)
    hashes = stage_hashes(stages, ctx.config, fingerprint)
    run = {"t0": time.perf_counter(), "started": datetime.now(UTC).isoformat(timespec="seconds")}
    todo = []
    for n, stage in enumerate(stages, 1):
        if ctx.resume and is_done(ctx, stage, hashes[stage.name]):
            progress.line(n, stage.name, "skipped (finished in an earlier run)")
        else:
            todo.append((n, stage))
    if todo and before is not None:
        before()
    if processes > 1 and len(todo) > 1:
        _run_side_by_side(ctx, todo, hashes, progress, run, processes)
        return hashes
    for n, stage in todo:
        progress.line(n, stage.name, "running")
        ctx.log = lambda message, name=stage.name: progress.note(name, message)
        ctx.invocation = _invocation(ctx, run)
        marker = run_stage(ctx, stage, hashes[stage.name])
        progress.line(n, stage.name, f"done in {marker['wall_s']:.1f} s")
    return hashes


def _invocation(ctx: Context, run: dict) -> dict:
    return {"started_at": run["started"], "wall_s": time.perf_counter() - run["t0"], "resumed": ctx.resume}


def _run_side_by_side(ctx: Context, todo: list, hashes: dict, progress: Progress, run: dict, processes: int):
    """Run the stages of ``todo`` ((n, stage) pairs) in ``processes`` worker processes, each once its inputs are done.

    The stages' notes come back through a queue and are printed here as they arrive."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from multiprocessing import get_context

    spawn = get_context("spawn")
    notes = spawn.SimpleQueue()
    pending, running = sorted(todo, key=lambda item: (-_waiting_on(item[1], todo), item[0])), {}
    waiting = {stage.name for _, stage in todo}
    with ProcessPoolExecutor(processes, mp_context=spawn, initializer=_worker_notes, initargs=(notes,)) as pool:
        while pending or running:
            for item in [i for i in pending if not set(i[1].deps) & waiting][: processes - len(running)]:
                n, stage = item
                pending.remove(item)
                progress.line(n, stage.name, "running")
                child = dataclasses.replace(ctx, log=None, invocation=_invocation(ctx, run))
                running[pool.submit(_stage_in_worker, child, stage, hashes[stage.name])] = item
            finished, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
            _print_notes(notes, progress)
            for future in finished:
                n, stage = running.pop(future)
                marker = future.result()  # a stage's error ends the run here, as it would serially
                waiting.discard(stage.name)
                progress.line(n, stage.name, f"done in {marker['wall_s']:.1f} s")


def _print_notes(notes, progress: Progress):
    while not notes.empty():
        progress.note(*notes.get())


_NOTES: list = []


def _worker_notes(queue):
    """A worker process's start: keep the queue its stages' notes go to."""
    _NOTES[:] = [queue]


def _waiting_on(stage: Stage, todo: list) -> int:
    """How many stages of ``todo`` read ``stage``'s results, directly or not (they start after it)."""
    names, count = {stage.name}, 0
    for _, other in todo:
        if set(other.deps) & names:
            names.add(other.name)
            count += 1
    return count


def _stage_in_worker(ctx: Context, stage: Stage, digest: str) -> dict:
    """:func:`run_stage` in a worker process; its notes go back to the runner (:func:`_worker_notes`)."""
    ctx.log = lambda message: _NOTES[0].put((stage.name, str(message)))
    marker = run_stage(ctx, stage, digest)
    return marker


def stage_times(ctx: Context, stages: list) -> dict:
    """Each stage's recorded wall time [s] from its marker (None for a stage without one)."""
    times = {}
    for stage in stages:
        marker = read_marker(ctx, stage)
        times[stage.name] = None if marker is None else marker["wall_s"]
    return times


__all__ = [
    "Context",
    "Progress",
    "Stage",
    "is_done",
    "prepare",
    "read_marker",
    "run_stage",
    "run_stages",
    "stage_hash",
    "stage_hashes",
    "stage_times",
]
