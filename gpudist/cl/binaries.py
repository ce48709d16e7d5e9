"""An on-disk cache of built OpenCL program binaries, so that a new process (each
``gpudist`` command) loads its programs instead of compiling them again.

PoCL keeps a cache of its own, but a source build still runs the compiler's front end to
find its entry: 50-100 ms per program on the 2-core test machine, against 3 ms to build
from the binary; the CLI's video path builds seven programs. Entries are keyed by the
devices (platform, name, versions), the source and the build options; they are written
atomically (a temporary file renamed into place), checked by a digest when read, and any
entry that cannot be read or that the driver refuses is ignored (the caller builds from
source). ``GPUDIST_CACHE_DIR`` names the folder; empty or ``0``: no cache.
"""
import hashlib
import os
import struct
import tempfile
from pathlib import Path

import pyopencl as cl

ENV_DIR = "GPUDIST_CACHE_DIR"
#: entries kept; the oldest beyond this are removed when a new one is written
MAX_ENTRIES = 256
_MAGIC = b"gpudist-cl-binaries-1\n"


def cache_dir():
    """The folder of the cache: ``$GPUDIST_CACHE_DIR``, else ``$XDG_CACHE_HOME/gpudist/programs``,
    else ``~/.cache/gpudist/programs``; None when ``GPUDIST_CACHE_DIR`` is empty or ``0``."""
    env = os.environ.get(ENV_DIR)
    if env is not None:
        return None if env in ("", "0") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "gpudist" / "programs"


def _entry(context, source, options):
    h = hashlib.sha256()
    for d in context.devices:
        for v in (d.platform.name, d.platform.version, d.name, d.version, d.driver_version):
            h.update(v.encode() + b"\0")
    h.update(source.encode() + b"\0" + "\0".join(options).encode())
    folder = cache_dir()
    return None if folder is None else folder / f"{h.hexdigest()}.bin"


def _pack(binaries):
    body = struct.pack(f"<{len(binaries) + 1}Q", len(binaries), *map(len, binaries))
    body += b"".join(binaries)
    return _MAGIC + hashlib.sha256(body).digest() + body


def _unpack(blob, count):
    """The binaries of an entry, or None if it is not one (or not for ``count`` devices)."""
    head = len(_MAGIC) + 32
    body = blob[head:]
    if blob[:len(_MAGIC)] != _MAGIC or hashlib.sha256(body).digest() != blob[len(_MAGIC):head]:
        return None
    n = struct.unpack_from("<Q", body)[0]
    if n != count:
        return None
    sizes = struct.unpack_from(f"<{n}Q", body, 8)
    out, at = [], 8 * (n + 1)
    for size in sizes:
        out.append(body[at:at + size])
        at += size
    return out


def load(context, source, options):
    """The program of ``source`` built with ``options`` from its cached binaries, or None
    (no cache, no entry, an entry damaged or refused by the driver)."""
    path = _entry(context, source, options)
    try:
        binaries = None if path is None else _unpack(path.read_bytes(), len(context.devices))
    except OSError:
        return None
    if binaries is None:
        return None
    try:
        return cl.Program(context, context.devices, binaries).build(options=options)
    except cl.Error:
        return None


def store(context, source, options, program):
    """Write ``program``'s binaries as the entry of (``source``, ``options``); a cache that
    cannot be written is skipped silently (it only saves time)."""
    path = _entry(context, source, options)
    if path is None:
        return
    try:
        binaries = [bytes(b) for b in program.get_info(cl.program_info.BINARIES)]
        if not all(binaries):
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".", suffix=".part")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(_pack(binaries))
            os.replace(tmp, path)
        finally:
            Path(tmp).unlink(missing_ok=True)
        _prune(path.parent)
    except (OSError, cl.Error):
        return


def _prune(folder):
    """Remove the oldest entries beyond MAX_ENTRIES."""
    entries = sorted(folder.glob("*.bin"), key=lambda p: p.stat().st_mtime)
    for p in entries[:-MAX_ENTRIES]:
        p.unlink(missing_ok=True)
