"""What keeps ``linkwear reproduce`` fast without changing a number: checkpoints that do not re-serialise what they
saved before, and animation frames that do not recompute the axes' data limits for every moving artist."""

import numpy as np

from linkwear import Settings, evaluate
from linkwear.report import drawing
from linkwear.studies import io as study_io
from linkwear.studies import optimize as opt


def _count_npy_writes(monkeypatch) -> list:
    real, shapes = np.lib.format.write_array, []

    def counting(fp, array, *args, **kwargs):
        shapes.append(np.shape(array))
        return real(fp, array, *args, **kwargs)

    monkeypatch.setattr(np.lib.format, "write_array", counting)
    return shapes


def test_a_seed_checkpoint_serialises_each_evaluation_once_over_the_whole_run(tmp_path, monkeypatch):
    # one save per generation, each holding every evaluation so far: re-serialising them all each time made the
    # saves grow with the square of the generations (16 % of a 60-generation run's CPU at population 100)
    gens = 8
    config = opt.StudyConfig.quick(
        pop=6, gens=gens, seeds=1, samples=4, clearance_floors=(0.85,), settings=Settings(angles=24)
    )
    plain = opt.run_optimization("jansen", assembly="paper", config=config, progress=False)
    shapes = _count_npy_writes(monkeypatch)
    ckpt = tmp_path / "checkpoints"
    result = opt.run_optimization("jansen", assembly="paper", config=config, checkpoint_dir=ckpt, progress=False)
    meta, arrays = study_io.load_arrays(ckpt / "floor-0.85-seed-0.npz")
    calls = meta["calls"]
    assert meta["done"] and calls == gens and len(arrays) == 3 * calls
    evaluations = sum(len(s) == 2 and s[0] == 6 for s in shapes)  # the (pop, n) arrays x, f, g of each call
    assert evaluations == 3 * calls, (evaluations, calls)  # each once (it was 3 * calls * (calls + 1) / 2 + ...)
    # and the checkpoint still resumes to the same front, like the run without one
    resumed = opt.run_optimization(
        "jansen", assembly="paper", config=config, checkpoint_dir=ckpt, resume=True, progress=False
    )
    assert np.array_equal(resumed.front.f, result.front.f) and np.array_equal(plain.front.f, result.front.f)


def test_an_archive_reads_back_member_for_member_as_numpy_savez_writes_it(tmp_path):
    import io
    import zipfile

    arrays = {
        "f": np.asfortranarray(np.arange(6.0).reshape(2, 3)),
        "s": np.array(["a", "bc"]),
        "b": np.ones(3, bool),
        "é": np.zeros((0, 3)),
        "i": np.int64(5),
    }
    archive = study_io.ArrayArchive()
    for name, value in list(arrays.items())[:2]:
        archive.add(name, value)
    archive.save(tmp_path / "a.npz", {"n": 1})  # a save, then more members and a second save
    for name, value in list(arrays.items())[2:]:
        archive.add(name, value)
    archive.save(tmp_path / "a.npz", {"n": 2})
    meta, back = study_io.load_arrays(tmp_path / "a.npz")
    assert meta == {"n": 2} and sorted(back) == sorted(arrays)
    assert all(np.array_equal(back[k], v) and back[k].dtype == np.asarray(v).dtype for k, v in arrays.items())
    buffer = io.BytesIO()
    np.savez(buffer, **arrays, __meta__=np.array('{"n": 2}'))
    ours, numpy = zipfile.ZipFile(tmp_path / "a.npz"), zipfile.ZipFile(buffer)
    assert ours.testzip() is None and ours.namelist() == numpy.namelist()
    assert all(ours.read(n) == numpy.read(n) for n in numpy.namelist())


def test_animation_frames_leave_the_data_limits_alone(jansen, monkeypatch):
    # the limits are fixed before any pose is drawn; updating them for every pin circle of every frame (Bézier
    # extrema) was about a quarter of the animation's time
    from matplotlib.axes import Axes

    ev = evaluate(jansen, jansen.default_lengths(), assembly="paper", settings=Settings(angles=36, method="dense"))
    updates = []
    for name in ("_update_patch_limits", "_update_line_limits"):
        real = getattr(Axes, name)
        monkeypatch.setattr(Axes, name, lambda self, a, _real=real: updates.append(a) or _real(self, a))
    drawing.render_frames(ev, frames=2, dpi=20, labels=False)
    static = len(updates)  # the static layer: foot path, crank circle, ground symbols
    frames = drawing.render_frames(ev, frames=6, dpi=20, labels=False)
    assert len(frames) == 6 and len(updates) == 2 * static, (static, len(updates))
    assert len({f.tobytes() for f in frames}) == 6  # the crank does turn from frame to frame


def test_fast_batches_reuse_one_pool_of_threads_and_a_forked_child_starts_its_own(jansen, monkeypatch):
    # starting threads per batch cost more than a small batch's kernel; the Sobol shrink search makes hundreds
    import os
    import threading

    from linkwear import fast

    lengths = jansen.default_lengths() * (1.0 + 0.01 * np.random.default_rng(3).standard_normal((200, 13)))
    settings = Settings(angles=36)
    first = evaluate(jansen, lengths, assembly="paper", settings=settings, traces=False)
    starts, real = [], threading.Thread.start
    monkeypatch.setattr(threading.Thread, "start", lambda self: starts.append(self.name) or real(self))
    monkeypatch.setattr(fast, "THREADS", 2)
    again = [evaluate(jansen, lengths, assembly="paper", settings=settings, traces=False) for _ in range(3)]
    fast.assembly_margin(jansen, lengths, "paper", 36)
    started = len(starts)
    for ev in again:
        assert np.array_equal(ev.wear_total_mean, first.wear_total_mean, equal_nan=True)
    assert started <= 2, starts  # at most the pool's own threads, once (it was two per batch)
    if hasattr(os, "fork"):
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: the parent's pool threads do not exist here, so it must not wait on them
            ev = evaluate(jansen, lengths, assembly="paper", settings=settings, traces=False)
            os.write(write, b"1" if np.array_equal(ev.wear_total_mean, first.wear_total_mean, equal_nan=True) else b"0")
            os._exit(0)
        os.close(write)
        ready = __import__("select").select([read], [], [], 120)[0]
        assert ready, "a forked child hung on the parent's thread pool"
        assert os.read(read, 1) == b"1"
        os.waitpid(pid, 0)


def test_evaluated_blocks_are_serialised_once_and_resume_to_the_same_numbers(jansen, tmp_path, monkeypatch):
    # the Sobol and tolerance studies checkpoint after every block of designs, each save holding every block so far
    from linkwear.studies import sensitivity as sens

    monkeypatch.setattr(sens, "BLOCK", 8)
    lengths = jansen.default_lengths() * (1.0 + 0.01 * np.random.default_rng(5).standard_normal((40, 13)))
    settings = Settings(angles=24)
    plain = sens.evaluate_blocks(jansen, lengths, assembly="paper", settings=settings)
    shapes = _count_npy_writes(monkeypatch)
    ckpt = tmp_path / "blocks.npz"
    out = sens.evaluate_blocks(jansen, lengths, assembly="paper", settings=settings, checkpoint=ckpt)
    meta, arrays = study_io.load_arrays(ckpt)
    fields = len(meta["fields"])
    assert meta["blocks"] == 5 and len(arrays) == 5 * fields
    written = sum(len(s) >= 1 and s[0] == 8 for s in shapes)
    assert written == 5 * fields, (written, fields)  # each block once (it was 15 * fields over the five saves)
    again = sens.evaluate_blocks(jansen, lengths, assembly="paper", settings=settings, checkpoint=ckpt)
    for k in plain:
        assert np.array_equal(plain[k], out[k], equal_nan=True) and np.array_equal(plain[k], again[k], equal_nan=True)
