"""The generic stage runner on a toy recipe: run, skip when finished, redo what changed, keep checkpoints."""

import dataclasses
import io

from linkwear.studies.stages import Context, Stage, run_stages, stage_hashes


@dataclasses.dataclass(frozen=True)
class Config:
    n: int = 1
    label: str = "a"

    def record(self) -> dict:
        return dataclasses.asdict(self)


def _recipe(runs: list) -> list:
    def first(ctx, mode):
        runs.append("first")
        part = ctx.dir("first") / "checkpoints" / "part.txt"
        found = part.is_file()
        part.parent.mkdir(parents=True, exist_ok=True)
        part.write_text("partial")
        return ctx.write_result("first", {"value": ctx.config.n * 2, "from_checkpoint": found})

    def second(ctx, mode):
        runs.append(f"second-{mode}")
        return ctx.write_result("second", {"value": ctx.result("first")["value"] + 1, "label": ctx.config.label})

    return [Stage("first", first, None, (), ("n",)), Stage("second", second, "x", ("first",), ("label",))]


def _run(tmp_path, config, runs, resume):
    ctx = Context(out=tmp_path, config=config, executor=None, resume=resume, log=None)
    return run_stages(ctx, _recipe(runs), {"data": "v1"}, io.StringIO())


def test_a_finished_stage_is_skipped_and_a_changed_one_redone_with_what_reads_it(tmp_path):
    runs = []
    hashes = _run(tmp_path, Config(), runs, resume=False)
    assert runs == ["first", "second-x"] and hashes == stage_hashes(_recipe([]), Config(), {"data": "v1"})
    _run(tmp_path, Config(), runs, resume=True)
    assert runs == ["first", "second-x"]  # both finished: nothing runs
    _run(tmp_path, Config(label="b"), runs, resume=True)
    assert runs[2:] == ["second-x"]  # only the stage whose setting changed
    _run(tmp_path, Config(n=2, label="b"), runs, resume=True)
    assert runs[3:] == ["first", "second-x"]  # a changed input redoes the stages that read it
    (tmp_path / "stages" / "second" / "result.json").write_text('{"value": 0}')
    _run(tmp_path, Config(n=2, label="b"), runs, resume=True)
    assert runs[5:] == ["second-x"]  # an edited output is redone, not trusted


def test_the_fingerprint_and_settings_enter_the_hash_and_checkpoints_survive_a_resumed_redo(tmp_path):
    a = stage_hashes(_recipe([]), Config(), {"data": "v1"})
    assert a != stage_hashes(_recipe([]), Config(), {"data": "v2"})
    assert a["first"] == stage_hashes(_recipe([]), Config(label="z"), {"data": "v1"})["first"]
    runs = []
    _run(tmp_path, Config(), runs, resume=False)
    (tmp_path / "stages" / "first" / "done.json").unlink()  # as if killed before its marker
    _run(tmp_path, Config(), runs, resume=True)
    result = tmp_path / "stages" / "first" / "result.json"
    assert runs.count("first") == 2 and '"from_checkpoint": true' in result.read_text()
    _run(tmp_path, Config(), runs, resume=False)  # a fresh run starts the stage's folder afresh
    assert runs.count("first") == 3 and '"from_checkpoint": false' in result.read_text()


# stages that run in worker processes must be module-level (a spawned worker imports them by name)
def _slow_source(ctx, mode):
    import time

    time.sleep(0.5)
    ctx.log(f"made {mode}")
    return ctx.write_result(f"source-{mode}", {"value": len(mode), "pid": __import__("os").getpid()})


def _reader(ctx, mode):
    value = ctx.result(f"source-{mode}")["value"]  # fails if it started before its input was written
    return ctx.write_result(f"reader-{mode}", {"value": value * 10, "pid": __import__("os").getpid()})


def _side_by_side_recipe() -> list:
    out = []
    for mode in ("ab", "cde"):
        out.append(Stage(f"source-{mode}", _slow_source, mode, (), ("n",)))
        out.append(Stage(f"reader-{mode}", _reader, mode, (f"source-{mode}",), ("n",)))
    return out


def test_stages_side_by_side_in_worker_processes_give_what_one_at_a_time_gives(tmp_path):
    results = {}
    for processes in (1, 2):
        out = tmp_path / str(processes)
        ctx = Context(out=out, config=Config(), executor=None, resume=False, log=None)
        lines = io.StringIO()
        hashes = run_stages(ctx, _side_by_side_recipe(), {"data": "v1"}, lines, processes=processes)
        assert hashes == stage_hashes(_side_by_side_recipe(), Config(), {"data": "v1"})
        results[processes] = {s.name: ctx.result(s.name) for s in _side_by_side_recipe()}
        assert lines.getvalue().count("done in") == 4
        assert "source-cde: made cde" in lines.getvalue()  # a worker's notes reach the runner's stream
    for name, record in results[1].items():
        assert {k: v for k, v in record.items() if k != "pid"} == {
            k: v for k, v in results[2][name].items() if k != "pid"
        }
    assert results[2]["reader-ab"]["value"] == 20 and results[2]["reader-cde"]["value"] == 30
    pids = {r["pid"] for r in results[2].values()}
    assert len(pids) >= 2 and __import__("os").getpid() not in pids  # in workers, not here
