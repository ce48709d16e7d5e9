"""Loading OpenCL sources from the package and building them into cached programs.

``#include "x.clh"`` is resolved here, by the host: each header is inlined once per program, with
``#line`` directives so that compiler messages point at the right file and line. Build options
carry structure only (types, channel counts, interpolation, model kind); sizes and coefficients
are kernel arguments, so a new frame size never triggers a rebuild.
"""
import functools
import hashlib
import re
import threading
from pathlib import Path

import pyopencl as cl

from ..errors import KernelBuildError
from .device import build_hint
from . import binaries

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*(//.*|/\*.*\*/\s*)?$')


def kernels_dir():
    """The folder holding the .cl/.clh files: ``gpudist/kernels`` in an installed wheel,
    the repository's top-level ``kernels/`` in a source checkout."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "kernels", here.parent / "kernels"):
        if (candidate / "common.clh").is_file():
            return candidate
    raise FileNotFoundError(f"OpenCL kernel sources not found beside {here}; "
                            "expected gpudist/kernels/ (installed) or kernels/ (checkout)")


@functools.lru_cache(maxsize=None)
def kernel_source(name):
    """Source of kernel file ``name`` with every ``#include "x.clh"`` inlined once (read once
    per process)."""
    root = kernels_dir()
    seen = set()

    def expand(fname):
        path = root / fname
        if not path.is_file():
            raise FileNotFoundError(f"kernel file {fname!r} not found in {root}")
        out = [f'#line 1 "{fname}"']
        for lineno, line in enumerate(path.read_text().splitlines(), start=1):
            m = _INCLUDE.match(line)
            if m is None:
                out.append(line)
                continue
            inc = m.group(1)
            if inc not in seen:
                seen.add(inc)
                out.append(expand(inc))
            out.append(f'#line {lineno + 1} "{fname}"')
        return "\n".join(out)

    return expand(name) + "\n"


def _format_defines(defines):
    opts = []
    for key in sorted(defines):
        value = defines[key]
        if value is None or value is False:
            continue
        opts.append(f"-D{key}" if value is True else f"-D{key}={value}")
    return opts


_cache = {}
_cache_lock = threading.Lock()


def build_program(context, name, defines=None, extra_options=()):
    """Build kernel file ``name`` for ``context`` with ``-D`` ``defines``; cached in-process
    per (context, source hash, options), and across processes as device binaries
    (:mod:`gpudist.cl.binaries`).

    Raises
    ------
    KernelBuildError
        with the build log, when the compiler refuses the source.
    """
    source = kernel_source(name)
    options = _format_defines(defines or {}) + list(extra_options)
    key = (context.int_ptr, hashlib.sha1(source.encode()).hexdigest(), tuple(options))
    with _cache_lock:
        program = _cache.get(key)
    if program is not None:
        return program
    # a process's first build of a file: the binary an earlier process kept, else the source
    program = binaries.load(context, source, options)
    if program is None:
        try:
            program = cl.Program(context, source).build(options=options)
        except cl.RuntimeError as exc:  # build failure: pyopencl puts the log in the message
            log = str(exc)
            why = f"building {name} with {' '.join(options)} failed"
            fix = build_hint(context.devices[0], log)
            if fix:                              # PoCL's LLVM older than the CPU
                why += f" (the device's compiler does not know this CPU; {fix})"
            raise KernelBuildError(why, log=log, options=options) from exc
        binaries.store(context, source, options, program)
    with _cache_lock:
        _cache[key] = program
    return program
