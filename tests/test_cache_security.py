"""The kernel cache is private: linkwear never imports a kernel file or loads a numba cache entry it did not write.

numba's cache index files (``*.nbi``) are pickles that numba loads when it looks a compiled function up. A cache
folder that another user owns, or that others can write to, could hold a planted one, so linkwear must not use
such a folder at all (it compiles into a fresh private folder instead and says so in one line), and inside its
own folder it removes entries it did not write and rewrites kernel files whose text is not what it generates.
"""

import json
import os
import pickle
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from linkwear import Settings, evaluate, load_mechanism

N_DESIGN = 40
RUN = f"""
import json, numpy as np
from linkwear import Settings, evaluate, load_mechanism
m = load_mechanism("fourbar")
L = m.default_lengths() * (1 + 0.01 * np.random.default_rng(7).standard_normal(({N_DESIGN}, m.n_lengths)))
ev = evaluate(m, L, settings=Settings(method="fast", angles=90), traces=False)
print(json.dumps([float(x) for x in ev.wear_total_exact]))
"""


class _Planted:
    """A pickle that, when loaded, writes a marker file (what a planted cache index could do instead)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('ran')",))


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_CACHE", "LINKWEAR_CACHE"))}
    env.update(LINKWEAR_THREADS="1", **extra)
    return env


def _run(env):
    out = subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    return np.array(json.loads(out.stdout.strip().splitlines()[-1])), out.stderr


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """The files a run writes into an empty private cache folder (kernel source, numba's index and data)."""
    folder = tmp_path_factory.mktemp("learn")
    folder.chmod(0o700)
    _run(_env(LINKWEAR_CACHE_DIR=str(folder)))
    files = [p.relative_to(folder) for p in folder.rglob("*") if p.is_file()]
    assert any(p.suffix == ".nbi" for p in files) and any(p.suffix == ".py" for p in files)
    return folder, files


@pytest.fixture(scope="module")
def dense():
    mech = load_mechanism("fourbar")
    rng = np.random.default_rng(7)
    lengths = mech.default_lengths() * (1 + 0.01 * rng.standard_normal((N_DESIGN, mech.n_lengths)))
    return evaluate(mech, lengths, settings=Settings(method="dense", angles=90), traces=False).wear_total_exact


def _plant(learned, target: Path, marker: Path):
    """Copy the learned folder's layout into ``target``, every cache index replaced by a planted pickle."""
    source, files = learned
    for rel in files:
        path = target / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if rel.suffix == ".nbi":
            path.write_bytes(pickle.dumps(_Planted(marker)))
        else:
            shutil.copyfile(source / rel, path)
        path.chmod(0o666)
    for path in [target, *[p for p in target.rglob("*") if p.is_dir()]]:
        path.chmod(0o777)


def _cache_lines(stderr: str, folder: Path) -> list:
    return [line for line in stderr.splitlines() if str(folder) in line]


def test_a_cache_folder_others_can_write_is_not_used(learned, dense, tmp_path):
    shared = tmp_path / "shared"
    marker = tmp_path / "marker"
    shared.mkdir()
    _plant(learned, shared, marker)  # owned by this user, but mode 0777: anyone could have planted these
    wear, stderr = _run(_env(LINKWEAR_CACHE_DIR=str(shared)))
    assert not marker.exists(), "a planted cache index was loaded"
    assert np.allclose(wear, dense, rtol=1e-9, atol=0)
    lines = _cache_lines(stderr, shared)
    assert len(lines) == 1 and "written by other users" in lines[0] and "fresh private folder" in lines[0], stderr


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="needs root to give a folder away")
def test_a_temp_fallback_folder_that_another_user_owns_is_not_used(learned, dense, tmp_path):
    # the fallback linkwear-UID in a shared temp directory, made first by another local user (uid 65534)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    tmp.chmod(0o1777)
    fallback = tmp / f"linkwear-{os.getuid()}"
    fallback.mkdir()
    marker = tmp_path / "marker"
    _plant(learned, fallback, marker)
    for path in [fallback, *fallback.rglob("*")]:
        os.chown(path, 65534, 65534)
    blocked = tmp_path / "not-a-folder"
    blocked.write_text("")  # so that ~/.cache cannot be made and the temp fallback is next
    wear, stderr = _run(_env(TMPDIR=str(tmp), XDG_CACHE_HOME=str(blocked / "cache")))
    assert not marker.exists(), "a planted cache index was loaded"
    assert np.allclose(wear, dense, rtol=1e-9, atol=0)
    lines = _cache_lines(stderr, fallback)
    assert len(lines) == 1 and "owned by another user" in lines[0], stderr


def test_a_tampered_kernel_file_in_a_private_folder_is_not_imported(tmp_path, monkeypatch):
    from linkwear import fast_codegen

    folder = tmp_path / "cache"
    monkeypatch.setenv("LINKWEAR_CACHE_DIR", str(folder))
    monkeypatch.setattr(fast_codegen, "_MODULES", {})
    text = "ANSWER = 42\n"
    assert fast_codegen._import(text).ANSWER == 42
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700  # made private
    (path,) = folder.glob("linkwear_kernel_*.py")
    marker = tmp_path / "marker"
    path.write_text(f"open({str(marker)!r}, 'w').write('ran')\nANSWER = 0\n")
    monkeypatch.setattr(fast_codegen, "_MODULES", {})
    assert fast_codegen._import(text).ANSWER == 42
    assert not marker.exists() and path.read_text() == text
    # the right text, but a file that others can write (or another user's) is replaced before it is imported
    path.chmod(0o666)
    monkeypatch.setattr(fast_codegen, "_MODULES", {})
    assert fast_codegen._import(text).ANSWER == 42
    assert not stat.S_IMODE(path.stat().st_mode) & 0o022


def test_entries_linkwear_did_not_write_are_removed_from_its_folder(tmp_path, monkeypatch, capsys):
    from linkwear import fast

    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    index = folder / "numba" / "linkwear_x" / "fast_batch.kernel-1.py311.nbi"
    index.parent.mkdir(parents=True)
    index.write_bytes(b"planted")
    index.chmod(0o666)
    mine = index.with_name("fast_batch._setup-2.py311.nbi")
    mine.write_bytes(b"ours")
    mine.chmod(0o644)
    monkeypatch.setenv("LINKWEAR_CACHE_DIR", str(folder))
    assert fast.cache_folder() == folder
    assert not index.exists() and mine.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did not write" in err[0]


def test_missing_cache_folders_are_made_private(tmp_path, monkeypatch):
    from linkwear import fast

    monkeypatch.delenv("LINKWEAR_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    folder = fast.cache_folder()
    assert folder == tmp_path / "xdg" / "linkwear" / "kernels"
    for path in (folder, folder.parent, folder.parent.parent):
        assert stat.S_IMODE(path.stat().st_mode) == 0o700, path
