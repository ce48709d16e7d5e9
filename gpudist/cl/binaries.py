"""Built programs kept on disk across processes: a process's first build of a kernel file loads
the device binary instead of compiling (PoCL's own cached source build costs 0.1-0.2 s a file).

One file per (device, driver, source, options), written atomically (:mod:`gpudist._atomic`), so
that processes sharing the folder need no lock (a process killed mid-write leaves no partial
file, and none waits on another); each file carries the binary's SHA-256, and one that does
not match is never given to the driver. ``$GPUDIST_KERNEL_CACHE`` names the folder, or ``off``;
default: ``$XDG_CACHE_HOME/gpudist/kernels`` (``~/.cache`` without it).
"""
import hashlib
import os
from pathlib import Path

import pyopencl as cl

from .. import _atomic

_OFF = ("off", "0", "false", "no")
#: each file starts with the SHA-256 of the binary after it
_DIGEST = 32


def cache_dir():
    """The folder of the kept binaries (a Path), or None when ``$GPUDIST_KERNEL_CACHE`` is
    ``off``."""
    value = os.environ.get("GPUDIST_KERNEL_CACHE", "").strip()
    if value.lower() in _OFF:
        return None
    if value:
        return Path(value)
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or os.path.join("~", ".cache")
    return Path(base).expanduser() / "gpudist" / "kernels"


def _path(context, source, options):
    """The file of one program: None without a folder or for a context of several devices."""
    folder = cache_dir()
    if folder is None or len(context.devices) != 1:
        return None
    dev = context.devices[0]
    ident = "\0".join([dev.platform.name, dev.platform.version, dev.name, dev.version,
                       dev.driver_version, " ".join(options), source])
    return folder / (hashlib.sha256(ident.encode()).hexdigest() + ".bin")


def load(context, source, options):
    """The program built from its kept binary, or None (none kept, caching off, or a binary
    the driver refuses: it is removed and the caller builds from source)."""
    path = _path(context, source, options)
    if path is None:
        return None
    try:
        kept = path.read_bytes()
    except OSError:
        return None
    binary = kept[_DIGEST:]
    if hashlib.sha256(binary).digest() != kept[:_DIGEST]:   # damaged: never given to a driver
        path.unlink(missing_ok=True)
        return None
    try:
        return cl.Program(context, context.devices, [binary]).build(options=options)
    except cl.Error:
        path.unlink(missing_ok=True)
        return None


def store(context, source, options, program):
    """Keep ``program``'s binary for later processes; silently nothing where the folder cannot
    be written (a read-only home, a full disk)."""
    path = _path(context, source, options)
    if path is None:
        return
    try:
        binary = program.get_info(cl.program_info.BINARIES)[0]
        if not binary:
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _atomic.temp_beside(path)
        try:
            tmp.write_bytes(hashlib.sha256(binary).digest() + binary)
            _atomic.commit(tmp, path)
        finally:
            _atomic.discard(tmp)
    except (OSError, cl.Error):
        return
