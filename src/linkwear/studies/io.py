"""Study outputs on disk: atomic writes, tidy CSV, JSON with NumPy values, data-only checkpoints, run folders.

Nothing here executes what it reads: checkpoints and stage results are JSON and ``.npz`` archives loaded with
``allow_pickle=False``, and objects are rebuilt from them only as linkwear's own dataclasses (see
:func:`to_data`). A file that cannot be read back (corrupt, truncated, empty, from another linkwear version or
other settings) is refused with one line saying what is wrong and how to start fresh (:class:`ResultsFileError`).

:func:`run_folder` guards one study's output folder: a lock file recording PID and host (a second live run is
refused; a stale lock is taken over with a notice; the lock file is never opened through a symbolic link), the
refusal of a folder that holds a symbolic link (writes and deletions never leave it), removal of the temporary
files of a killed save, a notice about old pickle files (never read), and ``run.json``, the content-keyed record
of every input of the run that a ``--resume`` must match.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import importlib
import io
import json
import math
import os
import re
import socket
import stat
import struct
import tempfile
import zipfile
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InvalidInputError

try:  # POSIX advisory locks: released by the kernel when the holder dies
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()
"""Mode of the files we write: what open() would give (mkstemp's own is owner-only)."""


def _replace(path: Path, data: bytes):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes(path, data: bytes):
    """Write ``data`` to ``path`` atomically: a reader sees the old file or the whole new one."""
    _replace(Path(path), data)


def write_text(path, text: str):
    """Write text atomically (UTF-8)."""
    _replace(Path(path), text.encode("utf-8"))


def _default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def to_json(obj) -> str:
    """JSON text of ``obj`` (NumPy scalars and arrays allowed); NaN and infinity become null."""
    return json.dumps(_finite(obj), indent=2, default=_default, allow_nan=False) + "\n"


def _finite(obj):
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, (float, np.floating)) and not np.isfinite(obj):
        return None
    return obj


def write_json(path, obj):
    """Write ``obj`` as JSON atomically."""
    write_text(path, to_json(obj))


def write_csv(path, header: list, rows: list):
    """Write a tidy CSV atomically: one header row, then one row per record."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([_cell(v) for v in row])
    write_text(path, buffer.getvalue())


def _cell(value):
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.generic):
        return value.item()
    return value


# ------------------------------------------------------------------------------------------ reading back
FRESH = "to start fresh, add --force or give another --out"
"""How to start afresh, appended to every refusal of a file read back from a results folder."""


class ResultsFileError(InvalidInputError):
    """A file read back from a results folder is corrupt, truncated, empty, foreign or from other settings."""


def _refuse(path, reason: str):
    raise ResultsFileError(f"The file {str(path)!r} {reason}; {FRESH}.")


def read_json(path, *, what: str = "linkwear file"):
    """The JSON value in ``path``; ResultsFileError (one line) when it is missing, empty, truncated or not JSON.

    Strict: NaN and infinity tokens are refused too.
    """
    path = Path(path)
    try:
        data = _read_regular(path)
    except OSError as exc:
        _refuse(path, f"cannot be read as a {what} ({exc.strerror or exc})")
    if data is None:
        _refuse(path, f"is not a regular file, not a {what}")
    if not data.strip():
        _refuse(path, f"is empty, not a {what}")
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        _refuse(path, f"is not a {what} (not JSON: {type(exc).__name__})")


JSON_LIMIT = 64 * 2**20
"""The largest JSON record linkwear reads back [bytes]: its own are far smaller, and parsing a large one costs
many times its size in memory."""


def _read_regular(path: Path) -> bytes | None:
    """The bytes of ``path``, or None when it is not a regular file (a FIFO would block a plain read forever)."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            return None
        if info.st_size > JSON_LIMIT:
            _refuse(path, f"is larger than any linkwear record ({info.st_size / 2**20:.0f} MiB > "
                          f"{JSON_LIMIT / 2**20:.0f} MiB)")  # fmt: skip
        return fh.read()


def _no_constant(name):
    raise ValueError(f"non-standard JSON constant {name}")


def read_json_object(path, *, what: str = "linkwear file", keys=()) -> dict:
    """:func:`read_json` that must give an object holding every key of ``keys``."""
    value = read_json(path, what=what)
    if not isinstance(value, dict):
        _refuse(path, f"is not a {what} (a JSON {type(value).__name__}, not an object)")
    missing = [k for k in keys if k not in value]
    if missing:
        _refuse(path, f"is not a {what} (no {', '.join(repr(k) for k in missing)})")
    return value


_META = "__meta__"


def save_arrays(path, arrays: dict, meta: dict):
    """Write ``arrays`` (name -> numeric, bool or str ndarray) and a JSON ``meta`` record as one ``.npz`` (atomic)."""
    archive = ArrayArchive()
    for name, value in arrays.items():
        archive.add(name, value)
    archive.save(path, meta)


class ArrayArchive:
    """An ``.npz`` archive (what :func:`numpy.savez` writes: one stored ``.npy`` member per array) that grows.

    Each member is serialised once, when it is added; :meth:`save` then writes every member added so far and a
    fresh metadata record. A checkpoint that is saved after every generation with all the evaluations so far thus
    costs one copy of its bytes per save, not a re-serialisation of every array in it (whose cost grows with the
    square of the generations: 16 % of a 60-generation run's CPU time at population 100). The file reads back
    with :func:`load_arrays` (and :func:`numpy.load`), like :func:`save_arrays`'s.
    """

    _LIMIT = 0xFFFF  # members and bytes a zip archive holds without its ZIP64 extension
    _BYTES = 0x7FFFFFFF

    def __init__(self):
        self._values, self._records, self._central, self._size = {}, [], [], 0

    def __len__(self) -> int:
        return len(self._values)

    def add(self, name: str, value):
        """Serialise one array as the member ``name.npy`` (numbers, booleans or text; TypeError for objects)."""
        value = np.asarray(value)
        if value.dtype.hasobject:
            raise TypeError(f"array {name!r} holds Python objects; checkpoints hold data only")
        if name in self._values or name == _META:
            raise ValueError(f"array {name!r} is already in the archive")
        buffer = io.BytesIO()
        np.lib.format.write_array(buffer, value, allow_pickle=False)
        local, central = self._member(f"{name}.npy", buffer.getvalue(), self._size)
        self._values[name] = value  # kept by reference, for an archive too large for a plain zip
        self._records.append(local)
        self._central.append(central)
        self._size += len(local)

    def save(self, path, meta: dict):
        """Write the members added so far and the JSON ``meta`` record to ``path`` (atomic)."""
        buffer = io.BytesIO()
        record = np.array(json.dumps(_finite(meta), default=_default, allow_nan=False))
        np.lib.format.write_array(buffer, record, allow_pickle=False)
        local, central = self._member(f"{_META}.npy", buffer.getvalue(), self._size)
        size = self._size + len(local)
        directory = b"".join(self._central) + central
        count = len(self._central) + 1
        if count > self._LIMIT or size + len(directory) > self._BYTES:  # too large for a plain zip: numpy's ZIP64
            out = io.BytesIO()
            np.savez(out, **self._values, **{_META: record})
            write_bytes(path, out.getvalue())
            return
        end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, count, count, len(directory), size, 0)
        write_bytes(path, b"".join([*self._records, local, directory, end]))

    @staticmethod
    def _member(name: str, data: bytes, offset: int) -> tuple:
        """A stored (uncompressed) zip member: its local record and its central-directory entry."""
        raw = name.encode("utf-8")
        flags = 0 if raw.isascii() else 0x800  # bit 11: the name is UTF-8
        crc, when = zipfile.crc32(data), (0, 1 << 5 | 1)  # 1980-01-01 00:00: the same bytes for the same arrays
        head = struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, flags, 0, *when, crc, len(data), len(data), len(raw), 0)
        central = struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, flags, 0, *when, crc, len(data), len(data),
                              len(raw), 0, 0, 0, 0, 0, offset)  # fmt: skip
        return head + raw + data, central + raw


def load_arrays(path, *, what: str = "linkwear checkpoint") -> tuple:
    """``(meta, arrays)`` of a :func:`save_arrays` file, read with ``allow_pickle=False``.

    Every member is checked before it is read: stored uncompressed (as :func:`save_arrays` writes them), a plain
    ``.npy`` array of numbers, booleans or text whose header declares no more bytes than the member holds. So a
    file never needs more memory than its size on disk (no zip bomb, no huge shape in a small file).

    Raises ResultsFileError (one line) for anything that is not such a file: a pickle, garbage, an empty or a
    truncated file, an archive without the metadata record, a compressed or oversized member.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size == 0:
            _refuse(path, f"is empty, not a {what}")
        with open(path, "rb") as fh:
            if fh.read(4) != b"PK\x03\x04":
                _refuse(path, f"is not a {what} (not an .npz archive)")
        arrays = {}
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                name = info.filename.removesuffix(".npy")
                if name == info.filename or name in arrays:
                    _refuse(path, f"is not a {what} (a member {info.filename!r} that is not one .npy array)")
                if info.compress_type != zipfile.ZIP_STORED or info.file_size > size:
                    _refuse(path, f"is not a {what} (its member {info.filename!r} is compressed or larger than the "
                                  "file)")  # fmt: skip
                with archive.open(info) as member:
                    arrays[name] = _read_member(member, info, path, what)
        if _META not in arrays:
            _refuse(path, f"is not a {what} (no metadata record)")
        meta = json.loads(str(arrays.pop(_META)[()]), parse_constant=_no_constant)
    except ResultsFileError:
        raise
    except (OSError, ValueError, EOFError, KeyError, TypeError, zipfile.BadZipFile, RecursionError) as exc:
        _refuse(path, f"is not a {what} (cannot be read as data: {type(exc).__name__})")
    if not isinstance(meta, dict):
        _refuse(path, f"is not a {what} (its metadata is not an object)")
    return meta, arrays


def _read_member(member, info, path, what) -> np.ndarray:
    """One ``.npy`` member, after checking that its header asks for no more than the member holds."""
    fmt = np.lib.format
    version = fmt.read_magic(member)
    if version not in ((1, 0), (2, 0)):
        _refuse(path, f"is not a {what} (its member {info.filename!r} is .npy version {version})")
    header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
    shape, _, dtype = header(member)
    if dtype.hasobject or dtype.kind not in "biufcSU":
        _refuse(path, f"is not a {what} (its member {info.filename!r} holds {dtype} values, not data)")
    if math.prod(shape) * dtype.itemsize > info.file_size:
        _refuse(path, f"is not a {what} (its member {info.filename!r} declares more data than it holds)")
    member.seek(0)
    return fmt.read_array(member, allow_pickle=False)


# ------------------------------------------------------------------------------- objects as plain data
_MODULES = (
    "linkwear.evaluate",
    "linkwear.mechanism",
    "linkwear.verify",
    "linkwear.studies.sensitivity",
    "linkwear.studies.tolerance",
    "linkwear.studies.optimize",
    "linkwear.space",
)
"""The only modules whose dataclasses :func:`from_data` rebuilds (nothing named in a file is imported)."""

_TAG = "$type"


def to_data(obj) -> tuple:
    """``(tree, arrays)``: ``obj`` as a JSON-ready tree plus the ndarrays it refers to by name.

    Handles None, bool, int, float (NaN and infinity too), str, list, tuple, dict, frozenset, NumPy scalars and
    arrays (numeric, bool or str), and dataclasses of linkwear's modules (field by field); a built-in mechanism
    is stored by name.
    """
    arrays = {}

    def enc(value):
        if value is None or isinstance(value, (bool, str, int)) and not isinstance(value, np.generic):
            return value
        if isinstance(value, float):
            return value if math.isfinite(value) else {_TAG: "float", "value": repr(value)}
        if isinstance(value, np.generic):
            return enc(value.item())
        if isinstance(value, np.ndarray):
            if value.dtype.hasobject:
                return {_TAG: "list", "items": [enc(v) for v in value.tolist()]}
            name = f"a{len(arrays)}"
            arrays[name] = value
            return {_TAG: "array", "name": name}
        if isinstance(value, (list, tuple)):
            return {_TAG: "tuple" if isinstance(value, tuple) else "list", "items": [enc(v) for v in value]}
        if isinstance(value, frozenset):
            return {_TAG: "frozenset", "items": sorted((enc(v) for v in value), key=repr)}
        if isinstance(value, dict):
            return {_TAG: "dict", "items": [[enc(k), enc(v)] for k, v in value.items()]}
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            cls = type(value)
            if cls.__module__ not in _MODULES:
                raise TypeError(f"cannot store a {cls.__qualname__} as data")
            if cls.__module__ == _NOT_REBUILT:
                path = str(getattr(value, "path", ""))
                if cls.__name__ == "Mechanism" and path.startswith("<built-in ") and path.endswith(">"):
                    return {_TAG: "builtin_mechanism", "name": path[len("<built-in ") : -1]}
                raise TypeError(f"cannot store a {cls.__qualname__} as data (only a built-in mechanism, by name)")
            fields = {f.name: enc(getattr(value, f.name)) for f in dataclasses.fields(value)}
            return {_TAG: "dataclass", "class": f"{cls.__module__}:{cls.__qualname__}", "fields": fields}
        raise TypeError(f"cannot store a {type(value).__name__} as data")

    return enc(obj), arrays


class _Malformed(Exception):
    pass


def from_data(tree, arrays: dict):
    """The object :func:`to_data` stored; _Malformed when the tree is not such a record."""
    from ..mechanism import builtin_names, load_mechanism

    def dec(value):
        if value is None or isinstance(value, (bool, str, int, float)):
            return value
        if not isinstance(value, dict) or not isinstance(value.get(_TAG), str):
            raise _Malformed("an untagged value")
        tag = value[_TAG]
        if tag == "float":
            return float(value["value"]) if value["value"] in ("nan", "inf", "-inf") else _bad("a float")
        if tag == "array":
            if value.get("name") not in arrays:
                raise _Malformed(f"a missing array {value.get('name')!r}")
            return arrays[value["name"]]
        if tag in ("list", "tuple", "frozenset"):
            items = [dec(v) for v in _items(value)]
            return {"list": list, "tuple": tuple, "frozenset": frozenset}[tag](items)
        if tag == "dict":
            return {_key(dec(k)): dec(v) for k, v in (_pair(p) for p in _items(value))}
        if tag == "builtin_mechanism":  # only a built-in's name: never a path to a description elsewhere
            if value.get("name") not in builtin_names():
                raise _Malformed(f"an unknown built-in mechanism {value.get('name')!r}")
            return load_mechanism(value["name"])
        if tag == "dataclass":
            cls = _dataclass(value.get("class"))
            fields = value.get("fields")
            if not isinstance(fields, dict):
                raise _Malformed("a dataclass without fields")
            known = {f.name: f for f in dataclasses.fields(cls)}
            if set(fields) != set(known):
                raise _Malformed(f"other fields of {cls.__qualname__}")
            args = {k: _typed(cls, known[k], dec(v)) for k, v in fields.items()}
            obj = object.__new__(cls)
            for k, v in args.items():
                object.__setattr__(obj, k, v)
            return obj
        raise _Malformed(f"an unknown type {tag!r}")

    try:
        return dec(tree)
    except (KeyError, TypeError, ValueError, RecursionError, LookupError) as exc:
        raise _Malformed(str(exc)) from None


_TYPES = {"str": str, "int": int, "float": (int, float), "bool": bool, "tuple": tuple, "list": list, "dict": dict,
          "frozenset": frozenset, "None": type(None), "np.ndarray": np.ndarray}  # fmt: skip
"""The annotations :func:`_typed` checks, and the values each admits."""


def _typed(cls, field, value):
    """``value`` if it has the type that ``field``'s annotation names; _Malformed otherwise.

    Checked: the built-in types, ndarray and the dataclasses of the class's module, alone or in a union with None;
    a field annotated otherwise (``object``, a generic) takes any value.
    """
    allowed = []
    for name in str(field.type).split("|"):
        name = name.strip().split("[")[0]
        kind = _TYPES.get(name) or getattr(importlib.import_module(cls.__module__), name, None)
        if not isinstance(kind, (type, tuple)) or kind is object:
            return value
        allowed.append(kind)
    if not any(isinstance(value, kind) for kind in allowed):
        raise _Malformed(f"a {cls.__qualname__}.{field.name} that is a {type(value).__name__}, not {field.type}")
    return value


def _bad(what):
    raise _Malformed(what)


def _items(value) -> list:
    items = value.get("items")
    if not isinstance(items, list):
        raise _Malformed("a sequence without items")
    return items


def _pair(item):
    if not isinstance(item, list) or len(item) != 2:
        raise _Malformed("a dict item that is not a pair")
    return item


def _key(key):
    try:
        hash(key)
    except TypeError:
        raise _Malformed("an unhashable dict key") from None
    return key


_NOT_REBUILT = "linkwear.mechanism"
"""Mechanism descriptions are never rebuilt from stored fields (they feed generated kernels): built-ins by name."""


def _dataclass(name):
    if not isinstance(name, str) or ":" not in name:
        raise _Malformed("a dataclass without a class name")
    module, qualname = name.split(":", 1)
    if module not in _MODULES or module == _NOT_REBUILT or "." in qualname:
        raise _Malformed(f"a class outside linkwear's data classes ({name!r})")
    cls = getattr(importlib.import_module(module), qualname, None)
    # defined in that module itself: not a name it imports (linkwear.evaluate's Mechanism, an Executor)
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)) or cls.__module__ != module:
        raise _Malformed(f"an unknown class {name!r}")
    return cls


OBJECTS_FORMAT = "linkwear objects"


def save_objects(path, obj, **meta):
    """Store ``obj`` (see :func:`to_data`) as one ``.npz`` with its tree in the metadata."""
    tree, arrays = to_data(obj)
    save_arrays(path, arrays, {"format": OBJECTS_FORMAT, "linkwear": __version__, "tree": tree, **meta})


def load_objects(path, *, what: str = "linkwear stage result"):
    """The object :func:`save_objects` stored; ResultsFileError (one line) for anything else."""
    meta, arrays = load_arrays(path, what=what)
    if meta.get("format") != OBJECTS_FORMAT:
        _refuse(path, f"is not a {what} (format {meta.get('format')!r})")
    if meta.get("linkwear") != __version__:
        _refuse(path, f"was written by linkwear {meta.get('linkwear')!r}, not this version {__version__}")
    try:
        return from_data(meta.get("tree"), arrays)
    except _Malformed as exc:
        _refuse(path, f"is not a {what} (it holds {exc})")


# ------------------------------------------------------------------------------------------- content keys
def plain(obj):
    """``obj`` as the JSON value it would be read back as (tuples become lists, NaN becomes None)."""
    return json.loads(to_json(obj))


def _canonical(value):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value) if f.compare}
    if isinstance(value, dict):
        return [[_canonical(k), _canonical(v)] for k, v in value.items()]
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted((_canonical(v) for v in value), key=repr)
    if isinstance(value, np.ndarray):
        return _canonical(value.tolist())
    if isinstance(value, float):
        return repr(value)
    if value is None or isinstance(value, (str, int, bool)):
        return value
    raise TypeError(f"cannot fingerprint a {type(value).__name__}")


def mechanism_fingerprint(mech) -> str:
    """SHA-256 of what a mechanism description says (every parsed field but its file path): its content.

    Fields derived from others (``compare=False``, e.g. an expression's parse tree) are left out.
    """
    record = {f.name: _canonical(getattr(mech, f.name)) for f in dataclasses.fields(mech) if f.name != "path"}
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()


def file_fingerprint(path) -> str:
    """SHA-256 of a file's bytes (read in chunks: a large file needs no more memory than a small one)."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def mechanism_record(mech) -> dict:
    """The mechanism part of a content key: its name, the fingerprint of its content, and where it came from.

    ``source`` (the file path) only names the file in messages: a key is compared by content, not by name.
    """
    return {"name": mech.name, "sha256": mechanism_fingerprint(mech), "source": str(mech.path)}


def content_key(mechanism=None, **parts) -> dict:
    """A content key, JSON-ready: linkwear's version, the mechanism's :func:`mechanism_record` (if given), ``parts``."""
    record = {"linkwear": __version__}
    if mechanism is not None:
        record["mechanism"] = mechanism_record(mechanism)
    return plain({**record, **parts})


def difference(stored, current, path=()) -> tuple | None:
    """The first place where two JSON values differ: ``(path tuple, stored value, current value)``, or None.

    A mechanism's ``source`` (see :func:`mechanism_record`) is not compared.
    """
    if isinstance(stored, dict) and isinstance(current, dict):
        for key in list(current) + [k for k in stored if k not in current]:
            if key == "source" and path[-1:] == ("mechanism",):
                continue
            if key not in stored or key not in current:
                return path + (key,), stored.get(key), current.get(key)
            found = difference(stored[key], current[key], path + (key,))
            if found:
                return found
        return None
    if isinstance(stored, list) and isinstance(current, list) and len(stored) == len(current):
        for n, (a, b) in enumerate(zip(stored, current, strict=True)):
            found = difference(a, b, path + (n,))
            if found:
                return found
        return None
    return None if stored == current else (path, stored, current)


def describe_difference(stored: dict, current: dict, *, written: str = "the checkpoint was written") -> str | None:
    """A phrase naming which input differs between two content keys (see :func:`difference`), or None."""
    found = difference(stored, current)
    if found is None:
        return None
    path, old, new = found
    head = path[0] if path else None
    if head == "mechanism":
        source = (current.get("mechanism") or {}).get("source") if isinstance(current.get("mechanism"), dict) else None
        label = "" if not isinstance(source, str) else f" {_label(source)}"
        return f"the mechanism description{label} changed since {written}"
    if head == "linkwear":
        return f"{written} by linkwear {old}; this is linkwear {new}"
    if head == "files" and len(path) >= 2:
        return f"the input file {path[1]} changed since {written}"
    where = ".".join(str(p) for p in path) or "the settings"
    return f"the setting {where!r} differs ({_short(old)} when {written}, {_short(new)} now)"


def _label(source: str) -> str:
    if source.startswith("<built-in ") and source.endswith(">"):
        return f"of the built-in {source[len('<built-in ') : -1]!r}"
    return Path(source).name


def _short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ----------------------------------------------------------------------------------------- run folders
LOCK = "linkwear.lock"
RUN = "run.json"
RUN_FORMAT = "linkwear run"


def _host() -> str:
    return socket.gethostname()


def _pid_alive(pid) -> bool:
    """Whether ``pid`` may still be the linkwear run that recorded it: alive, and (where ``/proc`` tells) a process
    whose command line names linkwear, not another program that reused the number."""
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True
    try:
        return b"linkwear" in Path(f"/proc/{int(pid)}/cmdline").read_bytes()
    except OSError:  # no /proc here, or not ours to read: it may be the run
        return True


def _lock_record(text: str):
    try:
        record = json.loads(text)
    except ValueError:
        return None
    return record if isinstance(record, dict) and isinstance(record.get("pid"), int) else None


class FolderInUseError(InvalidInputError):
    """Another live linkwear run holds the output folder."""


class Lock:
    """The lock file of an output folder, held by this process (see :func:`lock_folder`)."""

    def __init__(self, path: Path, fd: int | None):
        self.path, self.fd = path, fd

    def release(self):
        """Remove the lock file (if it is still ours) and let go of it."""
        if self.fd is None:
            return
        try:
            if _same_file(self.path, self.fd):
                self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)
            self.fd = None


def _same_file(path: Path, fd: int) -> bool:
    try:
        a, b = os.stat(path), os.fstat(fd)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _in_use(folder: Path, held: dict | None, path: Path) -> FolderInUseError:
    if held is None:
        who = "another linkwear run"
    else:
        who = (f"another linkwear run (process {held.get('pid')} on {held.get('host')!r}, "
               f"{held.get('command', 'linkwear')}, since {held.get('started_at')})")  # fmt: skip
    return FolderInUseError(
        f"The output folder {str(folder)!r} is in use by {who}; wait for it to finish or give another --out "
        f"(if that run is gone, delete {str(path)!r})."
    )


def lock_folder(folder, *, command: str = "linkwear", log=None) -> Lock:
    """Take ``folder``'s lock file :data:`LOCK`, recording this process's PID, host, command and start time.

    Another live run's lock is refused (FolderInUseError, one line); a stale lock (its process is gone) is taken
    over, with a one-line notice to ``log``. A lock recorded by another host is refused, as its process cannot be
    checked from here.
    """
    folder = Path(folder)
    path = folder / LOCK
    record = {"pid": os.getpid(), "host": _host(), "command": command,
              "started_at": datetime.now(UTC).isoformat(timespec="seconds")}  # fmt: skip
    for _ in range(20):
        fd = _open_lock(path)
        try:
            locked = False
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    locked = True
                except BlockingIOError:
                    raise _in_use(folder, _lock_record(_read_fd(fd)), path) from None
                except OSError:  # a file system without advisory locks: the recorded PID decides alone
                    pass
            if not _same_file(path, fd):  # removed by its holder between our open and our lock: try again
                os.close(fd)
                continue
            held = _lock_record(_read_fd(fd))
            if held is not None and (held.get("pid"), held.get("host")) != (os.getpid(), _host()):
                if held.get("host") != _host():
                    raise _in_use(folder, held, path)
                if not locked and _pid_alive(held["pid"]):
                    raise _in_use(folder, held, path)
                if log is not None:
                    log(f"took over the stale lock of process {held['pid']} in {str(folder)!r} (that run is no "
                        "longer running)")  # fmt: skip
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)
            return Lock(path, fd)
        except BaseException:
            try:
                os.close(fd)
            except OSError:
                pass
            raise
    raise _in_use(folder, None, path)


def _open_lock(path: Path) -> int:
    """Open (or create) the lock file, never through a symbolic link, and only if it is a regular file."""
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0), _MODE)
    except OSError as exc:
        kind = "a symbolic link" if path.is_symlink() else exc.strerror or type(exc).__name__
        raise InvalidInputError(f"The lock file {str(path)!r} cannot be used ({kind}); linkwear writes it only as a "
                                "regular file of its own; remove it or give another --out.") from None  # fmt: skip
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise InvalidInputError(f"The lock file {str(path)!r} cannot be used (not a regular file); remove it or give "
                                "another --out.")  # fmt: skip
    return fd


def _read_fd(fd: int) -> str:
    try:
        return os.pread(fd, 65536, 0).decode("utf-8", "replace")
    except OSError:
        return ""


def refuse_links(folder):
    """Refuse (ResultsFileError, one line) a results folder that holds a symbolic link anywhere inside it.

    linkwear writes, replaces and deletes files only inside its output folder; a link inside it (to a folder or a
    file elsewhere) would carry those writes and deletions out of it, so such a folder is not used at all. The
    folder itself may be a link (the user named it).
    """
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = Path(root) / name
            if path.is_symlink():
                raise ResultsFileError(
                    f"The folder {str(folder)!r} holds a symbolic link {str(path)!r} (to {os.readlink(path)!r}); "
                    "linkwear never writes or deletes through a link; remove it or give another --out."
                )


_TEMPORARY = re.compile(r"\..+\.[a-z0-9_]{8}\.tmp")
"""The name of :func:`write_bytes`'s temporary file: ``.NAME.`` + mkstemp's 8 random characters + ``.tmp``."""


def clean_temporary(folder) -> int:
    """Remove the temporary files (``.NAME.XXXXXXXX.tmp``) that a save killed midway left under ``folder``.

    Only names that :func:`write_bytes` makes are removed (not any ``.*.tmp`` of other programs); returns how many.
    """
    n = 0
    for path in Path(folder).rglob(".*.tmp"):
        if _TEMPORARY.fullmatch(path.name) and path.is_file() and not path.is_symlink():
            path.unlink(missing_ok=True)
            n += 1
    return n


def old_pickles(folder) -> list:
    """The ``*.pkl`` files under ``folder`` (checkpoints of linkwear versions that pickled; never read)."""
    return sorted(p for p in Path(folder).rglob("*.pkl") if p.is_file())


def _check_run_record(path: Path, command: str) -> dict:
    record = read_json_object(path, what="linkwear run record", keys=("format", "command", "inputs"))
    if record["format"] != RUN_FORMAT:
        _refuse(path, "is not a linkwear run record")
    if record["command"] != command:
        raise ResultsFileError(
            f"The folder {str(path.parent)!r} holds a run of 'linkwear {record['command']}', not of 'linkwear "
            f"{command}'; {FRESH}."
        )
    return record


@contextmanager
def run_folder(folder, *, command: str, inputs: dict, resume: bool, force: bool, log=None,
               finished: str = "summary.json"):  # fmt: skip
    """Hold ``folder`` for one study run: lock, tidy, and check the resume key; yields the folder.

    Parameters
    ----------
    folder : path, the output folder (created)
    command : str, e.g. ``"optimize"`` or ``"sensitivity sobol"``
    inputs : dict, JSON-ready content key of every input (settings, the mechanism's and files' fingerprints,
        linkwear's version); a resumed run must have been started with the same, else ResultsFileError naming
        which input differs
    resume : bool, continue the run in ``folder``
    force : bool, allow a fresh run into a folder that holds a finished one (which is then overwritten)
    log : callable(str) or None, told about notices (a stale lock taken over, old pickles ignored, temporary
        files removed)
    finished : str, the file whose presence marks a finished run
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InvalidInputError(f"The '--out' option must name a folder; {str(folder)!r} is a file.")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise InvalidInputError(f"The '--out' folder {str(folder)!r} cannot be created ({why}).") from None
    say = log or (lambda message: None)
    lock = lock_folder(folder, command=f"linkwear {command}", log=say)
    try:
        refuse_links(folder)
        removed = clean_temporary(folder)
        if removed:
            say(f"removed {removed} temporary file(s) that an interrupted save left in {str(folder)!r}")
        pickles = old_pickles(folder)
        if pickles:
            say(f"ignoring {len(pickles)} pickle file(s) in {str(folder)!r} (e.g. {pickles[0].name}): linkwear no "
                "longer reads pickles; they can be deleted")  # fmt: skip
        key = {"format": RUN_FORMAT, "command": command, "inputs": plain(inputs)}
        path = folder / RUN
        if resume and path.exists():
            stored = _check_run_record(path, command)
            change = describe_difference(stored["inputs"], key["inputs"], written="this folder's run was started")
            if change is not None:
                raise ResultsFileError(f"Cannot resume in {str(folder)!r}: {change}; {FRESH}.")
        elif not resume:
            done = (folder / finished).exists()
            if done and not force:
                raise ResultsFileError(
                    f"The folder {str(folder)!r} holds a finished run; add --resume to reuse it, --force to "
                    "overwrite it, or give another --out."
                )
            (folder / finished).unlink(missing_ok=True)  # a fresh run: the folder no longer holds a finished one
            if path.exists() and not done:
                say(f"starting afresh in {str(folder)!r}: the checkpoints of the unfinished run there are discarded "
                    "(add --resume to continue it)")  # fmt: skip
        write_json(path, {**key, "started_at": datetime.now(UTC).isoformat(timespec="seconds")})
        yield folder
    finally:
        lock.release()


_NOT_INPUTS = ("func", "out", "resume", "force", "workers", "scheduler", "chunk_size")
"""Options that do not change a study's numbers (where and how batches run, where outputs go)."""


def command_inputs(options: dict, *, mechanism=None, files=()) -> dict:
    """The content key of a command's run: every option that changes its numbers, the mechanism's and the
    input files' content fingerprints, and linkwear's version.

    Parameters
    ----------
    options : dict, the parsed command-line options (``vars(args)``)
    mechanism : Mechanism or None
    files : iterable of str, option values that may name input files (e.g. ``--design`` items); those that
        name an existing file (also ``FILE:ROW``) are keyed by the file's content
    """
    settings = {k: v for k, v in sorted(options.items()) if k not in _NOT_INPUTS and k != "mechanism"}
    digests = {}
    for item in files:
        item = str(item)
        for candidate in (item, item.rsplit(":", 1)[0]):
            path = Path(candidate)
            try:
                if path.is_file():
                    digests[candidate] = file_fingerprint(path)
                    break
            except OSError:
                continue
    return content_key(mechanism, settings=settings, files=digests)
