"""gpudist/cl/binaries.py: built programs come back from disk in a new process (the in-process
cache emptied here), give the same results, and an entry that is damaged, for other
options or written where no cache is wanted is never used."""
import numpy as np
import pyopencl as cl
import pyopencl.cltypes  # noqa: F401 -- cl.cltypes
import pytest

from gpudist.cl import binaries, default_context, kernel_source
from gpudist.cl import program as program_mod

NAME, DEFINES = "plane_map.cl", {}          # a one-kernel file: quick to compile


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(binaries.ENV_DIR, str(tmp_path))
    monkeypatch.setattr(program_mod, "_cache", {})
    return tmp_path


def _scale_map(prg, ctx):
    """plane_map.cl scale_map on a small luma map: the (3, 4, 2) chroma map it returns."""
    q = cl.CommandQueue(ctx)
    luma = np.random.default_rng(5).uniform(0, 7, (6, 8, 2)).astype(np.float32)
    mf = cl.mem_flags
    src = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=luma)
    out = np.empty((3, 4, 2), np.float32)
    dst = cl.Buffer(ctx, mf.WRITE_ONLY, out.nbytes)
    cl.Kernel(prg, "scale_map")(q, (4, 3), None, src, np.int32(8), np.int32(6), dst,
                                np.int32(4), np.int32(3), cl.cltypes.make_int2(2, 2),
                                cl.cltypes.make_float2(0, 0.5))
    cl.enqueue_copy(q, out, dst)
    return out


def test_a_new_process_loads_the_binaries(cache, monkeypatch):
    _, ctx = default_context()
    first = program_mod.build_program(ctx, NAME, DEFINES)
    entries = list(cache.glob("*.bin"))
    assert len(entries) == 1 and not list(cache.glob(".*"))      # no temporary left
    monkeypatch.setattr(program_mod, "_cache", {})                # "a new process"
    loaded = []
    real = binaries.load
    monkeypatch.setattr(binaries, "load", lambda *a: loaded.append(real(*a)) or loaded[-1])
    second = program_mod.build_program(ctx, NAME, DEFINES)
    assert loaded and loaded[0] is not None and second is loaded[0]
    np.testing.assert_array_equal(_scale_map(second, ctx), _scale_map(first, ctx))


def test_damaged_or_foreign_entries_are_ignored(cache):
    _, ctx = default_context()
    program_mod.build_program(ctx, NAME, DEFINES)
    src, opts = kernel_source(NAME), []
    (entry,) = cache.glob("*.bin")
    blob = entry.read_bytes()
    assert binaries.load(ctx, src, opts) is not None
    assert binaries.load(ctx, src, ["-DOTHER=1"]) is None            # other options: no entry
    entry.write_bytes(blob[:-100])                                   # truncated
    assert binaries.load(ctx, src, opts) is None
    entry.write_bytes(blob[:-1] + bytes([blob[-1] ^ 1]))             # one bit flipped
    assert binaries.load(ctx, src, opts) is None
    # and a build over the damaged entry still works, rewriting it
    program_mod._cache.clear()
    prg = program_mod.build_program(ctx, NAME, DEFINES)
    assert _scale_map(prg, ctx).shape == (3, 4, 2)
    assert binaries.load(ctx, src, opts) is not None


@pytest.mark.parametrize("value", ["", "0"])
def test_no_cache_when_turned_off(tmp_path, monkeypatch, value):
    monkeypatch.setenv(binaries.ENV_DIR, value)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(program_mod, "_cache", {})
    assert binaries.cache_dir() is None
    _, ctx = default_context()
    program_mod.build_program(ctx, NAME, DEFINES)
    assert not any(tmp_path.rglob("*.bin"))


def test_default_folder_follows_xdg(tmp_path, monkeypatch):
    monkeypatch.delenv(binaries.ENV_DIR, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert binaries.cache_dir() == tmp_path / "gpudist" / "programs"


def test_old_entries_are_pruned(cache, monkeypatch):
    monkeypatch.setattr(binaries, "MAX_ENTRIES", 2)
    for k in range(3):
        (cache / f"old{k}.bin").write_bytes(b"x")
    _, ctx = default_context()
    program_mod.build_program(ctx, NAME, DEFINES)
    names = sorted(p.name for p in cache.glob("*.bin"))
    assert len(names) == 2 and "old0.bin" not in names and "old1.bin" not in names
