"""Checkpoints of the study: the tape of a run's evaluations, and the data-only files it is saved to."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import io
from .records import _empty_metrics


# ------------------------------------------------------------------------------------------------- the tape
class Tape:
    """The evaluations of one NSGA-II run, in order: ``(X, F, G)`` float64 arrays per call.

    Calls already on the tape are answered from it (checking that the algorithm asks for exactly the recorded
    designs); later calls are evaluated and recorded.
    """

    def __init__(self, calls=(), checkpoint=None):
        self.calls, self.n, self.checkpoint = list(calls), 0, checkpoint
        self.archive = io.ArrayArchive()  # the checkpoint's members so far (see save_seed)

    @property
    def replaying(self) -> bool:
        return self.n < len(self.calls)

    def answer(self, x):
        if not self.replaying:
            return None
        sx, sf, sg = self.calls[self.n]
        x = np.asarray(x, dtype=float)
        if sx.shape != x.shape or not np.array_equal(sx, x):
            raise io.ResultsFileError(
                f"The checkpoint {str(self.checkpoint)!r} does not replay: evaluation {self.n + 1} of the resumed run "
                "asks for other designs than it recorded (another numpy or pymoo version?); "
                f"{io.FRESH}."
            )
        self.n += 1
        return sf.copy(), sg.copy()

    def record(self, x, f, g):
        self.calls.append(tuple(np.array(v, dtype=float) for v in (x, f, g)))
        self.n += 1


# ------------------------------------------------------------------------------------------------ the files
SEED_FORMAT = "linkwear NSGA-II run"
RANDOM_FORMAT = "linkwear random search"


def read_checkpoint(path, key: dict, kind: str = SEED_FORMAT) -> tuple | None:
    """``(meta, arrays)`` of a checkpoint written with the content key ``key``, or None when there is none.

    Raises
    ------
    ResultsFileError
        One line, when the file is not such a checkpoint, or was written with other settings, another
        mechanism description or another linkwear version (saying which).
    """
    if path is None or not Path(path).exists():
        return None
    meta, arrays = io.load_arrays(path, what="linkwear optimize checkpoint")
    if meta.get("format") != kind or not isinstance(meta.get("key"), dict):
        raise io.ResultsFileError(f"The file {str(path)!r} is not a {kind} checkpoint; {io.FRESH}.")
    change = io.describe_difference(meta["key"], io.plain(key))
    if change is not None:
        raise io.ResultsFileError(
            f"A resumed run found a checkpoint {str(path)!r} written with other settings: {change}; {io.FRESH}."
        )
    return meta, arrays


def seed_calls(path, meta, arrays, problem) -> list:
    """The stored evaluations ``(X, F, G)`` of a checkpoint, each checked against the problem's shape."""
    columns = (problem.n_var, problem.n_obj, problem.n_ieq_constr)
    calls = []
    n = meta.get("calls")
    if not isinstance(n, int) or n < 0:
        raise io.ResultsFileError(f"The file {str(path)!r} is not a {SEED_FORMAT} checkpoint; {io.FRESH}.")
    for i in range(n):
        try:
            call = tuple(np.asarray(arrays[f"{k}{i}"]) for k in "xfg")
        except KeyError:
            raise io.ResultsFileError(
                f"The checkpoint {str(path)!r} is truncated (evaluation {i + 1} of {n} is missing); {io.FRESH}."
            ) from None
        shapes_ok = all(v.ndim == 2 and v.shape[1] == n for v, n in zip(call, columns, strict=True))
        if not shapes_ok or any(v.dtype != np.float64 for v in call) or len({len(v) for v in call}) != 1:
            raise io.ResultsFileError(f"The checkpoint {str(path)!r} holds malformed arrays; {io.FRESH}.")
        calls.append(call)
    return calls


def save_seed(path, key, tape, state, done):
    """Save the run's evaluations so far (``tape``) with its content ``key`` atomically to ``path``."""
    archive = tape.archive  # the calls saved before are serialised already: a save only adds the new ones
    for i in range(len(archive) // 3, len(tape.calls)):
        for k, v in zip("xfg", tape.calls[i], strict=True):
            archive.add(f"{k}{i}", v)
    meta = {
        "format": SEED_FORMAT,
        "key": key,
        "calls": len(tape.calls),
        "generations": len(state["history"]),
        "done": bool(done),
    }
    archive.save(path, meta)


def stored_metrics(path, arrays, x, problem) -> dict:
    """The random search's metrics stored in a checkpoint, checked to be those of the designs ``x``."""
    expected = _empty_metrics(len(problem.space.mechanism.pins), problem.criteria.wear)
    stored = arrays.get("x")
    ok = stored is not None and stored.shape == x.shape and np.array_equal(stored, x)
    metrics = {}
    for k, empty in expected.items():
        v = arrays.get(f"metric_{k}")
        ok = ok and v is not None and v.shape[:1] == (len(x),) and v.shape[1:] == empty.shape[1:]
        ok = ok and v.dtype.kind in "fb"
        metrics[k] = v
    if not ok:
        raise io.ResultsFileError(f"The checkpoint {str(path)!r} does not hold this random search; {io.FRESH}.")
    return metrics


def clear_checkpoints(directory: Path):
    """Delete the study's checkpoints in ``directory`` (a run that does not resume starts afresh)."""
    for pattern in ("floor-*-seed-*.npz", "random.npz"):
        for path in directory.glob(pattern):
            path.unlink()
