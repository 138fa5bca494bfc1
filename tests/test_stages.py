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
